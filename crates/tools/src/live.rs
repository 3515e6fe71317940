//! The live view: Foxglove's WebSocket server, fed by the writer thread with every message it
//! writes to the file (same topics, schemas, encodings and bytes), so a Foxglove connection shows
//! what the log will hold.
//!
//! - The server has the time capability and broadcasts the log time as it goes, so the viewer's
//!   clock reads the run's time (its epoch plus simulated time), not the browser's.
//! - The latched channels (the events and the commands) keep their first and latest messages,
//!   and a client that subscribes to one late is sent them, so it sees the start-up events too;
//!   the event history keeps its latest, which holds the events before it.
//! - Stopping with clients connected lingers a bounded while first, so that the last messages
//!   (the verdicts) leave the server's queues before the connections close.
//! - Viewers cost the run little however many there are and however slowly they read:
//!   - the messages are fanned out to them on a thread of their own, fed through a bounded
//!     queue the writer thread never waits on;
//!   - every copy to a viewer (a message, or the clock) comes out of one budget,
//!     [`FANOUT_PER_S`] copies per wall-clock second: a channel is served at most [`LIVE_HZ`]
//!     messages a second and less when many viewers share the budget (a run faster than real
//!     time is shown thinned, as no viewer could draw it faster), and so is the clock;
//!   - the latched channels are served whole (they are rare: events, commands), and their copies
//!     and a joining viewer's replay are paid from the same budget: until they are, the other
//!     channels and the clock wait ([`Budget`]);
//!   - the server queues at most [`BACKLOG`] messages for a viewer, dropping the oldest for one
//!     that falls behind, and the kernel at most [`SEND_BUFFER`] bytes;
//!   - a viewer that reads nothing for [`STALL`] (its socket's window closed all that while) is
//!     disconnected by the kernel (`TCP_USER_TIMEOUT`), which also ends the server's wait on its
//!     socket; the viewers that left before the end are counted ([`LiveStats`]).

use std::collections::HashSet;
use std::collections::{BTreeMap, HashMap, VecDeque};
use std::net::SocketAddr;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::mpsc::{Receiver, SyncSender, sync_channel};
use std::sync::{Arc, Mutex, PoisonError};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use foxglove::websocket::{Capability, ChannelView, Client, ServerListener};
use foxglove::{
    ChannelId, Context, PartialMetadata, RawChannel, Schema, WebSocketServer, WebSocketServerHandle,
};

use crate::logger::LogError;
use crate::schema::ChannelSchema;

/// How long stopping waits for the server's tasks (closing connections) before dropping them.
const STOP_TIMEOUT: Duration = Duration::from_secs(2);
/// How long stopping lingers while clients are connected, for them to receive the last
/// messages: far more than loopback or a LAN needs to drain the server's queues.
const LINGER: Duration = Duration::from_millis(750);
/// Log time (ns) between two time broadcasts: the viewer's clock moves at 50 Hz.
const TIME_EVERY_NS: u64 = 20_000_000;
/// Messages per wall-clock second a channel (and the clock) is served at most (the viewer's own
/// alert is above 60 Hz); a real-time run's channels, at 50 Hz or less, are served whole.
pub(crate) const LIVE_HZ: f64 = 60.0;
/// Copies per wall-clock second made at most, over every channel, the clock and every viewer
/// (a message or a time broadcast to each viewer subscribed is a copy): one viewer is served
/// every channel at [`LIVE_HZ`]; with more, each channel's rate and the clock's come down to
/// this shared among them. A copy costs the server about 10 µs of CPU (tungstenite zero-fills
/// its 128 KiB read buffer each time the connection's task wakes, then the framing, a send, the
/// loopback), so this is about 2 % of a core however many viewers.
pub(crate) const FANOUT_PER_S: f64 = 2_000.0;
/// The kernel's send buffer for each viewer (bytes; Linux doubles it for its bookkeeping): what
/// a viewer that stops reading is sent before its socket is full, and its kernel memory
/// (4 MiB each by the system's autotuning otherwise). Far more than a LAN viewer needs at the
/// [`FANOUT_PER_S`] rate.
const SEND_BUFFER: usize = 64 * 1024;
/// How long a viewer's socket may stay full (it reads nothing) before the kernel ends its
/// connection (the kernel checks at its window probes, so it ends within about 1.3× this): a
/// viewer that pauses stays, as its own kernel keeps reading for it meanwhile (its receive
/// buffer grows to megabytes for a reader), and one that never reads goes.
pub const STALL: Duration = Duration::from_secs(5);
/// Messages a channel may be served at once beyond its rate (the writer thread's batches).
const BURST: f64 = 8.0;
/// Messages the server queues per viewer, data and control alike, before it drops the oldest
/// data for it: its memory per viewer. (The SDK then means to disconnect a viewer whose control
/// queue is full, but waits on its socket to tell it, which a viewer that never reads leaves
/// full.)
const BACKLOG: usize = 128;
/// Messages the feeder thread's queue holds; past it, messages of the channels not latched are
/// left out.
const FEED_QUEUE: usize = 1024;
/// Messages a [`Latch::FirstAndLatest`] channel keeps from its start, and of its latest.
const LATCHED_FIRST: usize = 64;
const LATCHED_LAST: usize = 64;
/// Copies the latched channels may run ahead of the budget before the other channels wait
/// (0.1 s of the budget).
const DEBT_FREE: f64 = FANOUT_PER_S / 10.0;

