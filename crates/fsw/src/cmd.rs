//! Ground commands: fixed-size packets, decoded with validation into an accepted command or a
//! rejection with its reason.
//!
//! # Packet layout ([`PACKET_LEN`] = 16 bytes)
//!
//! | bytes | field |
//! |---|---|
//! | 0 | opcode ([`Opcode`]) |
//! | 1 | reserved, must be 0 |
//! | 2..4 | sequence number, u16 little-endian |
//! | 4..14 | arguments, 10 bytes, little-endian, opcode-specific; unused bytes must be 0 |
//! | 14..16 | CRC-16/CCITT-FALSE (poly 0x1021, init 0xFFFF; the catalogue's CRC-16/IBM-3740) of bytes 0..14, big-endian |
//!
//! # Validation order
//!
//! length → CRC → reserved byte → opcode → argument ranges → allowed in the current mode →
//! not a repeat of the last accepted sequence number. The first failure is the reason reported.
//! Mode transitions and parameter bounds are checked again where they are applied
//! ([`crate::modes::ModeManager::command`], [`crate::params::Params::set`]).

use crate::hw::{GRIPPER_COUNT, Pose2};
use crate::modes::{Mode, ModeReject};
use crate::params::{ParamError, ParamId, Params};

/// Length of every command packet (bytes).
pub const PACKET_LEN: usize = 16;
/// Length of the argument field (bytes).
pub const ARGS_LEN: usize = 10;

/// Largest station-point coordinate accepted (m), from the table's centre: the 12 ft table's
/// half-length with margin.
pub const STATION_LIMIT_M: f32 = 2.0;
/// Heading resolution of the station point (rad per count).
pub const THETA_RAD_PER_COUNT: f64 = 1e-4;
/// Largest heading count accepted: ⌈π / 10⁻⁴⌉.
pub const THETA_MAX_COUNTS: i16 = 31_416;

/// Resolution of an object move's dx and dy on the link (m per count).
pub const OBJECT_MOVE_M_PER_COUNT: f64 = 1e-4;
/// Resolution of an object move's duration on the link (s per count).
pub const OBJECT_MOVE_S_PER_COUNT: f64 = 0.01;
/// Largest |dx| and |dy| of one object move (m).
pub const OBJECT_MOVE_MAX_M: f64 = 0.15;
/// Largest |dθ| of one object move (rad).
pub const OBJECT_MOVE_MAX_RAD: f64 = 0.5;
/// Shortest object move (s).
pub const OBJECT_MOVE_MIN_S: f64 = 1.0;
/// Longest object move (s).
pub const OBJECT_MOVE_MAX_S: f64 = 60.0;

// The limits in link counts, rounded to the nearest count so that a limit itself can be sent.
const MOVE_XY_MAX_COUNTS: u16 = (OBJECT_MOVE_MAX_M / OBJECT_MOVE_M_PER_COUNT + 0.5) as u16;
const MOVE_THETA_MAX_COUNTS: u16 = (OBJECT_MOVE_MAX_RAD / THETA_RAD_PER_COUNT + 0.5) as u16;
const MOVE_MIN_COUNTS: u16 = (OBJECT_MOVE_MIN_S / OBJECT_MOVE_S_PER_COUNT + 0.5) as u16;
const MOVE_MAX_COUNTS: u16 = (OBJECT_MOVE_MAX_S / OBJECT_MOVE_S_PER_COUNT + 0.5) as u16;

const CRC16: crc::Crc<u16> = crc::Crc::<u16>::new(&crc::CRC_16_IBM_3740);

/// CRC-16/CCITT-FALSE of `bytes`.
pub fn crc16(bytes: &[u8]) -> u16 {
    CRC16.checksum(bytes)
}

/// Command opcodes.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[repr(u8)]
pub enum Opcode {
    /// Does nothing; checks the link.
    NoOp = 0x01,
    /// Requests a mode. Args: \[0\] mode.
    SetMode = 0x02,
    /// Sets a parameter. Args: \[0..2\] id u16, \[2..6\] value f32.
    SetParam = 0x03,
    /// Sets the station-keeping point. Args: \[0..4\] x f32 (m), \[4..8\] y f32 (m),
    /// \[8..10\] heading i16 (10⁻⁴ rad).
    SetStationPoint = 0x04,
    /// Extends or retracts a gripper. Args: \[0\] gripper index, \[1\] 1 extend / 0 retract.
    Gripper = 0x05,
    /// Sets the squeeze on a carried object. Args: \[0..4\] force f32 (N).
    SetSqueeze = 0x06,
    /// Clears latched faults.
    ClearFaults = 0x07,
    /// Resets scheduler statistics.
    ResetStats = 0x08,
    /// Moves the object held in TwoArmCarry. Args: \[0..2\] dx i16 (10⁻⁴ m), \[2..4\] dy i16
    /// (10⁻⁴ m), \[4..6\] dθ i16 (10⁻⁴ rad), \[6..8\] duration u16 (10 ms).
    MoveObject = 0x09,
}

impl Opcode {
    /// The opcode for its byte.
    pub const fn from_u8(v: u8) -> Option<Opcode> {
        Some(match v {
            0x01 => Opcode::NoOp,
            0x02 => Opcode::SetMode,
            0x03 => Opcode::SetParam,
            0x04 => Opcode::SetStationPoint,
            0x05 => Opcode::Gripper,
            0x06 => Opcode::SetSqueeze,
            0x07 => Opcode::ClearFaults,
            0x08 => Opcode::ResetStats,
            0x09 => Opcode::MoveObject,
            _ => return None,
        })
    }
}

