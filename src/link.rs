//! Where the flight software runs, seen from the plant's side: in this process (the default and
//! the fastest), in a flight computer process over a UDP or Unix datagram socket on this
//! machine, at an address given by the user, or on the emulated Cortex-M7 over a pair of FIFOs.
//!
//! Every way answers the same [`FlightComputer::tick`]: the plant time of the base tick, the
//! sensor frame (unless it was lost on the way), the telecommands the radio received since the
//! last tick and how many telemetry packets the radio takes in this one; it gives back the
//! actuator frame, the flight side's [`TickReport`] and the telemetry packets.
//! The plant owns time: the flight clock follows the stamp of each tick.

use std::io::{BufRead, BufReader, Write};
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdout, Command as Process, Stdio};
use std::time::{Duration as WallDuration, Instant as WallInstant};

use fsw::exec::FlightSoftware;
use fsw::gnc::ArlGnc;
use fsw::hw::{ACTUATOR_WIRE_LEN, ActuatorFrame, SENSOR_WIRE_LEN, SensorFrame};
use fsw::node::{
    FlightConfig, LinkKey, MAX_DOWNLINK, MAX_MESSAGE, MAX_UPLINK, MSG_DONE, MSG_READY, MSG_REPLY,
    MessageError, NoMeter, Node, RunSummary, Step, TickMessage, TickReport, Trailer, Transport,
    check_message, decode_ready, decode_reply, encode_stop,
};
use fsw::time::Instant;

// The transports, shared with the flight computer's own process (`fsw-node`).
pub use ::link::{
    ANSWER_TIMEOUT, Datagram, Endpoint, LINK_WATCHDOG, LISTENING, LinkError, Listening, Stream,
    Timed, fresh_key, io, key_text, random_u64, read_key_file, write_key_file,
};

/// In real time, how long an answer may take before its tick is given up on (the actuators
/// hold their last frame): five base ticks. An answer after the base tick but within this is
/// late.
pub const REALTIME_DEADLINE: WallDuration = WallDuration::from_millis(5);

/// The space link's key as the flight computer is given it, out of band as the laboratory
/// link's key (in process directly, down the key pipe of a process this side starts, in a
/// mode-600 file for the emulated board): the AES-256 key and the first anti-replay sequence
/// number of the flight computer's TM frames.
#[derive(Clone, Copy, PartialEq, Eq)]
pub struct SpaceKey {
    /// The AES-256 key both directions' associations use.
    pub key: [u8; fsw::node::spacelink::KEY_LEN],
    /// The first TM frame's anti-replay sequence number (above any an earlier run used with
    /// this key, so that an IV never repeats).
    pub first_arsn: u64,
}

impl core::fmt::Debug for SpaceKey {
    // The key never goes into a log.
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(f, "SpaceKey(.., first ARSN {})", self.first_arsn)
    }
}

impl SpaceKey {
    /// Its text, as [`fsw::node::spacelink::parse_space_key`] reads it: 64 hexadecimal
    /// digits, a space, the first ARSN in 16.
    pub fn text(&self) -> String {
        let mut t = key_text(&self.key);
        t.pop();
        t.push_str(&format!(" {:016x}\n", self.first_arsn));
        t
    }
}

/// What the flight side gave for one base tick.
#[derive(Clone, Debug, Default)]
pub struct TickOutput {
    /// The actuator frame and its wire form, when the flight software wrote one.
    pub actuators: Option<(ActuatorFrame, [u8; ACTUATOR_WIRE_LEN])>,
    /// The flight side's report.
    pub report: TickReport,
    /// The telemetry packets the downlink gave in the tick (no more than the grant); TM
    /// transfer frames when the link carries frames ([`FlightComputer::set_frames`]).
    pub downlink: Vec<Vec<u8>>,
}

/// A flight computer, wherever it runs.
pub trait FlightComputer {
    /// Runs one base tick at plant time `stamp` on `sensors` (the frame and its wire form;
    /// `None` when the frame was lost), after the telecommands in `uplink` (at most
    /// [`MAX_UPLINK`]), and takes up to `grant` telemetry packets (at most [`MAX_DOWNLINK`])
    /// from the downlink. `Ok(false)`: no answer by the real-time deadline
    /// ([`FlightComputer::set_deadline`]); `out` is then untouched.
    fn tick(
        &mut self,
        stamp: Instant,
        sensors: Option<(&SensorFrame, &[u8; SENSOR_WIRE_LEN])>,
        uplink: &[Vec<u8>],
        grant: u8,
        out: &mut TickOutput,
    ) -> Result<bool, LinkError>;

