//! The ground station and the radio link between it and the flight software.
//!
//! The ground knows only what comes down the link: it sends telecommands ([`fsw::pus`]), reads
//! the downlink with the flight software's dictionaries, tracks each telecommand's verification
//! (accepted, started, completed or failed, with the times the reports came down), resends one
//! not finally verified within a timeout up to a limit, and counts the gaps in the downlink's
//! sequence counts. It is the host's only reader of the downlink: what a packet told it goes on
//! as a typed [`Record`] (an event, a verification report, a housekeeping report) to the run and
//! the log, which never decode a packet themselves.
//!
//! A timeline can also go up ahead ([`GroundStation::upload`]): its commands as PUS 11,4 inserts,
//! each command with its own sequence count and release time, as many to a packet as the
//! uplink's packet limit takes. The ground tracks each scheduled command as it tracks a live one
//! (its reports come down when the flight software releases it), and an insert like any
//! telecommand: resent until verified; when it fails, so do the commands it carried.
//!
//! Each direction of the [`Link`] is a [`Channel`]: packets go out one after another at its
//! bandwidth, arrive after its latency, are lost with its loss probability, and have each bit
//! flipped with its bit-error rate (a corrupted packet then fails its CRC where it lands). The
//! random draws come from a seeded generator, so a run is repeatable.

use std::collections::{BTreeMap, VecDeque};

use fsw::cmd::{Command, Reject};
use fsw::events::Event;
use fsw::pus::{
    INSERT_MAX, Report, RequestId, SEQ_MODULO, Stage, TIMESTAMP_LEN, TimeOrigin, TmError,
    UPLINK_MAX_LEN, UplinkBytes, activity_len, decode_tm, encode_insert, encode_tc, from_cuc,
    packet_crc,
};
use fsw::time::Instant;
use fsw::tlm::{POINT_COUNT, Point};

use crate::splitmix::SplitMix64;
use crate::view::{GroundView, Housekeeping};

/// One direction of the link.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ChannelConfig {
    /// Bandwidth (bit/s).
    pub bandwidth: f64,
    /// One-way latency (s).
    pub latency: f64,
    /// Probability that a packet is lost (0..1).
    pub loss: f64,
    /// Probability that any one bit is flipped (0..1).
    pub bit_error_rate: f64,
}

impl ChannelConfig {
    /// A fast, clean channel: 1 Mbit/s, no latency, no loss, no errors.
    pub const IDEAL: ChannelConfig = ChannelConfig {
        bandwidth: 1e6,
        latency: 0.0,
        loss: 0.0,
        bit_error_rate: 0.0,
    };
}

/// SplitMix64 (the campaigns' generator): small, seeded, good enough for drawing losses and
/// bit errors.
#[derive(Clone, Copy, Debug)]
struct Rng(SplitMix64);

impl Rng {
    fn next_u64(&mut self) -> u64 {
        self.0.next_u64()
    }

    /// Uniform in [0, 1).
    fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// What a channel did with the packets given to it.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct ChannelStats {
    /// Packets sent.
    pub sent: u32,
    /// Packets lost.
    pub lost: u32,
    /// Packets delivered with at least one bit flipped.
    pub corrupted: u32,
}

/// One direction of the link, in flight.
#[derive(Clone, Debug)]
pub struct Channel {
    config: ChannelConfig,
    rng: Rng,
    busy_until: f64,
    in_flight: VecDeque<(f64, Vec<u8>)>,
    stats: ChannelStats,
    /// Sequence counts of the packets lost or corrupted (read before the damage).
    damaged: Vec<u16>,
    /// Copies of the packets sent and delivered, kept only once [`Channel::tap`] is called.
    tapped: Option<Tapped>,
}

/// What a tapped channel carried since it was last drained: (time (s), packet) as it was sent,
/// and as it arrived (after the link's loss, bit errors and latency).
#[derive(Clone, Debug, Default)]
pub struct Tapped {
    /// Packets as the sender gave them, at the time given.
    pub sent: Vec<(f64, Vec<u8>)>,
    /// Packets as they arrived, at the time they were taken.
    pub received: Vec<(f64, Vec<u8>)>,
}

