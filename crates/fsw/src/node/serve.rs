//! The flight computer's loop: one [`Node`] takes each message from the plant's side and
//! answers it ([`Node::step`]), over any [`Transport`] ([`Node::serve`]).

use core::fmt;

use super::auth::{self, LinkKey, Trailer};
use super::config::{BootError, FlightConfig, boot};
use super::message::{
    MessageError, MeterFigures, RunSummary, TickReport, begin, check_message, decode_tick,
    encode_ready, finish,
};
use super::spacelink;
use super::{FLAG_FRAMES, MAX_MESSAGE, MAX_STAMP_STEP, MSG_CONFIG, MSG_REPLY, MSG_STOP, MSG_TICK};
use crate::base::hw::{FrameDigest, JOINT_COUNT, SensorFrame, SequenceCheck};
use crate::base::time::{Clock, Instant, LockstepClock};
use crate::components::sched::DueSet;
use crate::exec::FlightSoftware;
use crate::exec::gnc::ArlGnc;
use crate::protocol::pus::TM_MAX_LEN;

/// One message at a time each way: a datagram socket, a pair of FIFOs, a serial line.
pub trait Transport {
    /// The transport's own failure.
    type Error: fmt::Debug;
    /// Receives one whole message into `buf`; returns its length.
    fn recv(&mut self, buf: &mut [u8]) -> Result<usize, Self::Error>;
    /// Sends one whole message.
    fn send(&mut self, msg: &[u8]) -> Result<(), Self::Error>;
}

/// Measures the flight software's cost per base tick (a cycle counter on a board); the
/// figures come back in the done message.
pub trait Meter {
    /// Called just before the tick.
    fn start(&mut self);
    /// Called just after it, with the groups that were due.
    fn stop(&mut self, due: DueSet);
    /// Figures so far.
    fn figures(&self) -> MeterFigures;
}

/// A meter that measures nothing.
#[derive(Clone, Copy, Debug, Default)]
pub struct NoMeter;

impl Meter for NoMeter {
    fn start(&mut self) {}
    fn stop(&mut self, _: DueSet) {}
    fn figures(&self) -> MeterFigures {
        MeterFigures::default()
    }
}

/// Why [`Node::serve`] ended a run early.
#[derive(Debug)]
pub enum NodeError<E> {
    /// The transport failed.
    Transport(E),
    /// A message could not be read or was not expected.
    Message(MessageError),
    /// The configuration was refused (the ready message said so).
    Boot(BootError),
}

impl<E: fmt::Debug> fmt::Display for NodeError<E> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            NodeError::Transport(e) => write!(f, "the link failed: {e:?}"),
            NodeError::Message(e) => write!(f, "{e}"),
            NodeError::Boot(e) => write!(f, "{e}"),
        }
    }
}

/// What [`Node::step`] did with a message; each length is that of the answer in the
/// [outbox](Node::outbox), to be sent back.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Step {
    /// Dropped unanswered, and counted ([`Node::dropped`]): a message failing a check, or
    /// anything but a config message outside a run. Nothing of the run moved.
    Dropped(MessageError),
    /// A config message, answered with a ready message: whether the flight software started.
    Ready(usize, Result<(), BootError>),
    /// A tick message, answered with a reply.
    Reply(usize),
    /// A stop message, answered with a done message: the run's summary. The run is over.
    Done(usize, RunSummary),
}

/// The buffers and state of one flight computer: its flight software once configured, the
/// last sensor frame accepted, the message buffers. A board keeps it in a static.
pub struct Node {
    fsw: Option<FlightSoftware<ArlGnc>>,
    clock: LockstepClock,
    sensors: SensorFrame,
    sequence: SequenceCheck,
    digest: FrameDigest,
    ticks: u64,
    refused: u64,
    key: Option<LinkKey>,
    nonce: u64,
    /// The run's session, and the last counter and stamp taken in it.
    session: u64,
    counter: u32,
    stamp: Option<Instant>,
    /// The counter of the tick whose sensor frame was last accepted.
    frame_counter: Option<u32>,
    dropped: u64,
    busy: u64,
    /// Peers refused busy since this run's config.
    busy_in_run: u64,
    /// The space link's end, once keyed ([`Node::set_space_link`]).
    space: Option<spacelink::SpaceLinkEnd>,
    rx: [u8; MAX_MESSAGE],
    tx: [u8; MAX_MESSAGE],
}

impl Default for Node {
    fn default() -> Self {
        Self::new()
    }
}

