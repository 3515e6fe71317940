//! Where the flight software runs, seen from the plant's side: in this process (the default and
//! the fastest), in a flight computer process over a UDP or Unix datagram socket on this
//! machine, at an address given by the user, or on the emulated Cortex-M7 over a pair of FIFOs.
//!
//! Every way answers the same [`FlightComputer::tick`]: the plant time of the base tick, the
//! sensor frame (unless it was lost on the way), the telecommands the radio received since the
//! last tick and how many telemetry packets the radio takes in this one; it gives back the
//! actuator frame, the flight side's [`TickReport`] and the telemetry packets.
//! The plant owns time: the flight clock follows the stamp of each tick.

use std::io::{BufRead, BufReader, Read, Write};
use std::net::{SocketAddr, UdpSocket};
#[cfg(unix)]
use std::os::unix::net::UnixDatagram;
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdout, Command as Process, Stdio};
use std::time::Duration as WallDuration;

use fsw::control::ArlController;
use fsw::exec::FlightSoftware;
use fsw::hw::{ACTUATOR_WIRE_LEN, ActuatorFrame, SENSOR_WIRE_LEN, SensorFrame};
use fsw::node::{
    BootError, FlightConfig, HEADER_LEN, MAX_DOWNLINK, MAX_MESSAGE, MAX_UPLINK, MessageError,
    RunSummary, TickMessage, TickReport, Transport, declared_length, decode_ready, decode_reply,
    encode_stop,
};
use fsw::pus::TM_MAX_LEN;
use fsw::time::{Instant, LockstepClock};

/// How long the plant side waits for the flight computer's answer before it gives up on it
/// (lockstep): long enough for a loaded 2-core machine, short enough to notice a dead one.
pub const ANSWER_TIMEOUT: WallDuration = WallDuration::from_secs(20);

/// In real time, how long an answer may take before its tick is given up on (the actuators
/// hold their last frame): five base ticks. An answer after the base tick but within this is
/// late.
pub const REALTIME_DEADLINE: WallDuration = WallDuration::from_millis(5);

/// Why the link to the flight computer failed.
#[derive(Debug)]
pub enum LinkError {
    /// A socket, pipe or process call failed (what was being done, the error).
    Io(String, std::io::Error),
    /// The flight computer sent something unreadable or unexpected.
    Message(MessageError),
    /// It did not answer in time.
    Timeout(&'static str),
    /// It refused the configuration.
    Boot(BootError),
    /// The flight computer could not be started or found (why).
    Start(String),
    /// An actuator frame that is not the answer to the tick just sent (why).
    Stale(String),
}

impl core::fmt::Display for LinkError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            LinkError::Io(what, e) => write!(f, "{what}: {e}"),
            LinkError::Message(e) => write!(f, "the flight computer's message was refused: {e}"),
            LinkError::Timeout(what) => write!(
                f,
                "the flight computer did not answer {what} within {} s",
                ANSWER_TIMEOUT.as_secs()
            ),
            LinkError::Boot(e) => write!(f, "{e}"),
            LinkError::Start(why) => write!(f, "{why}"),
            LinkError::Stale(why) => write!(f, "{why}"),
        }
    }
}

impl std::error::Error for LinkError {}

fn io(what: impl Into<String>) -> impl FnOnce(std::io::Error) -> LinkError {
    let what = what.into();
    move |e| {
        if matches!(
            e.kind(),
            std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
        ) {
            LinkError::Timeout("a message")
        } else {
            LinkError::Io(what, e)
        }
    }
}

/// What the flight side gave for one base tick.
#[derive(Clone, Debug, Default)]
pub struct TickOutput {
    /// The actuator frame and its wire form, when the flight software wrote one.
    pub actuators: Option<(ActuatorFrame, [u8; ACTUATOR_WIRE_LEN])>,
    /// The flight side's report.
    pub report: TickReport,
    /// The telemetry packets the downlink gave in the tick (no more than the grant).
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

    /// Paced by the wall clock: an answer later than `deadline` is lost to its tick (and
    /// thrown away when it comes); `None`: wait for every answer (lockstep).
    fn set_deadline(&mut self, _deadline: Option<WallDuration>) -> Result<(), LinkError> {
        Ok(())
    }

    /// Answers that came after their tick's deadline and were thrown away.
    fn discarded(&self) -> u64 {
        0
    }

    /// Ends the run: the flight side's summary, when it keeps one.
    fn finish(&mut self) -> Result<Option<RunSummary>, LinkError>;

