//! The failure codes of a refused or failed telecommand, each layer's reason in its own
//! variant, and their wire form.

use super::*;

/// One argument of one command.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct ArgRef {
    /// The command.
    pub opcode: Opcode,
    /// The argument's index in the command's table entry.
    pub index: u8,
}

impl ArgRef {
    /// The argument's dictionary entry, `None` if the command has no such argument.
    pub fn spec(&self) -> Option<&'static ArgSpec> {
        self.opcode.spec().args.get(usize::from(self.index))
    }

    /// The argument's name (`?` if the command has no such argument).
    pub fn name(&self) -> &'static str {
        self.spec().map_or("?", |a| a.name)
    }
}

/// What is wrong with an argument. The discriminant is its code on the downlink.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[repr(u8)]
pub enum ArgError {
    /// Not a known mode, parameter or flag value.
    Unknown = 1,
    /// NaN or infinite.
    NotFinite = 2,
    /// Outside its range.
    OutOfRange = 3,
}

impl ArgError {
    /// The error for its downlink code.
    pub const fn from_u8(v: u8) -> Option<ArgError> {
        match v {
            1 => Some(ArgError::Unknown),
            2 => Some(ArgError::NotFinite),
            3 => Some(ArgError::OutOfRange),
            _ => None,
        }
    }
}

/// Completes "argument `x` of set_station_point ...".
impl fmt::Display for ArgError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            ArgError::Unknown => "is not a known value",
            ArgError::NotFinite => "is not a finite number",
            ArgError::OutOfRange => "is outside its range",
        })
    }
}

impl core::error::Error for ArgError {}

/// Why a packet was rejected. [`Reject::code`] is its number on the downlink.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Reject {
    /// Fewer bytes than a telecommand or its header declares.
    TooShort {
        /// Bytes received.
        len: usize,
    },
    /// More bytes than its header declares or a telecommand carries.
    TooLong {
        /// Bytes received.
        len: usize,
    },
    /// The CRC does not match.
    BadCrc,
    /// A header field is not this link's: version, packet type, secondary header flag,
    /// sequence flags (unsegmented) or PUS version (C).
    BadHeader,
    /// No such opcode.
    UnknownOpcode(u8),
    /// An argument is unknown, not finite or out of its range.
    BadArgument {
        /// Which argument.
        arg: ArgRef,
        /// What is wrong with it.
        why: ArgError,
    },
    /// An unused argument byte is not zero.
    UnusedArgsNonZero,
    /// The parameter value was refused where it is applied.
    Param(ParamError),
    /// Not allowed in the current mode.
    NotInMode(Mode),
    /// The mode transition was refused.
    Mode(ModeReject),
    /// The source ID and sequence count of a telecommand executed recently: a repeat, not
    /// executed again.
    Duplicate {
        /// How the first one ended: `None` completed, or its failure's [`Reject::code`].
        failed: Option<u8>,
        /// The first one's packet error control (its CRC-16): which telecommand ran under this
        /// source and count, so that the ground can tell its own from another sender's.
        first: u16,
    },
    /// The argument field is shorter than the command's arguments.
    ArgsTooShort {
        /// Bytes of argument field received.
        len: u8,
    },
    /// Another application's APID.
    WrongApid(u16),
    /// A service or subtype the flight software does not serve.
    UnknownService {
        /// Service type.
        service: u8,
        /// Message subtype.
        subtype: u8,
    },
    /// The time-based schedule has no room for the activities of an insert (PUS 11,4).
    ScheduleFull,
    /// An activity's release time is not after the time the insert executes.
    ReleasePast {
        /// The activity's index in its insert.
        index: u8,
    },
    /// An activity is itself a scheduling request (PUS 11).
    Nested,
    /// No activity of this request is in the schedule (PUS 11,5).
    NotScheduled {
        /// The request's sequence count.
        seq: u16,
    },
    /// A request's count N names no items, or more than it may carry: a scheduling request's
    /// activities or requests, or the N of services 3 and 20, which the flight software takes
    /// as 1 (one structure or parameter per telecommand).
    BadCount(u8),
    /// An activity of this request is already in the schedule, or twice in one insert.
    AlreadyScheduled {
        /// The request's sequence count.
        seq: u16,
    },
    /// The activity came due while release was disabled (PUS 11,2): dropped, not executed.
    ReleaseDisabled,
    /// The uplink queue was full when the telecommand arrived (more than a slow cycle takes):
    /// dropped, not executed.
    UplinkFull,
    /// A TC(11,4) names a sub-schedule the flight software does not keep (it keeps one,
    /// number 1).
    NoSubSchedule(u8),
    /// A release time's P-field (its first octet here) names another epoch than the mission's,
    /// or a CUC layout the flight clock cannot hold.
    BadTimeCode(u8),
}

