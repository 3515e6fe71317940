//! The ground link: telecommands up and telemetry down as CCSDS Space Packets (CCSDS 133.0-B-2)
//! with ECSS PUS-C secondary headers (ECSS-E-ST-70-41C), built and parsed with `spacepackets`.
//!
//! One APID, [`FSW_APID`], carries both directions; each direction counts its packets modulo
//! 2¹⁴ (the ground numbers its telecommands, the flight software its telemetry when a packet
//! leaves the [`Downlink`] queue), so a gap in either is a lost packet. Every packet ends in the
//! CRC-16/CCITT-FALSE PUS prescribes. Application data is most significant octet first, as
//! PUS-C's types are, in the dictionaries' own wire forms ([`crate::dict::cmd`],
//! [`crate::dict::events`], [`crate::dict::tlm`]).
//!
//! # On-board time
//!
//! Every packet's time is on-board time: TAI seconds since the mission epoch
//! [`MISSION_EPOCH`] (1970-01-01T00:00:00 TAI), CCSDS CUC 4+4 (301.0-B-4 §3.2, level 2: an
//! agency-defined epoch), implicit P-field [`OBT_PFIELD`] in the TM header. The flight
//! software's own instants count from its clock's zero; the configuration says where that zero
//! sits on the mission's scale ([`TimeOrigin`], from the scenario's epoch and the leap seconds
//! then), so a ground system dates packets, and writes release times, without the scenario.
//! Time reports (9,2) carry the same time for time correlation.
//!
//! # Headers
//!
//! A telecommand's secondary header names its source (the ground that sent it: the in-process
//! ground station is [`GROUND_SOURCE`]) and the success reports it asks for ([`Ack`]): a
//! failure is always reported, an acceptance, start or completion success only when its flag
//! is set (the flight software has no progress stage: every command completes in the slow
//! cycle that starts it). A telemetry packet's secondary header carries its destination (a
//! verification, are-you-alive or parameter report goes to the telecommand's source; the rest
//! to destination 0) and its message type counter, counted per message type and destination
//! modulo 2¹⁶, the first 0 ([`MSG_COUNTERS`] pairs at most; past them a packet carries 0).
//!
//! # Services
//!
//! | service, subtype | direction | what | data |
//! |---|---|---|---|
//! | 1,1 / 1,2 | TM | acceptance success / failure | request ID u32; failure: [`Reject::encode`] |
//! | 1,3 | TM | start of execution | request ID |
//! | 1,7 / 1,8 | TM | completion success / failure | request ID; failure: [`Reject::encode`] |
//! | 3,5 / 3,6 | TC | enable / disable housekeeping structures (`hk_enable`, `hk_disable`) | N u8 (1), the command's arguments |
//! | 3,31 | TC | change structures' collection intervals (`hk_interval`) | N u8 (1), the command's arguments |
//! | 3,25 | TM | housekeeping report | structure ID u8, its points in [`HK_STRUCTURES`] order |
//! | 5,1 … 5,4 | TM | event: informative, low, medium, high severity | event id u8, arguments, suppressed u16 |
//! | 8,1 | TC | perform a function: the robot's commands | opcode u8, the command's arguments |
//! | 9,1 | TC | set the time reports' rate (`time_report_rate`) | rate exponent u8 (0 to 15: a report every 2ⁿ slow cycles) |
//! | 9,2 | TM | CUC time report | rate exponent u8, P-field ([`OBT_PFIELD`]), on-board time CUC 4+4, time reference status u8 |
//! | 11,1 / 11,2 | TC | enable / disable the release of scheduled activities | none |
//! | 11,3 | TC | reset the schedule: delete every activity | none |
//! | 11,4 | TC | insert activities (the time-tag component) | sub-schedule ID u8 ([`SUB_SCHEDULE`]), count u8 (1 to [`INSERT_MAX`]), then per activity: release time (CUC after its explicit P-field: time code `010`, 1 to 4 coarse and 0 to 4 fine octets; ours `AF 04` and 4+4, Yamcs's `2F` and 4+3), the telecommand packet |
//! | 11,5 | TC | delete activities by request ID | count u8 (1 to [`crate::dict::capacity::SCHEDULE_CAPACITY`]), request IDs u32 |
//! | 17,1 / 17,2 | TC / TM | are-you-alive (`noop`) / its answer | none |
//! | 20,1 / 20,2 | TC / TM | report parameters (`report_param`) / their values | N u8 (1), param u16; N u8 (1), param u16, value f64 |
//! | 20,3 | TC | set parameters (`set_param`) | N u8 (1), the command's arguments |
//!
//! Services 3 and 20 put the count N before their list, as PUS-C lays them out; the flight
//! software takes one structure or parameter per telecommand, so N is 1 and any other count is
//! refused ([`Reject::BadCount`]).
//!
//! The request ID of a verification report is the first four octets of the telecommand's primary
//! header (packet ID and sequence control). A packet refused before its CRC is checked (too short,
//! too long, bad CRC) cannot be trusted to say which telecommand it was: its failure carries
//! request ID 0, which no telecommand has (the packet-type bit of a TC is 1).
//!
//! # Validation order of a telecommand ([`TcDecoder::decode`])
//!
//! length against the primary header → CRC → header fields (version, type, secondary header,
//! unsegmented, PUS-C) → APID → service and subtype (and the function's opcode, or the count N)
//! → repeated source and sequence count → the arguments ([`crate::dict::cmd::decode_args`]) →
//! allowed in the current mode.
//!
//! # Repeats
//!
//! The decoder remembers the source ID and sequence count of the last [`SEQ_WINDOW`] executed
//! telecommands; one that comes again from the same source is refused as a repeat, the refusal
//! naming how the first one ended and its CRC ([`packet_crc`]), so that a ground closes its
//! command from a repeat only when what ran was the command it sent. Sources
//! count apart, so two grounds never trip each other. A ground numbers a session's
//! telecommands from 0 (as Yamcs does after a restart): a telecommand with sequence count 0
//! starts a new session of its source, and the decoder forgets what it remembered of that
//! source before checking it. The price: a resent first telecommand of a session (count 0)
//! executes again; every later one is caught.
//!
//! A TC(11,4) is longer than any other (at most [`UPLINK_MAX_LEN`]); its own arguments are its
//! activities, each checked in order: the count → release time and packet present → the
//! embedded packet through the same checks as a live one up to its arguments (not its sequence
//! count nor the mode: those are checked when it is released) → not itself a scheduling request.
//! The first failure is the insert's acceptance failure: an embedded packet's own reason (its bad
//! CRC, its APID, its argument), or [`Reject::Nested`]. Whether its release time is still ahead
//! and the schedule has room are checked when it executes (the time-tag component's `TimeSchedule`).