    /// The flight software itself, when it runs in this process.
    fn local(&self) -> Option<&FlightSoftware<ArlController>>;

    /// What it is, for the summary (`in process`, `process over udp:127.0.0.1:4000`).
    fn describe(&self) -> String;

    /// The process id of the flight computer process this side started, if it started one.
    fn pid(&self) -> Option<u32> {
        None
    }
}

/// The flight software in this process, called directly: today's path.
pub struct InProcess {
    fsw: Box<FlightSoftware<ArlController>>,
    clock: LockstepClock,
    sensors: SensorFrame,
}

impl InProcess {
    /// The flight software `fsw`, its clock starting at `epoch`, reading `sensors` until the
    /// first tick brings a frame.
    pub fn new(fsw: FlightSoftware<ArlController>, epoch: Instant, sensors: SensorFrame) -> Self {
        Self {
            fsw: Box::new(fsw),
            clock: LockstepClock::new(epoch),
            sensors,
        }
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
        for p in uplink {
            self.fsw.uplink(p);
        }
        if let Some((s, _)) = sensors {
            self.sensors = *s;
        }
        self.clock.set(stamp);
        let k = self.fsw.scheduler().next_tick();
        let due = self.fsw.scheduler().due_at(k);
        out.actuators = self
            .fsw
            .tick(&self.clock, &self.sensors)
            .map(|f| (f, f.to_wire(stamp)));
        out.report = TickReport::of(&self.fsw, k, due);
        out.downlink.clear();
        let mut packet = [0u8; TM_MAX_LEN];
        for _ in 0..usize::from(grant).min(MAX_DOWNLINK) {
            let Some(n) = self.fsw.downlink(&mut packet) else {
                break;
            };
            out.downlink.push(packet[..n].to_vec());
        }
        Ok(true)
    }

    fn finish(&mut self) -> Result<Option<RunSummary>, LinkError> {
        Ok(None)
    }

    fn local(&self) -> Option<&FlightSoftware<ArlController>> {
        Some(&self.fsw)
    }

    fn describe(&self) -> String {
        "in process".into()
    }
}

/// An address a flight computer listens on: `udp:HOST:PORT` or `unix:PATH`.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Endpoint {
    /// A UDP socket.
    Udp(SocketAddr),
    /// A Unix datagram socket at a path.
    Unix(PathBuf),
}

impl std::str::FromStr for Endpoint {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        if let Some(a) = s.strip_prefix("udp:") {
            return a
                .parse()
                .map(Endpoint::Udp)
                .map_err(|e| format!("{s}: not a HOST:PORT address ({e})"));
        }
        if let Some(p) = s.strip_prefix("unix:") {
            if p.is_empty() {
                return Err(format!("{s}: the socket path is empty"));
            }
            return Ok(Endpoint::Unix(PathBuf::from(p)));
        }
        Err(format!(
            "{s}: expected udp:HOST:PORT or unix:PATH (e.g. udp:127.0.0.1:4000)"
        ))
    }
}

impl core::fmt::Display for Endpoint {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Endpoint::Udp(a) => write!(f, "udp:{a}"),
            Endpoint::Unix(p) => write!(f, "unix:{}", p.display()),
        }
    }
}

/// A datagram socket, one message per datagram. The flight side answers whoever wrote last.
pub enum Datagram {
    /// UDP.
    Udp(UdpSocket),
    /// Unix datagram; the path this end is bound to, removed on drop.
    #[cfg(unix)]
    Unix(UnixDatagram, Option<PathBuf>),
}

impl Datagram {
    /// The flight computer's end: bound to `at`, answering whoever writes.
    pub fn listen(at: &Endpoint) -> Result<Datagram, LinkError> {
        match at {
            Endpoint::Udp(a) => UdpSocket::bind(a)
                .map(Datagram::Udp)
                .map_err(io(format!("cannot listen on udp:{a}"))),
            #[cfg(unix)]
            Endpoint::Unix(p) => {
                let _ = std::fs::remove_file(p);
                UnixDatagram::bind(p)
                    .map(|s| Datagram::Unix(s, Some(p.clone())))
                    .map_err(io(format!("cannot listen on unix:{}", p.display())))
            }
            #[cfg(not(unix))]
            Endpoint::Unix(_) => Err(LinkError::Start(
                "Unix datagram sockets need a Unix system".into(),
            )),
        }
    }