/// Length of an encoded [`Reject`] (bytes).
pub const REJECT_LEN: usize = 4;

impl Reject {
    /// The reason's code on the downlink.
    pub const fn code(&self) -> u8 {
        match self {
            Reject::TooShort { .. } => 1,
            Reject::TooLong { .. } => 2,
            Reject::BadCrc => 3,
            Reject::BadHeader => 4,
            Reject::UnknownOpcode(_) => 5,
            Reject::BadArgument { .. } => 6,
            Reject::UnusedArgsNonZero => 7,
            // 8 was an unknown parameter, now a `BadArgument` of `set_param`.
            Reject::Param(_) => 9,
            Reject::NotInMode(_) => 10,
            Reject::Mode(_) => 11,
            Reject::Duplicate { .. } => 12,
            Reject::ArgsTooShort { .. } => 13,
            Reject::WrongApid(_) => 14,
            Reject::UnknownService { .. } => 15,
            Reject::ScheduleFull => 16,
            Reject::ReleasePast { .. } => 17,
            Reject::Nested => 18,
            Reject::NotScheduled { .. } => 19,
            Reject::BadCount(_) => 20,
            Reject::AlreadyScheduled { .. } => 21,
            Reject::ReleaseDisabled => 22,
            Reject::UplinkFull => 23,
            Reject::NoSubSchedule(_) => 24,
            Reject::BadTimeCode(_) => 25,
        }
    }

    /// Downlink form, integers most significant octet first: \[0\] [`Reject::code`], \[1..4\]
    /// its detail: a length (u16, saturated) or an APID (u16), the opcode byte, (opcode,
    /// argument index, [`ArgError`] code), the mode's number, the [`ModeReject`] or
    /// [`ParamError`] code, (service, subtype), (0 completed or the failure's code, the first
    /// one's CRC as a u16) of a repeat, an activity's index, a count, or a sequence count (u16);
    /// zeros otherwise.
    pub fn encode(&self) -> [u8; REJECT_LEN] {
        let mut b = [self.code(), 0, 0, 0];
        match *self {
            Reject::TooShort { len } | Reject::TooLong { len } => {
                b[1..3].copy_from_slice(&(len.min(usize::from(u16::MAX)) as u16).to_be_bytes())
            }
            Reject::UnknownOpcode(op) => b[1] = op,
            Reject::BadArgument { arg, why } => {
                b[1] = arg.opcode as u8;
                b[2] = arg.index;
                b[3] = why as u8;
            }
            Reject::Param(e) => b[1] = e as u8,
            Reject::NotInMode(m) => b[1] = m as u8,
            Reject::Mode(r) => b[1] = r as u8,
            Reject::ArgsTooShort { len } => b[1] = len,
            Reject::WrongApid(a) => b[1..3].copy_from_slice(&a.to_be_bytes()),
            Reject::UnknownService { service, subtype } => {
                b[1] = service;
                b[2] = subtype;
            }
            Reject::Duplicate { failed, first } => {
                // Every reason's code is nonzero, so 0 says "completed".
                b[1] = failed.unwrap_or(0);
                b[2..4].copy_from_slice(&first.to_be_bytes());
            }
            Reject::ReleasePast { index } => b[1] = index,
            Reject::BadCount(n) | Reject::NoSubSchedule(n) | Reject::BadTimeCode(n) => b[1] = n,
            Reject::NotScheduled { seq } | Reject::AlreadyScheduled { seq } => {
                b[1..3].copy_from_slice(&seq.to_be_bytes())
            }
            Reject::BadCrc
            | Reject::BadHeader
            | Reject::UnusedArgsNonZero
            | Reject::ScheduleFull
            | Reject::Nested
            | Reject::ReleaseDisabled
            | Reject::UplinkFull => {}
        }
        b
    }

