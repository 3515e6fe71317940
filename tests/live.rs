//! `fsw-sim --live`: a Foxglove WebSocket client on loopback sees the run as it flies — the
//! log's channels with the log's schemas, and messages that are the log's own bytes — and the
//! log is the same as without `--live`.

mod common;
// Shared with `benches/live_viewers.rs`, which opens many.
#[allow(dead_code)]
#[path = "common/viewers.rs"]
mod viewers;

use common::Scratch;
use std::collections::BTreeMap;
use std::io::{BufRead, BufReader};
use std::net::SocketAddr;
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use foxglove::schemas::SceneUpdate;
use freeflyer::logging::{TOPIC_HOST_TIMING, TOPIC_LINK};
use serde_json::{Value, json};
use tungstenite::client::IntoClientRequest;
use tungstenite::stream::MaybeTlsStream;
use tungstenite::{Message, WebSocket};

/// The housekeeping channel the client subscribes to (the status structure, with the mode),
/// looked up by topic in the advertisement.
const TELEMETRY_TOPIC: &str = "/fsw/status";
const SCENE_TOPIC: &str = "/scene";
/// The subprotocol the SDK's server negotiates: the `foxglove.websocket.v1` messages under
/// their SDK name (it answers 400 to the old name).
const SUBPROTOCOL: &str = "foxglove.sdk.v1";
/// Simulated (and, with --realtime, wall) seconds of each run.
const DURATION: &str = "3";
const SEED: &str = "5";
/// Messages of each subscribed channel the client waits for.
const WANTED: usize = 5;
/// Bound on every wait, so that a hung server fails the test rather than stalls it.
const PATIENCE: Duration = Duration::from_secs(60);

/// A child process, killed (by its pid) and reaped when dropped, also when the test fails.
struct Guard(Child);

impl Drop for Guard {
    fn drop(&mut self) {
        if let Ok(None) = self.0.try_wait() {
            let _ = self.0.kill();
        }
        let _ = self.0.wait();
    }
}

fn scratch(name: &str) -> Scratch {
    common::scratch("live-", name)
}

/// Starts `fsw-sim` flying station-keep for [`DURATION`] s paced by the wall clock, logging to
/// `out`, with `extra` arguments; stderr's lines come through the receiver.
fn start(out: &Path, extra: &[&str]) -> (Guard, mpsc::Receiver<String>) {
    let mut args = vec!["--duration", DURATION, "--seed", SEED, "--realtime"];
    args.extend_from_slice(extra);
    spawn(&args, out)
}

/// Starts `fsw-sim` with `args`, logging to `out`; stderr's lines come through the receiver.
fn spawn(args: &[&str], out: &Path) -> (Guard, mpsc::Receiver<String>) {
    let mut child = Command::new(env!("CARGO_BIN_EXE_fsw-sim"))
        .current_dir(env!("CARGO_TARGET_TMPDIR"))
        .args(args)
        .arg("--out")
        .arg(out)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("start fsw-sim");
    let (tx, rx) = mpsc::channel();
    if let Some(stderr) = child.stderr.take() {
        std::thread::spawn(move || {
            for line in BufReader::new(stderr).lines().map_while(Result::ok) {
                let _ = tx.send(line);
            }
        });
    }
    (Guard(child), rx)
}

/// Waits for the run to end; its stdout and exit code.
fn finish(mut guard: Guard) -> (String, Option<i32>) {
    let started = Instant::now();
    loop {
        if let Some(status) = guard.0.try_wait().expect("poll fsw-sim") {
            let mut out = String::new();
            if let Some(mut stdout) = guard.0.stdout.take() {
                let _ = std::io::Read::read_to_string(&mut stdout, &mut out);
            }
            return (out, status.code());
        }
        assert!(started.elapsed() < PATIENCE, "fsw-sim did not end");
        std::thread::sleep(Duration::from_millis(50));
    }
}

