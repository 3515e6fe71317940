//! Events: the event dictionary, typed arguments, and a fixed-size queue throttled per event id.
//!
//! Every event is one entry of the table in `events!` below: its doc comment, id, name,
//! severity, minimum interval, format text and typed arguments. The table generates [`EventId`],
//! [`EventArgs`] (one variant per event, one field per argument, what the flight code emits),
//! the dictionary the ground reads ([`EventId::spec`]), the arguments' fixed-size downlink form
//! and its decoder, and the text of an event ([`EventArgs`]'s `Display`: the format text with
//! each `{argument}` replaced by its value).
//!
//! # Throttling rule
//!
//! Each [`EventId`] may be queued at most once per its minimum interval (see
//! [`EventId::min_interval`]): an emission less than that interval after the last one queued for the
//! same id is counted as suppressed, and the count rides on the next event of that id that is
//! queued. When the queue is full the oldest event is dropped (the newest news matters most) and a
//! drop counter is kept for telemetry.

use core::fmt;

use crate::base::time::{Duration, Instant};
use crate::dict::cmd::{Opcode, REJECT_LEN, Reject};
use crate::dict::mode::{Mode, ModeReject};
use crate::dict::monitor::MonitorId;
use crate::dict::params::ParamId;

const CRC16: crc::Crc<u16> = crc::Crc::<u16>::new(&crc::CRC_16_IBM_3740);

/// CRC-16/CCITT-FALSE of `bytes`, the one PUS prescribes.
fn crc16(bytes: &[u8]) -> u16 {
    CRC16.checksum(bytes)
}

/// How serious an event is.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
#[repr(u8)]
pub enum Severity {
    /// Diagnostic detail.
    Debug = 0,
    /// Normal operation (mode change, command accepted).
    Info = 1,
    /// Off-nominal but handled (command rejected, overrun).
    Warning = 2,
    /// A fault answered by degrading.
    Error = 3,
    /// A fault answered by Safe mode.
    Critical = 4,
}

impl Severity {
    /// The severity for its downlink number.
    pub const fn from_u8(v: u8) -> Option<Severity> {
        Some(match v {
            0 => Severity::Debug,
            1 => Severity::Info,
            2 => Severity::Warning,
            3 => Severity::Error,
            4 => Severity::Critical,
            _ => return None,
        })
    }
}

/// A sequence number an event refers to, if the packet got far enough to have one.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct Sequence(pub Option<u16>);

impl fmt::Display for Sequence {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.0 {
            Some(s) => write!(f, "{s}"),
            None => f.write_str("unknown"),
        }
    }
}

/// A type an event argument may have: its fixed-size downlink form and its text.
pub trait EventArg: Copy + fmt::Display {
    /// Bytes it takes.
    const WIDTH: usize;
    /// Writes it into `out` (`WIDTH` bytes), most significant octet first (PUS-C).
    fn put(self, out: &mut [u8]);
    /// Reads it back; `None` if the bytes name nothing of its type.
    fn get(b: &[u8]) -> Option<Self>;
}

fn bytes<const N: usize>(b: &[u8]) -> Option<[u8; N]> {
    b.get(..N)?.try_into().ok()
}

macro_rules! number_args {
    ($($t:ty),*) => {$(
        impl EventArg for $t {
            const WIDTH: usize = core::mem::size_of::<$t>();
            fn put(self, out: &mut [u8]) {
                let b = self.to_be_bytes();
                let n = b.len().min(out.len());
                out[..n].copy_from_slice(&b[..n]);
            }
            fn get(b: &[u8]) -> Option<Self> {
                bytes(b).map(<$t>::from_be_bytes)
            }
        }
    )*};
}

number_args!(u8, u16, u32, f32);

macro_rules! code_args {
    ($($t:ty => $from:path),*) => {$(
        impl EventArg for $t {
            const WIDTH: usize = 1;
            fn put(self, out: &mut [u8]) {
                if let Some(b) = out.first_mut() {
                    *b = self as u8;
                }
            }
            fn get(b: &[u8]) -> Option<Self> {
                $from(*b.first()?)
            }
        }
    )*};
}

