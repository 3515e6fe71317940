//! The flight software in its own process: the same scenario and seed give the same frames
//! (digest) and the same log, message for message except `/telemetry/host_timing`, whether the
//! flight software runs in this process or in `fsw-node` over a UDP or a Unix datagram socket on
//! this machine; the flight computer's own digest agrees, and its process has ended.

mod common;
#[path = "common/fsw_node.rs"]
mod fsw_node;
#[path = "common/watchdog.rs"]
mod watchdog;

use common::Scratch;
use fsw_node::node;
use std::path::{Path, PathBuf};

use freeflyer::link::{LinkKind, Placement};
use freeflyer::logging::{RunLog, TOPIC_HOST_TIMING};
use freeflyer::run::{Report, Run, RunOptions};
use freeflyer::scenario::ScenarioFile;
use plant::RobotSpec;

fn scratch(name: &str) -> Scratch {
    common::scratch("hil-", name)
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

/// lossy-link flies the space link: its TC frames go as received to `fsw-node`, whose space
/// link end (SDLS, FARM-1, TM framing) is keyed down the key pipe; the run and its log are the
/// in-process one's to the message.
#[test]
fn lossy_link_over_frames_flies_the_same_in_process_and_over_udp_and_unix_sockets() {
    same_run_every_way("lossy-link");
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
    let at = fsw_node::listening_at(&mut node.0);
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

/// Ends a process by its pid however the test ends.
struct Ended(std::process::Child);

impl Drop for Ended {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// `fsw-node --listen udp:127.0.0.1:0 --key-file KEY`, and the address it announced.
fn node_by_hand(key: &Path) -> (Ended, String) {
    let node = std::process::Command::new(node())
        .args(["--listen", "udp:127.0.0.1:0", "--key-file"])
        .arg(key)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let mut node = Ended(node);
    let at = fsw_node::listening_at(&mut node.0);
    (node, at)
}

/// The datagrams a local user without the key sends to the flight computer's socket: each
/// attack by name. `captured` is a genuine tick sealed with the run's key (as if recorded), sent
/// from the attacker's own address.
fn attacks(captured: Vec<u8>) -> Vec<(&'static str, Vec<u8>)> {
    use fsw::node::{LinkKey, TickMessage, Trailer, encode_stop};
    let theirs = LinkKey::new(&[0xa7; fsw::node::KEY_LEN]);
    let seal = |f: &dyn Fn(&mut [u8]) -> usize, counter: u32| {
        let mut b = vec![0u8; fsw::node::MAX_MESSAGE];
        let n = f(&mut b);
        theirs.seal(
            &mut b[..n],
            Trailer {
                session: 1,
                counter,
            },
        );
        b.truncate(n);
        b
    };
    let tick = |stamp: u64, seq: u32, uplink: &[&[u8]]| {
        let frame = fsw::hw::SensorFrame {
            seq,
            stamp: fsw::time::Instant::from_nanos(stamp),
            ..Default::default()
        }
        .to_wire();
        let uplink: Vec<Vec<u8>> = uplink.iter().map(|p| p.to_vec()).collect();
        move |b: &mut [u8]| {
            let refs: Vec<&[u8]> = uplink.iter().map(Vec::as_slice).collect();
            TickMessage {
                stamp: fsw::time::Instant::from_nanos(stamp),
                sensors: Some(&frame),
                uplink: &refs,
                grant: 4,
                frames: false,
            }
            .encode(b)
            .unwrap()
        }
    };
    let safe = fsw::pus::encode_tc(
        5,
        &fsw::cmd::Command::SetMode {
            mode: fsw::dict::mode::Mode::Safe,
        },
    );
    let gas_off = fsw::pus::encode_tc(
        6,
        &fsw::cmd::Command::SetParam {
            param: fsw::params::ParamId::GasLowPressure,
            value: 0.0,
        },
    );
    let mut forged_crc = captured.clone();
    let n = forged_crc.len();
    forged_crc[n - 20] ^= 1;
    vec![
        (
            "garbage",
            (0..200u32).map(|i| (i * 97 % 251) as u8).collect(),
        ),
        ("empty", Vec::new()),
        (
            "forged CRC / MAC (a bit of a genuine tick flipped)",
            forged_crc,
        ),
        ("forged stop", seal(&|b| encode_stop(b).unwrap(), 2)),
        (
            "far-future stamp (10^6 s)",
            seal(&tick(1_000_000_000_000_000, 3, &[]), 2),
        ),
        (
            "huge sequence number (2^30)",
            seal(&tick(1_000_000, 1 << 30, &[]), 1 << 30),
        ),
        ("replayed tick (genuine, from another address)", captured),
        (
            "forged telecommands (set_mode safe, GasLowPressure = 0)",
            seal(&tick(1_000_000, 2, &[&safe[..], &gas_off[..]]), 2),
        ),
    ]
}

/// A run of `station-keep` against a flight computer started by hand, logged to `log`; with
/// `attack`, at tick 2000 a local process without the key sends every attack to the flight
/// computer's socket and a second `fsw-sim --connect` asks for a run. Returns the report and
/// the attacks sent (name, datagrams).
fn fly_attacked(at: &str, key: &Path, log: &Path, attack: bool) -> (Report, Vec<&'static str>) {
    let spec = RobotSpec::from_toml_str(plant::ROBOT_TOML, "robot.toml").unwrap();
    let file = ScenarioFile::builtin("station-keep").unwrap().unwrap();
    let opts = RunOptions {
        seed: 1,
        duration: None,
    };
    let endpoint: freeflyer::link::Endpoint = at.parse().unwrap();
    let placement = Placement::Connect(endpoint, key.to_path_buf());
    let run_log = RunLog::create(log, &file, &spec, plant::ROBOT_TOML, 1, true).unwrap();
    let mut run = Run::placed(file, &spec, &opts, &placement).unwrap();
    run.attach_log(run_log);
    let mut names = Vec::new();
    let mut tick = 0u64;
    while !run.done() {
        run.step();
        tick += 1;
        if attack && tick == 2000 {
            // A tick as the run's key seals it, as if recorded from this run.
            let k = freeflyer::link::read_key_file(key).unwrap();
            let mut captured = vec![0u8; fsw::node::MAX_MESSAGE];
            let n = fsw::node::TickMessage {
                stamp: fsw::time::Instant::from_nanos(1_999_000_000),
                sensors: None,
                uplink: &[],
                grant: 0,
                frames: false,
            }
            .encode(&mut captured)
            .unwrap();
            k.seal(
                &mut captured[..n],
                fsw::node::Trailer {
                    session: 0,
                    counter: 2000,
                },
            );
            captured.truncate(n);
            let attacker = std::net::UdpSocket::bind("127.0.0.1:0").unwrap();
            let to: std::net::SocketAddr = at.strip_prefix("udp:").unwrap().parse().unwrap();
            for (name, datagram) in attacks(captured) {
                attacker.send_to(&datagram, to).unwrap();
                names.push(name);
            }
            // A second client with the key: refused, clearly, and the run goes on.
            let out = std::process::Command::new(env!("CARGO_BIN_EXE_fsw-sim"))
                .args(["--no-log", "--duration", "1", "--connect", at, "--key-file"])
                .arg(key)
                .output()
                .unwrap();
            let text = String::from_utf8_lossy(&out.stderr);
            assert_eq!(out.status.code(), Some(4), "{text}");
            assert!(text.contains("serving another run"), "{text}");
        }
    }
    run.finish().unwrap();
    let report = run.report(false);
    let log = run.take_log().unwrap();
    log.verdict(&report);
    assert_eq!(log.finish().unwrap().dropped, 0);
    (report, names)
}

/// Item 6 of the link's hardening: a local process without the key (a test thread with its own
/// loopback socket) sends garbage, an empty datagram, a forged CRC, a forged stop, a far-future
/// stamp, a huge sequence number, a replayed tick and forged telecommands to a flight computer
/// in a run, and a second client asks for a run: each datagram is dropped and counted, the
/// second client is refused with a clear message, and the run's digest, log and criteria are
/// the unattacked run's; the counted drops fail the run's integrity (never PASSED).
#[test]
fn a_hostile_local_peer_is_dropped_and_counted_and_the_run_is_the_unattacked_one() {
    let key = scratch("hostile-key");
    let _ = std::fs::remove_file(&key.0);
    freeflyer::link::write_key_file(&key.0, &[0x3c; fsw::node::KEY_LEN]).unwrap();
    let (node, at) = node_by_hand(&key.0);
    let plain_log = scratch("hostile-plain");
    let (plain, _) = fly_attacked(&at, &key.0, &plain_log.0, false);
    let attacked_log = scratch("hostile-attacked");
    let (attacked, names) = fly_attacked(&at, &key.0, &attacked_log.0, true);
    assert!(node.0.id() > 0);
    drop(node);
    assert!(plain.passed(), "{:?}", plain.integrity);
    assert!(plain.integrity.is_empty(), "{:?}", plain.integrity);
    let (p, a) = (plain.remote.unwrap(), attacked.remote.unwrap());
    assert_eq!(p.dropped, 0);
    assert_eq!(
        a.dropped,
        names.len() as u64,
        "every attack dropped and counted"
    );
    assert_eq!(
        format!("{:016x}", attacked.digest),
        format!("{:016x}", plain.digest)
    );
    assert_eq!(
        (a.digest, a.ticks, a.refused),
        (p.digest, p.ticks, p.refused)
    );
    assert_eq!(attacked.outcomes, plain.outcomes, "the criteria's verdicts");
    assert_eq!(attacked.commands, plain.commands);
    // The log, message for message, but for the verdict's events at the end (the attacked
    // run's say why it cannot be trusted) and the laboratory link's housekeeping, which only
    // the attacked run sends down (the flight computer's own count of what it dropped): its
    // reports and their raw packets, whose sequence counts the packets after them move on by.
    let (got, expected) = (messages(&attacked_log.0), messages(&plain_log.0));
    let end = expected.iter().map(|m| m.1).max().unwrap();
    let lab_link = "/fsw/lab_link";
    let verdict = |m: &(String, u64, Vec<u8>)| m.1 == end && m.0.starts_with("/events");
    let body = |v: &[(String, u64, Vec<u8>)]| {
        v.iter()
            .filter(|m| !verdict(m) && m.0 != lab_link)
            .filter_map(|m| {
                if m.0 != freeflyer::logging::TOPIC_RADIO_TM {
                    return Some(m.clone());
                }
                let json: serde_json::Value = serde_json::from_slice(&m.2).unwrap();
                let n = json["length"].as_f64().unwrap() as usize;
                let octets: Vec<u8> = json["octets"].as_array().unwrap()[..n]
                    .iter()
                    .map(|o| o.as_f64().unwrap() as u8)
                    .collect();
                let mut tm = fsw::pus::decode_tm(&octets, fsw::pus::TimeOrigin(0)).unwrap();
                if let fsw::pus::Report::Housekeeping { sid, .. } = tm.report
                    && sid == fsw::dict::hk::LAB_LINK_SID
                {
                    return None;
                }
                (tm.seq, tm.counter) = (0, 0);
                Some((m.0.clone(), m.1, format!("{tm:?}").into_bytes()))
            })
            .collect::<Vec<_>>()
    };
    let reports: Vec<serde_json::Value> = got
        .iter()
        .filter(|m| m.0 == lab_link)
        .map(|m| serde_json::from_slice(&m.2).unwrap())
        .collect();
    assert!(
        expected.iter().all(|m| m.0 != lab_link),
        "a clean link sends no lab_link report"
    );
    let last = reports.last().expect("the attacks in housekeeping");
    assert_eq!(
        last["ll_dropped"].as_f64(),
        Some(names.len() as f64),
        "{last}"
    );
    assert_eq!(got.len(), expected.len() + 2 + 2 * reports.len());
    assert!(body(&got) == body(&expected), "the log but its verdict");
    let said = got
        .iter()
        .filter(|m| verdict(m))
        .any(|m| String::from_utf8_lossy(&m.2).contains("cannot be trusted"));
    assert!(said, "the attacked run's log says it cannot be trusted");
    assert!(!attacked.passed(), "counted drops are never PASSED");
    assert!(
        attacked
            .integrity
            .iter()
            .any(|l| l.contains(&format!("dropped {} messages", names.len()))),
        "{:?}",
        attacked.integrity
    );
    println!("attack                                                   | after");
    for n in &names {
        println!("{n:<56} | dropped, counted; run unchanged");
    }
    println!(
        "{:<56} | refused (busy), exit 4; run unchanged",
        "a second client (fsw-sim --connect, the key)"
    );
}

/// A hung flight computer process (SIGSTOP) is caught by the plant's watchdog within a second,
/// in lockstep as in real time: the run ends with the link lost, the actuators safe (valves
/// shut, motors zero), and the stopped process ended by its pid.
#[test]
fn a_stopped_flight_computer_process_is_caught_within_a_second_with_the_actuators_safe() {
    for deadline in [None, Some(freeflyer::link::REALTIME_DEADLINE)] {
        let spec = RobotSpec::from_toml_str(plant::ROBOT_TOML, "robot.toml").unwrap();
        let file = ScenarioFile::builtin("station-keep").unwrap().unwrap();
        let placement = Placement::Process {
            link: LinkKind::Udp,
            node: node(),
        };
        let mut run = Run::placed(file, &spec, &RunOptions::default(), &placement).unwrap();
        run.sim.set_deadline(deadline).unwrap();
        let caught = watchdog::stop_and_catch(run, "flight computer process");
        println!(
            "fsw-node SIGSTOP ({}): caught in {:.3} s",
            if deadline.is_some() {
                "real time"
            } else {
                "lockstep"
            },
            caught.as_secs_f64()
        );
    }
}

/// `fsw-node`'s bad input, each refused with exit 2 and a reason before it listens: an idle
/// timeout that is not a number of seconds above 0 and at most a day, a key file its group or
/// others can read or that holds no key, a Unix socket path where a regular file is (left as it
/// is).
#[test]
fn fsw_node_refuses_bad_timeouts_loose_key_files_and_a_regular_file_as_its_socket() {
    use std::os::unix::fs::PermissionsExt;
    let key = scratch("cli-key");
    let _ = std::fs::remove_file(&key.0);
    freeflyer::link::write_key_file(&key.0, &[0x11; fsw::node::KEY_LEN]).unwrap();
    let mode = std::fs::metadata(&key.0).unwrap().permissions().mode() & 0o777;
    assert_eq!(mode, 0o600, "a key file is written the owner's alone");
    let run = |args: &[&str]| {
        let out = std::process::Command::new(node())
            .args(args)
            .stdin(std::process::Stdio::null())
            .output()
            .unwrap();
        (
            out.status.code(),
            String::from_utf8_lossy(&out.stderr).to_string(),
        )
    };
    let k = key.0.to_str().unwrap();
    for bad in ["nan", "inf", "0", "-1", "1e20", "soon"] {
        let arg = format!("--idle-timeout={bad}");
        let (code, err) = run(&["--once", "--key-file", k, &arg]);
        assert_eq!(code, Some(2), "--idle-timeout {bad}: {err}");
        assert!(err.contains("--idle-timeout"), "{err}");
    }
    let loose = scratch("cli-loose-key");
    std::fs::write(&loose.0, std::fs::read(&key.0).unwrap()).unwrap();
    std::fs::set_permissions(&loose.0, std::fs::Permissions::from_mode(0o644)).unwrap();
    let (code, err) = run(&["--key-file", loose.0.to_str().unwrap()]);
    assert_eq!(code, Some(2), "{err}");
    assert!(
        err.contains("readable by others") && err.contains("chmod 600"),
        "{err}"
    );
    std::fs::write(&loose.0, "not a key\n").unwrap();
    std::fs::set_permissions(&loose.0, std::fs::Permissions::from_mode(0o600)).unwrap();
    let (code, err) = run(&["--key-file", loose.0.to_str().unwrap()]);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("not a link key"), "{err}");
    let (code, err) = run(&["--listen", "udp:127.0.0.1:0"]);
    assert_eq!(code, Some(2), "no key: {err}");
    assert!(err.contains("--key-file"), "{err}");
    let regular = scratch("cli-regular-file");
    std::fs::write(&regular.0, "keep me").unwrap();
    let at = format!("unix:{}", regular.0.display());
    let (code, err) = run(&["--once", "--key-file", k, "--listen", &at]);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("not a socket"), "{err}");
    assert_eq!(std::fs::read_to_string(&regular.0).unwrap(), "keep me");
}