/// A relative move of the object held in TwoArmCarry.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ObjectMove {
    /// Displacement along the base's x axis (m).
    pub dx: f64,
    /// Displacement along the base's y axis (m).
    pub dy: f64,
    /// Rotation of the object (rad).
    pub dtheta: f64,
    /// Time the minimum-jerk path takes (s).
    pub duration: f64,
}

/// A decoded command.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Command {
    /// Does nothing.
    NoOp,
    /// Go to a mode.
    SetMode(Mode),
    /// Set a parameter (value in the parameter's unit).
    SetParam {
        /// Which.
        id: ParamId,
        /// New value.
        value: f64,
    },
    /// Station-keeping point (table frame: m, m, rad).
    SetStationPoint(Pose2),
    /// Extend (`true`) or retract a gripper.
    Gripper {
        /// Gripper index.
        index: u8,
        /// Extend the plunger.
        extend: bool,
    },
    /// Squeeze on a carried object (N).
    SetSqueeze(f64),
    /// Clear latched faults.
    ClearFaults,
    /// Reset scheduler statistics.
    ResetStats,
    /// Move the object held in TwoArmCarry by (dx, dy, dθ) relative to where it is now, in the
    /// base frame, on a minimum-jerk path lasting `duration`.
    MoveObject(ObjectMove),
}

impl Command {
    /// This command's opcode.
    pub const fn opcode(&self) -> Opcode {
        match self {
            Command::NoOp => Opcode::NoOp,
            Command::SetMode(_) => Opcode::SetMode,
            Command::SetParam { .. } => Opcode::SetParam,
            Command::SetStationPoint(_) => Opcode::SetStationPoint,
            Command::Gripper { .. } => Opcode::Gripper,
            Command::SetSqueeze(_) => Opcode::SetSqueeze,
            Command::ClearFaults => Opcode::ClearFaults,
            Command::ResetStats => Opcode::ResetStats,
            Command::MoveObject(_) => Opcode::MoveObject,
        }
    }

    /// The modes in which this command may be executed.
    pub fn allowed_in(&self, m: Mode) -> bool {
        use Mode::*;
        match self {
            Command::NoOp
            | Command::SetMode(_)
            | Command::SetParam { .. }
            | Command::ResetStats => true,
            Command::ClearFaults => matches!(m, Safe | Idle),
            Command::SetStationPoint(_) => matches!(m, Idle | StationKeep),
            // Not in Safe (grippers stay retracted), not while carrying (go through Release).
            Command::Gripper { .. } => matches!(m, Idle | Capture | Release),
            Command::SetSqueeze(_) | Command::MoveObject(_) => matches!(m, TwoArmCarry),
        }
    }
}

/// Why a packet was rejected. [`Reject::code`] is its number on the downlink.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Reject {
    /// Fewer than [`PACKET_LEN`] bytes.
    TooShort {
        /// Bytes received.
        len: usize,
    },
    /// More than [`PACKET_LEN`] bytes.
    TooLong {
        /// Bytes received.
        len: usize,
    },
    /// The CRC does not match.
    BadCrc,
    /// The reserved byte is not zero.
    ReservedNonZero,
    /// No such opcode.
    UnknownOpcode(u8),
    /// An argument is out of its range (the argument's byte offset in the argument field).
    OutOfRange {
        /// Offset of the argument in the argument field.
        offset: u8,
    },
    /// An unused argument byte is not zero.
    UnusedArgsNonZero,
    /// No such parameter.
    UnknownParam(u16),
    /// The parameter value is outside its bounds or not finite.
    Param(ParamError),
    /// Not allowed in the current mode.
    NotInMode(Mode),
    /// The mode transition was refused.
    Mode(ModeReject),
    /// Same sequence number as the last accepted command (a repeat).
    Duplicate,
}

impl Reject {
    /// The reason's code on the downlink.
    pub const fn code(&self) -> u8 {
        match self {
            Reject::TooShort { .. } => 1,
            Reject::TooLong { .. } => 2,
            Reject::BadCrc => 3,
            Reject::ReservedNonZero => 4,
            Reject::UnknownOpcode(_) => 5,
            Reject::OutOfRange { .. } => 6,
            Reject::UnusedArgsNonZero => 7,
            Reject::UnknownParam(_) => 8,
            Reject::Param(_) => 9,
            Reject::NotInMode(_) => 10,
            Reject::Mode(_) => 11,
            Reject::Duplicate => 12,
        }
    }
}

/// A command that passed validation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Accepted {
    /// Sequence number.
    pub seq: u16,
    /// The command.
    pub command: Command,
}

/// A rejected packet: what could be read of it, and why.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Rejection {
    /// Sequence number, if the packet got far enough (length and CRC) to trust it.
    pub seq: Option<u16>,
    /// Why.
    pub reason: Reject,
}

/// The answer to the ground for one packet.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Response {
    /// Accepted and executed.
    Ack {
        /// Sequence number.
        seq: u16,
        /// Opcode.
        opcode: Opcode,
    },
    /// Rejected.
    Nak(Rejection),
}

/// Length of an encoded [`Response`] (bytes).
pub const RESPONSE_LEN: usize = 8;