impl Node {
    /// A flight computer waiting for its key ([`Node::set_key`]) and its configuration.
    pub const fn new() -> Self {
        Self {
            fsw: None,
            clock: LockstepClock::new(Instant::EPOCH),
            sensors: SensorFrame {
                seq: 0,
                stamp: Instant::EPOCH,
                joint_angle_adc: [0; JOINT_COUNT],
                joint_rate_adc: [0; JOINT_COUNT],
                grippers: [crate::base::hw::GripperSwitches {
                    retracted: false,
                    extended: false,
                    engaged: false,
                }; crate::base::hw::GRIPPER_COUNT],
                tank_pressure_adc: 0,
                battery_voltage_adc: 0,
                vision: crate::base::hw::VisionPacket {
                    seq: 0,
                    stamp: Instant::EPOCH,
                    base: None,
                    objects: [None; crate::base::hw::MAX_VISION_OBJECTS],
                },
            },
            sequence: SequenceCheck::new(),
            digest: FrameDigest::new(),
            ticks: 0,
            refused: 0,
            key: None,
            nonce: 0,
            session: 0,
            counter: 0,
            stamp: None,
            frame_counter: None,
            dropped: 0,
            busy: 0,
            busy_in_run: 0,
            space: None,
            rx: [0; MAX_MESSAGE],
            tx: [0; MAX_MESSAGE],
        }
    }

    /// The run's key, and this flight computer's nonce for the next run's session: a new one
    /// per run where the key serves several (a random number), any where the key is the run's
    /// alone. Without a key every message is dropped.
    pub fn set_key(&mut self, key: LinkKey, nonce: u64) {
        self.key = Some(key);
        self.nonce = nonce;
    }

    /// The space link's key, and the first anti-replay sequence number of its TM frames:
    /// from now on a tick that carries frames goes through the space link's end
    /// ([`spacelink`]). Without it (or in a build without the `space-link` feature) such a
    /// tick is dropped. Whether the end was keyed.
    pub fn set_space_link(&mut self, key: &[u8; spacelink::KEY_LEN], first_arsn: u64) -> bool {
        self.space = spacelink::SpaceLinkEnd::keyed(key, first_arsn);
        self.space.is_some()
    }

    /// What the space link's end did in this run, once keyed.
    pub fn space_link(&self) -> Option<crate::protocol::frames::onboard::OnboardStats> {
        self.space.as_ref().map(spacelink::SpaceLinkEnd::stats)
    }

    /// The nonce for the next run's session (see [`Node::set_key`]).
    pub fn set_nonce(&mut self, nonce: u64) {
        self.nonce = nonce;
    }

    /// The flight software, once configured.
    pub fn flight_software(&self) -> Option<&FlightSoftware<ArlGnc>> {
        self.fsw.as_ref()
    }

    /// Messages dropped since the run started (before one, since the last run started).
    pub fn dropped(&self) -> u64 {
        self.dropped
    }

    /// Configurations from a second peer refused while serving a run ([`Node::refuse`]).
    pub fn busy(&self) -> u64 {
        self.busy
    }

    /// Whether a run is being served.
    pub fn in_run(&self) -> bool {
        self.fsw.is_some()
    }

    /// Gives up the run being served (its peer went silent): the next run starts afresh.
    pub fn abandon(&mut self) {
        self.fsw = None;
        self.session = 0;
    }

    /// The buffer the plant side's next message is received into, for [`Node::step`].
    pub fn inbox(&mut self) -> &mut [u8; MAX_MESSAGE] {
        &mut self.rx
    }

    /// The answer the last [`Node::step`] wrote, `len` bytes (empty for a length past the
    /// buffer, which no step gives).
    pub fn outbox(&self, len: usize) -> &[u8] {
        self.tx.get(..len).unwrap_or(&[])
    }

    /// The length, version and tag of the message in the first `n` bytes of the inbox: its
    /// kind and trailer.
    fn open(&self, n: usize) -> Result<(u8, Trailer), MessageError> {
        let msg = self.rx.get(..n).unwrap_or(&self.rx);
        let kind = check_message(msg)?;
        let key = self.key.as_ref().ok_or(MessageError::Auth)?;
        Ok((kind, key.open(msg)?))
    }

    fn seal(&mut self, len: usize, trailer: Trailer) {
        if let (Some(key), Some(msg)) = (self.key.as_ref(), self.tx.get_mut(..len)) {
            key.seal(msg, trailer);
        }
    }

    /// A message in the first `n` bytes of the inbox from someone other than the run's peer,
    /// while a run is served: a configuration that carries this key's tag is answered with a
    /// ready message saying the flight computer is busy (its length in the outbox); anything
    /// else is dropped and counted. The run is untouched.
    pub fn refuse(&mut self, n: usize) -> Option<usize> {
        match self.open(n) {
            Ok((MSG_CONFIG, t)) if self.in_run() => {
                let len = encode_ready(Err(BootError::Busy), 0, &mut self.tx).ok()?;
                self.seal(
                    len,
                    Trailer {
                        session: t.session,
                        counter: 0,
                    },
                );
                self.busy += 1;
                self.busy_in_run += 1;
                Some(len)
            }
            _ => {
                self.dropped += 1;
                None
            }
        }
    }