    /// From the next tick on, the uplink carries TC transfer frames to the flight computer's
    /// space link end and the downlink TM frames from it (`on`), or bare packets.
    fn set_frames(&mut self, on: bool);

    /// Paced by the wall clock: an answer later than `deadline` is lost to its tick (and
    /// thrown away when it comes); `None`: wait for every answer (lockstep).
    fn set_deadline(&mut self, _deadline: Option<WallDuration>) -> Result<(), LinkError> {
        Ok(())
    }

    /// Answers that came after their tick's deadline and were thrown away.
    fn discarded(&self) -> u64 {
        0
    }

    /// Messages from the flight side's address dropped: failing their MAC, session, counter or
    /// layout (forged, replayed, or altered on the way).
    fn dropped(&self) -> u64 {
        0
    }

    /// Tick messages sent.
    fn sent(&self) -> u64 {
        0
    }

    /// Ends the run: the flight side's summary, when it keeps one.
    fn finish(&mut self) -> Result<Option<RunSummary>, LinkError>;

    /// The flight software itself, when it runs in this process.
    fn local(&self) -> Option<&FlightSoftware<ArlGnc>>;

    /// What it is, for the summary (`in process`, `process over udp:127.0.0.1:4000`).
    fn describe(&self) -> String;

    /// The process id of the flight computer process this side started, if it started one.
    fn pid(&self) -> Option<u32> {
        None
    }
}

/// A flight computer in memory: the node's own [`Node::step`] runs on each message as it is
/// sent, and its answer is the next message received. The flight software in this process
/// takes the very path of every other placement: the same messages, the same loop.
pub struct InMemory {
    node: Box<Node>,
    answer: Option<usize>,
}

impl InMemory {
    /// A flight computer with the run's key, waiting for its configuration.
    pub fn new(key: LinkKey) -> Self {
        let mut node = Box::new(Node::new());
        node.set_key(key, 0);
        Self { node, answer: None }
    }

    /// The flight software, once configured (white-box: in this process only).
    pub fn flight_software(&self) -> Option<&FlightSoftware<ArlGnc>> {
        self.node.flight_software()
    }
}

impl Transport for InMemory {
    type Error = LinkError;
    fn send(&mut self, msg: &[u8]) -> Result<(), LinkError> {
        let inbox = self.node.inbox();
        let Some(to) = inbox.get_mut(..msg.len()) else {
            return Err(LinkError::Message(MessageError::Length {
                declared: msg.len(),
                got: MAX_MESSAGE,
            }));
        };
        to.copy_from_slice(msg);
        self.answer = match self.node.step(msg.len(), &mut NoMeter) {
            // Refused here with its own reason, not the ready message's code.
            Ok(Step::Ready(_, Err(e))) => return Err(LinkError::Boot(e)),
            Ok(Step::Dropped(_)) => None,
            Ok(Step::Ready(len, Ok(())) | Step::Reply(len) | Step::Done(len, _)) => Some(len),
            Err(e) => return Err(LinkError::Message(e)),
        };
        Ok(())
    }
    fn recv(&mut self, buf: &mut [u8]) -> Result<usize, LinkError> {
        let answer = self.answer.take().map(|len| self.node.outbox(len));
        match answer.and_then(|a| Some((a, buf.get_mut(..a.len())?))) {
            Some((a, to)) => {
                to.copy_from_slice(a);
                Ok(a.len())
            }
            None => Err(LinkError::Timeout("a message")),
        }
    }
}

impl Timed for InMemory {
    fn set_timeout(&mut self, _: Option<WallDuration>) -> Result<(), LinkError> {
        // Every answer is there the moment its message is sent.
        Ok(())
    }
}

/// The flight software in this process: the node in memory ([`InMemory`]) behind the same
/// [`Linked`] as a flight computer process, and white-box access to its state.
pub struct InProcess {
    linked: Linked<InMemory>,
}