impl Channel {
    /// An idle channel drawing from `seed`.
    pub fn new(config: ChannelConfig, seed: u64) -> Self {
        Self {
            config,
            rng: Rng(SplitMix64(seed)),
            busy_until: 0.0,
            in_flight: VecDeque::new(),
            stats: ChannelStats::default(),
            damaged: Vec::new(),
            tapped: None,
        }
    }

    /// Keeps a copy of every packet sent and received from now on (the radio's record).
    pub fn tap(&mut self) {
        self.tapped.get_or_insert_with(Tapped::default);
    }

    /// What was sent and received since the last call (empty unless tapped).
    pub fn take_tapped(&mut self) -> Tapped {
        self.tapped.as_mut().map(std::mem::take).unwrap_or_default()
    }

    /// Whether a packet given now would start at once (nothing still being sent).
    pub fn is_free(&self, now: f64) -> bool {
        self.busy_until <= now
    }

    /// Sends `bytes` at `now` (after what is still going out).
    pub fn send(&mut self, now: f64, bytes: &[u8]) {
        if let Some(t) = &mut self.tapped {
            t.sent.push((now, bytes.to_vec()));
        }
        let start = self.busy_until.max(now);
        self.busy_until = start + (bytes.len() * 8) as f64 / self.config.bandwidth;
        self.stats.sent += 1;
        let seq = match bytes {
            [_, _, a, b, ..] => u16::from_be_bytes([*a, *b]) & 0x3FFF,
            _ => 0,
        };
        if self.rng.uniform() < self.config.loss {
            self.stats.lost += 1;
            self.damaged.push(seq);
            return;
        }
        let mut b = bytes.to_vec();
        let mut flipped = false;
        if self.config.bit_error_rate > 0.0 {
            for byte in &mut b {
                for bit in 0..8 {
                    if self.rng.uniform() < self.config.bit_error_rate {
                        *byte ^= 1 << bit;
                        flipped = true;
                    }
                }
            }
        }
        if flipped {
            self.stats.corrupted += 1;
            self.damaged.push(seq);
        }
        self.in_flight
            .push_back((self.busy_until + self.config.latency, b));
    }

    /// The next packet that has arrived by `now`.
    pub fn receive(&mut self, now: f64) -> Option<Vec<u8>> {
        if self.in_flight.front()?.0 <= now {
            let b = self.in_flight.pop_front().map(|(_, b)| b);
            if let (Some(t), Some(b)) = (&mut self.tapped, &b) {
                t.received.push((now, b.clone()));
            }
            b
        } else {
            None
        }
    }

    /// What it did so far.
    pub fn stats(&self) -> ChannelStats {
        self.stats
    }

    /// Sequence counts of the packets it lost or corrupted, in order.
    pub fn damaged(&self) -> &[u16] {
        &self.damaged
    }
}

/// Where the ground station's telecommand packets go: straight onto a [`Channel`], or into the
/// space link's frames (the `spacelink` module's FOP-1).
pub trait Uplink {
    /// Sends `bytes` at `now` (s).
    fn send(&mut self, now: f64, bytes: &[u8]);
}

impl Uplink for Channel {
    fn send(&mut self, now: f64, bytes: &[u8]) {
        Channel::send(self, now, bytes);
    }
}

/// Both directions.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LinkConfig {
    /// Ground to flight.
    pub uplink: ChannelConfig,
    /// Flight to ground.
    pub downlink: ChannelConfig,
}

/// A telecommand and what the ground has heard of it.
#[derive(Clone, Debug, PartialEq)]
pub struct Tracked {
    /// The command; `None` for a scheduling request (an insert).
    pub command: Option<Command>,
    /// A command scheduled on board: its release time (s, flight clock) and the sequence count
    /// of the insert that carries it. Never sent alone.
    pub scheduled: Option<(f64, u16)>,
    /// Its bytes, as resent (empty for a scheduled command).
    pub bytes: UplinkBytes,
    /// Its packet error control (CRC-16, the packet's last two octets), scheduled and outside
    /// commands included: what a repeat refusal is checked against ([`Reject::Duplicate`]).
    pub crc: Option<u16>,
    /// When it was sent, and resent (s).
    pub sent: Vec<f64>,
    /// Acceptance report received (s).
    pub accepted: Option<f64>,
    /// Start report received (s).
    pub started: Option<f64>,
    /// Completion report received (s).
    pub completed: Option<f64>,
    /// A failure report received (s), and its reason.
    pub failed: Option<(f64, Reject)>,
    /// Its end was learnt from the refusal of a resend as a repeat.
    pub by_repeat: bool,
}