use arbitrary_int::{u4, u11, u14};
pub use spacepackets::ecss::MessageTypeId;
use spacepackets::ecss::tc::{AckFlags, PusTcCreator, PusTcReader, PusTcSecondaryHeader};
use spacepackets::ecss::tm::{PusTmCreator, PusTmReader, PusTmSecondaryHeader};
use spacepackets::ecss::{CreatorConfig, PusError, PusPacket};
use spacepackets::{CcsdsPacket, PacketType, SequenceFlags, SpHeader};

use crate::base::time::Instant;
use crate::dict::cmd::{ARGS_LEN, Command, Opcode, REJECT_LEN, Reject, decode_args};
use crate::dict::events::{EVENT_ARGS_LEN, Event, EventArgs, EventId, Severity};
use crate::dict::mode::Mode;
use crate::dict::params::{ParamId, Params};
use crate::dict::tlm::Telemetry;

pub use crate::dict::hk::{HK_COUNT, HK_STRUCTURES, HkStructure};

/// The flight software's application process ID.
pub const FSW_APID: u16 = 0x065;
/// Sequence counts run modulo this.
pub const SEQ_MODULO: u16 = 1 << 14;
/// Length of the telemetry timestamp: CCSDS CUC, 4 octets of seconds and 4 of fraction, P-field
/// implicit ([`OBT_PFIELD`]; resolution 2⁻³² s, so an instant in nanoseconds comes back exact).
pub const TIMESTAMP_LEN: usize = 8;
/// The on-board time's CUC P-field (CCSDS 301.0-B-4 §3.2.2), implicit in the TM secondary header
/// and explicit before a TC(11,4)'s release time: extension `1`, time code ID `010` (level 2,
/// the agency-defined epoch [`MISSION_EPOCH`]), 4 coarse octets, 3 fine octets; second octet: no
/// more coarse, 1 more fine octet (4 in all).
pub const OBT_PFIELD: [u8; 2] = [0xAF, 0x04];
/// The mission epoch of on-board time: 1970-01-01T00:00:00 TAI. On-board time counts TAI
/// seconds from it (leap seconds included: at UTC 2017-01-01 and since, on-board seconds run
/// 37 s ahead of Unix time), as Linux's `CLOCK_TAI` and Yamcs's instants do, so Yamcs decodes
/// and encodes it with no correlation (its `CUSTOM` epoch `1970-01-01T00:00:00Z` with leap
/// seconds). Text only: the flight software learns where its clock sits on this scale from its
/// configuration ([`TimeOrigin`]).
pub const MISSION_EPOCH: &str = "1970-01-01T00:00:00 TAI";
/// Longest release time of a TC(11,4): a two-octet P-field and CUC 4+4.
pub const RELEASE_TIME_MAX_LEN: usize = 2 + TIMESTAMP_LEN;
const PRIMARY_LEN: usize = 6;
const TC_SEC_LEN: usize = 5;
const TM_SEC_LEN: usize = 7;
const CRC_LEN: usize = 2;
/// Shortest telecommand: headers and CRC, no application data (bytes).
pub const TC_MIN_LEN: usize = PRIMARY_LEN + TC_SEC_LEN + CRC_LEN;
/// Longest telecommand: a function's opcode and the longest argument field (bytes).
pub const TC_MAX_LEN: usize = TC_MIN_LEN + 1 + ARGS_LEN;
/// Activities one TC(11,4) may carry: as many of the shortest telecommand as fit
/// [`UPLINK_MAX_LEN`] with the longest release time.
pub const INSERT_MAX: usize =
    (UPLINK_MAX_LEN - TC_MIN_LEN - 2) / (RELEASE_TIME_MAX_LEN + TC_MIN_LEN);