impl Response {
    /// Downlink form: \[0\] 0x06 ack / 0x15 nak, \[1\] opcode (ack) or [`Reject::code`] (nak),
    /// \[2\] 1 if the sequence number is known, \[3\] 0, \[4..6\] sequence number u16 LE,
    /// \[6..8\] CRC-16/CCITT-FALSE of bytes 0..6, big-endian.
    pub fn encode(&self) -> [u8; RESPONSE_LEN] {
        let (kind, code, seq) = match self {
            Response::Ack { seq, opcode } => (0x06, *opcode as u8, Some(*seq)),
            Response::Nak(r) => (0x15, r.reason.code(), r.seq),
        };
        let mut b = [0u8; RESPONSE_LEN];
        b[0] = kind;
        b[1] = code;
        b[2] = u8::from(seq.is_some());
        b[4..6].copy_from_slice(&seq.unwrap_or(0).to_le_bytes());
        let crc = crc16(&b[..6]);
        b[6..8].copy_from_slice(&crc.to_be_bytes());
        b
    }
}

fn arg_u16(a: &[u8; ARGS_LEN], i: usize) -> u16 {
    u16::from_le_bytes([a[i], a[i + 1]])
}

fn arg_i16(a: &[u8; ARGS_LEN], i: usize) -> i16 {
    i16::from_le_bytes([a[i], a[i + 1]])
}

fn arg_f32(a: &[u8; ARGS_LEN], i: usize) -> f32 {
    f32::from_le_bytes([a[i], a[i + 1], a[i + 2], a[i + 3]])
}

/// Rounds to the nearest count and clamps to `u16`; NaN gives 0.
fn quantize_unsigned(counts: f64) -> u16 {
    // `as` saturates (negatives and NaN to 0) and truncates toward zero.
    (counts + 0.5) as u16
}

fn unused_zero(a: &[u8; ARGS_LEN], used: usize) -> Result<(), Reject> {
    if a[used..].iter().all(|b| *b == 0) {
        Ok(())
    } else {
        Err(Reject::UnusedArgsNonZero)
    }
}

/// Checks length, CRC and the reserved byte; returns opcode byte, sequence number and arguments.
pub fn parse_frame(bytes: &[u8]) -> Result<(u8, u16, [u8; ARGS_LEN]), Reject> {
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
    Ok((bytes[0], u16::from_le_bytes([bytes[2], bytes[3]]), args))
}

/// Decodes the opcode and arguments, checking every argument's range (parameter values against
/// their bounds, squeeze against the current [`ParamId::SqueezeMax`]).
pub fn decode_args(opcode: u8, a: &[u8; ARGS_LEN], params: &Params) -> Result<Command, Reject> {
    let op = Opcode::from_u8(opcode).ok_or(Reject::UnknownOpcode(opcode))?;
    let cmd = match op {
        Opcode::NoOp | Opcode::ClearFaults | Opcode::ResetStats => {
            unused_zero(a, 0)?;
            match op {
                Opcode::NoOp => Command::NoOp,
                Opcode::ClearFaults => Command::ClearFaults,
                _ => Command::ResetStats,
            }
        }
        Opcode::SetMode => {
            let m = Mode::from_u8(a[0]).ok_or(Reject::OutOfRange { offset: 0 })?;
            unused_zero(a, 1)?;
            Command::SetMode(m)
        }
        Opcode::SetParam => {
            let raw = arg_u16(a, 0);
            let id = ParamId::from_u16(raw).ok_or(Reject::UnknownParam(raw))?;
            // Bounds are compared in the packet's own precision, so a bound itself (which f32 may
            // not represent exactly) can be sent; the value is then held inside the f64 bounds.
            let v = arg_f32(a, 2);
            let spec = id.spec();
            if !v.is_finite() {
                return Err(Reject::Param(ParamError::NotFinite));
            }
            if v < spec.min as f32 || v > spec.max as f32 {
                return Err(Reject::Param(ParamError::OutOfBounds));
            }
            let value = f64::from(v).clamp(spec.min, spec.max);
            unused_zero(a, 6)?;
            Command::SetParam { id, value }
        }
        Opcode::SetStationPoint => {
            let x = arg_f32(a, 0);
            let y = arg_f32(a, 4);
            let th = arg_i16(a, 8);
            let in_range = |v: f32| v.is_finite() && v.abs() <= STATION_LIMIT_M;
            if !in_range(x) {
                return Err(Reject::OutOfRange { offset: 0 });
            }
            if !in_range(y) {
                return Err(Reject::OutOfRange { offset: 4 });
            }
            if th.unsigned_abs() > THETA_MAX_COUNTS as u16 {
                return Err(Reject::OutOfRange { offset: 8 });
            }
            Command::SetStationPoint(Pose2 {
                x: f64::from(x),
                y: f64::from(y),
                theta: f64::from(th) * THETA_RAD_PER_COUNT,
            })
        }
        Opcode::Gripper => {
            if usize::from(a[0]) >= GRIPPER_COUNT {
                return Err(Reject::OutOfRange { offset: 0 });
            }
            if a[1] > 1 {
                return Err(Reject::OutOfRange { offset: 1 });
            }
            unused_zero(a, 2)?;
            Command::Gripper {
                index: a[0],
                extend: a[1] == 1,
            }
        }
        Opcode::SetSqueeze => {
            let f = f64::from(arg_f32(a, 0));
            if !(f.is_finite() && (0.0..=params.get(ParamId::SqueezeMax)).contains(&f)) {
                return Err(Reject::OutOfRange { offset: 0 });
            }
            unused_zero(a, 4)?;
            Command::SetSqueeze(f)
        }
        Opcode::MoveObject => {
            let (dx, dy, th, dur) = (arg_i16(a, 0), arg_i16(a, 2), arg_i16(a, 4), arg_u16(a, 6));
            if dx.unsigned_abs() > MOVE_XY_MAX_COUNTS {
                return Err(Reject::OutOfRange { offset: 0 });
            }
            if dy.unsigned_abs() > MOVE_XY_MAX_COUNTS {
                return Err(Reject::OutOfRange { offset: 2 });
            }
            if th.unsigned_abs() > MOVE_THETA_MAX_COUNTS {
                return Err(Reject::OutOfRange { offset: 4 });
            }
            if !(MOVE_MIN_COUNTS..=MOVE_MAX_COUNTS).contains(&dur) {
                return Err(Reject::OutOfRange { offset: 6 });
            }
            unused_zero(a, 8)?;
            Command::MoveObject(ObjectMove {
                dx: f64::from(dx) * OBJECT_MOVE_M_PER_COUNT,
                dy: f64::from(dy) * OBJECT_MOVE_M_PER_COUNT,
                dtheta: f64::from(th) * THETA_RAD_PER_COUNT,
                duration: f64::from(dur) * OBJECT_MOVE_S_PER_COUNT,
            })
        }
    };
    Ok(cmd)
}