    /// Ground side: reads an encoded reason back; `None` if it names nothing known.
    pub fn decode(b: &[u8; REJECT_LEN]) -> Option<Reject> {
        let len = usize::from(u16::from_be_bytes([b[1], b[2]]));
        Some(match b[0] {
            1 => Reject::TooShort { len },
            2 => Reject::TooLong { len },
            3 => Reject::BadCrc,
            4 => Reject::BadHeader,
            5 => Reject::UnknownOpcode(b[1]),
            6 => {
                let arg = ArgRef {
                    opcode: Opcode::from_u8(b[1])?,
                    index: b[2],
                };
                arg.spec()?;
                Reject::BadArgument {
                    arg,
                    why: ArgError::from_u8(b[3])?,
                }
            }
            7 => Reject::UnusedArgsNonZero,
            9 => Reject::Param(ParamError::from_u8(b[1])?),
            10 => Reject::NotInMode(Mode::from_u8(b[1])?),
            11 => Reject::Mode(ModeReject::from_u8(b[1])?),
            12 => Reject::Duplicate {
                failed: (b[1] != 0).then_some(b[1]),
                first: u16::from_be_bytes([b[2], b[3]]),
            },
            13 => Reject::ArgsTooShort { len: b[1] },
            14 => Reject::WrongApid(u16::from_be_bytes([b[1], b[2]])),
            15 => Reject::UnknownService {
                service: b[1],
                subtype: b[2],
            },
            16 => Reject::ScheduleFull,
            17 => Reject::ReleasePast { index: b[1] },
            18 => Reject::Nested,
            19 => Reject::NotScheduled {
                seq: u16::from_be_bytes([b[1], b[2]]),
            },
            20 => Reject::BadCount(b[1]),
            21 => Reject::AlreadyScheduled {
                seq: u16::from_be_bytes([b[1], b[2]]),
            },
            22 => Reject::ReleaseDisabled,
            23 => Reject::UplinkFull,
            24 => Reject::NoSubSchedule(b[1]),
            25 => Reject::BadTimeCode(b[1]),
            _ => return None,
        })
    }
}

impl fmt::Display for Reject {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Reject::TooShort { len } => write!(
                f,
                "the packet of {len} bytes is shorter than a telecommand or its header declares"
            ),
            Reject::TooLong { len } => write!(
                f,
                "the packet of {len} bytes is longer than its header declares or a telecommand carries"
            ),
            Reject::BadCrc => write!(f, "the packet's CRC does not match"),
            Reject::BadHeader => write!(f, "a header field is not a PUS-C telecommand's"),
            Reject::WrongApid(a) => write!(f, "APID {a} is not the flight software's"),
            Reject::UnknownService { service, subtype } => {
                write!(f, "no telecommand of service {service},{subtype}")
            }
            Reject::UnknownOpcode(op) => write!(f, "there is no command with opcode 0x{op:02x}"),
            Reject::BadArgument { arg, why } => {
                write!(f, "argument `{}` of {} {why}", arg.name(), arg.opcode)?;
                match arg.spec().and_then(|a| a.range_text()) {
                    Some(r) if why == ArgError::OutOfRange => write!(f, " ({r})"),
                    _ => Ok(()),
                }
            }
            Reject::UnusedArgsNonZero => write!(f, "an unused argument byte is not zero"),
            Reject::Param(e) => write!(f, "the parameter was not set: {e}"),
            Reject::NotInMode(m) => write!(f, "the command is not allowed in mode {m}"),
            Reject::Mode(r) => write!(f, "the mode change was refused: {r}"),
            Reject::Duplicate {
                failed: None,
                first,
            } => write!(
                f,
                "the sequence count repeats a telecommand (CRC 0x{first:04x}) that completed; not executed again"
            ),
            Reject::Duplicate {
                failed: Some(c),
                first,
            } => write!(
                f,
                "the sequence count repeats a telecommand (CRC 0x{first:04x}) that failed (reason {c}); not executed again"
            ),
            Reject::ArgsTooShort { len } => {
                write!(
                    f,
                    "the argument field of {len} bytes is too short for the command"
                )
            }
            Reject::ScheduleFull => write!(f, "the time-based schedule has no room"),
            Reject::ReleasePast { index } => write!(
                f,
                "the release time of activity {index} is not in the future"
            ),
            Reject::Nested => write!(f, "an activity is itself a scheduling request"),
            Reject::NotScheduled { seq } => {
                write!(f, "no activity of telecommand {seq} is scheduled")
            }
            Reject::BadCount(n) => write!(f, "a count of {n} items is not allowed"),
            Reject::AlreadyScheduled { seq } => {
                write!(f, "telecommand {seq} is already scheduled")
            }
            Reject::ReleaseDisabled => write!(
                f,
                "the activity came due while release was disabled; not executed"
            ),
            Reject::UplinkFull => {
                write!(f, "the uplink queue was full when it arrived; not executed")
            }
            Reject::NoSubSchedule(n) => write!(
                f,
                "there is no sub-schedule {n} (the flight software keeps sub-schedule 1)"
            ),
            Reject::BadTimeCode(p) => write!(
                f,
                "the release time's P-field 0x{p:02x} is not CUC of the mission epoch (time code 010, at most 4+4 octets)"
            ),
        }
    }
}

impl core::error::Error for Reject {}