code_args!(Mode => Mode::from_u8, Opcode => Opcode::from_u8, ModeReject => ModeReject::from_u8,
    MonitorId => MonitorId::from_u8);

impl EventArg for ParamId {
    const WIDTH: usize = 2;
    fn put(self, out: &mut [u8]) {
        (self as u16).put(out)
    }
    fn get(b: &[u8]) -> Option<Self> {
        ParamId::from_u16(u16::get(b)?)
    }
}

impl EventArg for Reject {
    const WIDTH: usize = REJECT_LEN;
    fn put(self, out: &mut [u8]) {
        let b = self.encode();
        let n = b.len().min(out.len());
        out[..n].copy_from_slice(&b[..n]);
    }
    fn get(b: &[u8]) -> Option<Self> {
        Reject::decode(&bytes(b)?)
    }
}

impl EventArg for Sequence {
    const WIDTH: usize = 3;
    fn put(self, out: &mut [u8]) {
        if out.len() >= 3 {
            out[0] = u8::from(self.0.is_some());
            out[1..3].copy_from_slice(&self.0.unwrap_or(0).to_be_bytes());
        }
    }
    fn get(b: &[u8]) -> Option<Self> {
        let [known, hi, lo] = bytes(b)?;
        match known {
            0 => Some(Sequence(None)),
            1 => Some(Sequence(Some(u16::from_be_bytes([hi, lo])))),
            _ => None,
        }
    }
}

/// Bytes of an event's arguments on the downlink.
pub const EVENT_ARGS_LEN: usize = 8;

/// One argument's entry in the dictionary.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct EventArgSpec {
    /// Name, as the format text writes it.
    pub name: &'static str,
    /// Its Rust type.
    pub type_name: &'static str,
    /// Bytes it takes on the downlink.
    pub width: usize,
}

/// One event's entry in the dictionary.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct EventSpec {
    /// Id.
    pub id: EventId,
    /// Name, as the ground writes it (`mode_changed`).
    pub name: &'static str,
    /// What it means (the table's doc comment).
    pub description: &'static str,
    /// How serious it is.
    pub severity: Severity,
    /// Least time between two queued events of this id.
    pub min_interval: Duration,
    /// Its text, with `{argument}` for each argument's value.
    pub format: &'static str,
    /// Its arguments, in downlink order.
    pub args: &'static [EventArgSpec],
}

impl EventSpec {
    /// Bytes its arguments take.
    pub const fn args_len(&self) -> usize {
        let mut n = 0;
        let mut i = 0;
        while i < self.args.len() {
            n += self.args[i].width;
            i += 1;
        }
        n
    }
}

/// Writes `format` with each `{name}` replaced by the value of the argument called so.
fn render(
    f: &mut fmt::Formatter<'_>,
    format: &str,
    args: &[(&str, &dyn fmt::Display)],
) -> fmt::Result {
    let mut rest = format;
    while let Some(open) = rest.find('{') {
        f.write_str(&rest[..open])?;
        let after = &rest[open + 1..];
        let Some(close) = after.find('}') else {
            return f.write_str(&rest[open..]);
        };
        let name = &after[..close];
        match args.iter().find(|(n, _)| *n == name) {
            Some((_, v)) => v.fmt(f)?,
            None => write!(f, "{{{name}}}")?,
        }
        rest = &after[close + 1..];
    }
    f.write_str(rest)
}