impl InProcess {
    /// The flight software configured with `config`, started and waiting for its first tick;
    /// its space link keyed with `space`, if given.
    pub fn start(config: &FlightConfig, space: Option<&SpaceKey>) -> Result<Self, LinkError> {
        // A key of the run's own, as every placement has: the same messages, the same checks.
        let key = LinkKey::new(&fresh_key()?);
        let mut node = InMemory::new(key.clone());
        if let Some(k) = space {
            node.node.set_space_link(&k.key, k.first_arsn);
        }
        Ok(Self {
            linked: Linked::start(node, key, config, "in process".into(), None)?,
        })
    }
}

impl FlightComputer for InProcess {
    fn tick(
        &mut self,
        stamp: Instant,
        sensors: Option<(&SensorFrame, &[u8; SENSOR_WIRE_LEN])>,
        uplink: &[Vec<u8>],
        grant: u8,
        out: &mut TickOutput,
    ) -> Result<bool, LinkError> {
        self.linked.tick(stamp, sensors, uplink, grant, out)
    }

    fn set_frames(&mut self, on: bool) {
        self.linked.set_frames(on);
    }

    fn finish(&mut self) -> Result<Option<RunSummary>, LinkError> {
        // The host keeps the digest itself; the node's own summary is for a link's far side.
        Ok(None)
    }

    fn local(&self) -> Option<&FlightSoftware<ArlGnc>> {
        self.linked.link.flight_software()
    }

    fn describe(&self) -> String {
        self.linked.describe()
    }
}

/// A child process this side started and must end: waited for after the run, killed by its
/// pid if it does not end by itself.
pub struct Owned {
    child: Child,
    what: &'static str,
}

impl Owned {
    /// Takes charge of `child`.
    pub fn new(child: Child, what: &'static str) -> Self {
        Self { child, what }
    }

    /// Its process id.
    pub fn pid(&self) -> u32 {
        self.child.id()
    }

    /// Whether it has ended.
    pub fn exited(&mut self) -> bool {
        matches!(self.child.try_wait(), Ok(Some(_)))
    }

    /// Waits up to `grace` for it to end, then kills it.
    pub fn end(&mut self, grace: WallDuration) {
        let until = std::time::Instant::now() + grace;
        while std::time::Instant::now() < until {
            if let Ok(Some(_)) = self.child.try_wait() {
                return;
            }
            std::thread::sleep(WallDuration::from_millis(5));
        }
        if let Ok(None) = self.child.try_wait() {
            eprintln!(
                "fsw-sim: ending the {} (pid {})",
                self.what,
                self.child.id()
            );
            let _ = self.child.kill();
            let _ = self.child.wait();
        }
    }
}

impl Drop for Owned {
    fn drop(&mut self) {
        self.end(WallDuration::from_millis(500));
    }
}

/// Round trips the log's link telemetry looks back over (ticks).
pub const RECENT_ROUND_TRIPS: usize = 64;

/// The slowest round trip a [`LinkStats`] resolves (ns): longer ones count as this long.
const ROUND_TRIP_CEILING_NS: u64 = 3_600_000_000_000;

/// Round-trip and loss figures of a link, for the summary and `/telemetry/link`. Fixed memory
/// however long the run: the round trips go into an HDR histogram (1 ns to an hour, three
/// significant digits, allocated once), the latest few into a ring.
#[derive(Clone, Debug)]
pub struct LinkStats {
    round_trips: hdrhistogram::Histogram<u64>,
    /// The latest round trips (s), oldest first from `recent_at`.
    recent: [f64; RECENT_ROUND_TRIPS],
    recent_at: usize,
    /// The largest round trip (s), exactly.
    max: f64,
    /// Ticks whose answer took longer than the base tick.
    pub late: u64,
    /// Ticks with no answer by the real-time deadline (the actuators held their last frame).
    pub lost: u64,
    /// Sensor frames not delivered (dropped by the scenario's link faults).
    pub dropped: u64,
}

impl Default for LinkStats {
    fn default() -> Self {
        LinkStats {
            round_trips: hdrhistogram::Histogram::new_with_bounds(1, ROUND_TRIP_CEILING_NS, 3)
                .expect("1 ns to an hour at three significant digits is a valid histogram"),
            recent: [0.0; RECENT_ROUND_TRIPS],
            recent_at: 0,
            max: 0.0,
            late: 0,
            lost: 0,
            dropped: 0,
        }
    }
}