impl Tracked {
    fn new(
        command: Option<Command>,
        scheduled: Option<(f64, u16)>,
        bytes: UplinkBytes,
        crc: Option<u16>,
        now: f64,
    ) -> Self {
        Self {
            command,
            scheduled,
            bytes,
            crc,
            sent: vec![now],
            accepted: None,
            started: None,
            completed: None,
            failed: None,
            by_repeat: false,
        }
    }

    /// Completed or failed: nothing more to wait for.
    pub fn is_final(&self) -> bool {
        self.completed.is_some() || self.failed.is_some()
    }

    /// Whether a refusal as a repeat of the telecommand whose CRC is `first` tells how this
    /// one ended: it was sent more than once (a first that ran, its reports lost), and the one
    /// that ran on board is this one, not another sender's under the same count.
    pub fn is_repeat_of_own(&self, first: u16) -> bool {
        self.sent.len() > 1 && self.crc == Some(first)
    }
}

/// What one downlinked packet told the ground station, read with the flight software's
/// dictionaries: the records it hands to the run and the log.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Record {
    /// An event.
    Event(Event),
    /// A verification report: one step of a telecommand's trail ([`GroundStation::tracked`]
    /// holds the whole trail).
    Verification {
        /// The telecommand it is of ([`RequestId::NONE`] when the flight software could not
        /// tell).
        request: RequestId,
        /// Acceptance, start or completion.
        stage: Stage,
        /// Success, or the reason it failed.
        result: Result<(), Reject>,
        /// A refusal as a repeat of this ground's own resend
        /// ([`Tracked::is_repeat_of_own`]): it tells how the first one ended.
        own_repeat: bool,
    },
    /// A housekeeping report of a structure the dictionary knows.
    Housekeeping(Housekeeping),
}

/// The on-board time a downlinked packet carries in its secondary header, on the flight clock
/// (s), read with `origin`; 0 when the packet is too short for one or it is before the flight
/// clock's origin. Read whether or not the packet passes its CRC, for the record of the
/// packets as they arrived.
pub fn packet_time(packet: &[u8], origin: TimeOrigin) -> f64 {
    // The time field follows the primary header (6 octets) and the PUS-C TM header's first
    // 7 octets.
    packet
        .get(13..13 + TIMESTAMP_LEN)
        .and_then(|b| origin.flight(from_cuc(b)))
        .map_or(0.0, |t| t.as_secs_f64())
}

/// The ground station.
#[derive(Clone, Debug)]
pub struct GroundStation {
    next_seq: u16,
    /// Telecommands by sequence count.
    pub tracked: BTreeMap<u16, Tracked>,
    /// Resend a telecommand not finally verified after this long (s).
    pub timeout: f64,
    /// Resends at most this many times.
    pub max_resends: usize,
    last_seq: Option<u16>,
    /// Downlink packets missing from the sequence counts.
    pub gaps: u32,
    /// Downlink packets refused for their CRC.
    pub bad_crc: u32,
    /// Downlink packets refused otherwise.
    pub undecodable: u32,
    /// Refusals the flight software could not attribute to a telecommand (bad length or CRC).
    pub unattributed: u32,
    /// Verification reports of commands this ground never sent: a request number it never
    /// used, or a repeat refusal of one it sent once (what ran on board under that number was
    /// someone else's).
    pub foreign: u32,
    /// Events received.
    pub events: Vec<Event>,
    /// Each point's latest downlinked value and its time (s); `None` before one came.
    pub points: [Option<(f64, f64)>; POINT_COUNT],
    /// Housekeeping reports received.
    pub hk_reports: u32,
    /// Highest downlink sequence count received, unwrapped.
    pub highest: Option<u64>,
    wraps: u64,
    /// What the downlink has told of the flight software: modes, estimate, timing.
    pub view: GroundView,
    /// Where the flight clock sits on the mission's time scale: on-board times read back with
    /// it, release times sent with it.
    pub origin: TimeOrigin,
    /// Time reports (TM(9,2)) received.
    pub time_reports: u32,
    /// The last time report: when it reached the ground (s, simulated time) and the on-board
    /// time it carried, the pair a time correlation is fitted to.
    pub last_time_report: Option<(f64, Instant)>,
}

