//! The ground link: telecommands up and telemetry down as CCSDS Space Packets (CCSDS 133.0-B-2)
//! with ECSS PUS-C secondary headers (ECSS-E-ST-70-41C), built and parsed with `spacepackets`.
//!
//! One APID, [`FSW_APID`], carries both directions; each direction counts its packets modulo
//! 2¹⁴ (the ground numbers its telecommands, the flight software its telemetry when a packet
//! leaves the [`Downlink`] queue), so a gap in either is a lost packet. Every packet ends in the
//! CRC-16/CCITT-FALSE PUS prescribes. Application data is little-endian, in the dictionaries'
//! own wire forms ([`crate::dict::cmd`], [`crate::dict::events`], [`crate::dict::tlm`]).
//!
//! # Services
//!
//! | service, subtype | direction | what | data |
//! |---|---|---|---|
//! | 1,1 / 1,2 | TM | acceptance success / failure | request ID u32 BE; failure: [`Reject::encode`] |
//! | 1,3 | TM | start of execution | request ID |
//! | 1,7 / 1,8 | TM | completion success / failure | request ID; failure: [`Reject::encode`] |
//! | 3,5 / 3,6 | TC | enable / disable a housekeeping structure (`hk_enable`, `hk_disable`) | the command's arguments |
//! | 3,31 | TC | change a structure's collection interval (`hk_interval`) | the command's arguments |
//! | 3,25 | TM | housekeeping report | structure ID u8, its points in [`HK_STRUCTURES`] order |
//! | 5,1 … 5,4 | TM | event: informative, low, medium, high severity | event id u8, arguments, suppressed u16 |
//! | 8,1 | TC | perform a function: the robot's commands | opcode u8, the command's arguments |
//! | 11,1 / 11,2 | TC | enable / disable the release of scheduled activities | none |
//! | 11,3 | TC | reset the schedule: delete every activity | none |
//! | 11,4 | TC | insert activities (the time-tag component) | count u8 (1 to [`INSERT_MAX`]), then per activity: release time (CUC 4+4, as the TM timestamps), the telecommand packet |
//! | 11,5 | TC | delete activities by request ID | count u8 (1 to [`crate::dict::capacity::SCHEDULE_CAPACITY`]), request IDs u32 BE |
//! | 17,1 / 17,2 | TC / TM | are-you-alive (`noop`) / its answer | none |
//! | 20,1 / 20,2 | TC / TM | report a parameter (`report_param`) / its value | param u16; value f64 |
//! | 20,3 | TC | set a parameter (`set_param`) | the command's arguments |
//!
//! The request ID of a verification report is the first four octets of the telecommand's primary
//! header (packet ID and sequence control). A packet refused before its CRC is checked (too short,
//! too long, bad CRC) cannot be trusted to say which telecommand it was: its failure carries
//! request ID 0, which no telecommand has (the packet-type bit of a TC is 1).
//!
//! # Validation order of a telecommand ([`TcDecoder::decode`])
//!
//! length against the primary header → CRC → header fields (version, type, secondary header,
//! unsegmented, PUS-C) → APID → service and subtype (and the function's opcode) → repeated
//! sequence count → the arguments ([`crate::dict::cmd::decode_args`]) → allowed in the current mode.
//!
//! A TC(11,4) is longer than any other (at most [`UPLINK_MAX_LEN`]); its own arguments are its
//! activities, each checked in order: the count → release time and packet present → the
//! embedded packet through the same checks as a live one up to its arguments (not its sequence
//! count nor the mode: those are checked when it is released) → not itself a scheduling request.
//! The first failure is the insert's acceptance failure: an embedded packet's own reason (its bad
//! CRC, its APID, its argument), or [`Reject::Nested`]. Whether its release time is still ahead
//! and the schedule has room are checked when it executes (the time-tag component's `TimeSchedule`).

use arbitrary_int::{u11, u14};
pub use spacepackets::ecss::MessageTypeId;
use spacepackets::ecss::tc::{PusTcCreator, PusTcReader, PusTcSecondaryHeader};
use spacepackets::ecss::tm::{PusTmCreator, PusTmReader, PusTmSecondaryHeader};
use spacepackets::ecss::{CreatorConfig, PusError, PusPacket};
use spacepackets::{CcsdsPacket, PacketType, SequenceFlags, SpHeader};

use crate::base::time::Instant;
use crate::dict::cmd::{ARGS_LEN, Command, Opcode, REJECT_LEN, Reject, decode_args};
use crate::dict::events::{EVENT_ARGS_LEN, Event, EventArgs, EventId, Severity};
use crate::dict::mode::Mode;
use crate::dict::params::{ParamId, Params};
use crate::dict::tlm::Telemetry;