impl LinkStats {
    /// Records one tick's round trip `t` (s).
    pub fn record(&mut self, t: f64) {
        let ns = (t * 1e9).round();
        // A zero round trip (no flight computer answered) counts in the lowest bucket.
        self.round_trips
            .saturating_record(if ns >= 1.0 { ns as u64 } else { 1 });
        self.recent[self.recent_at % RECENT_ROUND_TRIPS] = t;
        self.recent_at += 1;
        self.max = self.max.max(t);
    }

    /// Round trips recorded.
    pub fn count(&self) -> u64 {
        self.round_trips.len()
    }

    /// The `q` quantile (0–1) of the round trips (s), nearest rank to three significant digits;
    /// `None` before the first.
    pub fn quantile(&self, q: f64) -> Option<f64> {
        if self.round_trips.is_empty() {
            return None;
        }
        let ns = self.round_trips.value_at_quantile(q.clamp(0.0, 1.0));
        // The histogram answers a bucket's top: never above the largest seen.
        Some((ns as f64 * 1e-9).min(self.max))
    }

    /// The largest round trip (s), 0 before the first.
    pub fn max(&self) -> f64 {
        self.max
    }

    /// The latest `n` round trips (s, at most [`RECENT_ROUND_TRIPS`]), oldest first.
    pub fn recent(&self, n: usize) -> impl Iterator<Item = f64> + '_ {
        let n = n.min(RECENT_ROUND_TRIPS).min(self.recent_at);
        (self.recent_at - n..self.recent_at).map(|i| self.recent[i % RECENT_ROUND_TRIPS])
    }
}

/// The flight software on the far side of a [`Transport`]: every message sealed with the run's
/// key, session and counter; every answer checked, and dropped and counted when it fails; a
/// watchdog on the answers.
pub struct Linked<T: Transport<Error = LinkError>> {
    link: T,
    what: String,
    tx: Vec<u8>,
    rx: Vec<u8>,
    /// The process behind the link, when this side started it.
    child: Option<Owned>,
    finished: bool,
    /// Real time: how long an answer may take.
    deadline: Option<WallDuration>,
    discarded: u64,
    key: LinkKey,
    session: u64,
    counter: u32,
    dropped: u64,
    /// No valid answer for this long: the link is lost.
    watchdog: WallDuration,
    last_valid: WallInstant,
    /// The link carries space link frames.
    frames: bool,
}

/// What one answer was, once read.
enum Answer {
    /// This one: the message is in `rx[..len]`.
    Valid(usize),
    /// The answer to an earlier message (real time: a late one).
    Earlier,
    /// Dropped: it failed a check.
    Dropped,
}

impl<T: Transport<Error = LinkError> + Timed> Linked<T> {
    /// Configures the flight computer on `link` with `config`, sealed with `key`, and waits
    /// until it is ready (answers that fail their checks are dropped, counted and waited past).
    pub fn start(
        mut link: T,
        key: LinkKey,
        config: &FlightConfig,
        what: String,
        child: Option<Owned>,
    ) -> Result<Self, LinkError> {
        let mut tx = vec![0u8; MAX_MESSAGE];
        let rx = vec![0u8; MAX_MESSAGE];
        let proposal = random_u64()?;
        let n = config.encode(&mut tx).map_err(LinkError::Message)?;
        key.seal(
            &mut tx[..n],
            Trailer {
                session: proposal,
                counter: 0,
            },
        );
        link.send(&tx[..n])?;
        let mut me = Self {
            link,
            what,
            tx,
            rx,
            child,
            finished: false,
            deadline: None,
            discarded: 0,
            key,
            session: proposal,
            counter: 0,
            dropped: 0,
            watchdog: LINK_WATCHDOG,
            last_valid: WallInstant::now(),
            frames: false,
        };
        let until = WallInstant::now() + ANSWER_TIMEOUT;
        let len = loop {
            match me.answer(MSG_READY, until) {
                Ok(Answer::Valid(len)) => break len,
                Ok(Answer::Earlier | Answer::Dropped) => {}
                Err(LinkError::Timeout(_)) if me.dropped > 0 => {
                    return Err(LinkError::Start(format!(
                        "the flight computer did not answer its configuration within {} s; {} \
                         answers failed their checks (was it given another key?)",
                        ANSWER_TIMEOUT.as_secs(),
                        me.dropped
                    )));
                }
                Err(LinkError::Timeout(_)) => return Err(LinkError::Timeout("its configuration")),
                Err(e) => return Err(e),
            }
        };
        let (result, session) = decode_ready(&me.rx[..len]).map_err(LinkError::Message)?;
        result.map_err(LinkError::Boot)?;
        me.session = session;
        me.last_valid = WallInstant::now();
        Ok(me)
    }

