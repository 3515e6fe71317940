//! TC transfer frames (CCSDS 232.0-B-4 §4.1), secured with SDLS.
//!
//! `version (2) | bypass (1) | control command (1) | spare (2) | spacecraft id (10) |
//! virtual channel id (6) | frame length − 1 (10) | frame sequence number N(S) (8)`, then the
//! data field and the FECF. The bypass and control command flags make the frame's type:
//! Type-AD (0, 0: sequence-controlled data, checked by FARM-1), Type-BD (1, 0: expedited data)
//! and Type-BC (1, 1: a COP-1 control command).

use super::sdls::{HEADER_LEN as SEC_HEADER_LEN, OVERHEAD, SdlsError, SecurityAssociation};
use super::{FrameError, SPACECRAFT_ID, fecf_ok, put_fecf};

/// Primary header (octets).
pub const PRIMARY_LEN: usize = 5;
/// Frame error control field (octets).
pub const FECF_LEN: usize = 2;
/// Longest TC frame the standard allows (octets).
pub const MAX_FRAME_LEN: usize = 1024;
/// Longest data field a secured frame of this link carries: the longest telecommand packet.
pub const DATA_MAX: usize = crate::protocol::pus::UPLINK_MAX_LEN;
/// Longest secured TC frame of this link (octets).
pub const FRAME_MAX: usize = PRIMARY_LEN + OVERHEAD + DATA_MAX + FECF_LEN;
/// Shortest secured TC frame: a one-octet control command (octets).
pub const FRAME_MIN: usize = PRIMARY_LEN + OVERHEAD + 1 + FECF_LEN;
/// The virtual channel telecommands go up on.
pub const TC_VCID: u8 = 0;
/// Longest control command frame sent in the clear: a Set V(R) (octets).
pub const CLEAR_CONTROL_MAX: usize = PRIMARY_LEN + 3 + FECF_LEN;

const _: () = assert!(FRAME_MAX <= MAX_FRAME_LEN);

/// A TC frame's type (its bypass and control command flags).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FrameType {
    /// Type-AD: sequence-controlled data.
    Ad,
    /// Type-BD: expedited data, bypassing FARM-1's sequence check.
    Bd,
    /// Type-BC: a control command for FARM-1.
    Bc,
}

impl FrameType {
    const fn flags(self) -> u8 {
        match self {
            FrameType::Ad => 0b00,
            FrameType::Bd => 0b10,
            FrameType::Bc => 0b11,
        }
    }
}

/// A TC frame's primary header.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct TcHeader {
    /// Its type.
    pub kind: FrameType,
    /// Spacecraft id (10 bits).
    pub scid: u16,
    /// Virtual channel id (6 bits).
    pub vcid: u8,
    /// Whole frame length (octets, 1 to 1024).
    pub len: u16,
    /// Frame sequence number N(S) (0 for Type-B frames).
    pub seq: u8,
}

impl TcHeader {
    /// The five octets.
    pub fn encode(&self) -> [u8; PRIMARY_LEN] {
        let w0 = (u16::from(self.kind.flags()) << 12) | (self.scid & 0x3FF);
        let w1 = (u16::from(self.vcid & 0x3F) << 10) | (self.len.saturating_sub(1) & 0x3FF);
        let [a, b] = w0.to_be_bytes();
        let [c, d] = w1.to_be_bytes();
        [a, b, c, d, self.seq]
    }

    /// Reads the five octets (not the frame's length against them).
    pub fn decode(b: &[u8]) -> Result<TcHeader, FrameError> {
        let h = b.get(..PRIMARY_LEN).ok_or(FrameError::TooShort)?;
        if h[0] >> 6 != 0 {
            return Err(FrameError::BadVersion);
        }
        let kind = match (h[0] >> 4) & 0b11 {
            0b00 => FrameType::Ad,
            0b10 => FrameType::Bd,
            0b11 => FrameType::Bc,
            _ => return Err(FrameError::BadControl),
        };
        let w0 = u16::from_be_bytes([h[0], h[1]]);
        let w1 = u16::from_be_bytes([h[2], h[3]]);
        Ok(TcHeader {
            kind,
            scid: w0 & 0x3FF,
            vcid: (w1 >> 10) as u8,
            len: (w1 & 0x3FF) + 1,
            seq: h[4],
        })
    }
}

/// A COP-1 control command (CCSDS 232.0-B-4 §4.1.3.3), the data of a Type-BC frame.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ControlCommand {
    /// Unlock: clears FARM-1's lockout (one octet 0x00).
    Unlock,
    /// Set V(R) to the value given (octets 0x82 0x00 V(R)).
    SetVr(u8),
}

impl ControlCommand {
    /// Its octets and their number.
    pub const fn encode(self) -> ([u8; 3], usize) {
        match self {
            ControlCommand::Unlock => ([0, 0, 0], 1),
            ControlCommand::SetVr(v) => ([0x82, 0x00, v], 3),
        }
    }

    /// Reads a Type-BC frame's data.
    pub fn decode(data: &[u8]) -> Result<ControlCommand, FrameError> {
        match data {
            [0x00] => Ok(ControlCommand::Unlock),
            [0x82, 0x00, v] => Ok(ControlCommand::SetVr(*v)),
            _ => Err(FrameError::BadControl),
        }
    }
}