/// The flight software's application process ID.
pub const FSW_APID: u16 = 0x065;
/// Sequence counts run modulo this.
pub const SEQ_MODULO: u16 = 1 << 14;
/// Length of the telemetry timestamp: CCSDS CUC, 4 octets of seconds and 4 of fraction, P-field
/// implicit (resolution 2⁻³² s, so a flight instant in nanoseconds comes back exact).
pub const TIMESTAMP_LEN: usize = 8;
const PRIMARY_LEN: usize = 6;
const TC_SEC_LEN: usize = 5;
const TM_SEC_LEN: usize = 7;
const CRC_LEN: usize = 2;
/// Shortest telecommand: headers and CRC, no application data (bytes).
pub const TC_MIN_LEN: usize = PRIMARY_LEN + TC_SEC_LEN + CRC_LEN;
/// Longest telecommand: a function's opcode and the longest argument field (bytes).
pub const TC_MAX_LEN: usize = TC_MIN_LEN + 1 + ARGS_LEN;
/// Activities one TC(11,4) may carry: as many of the shortest telecommand as fit
/// [`UPLINK_MAX_LEN`].
pub const INSERT_MAX: usize = (UPLINK_MAX_LEN - TC_MIN_LEN - 1) / (TIMESTAMP_LEN + TC_MIN_LEN);
/// Longest telecommand the uplink carries (bytes): a TC(11,4) with four activities of the
/// longest telecommand.
pub const UPLINK_MAX_LEN: usize = TC_MIN_LEN + 1 + 4 * (TIMESTAMP_LEN + TC_MAX_LEN);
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
    match op {
        Opcode::NoOp => MessageTypeId::new(service::TEST, 1),
        Opcode::SetParam => MessageTypeId::new(service::PARAMETER, 3),
        Opcode::ReportParam => MessageTypeId::new(service::PARAMETER, 1),
        Opcode::HkEnable => MessageTypeId::new(service::HOUSEKEEPING, 5),
        Opcode::HkDisable => MessageTypeId::new(service::HOUSEKEEPING, 6),
        Opcode::HkInterval => MessageTypeId::new(service::HOUSEKEEPING, 31),
        _ => MessageTypeId::new(service::FUNCTION, 1),
    }
}

/// Whether the command travels as a PUS 8 function (its opcode first in the application data).
pub const fn is_function(op: Opcode) -> bool {
    tc_type(op).type_id == service::FUNCTION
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

/// A telecommand owned by the ground: its bytes (at most [`TC_MAX_LEN`]).
pub type TcBytes = heapless::Vec<u8, TC_MAX_LEN>;

/// Ground side: the telecommand for `cmd` with sequence count `seq` (taken modulo 2¹⁴).
pub fn encode_tc(seq: u16, cmd: &Command) -> TcBytes {
    let op = cmd.opcode();
    let args = cmd.encode_args();
    let n = op.spec().args_len();
    let mut app = [0u8; 1 + ARGS_LEN];
    let mut len = 0;
    if is_function(op) {
        app[0] = op as u8;
        len = 1;
    }
    app[len..len + n].copy_from_slice(&args[..n]);
    len += n;
    encode_tc_raw(FSW_APID, seq, tc_type(op), &app[..len])
}

/// Ground side, and tests: a telecommand of any APID and message type around `app_data`
/// (truncated to the longest a telecommand carries).
pub fn encode_tc_raw(apid: u16, seq: u16, msg: MessageTypeId, app_data: &[u8]) -> TcBytes {
    let app = &app_data[..app_data.len().min(TC_MAX_LEN - TC_MIN_LEN)];
    let mut out = TcBytes::new();
    let _ = out.extend_from_slice(&encode_uplink_raw(apid, seq, msg, app));
    out
}

/// A telecommand as the uplink carries it: at most [`UPLINK_MAX_LEN`] bytes.
pub type UplinkBytes = heapless::Vec<u8, UPLINK_MAX_LEN>;

/// Ground side, and tests: a telecommand of any APID and message type around `app_data`
/// (truncated to the longest the uplink carries).
pub fn encode_uplink_raw(apid: u16, seq: u16, msg: MessageTypeId, app_data: &[u8]) -> UplinkBytes {
    let app = &app_data[..app_data.len().min(UPLINK_MAX_LEN - TC_MIN_LEN)];
    let sp = SpHeader::new_for_unseg_tc(u11::new(apid & 0x7FF), u14::new(seq & 0x3FFF), 0);
    let tc = PusTcCreator::new(
        sp,
        PusTcSecondaryHeader::new_simple(msg),
        app,
        CreatorConfig::default(),
    );
    let mut buf = [0u8; UPLINK_MAX_LEN];
    let n = tc.write_to_slice(&mut buf).unwrap_or(0);
    let mut out = UplinkBytes::new();
    let _ = out.extend_from_slice(&buf[..n]);
    out
}

/// Ground side: TC(11,`subtype`) without data: 1 enable release, 2 disable release, 3 reset.
pub fn encode_schedule(seq: u16, subtype: u8) -> TcBytes {
    encode_tc_raw(
        FSW_APID,
        seq,
        MessageTypeId::new(service::SCHEDULING, subtype),
        &[],
    )
}

/// Bytes one activity takes in a TC(11,4): its release time and its packet.
pub const fn activity_len(packet: &[u8]) -> usize {
    TIMESTAMP_LEN + packet.len()
}

/// Ground side: TC(11,4) inserting `activities` (release time, telecommand packet) in order;
/// `None` when they do not fit one packet ([`INSERT_MAX`], [`UPLINK_MAX_LEN`]) or there are
/// none. The flight software checks what it carries; this only lays it out.
pub fn encode_insert(seq: u16, activities: &[(Instant, &[u8])]) -> Option<UplinkBytes> {
    if activities.is_empty() || activities.len() > INSERT_MAX {
        return None;
    }
    let mut app = heapless::Vec::<u8, { UPLINK_MAX_LEN - TC_MIN_LEN }>::new();
    app.push(activities.len() as u8).ok()?;
    for (t, p) in activities {
        app.extend_from_slice(&cuc(*t)).ok()?;
        app.extend_from_slice(p).ok()?;
    }
    Some(encode_uplink_raw(
        FSW_APID,
        seq,
        MessageTypeId::new(service::SCHEDULING, 4),
        &app,
    ))
}

/// Ground side: TC(11,5) deleting the activities of `requests`; `None` when there are none or
/// more than the schedule holds.
pub fn encode_delete(seq: u16, requests: &[RequestId]) -> Option<UplinkBytes> {
    if requests.is_empty() || requests.len() > crate::dict::capacity::SCHEDULE_CAPACITY {
        return None;
    }
    let mut app = heapless::Vec::<u8, { UPLINK_MAX_LEN - TC_MIN_LEN }>::new();
    app.push(requests.len() as u8).ok()?;
    for r in requests {
        app.extend_from_slice(&r.0.to_be_bytes()).ok()?;
    }
    Some(encode_uplink_raw(
        FSW_APID,
        seq,
        MessageTypeId::new(service::SCHEDULING, 5),
        &app,
    ))
}

/// A telecommand that passed acceptance.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Tc {
    /// Which telecommand.
    pub request: RequestId,
    /// What it asks.
    pub command: Command,
}