/// Longest telecommand the uplink carries (bytes), what the TC frames are sized for: a TC(11,4)
/// (sub-schedule ID, N) of it holds three activities of the longest telecommand and release
/// time, or four of shorter ones.
pub const UPLINK_MAX_LEN: usize = 142;
const _: () = assert!(TC_MIN_LEN + 2 + 3 * (RELEASE_TIME_MAX_LEN + TC_MAX_LEN) <= UPLINK_MAX_LEN);
/// The sub-schedule a TC(11,4) inserts into: the flight software keeps one schedule, number 1
/// (what Yamcs's post-processor writes).
pub const SUB_SCHEDULE: u8 = 1;
/// Shortest telemetry packet: headers, timestamp and CRC (bytes).
pub const TM_MIN_LEN: usize = PRIMARY_LEN + TM_SEC_LEN + TIMESTAMP_LEN + CRC_LEN;
/// Longest telemetry source data (bytes): the largest housekeeping structure.
pub const TM_DATA_MAX: usize = {
    let mut max = 16;
    let mut i = 0;
    while i < HK_STRUCTURES.len() {
        let n = HK_STRUCTURES[i].data_len();
        if n > max {
            max = n;
        }
        i += 1;
    }
    max
};
/// Longest telemetry packet (bytes).
pub const TM_MAX_LEN: usize = TM_MIN_LEN + TM_DATA_MAX;

/// Service type numbers.
pub mod service {
    /// Request verification.
    pub const VERIFICATION: u8 = 1;
    /// Housekeeping.
    pub const HOUSEKEEPING: u8 = 3;
    /// Time management.
    pub const TIME: u8 = 9;
    /// Event reporting.
    pub const EVENT: u8 = 5;
    /// Function management.
    pub const FUNCTION: u8 = 8;
    /// Test (are-you-alive).
    pub const TEST: u8 = 17;
    /// On-board parameter management.
    pub const PARAMETER: u8 = 20;
    /// Time-based scheduling.
    pub const SCHEDULING: u8 = 11;
}