/// The address from `fsw-sim: live view on ws://ADDR ...` on stderr.
fn bound_address(stderr: &mpsc::Receiver<String>) -> SocketAddr {
    let deadline = Instant::now() + PATIENCE;
    let mut seen = Vec::new();
    while let Some(left) = deadline.checked_duration_since(Instant::now()) {
        let Ok(line) = stderr.recv_timeout(left) else {
            break;
        };
        if let Some(rest) = line.split("ws://").nth(1) {
            let addr = rest.split_whitespace().next().unwrap_or_default();
            return addr
                .parse()
                .unwrap_or_else(|e| panic!("{addr} in {line:?}: {e}"));
        }
        seen.push(line);
    }
    panic!("no live address on stderr: {seen:?}");
}

fn connect(addr: SocketAddr) -> WebSocket<MaybeTlsStream<std::net::TcpStream>> {
    assert!(addr.ip().is_loopback(), "{addr} is not loopback");
    let mut request = format!("ws://{addr}")
        .into_client_request()
        .expect("request");
    request.headers_mut().insert(
        "Sec-WebSocket-Protocol",
        SUBPROTOCOL.parse().expect("header"),
    );
    let (socket, response) = tungstenite::connect(request).expect("connect");
    assert_eq!(
        response
            .headers()
            .get("Sec-WebSocket-Protocol")
            .and_then(|v| v.to_str().ok()),
        Some(SUBPROTOCOL)
    );
    if let MaybeTlsStream::Plain(tcp) = socket.get_ref() {
        tcp.set_read_timeout(Some(Duration::from_millis(500)))
            .expect("read timeout");
    }
    socket
}

/// An advertised channel.
#[derive(Debug, Clone)]
struct Advertised {
    topic: String,
    encoding: String,
    schema_name: String,
    schema_encoding: String,
    schema: Vec<u8>,
}

fn advertised(channel: &Value) -> (u64, Advertised) {
    let text = |k: &str| channel[k].as_str().unwrap_or_default().to_owned();
    let schema_encoding = text("schemaEncoding");
    let schema = if schema_encoding == "protobuf" {
        base64(&text("schema"))
    } else {
        text("schema").into_bytes()
    };
    let id = channel["id"].as_u64().expect("channel id");
    (
        id,
        Advertised {
            topic: text("topic"),
            encoding: text("encoding"),
            schema_name: text("schemaName"),
            schema_encoding,
            schema,
        },
    )
}

/// Standard base64 (the protocol's encoding of binary schemas).
fn base64(text: &str) -> Vec<u8> {
    let value = |c: u8| match c {
        b'A'..=b'Z' => c - b'A',
        b'a'..=b'z' => c - b'a' + 26,
        b'0'..=b'9' => c - b'0' + 52,
        b'+' => 62,
        b'/' => 63,
        _ => panic!("not base64: {c}"),
    };
    let digits: Vec<u8> = text.bytes().filter(|&c| c != b'=').map(value).collect();
    let mut out = Vec::with_capacity(digits.len() * 3 / 4);
    for group in digits.chunks(4) {
        let n = group
            .iter()
            .enumerate()
            .fold(0u32, |n, (i, &d)| n | u32::from(d) << (18 - 6 * i));
        let bytes = n.to_be_bytes();
        out.extend_from_slice(&bytes[1..group.len()]);
    }
    out
}

/// What one MCAP file holds: channels by topic, and messages in file order but for the
/// wall-clock topics, which differ between any two runs.
struct Log {
    channels: BTreeMap<String, (String, String, Vec<u8>, String)>,
    messages: Vec<(String, u64, Vec<u8>)>,
}

fn keep(topic: &str) -> bool {
    topic != TOPIC_HOST_TIMING && topic != TOPIC_LINK
}

