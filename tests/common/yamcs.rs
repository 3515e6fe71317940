//! The harness of the tests that fly the robot from the real Yamcs (tests/yamcs.rs,
//! tests/yamcs_frames.rs): the shipped instance copied with ports of its own, Maven and the
//! Yamcs it forks started and ended by their process group, Yamcs's HTTP API, its command
//! history and archive. Included by each with `#[path]`; each uses a part of it.
#![allow(dead_code)]

use std::collections::BTreeMap;
use std::io::{Read, Write};
use std::net::{TcpStream, UdpSocket};
use std::os::unix::process::CommandExt;
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use serde_json::Value;

/// The run's epoch (the station-keep scenario's default: 2026-01-01T00:00:00Z), in ms since
/// 1970. Yamcs needs no such epoch: the on-board time is TAI on the mission epoch.
pub const EPOCH_MS: i64 = 1_767_225_600_000;

pub fn required() -> bool {
    std::env::var("FREEFLYER_REQUIRE_YAMCS").is_ok_and(|v| v == "1")
}

pub fn skip(why: &str) {
    assert!(!required(), "FREEFLYER_REQUIRE_YAMCS=1, but {why}");
    println!("SKIPPED the Yamcs test: {why}");
    eprintln!("SKIPPED the Yamcs test: {why}");
}

pub fn runs(cmd: &str, arg: &str) -> bool {
    Command::new(cmd)
        .arg(arg)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()
        .is_ok_and(|s| s.success())
}

/// A process and the group it leads, ended (TERM, then KILL) when dropped.
pub struct Group(pub Child, pub bool);

/// Signals the process group `pgid`.
pub fn kill_group(signal: &str, pgid: u32) {
    let _ = Command::new("kill")
        .args([signal, "--", &format!("-{pgid}")])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status();
}

impl Group {
    pub fn end(&mut self) {
        if self.1 {
            return;
        }
        self.1 = true;
        let pgid = self.0.id();
        kill_group("-TERM", pgid);
        let until = Instant::now() + Duration::from_secs(20);
        while Instant::now() < until {
            if let Ok(Some(_)) = self.0.try_wait() {
                break;
            }
            std::thread::sleep(Duration::from_millis(100));
        }
        kill_group("-KILL", pgid);
        let _ = self.0.wait();
    }
}

impl Drop for Group {
    fn drop(&mut self) {
        self.end();
    }
}

pub fn free_udp() -> u16 {
    UdpSocket::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

pub fn free_tcp() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

/// An HTTP/1.0 exchange with Yamcs: the status and the JSON body.
pub fn http(port: u16, method: &str, path: &str, body: Option<&str>) -> Option<(u16, Value)> {
    let mut s = TcpStream::connect(("127.0.0.1", port)).ok()?;
    s.set_read_timeout(Some(Duration::from_secs(30))).ok()?;
    let body = body.unwrap_or("");
    let req = format!(
        "{method} {path} HTTP/1.0\r\nHost: 127.0.0.1\r\nContent-Type: application/json\r\nContent-Length: {}\r\n\r\n{body}",
        body.len()
    );
    s.write_all(req.as_bytes()).ok()?;
    let mut raw = Vec::new();
    s.read_to_end(&mut raw).ok()?;
    let text = String::from_utf8_lossy(&raw);
    let (head, rest) = text.split_once("\r\n\r\n")?;
    let status = head.split_whitespace().nth(1)?.parse().ok()?;
    Some((status, serde_json::from_str(rest).unwrap_or(Value::Null)))
}

/// Copies the shipped instance into `dir` with its ports replaced and its texts passed
/// through `edit`.
pub fn instance_with(dir: &Path, http: u16, tm: u16, tc: u16, edit: impl Fn(String) -> String) {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("ground/yamcs");
    std::fs::copy(src.join("pom.xml"), dir.join("pom.xml")).unwrap();
    let copy = |rel: &str| {
        let from = src.join(rel);
        let to = dir.join(rel);
        std::fs::create_dir_all(to.parent().unwrap()).unwrap();
        let text = std::fs::read_to_string(&from).unwrap();
        let text = edit(text)
            .replace("port: 8090", &format!("port: {http}"))
            .replace("port: 10015", &format!("port: {tm}"))
            .replace("port: 10025", &format!("port: {tc}"));
        std::fs::write(to, text).unwrap();
    };
    for f in [
        "src/main/yamcs/etc/yamcs.yaml",
        "src/main/yamcs/etc/yamcs.freeflyer.yaml",
        "src/main/yamcs/etc/yamcs.freeflyer-frames.yaml",
        "src/main/yamcs/etc/processor.yaml",
        "src/main/yamcs/mdb/freeflyer.xml",
        "src/main/yamcs/mdb/freeflyer-events.json",
    ] {
        copy(f);
    }
    for bucket in OPERATOR_BUCKETS {
        for name in shipped_in(bucket) {
            copy(&format!("src/main/yamcs/{bucket}/{name}"));
        }
    }
}

/// The buckets of the operator's displays and command stacks shipped with the instance.
pub const OPERATOR_BUCKETS: [&str; 2] = ["displays", "stacks"];

/// The files shipped in one of the instance's buckets.
pub fn shipped_in(bucket: &str) -> Vec<String> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("ground/yamcs/src/main/yamcs")
        .join(bucket);
    let mut names: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    names
}