/// Validates a packet completely except for repeats: frame, opcode, arguments, and whether the
/// command is allowed in `mode`.
pub fn decode(bytes: &[u8], mode: Mode, params: &Params) -> Result<Accepted, Rejection> {
    let (opcode, seq, args) =
        parse_frame(bytes).map_err(|reason| Rejection { seq: None, reason })?;
    let nak = |reason| Rejection {
        seq: Some(seq),
        reason,
    };
    let command = decode_args(opcode, &args, params).map_err(nak)?;
    if !command.allowed_in(mode) {
        return Err(nak(Reject::NotInMode(mode)));
    }
    Ok(Accepted { seq, command })
}

/// The flight side's decoder: [`decode`] plus the repeat check on sequence numbers.
#[derive(Clone, Copy, Debug, Default)]
pub struct CommandDecoder {
    last_accepted: Option<u16>,
    accepted: u32,
    rejected: u32,
}

impl CommandDecoder {
    /// A decoder that has seen nothing.
    pub const fn new() -> Self {
        Self {
            last_accepted: None,
            accepted: 0,
            rejected: 0,
        }
    }

    /// Decodes and validates one packet. A command whose execution is later refused (a mode
    /// guard) should be reported with [`CommandDecoder::refused`].
    pub fn decode(
        &mut self,
        bytes: &[u8],
        mode: Mode,
        params: &Params,
    ) -> Result<Accepted, Rejection> {
        let r = decode(bytes, mode, params).and_then(|a| {
            if self.last_accepted == Some(a.seq) {
                Err(Rejection {
                    seq: Some(a.seq),
                    reason: Reject::Duplicate,
                })
            } else {
                Ok(a)
            }
        });
        match r {
            Ok(a) => {
                self.last_accepted = Some(a.seq);
                self.accepted = self.accepted.wrapping_add(1);
            }
            Err(_) => self.rejected = self.rejected.wrapping_add(1),
        }
        r
    }

    /// Counts a command that decoded but whose execution was refused; the sequence number stays
    /// usable for a retry.
    pub fn refused(&mut self, seq: u16) {
        if self.last_accepted == Some(seq) {
            self.last_accepted = None;
        }
        self.accepted = self.accepted.wrapping_sub(1);
        self.rejected = self.rejected.wrapping_add(1);
    }

    /// Counts a packet rejected before it reached [`CommandDecoder::decode`] (e.g. too long for
    /// the uplink buffer).
    pub fn note_rejected(&mut self) {
        self.rejected = self.rejected.wrapping_add(1);
    }

    /// Packets accepted.
    pub const fn accepted(&self) -> u32 {
        self.accepted
    }

    /// Packets rejected.
    pub const fn rejected(&self) -> u32 {
        self.rejected
    }
}

/// Ground side: a packet from opcode byte, sequence number and raw arguments (CRC filled in).
pub fn encode_raw(opcode: u8, seq: u16, args: [u8; ARGS_LEN]) -> [u8; PACKET_LEN] {
    let mut p = [0u8; PACKET_LEN];
    p[0] = opcode;
    p[2..4].copy_from_slice(&seq.to_le_bytes());
    p[4..14].copy_from_slice(&args);
    let crc = crc16(&p[..14]);
    p[14..16].copy_from_slice(&crc.to_be_bytes());
    p
}

