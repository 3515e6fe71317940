//! The command packet: a thin frame around the command dictionary's argument field
//! ([`crate::cmd`]), which it neither reads nor writes itself.
//!
//! # Layout ([`PACKET_LEN`] = 16 bytes)
//!
//! | bytes | field |
//! |---|---|
//! | 0 | opcode ([`Opcode`](crate::cmd::Opcode)) |
//! | 1 | reserved, must be 0 |
//! | 2..4 | sequence number, u16 little-endian |
//! | 4..14 | argument field, [`ARGS_LEN`] bytes ([`Command::encode_args`]) |
//! | 14..16 | CRC-16/CCITT-FALSE (poly 0x1021, init 0xFFFF; the catalogue's CRC-16/IBM-3740) of bytes 0..14, big-endian |
//!
//! # Validation order
//!
//! length → CRC → reserved byte → the argument field ([`decode_args`]: opcode, arguments,
//! unused bytes) → allowed in the current mode. The first failure is the reason reported; the
//! repeat check on sequence numbers is [`crate::cmd::CommandDecoder`]'s.

use crate::cmd::{ARGS_LEN, Accepted, Command, Reject, Rejection, decode_args};
use crate::modes::Mode;
use crate::params::Params;

/// Length of every command packet (bytes).
pub const PACKET_LEN: usize = 16;

const CRC16: crc::Crc<u16> = crc::Crc::<u16>::new(&crc::CRC_16_IBM_3740);

/// CRC-16/CCITT-FALSE of `bytes`.
pub fn crc16(bytes: &[u8]) -> u16 {
    CRC16.checksum(bytes)
}

/// What the frame carries around the argument field.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Frame {
    /// Opcode byte (not yet checked against the dictionary).
    pub opcode: u8,
    /// Sequence number.
    pub seq: u16,
    /// The argument field.
    pub args: [u8; ARGS_LEN],
}

/// Checks length, CRC and the reserved byte.
pub fn parse_frame(bytes: &[u8]) -> Result<Frame, Reject> {
    if bytes.len() < PACKET_LEN {
        return Err(Reject::TooShort { len: bytes.len() });
    }
    if bytes.len() > PACKET_LEN {
        return Err(Reject::TooLong { len: bytes.len() });
    }
    let crc = u16::from_be_bytes([bytes[14], bytes[15]]);
    if crc16(&bytes[..14]) != crc {
        return Err(Reject::BadCrc);
    }
    if bytes[1] != 0 {
        return Err(Reject::ReservedNonZero);
    }
    let mut args = [0u8; ARGS_LEN];
    args.copy_from_slice(&bytes[4..14]);
    Ok(Frame {
        opcode: bytes[0],
        seq: u16::from_le_bytes([bytes[2], bytes[3]]),
        args,
    })
}

/// Validates a packet completely except for repeats: frame, opcode, arguments, and whether the
/// command is allowed in `mode`.
pub fn decode(bytes: &[u8], mode: Mode, params: &Params) -> Result<Accepted, Rejection> {
    let frame = parse_frame(bytes).map_err(|reason| Rejection { seq: None, reason })?;
    let nak = |reason| Rejection {
        seq: Some(frame.seq),
        reason,
    };
    let command = decode_args(frame.opcode, &frame.args, params).map_err(nak)?;
    if !command.allowed_in(mode) {
        return Err(nak(Reject::NotInMode(mode)));
    }
    Ok(Accepted {
        seq: frame.seq,
        command,
    })
}

/// Ground side: a packet from opcode byte, sequence number and raw argument field (CRC filled
/// in).
pub fn encode_raw(opcode: u8, seq: u16, args: [u8; ARGS_LEN]) -> [u8; PACKET_LEN] {
    let mut p = [0u8; PACKET_LEN];
    p[0] = opcode;
    p[2..4].copy_from_slice(&seq.to_le_bytes());
    p[4..14].copy_from_slice(&args);
    let crc = crc16(&p[..14]);
    p[14..16].copy_from_slice(&crc.to_be_bytes());
    p
}

/// Ground side: the packet for `cmd` with sequence number `seq`, its values narrowed to their
/// wire forms ([`Command::encode_args`]).
pub fn encode(seq: u16, cmd: &Command) -> [u8; PACKET_LEN] {
    encode_raw(cmd.opcode() as u8, seq, cmd.encode_args())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cmd::Opcode;

    #[test]
    fn crc_is_ccitt_false() {
        assert_eq!(crc16(b"123456789"), 0x29B1);
    }

    #[test]
    fn frame_errors_come_first() {
        let good = encode(7, &Command::NoOp {});
        let p = Params::new();
        let reason = |b: &[u8]| decode(b, Mode::Idle, &p).unwrap_err().reason;
        assert_eq!(reason(&[]), Reject::TooShort { len: 0 });
        assert_eq!(reason(&good[..15]), Reject::TooShort { len: 15 });
        let mut long = [0u8; 17];
        long[..16].copy_from_slice(&good);
        assert_eq!(reason(&long), Reject::TooLong { len: 17 });
        // Every single-bit flip anywhere is caught by the CRC.
        for byte in 0..PACKET_LEN {
            for bit in 0..8 {
                let mut b = good;
                b[byte] ^= 1 << bit;
                assert_eq!(reason(&b), Reject::BadCrc, "byte {byte} bit {bit}");
            }
        }
        // The reserved byte, CRC recomputed so that it is the reserved check that fails.
        let mut b = good;
        b[1] = 1;
        let crc = crc16(&b[..14]);
        b[14..].copy_from_slice(&crc.to_be_bytes());
        assert_eq!(reason(&b), Reject::ReservedNonZero);
        // Past the frame, the dictionary's reasons, with the sequence number.
        let b = encode_raw(0x0A, 3, [0; ARGS_LEN]);
        let r = decode(&b, Mode::Idle, &p).unwrap_err();
        assert_eq!((r.seq, r.reason), (Some(3), Reject::UnknownOpcode(0x0A)));
        let f = parse_frame(&encode(0x1234, &Command::SetMode { mode: Mode::Slew })).unwrap();
        assert_eq!(
            (f.opcode, f.seq, f.args[0]),
            (Opcode::SetMode as u8, 0x1234, 3)
        );
    }
}
