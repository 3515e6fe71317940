//! On board: the acceptance checks of a telecommand, the scheduling requests' data, and the
//! repeat check of the decoder; the verification stages.

use super::*;

/// A telecommand that passed acceptance.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Tc {
    /// Which telecommand.
    pub request: RequestId,
    /// Who sent it: its secondary header's source ID, the destination of its reports.
    pub source: u16,
    /// The success reports it asks for.
    pub ack: Ack,
    /// What it asks.
    pub command: Command,
    /// Its packet error control (CRC-16): what tells it from another telecommand of the same
    /// source and count, in the repeat check's refusal ([`Reject::Duplicate`]).
    pub crc: u16,
}

/// A refused telecommand: which one, if it could be told, and why.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct TcRefusal {
    /// [`RequestId::NONE`] when refused before the CRC was checked.
    pub request: RequestId,
    /// Its source ID, the destination of the failure report; 0 when refused before the CRC
    /// was checked.
    pub source: u16,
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
    source: u16,
    ack: Ack,
    crc: u16,
    body: Body<'a>,
}

fn check_frame(bytes: &[u8]) -> Result<Frame<'_>, TcRefusal> {
    let n = bytes.len();
    let early = |reason| TcRefusal {
        request: RequestId::NONE,
        source: 0,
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
    // Checked above by the reader.
    let crc = super::packet_crc(bytes).unwrap_or(0);
    // The TC secondary header: version and ack flags, service, subtype, source ID.
    let source = u16::from_be_bytes([bytes[PRIMARY_LEN + 3], bytes[PRIMARY_LEN + 4]]);
    let ack = Ack(bytes[PRIMARY_LEN] & 0x0F);
    let refuse = |reason| TcRefusal {
        request,
        source,
        reason,
    };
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
            source,
            ack,
            crc,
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
        // Services 3 and 20: the count N first, one item per telecommand.
        let args = if is_counted(*op) {
            match app.split_first() {
                Some((1, args)) => args,
                Some((&n, _)) => return Err(refuse(Reject::BadCount(n))),
                None => return Err(refuse(Reject::ArgsTooShort { len: 0 })),
            }
        } else {
            app
        };
        (*op as u8, args)
    };
    if args.len() > ARGS_LEN {
        return Err(refuse(Reject::TooLong { len: n }));
    }
    Ok(Frame {
        request,
        source,
        ack,
        crc,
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
    /// When to release it: on-board time (ns of TAI since [`MISSION_EPOCH`]).
    pub release: Instant,
    /// Its telecommand's request ID.
    pub request: RequestId,
    /// Its telecommand packet: checked up to its arguments, at most [`TC_MAX_LEN`] bytes.
    pub packet: &'a [u8],
}

/// The activities of an accepted TC(11,4), in the order sent.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Activities<'a> {
    pub(super) count: usize,
    pub(super) data: &'a [u8],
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
            let (release, n) = read_cuc_pfield(rest)?.ok()?;
            let after = rest.get(n..)?;
            let len = usize::from(u16::from_be_bytes([*after.get(4)?, *after.get(5)?]));
            let (packet, next) = after.split_at_checked(len + PRIMARY_LEN + 1)?;
            rest = next;
            Some(Activity {
                release,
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

/// Checks the data of a TC(11,4): the sub-schedule, the count, then each activity (its release
/// time's P-field, its embedded packet up to its arguments, under `params`; not a scheduling
/// request).
fn check_insert<'a>(data: &'a [u8], params: &Params) -> Result<Activities<'a>, Reject> {
    let short = Reject::ArgsTooShort {
        len: data.len().min(usize::from(u8::MAX)) as u8,
    };
    let (&sub, data) = data.split_first().ok_or(short)?;
    if sub != SUB_SCHEDULE {
        return Err(Reject::NoSubSchedule(sub));
    }
    let (&n, mut rest) = data.split_first().ok_or(short)?;
    if n == 0 || usize::from(n) > INSERT_MAX {
        return Err(Reject::BadCount(n));
    }
    for _ in 0..n {
        let (_, time_len) = read_cuc_pfield(rest)
            .ok_or(short)?
            .map_err(Reject::BadTimeCode)?;
        let after = rest.get(time_len..).ok_or(short)?;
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
        /// Who sent it.
        source: u16,
        /// The success reports it asks for.
        ack: Ack,
        /// Its packet error control (CRC-16).
        crc: u16,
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

    /// Its source ID.
    pub const fn source(&self) -> u16 {
        match self {
            Accepted::Command(t) => t.source,
            Accepted::Schedule { source, .. } => *source,
        }
    }

    /// The success reports it asks for.
    pub const fn ack(&self) -> Ack {
        match self {
            Accepted::Command(t) => t.ack,
            Accepted::Schedule { ack, .. } => *ack,
        }
    }

    /// Its packet error control (CRC-16).
    pub const fn crc(&self) -> u16 {
        match self {
            Accepted::Command(t) => t.crc,
            Accepted::Schedule { crc, .. } => *crc,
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
        source: frame.source,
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
                source: frame.source,
                ack: frame.ack,
                command,
                crc: frame.crc,
            }))
        }
        Body::Schedule { subtype, data } => Ok(Accepted::Schedule {
            request: frame.request,
            source: frame.source,
            ack: frame.ack,
            crc: frame.crc,
            tc: check_schedule(subtype, data, params).map_err(refuse)?,
        }),
    }
}