macro_rules! events {
    ($(
        $(#[doc = $doc:literal])*
        $name:ident = $id:literal, $text:literal, $severity:ident, $interval_ms:literal ms,
            $format:literal, { $($arg:ident: $ty:ty),* $(,)? };
    )*) => {
        /// What happened. The discriminant is the id on the downlink.
        #[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
        #[repr(u8)]
        pub enum EventId {
            $( $(#[doc = $doc])* $name = $id, )*
        }

        /// An event with its typed arguments: what the flight code emits.
        #[derive(Clone, Copy, Debug, PartialEq)]
        pub enum EventArgs {
            $( $(#[doc = $doc])* $name { $( #[doc = stringify!($arg)] $arg: $ty, )* }, )*
        }

        impl EventId {
            /// Every event id, in discriminant order.
            pub const ALL: &'static [EventId] = &[$(EventId::$name,)*];

            /// The id for its downlink number.
            pub const fn from_u8(v: u8) -> Option<EventId> {
                match v {
                    $( $id => Some(EventId::$name), )*
                    _ => None,
                }
            }

            /// Its dictionary entry.
            pub const fn spec(self) -> &'static EventSpec {
                match self {
                    $( EventId::$name => {
                        const SPEC: EventSpec = EventSpec {
                            id: EventId::$name,
                            name: $text,
                            description: concat!($($doc),*),
                            severity: Severity::$severity,
                            min_interval: Duration::from_millis($interval_ms),
                            format: $format,
                            args: &[$( EventArgSpec {
                                name: stringify!($arg),
                                type_name: stringify!($ty),
                                width: <$ty as EventArg>::WIDTH,
                            }, )*],
                        };
                        const _: () = assert!(SPEC.args_len() <= EVENT_ARGS_LEN);
                        &SPEC
                    } )*
                }
            }
        }

        impl EventArgs {
            /// Which event it is.
            pub const fn id(&self) -> EventId {
                match self {
                    $( EventArgs::$name { .. } => EventId::$name, )*
                }
            }

            /// The arguments' downlink form: each in table order, then zeros.
            #[allow(unused_assignments)]
            pub fn encode(&self) -> [u8; EVENT_ARGS_LEN] {
                #[allow(unused_mut)]
                let mut b = [0u8; EVENT_ARGS_LEN];
                #[allow(unused_mut, unused_variables)]
                let mut at = 0;
                match *self {
                    $( EventArgs::$name { $($arg),* } => {
                        $(
                            let w = <$ty as EventArg>::WIDTH;
                            if let Some(out) = b.get_mut(at..at + w) {
                                $arg.put(out);
                            }
                            at += w;
                        )*
                    } )*
                }
                b
            }

            /// Ground side: the arguments of event `id` from their downlink form.
            #[allow(unused_assignments)]
            pub fn decode(id: EventId, b: &[u8; EVENT_ARGS_LEN]) -> Option<EventArgs> {
                #[allow(unused_mut, unused_variables)]
                let mut at = 0;
                Some(match id {
                    $( EventId::$name => EventArgs::$name {
                        $( $arg: {
                            let w = <$ty as EventArg>::WIDTH;
                            let v = <$ty as EventArg>::get(b.get(at..at + w)?)?;
                            at += w;
                            v
                        }, )*
                    }, )*
                })
            }
        }

        impl fmt::Display for EventArgs {
            fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                match self {
                    $( EventArgs::$name { $($arg),* } => render(
                        f,
                        $format,
                        &[$( (stringify!($arg), $arg as &dyn fmt::Display), )*],
                    ), )*
                }
            }
        }
    };
}

events! {
    /// A ground command was accepted and executed.
    CommandAccepted = 0, "command_accepted", Info, 0 ms,
        "{opcode} accepted (sequence {seq})", { opcode: Opcode, seq: u16 };
    /// A ground command was rejected.
    CommandRejected = 1, "command_rejected", Warning, 100 ms,
        "command with sequence {seq} rejected: {reason}", { reason: Reject, seq: Sequence };
    /// The mode changed.
    ModeChanged = 2, "mode_changed", Info, 0 ms, "from {from} to {to}", { from: Mode, to: Mode };
    /// A commanded transition was refused by its guard.
    ModeRejected = 3, "mode_rejected", Warning, 100 ms,
        "mode {to} refused: {reason}", { to: Mode, reason: ModeReject };
    /// A parameter was set (the value in the parameter's unit).
    ParameterSet = 4, "parameter_set", Info, 0 ms,
        "{param} set to {value}", { param: ParamId, value: f32 };
    /// A rate group's work ended after its deadline.
    Overrun = 5, "overrun", Warning, 1000 ms,
        "rate group {group} ended after its deadline", { group: u8 };
    /// A rate group lost releases (its count of lost releases so far).
    CycleSlip = 6, "cycle_slip", Warning, 1000 ms,
        "rate group {group} has lost {lost} releases", { group: u8, lost: u32 };
    /// A joint is near its limit.
    JointLimitApproach = 7, "joint_limit_approach", Error, 1000 ms,
        "joint {joint} is near its limit", { joint: u8 };
    /// A motor's torque command stayed at the torque limit.
    TorqueSaturation = 8, "torque_saturation", Error, 1000 ms,
        "joint {joint}'s torque command stays at the limit", { joint: u8 };
    /// The estimator's position innovation diverged (m).
    EstimatorDivergence = 9, "estimator_divergence", Critical, 1000 ms,
        "the estimator diverged: position innovation {innovation} m", { innovation: f32 };
    /// No vision packet for longer than the timeout.
    VisionLoss = 10, "vision_loss", Error, 1000 ms, "no vision packet within the timeout", {};
    /// Tank pressure below its threshold (Pa).
    GasLow = 11, "gas_low", Error, 5000 ms,
        "tank pressure {pressure} Pa is below the gas-low threshold", { pressure: f32 };
    /// Observed base acceleration does not match the thrusters commanded (the difference, m/s²).
    ThrusterAnomaly = 12, "thruster_anomaly", Critical, 1000 ms,
        "the base accelerates {accel_error} m/s^2 off what the thrusters should give",
        { accel_error: f32 };
    /// Cycle slips in too many samples in a row (the slips of the last one).
    SlipsPersistent = 13, "slips_persistent", Critical, 1000 ms,
        "cycle slips persist: {slips} in the last sample", { slips: u32 };
    /// An FDIR monitor returned to nominal.
    MonitorCleared = 14, "monitor_cleared", Info, 1000 ms,
        "monitor {monitor} is nominal again", { monitor: MonitorId };
    /// Housekeeping heartbeat.
    Heartbeat = 15, "heartbeat", Debug, 0 ms, "mode {mode}", { mode: Mode };
    /// A gripper's plunger reached full stroke without seating in a cup; its drive was released.
    GripperMiss = 16, "gripper_miss", Warning, 1000 ms,
        "gripper {gripper} reached full stroke without seating; its drive was released",
        { gripper: u8 };
    /// The battery's voltage is below the brown-out limit (V).
    BatteryLow = 17, "battery_low", Critical, 1000 ms,
        "battery at {voltage} V, below the brown-out limit", { voltage: f32 };
    /// A joint's RVDT disagrees with its rate channel: judged stuck, the joint's angle is
    /// carried on from its rate (the disagreement, rad).
    RvdtStuck = 18, "rvdt_stuck", Error, 1000 ms,
        "joint {joint}'s RVDT is stuck ({residual} rad off its rate); its angle now comes from its rate",
        { joint: u8, residual: f32 };
    /// No fresh sensor frame from the I/O link for longer than the timeout (the frame's age, s).
    LinkLoss = 19, "link_loss", Critical, 1000 ms,
        "no fresh sensor frame: the last one is {age} s old", { age: f32 };
    /// A jet gives part of its thrust: judged from the acceleration residual, the allocation
    /// now counts it at its efficiency (1).
    ThrusterWeak = 20, "thruster_weak", Error, 1000 ms,
        "jet {thruster} gives {efficiency} of its thrust; the allocation now counts it so",
        { thruster: u8, efficiency: f32 };
    /// The downlink queue was full: reports were dropped (the count so far).
    DownlinkOverflow = 21, "downlink_overflow", Warning, 1000 ms,
        "the downlink queue overflowed: {dropped} reports dropped so far", { dropped: u32 };
    /// A joint's motor gives no torque (a dead amplifier): the share of its command that did not
    /// act (1); its arm is limp from now on and the other arm goes on.
    MotorDead = 22, "motor_dead", Error, 1000 ms,
        "joint {joint}'s motor gives no torque ({lost} of its command lost); arm {arm} is limp",
        { joint: u8, arm: u8, lost: f32 };
}

/// Every event's dictionary entry, in id order.
pub const SPECS: &[&EventSpec] = &{
    let mut out = [EventId::CommandAccepted.spec(); EventId::ALL.len()];
    let mut i = 0;
    while i < out.len() {
        out[i] = EventId::ALL[i].spec();
        i += 1;
    }
    out
};

impl EventId {
    /// Minimum interval between two queued events of this id.
    pub const fn min_interval(self) -> Duration {
        self.spec().min_interval
    }

    /// Its name (`mode_changed`).
    pub const fn name(self) -> &'static str {
        self.spec().name
    }

    /// How serious it is.
    pub const fn severity(self) -> Severity {
        self.spec().severity
    }

    /// The event called `name`.
    pub fn from_name(name: &str) -> Option<EventId> {
        EventId::ALL.iter().copied().find(|e| e.name() == name)
    }
}

impl fmt::Display for EventId {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// One queued event.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Event {
    /// When (flight clock).
    pub time: Instant,
    /// What happened, with its arguments.
    pub args: EventArgs,
    /// Events of this id suppressed by the throttle since the previous one queued.
    pub suppressed: u16,
}

/// Length of an encoded [`Event`] (bytes).
pub const EVENT_LEN: usize = 12 + EVENT_ARGS_LEN + 4;

/// Why a downlinked event could not be read (ground side).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum EventDecodeError {
    /// Not [`EVENT_LEN`] bytes.
    Length(usize),
    /// The CRC does not match.
    BadCrc,
    /// No event has this id.
    UnknownId(u8),
    /// The severity is not the one the dictionary gives the event.
    WrongSeverity(EventId, u8),
    /// The arguments do not decode as the event's.
    BadArguments(EventId),
}

impl fmt::Display for EventDecodeError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            EventDecodeError::Length(n) => write!(f, "an event is {EVENT_LEN} bytes, this one {n}"),
            EventDecodeError::BadCrc => write!(f, "the event's CRC does not match"),
            EventDecodeError::UnknownId(id) => write!(f, "no event has id {id}"),
            EventDecodeError::WrongSeverity(id, s) => {
                write!(f, "event {id} came with severity {s}, not its own")
            }
            EventDecodeError::BadArguments(id) => {
                write!(f, "the arguments of event {id} do not decode")
            }
        }
    }
}