    /// Takes the plant side's message in the first `n` bytes of the [inbox](Node::inbox) and
    /// writes the answer, if it has one, to the [outbox](Node::outbox): one step of the loop
    /// every flight computer runs, whatever carries its messages. Before a run (and after its
    /// stop), anything but a config message is dropped; in a run, a tick message is answered
    /// with a reply and a stop message with a done message, each only if it carries this run's
    /// tag, session and the next counter. Allocates nothing; `Err` only if an answer could not
    /// be written.
    pub fn step(&mut self, n: usize, meter: &mut impl Meter) -> Result<Step, MessageError> {
        let n = n.min(MAX_MESSAGE);
        match self.take(n, meter) {
            Ok(Ok(step)) => Ok(step),
            Ok(Err(dropped)) => {
                self.dropped += 1;
                Ok(Step::Dropped(dropped))
            }
            Err(e) => Err(e),
        }
    }

    /// [`Node::step`]: the inner `Err` is a message dropped, the outer an answer not written.
    fn take(
        &mut self,
        n: usize,
        meter: &mut impl Meter,
    ) -> Result<Result<Step, MessageError>, MessageError> {
        let (kind, t) = match self.open(n) {
            Ok(k) => k,
            Err(e) => return Ok(Err(e)),
        };
        if self.fsw.is_none() {
            if kind != MSG_CONFIG {
                return Ok(Err(MessageError::Unexpected(kind)));
            }
            let msg = self.rx.get(..n).unwrap_or(&self.rx);
            let config = match FlightConfig::decode(msg) {
                Ok(c) => c,
                Err(e) => return Ok(Err(e)),
            };
            self.clock = LockstepClock::new(config.epoch);
            let started = boot(&config);
            let result = started.as_ref().map(|_| ()).map_err(|e| *e);
            let session = t.session ^ self.nonce;
            let len = encode_ready(result, session, &mut self.tx)?;
            self.seal(len, t);
            if let Ok(fsw) = started {
                self.fsw = Some(fsw);
                self.sequence = SequenceCheck::new();
                self.digest = FrameDigest::new();
                self.ticks = 0;
                self.refused = 0;
                self.dropped = 0;
                self.busy_in_run = 0;
                self.session = session;
                self.counter = 0;
                self.stamp = None;
                self.frame_counter = None;
                if let Some(s) = &mut self.space {
                    s.restart();
                }
            }
            return Ok(Ok(Step::Ready(len, result)));
        }
        if t.session != self.session {
            return Ok(Err(MessageError::Session(t.session)));
        }
        if !auth::next_in_window(self.counter, t.counter) {
            return Ok(Err(MessageError::Counter {
                last: self.counter,
                got: t.counter,
            }));
        }
        match kind {
            MSG_TICK => match self.tick(n, t.counter, meter) {
                Ok(len) => {
                    self.counter = t.counter;
                    self.seal(len, t);
                    Ok(Ok(Step::Reply(len)))
                }
                Err(e) => Ok(Err(e)),
            },
            MSG_STOP => {
                let summary = RunSummary {
                    ticks: self.ticks,
                    digest: self.digest.value(),
                    refused: self.refused,
                    lost: self.sequence.lost(),
                    meter: meter.figures(),
                    dropped: self.dropped,
                };
                let len = summary.encode(&mut self.tx)?;
                self.seal(len, t);
                self.fsw = None;
                self.session = 0;
                Ok(Ok(Step::Done(len, summary)))
            }
            k => Ok(Err(MessageError::Unexpected(k))),
        }
    }

    /// Serves one run on `link`: waits for a config message (anything else is dropped and
    /// waited past), starts the flight software from it, answers every tick message with a
    /// reply, and returns its summary after the stop message, which it answers with a done
    /// message: [`Node::step`] for each message received. A message that fails a check is
    /// dropped and counted, never the end of the run. Allocates nothing.
    pub fn serve<T: Transport>(
        &mut self,
        link: &mut T,
        meter: &mut impl Meter,
    ) -> Result<RunSummary, NodeError<T::Error>> {
        self.fsw = None;
        loop {
            let n = link.recv(&mut self.rx).map_err(NodeError::Transport)?;
            let (len, end) = match self.step(n, meter).map_err(NodeError::Message)? {
                Step::Dropped(_) => continue,
                Step::Ready(len, Ok(())) | Step::Reply(len) => (len, None),
                Step::Ready(len, Err(e)) => (len, Some(Err(NodeError::Boot(e)))),
                Step::Done(len, summary) => (len, Some(Ok(summary))),
            };
            link.send(encoded(&self.tx, len)?)
                .map_err(NodeError::Transport)?;
            if let Some(end) = end {
                return end;
            }
        }
    }