    /// The plant's end, connected to the flight computer at `to`; a Unix socket binds its own
    /// path beside `to`'s (a datagram's answer needs an address to go to).
    pub fn connect(to: &Endpoint) -> Result<Datagram, LinkError> {
        let d = match to {
            Endpoint::Udp(a) => {
                let local: SocketAddr = if a.is_ipv4() { "0.0.0.0:0" } else { "[::]:0" }
                    .parse()
                    .map_err(|e| LinkError::Start(format!("{e}")))?;
                let s = UdpSocket::bind(local).map_err(io("cannot open a UDP socket"))?;
                s.connect(a).map_err(io(format!("cannot reach udp:{a}")))?;
                Datagram::Udp(s)
            }
            #[cfg(unix)]
            Endpoint::Unix(p) => {
                let mine = p.with_extension(format!("plant-{}", std::process::id()));
                let _ = std::fs::remove_file(&mine);
                let s = UnixDatagram::bind(&mine)
                    .map_err(io(format!("cannot bind unix:{}", mine.display())))?;
                s.connect(p)
                    .map_err(io(format!("cannot reach unix:{}", p.display())))?;
                Datagram::Unix(s, Some(mine))
            }
            #[cfg(not(unix))]
            Endpoint::Unix(_) => {
                return Err(LinkError::Start(
                    "Unix datagram sockets need a Unix system".into(),
                ));
            }
        };
        d.set_timeout(Some(ANSWER_TIMEOUT))?;
        Ok(d)
    }

    /// Where this end listens.
    pub fn local(&self) -> Result<Endpoint, LinkError> {
        match self {
            Datagram::Udp(s) => s
                .local_addr()
                .map(Endpoint::Udp)
                .map_err(io("cannot read the socket's address")),
            #[cfg(unix)]
            Datagram::Unix(_, p) => p
                .clone()
                .map(Endpoint::Unix)
                .ok_or_else(|| LinkError::Start("an unbound Unix socket".into())),
        }
    }

    /// How long a receive waits (`None`: for ever).
    pub fn set_timeout(&self, t: Option<WallDuration>) -> Result<(), LinkError> {
        match self {
            Datagram::Udp(s) => s.set_read_timeout(t),
            #[cfg(unix)]
            Datagram::Unix(s, _) => s.set_read_timeout(t),
        }
        .map_err(io("cannot set the socket's timeout"))
    }
}

impl Drop for Datagram {
    fn drop(&mut self) {
        #[cfg(unix)]
        if let Datagram::Unix(_, Some(p)) = self {
            let _ = std::fs::remove_file(p);
        }
    }
}

/// The flight computer's side of a [`Datagram`]: answers the address of the last datagram.
pub struct Listening {
    socket: Datagram,
    peer: Option<Peer>,
}

enum Peer {
    Udp(SocketAddr),
    #[cfg(unix)]
    Unix(PathBuf),
}

impl Listening {
    /// Listens on `at`.
    pub fn new(at: &Endpoint) -> Result<Self, LinkError> {
        Ok(Self {
            socket: Datagram::listen(at)?,
            peer: None,
        })
    }

    /// Where it listens (the port a `:0` address was given).
    pub fn local(&self) -> Result<Endpoint, LinkError> {
        self.socket.local()
    }

    /// How long a receive waits.
    pub fn set_timeout(&self, t: Option<WallDuration>) -> Result<(), LinkError> {
        self.socket.set_timeout(t)
    }
}

impl Transport for Listening {
    type Error = LinkError;
    fn recv(&mut self, buf: &mut [u8]) -> Result<usize, LinkError> {
        match &self.socket {
            Datagram::Udp(s) => {
                let (n, from) = s.recv_from(buf).map_err(io("receive"))?;
                self.peer = Some(Peer::Udp(from));
                Ok(n)
            }
            #[cfg(unix)]
            Datagram::Unix(s, _) => {
                let (n, from) = s.recv_from(buf).map_err(io("receive"))?;
                self.peer = from.as_pathname().map(|p| Peer::Unix(p.to_path_buf()));
                Ok(n)
            }
        }
    }
    fn send(&mut self, msg: &[u8]) -> Result<(), LinkError> {
        match (&self.socket, &self.peer) {
            (Datagram::Udp(s), Some(Peer::Udp(to))) => {
                s.send_to(msg, to).map(|_| ()).map_err(io("send"))
            }
            #[cfg(unix)]
            (Datagram::Unix(s, _), Some(Peer::Unix(to))) => {
                s.send_to(msg, to).map(|_| ()).map_err(io("send"))
            }
            _ => Err(LinkError::Start(
                "no one to answer: the plant's socket has no address".into(),
            )),
        }
    }
}