impl GroundStation {
    /// A station that has sent nothing; resends after `timeout` (s), at most `max_resends` times.
    pub fn new(timeout: f64, max_resends: usize) -> Self {
        Self {
            next_seq: 1,
            tracked: BTreeMap::new(),
            timeout,
            max_resends,
            last_seq: None,
            gaps: 0,
            bad_crc: 0,
            undecodable: 0,
            unattributed: 0,
            foreign: 0,
            events: Vec::new(),
            points: [None; POINT_COUNT],
            hk_reports: 0,
            highest: None,
            wraps: 0,
            view: GroundView::default(),
            origin: TimeOrigin(0),
            time_reports: 0,
            last_time_report: None,
        }
    }

    /// The same, reading on-board times with the run's `origin` (the flight software's
    /// configuration carries the same).
    pub fn with_origin(mut self, origin: TimeOrigin) -> Self {
        self.origin = origin;
        self
    }

    /// Numbers the next telecommand `seq` (modulo 2¹⁴), e.g. to leave the counts below it to
    /// another ground system on the same link.
    pub fn start_sequence_at(&mut self, seq: u16) {
        self.next_seq = seq % SEQ_MODULO;
    }

    /// Takes into its record a telecommand packet an outside ground system (Yamcs, through
    /// `fsw-sim --ground`) sent at `now`, so that its verification reports are known, not
    /// foreign. It is never resent from here: its sender keeps its own record.
    ///
    /// The same packet again is a resend. Another packet under a count already recorded is a
    /// new command under a reused count (the outside ground started a new session, as a
    /// restarted Yamcs does), and it replaces the record.
    pub fn track_outside(&mut self, now: f64, packet: &[u8]) {
        let seq = RequestId::of(packet).seq();
        let crc = packet_crc(packet);
        match self.tracked.get_mut(&seq) {
            Some(t) if t.crc == crc => t.sent.push(now),
            _ => {
                self.tracked
                    .insert(seq, Tracked::new(None, None, UplinkBytes::new(), crc, now));
            }
        }
    }

    /// Sends `cmd` at `now`; its sequence count.
    pub fn send(&mut self, now: f64, cmd: &Command, up: &mut dyn Uplink) -> u16 {
        let seq = self.next_seq;
        self.next_seq = (self.next_seq + 1) % SEQ_MODULO;
        let mut bytes = UplinkBytes::new();
        let _ = bytes.extend_from_slice(&encode_tc(seq, cmd));
        up.send(now, &bytes);
        let crc = packet_crc(&bytes);
        self.tracked
            .insert(seq, Tracked::new(Some(*cmd), None, bytes, crc, now));
        seq
    }

    fn take_seq(&mut self) -> u16 {
        let seq = self.next_seq;
        self.next_seq = (self.next_seq + 1) % SEQ_MODULO;
        seq
    }

    /// Uploads `timeline` ahead at `now`: each (release time in s on the flight clock, command)
    /// in order, as TC(11,4) inserts of as many activities as fit the uplink's packet limit
    /// ([`UPLINK_MAX_LEN`], at most [`INSERT_MAX`]). Returns each command's sequence count and
    /// the insert's that carries it, in the timeline's order.
    pub fn upload(
        &mut self,
        now: f64,
        timeline: &[(f64, Command)],
        up: &mut dyn Uplink,
    ) -> Vec<(u16, u16)> {
        let mut out = Vec::with_capacity(timeline.len());
        let mut chunk: Vec<(f64, u16, Command, fsw::pus::TcBytes)> = Vec::new();
        let mut len = 0;
        // The insert's headers, sub-schedule ID and N.
        let header = fsw::pus::TC_MIN_LEN + 2;
        let mut iter = timeline.iter().peekable();
        while let Some((t, cmd)) = iter.next() {
            let seq = self.take_seq();
            let bytes = encode_tc(seq, cmd);
            if chunk.is_empty() {
                len = header;
            }
            len += activity_len(&bytes);
            chunk.push((*t, seq, *cmd, bytes));
            let next_fits = iter.peek().is_some_and(|(_, c)| {
                let n = activity_len(&encode_tc(0, c));
                chunk.len() < INSERT_MAX && len + n <= UPLINK_MAX_LEN
            });
            if !next_fits {
                let insert = self.take_seq();
                self.send_insert(now, insert, &chunk, up);
                out.extend(chunk.iter().map(|(_, s, _, _)| (*s, insert)));
                chunk.clear();
            }
        }
        out
    }