    /// Seals the message in `tx[..n]` with the run's session and the next counter, and sends
    /// it.
    fn send_next(&mut self, n: usize) -> Result<(), LinkError> {
        self.counter = self.counter.wrapping_add(1);
        self.key.seal(
            &mut self.tx[..n],
            Trailer {
                session: self.session,
                counter: self.counter,
            },
        );
        self.link.send(&self.tx[..n])
    }

    /// Receives one message by `until` and checks it is the flight side's answer of `kind` to
    /// the last message sent: its length, version, MAC, session and counter.
    fn answer(&mut self, kind: u8, until: WallInstant) -> Result<Answer, LinkError> {
        let left = until.saturating_duration_since(WallInstant::now());
        if left.is_zero() {
            return Err(LinkError::Timeout("a message"));
        }
        self.link.set_timeout(Some(left))?;
        let m = self.link.recv(&mut self.rx)?;
        let msg = &self.rx[..m];
        let checked = check_message(msg).and_then(|k| Ok((k, self.key.open(msg)?)));
        let Ok((k, t)) = checked else {
            self.dropped += 1;
            return Ok(Answer::Dropped);
        };
        if k != kind || t.session != self.session || t.counter > self.counter {
            self.dropped += 1;
            return Ok(Answer::Dropped);
        }
        if t.counter < self.counter {
            return Ok(Answer::Earlier);
        }
        Ok(Answer::Valid(m))
    }

    /// The watchdog's verdict, after no answer came by a deadline: the link is lost. A process
    /// this side started is ended at once by its pid (it is hung: no grace to wait out).
    fn lost(&mut self) -> LinkError {
        let e = LinkError::Lost(self.last_valid.elapsed(), self.dropped);
        if let Some(c) = &mut self.child {
            c.end(WallDuration::ZERO);
        }
        e
    }
}

impl<T: Transport<Error = LinkError> + Timed> FlightComputer for Linked<T> {
    fn tick(
        &mut self,
        stamp: Instant,
        sensors: Option<(&SensorFrame, &[u8; SENSOR_WIRE_LEN])>,
        uplink: &[Vec<u8>],
        grant: u8,
        out: &mut TickOutput,
    ) -> Result<bool, LinkError> {
        let uplink: Vec<&[u8]> = uplink.iter().take(MAX_UPLINK).map(Vec::as_slice).collect();
        let n = TickMessage {
            stamp,
            sensors: sensors.map(|(_, b)| &b[..]),
            uplink: &uplink,
            grant: grant.min(MAX_DOWNLINK as u8),
            frames: self.frames,
        }
        .encode(&mut self.tx)
        .map_err(LinkError::Message)?;
        let sent = WallInstant::now();
        self.send_next(n)?;
        // Lockstep waits for the answer up to the watchdog; real time up to the tick's
        // deadline, and declares the link lost once the watchdog's bound has passed since the
        // last valid answer.
        let until = match self.deadline {
            None => sent + self.watchdog,
            Some(d) => sent + d.min(self.watchdog),
        };
        let len = loop {
            match self.answer(MSG_REPLY, until) {
                Ok(Answer::Valid(len)) => break len,
                Ok(Answer::Dropped) => {}
                Ok(Answer::Earlier) => {
                    if self.deadline.is_some() {
                        // The late answer to a tick already given up on.
                        self.discarded += 1;
                    } else {
                        self.dropped += 1;
                    }
                }
                Err(LinkError::Timeout(_)) => {
                    if self.deadline.is_some() && self.last_valid.elapsed() < self.watchdog {
                        return Ok(false);
                    }
                    return Err(self.lost());
                }
                Err(e) => return Err(e),
            }
        };
        let Ok(reply) = decode_reply(&self.rx[..len]).and_then(|r| {
            // Frames asked for and packets given, or the other way: not this link's answer.
            if r.frames == self.frames {
                Ok(r)
            } else {
                Err(MessageError::Body)
            }
        }) else {
            // Sealed with the key yet not a reply's layout: not the flight computer's answer.
            self.dropped += 1;
            return Err(LinkError::Message(MessageError::Body));
        };
        let frame = match reply.actuators {
            None => None,
            Some(bytes) => {
                let (frame, echoed) = ActuatorFrame::from_wire(bytes)
                    .map_err(|e| LinkError::Message(MessageError::Frame(e)))?;
                if echoed != stamp {
                    return Err(LinkError::Stale(format!(
                        "an actuator frame for {} ns in answer to the tick at {} ns",
                        echoed.as_nanos(),
                        stamp.as_nanos()
                    )));
                }
                let mut wire = [0u8; ACTUATOR_WIRE_LEN];
                wire.copy_from_slice(bytes);
                Some((frame, wire))
            }
        };
        self.last_valid = WallInstant::now();
        out.actuators = frame;
        out.report = reply.report;
        out.downlink.clear();
        out.downlink.extend(reply.telemetry().map(<[u8]>::to_vec));
        Ok(true)
    }

