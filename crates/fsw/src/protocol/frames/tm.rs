//! TM transfer frames (CCSDS 132.0-B-3 §4.1), of fixed length, secured with SDLS, with the
//! CLCW in the operational control field.
//!
//! `version (2) | spacecraft id (10) | virtual channel id (3) | OCF flag (1) | master channel
//! frame count (8) | virtual channel frame count (8) | secondary header flag (1) |
//! synchronisation flag (1) | packet order flag (1) | segment length id (2) | first header
//! pointer (11)`, then the security header, the data field, the MAC, the OCF and the FECF.
//!
//! The data field holds whole space packets from its first octet (first header pointer 0), and
//! the rest of it one idle packet (APID 2047); a frame with no packet to carry is an idle frame
//! (first header pointer 0x7FE), sent to keep the CLCW coming down.

use super::cop1::Clcw;
use super::sdls::{HEADER_LEN as SEC_HEADER_LEN, MAC_LEN, SdlsError, SecurityAssociation};
use super::{FrameError, SPACECRAFT_ID, fecf_ok, put_fecf};
use crate::protocol::pus::TM_MAX_LEN;

/// Primary header (octets).
pub const PRIMARY_LEN: usize = 6;
/// Operational control field (octets).
pub const OCF_LEN: usize = 4;
/// Frame error control field (octets).
pub const FECF_LEN: usize = 2;
/// Shortest space packet, the smallest idle packet (octets).
pub const IDLE_MIN: usize = 7;
/// Data field (octets): two of the longest telemetry packets and room for an idle packet after
/// them, so that the frame's overhead (42 octets) is shared.
pub const DATA_LEN: usize = 2 * TM_MAX_LEN + IDLE_MIN;
/// Every TM frame of this link (octets).
pub const TM_FRAME_LEN: usize =
    PRIMARY_LEN + SEC_HEADER_LEN + DATA_LEN + MAC_LEN + OCF_LEN + FECF_LEN;
/// First header pointer of a frame holding only idle data.
pub const FHP_IDLE: u16 = 0x7FE;
/// First header pointer of a frame in which no packet starts.
pub const FHP_NONE: u16 = 0x7FF;
/// APID of idle packets.
pub const IDLE_APID: u16 = 0x7FF;
/// Octet idle packets and idle frames are filled with.
pub const IDLE_OCTET: u8 = 0x55;

/// The virtual channels (3 bits).
pub mod vc {
    /// Housekeeping reports.
    pub const HOUSEKEEPING: u8 = 0;
    /// Events, verification reports, and every other report.
    pub const EVENTS: u8 = 1;
    /// Idle frames.
    pub const IDLE: u8 = 7;
}

/// A TM frame's primary header (the fields this link varies; secondary header, synchronisation
/// and packet order flags are 0, the segment length id `11`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct TmHeader {
    /// Spacecraft id (10 bits).
    pub scid: u16,
    /// Virtual channel id (3 bits).
    pub vcid: u8,
    /// Whether an OCF follows the data field.
    pub ocf: bool,
    /// Master channel frame count.
    pub mcfc: u8,
    /// Virtual channel frame count.
    pub vcfc: u8,
    /// First header pointer (11 bits).
    pub fhp: u16,
}

impl TmHeader {
    /// The six octets.
    pub fn encode(&self) -> [u8; PRIMARY_LEN] {
        let w0 =
            ((self.scid & 0x3FF) << 4) | (u16::from(self.vcid & 0x7) << 1) | u16::from(self.ocf);
        let status = (0b11 << 11) | (self.fhp & 0x7FF);
        let [a, b] = w0.to_be_bytes();
        let [e, f] = status.to_be_bytes();
        [a, b, self.mcfc, self.vcfc, e, f]
    }

    /// Reads the six octets.
    pub fn decode(b: &[u8]) -> Result<TmHeader, FrameError> {
        let h = b.get(..PRIMARY_LEN).ok_or(FrameError::TooShort)?;
        if h[0] >> 6 != 0 {
            return Err(FrameError::BadVersion);
        }
        let w0 = u16::from_be_bytes([h[0], h[1]]);
        let status = u16::from_be_bytes([h[4], h[5]]);
        Ok(TmHeader {
            scid: (w0 >> 4) & 0x3FF,
            vcid: ((w0 >> 1) & 0x7) as u8,
            ocf: w0 & 1 == 1,
            mcfc: h[2],
            vcfc: h[3],
            fhp: status & 0x7FF,
        })
    }
}

/// A frame's data field being filled with whole packets.
#[derive(Clone, Debug)]
pub struct DataField {
    buf: [u8; DATA_LEN],
    len: usize,
}

impl Default for DataField {
    fn default() -> Self {
        Self::new()
    }
}

impl DataField {
    /// An empty field.
    pub const fn new() -> Self {
        Self {
            buf: [IDLE_OCTET; DATA_LEN],
            len: 0,
        }
    }

    /// Octets of packets in it.
    pub const fn len(&self) -> usize {
        self.len
    }

    /// Whether it holds no packet.
    pub const fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Whether `n` more octets of packet fit, leaving the rest empty or room for an idle packet.
    pub const fn fits(&self, n: usize) -> bool {
        let rest = DATA_LEN - self.len;
        n == rest || n + IDLE_MIN <= rest
    }

    /// Adds a packet; `false` (and nothing added) if it does not fit.
    pub fn push(&mut self, packet: &[u8]) -> bool {
        if packet.is_empty() || !self.fits(packet.len()) {
            return false;
        }
        // `fits` has bounded it; `get_mut` keeps the flight code free of a panic path.
        match self.buf.get_mut(self.len..self.len + packet.len()) {
            Some(room) => room.copy_from_slice(packet),
            None => return false,
        }
        self.len += packet.len();
        true
    }