/// Why a secured TC frame was refused.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TcError {
    /// The frame itself.
    Frame(FrameError),
    /// Its security.
    Sdls(SdlsError),
}

impl From<FrameError> for TcError {
    fn from(e: FrameError) -> Self {
        TcError::Frame(e)
    }
}

impl From<SdlsError> for TcError {
    fn from(e: SdlsError) -> Self {
        TcError::Sdls(e)
    }
}

/// Builds a secured TC frame of `kind` with sequence number `seq` around `data` into `out`;
/// its length.
pub fn write_secured(
    kind: FrameType,
    seq: u8,
    data: &[u8],
    sa: &mut SecurityAssociation,
    out: &mut [u8],
) -> Result<usize, TcError> {
    if data.len() > DATA_MAX {
        return Err(FrameError::TooLong.into());
    }
    let len = PRIMARY_LEN + OVERHEAD + data.len() + FECF_LEN;
    if out.len() < len {
        return Err(FrameError::NoRoom.into());
    }
    let header = TcHeader {
        kind,
        scid: SPACECRAFT_ID,
        vcid: TC_VCID,
        len: len as u16,
        seq,
    };
    out[..PRIMARY_LEN].copy_from_slice(&header.encode());
    let body = PRIMARY_LEN + SEC_HEADER_LEN;
    out[body..body + data.len()].copy_from_slice(data);
    let end = sa.protect(out, PRIMARY_LEN, data.len())?;
    Ok(put_fecf(out, end)?)
}

/// A secured TC frame read and decrypted in place.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct TcFrame {
    /// Its header.
    pub header: TcHeader,
    /// Where its plaintext data field lies in the buffer.
    pub data: (usize, usize),
}

/// Reads a secured TC frame in `frame` (all of one received unit): the length, the FECF, the
/// header fields, then SDLS. The data field is decrypted in place.
pub fn read_secured(frame: &mut [u8], sa: &mut SecurityAssociation) -> Result<TcFrame, TcError> {
    let header = TcHeader::decode(frame)?;
    let n = usize::from(header.len);
    if frame.len() < n || n < FRAME_MIN {
        return Err(FrameError::TooShort.into());
    }
    if frame.len() > n {
        return Err(FrameError::TooLong.into());
    }
    if !fecf_ok(frame) {
        return Err(FrameError::BadCrc.into());
    }
    if header.scid != SPACECRAFT_ID {
        return Err(FrameError::WrongSpacecraft.into());
    }
    if header.vcid != TC_VCID {
        return Err(FrameError::WrongChannel.into());
    }
    let r = sa.unprotect(frame, PRIMARY_LEN, n - FECF_LEN)?;
    Ok(TcFrame {
        header,
        data: (r.start, r.end),
    })
}

/// Builds a Type-BC frame carrying `cmd` in the clear (no security header or trailer), as
/// Yamcs's FOP-1 sends its control commands; its length.
pub fn write_clear_control(cmd: ControlCommand, out: &mut [u8]) -> Result<usize, FrameError> {
    let (data, n) = cmd.encode();
    let len = PRIMARY_LEN + n + FECF_LEN;
    let header = TcHeader {
        kind: FrameType::Bc,
        scid: SPACECRAFT_ID,
        vcid: TC_VCID,
        len: len as u16,
        seq: 0,
    };
    let frame = out.get_mut(..len).ok_or(FrameError::NoRoom)?;
    frame[..PRIMARY_LEN].copy_from_slice(&header.encode());
    frame[PRIMARY_LEN..PRIMARY_LEN + n].copy_from_slice(&data[..n]);
    put_fecf(out, PRIMARY_LEN + n)
}

/// Reads a Type-BC frame sent in the clear (at most [`CLEAR_CONTROL_MAX`] octets: shorter than
/// any secured frame, so the two cannot be taken for each other): the length, the FECF, the
/// header fields, then the control command. A clear frame of another type is refused.
///
/// SDLS (CCSDS 355.0-B-2) secures the frames that carry data; Yamcs 5.13.2 sends COP-1's
/// control commands unsecured. Such a frame can only unlock FARM-1 or set V(R): it cannot put
/// a telecommand on board.
pub fn read_clear_control(frame: &[u8]) -> Result<ControlCommand, FrameError> {
    let header = TcHeader::decode(frame)?;
    let n = usize::from(header.len);
    if frame.len() < n || n < PRIMARY_LEN + 1 + FECF_LEN {
        return Err(FrameError::TooShort);
    }
    if frame.len() > n || n > CLEAR_CONTROL_MAX {
        return Err(FrameError::TooLong);
    }
    if !fecf_ok(frame) {
        return Err(FrameError::BadCrc);
    }
    if header.scid != SPACECRAFT_ID {
        return Err(FrameError::WrongSpacecraft);
    }
    if header.vcid != TC_VCID {
        return Err(FrameError::WrongChannel);
    }
    if header.kind != FrameType::Bc {
        return Err(FrameError::BadControl);
    }
    ControlCommand::decode(frame.get(PRIMARY_LEN..n - FECF_LEN).unwrap_or(&[]))
}