/// A refused telecommand: which one, if it could be told, and why.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct TcRefusal {
    /// [`RequestId::NONE`] when refused before the CRC was checked.
    pub request: RequestId,
    /// Why.
    pub reason: Reject,
}

/// What a checked frame carries.
#[derive(Clone, Copy)]
enum Body<'a> {
    /// A command of the dictionary: its opcode byte and argument field.
    Command { opcode: u8, args: &'a [u8] },
    /// A scheduling request (PUS 11): its subtype and application data.
    Schedule { subtype: u8, data: &'a [u8] },
}

/// A telecommand whose frame (length, CRC, header, APID, type) checked out.
struct Frame<'a> {
    request: RequestId,
    body: Body<'a>,
}

fn check_frame(bytes: &[u8]) -> Result<Frame<'_>, TcRefusal> {
    let n = bytes.len();
    let early = |reason| TcRefusal {
        request: RequestId::NONE,
        reason,
    };
    if n < TC_MIN_LEN {
        return Err(early(Reject::TooShort { len: n }));
    }
    let declared = usize::from(u16::from_be_bytes([bytes[4], bytes[5]])) + PRIMARY_LEN + 1;
    if n < declared {
        return Err(early(Reject::TooShort { len: n }));
    }
    if n > declared || n > UPLINK_MAX_LEN {
        return Err(early(Reject::TooLong { len: n }));
    }
    let tc = PusTcReader::new(bytes).map_err(|e| match e {
        PusError::ChecksumFailure(_) | PusError::CrcCalculationMissing => early(Reject::BadCrc),
        _ => early(Reject::TooShort { len: n }),
    })?;
    let request = RequestId::of(bytes);
    let refuse = |reason| TcRefusal { request, reason };
    if bytes[0] >> 5 != 0
        || tc.packet_type() != PacketType::Tc
        || !tc.sec_header_flag()
        || tc.sequence_flags() != SequenceFlags::Unsegmented
        || bytes[PRIMARY_LEN] >> 4 != 2
    {
        return Err(refuse(Reject::BadHeader));
    }
    let apid = tc.apid().value();
    if apid != FSW_APID {
        return Err(refuse(Reject::WrongApid(apid)));
    }
    let msg = tc.message_type_id();
    let app = tc.app_data();
    if msg.type_id == service::SCHEDULING {
        if !(1..=5).contains(&msg.subtype_id) {
            return Err(refuse(Reject::UnknownService {
                service: msg.type_id,
                subtype: msg.subtype_id,
            }));
        }
        return Ok(Frame {
            request,
            body: Body::Schedule {
                subtype: msg.subtype_id,
                data: app,
            },
        });
    }
    if app.len() > 1 + ARGS_LEN {
        return Err(early(Reject::TooLong { len: n }));
    }
    let (opcode, args) = if msg == MessageTypeId::new(service::FUNCTION, 1) {
        let (&op, args) = app
            .split_first()
            .ok_or(refuse(Reject::ArgsTooShort { len: 0 }))?;
        match Opcode::from_u8(op) {
            Some(o) if is_function(o) => (op, args),
            _ => return Err(refuse(Reject::UnknownOpcode(op))),
        }
    } else {
        let op = Opcode::ALL
            .iter()
            .find(|o| !is_function(**o) && tc_type(**o) == msg)
            .ok_or(refuse(Reject::UnknownService {
                service: msg.type_id,
                subtype: msg.subtype_id,
            }))?;
        (*op as u8, app)
    };
    if args.len() > ARGS_LEN {
        return Err(refuse(Reject::TooLong { len: n }));
    }
    Ok(Frame {
        request,
        body: Body::Command { opcode, args },
    })
}

/// A scheduling telecommand (PUS 11) that passed acceptance.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ScheduleTc<'a> {
    /// 11,1: release activities at their times.
    Enable,
    /// 11,2: release nothing; activities that come due are dropped, each reported failed.
    Disable,
    /// 11,3: delete every activity.
    Reset,
    /// 11,4: insert these.
    Insert(Activities<'a>),
    /// 11,5: delete the activities of these requests.
    Delete(Requests<'a>),
}

/// One activity of a TC(11,4).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Activity<'a> {
    /// When to release it (flight clock).
    pub release: Instant,
    /// Its telecommand's request ID.
    pub request: RequestId,
    /// Its telecommand packet: checked up to its arguments, at most [`TC_MAX_LEN`] bytes.
    pub packet: &'a [u8],
}