    /// The whole field: the packets, then one idle packet over the rest.
    pub fn finish(&mut self) -> &[u8; DATA_LEN] {
        let rest = DATA_LEN - self.len;
        if rest >= IDLE_MIN {
            let at = self.len;
            // Version 0, TM, no secondary header, APID 2047, unsegmented, count 0.
            let id = IDLE_APID.to_be_bytes();
            let n = ((rest - 7) as u16).to_be_bytes();
            if let Some((header, fill)) = self
                .buf
                .get_mut(at..)
                .and_then(|tail| tail.split_first_chunk_mut::<6>())
            {
                *header = [id[0], id[1], 0xC0, 0x00, n[0], n[1]];
                fill.fill(IDLE_OCTET);
            }
        }
        &self.buf
    }

    /// Empties it for the next frame.
    pub fn clear(&mut self) {
        self.len = 0;
    }
}

/// The frame counters of the downlink's master channel and each virtual channel.
#[derive(Clone, Debug, Default)]
pub struct TmFramer {
    mcfc: u8,
    vcfc: [u8; 8],
}

/// Why a secured TM frame was refused.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TmError {
    /// The frame itself.
    Frame(FrameError),
    /// Its security.
    Sdls(SdlsError),
}

impl From<FrameError> for TmError {
    fn from(e: FrameError) -> Self {
        TmError::Frame(e)
    }
}

impl From<SdlsError> for TmError {
    fn from(e: SdlsError) -> Self {
        TmError::Sdls(e)
    }
}

impl TmFramer {
    /// Counters at 0.
    pub const fn new() -> Self {
        Self {
            mcfc: 0,
            vcfc: [0; 8],
        }
    }

    /// Builds the next frame of virtual channel `vcid` into `out`: `field` as its data field
    /// (`None`: an idle frame), `clcw` in its OCF, secured with `sa`.
    pub fn write(
        &mut self,
        vcid: u8,
        field: Option<&mut DataField>,
        clcw: Clcw,
        sa: &mut SecurityAssociation,
        out: &mut [u8; TM_FRAME_LEN],
    ) -> Result<(), TmError> {
        let vcid = vcid & 0x7;
        let fhp = match &field {
            Some(f) if !f.is_empty() => 0,
            _ => FHP_IDLE,
        };
        let header = TmHeader {
            scid: SPACECRAFT_ID,
            vcid,
            ocf: true,
            mcfc: self.mcfc,
            vcfc: self.vcfc[usize::from(vcid)],
            fhp,
        };
        out[..PRIMARY_LEN].copy_from_slice(&header.encode());
        let body = PRIMARY_LEN + SEC_HEADER_LEN;
        match field {
            Some(f) => out[body..body + DATA_LEN].copy_from_slice(f.finish()),
            None => out[body..body + DATA_LEN].fill(IDLE_OCTET),
        }
        let end = sa.protect(out, PRIMARY_LEN, DATA_LEN)?;
        out[end..end + OCF_LEN].copy_from_slice(&clcw.encode());
        put_fecf(out, end + OCF_LEN)?;
        self.mcfc = self.mcfc.wrapping_add(1);
        self.vcfc[usize::from(vcid)] = self.vcfc[usize::from(vcid)].wrapping_add(1);
        Ok(())
    }
}

/// A secured TM frame read and decrypted in place.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct TmFrame {
    /// Its header.
    pub header: TmHeader,
    /// Where its plaintext data field lies in the buffer.
    pub data: (usize, usize),
    /// The CLCW of its OCF.
    pub clcw: Option<Clcw>,
}

/// Reads a secured TM frame: its length, FECF, header fields, then SDLS; decrypted in place.
pub fn read_secured(frame: &mut [u8], sa: &mut SecurityAssociation) -> Result<TmFrame, TmError> {
    if frame.len() < TM_FRAME_LEN {
        return Err(FrameError::TooShort.into());
    }
    if frame.len() > TM_FRAME_LEN {
        return Err(FrameError::TooLong.into());
    }
    if !fecf_ok(frame) {
        return Err(FrameError::BadCrc.into());
    }
    let header = TmHeader::decode(frame)?;
    if header.scid != SPACECRAFT_ID {
        return Err(FrameError::WrongSpacecraft.into());
    }
    if !header.ocf {
        return Err(FrameError::WrongChannel.into());
    }
    let ocf = TM_FRAME_LEN - FECF_LEN - OCF_LEN;
    let mut word = [0u8; OCF_LEN];
    word.copy_from_slice(&frame[ocf..ocf + OCF_LEN]);
    let r = sa.unprotect(frame, PRIMARY_LEN, ocf)?;
    Ok(TmFrame {
        header,
        data: (r.start, r.end),
        clcw: Clcw::decode(word),
    })
}

/// The space packets of a frame's data field, idle packets left out; stops at a length that
/// runs past the field.
pub fn packets(field: &[u8]) -> impl Iterator<Item = &[u8]> {
    let mut rest = field;
    core::iter::from_fn(move || {
        loop {
            if rest.len() < IDLE_MIN {
                return None;
            }
            let n = usize::from(u16::from_be_bytes([rest[4], rest[5]])) + 7;
            if n > rest.len() {
                rest = &[];
                return None;
            }
            let (p, tail) = rest.split_at(n);
            rest = tail;
            let apid = u16::from_be_bytes([p[0], p[1]]) & 0x7FF;
            if apid != IDLE_APID {
                return Some(p);
            }
        }
    })
}