    fn send_insert(
        &mut self,
        now: f64,
        seq: u16,
        chunk: &[(f64, u16, Command, fsw::pus::TcBytes)],
        up: &mut dyn Uplink,
    ) {
        let acts: Vec<(Instant, &[u8])> = chunk
            .iter()
            .map(|(t, _, _, b)| (release_instant(*t), &b[..]))
            .collect();
        // Chunked to fit above, so the insert is never refused for its size here.
        let bytes = encode_insert(seq, self.origin, &acts).unwrap_or_default();
        up.send(now, &bytes);
        let crc = packet_crc(&bytes);
        self.tracked
            .insert(seq, Tracked::new(None, None, bytes, crc, now));
        for (t, s, c, b) in chunk {
            self.tracked.insert(
                *s,
                Tracked::new(
                    Some(*c),
                    Some((*t, seq)),
                    UplinkBytes::new(),
                    packet_crc(b),
                    now,
                ),
            );
        }
    }

    /// Resends every telecommand not finally verified within the timeout, up to the limit.
    pub fn resend_due(&mut self, now: f64, up: &mut dyn Uplink) {
        for t in self.tracked.values_mut() {
            let last = t.sent.last().copied().unwrap_or(now);
            // A scheduled command or an outside ground's has no bytes of its own to resend.
            if !t.is_final()
                && t.scheduled.is_none()
                && !t.bytes.is_empty()
                && now - last >= self.timeout
                && t.sent.len() <= self.max_resends
            {
                up.send(now, &t.bytes);
                t.sent.push(now);
            }
        }
    }

    /// Counts `seq` into the gaps. A count ahead of the highest one (by less than half the
    /// counter's range) leaves the counts between it and the highest as gaps; one behind it is
    /// a packet that arrived out of order (the space link sends events and verification on
    /// their own virtual channel, ahead of housekeeping) and fills a gap counted before; the
    /// same count again is a duplicate.
    fn sequence(&mut self, seq: u16) {
        let Some(last) = self.last_seq else {
            self.gaps += u32::from(seq);
            self.last_seq = Some(seq);
            self.highest = Some(u64::from(seq));
            return;
        };
        let ahead = (seq + SEQ_MODULO - last) % SEQ_MODULO;
        if ahead == 0 {
            return;
        }
        if ahead < SEQ_MODULO / 2 {
            self.gaps += u32::from(ahead - 1);
            if seq < last {
                self.wraps += 1;
            }
            self.last_seq = Some(seq);
            self.highest = Some(self.wraps * u64::from(SEQ_MODULO) + u64::from(seq));
        } else {
            self.gaps = self.gaps.saturating_sub(1);
        }
    }