/// The PUS message type that carries a command of the dictionary.
pub const fn tc_type(op: Opcode) -> MessageTypeId {
    let (service, subtype) = op.spec().pus;
    MessageTypeId::new(service, subtype)
}

/// Whether the command travels as a PUS 8 function (its opcode first in the application data).
pub const fn is_function(op: Opcode) -> bool {
    tc_type(op).type_id == service::FUNCTION
}

/// Whether the command's application data starts with the count N (services 3 and 20).
pub const fn is_counted(op: Opcode) -> bool {
    let t = tc_type(op).type_id;
    t == service::HOUSEKEEPING || t == service::PARAMETER
}

/// The source ID of the in-process ground station (and the scenario's timeline).
pub const GROUND_SOURCE: u16 = 1;

/// A telecommand's acknowledgement flags (ECSS-E-ST-70-41C 5.3.1, the TC secondary header's
/// 4 bits): which success reports of its verification the ground asks for. Failures are
/// reported whatever they say.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct Ack(pub u8);

impl Ack {
    /// No success report.
    pub const NONE: Ack = Ack(0);
    /// Every stage the flight software reports: acceptance, start and completion (`1101`).
    pub const STAGES: Ack = Ack(0b1101);
    /// Every flag, progress too (`1111`).
    pub const ALL: Ack = Ack(0b1111);

    /// Whether the success of `stage` is to be reported.
    pub const fn wants(self, stage: Stage) -> bool {
        let bit = match stage {
            Stage::Accepted => 0b1000,
            Stage::Started => 0b0100,
            Stage::Completed => 0b0001,
        };
        self.0 & bit != 0
    }
}

/// Identifies a telecommand in its verification reports: the first four octets of its primary
/// header. 0 is no telecommand.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct RequestId(pub u32);

impl RequestId {
    /// What no telecommand is: a packet that could not be attributed.
    pub const NONE: RequestId = RequestId(0);

    /// The telecommand's sequence count.
    pub const fn seq(self) -> u16 {
        (self.0 & 0x3FFF) as u16
    }

    /// The telecommand's APID.
    pub const fn apid(self) -> u16 {
        ((self.0 >> 16) & 0x7FF) as u16
    }

    /// The request ID of the packet starting with `bytes`.
    pub fn of(bytes: &[u8]) -> RequestId {
        match bytes {
            [a, b, c, d, ..] => RequestId(u32::from_be_bytes([*a, *b, *c, *d])),
            _ => RequestId::NONE,
        }
    }
}

/// A packet's packet error control (its CRC-16, the last two octets); `None` for a packet
/// shorter than that. What a repeat refusal names the telecommand that ran by
/// ([`Reject::Duplicate`]).
pub fn packet_crc(bytes: &[u8]) -> Option<u16> {
    match bytes {
        [.., hi, lo] => Some(u16::from_be_bytes([*hi, *lo])),
        _ => None,
    }
}

/// The PUS 5 subtype of an event of severity `s`.
const fn event_subtype(s: Severity) -> u8 {
    match s {
        Severity::Debug | Severity::Info => 1,
        Severity::Warning => 2,
        Severity::Error => 3,
        Severity::Critical => 4,
    }
}

mod check;
mod decode;
mod downlink;
mod ground;

pub use check::*;
pub use decode::*;
pub use downlink::*;
pub use ground::*;

/// Where the flight clock sits on the mission's time scale: the on-board time (ns of TAI since
/// [`MISSION_EPOCH`]) of flight-clock instant 0, set at boot from the configuration. Packets
/// carry on-board time; the flight software's own instants stay on the flight clock.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub struct TimeOrigin(pub u64);

impl TimeOrigin {
    /// The on-board time of flight-clock instant `t` (saturating).
    pub const fn obt(self, t: Instant) -> Instant {
        Instant::from_nanos(self.0.saturating_add(t.as_nanos()))
    }

