//! The space link's data link layer: CCSDS TC transfer frames up (CCSDS 232.0-B-4), TM transfer
//! frames down (CCSDS 132.0-B-3), COP-1 to make the uplink reliable (CCSDS 232.1-B-2: FARM-1
//! on board, FOP-1 on the ground) and Space Data Link Security on both (CCSDS 355.0-B-2:
//! AES-256-GCM authenticated encryption, one security association a direction).
//!
//! Everything here is `no_std` and allocation-free: frames are built into and read from the
//! caller's buffers, and the FOP-1 sent queue is a fixed-capacity deque.
//!
//! # Layouts (octets; bit 0 is the most significant, as the standards number them)
//!
//! TC frame, secured: `primary header (5) | SPI (2) | IV (12) | packet, encrypted | MAC (16) |
//! FECF (2)`. The primary header: version (2 bits, 00), bypass flag (1), control command flag
//! (1), spare (2), spacecraft id (10), virtual channel id (6), frame length − 1 (10), frame
//! sequence number N(S) (8). A control command (Type-BC: Unlock, Set V(R)) is secured the same
//! way.
//!
//! TM frame, secured, of fixed length [`tm::TM_FRAME_LEN`]: `primary header (6) | SPI (2) |
//! IV (12) | data field, encrypted | MAC (16) | OCF: the CLCW (4) | FECF (2)`. The primary
//! header: version (2, 00), spacecraft id (10), virtual channel id (3), OCF flag (1), master
//! channel frame count (8), virtual channel frame count (8), data field status (16: secondary
//! header flag, synchronisation flag, packet order flag, segment length id `11`, first header
//! pointer (11)). The data field holds whole packets from its first octet (first header pointer
//! 0) and an idle packet (APID 2047) filling the rest; an idle frame has first header pointer
//! 0x7FE.
//!
//! FECF: CRC-16/CCITT-FALSE (polynomial 0x1021, preset 0xFFFF) of every octet before it, the
//! standards' frame error control code; a frame whose CRC fails is dropped before SDLS reads it.
//!
//! SDLS: the IV is the association's 4-octet fixed field followed by an 8-octet counter, the
//! anti-replay sequence number (ARSN), so the IV never repeats under one key while the counter
//! does not wrap; the additional authenticated data are the primary header and the security
//! header, so a changed header fails the MAC as a changed data field does.

pub mod cop1;
pub mod onboard;
pub mod sdls;
pub mod tc;
pub mod tm;

#[cfg(test)]
pub(crate) mod tests;

/// The robot's spacecraft id (10 bits) in every frame.
pub const SPACECRAFT_ID: u16 = 0x0F1;

/// The frame error control code of TC and TM frames (CCSDS 232.0-B-4 §4.1.4.2, 132.0-B-3
/// §4.1.6.2).
pub(crate) const FECF: crc::Crc<u16> = crc::Crc::<u16>::new(&crc::CRC_16_IBM_3740);

/// Why a frame was refused.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FrameError {
    /// Shorter than its headers and trailers, or than its length field says.
    TooShort,
    /// Longer than its length field says, or than the frame's maximum.
    TooLong,
    /// The frame error control field does not match.
    BadCrc,
    /// Transfer frame version not 00.
    BadVersion,
    /// Another spacecraft's frame.
    WrongSpacecraft,
    /// A virtual channel this link does not carry.
    WrongChannel,
    /// A TC frame with the control command flag set but not the bypass flag, or a control
    /// command that is neither Unlock nor Set V(R).
    BadControl,
    /// The output buffer cannot hold the frame.
    NoRoom,
}

impl FrameError {
    /// The reason in words.
    pub const fn text(self) -> &'static str {
        match self {
            FrameError::TooShort => "frame too short",
            FrameError::TooLong => "frame too long",
            FrameError::BadCrc => "frame error control (CRC) mismatch",
            FrameError::BadVersion => "transfer frame version not 0",
            FrameError::WrongSpacecraft => "another spacecraft id",
            FrameError::WrongChannel => "virtual channel not carried",
            FrameError::BadControl => "invalid control command",
            FrameError::NoRoom => "buffer too small for the frame",
        }
    }
}

/// Appends the FECF of `frame[..n]` at `n`; the frame's new length.
pub(crate) fn put_fecf(frame: &mut [u8], n: usize) -> Result<usize, FrameError> {
    let crc = FECF.checksum(frame.get(..n).ok_or(FrameError::NoRoom)?);
    frame
        .get_mut(n..n + 2)
        .ok_or(FrameError::NoRoom)?
        .copy_from_slice(&crc.to_be_bytes());
    Ok(n + 2)
}

/// Whether the last two octets of `frame` are the FECF of the rest.
pub(crate) fn fecf_ok(frame: &[u8]) -> bool {
    match frame.len().checked_sub(2) {
        Some(n) => FECF.checksum(&frame[..n]).to_be_bytes() == frame[n..],
        None => false,
    }
}
