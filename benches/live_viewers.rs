//! What live viewers that never read cost a lockstep run: `fsw-sim --scenario station-keep
//! --live 127.0.0.1:0` flown with no viewer and with N viewers that subscribe to every channel
//! and then never read (`tests/common/viewers.rs`), alternating, in one run, so that the ratio
//! is measured under the same load.
//!
//! `cargo bench --bench live_viewers [-- SECONDS [VIEWERS [ROUNDS]]]` (default: 300 s of
//! simulated time, 200 viewers, 5 rounds). CPU time is the run process's, user and system, read
//! from `/proc/PID/stat` once it has exited and before it is reaped (so every thread's time is
//! in it); the peak RSS is its `VmHWM`. Each configuration's least CPU time is reported (the
//! least disturbed by other work on the machine), with the ratio. The live view's own threads
//! (the server's `live-view` and the `live-feed`) are polled apart, every 20 ms from
//! `/proc/PID/task`: their share of the run's CPU is the direct cost of the viewers, which a
//! machine's noise (the whole run's CPU varies by tens of percent between identical flights on a
//! shared VM) does not blur; the rest of the ratio is what the run's other threads lose to
//! sharing the cores, the caches and the loopback with the viewers' sockets. `FREEFLYER_FSW_SIM=PATH`
//! measures another build of `fsw-sim` instead (an older one, for a before and after). Linux
//! only (it reads `/proc`); elsewhere it says so and does nothing.

// Shared with `tests/live.rs`, which also reads with one.
#[allow(dead_code)]
#[path = "../tests/common/viewers.rs"]
mod viewers;

use std::collections::BTreeMap;
use std::io::{BufRead, BufReader};
use std::net::SocketAddr;
use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use viewers::Silent;

/// `/proc`'s clock ticks per second (USER_HZ, 100 on every Linux).
const TICKS_PER_S: f64 = 100.0;
/// Bound on every wait.
const PATIENCE: Duration = Duration::from_secs(120);

/// One flight's figures.
struct Flight {
    /// User + system CPU time of the run process (s).
    cpu: f64,
    /// Wall time from start to exit (s).
    wall: f64,
    /// Peak resident set (MB).
    peak_rss_mb: f64,
    /// CPU time of the live view's own threads (`live-view`, the server's, and `live-feed`),
    /// as last polled (s): what serving the viewers costs directly, apart from what the rest of
    /// the run loses to sharing the machine with them.
    live_cpu: f64,
    /// What the run said of its live view (its viewers, and how many went before the end).
    said: Vec<String>,
}

/// A child process, killed (by its pid) and reaped when dropped, also when the bench fails.
struct Guard(Child);

impl Drop for Guard {
    fn drop(&mut self) {
        if let Ok(None) = self.0.try_wait() {
            let _ = self.0.kill();
        }
        let _ = self.0.wait();
    }
}

/// Fields of `/proc/PID/stat` after the command name: (state, utime + stime in ticks).
fn stat(pid: u32) -> Option<(char, u64)> {
    parse_stat(&std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?).map(|(_, s, t)| (s, t))
}

/// A `stat` file's (command name, state, utime + stime in ticks).
fn parse_stat(text: &str) -> Option<(String, char, u64)> {
    let name = text.get(text.find('(')? + 1..text.rfind(')')?)?.to_owned();
    let rest = &text[text.rfind(')')? + 2..];
    let fields: Vec<&str> = rest.split_whitespace().collect();
    // After the name: state is field 3, utime 14 and stime 15 (1-based, man proc).
    let state = fields.first()?.chars().next()?;
    let utime: u64 = fields.get(11)?.parse().ok()?;
    let stime: u64 = fields.get(12)?.parse().ok()?;
    Some((name, state, utime + stime))
}

/// Each live thread of `pid`, its name and CPU ticks so far, into `seen` by thread id. A
/// thread's last reading before it ends is what is kept: up to one poll's CPU of each is lost.
fn poll_threads(pid: u32, seen: &mut BTreeMap<u32, (String, u64)>) {
    let Ok(dir) = std::fs::read_dir(format!("/proc/{pid}/task")) else {
        return;
    };
    for e in dir.flatten() {
        let Some(tid) = e.file_name().to_str().and_then(|t| t.parse().ok()) else {
            continue;
        };
        let Some((name, _, ticks)) = std::fs::read_to_string(e.path().join("stat"))
            .ok()
            .and_then(|t| parse_stat(&t))
        else {
            continue;
        };
        let entry = seen.entry(tid).or_insert((name, 0));
        entry.1 = entry.1.max(ticks);
    }
}

/// `VmHWM` of `/proc/PID/status` (kB), while the process lives.
fn peak_rss_kb(pid: u32) -> Option<u64> {
    let text = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    let line = text.lines().find(|l| l.starts_with("VmHWM:"))?;
    line.split_whitespace().nth(1)?.parse().ok()
}