impl core::error::Error for EventDecodeError {}

impl Event {
    /// Which event.
    pub const fn id(&self) -> EventId {
        self.args.id()
    }

    /// How serious (the dictionary's severity for its id).
    pub const fn severity(&self) -> Severity {
        self.id().severity()
    }

    /// The lab link's record, its own fields little-endian (the arguments in their PUS form,
    /// most significant octet first): \[0\] id, \[1\] severity, \[2..10\] time (ns) u64,
    /// \[10..18\] arguments ([`EventArgs::encode`]), \[18..20\] suppressed u16, \[20..22\] 0,
    /// \[22..24\] CRC-16/CCITT-FALSE of bytes 0..22, big-endian.
    pub fn encode(&self) -> [u8; EVENT_LEN] {
        let mut b = [0u8; EVENT_LEN];
        b[0] = self.id() as u8;
        b[1] = self.severity() as u8;
        b[2..10].copy_from_slice(&self.time.as_nanos().to_le_bytes());
        b[10..18].copy_from_slice(&self.args.encode());
        b[18..20].copy_from_slice(&self.suppressed.to_le_bytes());
        let n = EVENT_LEN - 2;
        let crc = crc16(&b[..n]);
        b[n..].copy_from_slice(&crc.to_be_bytes());
        b
    }