/// Ground side: the packet for `cmd` with sequence number `seq`. Values are narrowed to the
/// packet's field types (f32; headings rounded to 10⁻⁴ rad, object moves to 10⁻⁴ m and 10 ms,
/// saturated).
pub fn encode(seq: u16, cmd: &Command) -> [u8; PACKET_LEN] {
    let mut a = [0u8; ARGS_LEN];
    match *cmd {
        Command::NoOp | Command::ClearFaults | Command::ResetStats => {}
        Command::SetMode(m) => a[0] = m as u8,
        Command::SetParam { id, value } => {
            a[0..2].copy_from_slice(&(id as u16).to_le_bytes());
            a[2..6].copy_from_slice(&(value as f32).to_le_bytes());
        }
        Command::SetStationPoint(p) => {
            a[0..4].copy_from_slice(&(p.x as f32).to_le_bytes());
            a[4..8].copy_from_slice(&(p.y as f32).to_le_bytes());
            let th = crate::hw::quantize_signed(p.theta / THETA_RAD_PER_COUNT);
            a[8..10].copy_from_slice(&th.to_le_bytes());
        }
        Command::Gripper { index, extend } => {
            a[0] = index;
            a[1] = u8::from(extend);
        }
        Command::SetSqueeze(f) => a[0..4].copy_from_slice(&(f as f32).to_le_bytes()),
        Command::MoveObject(m) => {
            let q = |v: f64, per: f64| crate::hw::quantize_signed(v / per).to_le_bytes();
            a[0..2].copy_from_slice(&q(m.dx, OBJECT_MOVE_M_PER_COUNT));
            a[2..4].copy_from_slice(&q(m.dy, OBJECT_MOVE_M_PER_COUNT));
            a[4..6].copy_from_slice(&q(m.dtheta, THETA_RAD_PER_COUNT));
            let dur = quantize_unsigned(m.duration / OBJECT_MOVE_S_PER_COUNT);
            a[6..8].copy_from_slice(&dur.to_le_bytes());
        }
    }
    encode_raw(cmd.opcode() as u8, seq, a)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;
    use proptest::test_runner::{Config, RngAlgorithm, TestRng, TestRunner};

    fn p() -> Params {
        Params::new()
    }

    fn reason(bytes: &[u8], mode: Mode) -> Reject {
        decode(bytes, mode, &p()).unwrap_err().reason
    }

    fn args_f32(off: usize, v: f32) -> [u8; ARGS_LEN] {
        let mut a = [0u8; ARGS_LEN];
        a[off..off + 4].copy_from_slice(&v.to_le_bytes());
        a
    }

    #[test]
    fn crc_is_ccitt_false() {
        assert_eq!(crc16(b"123456789"), 0x29B1);
    }

    #[test]
    fn round_trip_every_command() {
        let cmds = [
            (Command::NoOp, Mode::Safe),
            (Command::SetMode(Mode::TwoArmCarry), Mode::Capture),
            (
                Command::SetParam {
                    id: ParamId::TipKd,
                    value: 12.5,
                },
                Mode::Slew,
            ),
            (
                Command::SetStationPoint(Pose2 {
                    x: 0.5,
                    y: -1.25,
                    theta: 1234.0 * THETA_RAD_PER_COUNT,
                }),
                Mode::StationKeep,
            ),
            (
                Command::Gripper {
                    index: 1,
                    extend: true,
                },
                Mode::Capture,
            ),
            (Command::SetSqueeze(2.5), Mode::TwoArmCarry),
            (Command::ClearFaults, Mode::Safe),
            (Command::ResetStats, Mode::EndpointTrack),
            (
                Command::MoveObject(ObjectMove {
                    dx: 500.0 * OBJECT_MOVE_M_PER_COUNT,
                    dy: -1234.0 * OBJECT_MOVE_M_PER_COUNT,
                    dtheta: 1000.0 * THETA_RAD_PER_COUNT,
                    duration: 550.0 * OBJECT_MOVE_S_PER_COUNT,
                }),
                Mode::TwoArmCarry,
            ),
        ];
        for (i, (c, m)) in cmds.iter().enumerate() {
            let bytes = encode(i as u16 + 100, c);
            let a = decode(&bytes, *m, &p()).unwrap();
            assert_eq!(a.seq, i as u16 + 100);
            assert_eq!(a.command, *c, "{c:?}");
        }
    }

    #[test]
    fn malformed_packets_rejected_with_reason() {
        let good = encode(7, &Command::NoOp);
        let m = Mode::Idle;
        // Length.
        assert_eq!(reason(&[], m), Reject::TooShort { len: 0 });
        assert_eq!(reason(&good[..15], m), Reject::TooShort { len: 15 });
        let mut long = [0u8; 17];
        long[..16].copy_from_slice(&good);
        assert_eq!(reason(&long, m), Reject::TooLong { len: 17 });
        // CRC: every single-bit flip anywhere is caught.
        for byte in 0..PACKET_LEN {
            for bit in 0..8 {
                let mut b = good;
                b[byte] ^= 1 << bit;
                assert_eq!(reason(&b, m), Reject::BadCrc, "byte {byte} bit {bit}");
            }
        }
        // Reserved byte (CRC recomputed so it is the reserved check that fails).
        let mut b = good;
        b[1] = 1;
        let crc = crc16(&b[..14]);
        b[14..].copy_from_slice(&crc.to_be_bytes());
        assert_eq!(reason(&b, m), Reject::ReservedNonZero);
        // Opcode.
        for op in [0x00, 0x0A, 0x7F, 0xFF] {
            let b = encode_raw(op, 1, [0; ARGS_LEN]);
            assert_eq!(reason(&b, m), Reject::UnknownOpcode(op));
        }
        // Unused argument bytes.
        let mut a = [0u8; ARGS_LEN];
        a[9] = 1;
        assert_eq!(
            reason(&encode_raw(Opcode::NoOp as u8, 1, a), m),
            Reject::UnusedArgsNonZero
        );
        // Ranges.
        let mut a = [0u8; ARGS_LEN];
        a[0] = 8;
        assert_eq!(
            reason(&encode_raw(Opcode::SetMode as u8, 1, a), m),
            Reject::OutOfRange { offset: 0 }
        );
        let mut a = [0u8; ARGS_LEN];
        a[0..2].copy_from_slice(&999u16.to_le_bytes());
        assert_eq!(
            reason(&encode_raw(Opcode::SetParam as u8, 1, a), m),
            Reject::UnknownParam(999)
        );
        let set_tipkp = |v: f32| {
            let mut a = args_f32(2, v);
            a[0..2].copy_from_slice(&(ParamId::TipKp as u16).to_le_bytes());
            encode_raw(Opcode::SetParam as u8, 1, a)
        };
        assert_eq!(
            reason(&set_tipkp(1e6), m),
            Reject::Param(ParamError::OutOfBounds)
        );
        assert_eq!(
            reason(&set_tipkp(f32::NAN), m),
            Reject::Param(ParamError::NotFinite)
        );
        let sp = |a| encode_raw(Opcode::SetStationPoint as u8, 1, a);
        assert_eq!(
            reason(&sp(args_f32(0, 2.5)), m),
            Reject::OutOfRange { offset: 0 }
        );
        assert_eq!(
            reason(&sp(args_f32(4, f32::INFINITY)), m),
            Reject::OutOfRange { offset: 4 }
        );
        let mut a = [0u8; ARGS_LEN];
        a[8..10].copy_from_slice(&(-31_417i16).to_le_bytes());
        assert_eq!(reason(&sp(a), m), Reject::OutOfRange { offset: 8 });
        let grip = |i: u8, e: u8| {
            let mut a = [0u8; ARGS_LEN];
            a[0] = i;
            a[1] = e;
            encode_raw(Opcode::Gripper as u8, 1, a)
        };
        assert_eq!(reason(&grip(2, 1), m), Reject::OutOfRange { offset: 0 });
        assert_eq!(reason(&grip(0, 2), m), Reject::OutOfRange { offset: 1 });
        let sq = |f: f32| encode_raw(Opcode::SetSqueeze as u8, 1, args_f32(0, f));
        let carry = Mode::TwoArmCarry;
        assert_eq!(reason(&sq(-0.1), carry), Reject::OutOfRange { offset: 0 });
        assert_eq!(reason(&sq(5.01), carry), Reject::OutOfRange { offset: 0 });
        assert_eq!(
            reason(&sq(f32::NAN), carry),
            Reject::OutOfRange { offset: 0 }
        );
        // Object moves: each field just past its limit, either sign, names its offset.
        let mv = |dx: i16, dy: i16, th: i16, dur: u16| {
            let mut a = [0u8; ARGS_LEN];
            a[0..2].copy_from_slice(&dx.to_le_bytes());
            a[2..4].copy_from_slice(&dy.to_le_bytes());
            a[4..6].copy_from_slice(&th.to_le_bytes());
            a[6..8].copy_from_slice(&dur.to_le_bytes());
            a
        };
        let mvp = |a| encode_raw(Opcode::MoveObject as u8, 1, a);
        assert!(decode(&mvp(mv(1500, -1500, 5000, 6000)), carry, &p()).is_ok());
        assert!(decode(&mvp(mv(-1500, 1500, -5000, 100)), carry, &p()).is_ok());
        for (a, offset) in [
            (mv(1501, 0, 0, 500), 0),
            (mv(-1501, 0, 0, 500), 0),
            (mv(i16::MIN, 0, 0, 500), 0),
            (mv(0, 1501, 0, 500), 2),
            (mv(0, -1501, 0, 500), 2),
            (mv(0, 0, 5001, 500), 4),
            (mv(0, 0, -5001, 500), 4),
            (mv(0, 0, 0, 99), 6),
            (mv(0, 0, 0, 0), 6),
            (mv(0, 0, 0, 6001), 6),
            (mv(0, 0, 0, u16::MAX), 6),
        ] {
            assert_eq!(
                reason(&mvp(a), carry),
                Reject::OutOfRange { offset },
                "{a:?}"
            );
        }
        for i in 8..ARGS_LEN {
            let mut a = mv(0, 0, 0, 500);
            a[i] = 1;
            assert_eq!(reason(&mvp(a), carry), Reject::UnusedArgsNonZero);
        }
        // Mode.
        assert_eq!(reason(&sq(1.0), Mode::Idle), Reject::NotInMode(Mode::Idle));
        assert_eq!(
            reason(&grip(0, 1), Mode::TwoArmCarry),
            Reject::NotInMode(Mode::TwoArmCarry)
        );
        assert_eq!(
            reason(&encode(1, &Command::ClearFaults), Mode::Slew),
            Reject::NotInMode(Mode::Slew)
        );
        // Rejections after the frame checks carry the sequence number; before, they cannot.
        assert_eq!(decode(&sq(1.0), Mode::Idle, &p()).unwrap_err().seq, Some(1));
        assert_eq!(decode(&good[..3], m, &p()).unwrap_err().seq, None);
    }

    /// Which modes allow which command, written out apart from `allowed_in`, and the decoder
    /// rejecting the rest with the mode.
    #[test]
    fn commands_allowed_by_mode() {
        let mv = ObjectMove {
            dx: 0.05,
            dy: 0.0,
            dtheta: 0.1,
            duration: 5.0,
        };
        // Columns: Safe, Idle, StationKeep, Slew, EndpointTrack, Capture, TwoArmCarry, Release.
        let table = [
            (Command::NoOp, "YYYYYYYY"),
            (Command::SetMode(Mode::Safe), "YYYYYYYY"),
            (
                Command::SetParam {
                    id: ParamId::TipKp,
                    value: 10.0,
                },
                "YYYYYYYY",
            ),
            (Command::SetStationPoint(Pose2::default()), "NYYNNNNN"),
            (
                Command::Gripper {
                    index: 0,
                    extend: true,
                },
                "NYNNNYNY",
            ),
            (Command::SetSqueeze(1.0), "NNNNNNYN"),
            (Command::ClearFaults, "YYNNNNNN"),
            (Command::ResetStats, "YYYYYYYY"),
            (Command::MoveObject(mv), "NNNNNNYN"),
        ];
        // Every opcode has a row.
        for v in 0..=u8::MAX {
            if let Some(op) = Opcode::from_u8(v) {
                assert!(table.iter().any(|(c, _)| c.opcode() == op), "{op:?}");
            }
        }
        for (c, row) in table {
            for (m, want) in Mode::ALL.iter().zip(row.chars()) {
                assert_eq!(c.allowed_in(*m), want == 'Y', "{c:?} in {m:?}");
                let r = decode(&encode(1, &c), *m, &p()).map(|a| a.command);
                if want == 'Y' {
                    assert!(r.is_ok(), "{c:?} in {m:?}: {r:?}");
                } else {
                    assert_eq!(r.unwrap_err().reason, Reject::NotInMode(*m), "{c:?}");
                }
            }
        }
    }

    /// Object moves are quantized to the link's counts (nearest, saturating), so a limit itself
    /// can be sent and a value past it cannot sneak in by rounding.
    #[test]
    fn object_move_quantization() {
        let carry = Mode::TwoArmCarry;
        let sent = |dx, dy, dtheta, duration| {
            let c = Command::MoveObject(ObjectMove {
                dx,
                dy,
                dtheta,
                duration,
            });
            decode(&encode(1, &c), carry, &p()).map(|a| a.command)
        };
        let limits = sent(
            OBJECT_MOVE_MAX_M,
            -OBJECT_MOVE_MAX_M,
            OBJECT_MOVE_MAX_RAD,
            OBJECT_MOVE_MAX_S,
        );
        let Ok(Command::MoveObject(m)) = limits else {
            panic!("{limits:?}")
        };
        assert!((m.dx - OBJECT_MOVE_MAX_M).abs() < 1e-12);
        assert!((m.dy + OBJECT_MOVE_MAX_M).abs() < 1e-12);
        assert!((m.dtheta - OBJECT_MOVE_MAX_RAD).abs() < 1e-12);
        assert!((m.duration - OBJECT_MOVE_MAX_S).abs() < 1e-12);
        assert!(sent(0.0, 0.0, 0.0, OBJECT_MOVE_MIN_S).is_ok());
        // 0.05 mm rounds up to one count; half a count under the shortest duration rounds to it.
        let Ok(Command::MoveObject(m)) = sent(0.000_05, 0.0, 0.0, 0.995) else {
            panic!()
        };
        assert_eq!((m.dx, m.duration), (1e-4, 1.0));
        let off = |r: Result<Command, Rejection>| match r {
            Err(Rejection {
                reason: Reject::OutOfRange { offset },
                ..
            }) => offset,
            other => panic!("{other:?}"),
        };
        assert_eq!(off(sent(0.150_06, 0.0, 0.0, 5.0)), 0);
        assert_eq!(off(sent(1.0, 0.0, 0.0, 5.0)), 0);
        assert_eq!(off(sent(0.0, -1e9, 0.0, 5.0)), 2);
        assert_eq!(off(sent(0.0, 0.0, 0.500_06, 5.0)), 4);
        assert_eq!(off(sent(0.0, 0.0, 0.0, 0.0)), 6);
        assert_eq!(off(sent(0.0, 0.0, 0.0, -5.0)), 6);
        assert_eq!(off(sent(0.0, 0.0, 0.0, f64::NAN)), 6);
        assert_eq!(off(sent(0.0, 0.0, 0.0, 60.01)), 6);
    }

    #[test]
    fn parameter_bounds_are_sendable() {
        let min_on = |v: f64| {
            encode(
                1,
                &Command::SetParam {
                    id: ParamId::ValveMinOn,
                    value: v,
                },
            )
        };
        // 0.05 is not exact in f32 (it rounds up) but is the bound: accepted, held at 0.05.
        assert!(f64::from(0.05f32) > 0.05);
        let a = decode(&min_on(0.05), Mode::Safe, &p()).unwrap();
        assert_eq!(
            a.command,
            Command::SetParam {
                id: ParamId::ValveMinOn,
                value: 0.05
            }
        );
        assert_eq!(
            reason(&min_on(0.0501), Mode::Safe),
            Reject::Param(ParamError::OutOfBounds)
        );
    }

    #[test]
    fn responses_encode() {
        let ack = Response::Ack {
            seq: 0x1234,
            opcode: Opcode::SetMode,
        }
        .encode();
        assert_eq!(&ack[..6], &[0x06, 0x02, 1, 0, 0x34, 0x12]);
        assert_eq!(crc16(&ack[..6]), u16::from_be_bytes([ack[6], ack[7]]));
        let nak = Response::Nak(Rejection {
            seq: None,
            reason: Reject::BadCrc,
        })
        .encode();
        assert_eq!(&nak[..6], &[0x15, 3, 0, 0, 0, 0]);
    }

    #[test]
    fn decoder_refuses_repeats() {
        let mut d = CommandDecoder::new();
        let pk = encode(42, &Command::NoOp);
        assert!(d.decode(&pk, Mode::Safe, &p()).is_ok());
        assert_eq!(
            d.decode(&pk, Mode::Safe, &p()).unwrap_err().reason,
            Reject::Duplicate
        );
        assert!(
            d.decode(&encode(43, &Command::NoOp), Mode::Safe, &p())
                .is_ok()
        );
        // A refused execution frees the number for a retry.
        d.refused(43);
        assert!(
            d.decode(&encode(43, &Command::NoOp), Mode::Safe, &p())
                .is_ok()
        );
        assert_eq!((d.accepted(), d.rejected()), (2, 2));
    }

    /// 20 000 cases from a fixed seed, nothing persisted: the same cases every run.
    fn seeded_runner(seed: u8) -> TestRunner {
        TestRunner::new_with_rng(
            Config {
                cases: 20_000,
                failure_persistence: None,
                ..Config::default()
            },
            TestRng::from_seed(RngAlgorithm::ChaCha, &[seed; 32]),
        )
    }

    /// Random bytes of every length 0..=40, fixed seed: the decoder never panics, anything not 16
    /// bytes is a length rejection, and anything it accepts re-encodes to the same bytes.
    #[test]
    fn random_bytes_never_panic() {
        let mut runner = seeded_runner(7);
        let params = p();
        runner
            .run(
                &(proptest::collection::vec(any::<u8>(), 0..=40), 0u8..8),
                |(bytes, mode)| {
                    let mode = Mode::from_u8(mode).unwrap();
                    match decode(&bytes, mode, &params) {
                        Ok(a) => {
                            prop_assert_eq!(bytes.len(), PACKET_LEN);
                            // Accepted packets are canonical except for f32 payload bits that
                            // decode to the same value; re-decoding the re-encoding agrees.
                            let again = decode(&encode(a.seq, &a.command), mode, &params);
                            prop_assert_eq!(again, Ok(a));
                        }
                        Err(r) => match bytes.len() {
                            n if n < PACKET_LEN => {
                                prop_assert_eq!(r.reason, Reject::TooShort { len: n })
                            }
                            n if n > PACKET_LEN => {
                                prop_assert_eq!(r.reason, Reject::TooLong { len: n })
                            }
                            _ => {}
                        },
                    }
                    Ok(())
                },
            )
            .unwrap();
        // Random 16-byte packets with a valid CRC exercise the later checks.
        let mut runner = seeded_runner(11);
        runner
            .run(
                &(0u8..12, any::<u16>(), any::<[u8; ARGS_LEN]>(), 0u8..8),
                |(op, seq, args, mode)| {
                    let mode = Mode::from_u8(mode).unwrap();
                    let b = encode_raw(op, seq, args);
                    match decode(&b, mode, &params) {
                        Ok(a) => {
                            let again = decode(&encode(a.seq, &a.command), mode, &params);
                            prop_assert_eq!(again, Ok(a));
                        }
                        Err(r) => {
                            prop_assert_eq!(r.seq, Some(seq));
                            let frame_error = matches!(
                                r.reason,
                                Reject::TooShort { .. } | Reject::TooLong { .. } | Reject::BadCrc
                            );
                            prop_assert!(!frame_error, "frame error on a well-framed packet");
                        }
                    }
                    Ok(())
                },
            )
            .unwrap();
        // Object moves around their limits: accepted exactly when every field is in range (else
        // the first field out of range is named), and an accepted one re-encodes to its bytes.
        let mut runner = seeded_runner(13);
        runner
            .run(
                &(
                    -1600i16..=1600,
                    -1600i16..=1600,
                    -5100i16..=5100,
                    50u16..=6100,
                    0u8..8,
                ),
                |(dx, dy, th, dur, mode)| {
                    let mode = Mode::from_u8(mode).unwrap();
                    let mut a = [0u8; ARGS_LEN];
                    a[0..2].copy_from_slice(&dx.to_le_bytes());
                    a[2..4].copy_from_slice(&dy.to_le_bytes());
                    a[4..6].copy_from_slice(&th.to_le_bytes());
                    a[6..8].copy_from_slice(&dur.to_le_bytes());
                    let b = encode_raw(Opcode::MoveObject as u8, 9, a);
                    let first_bad = [
                        (dx.abs() > 1500, 0),
                        (dy.abs() > 1500, 2),
                        (th.abs() > 5000, 4),
                        (!(100..=6000).contains(&dur), 6),
                    ]
                    .into_iter()
                    .find(|(bad, _)| *bad)
                    .map(|(_, offset)| offset);
                    let want = match first_bad {
                        Some(offset) => Err(Reject::OutOfRange { offset }),
                        None if mode != Mode::TwoArmCarry => Err(Reject::NotInMode(mode)),
                        None => Ok(()),
                    };
                    let got = decode(&b, mode, &params);
                    prop_assert_eq!(got.map(|_| ()).map_err(|r| r.reason), want);
                    if let Ok(acc) = got {
                        prop_assert_eq!(encode(acc.seq, &acc.command), b);
                    }
                    Ok(())
                },
            )
            .unwrap();
    }
}