/// The activities of an accepted TC(11,4), in the order sent.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Activities<'a> {
    count: usize,
    data: &'a [u8],
}

impl<'a> Activities<'a> {
    /// How many (1 to [`INSERT_MAX`]).
    pub const fn len(&self) -> usize {
        self.count
    }

    /// None (never so once accepted).
    pub const fn is_empty(&self) -> bool {
        self.count == 0
    }

    /// Each in the order sent.
    pub fn iter(&self) -> impl Iterator<Item = Activity<'a>> + 'a {
        let mut rest = self.data;
        core::iter::from_fn(move || {
            let (time, after) = rest.split_at_checked(TIMESTAMP_LEN)?;
            let len = usize::from(u16::from_be_bytes([*after.get(4)?, *after.get(5)?]));
            let (packet, next) = after.split_at_checked(len + PRIMARY_LEN + 1)?;
            rest = next;
            Some(Activity {
                release: from_cuc(time),
                request: RequestId::of(packet),
                packet,
            })
        })
        .take(self.count)
    }
}

/// The request IDs of an accepted TC(11,5).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Requests<'a> {
    data: &'a [u8],
}

impl<'a> Requests<'a> {
    /// Each in the order sent.
    pub fn iter(&self) -> impl Iterator<Item = RequestId> + 'a {
        self.data.chunks_exact(4).map(RequestId::of)
    }
}

/// Checks the data of a TC(11,4): the count, then each activity (its embedded packet up to its
/// arguments, under `params`; not a scheduling request).
fn check_insert<'a>(data: &'a [u8], params: &Params) -> Result<Activities<'a>, Reject> {
    let short = Reject::ArgsTooShort {
        len: data.len().min(usize::from(u8::MAX)) as u8,
    };
    let (&n, mut rest) = data.split_first().ok_or(short)?;
    if n == 0 || usize::from(n) > INSERT_MAX {
        return Err(Reject::BadCount(n));
    }
    for _ in 0..n {
        let after = rest.get(TIMESTAMP_LEN..).ok_or(short)?;
        let header = after.get(..PRIMARY_LEN).ok_or(short)?;
        let len = usize::from(u16::from_be_bytes([header[4], header[5]])) + PRIMARY_LEN + 1;
        let (packet, next) = after.split_at_checked(len).ok_or(short)?;
        // A command's frame is at most TC_MAX_LEN bytes, which the schedule holds.
        match check_frame(packet).map_err(|r| r.reason)?.body {
            Body::Schedule { .. } => return Err(Reject::Nested),
            Body::Command { opcode, args } => {
                decode_args(opcode, args, params)?;
            }
        }
        rest = next;
    }
    if !rest.is_empty() {
        return Err(Reject::UnusedArgsNonZero);
    }
    Ok(Activities {
        count: usize::from(n),
        data: &data[1..],
    })
}

fn check_schedule<'a>(
    subtype: u8,
    data: &'a [u8],
    params: &Params,
) -> Result<ScheduleTc<'a>, Reject> {
    let short = Reject::ArgsTooShort {
        len: data.len().min(usize::from(u8::MAX)) as u8,
    };
    match subtype {
        1..=3 if !data.is_empty() => Err(Reject::UnusedArgsNonZero),
        1 => Ok(ScheduleTc::Enable),
        2 => Ok(ScheduleTc::Disable),
        3 => Ok(ScheduleTc::Reset),
        4 => check_insert(data, params).map(ScheduleTc::Insert),
        5 => {
            let (&n, ids) = data.split_first().ok_or(short)?;
            if n == 0 || usize::from(n) > crate::dict::capacity::SCHEDULE_CAPACITY {
                return Err(Reject::BadCount(n));
            }
            match ids.len().cmp(&(4 * usize::from(n))) {
                core::cmp::Ordering::Less => Err(short),
                core::cmp::Ordering::Greater => Err(Reject::UnusedArgsNonZero),
                core::cmp::Ordering::Equal => Ok(ScheduleTc::Delete(Requests { data: ids })),
            }
        }
        _ => Err(Reject::UnknownService {
            service: service::SCHEDULING,
            subtype,
        }),
    }
}

/// A telecommand that passed acceptance, of any service.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Accepted<'a> {
    /// A command of the dictionary.
    Command(Tc),
    /// A scheduling request: allowed in every mode.
    Schedule {
        /// Which telecommand.
        request: RequestId,
        /// What it asks.
        tc: ScheduleTc<'a>,
    },
}

impl Accepted<'_> {
    /// Its request ID.
    pub const fn request(&self) -> RequestId {
        match self {
            Accepted::Command(t) => t.request,
            Accepted::Schedule { request, .. } => *request,
        }
    }
}

