//! The flight software in its own process: the same scenario and seed give the same frames
//! (digest) and the same log, message for message except `/telemetry/host_timing`, whether the
//! flight software runs in this process or in `fsw-node` over a UDP or a Unix datagram socket on
//! this machine; the flight computer's own digest agrees, and its process has ended.

mod common;

use common::Scratch;
use std::path::{Path, PathBuf};

use freeflyer::link::{LinkKind, Placement};
use freeflyer::logging::{RunLog, TOPIC_HOST_TIMING};
use freeflyer::run::{Report, Run, RunOptions};
use freeflyer::scenario::ScenarioFile;
use plant::RobotSpec;

fn scratch(name: &str) -> Scratch {
    common::scratch("hil-", name)
}

/// The `fsw-node` executable, built once for this test binary: it is a package of its own
/// (the flight computer's process links no simulator crate), so cargo does not hand its path to
/// this package's tests; this builds it as a user would, `cargo build -p fsw-node`, in this
/// test's profile and target directory, and takes the path cargo reports.
fn node() -> PathBuf {
    static NODE: std::sync::OnceLock<PathBuf> = std::sync::OnceLock::new();
    NODE.get_or_init(|| {
        let cargo = std::env::var_os("CARGO").unwrap_or_else(|| "cargo".into());
        let mut build = std::process::Command::new(cargo);
        build
            .args(["build", "--locked", "-p", "fsw-node", "--bin", "fsw-node"])
            .arg("--message-format=json-render-diagnostics")
            .current_dir(env!("CARGO_MANIFEST_DIR"))
            .stdin(std::process::Stdio::null());
        if !cfg!(debug_assertions) {
            build.arg("--release");
        }
        let out = build.output().expect("cargo runs");
        assert!(
            out.status.success(),
            "cargo build -p fsw-node failed: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        String::from_utf8_lossy(&out.stdout)
            .lines()
            .filter(|l| l.contains("\"compiler-artifact\"") && l.contains("\"fsw-node\""))
            .find_map(|l| {
                let v: serde_json::Value = serde_json::from_str(l).ok()?;
                v["executable"].as_str().map(PathBuf::from)
            })
            .expect("cargo names the fsw-node executable it built")
    })
    .clone()
}

/// Flies `scenario` with seed 1 where `placement` says, logged to `path`.
fn fly(scenario: &str, placement: &Placement, path: &Path) -> Report {
    let spec = RobotSpec::from_toml_str(plant::ROBOT_TOML, "robot.toml").unwrap();
    let file = ScenarioFile::builtin(scenario).unwrap().unwrap();
    let log = RunLog::create(path, &file, &spec, plant::ROBOT_TOML, 1, true).unwrap();
    let opts = RunOptions {
        seed: 1,
        duration: None,
    };
    let mut run = Run::placed(file, &spec, &opts, placement).unwrap();
    let pid = run.sim.flight_pid();
    assert_eq!(pid.is_some(), *placement != Placement::InProcess);
    run.attach_log(log);
    run.run_to_end();
    run.finish().unwrap();
    let report = run.report(false);
    let log = run.take_log().unwrap();
    log.verdict(&report);
    assert_eq!(log.finish().unwrap().dropped, 0);
    drop(run);
    if let Some(pid) = pid {
        // Ended and reaped: the flight computer process is gone.
        #[cfg(target_os = "linux")]
        assert!(
            !Path::new(&format!("/proc/{pid}")).exists(),
            "flight computer process {pid} still there"
        );
    }
    report
}

/// Every message of the log but the wall-clock one: (topic, log time, bytes).
fn messages(path: &Path) -> Vec<(String, u64, Vec<u8>)> {
    let bytes = std::fs::read(path).unwrap();
    mcap::MessageStream::new(&bytes)
        .unwrap()
        .map(|m| m.unwrap())
        .filter(|m| m.channel.topic != TOPIC_HOST_TIMING)
        .map(|m| (m.channel.topic.clone(), m.log_time, m.data.to_vec()))
        .collect()
}

fn same_run_every_way(scenario: &str) {
    let here = scratch(&format!("{scenario}-inproc"));
    let inproc = fly(scenario, &Placement::InProcess, &here.0);
    assert!(inproc.passed(), "{scenario} passes in process");
    assert!(inproc.remote.is_none());
    let expected = messages(&here.0);
    assert!(expected.len() > 1000, "{} messages", expected.len());
    for link in [LinkKind::Udp, LinkKind::Unix] {
        let there = scratch(&format!("{scenario}-{link:?}"));
        let placement = Placement::Process { link, node: node() };
        let r = fly(scenario, &placement, &there.0);
        assert_eq!(
            format!("{:016x}", r.digest),
            format!("{:016x}", inproc.digest),
            "{scenario} over {link:?}: digest"
        );
        let remote = r.remote.expect("the flight computer's summary");
        assert_eq!(
            remote.digest, r.digest,
            "the flight computer saw the same frames"
        );
        assert_eq!(remote.ticks, (r.simulated * 1000.0).round() as u64);
        assert_eq!((remote.refused, remote.lost), (0, 0));
        assert_eq!(
            r.outcomes, inproc.outcomes,
            "{scenario} over {link:?}: criteria"
        );
        let got = messages(&there.0);
        assert_eq!(
            got.len(),
            expected.len(),
            "{scenario} over {link:?}: message count"
        );
        if let Some(i) = (0..got.len()).find(|&i| got[i] != expected[i]) {
            panic!(
                "{scenario} over {link:?}: message {i} differs: {} at {} ns",
                got[i].0, got[i].1
            );
        }
    }
}

#[test]
fn station_keep_flies_the_same_in_process_and_over_udp_and_unix_sockets() {
    same_run_every_way("station-keep");
}

#[test]
fn two_arm_carry_flies_the_same_in_process_and_over_udp_and_unix_sockets() {
    same_run_every_way("two-arm-carry");
}

#[test]
fn link_loss_over_udp_is_the_in_process_run_and_the_flight_computer_counts_the_lost_frames() {
    let here = scratch("link-loss-inproc");
    let inproc = fly("link-loss", &Placement::InProcess, &here.0);
    let there = scratch("link-loss-udp");
    let placement = Placement::Process {
        link: LinkKind::Udp,
        node: node(),
    };
    let r = fly("link-loss", &placement, &there.0);
    assert!(r.passed(), "detected, safed, recovered");
    assert_eq!(r.digest, inproc.digest);
    assert_eq!(r.outcomes, inproc.outcomes);
    let remote = r.remote.expect("the flight computer's summary");
    assert_eq!((remote.lost, remote.refused), (200, 0));
    assert_eq!(r.link.dropped, 200);
    assert_eq!(messages(&there.0), messages(&here.0));
}

/// `fsw-sim --realtime --fsw process`: paced by the wall clock, it reports the round trips and
/// logs them on `/telemetry/link`, which lockstep runs do not have.
#[test]
fn a_real_time_run_over_udp_reports_its_round_trips() {
    let log = scratch("realtime");
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_fsw-sim"))
        .args([
            "--realtime",
            "--fsw",
            "process",
            "--duration",
            "0.5",
            "--node",
        ])
        .arg(node())
        .arg("--out")
        .arg(&log.0)
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert_eq!(out.status.code(), Some(0), "{text}");
    let line = text
        .lines()
        .find(|l| l.contains("round trip"))
        .unwrap_or_else(|| panic!("no round trip figures:\n{text}"));
    assert!(
        line.contains("p50") && line.contains("p99") && line.contains("lost"),
        "{line}"
    );
    assert!(text.contains("over udp:127.0.0.1:"), "{text}");
    let bytes = std::fs::read(&log.0).unwrap();
    let summary = mcap::Summary::read(&bytes)
        .unwrap()
        .expect("a finished log");
    let topics: Vec<&str> = summary
        .channels
        .values()
        .map(|c| c.topic.as_str())
        .collect();
    assert!(topics.contains(&"/telemetry/link"), "{topics:?}");
    let lockstep = scratch("lockstep-no-link-topic");
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_fsw-sim"))
        .args(["--duration", "0.5", "--out"])
        .arg(&lockstep.0)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(0));
    let bytes = std::fs::read(&lockstep.0).unwrap();
    let summary = mcap::Summary::read(&bytes)
        .unwrap()
        .expect("a finished log");
    assert!(
        summary
            .channels
            .values()
            .all(|c| c.topic != "/telemetry/link"),
        "lockstep logs carry no wall-clock link channel"
    );
}

