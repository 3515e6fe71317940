//! Events: severity-tagged reports in a fixed-size queue, throttled per event id.
//!
//! # Throttling rule
//!
//! Each [`EventId`] may be queued at most once per its minimum interval (see
//! [`EventId::min_interval`]): an emission less than that interval after the last one queued for the
//! same id is counted as suppressed, and the count rides on the next event of that id that is
//! queued. When the queue is full the oldest event is dropped (the newest news matters most) and a
//! drop counter is kept for telemetry.

use crate::time::{Duration, Instant};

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

macro_rules! event_ids {
    ($( $(#[$m:meta])* $name:ident = $val:expr, $interval_ms:expr; )*) => {
        /// What happened. The discriminant is the id on the downlink.
        #[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
        #[repr(u8)]
        pub enum EventId {
            $( $(#[$m])* $name = $val, )*
        }

        impl EventId {
            /// Every event id, in discriminant order.
            pub const ALL: &'static [EventId] = &[$(EventId::$name,)*];

            /// Minimum interval between two queued events of this id (ns).
            pub const fn min_interval(self) -> Duration {
                match self {
                    $( EventId::$name => Duration::from_millis($interval_ms), )*
                }
            }

            /// The id for its downlink number.
            pub const fn from_u8(v: u8) -> Option<EventId> {
                match v {
                    $( $val => Some(EventId::$name), )*
                    _ => None,
                }
            }
        }
    };
}

event_ids! {
    /// A ground command was accepted (data: opcode << 16 | sequence).
    CommandAccepted = 0, 0;
    /// A ground command was rejected (data: reason code << 16 | sequence).
    CommandRejected = 1, 100;
    /// The mode changed (data: from << 8 | to).
    ModeChanged = 2, 0;
    /// A requested transition was refused (data: reason code).
    ModeRejected = 3, 100;
    /// A parameter was set (data: parameter id).
    ParameterSet = 4, 0;
    /// A rate group's work ended after its deadline (data: group).
    Overrun = 5, 1000;
    /// A rate group lost releases (data: group << 16 | releases lost).
    CycleSlip = 6, 1000;
    /// A joint is near its limit (data: joint).
    JointLimitApproach = 7, 1000;
    /// A motor's torque stayed saturated (data: joint).
    TorqueSaturation = 8, 1000;
    /// The estimator's innovations diverged.
    EstimatorDivergence = 9, 1000;
    /// No vision packet for longer than the timeout.
    VisionLoss = 10, 1000;
    /// Tank pressure below its threshold.
    GasLow = 11, 5000;
    /// Observed base acceleration does not match the thrusters commanded.
    ThrusterAnomaly = 12, 1000;
    /// Too many cycle slips in a row.
    SlipsPersistent = 13, 1000;
    /// An FDIR monitor returned to nominal (data: monitor).
    MonitorCleared = 14, 1000;
    /// Housekeeping heartbeat.
    Heartbeat = 15, 0;
    /// A gripper's plunger reached full stroke without seating in a cup; its drive was released
    /// (data: gripper).
    GripperMiss = 16, 1000;
}

/// One queued event.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Event {
    /// What happened.
    pub id: EventId,
    /// How serious.
    pub severity: Severity,
    /// When (flight clock).
    pub time: Instant,
    /// Event-specific data (see the id's documentation).
    pub data: u32,
    /// Events of this id suppressed by the throttle since the previous one queued.
    pub suppressed: u16,
}

/// Length of an encoded [`Event`] (bytes).
pub const EVENT_LEN: usize = 18;

impl Event {
    /// Downlink form, little-endian: \[0\] id, \[1\] severity, \[2..10\] time (ns) u64,
    /// \[10..14\] data u32, \[14..16\] suppressed u16, \[16..18\] CRC-16/CCITT-FALSE of bytes
    /// 0..16, big-endian.
    pub fn encode(&self) -> [u8; EVENT_LEN] {
        let mut b = [0u8; EVENT_LEN];
        b[0] = self.id as u8;
        b[1] = self.severity as u8;
        b[2..10].copy_from_slice(&self.time.as_nanos().to_le_bytes());
        b[10..14].copy_from_slice(&self.data.to_le_bytes());
        b[14..16].copy_from_slice(&self.suppressed.to_le_bytes());
        let crc = crate::cmd::crc16(&b[..16]);
        b[16..18].copy_from_slice(&crc.to_be_bytes());
        b
    }

    /// Ground side: reads an encoded event back; `None` if the length, CRC, id or severity is
    /// wrong.
    pub fn decode(b: &[u8]) -> Option<Event> {
        if b.len() != EVENT_LEN || crate::cmd::crc16(&b[..16]) != u16::from_be_bytes([b[16], b[17]])
        {
            return None;
        }
        let severity = match b[1] {
            0 => Severity::Debug,
            1 => Severity::Info,
            2 => Severity::Warning,
            3 => Severity::Error,
            4 => Severity::Critical,
            _ => return None,
        };
        let mut t = [0u8; 8];
        t.copy_from_slice(&b[2..10]);
        Some(Event {
            id: EventId::from_u8(b[0])?,
            severity,
            time: Instant::from_nanos(u64::from_le_bytes(t)),
            data: u32::from_le_bytes([b[10], b[11], b[12], b[13]]),
            suppressed: u16::from_le_bytes([b[14], b[15]]),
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

    /// Reports event `id` at `now`, subject to the throttle.
    pub fn emit(&mut self, id: EventId, severity: Severity, now: Instant, data: u32) -> Emitted {
        let i = id as usize;
        if let Some(last) = self.last_queued[i]
            && now < last + id.min_interval()
        {
            self.suppressed[i] = self.suppressed[i].saturating_add(1);
            return Emitted::Throttled;
        }
        let ev = Event {
            id,
            severity,
            time: now,
            data,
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
mod tests {
    use super::*;

    #[test]
    fn ids_round_trip() {
        for (n, id) in EventId::ALL.iter().enumerate() {
            assert_eq!(*id as usize, n);
            assert_eq!(EventId::from_u8(*id as u8), Some(*id));
        }
        assert_eq!(EventId::from_u8(200), None);
    }

    #[test]
    fn throttle_per_id() {
        let mut log = EventLog::<8>::new();
        let t = |ms: u64| Instant::from_nanos(ms * 1_000_000);
        assert_eq!(
            log.emit(EventId::Overrun, Severity::Warning, t(0), 0),
            Emitted::Queued
        );
        // Within 1 s: suppressed, but another id is unaffected.
        assert_eq!(
            log.emit(EventId::Overrun, Severity::Warning, t(10), 0),
            Emitted::Throttled
        );
        assert_eq!(
            log.emit(EventId::Overrun, Severity::Warning, t(999), 0),
            Emitted::Throttled
        );
        assert_eq!(log.suppressed(EventId::Overrun), 2);
        assert_eq!(
            log.emit(EventId::CycleSlip, Severity::Warning, t(10), 1),
            Emitted::Queued
        );
        // After the interval it is queued again carrying the suppressed count.
        assert_eq!(
            log.emit(EventId::Overrun, Severity::Warning, t(1000), 7),
            Emitted::Queued
        );
        let evs: heapless::Vec<Event, 8> = core::iter::from_fn(|| log.pop()).collect();
        assert_eq!(evs.len(), 3);
        assert_eq!(
            (evs[2].id, evs[2].suppressed, evs[2].data),
            (EventId::Overrun, 2, 7)
        );
        assert_eq!(log.suppressed(EventId::Overrun), 0);
        // Unthrottled ids pass every time.
        for k in 0..5 {
            assert_eq!(
                log.emit(EventId::ModeChanged, Severity::Info, t(2000), k),
                Emitted::Queued
            );
        }
    }

    #[test]
    fn event_encodes() {
        let e = Event {
            id: EventId::GasLow,
            severity: Severity::Error,
            time: Instant::from_nanos(0x0102),
            data: 7,
            suppressed: 3,
        };
        let b = e.encode();
        assert_eq!(&b[..4], &[11, 3, 2, 1]);
        assert_eq!(b[10], 7);
        assert_eq!(b[14], 3);
        assert_eq!(
            crate::cmd::crc16(&b[..16]),
            u16::from_be_bytes([b[16], b[17]])
        );
    }

    #[test]
    fn full_queue_drops_oldest() {
        let mut log = EventLog::<3>::new();
        for k in 0..5u32 {
            let r = log.emit(
                EventId::Heartbeat,
                Severity::Info,
                Instant::from_nanos(u64::from(k)),
                k,
            );
            assert_eq!(
                r,
                if k < 3 {
                    Emitted::Queued
                } else {
                    Emitted::QueuedDroppedOldest
                }
            );
        }
        assert_eq!(log.len(), 3);
        assert_eq!(log.dropped(), 2);
        assert_eq!(log.emitted(), 5);
        let data: heapless::Vec<u32, 3> = log.iter().map(|e| e.data).collect();
        assert_eq!(data, [2, 3, 4]);
    }
}