impl Transport for Datagram {
    type Error = LinkError;
    fn recv(&mut self, buf: &mut [u8]) -> Result<usize, LinkError> {
        match self {
            Datagram::Udp(s) => s.recv(buf),
            #[cfg(unix)]
            Datagram::Unix(s, _) => s.recv(buf),
        }
        .map_err(io("receive from the flight computer"))
    }
    fn send(&mut self, msg: &[u8]) -> Result<(), LinkError> {
        match self {
            Datagram::Udp(s) => s.send(msg),
            #[cfg(unix)]
            Datagram::Unix(s, _) => s.send(msg),
        }
        .map(|_| ())
        .map_err(io("send to the flight computer"))
    }
}

/// A byte stream each way (a pair of FIFOs to the emulated board), each message framed by the
/// length in its header.
pub struct Stream<R: Read, W: Write> {
    /// Where the flight side's messages come from.
    pub rx: R,
    /// Where the plant side's messages go.
    pub tx: W,
}

impl<R: Read, W: Write> Transport for Stream<R, W> {
    type Error = LinkError;
    fn recv(&mut self, buf: &mut [u8]) -> Result<usize, LinkError> {
        let mut header = [0u8; HEADER_LEN];
        self.rx
            .read_exact(&mut header)
            .map_err(io("read from the flight computer"))?;
        let n = declared_length(&header);
        if !(HEADER_LEN + 4..=buf.len()).contains(&n) {
            return Err(LinkError::Message(MessageError::Length {
                declared: n,
                got: HEADER_LEN,
            }));
        }
        buf[..HEADER_LEN].copy_from_slice(&header);
        self.rx
            .read_exact(&mut buf[HEADER_LEN..n])
            .map_err(io("read from the flight computer"))?;
        Ok(n)
    }
    fn send(&mut self, msg: &[u8]) -> Result<(), LinkError> {
        self.tx
            .write_all(msg)
            .and_then(|_| self.tx.flush())
            .map_err(io("write to the flight computer"))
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

/// Round-trip and loss figures of a link, for the summary and `/telemetry/link`.
#[derive(Clone, Debug, Default)]
pub struct LinkStats {
    /// Every tick's round trip (s), in order.
    pub round_trips: Vec<f64>,
    /// Ticks whose answer took longer than the base tick.
    pub late: u64,
    /// Ticks with no answer by the real-time deadline (the actuators held their last frame).
    pub lost: u64,
    /// Sensor frames not delivered (dropped by the scenario's link faults).
    pub dropped: u64,
}

impl LinkStats {
    /// The `q` quantile (0–1) of the round trips (s), nearest rank.
    pub fn quantile(&self, q: f64) -> Option<f64> {
        if self.round_trips.is_empty() {
            return None;
        }
        let mut v = self.round_trips.clone();
        v.sort_by(f64::total_cmp);
        let i = ((q * v.len() as f64).ceil() as usize).clamp(1, v.len()) - 1;
        Some(v[i])
    }
}

/// The flight software on the far side of a [`Transport`].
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
}

/// A transport whose receive can be given a timeout.
pub trait Timed {
    /// How long a receive waits (`None`: for ever).
    fn set_timeout(&mut self, t: Option<WallDuration>) -> Result<(), LinkError>;
}

impl Timed for Datagram {
    fn set_timeout(&mut self, t: Option<WallDuration>) -> Result<(), LinkError> {
        Datagram::set_timeout(self, t)
    }
}

impl<R: Read, W: Write> Timed for Stream<R, W> {
    fn set_timeout(&mut self, t: Option<WallDuration>) -> Result<(), LinkError> {
        match t {
            Some(t) if t < ANSWER_TIMEOUT => Err(LinkError::Start(
                "the emulated board's FIFOs cannot be paced by the wall clock; fly it in \
                 lockstep"
                    .into(),
            )),
            _ => Ok(()),
        }
    }
}

impl<T: Transport<Error = LinkError>> Linked<T> {
    /// Configures the flight computer on `link` with `config` and waits until it is ready.
    pub fn start(
        mut link: T,
        config: &FlightConfig,
        what: String,
        child: Option<Owned>,
    ) -> Result<Self, LinkError> {
        let mut tx = vec![0u8; MAX_MESSAGE];
        let mut rx = vec![0u8; MAX_MESSAGE];
        let n = config.encode(&mut tx).map_err(LinkError::Message)?;
        link.send(&tx[..n])?;
        let m = link.recv(&mut rx).map_err(|e| match e {
            LinkError::Timeout(_) => LinkError::Timeout("its configuration"),
            e => e,
        })?;
        decode_ready(&rx[..m])
            .map_err(LinkError::Message)?
            .map_err(LinkError::Boot)?;
        Ok(Self {
            link,
            what,
            tx,
            rx,
            child,
            finished: false,
            deadline: None,
            discarded: 0,
        })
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
        }
        .encode(&mut self.tx)
        .map_err(LinkError::Message)?;
        self.link.send(&self.tx[..n])?;
        let (frame, reply) = loop {
            let m = match self.link.recv(&mut self.rx) {
                Ok(m) => m,
                Err(LinkError::Timeout(_)) if self.deadline.is_some() => return Ok(false),
                Err(e) => return Err(e),
            };
            let reply = decode_reply(&self.rx[..m]).map_err(LinkError::Message)?;
            let frame = match reply.actuators {
                None => None,
                Some(bytes) => {
                    let (frame, echoed) = ActuatorFrame::from_wire(bytes)
                        .map_err(|e| LinkError::Message(MessageError::Frame(e)))?;
                    if echoed < stamp && self.deadline.is_some() {
                        // The late answer to a tick already given up on.
                        self.discarded += 1;
                        continue;
                    }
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
            break (frame, reply);
        };
        out.actuators = frame;
        out.report = reply.report;
        out.downlink.clear();
        out.downlink.extend(reply.telemetry().map(<[u8]>::to_vec));
        Ok(true)
    }

    fn set_deadline(&mut self, deadline: Option<WallDuration>) -> Result<(), LinkError> {
        self.deadline = deadline;
        self.link.set_timeout(deadline.or(Some(ANSWER_TIMEOUT)))
    }

    fn discarded(&self) -> u64 {
        self.discarded
    }

    fn finish(&mut self) -> Result<Option<RunSummary>, LinkError> {
        if self.finished {
            return Ok(None);
        }
        self.finished = true;
        let n = encode_stop(&mut self.tx).map_err(LinkError::Message)?;
        self.link.send(&self.tx[..n])?;
        let m = self.link.recv(&mut self.rx)?;
        let summary = RunSummary::decode(&self.rx[..m]).map_err(LinkError::Message)?;
        if let Some(c) = &mut self.child {
            c.end(WallDuration::from_secs(5));
        }
        Ok(Some(summary))
    }

    fn local(&self) -> Option<&FlightSoftware<ArlController>> {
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
    /// In a flight computer someone else started, listening at this address.
    Connect(Endpoint),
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
    fn set_deadline(&mut self, d: Option<WallDuration>) -> Result<(), LinkError> {
        self.inner.set_deadline(d)
    }
    fn discarded(&self) -> u64 {
        self.inner.discarded()
    }
    fn finish(&mut self) -> Result<Option<RunSummary>, LinkError> {
        self.inner.finish()
    }
    fn local(&self) -> Option<&FlightSoftware<ArlController>> {
        self.inner.local()
    }
    fn describe(&self) -> String {
        self.inner.describe()
    }
    fn pid(&self) -> Option<u32> {
        self.inner.pid()
    }
}

/// The line `fsw-node` prints once it listens: `fsw-node: listening on udp:127.0.0.1:4000`.
pub const LISTENING: &str = "fsw-node: listening on ";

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

/// Starts the flight computer `placement` names, configured with `config`.
pub fn start(
    placement: &Placement,
    config: &FlightConfig,
) -> Result<Box<dyn FlightComputer>, LinkError> {
    match placement {
        Placement::InProcess => Err(LinkError::Start(
            "the in-process flight software is built by the simulation".into(),
        )),
        Placement::Connect(at) => {
            let link = Datagram::connect(at)?;
            let f = Linked::start(link, config, format!("flight computer at {at}"), None)?;
            Ok(Box::new(f))
        }
        Placement::Process { link, node } => {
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
            let mut child = Process::new(node)
                .args(["--listen", &listen, "--once", "--idle-timeout", "30"])
                .stdin(Stdio::null())
                .stdout(Stdio::piped())
                .spawn()
                .map_err(io(format!("cannot start {}", node.display())))?;
            let out = child.stdout.take();
            let owned = Owned::new(child, "flight computer process");
            let at = announced(out.ok_or_else(|| LinkError::Start("no output".into()))?)?;
            let what = format!("process {} over {at}", owned.pid());
            let link = Datagram::connect(&at)?;
            let f = Linked::start(link, config, what, Some(owned))?;
            Ok(Box::new(WithScratch {
                inner: f,
                _dir: dir,
            }))
        }
        Placement::Qemu { qemu, firmware } => crate::qemu::start(qemu, firmware, config),
    }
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