/// A flight computer someone else started: `fsw-node --listen --key-file` serves two runs of
/// `fsw-sim --connect --key-file` in a row, each with the in-process digest; the test ends it by
/// its pid.
#[test]
fn fsw_sim_connects_to_a_flight_computer_started_by_someone_else() {
    use std::io::BufRead;
    /// Ends the node by its pid however the test ends.
    struct Ended(std::process::Child);
    impl Drop for Ended {
        fn drop(&mut self) {
            let _ = self.0.kill();
            let _ = self.0.wait();
        }
    }
    let key = scratch("connect-key");
    freeflyer::link::write_key_file(&key.0, &[0x5a; fsw::node::KEY_LEN]).unwrap();
    let key_file = key.0.to_str().unwrap().to_string();
    let node = std::process::Command::new(node())
        .args(["--listen", "udp:127.0.0.1:0", "--key-file", &key_file])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let mut node = Ended(node);
    let mut line = String::new();
    std::io::BufReader::new(node.0.stdout.take().unwrap())
        .read_line(&mut line)
        .unwrap();
    let at = line
        .trim()
        .strip_prefix(freeflyer::link::LISTENING)
        .unwrap_or_else(|| panic!("{line:?}"))
        .to_string();
    let digest = |extra: &[&str]| {
        let out = std::process::Command::new(env!("CARGO_BIN_EXE_fsw-sim"))
            .args(["--no-log", "--duration", "1"])
            .args(extra)
            .output()
            .unwrap();
        let text = String::from_utf8_lossy(&out.stdout).to_string();
        assert_eq!(out.status.code(), Some(0), "{text}");
        text.lines()
            .find_map(|l| l.split("frame digest ").nth(1).map(str::to_string))
            .unwrap_or_else(|| panic!("no digest:\n{text}"))
    };
    let inproc = digest(&[]);
    let first = digest(&["--connect", &at, "--key-file", &key_file]);
    let second = digest(&["--connect", &at, "--key-file", &key_file]);
    let pid = node.0.id();
    let still_serving = node.0.try_wait().unwrap().is_none();
    drop(node);
    assert!(still_serving, "fsw-node (pid {pid}) serves run after run");
    assert_eq!(first, inproc);
    assert_eq!(second, inproc);
}

#[test]
fn a_flight_computer_that_is_not_there_is_reported_not_waited_for() {
    let spec = RobotSpec::from_toml_str(plant::ROBOT_TOML, "robot.toml").unwrap();
    let file = ScenarioFile::builtin("station-keep").unwrap().unwrap();
    let missing = Placement::Process {
        link: LinkKind::Udp,
        node: PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("no-such-fsw-node"),
    };
    let e = match Run::placed(file, &spec, &RunOptions::default(), &missing) {
        Ok(_) => panic!("a run without its flight computer"),
        Err(e) => e.to_string(),
    };
    assert!(
        e.contains("no-such-fsw-node") && e.contains("fsw-node"),
        "{e}"
    );
}
