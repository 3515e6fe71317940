//! The live view: Foxglove's WebSocket server, fed by the writer thread with every message it
//! writes to the file (same topics, schemas, encodings and bytes), so a Foxglove connection shows
//! what the log will hold.

use std::collections::BTreeMap;
use std::net::SocketAddr;
use std::sync::Arc;
use std::time::Duration;

use foxglove::{
    Context, PartialMetadata, RawChannel, Schema, WebSocketServer, WebSocketServerHandle,
};

use crate::logger::LogError;
use crate::schema::ChannelSchema;

/// How long stopping waits for the server's tasks (closing connections) before dropping them.
const STOP_TIMEOUT: Duration = Duration::from_secs(2);

/// A running server and the channels it serves, keyed by their MCAP channel id.
pub(crate) struct Live {
    /// The server's own runtime, so that nothing outlives [`Live::stop`].
    runtime: Option<tokio::runtime::Runtime>,
    server: Option<WebSocketServerHandle>,
    context: Arc<Context>,
    channels: BTreeMap<u16, Arc<RawChannel>>,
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
        let server = runtime
            .block_on(
                WebSocketServer::new()
                    .name("freeflyer")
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
            addr: bound,
        })
    }

    /// The address the server listens on.
    pub(crate) fn addr(&self) -> SocketAddr {
        self.addr
    }

    /// Serves the file's channel `id` on `topic` with `schema`.
    pub(crate) fn add_channel(
        &mut self,
        id: u16,
        topic: &str,
        schema: &ChannelSchema,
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
        self.channels.insert(id, channel);
        Ok(())
    }

    /// Sends a message of channel `id` at log time `t_ns` to the clients subscribed to it;
    /// never waits (the server queues per client and drops for a client that falls behind).
    pub(crate) fn publish(&self, id: u16, t_ns: u64, data: &[u8]) {
        if let Some(channel) = self.channels.get(&id) {
            channel.log_with_meta(
                data,
                PartialMetadata {
                    log_time: Some(t_ns),
                },
            );
        }
    }

    /// Closes every connection and stops the server and its runtime. Idempotent.
    pub(crate) fn stop(&mut self) {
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