fn check_request<'a>(
    frame: &Frame<'a>,
    mode: Mode,
    params: &Params,
) -> Result<Accepted<'a>, TcRefusal> {
    let refuse = |reason| TcRefusal {
        request: frame.request,
        reason,
    };
    match frame.body {
        Body::Command { opcode, args } => {
            let command = decode_args(opcode, args, params).map_err(refuse)?;
            if !command.allowed_in(mode) {
                return Err(refuse(Reject::NotInMode(mode)));
            }
            Ok(Accepted::Command(Tc {
                request: frame.request,
                command,
            }))
        }
        Body::Schedule { subtype, data } => Ok(Accepted::Schedule {
            request: frame.request,
            tc: check_schedule(subtype, data, params).map_err(refuse)?,
        }),
    }
}

/// A scheduling request where a command was expected.
fn only_command(a: Accepted<'_>, bytes: &[u8]) -> Result<Tc, TcRefusal> {
    match a {
        Accepted::Command(t) => Ok(t),
        Accepted::Schedule { request, .. } => Err(TcRefusal {
            request,
            reason: Reject::UnknownService {
                service: service::SCHEDULING,
                subtype: bytes.get(PRIMARY_LEN + 2).copied().unwrap_or(0),
            },
        }),
    }
}

/// Validates a command's telecommand completely except for repeats (the [`TcDecoder`]'s
/// business); a scheduling request is refused here ([`decode_request`] takes both).
pub fn decode_tc(bytes: &[u8], mode: Mode, params: &Params) -> Result<Tc, TcRefusal> {
    decode_request(bytes, mode, params).and_then(|a| only_command(a, bytes))
}

/// Validates a telecommand of any service completely except for repeats.
pub fn decode_request<'a>(
    bytes: &'a [u8],
    mode: Mode,
    params: &Params,
) -> Result<Accepted<'a>, TcRefusal> {
    check_request(&check_frame(bytes)?, mode, params)
}

/// Telecommands remembered for the repeat check.
pub const SEQ_WINDOW: usize = 32;

/// The flight side's telecommand decoder: [`decode_tc`] plus the sequence check that makes a
/// resent telecommand execute once. The last [`SEQ_WINDOW`] executed telecommands are
/// remembered with their outcome; one that comes again is refused as
/// [`Reject::Duplicate`], naming how the first one ended, so the ground can close its
/// verification even when the first reports were lost.
#[derive(Clone, Copy, Debug)]
pub struct TcDecoder {
    recent: [Option<(u16, Option<u8>)>; SEQ_WINDOW],
    next: usize,
    accepted: u32,
    rejected: u32,
}

impl Default for TcDecoder {
    fn default() -> Self {
        Self::new()
    }
}

impl TcDecoder {
    /// A decoder that has seen nothing.
    pub const fn new() -> Self {
        Self {
            recent: [None; SEQ_WINDOW],
            next: 0,
            accepted: 0,
            rejected: 0,
        }
    }

    /// Decodes and validates one command's telecommand (a scheduling request is refused:
    /// [`TcDecoder::decode_request`] takes both). Report how its execution ended with
    /// [`TcDecoder::executed`].
    pub fn decode(&mut self, bytes: &[u8], mode: Mode, params: &Params) -> Result<Tc, TcRefusal> {
        let r = self.check(bytes, mode, params);
        let r = r.and_then(|a| only_command(a, bytes));
        if r.is_err() {
            self.rejected = self.rejected.wrapping_add(1);
        }
        r
    }

    /// Decodes and validates one telecommand of any service. Report how its execution ended
    /// with [`TcDecoder::executed`].
    pub fn decode_request<'a>(
        &mut self,
        bytes: &'a [u8],
        mode: Mode,
        params: &Params,
    ) -> Result<Accepted<'a>, TcRefusal> {
        let r = self.check(bytes, mode, params);
        if r.is_err() {
            self.rejected = self.rejected.wrapping_add(1);
        }
        r
    }

    fn check<'a>(
        &self,
        bytes: &'a [u8],
        mode: Mode,
        params: &Params,
    ) -> Result<Accepted<'a>, TcRefusal> {
        check_frame(bytes).and_then(|f| {
            let seq = f.request.seq();
            if let Some((_, failed)) = self.recent.iter().flatten().find(|(s, _)| *s == seq) {
                return Err(TcRefusal {
                    request: f.request,
                    reason: Reject::Duplicate { failed: *failed },
                });
            }
            check_request(&f, mode, params)
        })
    }

    /// Records how an accepted telecommand's execution ended.
    pub fn executed(&mut self, request: RequestId, result: Result<(), Reject>) {
        if let Some(slot) = self.recent.get_mut(self.next) {
            *slot = Some((request.seq(), result.err().map(|r| r.code())));
        }
        self.next = (self.next + 1) % SEQ_WINDOW;
        match result {
            Ok(()) => self.accepted = self.accepted.wrapping_add(1),
            Err(_) => self.rejected = self.rejected.wrapping_add(1),
        }
    }

    /// Counts a packet refused before [`TcDecoder::decode`] (e.g. too long for the uplink
    /// buffer).
    pub fn note_rejected(&mut self) {
        self.rejected = self.rejected.wrapping_add(1);
    }

    /// Telecommands executed successfully.
    pub const fn accepted(&self) -> u32 {
        self.accepted
    }

    /// Telecommands refused or failed.
    pub const fn rejected(&self) -> u32 {
        self.rejected
    }
}

/// A stage of a telecommand's verification.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Stage {
    /// Acceptance (1,1 / 1,2).
    Accepted,
    /// Start of execution (1,3 / 1,4).
    Started,
    /// Completion of execution (1,7 / 1,8).
    Completed,
}