pub fn start_yamcs(dir: &Path) -> Group {
    start_yamcs_with(dir, &[])
}

/// Datagrams this machine's kernel dropped since boot because a UDP socket's receive buffer
/// was full (`RcvbufErrors` of `/proc/net/snmp`); `None` where there is no such file.
pub fn udp_receive_drops() -> Option<u64> {
    let snmp = std::fs::read_to_string("/proc/net/snmp").ok()?;
    let mut rows = snmp.lines().filter(|l| l.starts_with("Udp:"));
    let (names, values) = (rows.next()?, rows.next()?);
    let at = names.split_whitespace().position(|n| n == "RcvbufErrors")?;
    values.split_whitespace().nth(at)?.parse().ok()
}

/// The kernel's UDP receive-buffer drops when the first Yamcs of the test binary started.
static UDP_DROPS_AT_START: std::sync::OnceLock<Option<u64>> = std::sync::OnceLock::new();

/// What a lost report may be down to, for a failure's message: the kernel's UDP
/// receive-buffer drops since the first Yamcs started (over loopback nothing else drops a
/// datagram; a Yamcs that stalls for seconds overflows its socket's buffer).
pub fn udp_drops_note() -> String {
    match (
        UDP_DROPS_AT_START.get().copied().flatten(),
        udp_receive_drops(),
    ) {
        (Some(a), Some(b)) => format!(
            "the kernel dropped {} UDP datagrams to full receive buffers since Yamcs started",
            b.saturating_sub(a)
        ),
        _ => "the kernel's UDP drop count is not readable here".into(),
    }
}

/// As [`start_yamcs`], with more Maven arguments (e.g. `-Pframes`, `-DsdlsKeyFile=...`).
pub fn start_yamcs_with(dir: &Path, extra: &[String]) -> Group {
    UDP_DROPS_AT_START.get_or_init(udp_receive_drops);
    let mut mvn = Command::new("mvn");
    mvn.current_dir(dir)
        .args(["-B", "-q", "yamcs:run"])
        .args(extra)
        .arg(format!("-Dyamcs.directory={}", dir.join("run").display()));
    if let Ok(repo) = std::env::var("FREEFLYER_MAVEN_REPO") {
        mvn.arg(format!("-Dmaven.repo.local={repo}"));
    }
    // Appended to, so that the log of a Yamcs restarted mid-run keeps its first life.
    let log = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(dir.join("yamcs.log"))
        .unwrap();
    mvn.stdout(log.try_clone().unwrap())
        .stderr(log)
        .stdin(Stdio::null())
        .process_group(0);
    Group(mvn.spawn().expect("mvn starts"), false)
}

/// GET `path` from Yamcs's archive, the JSON body of its 200. A replay behind the archive's
/// parameter queries now and then fails inside Yamcs (`Expected the service … ArchiveRetrieval
/// to be TERMINATED, but the service has FAILED`, HTTP 500): such an answer is asked again, at
/// most five times, and a query that never answers fails the test with Yamcs's reason, instead
/// of reading as no data.
pub fn archive(port: u16, path: &str) -> Value {
    let mut last = None;
    for _ in 0..5 {
        match http(port, "GET", path, None) {
            Some((200, v)) => return v,
            other => last = other,
        }
        std::thread::sleep(Duration::from_millis(500));
    }
    panic!("{path}: Yamcs answered {last:?} five times")
}