    /// Runs the tick message in `rx[..n]`, numbered `counter`; the reply's length in `tx`
    /// (its trailer left to seal). Refused before anything of the run moves: a layout that is
    /// not a tick's, a stamp that is not the next one's.
    fn tick(
        &mut self,
        n: usize,
        counter: u32,
        meter: &mut impl Meter,
    ) -> Result<usize, MessageError> {
        let Some(fsw) = self.fsw.as_mut() else {
            return Err(MessageError::Unexpected(MSG_TICK));
        };
        let t = decode_tick(self.rx.get(..n).unwrap_or(&self.rx))?;
        if t.frames && self.space.is_none() {
            // Frames without the space link's key: nothing on board can read them.
            return Err(MessageError::Body);
        }
        // Counted messages since the last tick: each may move the clock by a bounded step.
        let steps = u64::from(counter.saturating_sub(self.counter));
        let (last, fresh) = match self.stamp {
            None => (self.clock.now(), t.stamp >= self.clock.now()),
            Some(last) => (last, t.stamp > last),
        };
        let step = t.stamp.as_nanos().saturating_sub(last.as_nanos());
        if !fresh || step > steps.saturating_mul(MAX_STAMP_STEP) {
            return Err(MessageError::Stamp {
                last: last.as_nanos(),
                got: t.stamp.as_nanos(),
            });
        }
        self.stamp = Some(t.stamp);
        match (&mut self.space, t.frames) {
            (Some(space), true) => space.receive(t.telecommands(), fsw),
            _ => {
                for p in t.telecommands() {
                    fsw.uplink(p);
                }
            }
        }
        if let Some(bytes) = t.sensors {
            // A frame's number may move on by one per tick message counted since the last
            // frame taken, no more. A refused frame is as good as lost: the flight software
            // keeps the last one and sees it age.
            let within = self
                .frame_counter
                .map_or(u32::MAX, |c| counter.saturating_sub(c));
            match SensorFrame::from_wire(bytes)
                .and_then(|f| self.sequence.accept_within(f.seq, within).map(|_| f))
            {
                Ok(f) => {
                    self.sensors = f;
                    self.digest.add(bytes);
                    self.frame_counter = Some(counter);
                }
                Err(_) => self.refused += 1,
            }
        }
        // This run's refusals, into housekeeping before the tick that reports them.
        let count = |n: u64| u32::try_from(n).unwrap_or(u32::MAX);
        fsw.lab_link_counts([
            count(self.dropped),
            count(self.refused),
            count(self.busy_in_run),
        ]);
        self.clock.set(t.stamp);
        let k = fsw.scheduler().next_tick();
        let due = fsw.scheduler().due_at(k);
        meter.start();
        let frame = fsw.tick(&self.clock, &self.sensors);
        meter.stop(due);
        self.ticks += 1;
        let report = TickReport { tick: k, due };
        let mut w = begin(&mut self.tx, MSG_REPLY);
        w.u8(u8::from(frame.is_some()) | (u8::from(t.frames) * FLAG_FRAMES));
        let count_at = w.position();
        w.u8(0);
        w.u16(0);
        if let Some(f) = frame {
            let bytes = f.to_wire(t.stamp);
            self.digest.add(&bytes);
            w.put(&bytes);
        }
        report.put(&mut w);
        let mut sent = 0u8;
        let mut packet = [0u8; TM_MAX_LEN];
        match (&mut self.space, t.frames) {
            (Some(space), true) => sent = space.send(fsw, t.stamp.as_nanos(), t.grant, &mut w),
            _ => {
                while sent < t.grant {
                    let Some(p) = fsw.downlink(&mut packet).and_then(|n| packet.get(..n)) else {
                        break;
                    };
                    w.u16(p.len() as u16);
                    w.put(p);
                    sent += 1;
                }
            }
        }
        let len = finish(w)?;
        // `finish` checked `len` against the buffer; `get_mut` keeps the panics out.
        let Some(count) = self.tx.get_mut(count_at) else {
            return Err(MessageError::Body);
        };
        *count = sent;
        Ok(len)
    }
}

/// The first `len` bytes of `tx`, an encoder's output; an encoder never reports more than it
/// had room for, and a length past the buffer is refused rather than sliced.
fn encoded<E>(tx: &[u8], len: usize) -> Result<&[u8], NodeError<E>> {
    tx.get(..len)
        .ok_or(NodeError::Message(MessageError::Length {
            declared: len,
            got: tx.len(),
        }))
}