impl Stage {
    const fn subtypes(self) -> (u8, u8) {
        match self {
            Stage::Accepted => (1, 2),
            Stage::Started => (3, 4),
            Stage::Completed => (7, 8),
        }
    }
}

pub use crate::dict::hk::{HK_COUNT, HK_STRUCTURES, HkStructure};

/// Which structures are generated, and when: counted in slow cycles.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Housekeeping {
    enabled: [bool; HK_COUNT],
    interval: [u16; HK_COUNT],
    countdown: [u16; HK_COUNT],
}

impl Default for Housekeeping {
    fn default() -> Self {
        Self::new()
    }
}

impl Housekeeping {
    /// The structures' defaults.
    pub const fn new() -> Self {
        let mut enabled = [false; HK_COUNT];
        let mut interval = [1; HK_COUNT];
        let mut i = 0;
        while i < HK_COUNT {
            enabled[i] = HK_STRUCTURES[i].enabled;
            interval[i] = HK_STRUCTURES[i].interval;
            i += 1;
        }
        Self {
            enabled,
            interval,
            countdown: [0; HK_COUNT],
        }
    }

    /// Starts or stops generating structure `sid` (ignored if there is none).
    pub fn set_enabled(&mut self, sid: u8, on: bool) {
        if let Some(e) = self.enabled.get_mut(usize::from(sid)) {
            *e = on;
        }
    }

    /// Sets structure `sid`'s interval (slow cycles, at least 1); the next report is one
    /// interval from now.
    pub fn set_interval(&mut self, sid: u8, cycles: u16) {
        let i = usize::from(sid);
        if let (Some(v), Some(c)) = (self.interval.get_mut(i), self.countdown.get_mut(i)) {
            *v = cycles.max(1);
            *c = *v - 1;
        }
    }

    /// Whether structure `sid` is generated.
    pub fn enabled(&self, sid: u8) -> bool {
        self.enabled.get(usize::from(sid)).copied().unwrap_or(false)
    }

    /// Structure `sid`'s interval (slow cycles).
    pub fn interval(&self, sid: u8) -> u16 {
        self.interval.get(usize::from(sid)).copied().unwrap_or(0)
    }

    /// Advances one slow cycle; the structures due now, as a bit mask by structure ID.
    pub fn step(&mut self) -> u32 {
        let mut due = 0;
        for i in 0..HK_COUNT {
            if !self.enabled[i] {
                continue;
            }
            if self.countdown[i] == 0 {
                due |= 1 << i;
                self.countdown[i] = self.interval[i].max(1) - 1;
            } else {
                self.countdown[i] -= 1;
            }
        }
        due
    }
}

/// One report waiting for the downlink.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
struct Pending {
    service: u8,
    subtype: u8,
    time: Instant,
    len: u8,
    data: [u8; TM_DATA_MAX],
}

/// The on-board downlink queue: reports wait as source data and become packets, numbered then,
/// when the link takes them. Verification, events, pings and parameter reports (`HI` of them)
/// go before housekeeping (`LO`). A housekeeping report replaces its structure's report still
/// waiting, in its place in line (a newer one says more, and no structure is starved by the
/// others' rates); a full queue drops the newest of the urgent reports, the oldest housekeeping
/// report; every drop is counted.
#[derive(Clone, Debug)]
pub struct Downlink<const HI: usize, const LO: usize> {
    urgent: heapless::Deque<Pending, HI>,
    hk: heapless::Deque<Pending, LO>,
    seq: u16,
    dropped: u32,
}

impl<const HI: usize, const LO: usize> Default for Downlink<HI, LO> {
    fn default() -> Self {
        Self::new()
    }
}

impl<const HI: usize, const LO: usize> Downlink<HI, LO> {
    /// Empty; the first packet is number 0.
    pub const fn new() -> Self {
        Self {
            urgent: heapless::Deque::new(),
            hk: heapless::Deque::new(),
            seq: 0,
            dropped: 0,
        }
    }

    /// Queues a report of `service`, `subtype` stamped `time`; `false` if something was dropped
    /// (this report, or the oldest housekeeping report).
    pub fn push(&mut self, service: u8, subtype: u8, time: Instant, data: &[u8]) -> bool {
        let mut p = Pending {
            service,
            subtype,
            time,
            len: 0,
            data: [0; TM_DATA_MAX],
        };
        let n = data.len().min(TM_DATA_MAX);
        p.data[..n].copy_from_slice(&data[..n]);
        p.len = n as u8;
        if service == service::HOUSEKEEPING {
            // A structure has at most one report waiting: a newer one takes its place in
            // line (it says more, and a frequent structure cannot push a rare one out).
            let sid = p.data[0];
            if let Some(q) = self.hk.iter_mut().find(|q| q.data[0] == sid) {
                *q = p;
                self.dropped = self.dropped.saturating_add(1);
                return false;
            }
            let mut ok = true;
            if self.hk.is_full() {
                self.hk.pop_front();
                ok = false;
            }
            let _ = self.hk.push_back(p);
            if !ok {
                self.dropped = self.dropped.saturating_add(1);
            }
            ok
        } else if self.urgent.push_back(p).is_err() {
            self.dropped = self.dropped.saturating_add(1);
            false
        } else {
            true
        }
    }

