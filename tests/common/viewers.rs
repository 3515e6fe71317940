//! Foxglove WebSocket viewers that never read: each connects, reads the server's advertisements,
//! subscribes to every channel advertised, and then holds its socket without reading from it
//! again, as a stuck or hostile viewer does (or reads on, to compare). The live view must shed them (`tests/live.rs`) and
//! they must cost a run little (`benches/live_viewers.rs`).
//!
//! Loopback only; the sockets close when the [`Silent`] viewers are dropped.

use std::io::ErrorKind;
use std::net::{SocketAddr, TcpStream};
use std::time::{Duration, Instant};

use serde_json::{Value, json};
use tungstenite::client::IntoClientRequest;
use tungstenite::{Message, WebSocket};

/// The subprotocol the SDK's server negotiates.
const SUBPROTOCOL: &str = "foxglove.sdk.v1";

/// A viewer subscribed to every channel; one that never reads just never calls
/// [`Silent::read`].
pub struct Silent {
    socket: WebSocket<TcpStream>,
    /// Channels it subscribed to.
    pub channels: usize,
}

/// Connects to `addr`, retrying until `patience` runs out, and completes the handshake.
fn connect(addr: SocketAddr, patience: Duration) -> Result<WebSocket<TcpStream>, String> {
    if !addr.ip().is_loopback() {
        return Err(format!("{addr} is not loopback"));
    }
    let deadline = Instant::now() + patience;
    let stream = loop {
        match TcpStream::connect(addr) {
            Ok(s) => break s,
            Err(e) if Instant::now() >= deadline => return Err(format!("connect {addr}: {e}")),
            Err(_) => std::thread::sleep(Duration::from_millis(20)),
        }
    };
    stream
        .set_read_timeout(Some(Duration::from_millis(200)))
        .map_err(|e| e.to_string())?;
    let mut request = format!("ws://{addr}")
        .into_client_request()
        .map_err(|e| e.to_string())?;
    let protocol = SUBPROTOCOL.parse().map_err(|_| "header".to_string())?;
    request
        .headers_mut()
        .insert("Sec-WebSocket-Protocol", protocol);
    let (socket, _) =
        tungstenite::client(request, stream).map_err(|e| format!("handshake {addr}: {e}"))?;
    Ok(socket)
}

impl Silent {
    /// One viewer: connects, waits (at most `patience`) for the advertisement of the channels,
    /// subscribes to them all, and reads no more.
    pub fn open(addr: SocketAddr, patience: Duration) -> Result<Self, String> {
        let mut socket = connect(addr, patience)?;
        let deadline = Instant::now() + patience;
        let ids = loop {
            if Instant::now() >= deadline {
                return Err(format!("{addr}: no channels advertised in {patience:?}"));
            }
            match socket.read() {
                Ok(Message::Text(text)) => {
                    let v: Value = serde_json::from_str(&text).map_err(|e| e.to_string())?;
                    if v["op"] == "advertise" {
                        let ids: Vec<u64> = v["channels"]
                            .as_array()
                            .map(|cs| cs.iter().filter_map(|c| c["id"].as_u64()).collect())
                            .unwrap_or_default();
                        if !ids.is_empty() {
                            break ids;
                        }
                    }
                }
                Ok(_) => {}
                Err(tungstenite::Error::Io(e))
                    if matches!(e.kind(), ErrorKind::WouldBlock | ErrorKind::TimedOut) => {}
                Err(e) => return Err(format!("{addr}: {e}")),
            }
        };
        let subscriptions: Vec<Value> = ids
            .iter()
            .enumerate()
            .map(|(i, id)| json!({ "id": i, "channelId": id }))
            .collect();
        let subscribe = json!({ "op": "subscribe", "subscriptions": subscriptions });
        socket
            .send(Message::text(subscribe.to_string()))
            .map_err(|e| format!("{addr}: subscribe: {e}"))?;
        Ok(Self {
            socket,
            channels: ids.len(),
        })
    }

    /// `n` of them, opened one after the other.
    pub fn open_many(addr: SocketAddr, n: usize, patience: Duration) -> Result<Vec<Self>, String> {
        (0..n).map(|_| Self::open(addr, patience)).collect()
    }

    /// Reads one message, waiting at most the socket's 200 ms: `Some(Some(log time))` for
    /// message data (opcode 1), `Some(None)` for anything else or nothing yet, `None` once the
    /// connection has ended.
    pub fn read(&mut self) -> Option<Option<u64>> {
        match self.socket.read() {
            Ok(Message::Binary(data)) if data.first() == Some(&1) => Some(
                data.get(5..13)
                    .and_then(|b| b.try_into().ok())
                    .map(u64::from_le_bytes),
            ),
            Ok(Message::Close(_)) => None,
            Ok(_) => Some(None),
            Err(tungstenite::Error::Io(e))
                if matches!(e.kind(), ErrorKind::WouldBlock | ErrorKind::TimedOut) =>
            {
                Some(None)
            }
            Err(_) => None,
        }
    }
}