    /// Reads one downlinked packet at `now`: what it told, for a driver that records it, unless
    /// it did not decode (counted) or told nothing but the time or that the robot is alive.
    pub fn receive(&mut self, now: f64, bytes: &[u8]) -> Option<Record> {
        let tm = match decode_tm(bytes, self.origin) {
            Ok(tm) => tm,
            Err(TmError::BadCrc) => {
                self.bad_crc += 1;
                return None;
            }
            Err(_) => {
                self.undecodable += 1;
                return None;
            }
        };
        self.sequence(tm.seq);
        match tm.report {
            Report::Verification {
                request,
                stage,
                result,
            } => {
                let own_repeat = self.verification(now, request, stage, result);
                Some(Record::Verification {
                    request,
                    stage,
                    result,
                    own_repeat,
                })
            }
            Report::Event(e) => {
                self.view.event(e.time.as_secs_f64(), &e.args);
                self.events.push(e);
                Some(Record::Event(e))
            }
            Report::Housekeeping { sid, values } => {
                self.hk_reports += 1;
                let t = tm.time.as_secs_f64();
                let Some(hk) = Housekeeping::new(t, sid, values) else {
                    self.undecodable += 1;
                    return None;
                };
                for (p, v) in hk.structure.points.iter().zip(hk.points()) {
                    self.points[*p as usize] = Some((t, *v));
                }
                self.view.housekeeping(&hk);
                Some(Record::Housekeeping(hk))
            }
            Report::Time { obt, .. } => {
                self.time_reports += 1;
                self.last_time_report = Some((now, obt));
                None
            }
            Report::Alive | Report::Parameter { .. } => None,
        }
    }

    /// Takes one verification report into the record; whether it was a refusal as a repeat of
    /// this ground's own resend.
    fn verification(
        &mut self,
        now: f64,
        request: RequestId,
        stage: Stage,
        result: Result<(), Reject>,
    ) -> bool {
        if request == RequestId::NONE {
            self.unattributed += 1;
            return false;
        }
        let Some(t) = self.tracked.get_mut(&request.seq()) else {
            self.unattributed += 1;
            self.foreign += 1;
            return false;
        };
        let own_repeat =
            matches!(result, Err(Reject::Duplicate { first, .. }) if t.is_repeat_of_own(first));
        match (stage, result) {
            (_, Err(r @ Reject::Duplicate { .. })) if !own_repeat => {
                // Sent once, or the one that ran is not what this ground sent: the number was
                // taken on board by a command this ground did not send. Not this command's end.
                self.foreign += 1;
                t.failed.get_or_insert((now, r));
            }
            (_, Err(Reject::Duplicate { failed, first })) => {
                // The first one ran; its reports were lost. Close it as it ended.
                t.by_repeat = true;
                t.accepted.get_or_insert(now);
                t.started.get_or_insert(now);
                match failed {
                    None => {
                        t.completed.get_or_insert(now);
                    }
                    Some(_) => {
                        t.failed
                            .get_or_insert((now, Reject::Duplicate { failed, first }));
                    }
                }
            }
            (_, Err(r)) => {
                t.failed.get_or_insert((now, r));
            }
            (Stage::Accepted, Ok(())) => {
                t.accepted.get_or_insert(now);
            }
            (Stage::Started, Ok(())) => {
                t.started.get_or_insert(now);
            }
            (Stage::Completed, Ok(())) => {
                t.completed.get_or_insert(now);
            }
        }
        if let (None, Some((_, r))) = (t.command, t.failed) {
            // A failed insert: the commands it carried will not be released.
            let insert = request.seq();
            for c in self.tracked.values_mut() {
                if c.scheduled.is_some_and(|(_, i)| i == insert) {
                    c.failed.get_or_insert((now, r));
                }
            }
        }
        own_repeat
    }

    /// A point's latest downlinked value.
    pub fn point(&self, p: Point) -> Option<f64> {
        self.points[p as usize].map(|(_, v)| v)
    }
}

/// The flight-clock instant of a time in s (to the nearest nanosecond), as the timeline's.
pub fn release_instant(t: f64) -> Instant {
    Instant::from_nanos((t * 1e9).round() as u64)
}

#[cfg(test)]
mod tests {
    use super::*;
    use fsw::modes::Mode;