/// Yamcs's archived samples of the points `names` in `instance` (its own decoding of the
/// packets it archived, `source=replay`), each equal to the ground's value in `ours` at the same
/// generation time (ms since 1970), and none of the ground's values missing after the first
/// archived instant. The samples by point in time order, and the first archived time.
pub fn archived_equal_to_ours(
    port: u16,
    instance: &str,
    names: &[&str],
    ours: &BTreeMap<(String, i64), f64>,
) -> (BTreeMap<String, Vec<f64>>, i64) {
    let (mut samples, mut first) = (BTreeMap::<String, Vec<f64>>::new(), i64::MAX);
    let mut seen = std::collections::BTreeSet::new();
    for name in names {
        let mut next: Option<String> = None;
        loop {
            let mut path = format!(
                "/api/archive/{instance}/parameters/freeflyer/{name}?start=2026-01-01T00:00:00Z&stop=2026-01-02T00:00:00Z&limit=1000&order=asc&source=replay"
            );
            if let Some(t) = &next {
                path.push_str(&format!("&next={t}"));
            }
            let v = archive(port, &path);
            for s in v["parameter"].as_array().into_iter().flatten() {
                let ms = parse_ms(s["generationTime"].as_str().unwrap());
                let want = ours.get(&(name.to_string(), ms)).unwrap_or_else(|| {
                    panic!("{name} at {ms}: archived, not received by the ground")
                });
                let got = eng_value(s, name);
                assert_eq!(got, *want as f32 as f64, "{name} at {ms}");
                first = first.min(ms);
                seen.insert((name.to_string(), ms));
                samples.entry(name.to_string()).or_default().push(got);
            }
            next = v["continuationToken"].as_str().map(str::to_string);
            if next.is_none() {
                break;
            }
        }
    }
    // From the first archived instant on, strictly: the structures of one slow cycle share
    // their generation time and go down one after another, so Yamcs's link may connect
    // between two of them, and the cycle's packets sent before it never reached Yamcs.
    let missing: Vec<&(String, i64)> = ours
        .keys()
        .filter(|k| names.contains(&k.0.as_str()))
        .filter(|k| k.1 > first && !seen.contains(*k))
        .collect();
    assert!(
        missing.is_empty(),
        "{} of the ground's values after Yamcs's first ({first} ms) not archived, the first {:?}",
        missing.len(),
        missing.first()
    );
    (samples, first)
}

/// The engineering value of an archived sample of parameter `name`, as the f32 or integer
/// the packet carried.
pub fn eng_value(sample: &Value, name: &str) -> f64 {
    let eng = &sample["engValue"];
    match eng["type"].as_str() {
        Some("FLOAT") => eng["floatValue"].as_f64().unwrap() as f32 as f64,
        Some("UINT32") => eng["uint32Value"].as_f64().unwrap(),
        Some("ENUMERATED") => eng["sint64Value"].as_str().unwrap().parse().unwrap(),
        t => panic!("{name}: a value of type {t:?}"),
    }
}

/// The last `n` lines of Yamcs's log in `dir`.
pub fn log_tail(dir: &Path, n: usize) -> String {
    let log = std::fs::read_to_string(dir.join("yamcs.log")).unwrap_or_default();
    let lines: Vec<&str> = log.lines().collect();
    lines[lines.len().saturating_sub(n)..].join("\n")
}

pub fn wait_running(port: u16, dir: &Path) {
    wait_running_in(port, "freeflyer", dir)
}

/// As [`wait_running`], for `instance`.
pub fn wait_running_in(port: u16, instance: &str, dir: &Path) {
    let until = Instant::now() + Duration::from_secs(600);
    while Instant::now() < until {
        if let Some((200, v)) = http(port, "GET", &format!("/api/instances/{instance}"), None)
            && v["state"] == "RUNNING"
        {
            // And its links up.
            if let Some((200, l)) = http(port, "GET", &format!("/api/links/{instance}"), None)
                && l["links"]
                    .as_array()
                    .is_some_and(|ls| ls.iter().all(|x| x["status"] == "OK"))
            {
                return;
            }
        }
        std::thread::sleep(Duration::from_millis(500));
    }
    panic!(
        "Yamcs did not start: {}",
        std::fs::read_to_string(dir.join("yamcs.log")).unwrap_or_default()
    );
}

