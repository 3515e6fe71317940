//! The live view: Foxglove's WebSocket server, fed by the writer thread with every message it
//! writes to the file (same topics, schemas, encodings and bytes), so a Foxglove connection shows
//! what the log will hold.
//!
//! - The server has the time capability and broadcasts the log time as it goes, so the viewer's
//!   clock reads the run's time (its epoch plus simulated time), not the browser's.
//! - The latched channels (the events and the commands) keep their first and latest messages,
//!   and a client that subscribes to one late is sent them, so it sees the start-up events too.
//! - Stopping with clients connected lingers a bounded while first, so that the last messages
//!   (the verdicts) leave the server's queues before the connections close.

use std::collections::{BTreeMap, HashMap, VecDeque};
use std::net::SocketAddr;
use std::sync::{Arc, Mutex, PoisonError};
use std::time::Duration;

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
/// Messages a latched channel keeps from its start, and of its latest.
const LATCHED_FIRST: usize = 64;
const LATCHED_LAST: usize = 64;

/// A latched channel's messages: (log time, bytes), its first and its latest.
#[derive(Default)]
struct Latched {
    first: Vec<(u64, Vec<u8>)>,
    last: VecDeque<(u64, Vec<u8>)>,
}

impl Latched {
    fn push(&mut self, t_ns: u64, data: &[u8]) {
        if self.first.len() < LATCHED_FIRST {
            self.first.push((t_ns, data.to_vec()));
            return;
        }
        if self.last.len() == LATCHED_LAST {
            self.last.pop_front();
        }
        self.last.push_back((t_ns, data.to_vec()));
    }
}

/// The latched channels by the SDK's channel id, shared with the server's listener.
type LatchedChannels = Arc<Mutex<HashMap<ChannelId, (Arc<RawChannel>, Latched)>>>;

/// Sends a latched channel's messages to a client that subscribes to it.
struct Replay(LatchedChannels);

impl ServerListener for Replay {
    fn on_subscribe(&self, client: Client, channel: ChannelView) {
        let Some(sink) = client.sink_id() else {
            return;
        };
        let latched = self.0.lock().unwrap_or_else(PoisonError::into_inner);
        if let Some((raw, kept)) = latched.get(&channel.id()) {
            for (t_ns, data) in kept.first.iter().chain(kept.last.iter()) {
                raw.log_with_meta_to_sink(
                    data,
                    PartialMetadata {
                        log_time: Some(*t_ns),
                    },
                    Some(sink),
                );
            }
        }
    }
}

/// A running server and the channels it serves, keyed by their MCAP channel id.
pub(crate) struct Live {
    /// The server's own runtime, so that nothing outlives [`Live::stop`].
    runtime: Option<tokio::runtime::Runtime>,
    server: Option<WebSocketServerHandle>,
    context: Arc<Context>,
    channels: BTreeMap<u16, Arc<RawChannel>>,
    latched: LatchedChannels,
    /// Log time last broadcast as the server's time.
    time_ns: Option<u64>,
    addr: SocketAddr,
}

impl Live {
    /// Starts a server listening on `addr` (port 0: one the OS picks; [`Live::addr`] tells).
    pub(crate) fn start(addr: SocketAddr) -> Result<Self, LogError> {
        let error = |reason: String| LogError::Live { addr, reason };
        // One worker: the server only forwards what the writer thread hands it.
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
        let server = runtime
            .block_on(
                WebSocketServer::new()
                    .name("freeflyer")
                    .capabilities([Capability::Time])
                    .listener(Arc::new(Replay(Arc::clone(&latched))))
                    .context(&context)
                    .tokio_runtime(runtime.handle())
                    .bind(host, addr.port())
                    .start(),
            )
            .map_err(|e| error(e.to_string()))?;
        let bound = SocketAddr::new(addr.ip(), server.port());
        Ok(Self {
            runtime: Some(runtime),
            server: Some(server),
            context,
            channels: BTreeMap::new(),
            latched,
            time_ns: None,
            addr: bound,
        })
    }

    /// The address the server listens on.
    pub(crate) fn addr(&self) -> SocketAddr {
        self.addr
    }

    /// Serves the file's channel `id` on `topic` with `schema`; a `latched` one's first and
    /// latest messages are also sent to each client that subscribes later.
    pub(crate) fn add_channel(
        &mut self,
        id: u16,
        topic: &str,
        schema: &ChannelSchema,
        latched: bool,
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
        if latched {
            self.latched
                .lock()
                .unwrap_or_else(PoisonError::into_inner)
                .insert(channel.id(), (Arc::clone(&channel), Latched::default()));
        }
        self.channels.insert(id, channel);
        Ok(())
    }

    /// Sends a message of channel `id` at log time `t_ns` to the clients subscribed to it;
    /// never waits (the server queues per client and drops for a client that falls behind).
    pub(crate) fn publish(&mut self, id: u16, t_ns: u64, data: &[u8]) {
        let Some(channel) = self.channels.get(&id) else {
            return;
        };
        channel.log_with_meta(
            data,
            PartialMetadata {
                log_time: Some(t_ns),
            },
        );
        {
            let mut latched = self.latched.lock().unwrap_or_else(PoisonError::into_inner);
            if let Some((_, kept)) = latched.get_mut(&channel.id()) {
                kept.push(t_ns, data);
            }
        }
        if self
            .time_ns
            .is_none_or(|t| t_ns >= t.saturating_add(TIME_EVERY_NS))
            && let Some(server) = &self.server
        {
            server.broadcast_time(t_ns);
            self.time_ns = Some(t_ns);
        }
    }

    /// Closes every connection and stops the server and its runtime. Idempotent.
    pub(crate) fn stop(&mut self) {
        if let Some(server) = &self.server
            && server.client_count() > 0
        {
            std::thread::sleep(LINGER);
        }
        for channel in std::mem::take(&mut self.channels).into_values() {
            channel.close();
        }
        let Some(runtime) = self.runtime.take() else {
            return;
        };
        if let Some(server) = self.server.take() {
            let done = server.stop();
            runtime.block_on(async {
                let _ = tokio::time::timeout(STOP_TIMEOUT, done.wait()).await;
            });
        }
        runtime.shutdown_timeout(STOP_TIMEOUT);
    }
}

impl Drop for Live {
    fn drop(&mut self) {
        self.stop();
    }
}