    /// A repeat refusal closes a command as completed only when this ground resent it and the
    /// one that ran on board is its own (the refusal's CRC); of one it sent once, or one whose
    /// count another sender's command took first, the number was taken on board by a command
    /// it never sent: counted as foreign, the command failed. A report of a number it never
    /// used is foreign too.
    #[test]
    fn a_repeat_refusal_completes_only_a_resent_command_of_its_own_and_foreign_ones_are_counted() {
        let mut ground = GroundStation::new(1.0, 4);
        let mut up = Channel::new(ChannelConfig::IDEAL, 1);
        let once = ground.send(0.0, &Command::NoOp {}, &mut up);
        let twice = ground.send(0.0, &Command::NoOp {}, &mut up);
        let taken = ground.send(0.0, &Command::NoOp {}, &mut up);
        for seq in [twice, taken] {
            ground.tracked.get_mut(&seq).unwrap().sent.push(1.0);
        }
        let id = |seq: u16| RequestId::of(&encode_tc(seq, &Command::NoOp {}));
        let crc = |seq: u16| packet_crc(&encode_tc(seq, &Command::NoOp {})).unwrap();
        let repeat = |first| {
            Err(Reject::Duplicate {
                failed: None,
                first,
            })
        };
        ground.verification(2.0, id(once), Stage::Accepted, repeat(crc(once)));
        ground.verification(2.0, id(twice), Stage::Accepted, repeat(crc(twice)));
        // Resent, yet what ran under its count was another telecommand (another CRC).
        let other = packet_crc(&encode_tc(taken, &Command::SetMode { mode: Mode::Safe })).unwrap();
        assert_ne!(other, crc(taken));
        ground.verification(2.0, id(taken), Stage::Accepted, repeat(other));
        let (a, b, c) = (
            &ground.tracked[&once],
            &ground.tracked[&twice],
            &ground.tracked[&taken],
        );
        assert!(a.completed.is_none() && a.failed.is_some() && !a.by_repeat);
        assert!(b.completed.is_some() && b.by_repeat);
        assert!(c.completed.is_none() && c.failed.is_some() && !c.by_repeat);
        assert_eq!(ground.foreign, 2);
        ground.verification(2.0, id(77), Stage::Completed, Ok(()));
        assert_eq!((ground.foreign, ground.unattributed), (3, 1));
    }

    /// An outside ground's resend (the same packet) adds to its record; another packet under a
    /// count already recorded (a new session of that ground) starts a record of its own, whose
    /// resend a repeat refusal then closes.
    #[test]
    fn an_outside_command_under_a_reused_count_is_a_new_record() {
        let mut ground = GroundStation::new(1.0, 4);
        let first = encode_tc(2, &Command::NoOp {});
        let other = encode_tc(2, &Command::SetMode { mode: Mode::Idle });
        ground.track_outside(0.0, &first);
        ground.track_outside(1.0, &first);
        assert_eq!(ground.tracked[&2].sent, [0.0, 1.0]);
        ground.track_outside(5.0, &other);
        assert_eq!(ground.tracked[&2].sent, [5.0]);
        assert_eq!(ground.tracked[&2].crc, packet_crc(&other));
        ground.track_outside(6.0, &other);
        let repeat = Err(Reject::Duplicate {
            failed: None,
            first: packet_crc(&other).unwrap(),
        });
        ground.verification(7.0, RequestId::of(&other), Stage::Accepted, repeat);
        assert!(ground.tracked[&2].completed.is_some() && ground.tracked[&2].by_repeat);
        assert_eq!(ground.foreign, 0);
    }

    /// Gaps are the counts not received, whatever the order: a late packet fills the gap it
    /// left, a duplicate counts nothing, and the counter's wrap is followed.
    #[test]
    fn gaps_count_the_missing_packets_out_of_order_and_across_the_wrap() {
        let mut g = GroundStation::new(1.0, 4);
        // 0, 1, 4 (2 and 3 missing), 2 late, 4 again, 5.
        for seq in [0, 1, 4, 2, 4, 5] {
            g.sequence(seq);
        }
        assert_eq!(g.gaps, 1);
        assert_eq!(g.highest, Some(5));
        // Up to the end of the counter and past it: 16 383 then 0 and 2 (1 missing).
        let mut g = GroundStation::new(1.0, 4);
        for seq in [SEQ_MODULO - 2, SEQ_MODULO - 1, 0, 2] {
            g.sequence(seq);
        }
        assert_eq!(g.highest, Some(u64::from(SEQ_MODULO) + 2));
        assert_eq!(g.gaps, u32::from(SEQ_MODULO - 2) + 1);
        // A late packet from before the wrap is not a wrap.
        g.sequence(SEQ_MODULO - 3);
        assert_eq!(g.highest, Some(u64::from(SEQ_MODULO) + 2));
        assert_eq!(g.gaps, u32::from(SEQ_MODULO - 2));
    }
}