/// How a channel is served to the viewers.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Latch {
    /// Within its share of the budget (thinned when the viewers are many or the run is fast),
    /// nothing kept for a viewer joining late.
    Thinned,
    /// Whole; a viewer that subscribes late is sent its first and latest messages.
    FirstAndLatest,
    /// Whole; a viewer that subscribes late is sent its latest message.
    Latest,
}

/// A latched channel's messages: (log time, bytes), its first and its latest.
struct Latched {
    first: Vec<(u64, Vec<u8>)>,
    last: VecDeque<(u64, Vec<u8>)>,
    /// Messages kept from the start, and of the latest.
    first_len: usize,
    last_len: usize,
}

impl Latched {
    fn new(latch: Latch) -> Self {
        let (first_len, last_len) = match latch {
            Latch::Thinned => (0, 0),
            Latch::FirstAndLatest => (LATCHED_FIRST, LATCHED_LAST),
            Latch::Latest => (0, 1),
        };
        Self {
            first: Vec::new(),
            last: VecDeque::new(),
            first_len,
            last_len,
        }
    }

    fn push(&mut self, t_ns: u64, data: &[u8]) {
        if self.first.len() < self.first_len {
            self.first.push((t_ns, data.to_vec()));
            return;
        }
        if self.last_len == 0 {
            return;
        }
        if self.last.len() == self.last_len {
            self.last.pop_front();
        }
        self.last.push_back((t_ns, data.to_vec()));
    }

    /// What a viewer subscribing now is sent, oldest first.
    fn kept(&self) -> impl Iterator<Item = &(u64, Vec<u8>)> {
        self.first.iter().chain(self.last.iter())
    }
}

/// The copies made outside the channels' shares (the latched channels' and the replays to
/// joining viewers), owed to the budget: paid back at [`FANOUT_PER_S`] copies a second, during
/// which the shared channels and the clock are not served. So the copies of a run, whatever its
/// events and its viewers' comings, stay [`FANOUT_PER_S`] a second plus [`DEBT_FREE`].
#[derive(Debug)]
pub(crate) struct Budget {
    /// Copies owed, and when last paid down.
    owed: Mutex<(f64, Option<Instant>)>,
}

impl Budget {
    fn new() -> Self {
        Self {
            owed: Mutex::new((0.0, None)),
        }
    }

    /// `copies` made at `now` outside the shares.
    fn charge(&self, copies: usize, now: Instant) {
        let mut owed = self.owed.lock().unwrap_or_else(PoisonError::into_inner);
        Self::pay(&mut owed, now);
        owed.0 += copies as f64;
    }

    /// Whether the shared channels and the clock must wait at `now`: more than [`DEBT_FREE`]
    /// copies still owed.
    fn in_debt(&self, now: Instant) -> bool {
        let mut owed = self.owed.lock().unwrap_or_else(PoisonError::into_inner);
        Self::pay(&mut owed, now);
        owed.0 > DEBT_FREE
    }

    fn pay(owed: &mut (f64, Option<Instant>), now: Instant) {
        if let Some(at) = owed.1 {
            let paid = now.saturating_duration_since(at).as_secs_f64() * FANOUT_PER_S;
            owed.0 = (owed.0 - paid).max(0.0);
        }
        owed.1 = Some(now);
    }
}