    fn set_frames(&mut self, on: bool) {
        self.frames = on;
    }

    fn set_deadline(&mut self, deadline: Option<WallDuration>) -> Result<(), LinkError> {
        if deadline.is_some() && !self.link.paced() {
            return Err(LinkError::Start(
                "the emulated board's FIFOs cannot be paced by the wall clock; fly it in \
                 lockstep"
                    .into(),
            ));
        }
        self.deadline = deadline;
        Ok(())
    }

    fn discarded(&self) -> u64 {
        self.discarded
    }

    fn dropped(&self) -> u64 {
        self.dropped
    }

    fn sent(&self) -> u64 {
        // Every message after the config but the stop is a tick.
        u64::from(self.counter) - u64::from(self.finished)
    }

    fn finish(&mut self) -> Result<Option<RunSummary>, LinkError> {
        if self.finished {
            return Ok(None);
        }
        self.finished = true;
        let n = encode_stop(&mut self.tx).map_err(LinkError::Message)?;
        self.send_next(n)?;
        let until = WallInstant::now() + self.watchdog;
        let m = loop {
            match self.answer(MSG_DONE, until) {
                Ok(Answer::Valid(m)) => break m,
                Ok(Answer::Earlier | Answer::Dropped) => {}
                Err(LinkError::Timeout(_)) => return Err(self.lost()),
                Err(e) => return Err(e),
            }
        };
        let summary = RunSummary::decode(&self.rx[..m]).map_err(LinkError::Message)?;
        if let Some(c) = &mut self.child {
            c.end(WallDuration::from_secs(5));
        }
        Ok(Some(summary))
    }

    fn local(&self) -> Option<&FlightSoftware<ArlGnc>> {
        None
    }

    fn describe(&self) -> String {
        self.what.clone()
    }

    fn pid(&self) -> Option<u32> {
        self.child.as_ref().map(Owned::pid)
    }
}

/// Which datagram socket a spawned flight computer process listens on.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum LinkKind {
    /// UDP on 127.0.0.1.
    #[default]
    Udp,
    /// A Unix datagram socket in a fresh temporary directory.
    Unix,
}

/// Where the flight software runs.
#[derive(Clone, Debug, PartialEq, Eq, Default)]
pub enum Placement {
    /// In this process (the default).
    #[default]
    InProcess,
    /// In a flight computer process this side starts (`node`: the `fsw-node` binary).
    Process {
        /// The socket it listens on.
        link: LinkKind,
        /// Its executable.
        node: PathBuf,
    },
    /// In a flight computer someone else started, listening at this address, with the key in
    /// this file.
    Connect(Endpoint, PathBuf),
    /// On the emulated Cortex-M7: QEMU's `mps2-an500` booting `firmware`, over FIFOs.
    Qemu {
        /// The `qemu-system-arm` executable.
        qemu: PathBuf,
        /// The firmware image (ELF).
        firmware: PathBuf,
    },
}