fn fly(seconds: &str, viewers: usize, out: &std::path::Path) -> Flight {
    let started = Instant::now();
    let exe = std::env::var_os("FREEFLYER_FSW_SIM").map_or_else(
        || PathBuf::from(env!("CARGO_BIN_EXE_fsw-sim")),
        PathBuf::from,
    );
    let mut child = Command::new(exe)
        .args([
            "--scenario",
            "station-keep",
            "--seed",
            "1",
            "--duration",
            seconds,
        ])
        .args(["--live", "127.0.0.1:0", "--out"])
        .arg(out)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("start fsw-sim");
    let pid = child.id();
    let (tx, lines) = mpsc::channel();
    let stderr = child.stderr.take().expect("stderr");
    std::thread::spawn(move || {
        for line in BufReader::new(stderr).lines().map_while(Result::ok) {
            let _ = tx.send(line);
        }
    });
    let stdout = child.stdout.take().expect("stdout");
    let summary = std::thread::spawn(move || {
        BufReader::new(stdout)
            .lines()
            .map_while(Result::ok)
            .filter(|l| l.contains("live view"))
            .collect::<Vec<_>>()
    });
    let guard = Guard(child);
    let mut said = Vec::new();
    let addr: SocketAddr = loop {
        let line = lines.recv_timeout(PATIENCE).expect("fsw-sim said nothing");
        if let Some(rest) = line.split("ws://").nth(1) {
            let addr = rest.split_whitespace().next().unwrap_or_default();
            break addr.parse().expect("address");
        }
        said.push(line);
    };
    let silent = Silent::open_many(addr, viewers, PATIENCE).expect("viewers");
    // Waits for the exit without reaping, so that /proc still holds the process's times.
    let mut peak = 0;
    let mut threads = BTreeMap::new();
    let ticks = loop {
        assert!(started.elapsed() < PATIENCE * 10, "fsw-sim did not end");
        let (state, ticks) = stat(pid).expect("/proc/PID/stat");
        if state == 'Z' {
            break ticks;
        }
        if let Some(kb) = peak_rss_kb(pid) {
            peak = peak.max(kb);
        }
        poll_threads(pid, &mut threads);
        std::thread::sleep(Duration::from_millis(20));
    };
    let wall = started.elapsed().as_secs_f64();
    drop(guard);
    said.extend(lines.try_iter().filter(|l| l.contains("live view")));
    drop(silent);
    let said: Vec<String> = said
        .into_iter()
        .chain(summary.join().unwrap_or_default())
        .collect();
    let live_ticks: u64 = threads
        .values()
        .filter(|(name, _)| name.starts_with("live-"))
        .map(|(_, t)| t)
        .sum();
    Flight {
        cpu: ticks as f64 / TICKS_PER_S,
        wall,
        peak_rss_mb: peak as f64 / 1024.0,
        live_cpu: live_ticks as f64 / TICKS_PER_S,
        said,
    }
}

fn load() -> String {
    std::fs::read_to_string("/proc/loadavg")
        .map(|l| l.split_whitespace().take(3).collect::<Vec<_>>().join(" "))
        .unwrap_or_default()
}

fn main() {
    if !std::path::Path::new("/proc/self/stat").exists() {
        println!("live_viewers: skipped, it reads /proc (Linux only)");
        return;
    }
    let args: Vec<String> = std::env::args()
        .skip(1)
        .filter(|a| !a.starts_with('-'))
        .collect();
    let seconds = args.first().map_or("300", String::as_str).to_owned();
    let viewers: usize = args.get(1).map_or(200, |n| n.parse().expect("VIEWERS"));
    let rounds: usize = args.get(2).map_or(5, |n| n.parse().expect("ROUNDS"));
    let out: PathBuf =
        std::env::temp_dir().join(format!("live-viewers-{}.mcap", std::process::id()));
    println!(
        "live_viewers: station-keep, {seconds} s simulated, lockstep; 0 and {viewers} viewers that never read, {rounds} rounds; load {}",
        load()
    );
    let mut best: [Option<Flight>; 2] = [None, None];
    // The live view's threads' share of each run with viewers.
    let mut shares = Vec::new();
    for round in 0..rounds {
        for (k, n) in [0, viewers].into_iter().enumerate() {
            let f = fly(&seconds, n, &out);
            println!(
                "  round {round}, {n:>4} viewers: CPU {:6.2} s (live view's threads {:5.2} s, {:4.1} %), wall {:6.2} s, peak RSS {:6.1} MB",
                f.cpu,
                f.live_cpu,
                100.0 * f.live_cpu / f.cpu,
                f.wall,
                f.peak_rss_mb
            );
            if n > 0 {
                shares.push(f.live_cpu / f.cpu);
            }
            for line in f.said.iter().filter(|l| l.contains("live view")) {
                println!("      {line}");
            }
            if best[k].as_ref().is_none_or(|b| f.cpu < b.cpu) {
                best[k] = Some(f);
            }
        }
    }
    let _ = std::fs::remove_file(&out);
    let [Some(none), Some(many)] = best else {
        return;
    };
    println!(
        "live_viewers: least CPU {:.2} s with no viewer, {:.2} s with {viewers}: {:.3}x (wall {:.2} / {:.2} s, peak RSS {:.1} / {:.1} MB); load {}",
        none.cpu,
        many.cpu,
        many.cpu / none.cpu,
        none.wall,
        many.wall,
        none.peak_rss_mb,
        many.peak_rss_mb,
        load()
    );
    shares.sort_by(f64::total_cmp);
    if let Some(median) = shares.get(shares.len() / 2) {
        println!(
            "live_viewers: the live view's own threads, with {viewers} viewers: {:.1} % of the run's CPU (median of {}; least {:.1} %, most {:.1} %)",
            100.0 * median,
            shares.len(),
            100.0 * shares[0],
            100.0 * shares[shares.len() - 1]
        );
    }
}