    /// Ground side: reads an encoded event back with the dictionary.
    pub fn decode(b: &[u8]) -> Result<Event, EventDecodeError> {
        if b.len() != EVENT_LEN {
            return Err(EventDecodeError::Length(b.len()));
        }
        let n = EVENT_LEN - 2;
        if crc16(&b[..n]) != u16::from_be_bytes([b[n], b[n + 1]]) {
            return Err(EventDecodeError::BadCrc);
        }
        let id = EventId::from_u8(b[0]).ok_or(EventDecodeError::UnknownId(b[0]))?;
        if Severity::from_u8(b[1]) != Some(id.severity()) {
            return Err(EventDecodeError::WrongSeverity(id, b[1]));
        }
        let mut t = [0u8; 8];
        t.copy_from_slice(&b[2..10]);
        let mut a = [0u8; EVENT_ARGS_LEN];
        a.copy_from_slice(&b[10..18]);
        Ok(Event {
            time: Instant::from_nanos(u64::from_le_bytes(t)),
            args: EventArgs::decode(id, &a).ok_or(EventDecodeError::BadArguments(id))?,
            suppressed: u16::from_le_bytes([b[18], b[19]]),
        })
    }
}

/// What [`EventLog::emit`] did.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Emitted {
    /// Queued.
    Queued,
    /// Queued, and the oldest event was dropped to make room.
    QueuedDroppedOldest,
    /// Suppressed by the per-id throttle.
    Throttled,
}
const ID_SLOTS: usize = 256;