/// A directory this side made for sockets or FIFOs, removed with everything in it on drop.
pub struct ScratchDir(pub PathBuf);

impl ScratchDir {
    /// A new, empty directory under the system's temporary directory.
    pub fn new(what: &str) -> Result<Self, LinkError> {
        static NEXT: std::sync::atomic::AtomicU32 = std::sync::atomic::AtomicU32::new(0);
        let n = NEXT.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        let p = std::env::temp_dir().join(format!("freeflyer-{what}-{}-{n}", std::process::id()));
        let _ = std::fs::remove_dir_all(&p);
        std::fs::create_dir_all(&p).map_err(io(format!("cannot create {}", p.display())))?;
        Ok(Self(p))
    }
}

impl Drop for ScratchDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// A flight computer on a link, with the directory its sockets or FIFOs are in.
pub(crate) struct WithScratch<F> {
    pub(crate) inner: F,
    pub(crate) _dir: Option<ScratchDir>,
}

impl<F: FlightComputer> FlightComputer for WithScratch<F> {
    fn tick(
        &mut self,
        stamp: Instant,
        sensors: Option<(&SensorFrame, &[u8; SENSOR_WIRE_LEN])>,
        uplink: &[Vec<u8>],
        grant: u8,
        out: &mut TickOutput,
    ) -> Result<bool, LinkError> {
        self.inner.tick(stamp, sensors, uplink, grant, out)
    }
    fn set_frames(&mut self, on: bool) {
        self.inner.set_frames(on);
    }
    fn set_deadline(&mut self, d: Option<WallDuration>) -> Result<(), LinkError> {
        self.inner.set_deadline(d)
    }
    fn discarded(&self) -> u64 {
        self.inner.discarded()
    }
    fn dropped(&self) -> u64 {
        self.inner.dropped()
    }
    fn sent(&self) -> u64 {
        self.inner.sent()
    }
    fn finish(&mut self) -> Result<Option<RunSummary>, LinkError> {
        self.inner.finish()
    }
    fn local(&self) -> Option<&FlightSoftware<ArlGnc>> {
        self.inner.local()
    }
    fn describe(&self) -> String {
        self.inner.describe()
    }
    fn pid(&self) -> Option<u32> {
        self.inner.pid()
    }
}

/// Reads the address a just-started `fsw-node` announces on its standard output.
fn announced(out: ChildStdout) -> Result<Endpoint, LinkError> {
    let mut line = String::new();
    BufReader::new(out)
        .read_line(&mut line)
        .map_err(io("cannot read the flight computer's output"))?;
    line.trim()
        .strip_prefix(LISTENING)
        .ok_or_else(|| {
            LinkError::Start(format!(
                "the flight computer did not say where it listens (it said {:?})",
                line.trim()
            ))
        })?
        .parse()
        .map_err(LinkError::Start)
}

/// The flight computer listening at `at`, configured with `config`, with the key in the file
/// `key`.
pub fn connect(
    at: &Endpoint,
    key: &Path,
    config: &FlightConfig,
) -> Result<Box<dyn FlightComputer>, LinkError> {
    let key = read_key_file(key).map_err(|e| LinkError::Start(format!("--key-file {e}")))?;
    let link = Datagram::connect(at)?;
    let f = Linked::start(link, key, config, format!("flight computer at {at}"), None)?;
    Ok(Box::new(f))
}