fn read_log(path: &Path) -> Log {
    let bytes = std::fs::read(path).expect("read log");
    let summary = mcap::Summary::read(&bytes)
        .expect("summary")
        .expect("indexed");
    let channels = summary
        .channels
        .values()
        .map(|c| {
            let s = c.schema.as_ref().expect("schema");
            (
                c.topic.clone(),
                (
                    s.name.clone(),
                    s.encoding.clone(),
                    s.data.to_vec(),
                    c.message_encoding.clone(),
                ),
            )
        })
        .collect();
    let messages = mcap::MessageStream::new(&bytes)
        .expect("stream")
        .map(|m| m.expect("message"))
        .filter(|m| keep(&m.channel.topic))
        .map(|m| (m.channel.topic.clone(), m.log_time, m.data.to_vec()))
        .collect();
    Log { channels, messages }
}

#[test]
fn a_foxglove_client_watches_the_run_live_and_the_log_is_the_same_as_without() {
    let live_log = scratch("with");
    let plain_log = scratch("without");
    // Both at once: the same seed, paced alike; only one serves.
    let (live, stderr) = start(&live_log.0, &["--live", "127.0.0.1:0"]);
    let (plain, _) = start(&plain_log.0, &[]);
    let addr = bound_address(&stderr);
    assert_ne!(addr.port(), 0, "the OS's port is reported");
    let mut socket = connect(addr);

    let mut server_info = None;
    let mut channels: BTreeMap<u64, Advertised> = BTreeMap::new();
    // subscription id → topic
    let mut subscriptions: BTreeMap<u32, String> = BTreeMap::new();
    let mut received: Vec<(String, u64, Vec<u8>)> = Vec::new();
    let count = |received: &[(String, u64, Vec<u8>)], topic: &str| {
        received.iter().filter(|(t, _, _)| t == topic).count()
    };
    let started = Instant::now();
    while count(&received, SCENE_TOPIC) < WANTED || count(&received, TELEMETRY_TOPIC) < WANTED {
        assert!(
            started.elapsed() < PATIENCE,
            "{} /scene and {} {TELEMETRY_TOPIC} messages; channels {channels:?}",
            count(&received, SCENE_TOPIC),
            count(&received, TELEMETRY_TOPIC),
        );
        let message = match socket.read() {
            Ok(m) => m,
            Err(tungstenite::Error::Io(e))
                if matches!(
                    e.kind(),
                    std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
                ) =>
            {
                continue;
            }
            Err(e) => panic!("connection lost: {e}"),
        };
        match message {
            Message::Text(text) => {
                let v: Value = serde_json::from_str(&text).expect("JSON");
                match v["op"].as_str() {
                    Some("serverInfo") => server_info = Some(v),
                    Some("advertise") => {
                        for c in v["channels"].as_array().expect("channels") {
                            let (id, channel) = advertised(c);
                            channels.insert(id, channel);
                        }
                        // Subscribes to each wanted topic once it is advertised.
                        for (sub, topic) in [(1u32, SCENE_TOPIC), (2, TELEMETRY_TOPIC)] {
                            if subscriptions.contains_key(&sub) {
                                continue;
                            }
                            let Some((&id, _)) = channels.iter().find(|(_, c)| c.topic == topic)
                            else {
                                continue;
                            };
                            let subscribe = json!({
                                "op": "subscribe",
                                "subscriptions": [{ "id": sub, "channelId": id }]
                            });
                            socket
                                .send(Message::text(subscribe.to_string()))
                                .expect("subscribe");
                            subscriptions.insert(sub, topic.to_owned());
                        }
                    }
                    _ => {}
                }
            }
            // The server's time (opcode 2): the other test looks at it.
            Message::Binary(data) if data.first() == Some(&2) => {}
            Message::Binary(data) => {
                // Message data: opcode 1, subscription id (u32 LE), log time (u64 LE), payload.
                assert!(data.len() >= 13, "short frame of {} bytes", data.len());
                assert_eq!(data[0], 1, "opcode");
                let sub = u32::from_le_bytes(data[1..5].try_into().expect("4 bytes"));
                let t = u64::from_le_bytes(data[5..13].try_into().expect("8 bytes"));
                let topic = subscriptions
                    .get(&sub)
                    .unwrap_or_else(|| panic!("data for unknown subscription {sub}"));
                received.push((topic.clone(), t, data[13..].to_vec()));
            }
            _ => {}
        }
    }
    drop(socket);
    let info = server_info.expect("serverInfo first");
    assert_eq!(info["name"], "freeflyer");

    // What was received decodes: the robot's base in the scene, a valid mode.
    let mut bases = 0;
    for (topic, t, payload) in &received {
        if topic == SCENE_TOPIC {
            let update = <SceneUpdate as prost::Message>::decode(payload.as_slice())
                .unwrap_or_else(|e| panic!("/scene at {t} ns: {e}"));
            if let Some(base) = update.entities.iter().find(|e| e.id == "base") {
                assert_eq!(base.frame_id, "base");
                assert!(!base.cylinders.is_empty(), "the base is drawn");
                bases += 1;
            }
        } else {
            let v: Value = serde_json::from_slice(payload).expect("telemetry is JSON");
            let names = fsw::modes::Mode::NAMES;
            let mode = v["mode"].as_u64().expect("mode index") as usize;
            assert!(mode < names.len(), "mode {mode}");
            assert_eq!(v["mode_name"], names[mode], "{v}");
            let stamp = &v["timestamp"];
            let ns = stamp["sec"].as_u64().expect("sec") * 1_000_000_000
                + stamp["nsec"].as_u64().expect("nsec");
            // Logged when the ground received it, stamped with its on-board time.
            assert!(
                ns <= *t && *t - ns < 1_000_000_000,
                "stamped {ns} ns, received at {t} ns"
            );
        }
    }
    assert!(bases > 0, "no /scene update held the base");

    let (live_out, live_code) = finish(live);
    let (plain_out, plain_code) = finish(plain);
    assert_eq!(live_code, plain_code, "{live_out}\n---\n{plain_out}");
    for out in [&live_out, &plain_out] {
        assert!(out.contains(" 0 dropped"), "{out}");
    }
    let with = read_log(&live_log.0);
    let without = read_log(&plain_log.0);

    // The live channels are the log's: topic, schema name, encoding, bytes, message encoding.
    for c in channels.values() {
        let (name, encoding, data, message_encoding) = with
            .channels
            .get(&c.topic)
            .unwrap_or_else(|| panic!("{} advertised, not in the log", c.topic));
        assert_eq!(
            (&c.schema_name, &c.schema_encoding, &c.encoding),
            (name, encoding, message_encoding),
            "{}",
            c.topic
        );
        assert!(c.schema == *data, "{}: schema bytes differ", c.topic);
    }
    let scene = channels.values().find(|c| c.topic == SCENE_TOPIC);
    assert_eq!(
        scene.map(|c| c.schema_encoding.as_str()),
        Some("protobuf"),
        "/scene in Foxglove's protobuf schema"
    );
    // Every message received is the log's, bytes and log time.
    for (topic, t, payload) in &received {
        assert!(
            with.messages
                .iter()
                .any(|(mt, mtime, data)| mt == topic && mtime == t && data == payload),
            "{topic} at {t} ns is not in the log"
        );
    }

    // And the log is the one a run without --live writes.
    let kept = |log: &Log| {
        let mut channels = log.channels.clone();
        channels.retain(|topic, _| keep(topic));
        channels
    };
    assert_eq!(kept(&with), kept(&without), "channels");
    assert_eq!(with.messages.len(), without.messages.len(), "message count");
    assert!(
        with.messages.len() > 1000,
        "{} messages",
        with.messages.len()
    );
    if let Some(i) = (0..with.messages.len()).find(|&i| with.messages[i] != without.messages[i]) {
        panic!(
            "message {i} differs: {} at {} ns",
            with.messages[i].0, with.messages[i].1
        );
    }
}