/// The latched channels by the SDK's channel id, shared with the server's listener.
type LatchedChannels = Arc<Mutex<HashMap<ChannelId, (Arc<RawChannel>, Latched)>>>;

/// What the live view tells of its viewers at the end of the run.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct LiveStats {
    /// Viewers that connected.
    pub viewers: usize,
    /// Of them, those whose connection ended before the run did: they left, or read nothing
    /// for [`STALL`] and were disconnected.
    pub left_early: usize,
}

/// Viewers connected and gone, counted by the server's listener.
#[derive(Default)]
struct Counts {
    connected: AtomicUsize,
    left_early: AtomicUsize,
    /// Set once the run has ended: the connections closed from then on are the server's.
    ending: AtomicBool,
}

/// Sends a latched channel's messages to a client that subscribes to it (charged to the
/// budget), and counts viewers.
struct Replay(LatchedChannels, Arc<Counts>, Arc<Budget>);

impl ServerListener for Replay {
    fn on_client_connect(&self) {
        self.1.connected.fetch_add(1, Ordering::Relaxed);
    }

    fn on_client_disconnect(&self) {
        if !self.1.ending.load(Ordering::Relaxed) {
            self.1.left_early.fetch_add(1, Ordering::Relaxed);
        }
    }

    fn on_subscribe(&self, client: Client, channel: ChannelView) {
        let Some(sink) = client.sink_id() else {
            return;
        };
        let latched = self.0.lock().unwrap_or_else(PoisonError::into_inner);
        if let Some((raw, kept)) = latched.get(&channel.id()) {
            let mut copies = 0;
            for (t_ns, data) in kept.kept() {
                raw.log_with_meta_to_sink(
                    data,
                    PartialMetadata {
                        log_time: Some(*t_ns),
                    },
                    Some(sink),
                );
                copies += 1;
            }
            self.2.charge(copies, Instant::now());
        }
    }
}

/// What the writer thread hands the feeder thread, in file order.
enum Job {
    /// The file's channel id, the SDK's channel, how it is latched.
    Channel(u16, Arc<RawChannel>, Latch),
    /// The file's channel id, log time (ns), bytes.
    Message(u16, u64, Vec<u8>),
}

/// The feeder thread's side: the server and its channels. Fanning a message out to every viewer
/// (a copy into each one's queue) is done here, off the writer thread, so that however many
/// viewers there are, the writer (and a lockstep run waiting on it) never waits for them.
struct Feed {
    server: WebSocketServerHandle,
    channels: BTreeMap<u16, Arc<RawChannel>>,
    latched: LatchedChannels,
    /// Log time last broadcast as the server's time, and when (wall clock).
    time_ns: Option<(u64, Instant)>,
    /// Viewers connected, as last counted, for the writer thread's rate.
    viewers: Arc<AtomicUsize>,
    budget: Arc<Budget>,
}

impl Feed {
    fn run(mut self, jobs: Receiver<Job>) -> Self {
        for job in jobs {
            match job {
                Job::Channel(id, channel, latch) => {
                    if latch != Latch::Thinned {
                        self.latched
                            .lock()
                            .unwrap_or_else(PoisonError::into_inner)
                            .insert(channel.id(), (Arc::clone(&channel), Latched::new(latch)));
                    }
                    self.channels.insert(id, channel);
                }
                Job::Message(id, t_ns, data) => self.publish(id, t_ns, &data),
            }
        }
        self
    }

    fn publish(&mut self, id: u16, t_ns: u64, data: &[u8]) {
        let Some(channel) = self.channels.get(&id) else {
            return;
        };
        channel.log_with_meta(
            data,
            PartialMetadata {
                log_time: Some(t_ns),
            },
        );
        let viewers = self.server.client_count();
        self.viewers.store(viewers, Ordering::Relaxed);
        let now = Instant::now();
        {
            let mut latched = self.latched.lock().unwrap_or_else(PoisonError::into_inner);
            if let Some((_, kept)) = latched.get_mut(&channel.id()) {
                kept.push(t_ns, data);
                // Served whole, outside the shares: owed.
                self.budget.charge(viewers, now);
            }
        }
        // Every 20 ms of log time, and no more often than the clock's share of the budget
        // (a broadcast is a copy to each viewer), nor while the latched channels' copies are owed.
        let hz = share(viewers, self.channels.len());
        let due = self.time_ns.is_none_or(|(t, at)| {
            t_ns >= t.saturating_add(TIME_EVERY_NS)
                && now.duration_since(at).as_secs_f64() * hz >= 1.0
                && !self.budget.in_debt(now)
        });
        if due {
            self.server.broadcast_time(t_ns);
            self.time_ns = Some((t_ns, now));
        }
    }
}