    /// Takes the next report as a packet into `out` (at least [`TM_MAX_LEN`] bytes); its length,
    /// or `None` if nothing waits (or `out` is too short, the report then kept).
    pub fn pop_packet(&mut self, out: &mut [u8]) -> Option<usize> {
        let p = self.urgent.front().or(self.hk.front())?;
        let n = write_tm(
            out,
            self.seq,
            p.service,
            p.subtype,
            p.time,
            p.data.get(..usize::from(p.len))?,
        )?;
        if self.urgent.pop_front().is_none() {
            self.hk.pop_front();
        }
        self.seq = (self.seq + 1) % SEQ_MODULO;
        Some(n)
    }

    /// Reports waiting.
    pub fn len(&self) -> usize {
        self.urgent.len() + self.hk.len()
    }

    /// Nothing waits.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Reports dropped from a full queue since start.
    pub const fn dropped(&self) -> u32 {
        self.dropped
    }

    /// Queues a verification report.
    pub fn verification(
        &mut self,
        now: Instant,
        stage: Stage,
        request: RequestId,
        result: Result<(), Reject>,
    ) -> bool {
        let mut d = [0u8; 4 + REJECT_LEN];
        d[..4].copy_from_slice(&request.0.to_be_bytes());
        let (ok, failed) = stage.subtypes();
        match result {
            Ok(()) => self.push(service::VERIFICATION, ok, now, &d[..4]),
            Err(r) => {
                d[4..].copy_from_slice(&r.encode());
                self.push(service::VERIFICATION, failed, now, &d)
            }
        }
    }

    /// Queues an event report, its subtype from the event's severity.
    pub fn event(&mut self, e: &Event) -> bool {
        let mut d = [0u8; 1 + EVENT_ARGS_LEN + 2];
        d[0] = e.id() as u8;
        d[1..1 + EVENT_ARGS_LEN].copy_from_slice(&e.args.encode());
        d[1 + EVENT_ARGS_LEN..].copy_from_slice(&e.suppressed.to_le_bytes());
        self.push(service::EVENT, event_subtype(e.severity()), e.time, &d)
    }

    /// Queues a housekeeping report of structure `sid` from `tlm`.
    pub fn housekeeping(&mut self, now: Instant, sid: u8, tlm: &Telemetry) -> bool {
        let Some(s) = HK_STRUCTURES.get(usize::from(sid)) else {
            return true;
        };
        let mut d = [0u8; TM_DATA_MAX];
        d[0] = sid;
        let mut at = 1;
        for p in s.points {
            let k = p.spec().kind;
            if let Some(out) = d.get_mut(at..at + k.width()) {
                k.put(tlm.get(*p), out);
            }
            at += k.width();
        }
        self.push(service::HOUSEKEEPING, 25, now, &d[..at.min(TM_DATA_MAX)])
    }

    /// Queues the answer to an are-you-alive.
    pub fn alive(&mut self, now: Instant) -> bool {
        self.push(service::TEST, 2, now, &[])
    }

    /// Queues a parameter value report.
    pub fn parameter(&mut self, now: Instant, id: ParamId, value: f64) -> bool {
        let mut d = [0u8; 10];
        d[..2].copy_from_slice(&(id as u16).to_le_bytes());
        d[2..].copy_from_slice(&value.to_le_bytes());
        self.push(service::PARAMETER, 2, now, &d)
    }
}

const fn event_subtype(s: Severity) -> u8 {
    match s {
        Severity::Debug | Severity::Info => 1,
        Severity::Warning => 2,
        Severity::Error => 3,
        Severity::Critical => 4,
    }
}

/// CUC 4+4 of `t` since the flight epoch (seconds saturate at 2³² − 1): the TM timestamp, and a
/// TC(11,4)'s release time.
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

/// The instant a CUC 4+4 stamp names, to the nearest nanosecond.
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

fn write_tm(
    out: &mut [u8],
    seq: u16,
    service: u8,
    subtype: u8,
    time: Instant,
    data: &[u8],
) -> Option<usize> {
    let stamp = cuc(time);
    let sp = SpHeader::new_for_unseg_tm(u11::new(FSW_APID), u14::new(seq & 0x3FFF), 0);
    let sec = PusTmSecondaryHeader::new(MessageTypeId::new(service, subtype), 0, 0, &stamp);
    PusTmCreator::new(sp, sec, data, CreatorConfig::default())
        .write_to_slice(out)
        .ok()
}

/// What a telemetry packet reports (ground side).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Report {
    /// A stage of a telecommand's verification; `Err` for a failure with its reason.
    Verification {
        /// Which telecommand.
        request: RequestId,
        /// Which stage.
        stage: Stage,
        /// Success, or the failure's reason.
        result: Result<(), Reject>,
    },
    /// A housekeeping structure's values.
    Housekeeping {
        /// Its structure.
        sid: u8,
        /// Its points' values in structure order, as the link carries them; the rest zero.
        values: [f64; MAX_HK_POINTS],
    },
    /// An event.
    Event(Event),
    /// The answer to an are-you-alive.
    Alive,
    /// A parameter's value.
    Parameter {
        /// Which.
        param: ParamId,
        /// Its value, in its unit.
        value: f64,
    },
}

/// Most points in one housekeeping structure.
pub const MAX_HK_POINTS: usize = 16;

/// A telemetry packet read back.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Tm {
    /// Its sequence count.
    pub seq: u16,
    /// Its timestamp (flight clock).
    pub time: Instant,
    /// What it says.
    pub report: Report,
}