#[test]
fn a_bad_live_address_is_refused_as_a_bad_argument() {
    for bad in ["not-an-address", "127.0.0.1:99999", "127.0.0.1"] {
        let out = Command::new(env!("CARGO_BIN_EXE_fsw-sim"))
            .current_dir(env!("CARGO_TARGET_TMPDIR"))
            .args(["--duration", "0.1", "--live", bad])
            .stdin(Stdio::null())
            .output()
            .expect("run fsw-sim");
        assert_eq!(out.status.code(), Some(2), "--live {bad}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains("--live") && err.contains(bad), "{err}");
    }
    let out = Command::new(env!("CARGO_BIN_EXE_fsw-sim"))
        .current_dir(env!("CARGO_TARGET_TMPDIR"))
        .args(["--no-log", "--live"])
        .stdin(Stdio::null())
        .output()
        .expect("run fsw-sim");
    assert_eq!(out.status.code(), Some(2));
}

/// SIGTERM mid-run with a client connected: the server closes the connection, the run ends
/// with 128 + 15 within the test's patience, and the log is finished under its name.
#[cfg(unix)]
#[test]
fn sigterm_closes_the_live_view_and_finishes_the_log() {
    let log = scratch("sigterm");
    let args = ["--duration", "30", "--realtime", "--live", "127.0.0.1:0"];
    let (mut guard, stderr) = spawn(&args, &log.0);
    let addr = bound_address(&stderr);
    let mut socket = connect(addr);
    // Connected once the server has said who it is.
    let started = Instant::now();
    loop {
        assert!(started.elapsed() < PATIENCE, "no serverInfo");
        if let Ok(Message::Text(text)) = socket.read()
            && text.contains("serverInfo")
        {
            break;
        }
    }
    let pid = guard.0.id().to_string();
    let sent = Command::new("kill").args(["-TERM", &pid]).status();
    assert!(sent.is_ok_and(|s| s.success()), "kill -TERM {pid}");
    // The server ends the connection (a close frame or the stream's end), not a timeout.
    let started = Instant::now();
    let closed = loop {
        assert!(started.elapsed() < PATIENCE, "the connection stayed open");
        match socket.read() {
            Ok(Message::Close(_)) => break true,
            Ok(_) => {}
            Err(tungstenite::Error::Io(e))
                if matches!(
                    e.kind(),
                    std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
                ) => {}
            Err(_) => break true,
        }
    };
    assert!(closed);
    let started = Instant::now();
    let status = loop {
        if let Some(status) = guard.0.try_wait().expect("poll fsw-sim") {
            break status;
        }
        assert!(started.elapsed() < PATIENCE, "fsw-sim did not end");
        std::thread::sleep(Duration::from_millis(20));
    };
    assert_eq!(status.code(), Some(128 + 15));
    let bytes = std::fs::read(&log.0).expect("the log is under its name");
    let summary = mcap::Summary::read(&bytes)
        .expect("summary")
        .expect("indexed");
    assert!(summary.stats.expect("stats").message_count > 0);
}

/// A viewer subscribed to one topic (`/events` unless told): what it was sent.
struct EventViewer {
    socket: WebSocket<MaybeTlsStream<std::net::TcpStream>>,
    topic: &'static str,
    info: Option<Value>,
    subscribed: bool,
    /// (log time, the event's bytes) as received.
    events: Vec<(u64, Vec<u8>)>,
    /// The server's time broadcasts (ns).
    times: Vec<u64>,
    closed: bool,
}

impl EventViewer {
    fn new(addr: SocketAddr) -> Self {
        Self::on(addr, "/events")
    }

    fn on(addr: SocketAddr, topic: &'static str) -> Self {
        Self {
            socket: connect(addr),
            topic,
            info: None,
            subscribed: false,
            events: Vec::new(),
            times: Vec::new(),
            closed: false,
        }
    }

    /// Reads one message (or times out after the socket's 500 ms).
    fn pump(&mut self) {
        if self.closed {
            return;
        }
        let message = match self.socket.read() {
            Ok(m) => m,
            Err(tungstenite::Error::Io(e))
                if matches!(
                    e.kind(),
                    std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
                ) =>
            {
                return;
            }
            Err(_) => {
                self.closed = true;
                return;
            }
        };
        match message {
            Message::Text(text) => {
                let v: Value = serde_json::from_str(&text).expect("JSON");
                match v["op"].as_str() {
                    Some("serverInfo") => self.info = Some(v),
                    Some("advertise") if !self.subscribed => {
                        for c in v["channels"].as_array().expect("channels") {
                            let (id, channel) = advertised(c);
                            if channel.topic == self.topic {
                                let subscribe = json!({
                                    "op": "subscribe",
                                    "subscriptions": [{ "id": 1, "channelId": id }]
                                });
                                self.socket
                                    .send(Message::text(subscribe.to_string()))
                                    .expect("subscribe");
                                self.subscribed = true;
                            }
                        }
                    }
                    _ => {}
                }
            }
            Message::Binary(data) => match data.first() {
                // Message data: opcode 1, subscription (u32), log time (u64), payload.
                Some(1) if data.len() >= 13 => {
                    let t = u64::from_le_bytes(data[5..13].try_into().expect("8 bytes"));
                    self.events.push((t, data[13..].to_vec()));
                }
                // Time: opcode 2, the server's time (u64 ns).
                Some(2) if data.len() >= 9 => {
                    self.times
                        .push(u64::from_le_bytes(data[1..9].try_into().expect("8 bytes")));
                }
                _ => {}
            },
            Message::Close(_) => self.closed = true,
            _ => {}
        }
    }

    fn texts(&self) -> Vec<String> {
        self.events
            .iter()
            .map(|(_, e)| {
                <foxglove::schemas::Log as prost::Message>::decode(e.as_slice())
                    .expect("foxglove.Log")
                    .message
            })
            .collect()
    }
}

/// The run's end reaches every viewer before the server stops (it lingers, bounded, while
/// clients are connected); a viewer that joins late is sent the start-up events it missed; the
/// viewers' clock is the run's log time (the time capability), not the wall clock.
#[test]
fn every_viewer_gets_the_verdicts_and_a_late_one_the_start_up_events() {
    let log = scratch("late");
    let (guard, stderr) = start(&log.0, &["--live", "127.0.0.1:0"]);
    let addr = bound_address(&stderr);
    let mut early = EventViewer::new(addr);
    // The late ones join a second and a half into the 3 s run: on the events, the event
    // history and the heartbeats.
    let joins = Instant::now() + Duration::from_millis(1500);
    let mut late: Vec<EventViewer> = Vec::new();
    let started = Instant::now();
    while !(early.closed && !late.is_empty() && late.iter().all(|l| l.closed)) {
        assert!(started.elapsed() < PATIENCE, "the viewers stayed connected");
        early.pump();
        late.iter_mut().for_each(EventViewer::pump);
        if late.is_empty() && Instant::now() >= joins {
            late = ["/events", "/events/history", "/events/heartbeat"]
                .map(|topic| EventViewer::on(addr, topic))
                .into();
        }
    }
    let (out, code) = finish(guard);
    assert_eq!(code, Some(0), "{out}");

    let messages = read_log(&log.0).messages;
    let on = |name: &str| -> Vec<(u64, Vec<u8>)> {
        messages
            .iter()
            .filter(|(topic, _, _)| topic == name)
            .map(|(_, t, data)| (*t, data.clone()))
            .collect()
    };
    let logged = on("/events");
    // The history is sent its latest message on joining (it holds the events before it), not
    // the older ones; the heartbeats nothing from before: each a later part of the log's.
    for viewer in &late[1..] {
        let all = on(viewer.topic);
        let got = &viewer.events;
        // The history is always sent one; the heartbeats may all have been before.
        let some = viewer.topic == "/events/heartbeat" || !got.is_empty();
        assert!(
            some && got.len() < all.len(),
            "{}: {} of {} sent to the late viewer",
            viewer.topic,
            got.len(),
            all.len()
        );
        assert_eq!(got[..], all[all.len() - got.len()..], "{}", viewer.topic);
    }
    let late = &late[0];
    let verdict = "scenario station-keep passed";
    for (who, viewer) in [("early", &early), ("late", late)] {
        let texts = viewer.texts();
        assert!(
            texts.iter().any(|t| t == verdict),
            "{who} viewer: no verdict in {texts:?}"
        );
        let info = viewer.info.as_ref().expect("serverInfo");
        assert!(
            info["capabilities"]
                .as_array()
                .is_some_and(|c| c.iter().any(|c| c == "time")),
            "{info}"
        );
        // Every event sent is the log's.
        for e in &viewer.events {
            assert!(logged.contains(e), "{who}: an event not in the log");
        }
    }
    // The early viewer saw every event; the late one the first ones too, sent on joining.
    assert_eq!(
        early.events, logged,
        "the early viewer's events are the log's"
    );
    let first_events = &logged[..logged.len().min(3)];
    for e in first_events {
        assert!(
            late.events.contains(e),
            "the late viewer lacks a start-up event"
        );
    }
    // The clock: the run's log times, from its epoch, never going back.
    let (first, last) = (logged[0].0, logged[logged.len() - 1].0);
    assert!(
        early.times.len() > 10,
        "{} time broadcasts",
        early.times.len()
    );
    assert!(early.times.windows(2).all(|w| w[0] <= w[1]));
    assert!(
        early
            .times
            .iter()
            .all(|t| (freeflyer::logging::DEFAULT_EPOCH_NS..=last).contains(t)),
        "times {:?}..{:?}, events {first}..{last}",
        early.times.first(),
        early.times.last()
    );
}

/// A viewer that subscribes to every channel and then never reads is disconnected once its
/// socket has stayed full for the live view's bound, and counted; one that reads every channel
/// all along is served to the end. (Real time, so that the run outlasts the bound whatever the
/// machine's load: the silent viewer's buffers fill within seconds at the live rate, and the
/// kernel ends it about 1.3 × `tools::LIVE_STALL` later.)
#[test]
fn a_viewer_that_never_reads_is_disconnected_and_one_that_reads_is_kept() {
    let log = scratch("silent");
    let stall = tools::LIVE_STALL.as_secs_f64();
    let duration = (stall * 3.0).ceil() + 6.0;
    let (guard, stderr) = spawn(
        &[
            "--duration",
            &duration.to_string(),
            "--seed",
            SEED,
            "--realtime",
            "--live",
            "127.0.0.1:0",
        ],
        &log.0,
    );
    let addr = bound_address(&stderr);
    let silent = viewers::Silent::open(addr, PATIENCE).expect("silent viewer");
    let mut reader = viewers::Silent::open(addr, PATIENCE).expect("reading viewer");
    assert!(silent.channels > 10, "{} channels", silent.channels);
    // The reader reads until the server closes the connection, keeping its data's log times.
    let started = Instant::now();
    let mut times = Vec::new();
    while let Some(data) = reader.read() {
        assert!(started.elapsed() < PATIENCE, "the reader stayed connected");
        times.extend(data);
    }
    let (out, code) = finish(guard);
    assert_eq!(code, Some(0), "{out}");
    // The server counted one viewer gone before the end; the reader was served to the end of
    // the run (the last second of its log time), so it is the silent one.
    assert!(
        out.contains("live view: 2 viewers, 1 gone before the end"),
        "{out}"
    );
    let epoch = freeflyer::logging::DEFAULT_EPOCH_NS;
    let last = times
        .iter()
        .max()
        .map_or(0.0, |t| (t - epoch) as f64 * 1e-9);
    assert!(
        times.len() > 1000 && last > duration - 1.0,
        "the reader got {} messages, the last at {last:.2} s of {duration} s",
        times.len()
    );
    drop(silent);
}