/// Messages a second each channel not latched, and the clock, may be served with `viewers`
/// connected and `channels` served: [`LIVE_HZ`], or their share of [`FANOUT_PER_S`] (the clock
/// counted as one more channel).
fn share(viewers: usize, channels: usize) -> f64 {
    let copies_per_message = viewers.max(1) as f64 * (channels + 1) as f64;
    (FANOUT_PER_S / copies_per_message).min(LIVE_HZ)
}

/// This process's sockets' descriptors (Linux: `/proc/self/fd`, each link `socket:[inode]`).
#[cfg(target_os = "linux")]
fn sockets() -> Vec<i32> {
    let Ok(dir) = std::fs::read_dir("/proc/self/fd") else {
        return Vec::new();
    };
    dir.filter_map(|e| {
        let e = e.ok()?;
        let link = std::fs::read_link(e.path()).ok()?;
        link.to_str()?.starts_with("socket:").then_some(())?;
        e.file_name().to_str()?.parse().ok()
    })
    .collect()
}

/// Bounds what each viewer may hold of the kernel and how long it may read nothing: sets
/// [`SEND_BUFFER`] and [`STALL`] (`SO_SNDBUF`, `TCP_USER_TIMEOUT`) on the server's listening
/// socket, which every accepted connection inherits. The SDK binds the socket itself and does
/// not hand it out, so it is found among this process's sockets: the one listening on `addr`'s
/// port. Whether it was found and set.
#[cfg(target_os = "linux")]
fn bound_viewers(addr: SocketAddr) -> bool {
    use std::os::fd::BorrowedFd;
    for fd in sockets() {
        // SAFETY: `fd` was listed just now among this process's open sockets, and is only
        // borrowed for the calls below. Another thread may close it meanwhile: the queries then
        // fail (EBADF) and it is passed over, or find another socket there, which the checks
        // tell apart. Only the one listening on `addr`'s port is changed: the server's, which
        // it closes only when stopped (`Live::stop`, after this has returned).
        let fd = unsafe { BorrowedFd::borrow_raw(fd) };
        let socket = socket2::SockRef::from(&fd);
        let listening = socket.is_listener().unwrap_or(false);
        let here = socket
            .local_addr()
            .ok()
            .and_then(|a| a.as_socket())
            .is_some_and(|a| a.port() == addr.port());
        if listening && here {
            return socket.set_send_buffer_size(SEND_BUFFER).is_ok()
                && socket.set_tcp_user_timeout(Some(STALL)).is_ok();
        }
    }
    false
}

/// A running server and the channels it serves, keyed by their MCAP channel id.
pub(crate) struct Live {
    /// The server's own runtime, so that nothing outlives [`Live::stop`].
    runtime: Option<tokio::runtime::Runtime>,
    /// The feeder thread and its queue.
    feed: Option<(SyncSender<Job>, JoinHandle<Feed>)>,
    context: Arc<Context>,
    /// The file's ids of the latched channels, served whole.
    whole: HashSet<u16>,
    /// What the latched channels' copies owe, shared with the feeder thread and the listener.
    budget: Arc<Budget>,
    /// Each other channel's allowance: messages it may be served now, and when it was counted.
    allowance: HashMap<u16, (f64, Instant)>,
    /// Channels served.
    channels: usize,
    /// Viewers connected, as the feeder thread last counted them.
    viewers: Arc<AtomicUsize>,
    /// Viewers connected and gone, counted by the server.
    counts: Arc<Counts>,
    addr: SocketAddr,
}