/// A fixed-capacity event queue of `Q` events with a per-id throttle.
#[derive(Clone, Debug)]
pub struct EventLog<const Q: usize> {
    queue: heapless::Deque<Event, Q>,
    last_queued: [Option<Instant>; ID_SLOTS],
    suppressed: [u16; ID_SLOTS],
    dropped: u32,
    emitted: u32,
}

impl<const Q: usize> Default for EventLog<Q> {
    fn default() -> Self {
        Self::new()
    }
}

impl<const Q: usize> EventLog<Q> {
    /// An empty log.
    pub const fn new() -> Self {
        Self {
            queue: heapless::Deque::new(),
            last_queued: [None; ID_SLOTS],
            suppressed: [0; ID_SLOTS],
            dropped: 0,
            emitted: 0,
        }
    }

    /// Reports the event `args` at `now`, subject to its id's throttle.
    pub fn emit(&mut self, now: Instant, args: EventArgs) -> Emitted {
        let id = args.id();
        let i = id as usize;
        if let Some(last) = self.last_queued[i]
            && now < last + id.min_interval()
        {
            self.suppressed[i] = self.suppressed[i].saturating_add(1);
            return Emitted::Throttled;
        }
        let ev = Event {
            time: now,
            args,
            suppressed: self.suppressed[i],
        };
        self.suppressed[i] = 0;
        self.last_queued[i] = Some(now);
        self.emitted = self.emitted.wrapping_add(1);
        match self.queue.push_back(ev) {
            Ok(()) => Emitted::Queued,
            Err(ev) => {
                self.queue.pop_front();
                self.dropped = self.dropped.saturating_add(1);
                // Room was just made; a failure here is impossible, but drop rather than panic.
                let _ = self.queue.push_back(ev);
                Emitted::QueuedDroppedOldest
            }
        }
    }

    /// Takes the oldest queued event (for the downlink).
    pub fn pop(&mut self) -> Option<Event> {
        self.queue.pop_front()
    }

    /// Queued events, oldest first, without taking them.
    pub fn iter(&self) -> impl Iterator<Item = &Event> {
        self.queue.iter()
    }

    /// Events waiting.
    pub fn len(&self) -> usize {
        self.queue.len()
    }

    /// Whether no event is waiting.
    pub fn is_empty(&self) -> bool {
        self.queue.is_empty()
    }

    /// Events dropped because the queue was full.
    pub fn dropped(&self) -> u32 {
        self.dropped
    }

    /// Events queued since start (wrapping).
    pub fn emitted(&self) -> u32 {
        self.emitted
    }

    /// Events of `id` currently held back by the throttle.
    pub fn suppressed(&self, id: EventId) -> u16 {
        self.suppressed[id as usize]
    }
}

#[cfg(test)]
mod tests;