/// A scheduling request where a command was expected.
fn only_command(a: Accepted<'_>, bytes: &[u8]) -> Result<Tc, TcRefusal> {
    match a {
        Accepted::Command(t) => Ok(t),
        Accepted::Schedule {
            request, source, ..
        } => Err(TcRefusal {
            request,
            source,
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

/// An executed telecommand the repeat check remembers.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
struct Seen {
    source: u16,
    seq: u16,
    /// Its packet error control, told in the refusal of a repeat.
    crc: u16,
    /// How it ended: `None` completed, or its failure's code.
    failed: Option<u8>,
}

/// The flight side's telecommand decoder: [`decode_tc`] plus the repeat check that makes a
/// resent telecommand execute once (the module's "Repeats"). The last [`SEQ_WINDOW`] executed
/// telecommands are remembered by source and sequence count with their outcome; one that comes
/// again is refused as [`Reject::Duplicate`], naming how the first one ended and its CRC, so the
/// ground can close its verification even when the first reports were lost, and only when the
/// one that ran was its own.
#[derive(Clone, Copy, Debug)]
pub struct TcDecoder {
    recent: [Option<Seen>; SEQ_WINDOW],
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
        &mut self,
        bytes: &'a [u8],
        mode: Mode,
        params: &Params,
    ) -> Result<Accepted<'a>, TcRefusal> {
        let f = check_frame(bytes)?;
        let (source, seq) = (f.source, f.request.seq());
        if seq == 0 {
            // A new session of this source: its earlier counts say nothing of this one.
            self.forget(source);
        } else if let Some(s) = self
            .recent
            .iter()
            .flatten()
            .find(|s| s.source == source && s.seq == seq)
        {
            return Err(TcRefusal {
                request: f.request,
                source,
                reason: Reject::Duplicate {
                    failed: s.failed,
                    first: s.crc,
                },
            });
        }
        check_request(&f, mode, params)
    }

    /// Forgets what the repeat check remembers of `source`.
    fn forget(&mut self, source: u16) {
        for slot in &mut self.recent {
            if slot.is_some_and(|s| s.source == source) {
                *slot = None;
            }
        }
    }

    /// Records how an accepted telecommand's execution ended (`crc`: its packet error control,
    /// [`Tc::crc`]).
    pub fn executed(
        &mut self,
        request: RequestId,
        source: u16,
        crc: u16,
        result: Result<(), Reject>,
    ) {
        if let Some(slot) = self.recent.get_mut(self.next) {
            *slot = Some(Seen {
                source,
                seq: request.seq(),
                crc,
                failed: result.err().map(|r| r.code()),
            });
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
    pub(super) const fn subtypes(self) -> (u8, u8) {
        match self {
            Stage::Accepted => (1, 2),
            Stage::Started => (3, 4),
            Stage::Completed => (7, 8),
        }
    }
}