impl Live {
    /// Starts a server listening on `addr` (port 0: one the OS picks; [`Live::addr`] tells).
    pub(crate) fn start(addr: SocketAddr) -> Result<Self, LogError> {
        let error = |reason: String| LogError::Live { addr, reason };
        // One worker: the server only forwards what the feeder thread hands it.
        let runtime = tokio::runtime::Builder::new_multi_thread()
            .worker_threads(1)
            .thread_name("live-view")
            .enable_all()
            .build()
            .map_err(|e| error(format!("cannot start its runtime: {e}")))?;
        let context = Context::new();
        // IPv6 literals need their brackets in the SDK's "host:port".
        let host = match addr {
            SocketAddr::V4(a) => a.ip().to_string(),
            SocketAddr::V6(a) => format!("[{}]", a.ip()),
        };
        let latched = LatchedChannels::default();
        let counts = Arc::new(Counts::default());
        let budget = Arc::new(Budget::new());
        let server = runtime
            .block_on(
                WebSocketServer::new()
                    .name("freeflyer")
                    .capabilities([Capability::Time])
                    .message_backlog_size(BACKLOG)
                    .listener(Arc::new(Replay(
                        Arc::clone(&latched),
                        Arc::clone(&counts),
                        Arc::clone(&budget),
                    )))
                    .context(&context)
                    .tokio_runtime(runtime.handle())
                    .bind(host, addr.port())
                    .start(),
            )
            .map_err(|e| error(e.to_string()))?;
        let bound = SocketAddr::new(addr.ip(), server.port());
        #[cfg(target_os = "linux")]
        if !bound_viewers(bound) {
            return Err(error(
                "cannot bound its viewers' sockets (the listening socket was not found)".into(),
            ));
        }
        let (tx, rx) = sync_channel(FEED_QUEUE);
        let viewers = Arc::new(AtomicUsize::new(0));
        let feed = Feed {
            server,
            channels: BTreeMap::new(),
            latched,
            time_ns: None,
            viewers: Arc::clone(&viewers),
            budget: Arc::clone(&budget),
        };
        let thread = std::thread::Builder::new()
            .name("live-feed".into())
            .spawn(move || feed.run(rx))
            .map_err(|e| error(format!("cannot start its thread: {e}")))?;
        Ok(Self {
            runtime: Some(runtime),
            feed: Some((tx, thread)),
            context,
            whole: HashSet::new(),
            budget,
            allowance: HashMap::new(),
            channels: 0,
            viewers,
            counts,
            addr: bound,
        })
    }

    /// The address the server listens on.
    pub(crate) fn addr(&self) -> SocketAddr {
        self.addr
    }

    /// Serves the file's channel `id` on `topic` with `schema`, as `latch` says: a latched
    /// one's kept messages are also sent to each client that subscribes later.
    pub(crate) fn add_channel(
        &mut self,
        id: u16,
        topic: &str,
        schema: &ChannelSchema,
        latch: Latch,
    ) -> Result<(), LogError> {
        let channel = self
            .context
            .channel_builder(topic)
            .schema(Schema::new(
                schema.name.clone(),
                schema.encoding.clone(),
                schema.data.clone(),
            ))
            .message_encoding(schema.message_encoding.clone())
            .build_raw()
            .map_err(|e| LogError::Live {
                addr: self.addr,
                reason: format!("cannot serve {topic}: {e}"),
            })?;
        if latch != Latch::Thinned {
            self.whole.insert(id);
        }
        self.channels += 1;
        if let Some((tx, _)) = &self.feed {
            // Waits for room: a channel is declared once.
            let _ = tx.send(Job::Channel(id, channel, latch));
        }
        Ok(())
    }

    /// Hands a message of channel `id` at log time `t_ns` to the feeder thread, which sends it to
    /// the viewers subscribed to it; never waits but for a latched channel's (the server queues
    /// per viewer and drops for one that falls behind). A channel over its rate, or a message
    /// finding the feeder's queue full, is left out.
    pub(crate) fn publish(&mut self, id: u16, t_ns: u64, data: &[u8]) {
        let Some((tx, _)) = &self.feed else {
            return;
        };
        if self.whole.contains(&id) {
            let _ = tx.send(Job::Message(id, t_ns, data.to_vec()));
            return;
        }
        // A token bucket: LIVE_HZ a second, or the fan-out's share, BURST at most; nothing
        // while the latched channels' copies are owed.
        let hz = share(self.viewers.load(Ordering::Relaxed), self.channels);
        let now = Instant::now();
        if self.budget.in_debt(now) {
            return;
        }
        let (tokens, at) = self.allowance.entry(id).or_insert((BURST, now));
        *tokens = (*tokens + now.duration_since(*at).as_secs_f64() * hz).min(BURST);
        *at = now;
        if *tokens < 1.0 {
            return;
        }
        *tokens -= 1.0;
        let _ = tx.try_send(Job::Message(id, t_ns, data.to_vec()));
    }