/// Sends `name` with `args` from Yamcs and checks its stages: all OK, or acceptance NOK with
/// the dictionary's reason `want`.
pub fn command(port: u16, name: &str, args: &str, want: &str) {
    command_in(port, "freeflyer", name, args, want);
}

/// As [`command`], in `instance`; the command's stages.
pub fn command_in(
    port: u16,
    instance: &str,
    name: &str,
    args: &str,
    want: &str,
) -> BTreeMap<String, String> {
    let id = send_in(port, instance, name, args);
    let s = stages_in(port, instance, &id);
    if want == "OK" {
        for st in ["Acceptance", "Start", "Completion"] {
            assert_eq!(
                s.get(st).map(String::as_str),
                Some("OK"),
                "{name} {args}: {s:?} ({})",
                udp_drops_note()
            );
        }
    } else {
        assert_eq!(
            s.get("Acceptance").map(String::as_str),
            Some("NOK"),
            "{name}: {s:?} ({})",
            udp_drops_note()
        );
        let msg = s.get("Acceptance message").cloned().unwrap_or_default();
        assert!(
            msg.starts_with(want),
            "{name}: reason {msg}, expected {want}"
        );
    }
    println!("yamcs: {name} {args}: {s:?}");
    s
}

/// Sends `name` with `args` from Yamcs; its command id.
pub fn send(port: u16, name: &str, args: &str) -> String {
    send_in(port, "freeflyer", name, args)
}

/// As [`send`], in `instance`.
pub fn send_in(port: u16, instance: &str, name: &str, args: &str) -> String {
    let (status, v) = http(
        port,
        "POST",
        &format!("/api/processors/{instance}/realtime/commands/freeflyer/{name}"),
        Some(&format!("{{\"args\": {args}}}")),
    )
    .expect("Yamcs answers");
    assert_eq!(status, 200, "{name}: {v}");
    v["id"].as_str().unwrap().to_string()
}

/// The command history's stages of command `id` once all three are final.
pub fn stages(port: u16, id: &str) -> BTreeMap<String, String> {
    stages_in(port, "freeflyer", id)
}

/// As [`stages`], in `instance`.
pub fn stages_in(port: u16, instance: &str, id: &str) -> BTreeMap<String, String> {
    let until = Instant::now() + Duration::from_secs(20);
    loop {
        let (_, v) = http(
            port,
            "GET",
            &format!("/api/archive/{instance}/commands/{id}"),
            None,
        )
        .unwrap_or((0, Value::Null));
        let mut out = BTreeMap::new();
        for a in v["attr"].as_array().into_iter().flatten() {
            let name = a["name"].as_str().unwrap_or("");
            if let Some(stage) = name
                .strip_prefix("Verifier_")
                .and_then(|s| s.strip_suffix("_Status").or(s.strip_suffix("_Message")))
            {
                let key = if name.ends_with("_Message") {
                    format!("{stage} message")
                } else {
                    stage.to_string()
                };
                out.insert(key, a["value"]["stringValue"].as_str().unwrap_or("").into());
            }
        }
        let done = ["Acceptance", "Start", "Completion"]
            .iter()
            .all(|s| out.get(*s).is_some_and(|v| v != "PENDING"));
        if done || Instant::now() > until {
            return out;
        }
        std::thread::sleep(Duration::from_millis(200));
    }
}

/// Milliseconds since 1970 of an RFC 3339 UTC time Yamcs writes (`2026-01-01T00:00:19.202Z`).
pub fn parse_ms(t: &str) -> i64 {
    // Only 2026-01-01 dates come from this run (the instance's epoch).
    let rest = t
        .strip_prefix("2026-01-01T")
        .expect("a time of the run's day");
    let rest = rest.trim_end_matches('Z');
    let mut it = rest.split(':');
    let h: i64 = it.next().unwrap().parse().unwrap();
    let m: i64 = it.next().unwrap().parse().unwrap();
    let s: f64 = it.next().unwrap().parse().unwrap();
    EPOCH_MS + (h * 3600 + m * 60) * 1000 + (s * 1000.0).round() as i64
}