    /// The flight-clock instant of on-board time `obt`; `None` before the clock's zero.
    pub const fn flight(self, obt: Instant) -> Option<Instant> {
        match obt.as_nanos().checked_sub(self.0) {
            Some(ns) => Some(Instant::from_nanos(ns)),
            None => None,
        }
    }
}

/// Reads a CUC time with its explicit P-field (CCSDS 301.0-B-4 §3.2: 1 to 4 coarse octets, 0 to
/// 4 fine octets, time code ID `010`, the mission epoch) at the start of `b`: the on-board time
/// to the nearest nanosecond (a fraction of fewer octets is exact in ns only to its resolution)
/// and the octets read. `None` if `b` is too short; `Err` with the first P-field octet if it
/// names another epoch or a layout the flight clock cannot hold.
pub fn read_cuc_pfield(b: &[u8]) -> Option<Result<(Instant, usize), u8>> {
    let p1 = *b.first()?;
    let (mut coarse, mut fine) = (usize::from((p1 >> 2) & 3) + 1, usize::from(p1 & 3));
    let mut at = 1;
    if p1 & 0x80 != 0 {
        let p2 = *b.get(1)?;
        // A third P-field octet, or reserved bits, are nothing this clock has.
        if p2 & 0x83 != 0 {
            return Some(Err(p1));
        }
        coarse += usize::from((p2 >> 5) & 3);
        fine += usize::from((p2 >> 2) & 7);
        at = 2;
    }
    if (p1 >> 4) & 7 != 0b010 || coarse > 4 || fine > 4 {
        return Some(Err(p1));
    }
    let (secs, frac) = b.get(at..at + coarse + fine)?.split_at_checked(coarse)?;
    let secs = secs.iter().fold(0u64, |a, &o| (a << 8) | u64::from(o));
    // The fraction as 2⁻³² s, then to the nearest nanosecond.
    let frac = frac.iter().fold(0u64, |a, &o| (a << 8) | u64::from(o)) << (8 * (4 - fine));
    let ns = secs * 1_000_000_000 + ((frac * 1_000_000_000 + (1 << 31)) >> 32);
    Some(Ok((Instant::from_nanos(ns), at + coarse + fine)))
}

/// CUC 4+4 of on-board time `t` (seconds since [`MISSION_EPOCH`], saturating at 2³² − 1): the
/// TM timestamp, and after [`OBT_PFIELD`] a TC(11,4)'s release time.
pub fn cuc(t: Instant) -> [u8; TIMESTAMP_LEN] {
    let ns = t.as_nanos();
    let secs = (ns / 1_000_000_000).min(u64::from(u32::MAX)) as u32;
    // The fraction rounds down by less than 0.24 ns, so reading it back to the nearest
    // nanosecond gives `ns` exactly.
    let frac = (((ns % 1_000_000_000) << 32) / 1_000_000_000) as u32;
    let mut b = [0u8; TIMESTAMP_LEN];
    b[..4].copy_from_slice(&secs.to_be_bytes());
    b[4..].copy_from_slice(&frac.to_be_bytes());
    b
}

/// The on-board time a CUC 4+4 stamp names, to the nearest nanosecond.
pub fn from_cuc(b: &[u8]) -> Instant {
    let word = |at: usize| {
        let mut w = [0u8; 4];
        if let Some(s) = b.get(at..at + 4) {
            w.copy_from_slice(s);
        }
        u64::from(u32::from_be_bytes(w))
    };
    let frac_ns = (word(4) * 1_000_000_000 + (1 << 31)) >> 32;
    Instant::from_nanos(word(0) * 1_000_000_000 + frac_ns)
}

const _: () = {
    let mut i = 0;
    while i < HK_STRUCTURES.len() {
        assert!(HK_STRUCTURES[i].sid as usize == i);
        assert!(HK_STRUCTURES[i].points.len() <= MAX_HK_POINTS);
        assert!(HK_STRUCTURES[i].data_len() <= 255);
        i += 1;
    }
};

#[cfg(test)]
mod tests;