/// Starts the flight computer process `node` on a socket of kind `link`, configured with
/// `config`.
pub fn spawn(
    link: LinkKind,
    node: &Path,
    config: &FlightConfig,
    space: Option<&SpaceKey>,
) -> Result<Box<dyn FlightComputer>, LinkError> {
    if !node.is_file() {
        return Err(LinkError::Start(format!(
            "the flight computer program {} is not there: build it with \
             `cargo build --bin fsw-node` (or give --node PATH)",
            node.display()
        )));
    }
    let (dir, listen) = match link {
        LinkKind::Udp => (None, "udp:127.0.0.1:0".to_string()),
        LinkKind::Unix => {
            let d = ScratchDir::new("link")?;
            let at = format!("unix:{}", d.0.join("fsw.sock").display());
            (Some(d), at)
        }
    };
    // The run's key goes to the node out of band: down a pipe, its standard input, and the
    // space link's after it on the next line.
    let key = fresh_key()?;
    let mut keys = key_text(&key);
    let mut cmd = Process::new(node);
    cmd.args(["--listen", &listen, "--once", "--idle-timeout", "30"])
        .args(["--key-file", "-"]);
    if let Some(k) = space {
        cmd.args(["--sdls-key-file", "-"]);
        keys.push_str(&k.text());
    }
    let mut child = cmd
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .spawn()
        .map_err(io(format!("cannot start {}", node.display())))?;
    if let Some(mut pipe) = child.stdin.take() {
        pipe.write_all(keys.as_bytes())
            .map_err(io("cannot hand the flight computer its key"))?;
    }
    let out = child.stdout.take();
    let owned = Owned::new(child, "flight computer process");
    let at = announced(out.ok_or_else(|| LinkError::Start("no output".into()))?)?;
    let what = format!("process {} over {at}", owned.pid());
    let link = Datagram::connect(&at)?;
    let f = Linked::start(link, LinkKey::new(&key), config, what, Some(owned))?;
    Ok(Box::new(WithScratch {
        inner: f,
        _dir: dir,
    }))
}

/// Where `fsw-node` is: beside the running executable (as cargo builds them), or `None`.
pub fn node_beside_me() -> PathBuf {
    let name = format!("fsw-node{}", std::env::consts::EXE_SUFFIX);
    std::env::current_exe()
        .ok()
        .and_then(|p| p.parent().map(|d| d.join(&name)))
        .unwrap_or_else(|| PathBuf::from(name))
}

/// Whether `p` names a file that exists.
pub fn exists(p: &Path) -> bool {
    p.is_file()
}

#[cfg(test)]
mod round_trip_tests {
    use super::*;
    use crate::splitmix::SplitMix64;

    /// The exact nearest-rank quantile of `v` (sorted).
    fn nearest_rank(v: &[f64], q: f64) -> f64 {
        let i = ((q * v.len() as f64).ceil() as usize).clamp(1, v.len()) - 1;
        v[i]
    }

    #[test]
    fn quantiles_match_the_sorted_round_trips_to_three_digits() {
        // Log-uniform from 10 µs to 50 ms: the spread of a loaded machine's socket round trips.
        let mut rng = SplitMix64(7);
        let mut stats = LinkStats::default();
        let mut all = Vec::new();
        for _ in 0..200_000 {
            let u = (rng.next_u64() >> 11) as f64 / (1u64 << 53) as f64;
            let t = 1e-5 * (5e3f64).powf(u);
            stats.record(t);
            all.push(t);
        }
        all.sort_by(f64::total_cmp);
        assert_eq!(stats.count(), 200_000);
        for q in [0.0, 0.01, 0.5, 0.9, 0.99, 0.999, 1.0] {
            let exact = nearest_rank(&all, q);
            let got = stats.quantile(q).unwrap();
            assert!(
                ((got - exact) / exact).abs() <= 1e-3,
                "q {q}: {got} against {exact}"
            );
        }
        assert_eq!(stats.max(), *all.last().unwrap(), "the largest is exact");
    }

    #[test]
    fn the_recent_round_trips_are_the_latest_in_order() {
        let mut stats = LinkStats::default();
        assert_eq!(stats.quantile(0.5), None);
        assert_eq!(stats.recent(20).count(), 0);
        for k in 1..=5 {
            stats.record(k as f64 * 1e-3);
        }
        let few: Vec<f64> = stats.recent(20).collect();
        assert_eq!(few, [1e-3, 2e-3, 3e-3, 4e-3, 5e-3]);
        for k in 6..=1000 {
            stats.record(k as f64 * 1e-3);
        }
        let last: Vec<f64> = stats.recent(3).collect();
        assert_eq!(last, [998e-3, 999e-3, 1.0]);
        assert_eq!(stats.recent(1000).count(), RECENT_ROUND_TRIPS);
        // No answer (a zero round trip) and an absurd one are both counted, neither panics.
        stats.record(0.0);
        stats.record(1e9);
        assert_eq!(stats.count(), 1002);
        assert_eq!(stats.max(), 1e9);
    }
}