    /// Closes every connection and stops the server and its runtime; what it tells of its
    /// viewers. Idempotent.
    pub(crate) fn stop(&mut self) -> LiveStats {
        let stats = |counts: &Counts| LiveStats {
            viewers: counts.connected.load(Ordering::Relaxed),
            left_early: counts.left_early.load(Ordering::Relaxed),
        };
        // The run has ended: connections closed from now on are not counted as left early.
        self.counts.ending.store(true, Ordering::Relaxed);
        // Everything handed over is served first.
        let Some((tx, thread)) = self.feed.take() else {
            return stats(&self.counts);
        };
        drop(tx);
        let Ok(feed) = thread.join() else {
            return stats(&self.counts);
        };
        let Feed {
            server, channels, ..
        } = feed;
        if server.client_count() > 0 {
            std::thread::sleep(LINGER);
        }
        for channel in channels.into_values() {
            channel.close();
        }
        let Some(runtime) = self.runtime.take() else {
            return stats(&self.counts);
        };
        let done = server.stop();
        runtime.block_on(async {
            let _ = tokio::time::timeout(STOP_TIMEOUT, done.wait()).await;
        });
        runtime.shutdown_timeout(STOP_TIMEOUT);
        stats(&self.counts)
    }
}

impl Drop for Live {
    fn drop(&mut self) {
        let _ = self.stop();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// However many viewers and channels, the copies made per second (each channel's rate and
    /// the clock's, to every viewer) stay within the budget, and one viewer of the log's
    /// channels is served each at the full rate.
    #[test]
    fn the_viewers_share_one_budget() {
        for viewers in 0..=1000 {
            for channels in 1..=64 {
                let hz = share(viewers, channels);
                let copies = hz * viewers as f64 * (channels + 1) as f64;
                assert!(
                    copies <= FANOUT_PER_S * (1.0 + 1e-12),
                    "{viewers} × {channels}"
                );
                assert!(hz > 0.0 && hz <= LIVE_HZ);
            }
        }
        assert_eq!(share(1, 25), LIVE_HZ);
        assert!(share(2, 25) < LIVE_HZ);
    }

    /// Copies made outside the shares are paid back at the budget's rate, the shared channels
    /// waiting meanwhile, and [`DEBT_FREE`] copies never make them wait.
    #[test]
    fn latched_copies_are_paid_from_the_budget() {
        let t0 = Instant::now();
        let budget = Budget::new();
        assert!(!budget.in_debt(t0));
        budget.charge(DEBT_FREE as usize, t0);
        assert!(!budget.in_debt(t0), "within the free allowance");
        // 200 viewers joining, each replayed 20 messages: 4 000 copies, 2 s of the budget.
        budget.charge(4_000, t0);
        let at = |s: f64| t0 + Duration::from_secs_f64(s);
        assert!(budget.in_debt(at(0.5)));
        assert!(budget.in_debt(at(1.9)));
        // Owed 4 200 at t0; 2 000 a second paid: 200 (the free allowance) left at 2.0 s.
        assert!(!budget.in_debt(at(2.0 + 1e-6)));
        // Paid down is not credit: a later charge is owed in full.
        budget.charge(4_000, at(10.0));
        assert!(budget.in_debt(at(10.5)));
    }

    /// The history keeps only its latest (it holds the events before it); the events their
    /// first and latest; a shared channel nothing.
    #[test]
    fn each_latch_keeps_what_a_late_viewer_needs() {
        let kept = |latch: Latch, n: u64| {
            let mut l = Latched::new(latch);
            for t in 0..n {
                l.push(t, &t.to_le_bytes());
            }
            l.kept().map(|(t, _)| *t).collect::<Vec<u64>>()
        };
        assert_eq!(kept(Latch::Latest, 300), vec![299]);
        assert_eq!(kept(Latch::Thinned, 300), Vec::<u64>::new());
        let events = kept(Latch::FirstAndLatest, 300);
        assert_eq!(events.len(), LATCHED_FIRST + LATCHED_LAST);
        assert_eq!(events[..LATCHED_FIRST], (0..64).collect::<Vec<u64>>()[..]);
        assert_eq!(
            events[LATCHED_FIRST..],
            (236..300).collect::<Vec<u64>>()[..]
        );
        assert_eq!(
            kept(Latch::FirstAndLatest, 10),
            (0..10).collect::<Vec<u64>>()
        );
    }
}