/// Why a telemetry packet could not be read (ground side).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TmError {
    /// Not the length its header declares, or shorter than any telemetry packet.
    Length(usize),
    /// The CRC does not match.
    BadCrc,
    /// Not a PUS-C telemetry packet of an unsegmented sequence.
    BadHeader,
    /// Another application's packet.
    WrongApid(u16),
    /// A service or subtype the flight software does not send.
    UnknownService(u8, u8),
    /// The source data do not decode with the dictionaries.
    BadData(u8, u8),
}

impl core::fmt::Display for TmError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match *self {
            TmError::Length(n) => write!(
                f,
                "a telemetry packet of {n} bytes is not the length its header declares"
            ),
            TmError::BadCrc => write!(f, "the telemetry packet's CRC does not match"),
            TmError::BadHeader => write!(f, "not a PUS-C telemetry packet"),
            TmError::WrongApid(a) => write!(f, "APID {a} is not the flight software's"),
            TmError::UnknownService(s, t) => write!(f, "no telemetry of service {s},{t}"),
            TmError::BadData(s, t) => write!(f, "the data of a {s},{t} report do not decode"),
        }
    }
}

impl core::error::Error for TmError {}

/// Ground side: reads a telemetry packet with the dictionaries.
pub fn decode_tm(bytes: &[u8]) -> Result<Tm, TmError> {
    let n = bytes.len();
    if n < TM_MIN_LEN
        || usize::from(u16::from_be_bytes([bytes[4], bytes[5]])) + PRIMARY_LEN + 1 != n
    {
        return Err(TmError::Length(n));
    }
    let tm = PusTmReader::new(bytes, TIMESTAMP_LEN).map_err(|e| match e {
        PusError::ChecksumFailure(_) => TmError::BadCrc,
        PusError::VersionNotSupported(_) => TmError::BadHeader,
        _ => TmError::Length(n),
    })?;
    if bytes[0] >> 5 != 0
        || tm.packet_type() != PacketType::Tm
        || !tm.sec_header_flag()
        || tm.sequence_flags() != SequenceFlags::Unsegmented
        || bytes[PRIMARY_LEN] >> 4 != 2
    {
        return Err(TmError::BadHeader);
    }
    let apid = tm.apid().value();
    if apid != FSW_APID {
        return Err(TmError::WrongApid(apid));
    }
    let (s, st) = (tm.service_type_id(), tm.message_subtype_id());
    let d = tm.source_data();
    let bad = TmError::BadData(s, st);
    let report = match (s, st) {
        (service::VERIFICATION, 1 | 2 | 3 | 4 | 7 | 8) => {
            let request = RequestId(u32::from_be_bytes(
                d.get(..4).ok_or(bad)?.try_into().map_err(|_| bad)?,
            ));
            let stage = match st {
                1 | 2 => Stage::Accepted,
                3 | 4 => Stage::Started,
                _ => Stage::Completed,
            };
            let result = if st % 2 == 1 {
                if d.len() != 4 {
                    return Err(bad);
                }
                Ok(())
            } else {
                let r: &[u8; REJECT_LEN] = d.get(4..).ok_or(bad)?.try_into().map_err(|_| bad)?;
                Err(Reject::decode(r).ok_or(bad)?)
            };
            Report::Verification {
                request,
                stage,
                result,
            }
        }
        (service::HOUSEKEEPING, 25) => {
            let sid = *d.first().ok_or(bad)?;
            let s = HK_STRUCTURES.get(usize::from(sid)).ok_or(bad)?;
            if d.len() != s.data_len() {
                return Err(bad);
            }
            let mut values = [0.0; MAX_HK_POINTS];
            let mut at = 1;
            for (v, p) in values.iter_mut().zip(s.points) {
                let k = p.spec().kind;
                *v = k.get(&d[at..at + k.width()]);
                at += k.width();
            }
            Report::Housekeeping { sid, values }
        }
        (service::EVENT, 1..=4) => {
            if d.len() != 1 + EVENT_ARGS_LEN + 2 {
                return Err(bad);
            }
            let id = EventId::from_u8(d[0]).ok_or(bad)?;
            if event_subtype(id.severity()) != st {
                return Err(bad);
            }
            let args: &[u8; EVENT_ARGS_LEN] =
                d[1..1 + EVENT_ARGS_LEN].try_into().map_err(|_| bad)?;
            Report::Event(Event {
                time: from_cuc(tm.timestamp()),
                args: EventArgs::decode(id, args).ok_or(bad)?,
                suppressed: u16::from_le_bytes([d[1 + EVENT_ARGS_LEN], d[2 + EVENT_ARGS_LEN]]),
            })
        }
        (service::TEST, 2) => {
            if !d.is_empty() {
                return Err(bad);
            }
            Report::Alive
        }
        (service::PARAMETER, 2) => {
            if d.len() != 10 {
                return Err(bad);
            }
            let param = ParamId::from_u16(u16::from_le_bytes([d[0], d[1]])).ok_or(bad)?;
            let mut v = [0u8; 8];
            v.copy_from_slice(&d[2..]);
            Report::Parameter {
                param,
                value: f64::from_le_bytes(v),
            }
        }
        _ => return Err(TmError::UnknownService(s, st)),
    };
    Ok(Tm {
        seq: tm.seq_count().value(),
        time: from_cuc(tm.timestamp()),
        report,
    })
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
