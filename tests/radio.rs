//! The radio endpoint in a run: a telecommand from outside goes up through the scenario's link,
//! is verified like the ground station's own (and counted in the report), every telemetry packet
//! the ground receives comes out to the outside ground, and the packet files hold them all.

use std::net::UdpSocket;
use std::time::Duration;

use freeflyer::radio::{GroundEndpoint, PacketFiles, Radio};
use freeflyer::run::{Run, RunOptions};
use freeflyer::scenario::ScenarioFile;
use fsw::cmd::Command;
use fsw::modes::Mode;
use fsw::pus::{Report, Stage, decode_tm, encode_tc};
use plant::RobotSpec;

#[test]
fn a_telecommand_from_outside_flies_and_every_packet_goes_out() {
    let ground = UdpSocket::bind("127.0.0.1:0").unwrap();
    ground
        .set_read_timeout(Some(Duration::from_millis(200)))
        .unwrap();
    let spec = format!("udp:{},127.0.0.1:0", ground.local_addr().unwrap());
    let radio = Radio::open(GroundEndpoint::parse(&spec, false).unwrap()).unwrap();
    let tc_addr = radio.endpoint().tc;

    let robot = RobotSpec::from_toml_str(plant::ROBOT_TOML, "robot.toml").unwrap();
    let file = ScenarioFile::builtin("station-keep").unwrap().unwrap();
    let opts = RunOptions {
        seed: 1,
        duration: Some(3.0),
    };
    let mut run = Run::new(file, &robot, &opts).unwrap();
    let dir = std::env::temp_dir().join(format!("freeflyer-radio-{}", std::process::id()));
    run.attach_packets(PacketFiles::create(&dir).unwrap());
    run.attach_radio(radio);
    run.set_timeline(false);

    // set_mode idle as an outside ground numbers it: count 5.
    let tc = encode_tc(5, &Command::SetMode { mode: Mode::Idle });
    ground.send_to(&tc, tc_addr).unwrap();
    run.run_to_end();
    let report = run.report(false);
    let stats = run.radio().unwrap().stats();
    run.take_packets().unwrap().finish().unwrap();

    // Out to the outside ground: every packet the ground received, in order.
    let mut out = Vec::new();
    let mut buf = [0u8; 2048];
    while let Ok(n) = ground.recv(&mut buf) {
        out.push(buf[..n].to_vec());
    }
    let tm = std::fs::read(dir.join("tm.bin")).unwrap();
    assert_eq!(out.concat(), tm, "datagrams and tm.bin");
    assert_eq!(stats.tm_sent as usize, out.len());
    assert_eq!((stats.tc_received, stats.tc_dropped), (1, 0));
    // Its verification came down: accepted, started, completed, under its own count.
    let stages: Vec<Stage> = out
        .iter()
        .filter_map(|p| {
            match decode_tm(
                p,
                freeflyer::sim::time_origin(freeflyer::sim::DEFAULT_EPOCH_NS),
            )
            .unwrap()
            .report
            {
                Report::Verification {
                    request,
                    stage,
                    result: Ok(()),
                } if request.seq() == 5 => Some(stage),
                _ => None,
            }
        })
        .collect();
    assert_eq!(stages, [Stage::Accepted, Stage::Started, Stage::Completed]);
    // Counted as the ground station's own, and the robot is in Idle.
    assert_eq!(report.commands, (1, 0));
    assert_eq!(report.final_mode, Mode::Idle);
    // Its reports are not taken for those of a command nobody sent.
    assert!(report.integrity.is_empty(), "{:?}", report.integrity);
    // tc.bin holds what went up: that telecommand only (the timeline is off).
    assert_eq!(std::fs::read(dir.join("tc.bin")).unwrap(), tc.to_vec());
    let _ = std::fs::remove_dir_all(dir);
}

// ---------------------------------------------------------------------------------------------
// `fsw-sim --ground` in every placement: the flight software in this process, in an `fsw-node`
// the run starts (`--fsw process`), in one started by hand (`--connect`), and on the emulated
// Cortex-M7 (`--fsw qemu`). A ground on loopback in this test sends telecommands and takes the
// telemetry, as Yamcs does.

#[path = "common/fsw_node.rs"]
mod fsw_node;

use std::collections::BTreeMap;
use std::io::{BufRead, BufReader, Read, Write};
use std::net::TcpStream;
use std::path::PathBuf;
use std::process::{Child, Stdio};

use fsw::pus::{Ack, Sender, TcBytes, encode_tc_from};

/// The outside ground's source ID (the in-process ground station is 1).
const OUTSIDE: u16 = 7;

/// Ends a process by its pid however the test ends.
struct Ended(Child);

impl Drop for Ended {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// How the test's ground reaches the robot.
#[derive(Clone, Copy, PartialEq)]
enum Via {
    /// No endpoint at all.
    Off,
    /// `--ground udp:…`.
    Udp,
    /// `--ground tcp:…`.
    Tcp,
}

/// What a run of `fsw-sim` gave.
struct Flown {
    /// Its exit status code.
    code: Option<i32>,
    /// Its standard output (the summary).
    stdout: String,
    /// The frame digest the summary gives.
    digest: String,
    /// The telemetry packets that reached the test's ground, in order.
    tm: Vec<Vec<u8>>,
}

/// The telecommands the outside ground sends: set_mode idle and a noop, counts 1
/// and 2 from [`OUTSIDE`], asking for every success report (flags `1111`).
fn outside_commands() -> Vec<TcBytes> {
    let sender = Sender {
        source: OUTSIDE,
        ack: Ack::ALL,
    };
    vec![
        encode_tc_from(sender, 1, &Command::SetMode { mode: Mode::Idle }),
        encode_tc_from(sender, 2, &Command::NoOp {}),
    ]
}

/// Flies station-keep with `fsw-sim ARGS` (seed 1) and the endpoint `via`; `commands` go up
/// from the test's ground as soon as the endpoint is open.
fn fly_sim(args: &[&str], via: Via, commands: &[TcBytes]) -> Flown {
    let tm_sock = UdpSocket::bind("127.0.0.1:0").unwrap();
    tm_sock
        .set_read_timeout(Some(Duration::from_millis(300)))
        .unwrap();
    let mut sim = std::process::Command::new(env!("CARGO_BIN_EXE_fsw-sim"));
    sim.args(["--scenario", "station-keep", "--seed", "1"])
        .args(args);
    match via {
        Via::Off => {}
        Via::Udp => {
            sim.arg("--ground")
                .arg(format!("udp:{},127.0.0.1:0", tm_sock.local_addr().unwrap()));
        }
        Via::Tcp => {
            sim.args(["--ground", "tcp:127.0.0.1:0,127.0.0.1:0"]);
        }
    }
    sim.stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped());
    let mut child = Ended(sim.spawn().unwrap());
    let mut stdout = child.0.stdout.take().unwrap();
    let out = std::thread::spawn(move || {
        let mut s = String::new();
        let _ = stdout.read_to_string(&mut s);
        s
    });
    // The endpoint's addresses, from the line fsw-sim writes once it is open.
    let (addr_tx, addr_rx) = std::sync::mpsc::channel();
    let stderr = child.0.stderr.take().unwrap();
    let err = std::thread::spawn(move || {
        let mut all = String::new();
        for line in BufReader::new(stderr).lines().map_while(Result::ok) {
            if let Some(rest) = line.strip_prefix("fsw-sim: radio open to the ground, ") {
                let _ = addr_tx.send(rest.to_string());
            }
            all.push_str(&line);
            all.push('\n');
        }
        all
    });
    let mut tm = Vec::new();
    let mut tcp_tm = None;
    // The telecommand client, kept open to the run's end: a closed client is a lost one.
    let mut tc_client = None;
    if via != Via::Off {
        let line = addr_rx
            .recv_timeout(Duration::from_secs(60))
            .expect("fsw-sim says where its radio is");
        // "udp: telemetry to A, telecommands on B (…)" or "tcp: telemetry served on A, …".
        let addr_after = |key: &str| -> std::net::SocketAddr {
            let rest = &line[line.find(key).unwrap_or_else(|| panic!("{line}")) + key.len()..];
            rest.split([',', ' ']).next().unwrap().parse().unwrap()
        };
        let tc_addr = addr_after("telecommands on ");
        if via == Via::Udp {
            let ground = UdpSocket::bind("127.0.0.1:0").unwrap();
            for c in commands {
                ground.send_to(c, tc_addr).unwrap();
            }
        } else {
            let mut tm_conn = TcpStream::connect(addr_after("telemetry served on ")).unwrap();
            tm_conn
                .set_read_timeout(Some(Duration::from_secs(120)))
                .unwrap();
            tcp_tm = Some(std::thread::spawn(move || {
                let mut bytes = Vec::new();
                let _ = tm_conn.read_to_end(&mut bytes);
                bytes
            }));
            let mut tc_conn = TcpStream::connect(tc_addr).unwrap();
            for c in commands {
                tc_conn.write_all(c).unwrap();
            }
            tc_client = Some(tc_conn);
        }
    }
    if via == Via::Udp {
        // Taken while the run flies, so that no datagram waits in a full buffer.
        let mut buf = [0u8; 2048];
        loop {
            match tm_sock.recv(&mut buf) {
                Ok(n) => tm.push(buf[..n].to_vec()),
                Err(_) if child.0.try_wait().unwrap().is_some() => break,
                Err(_) => {}
            }
        }
    }
    let status = child.0.wait().unwrap();
    drop(tc_client);
    let stdout = out.join().unwrap();
    let stderr = err.join().unwrap();
    if let Some(t) = tcp_tm {
        let bytes = t.join().unwrap();
        let mut at = 0;
        while at + 6 <= bytes.len() {
            let n = usize::from(u16::from_be_bytes([bytes[at + 4], bytes[at + 5]])) + 7;
            assert!(at + n <= bytes.len(), "a packet cut at the stream's end");
            tm.push(bytes[at..at + n].to_vec());
            at += n;
        }
        assert_eq!(at, bytes.len(), "the stream is whole packets");
    }
    let digest = stdout
        .lines()
        .find_map(|l| l.split("frame digest ").nth(1).map(str::to_string))
        .unwrap_or_else(|| panic!("no digest:\n{stdout}\n{stderr}"));
    // Every packet the radio handed over reached the test's ground.
    if via != Via::Off {
        let sent = format!("radio: {} telemetry packets to the ground system", tm.len());
        assert!(stdout.contains(&sent), "{} received:\n{stdout}", tm.len());
    }
    Flown {
        code: status.code(),
        stdout,
        digest,
        tm,
    }
}

/// Checks the telemetry the test's ground took: every packet decodes (length, CRC, headers,
/// APID, dictionary), the sequence counts follow one another without a gap (the scenario's
/// link loses nothing), and so do the message type counters of each type and destination.
/// Returns the verification reports of the outside commands: (count, stage) → success.
fn check_tm(tm: &[Vec<u8>]) -> BTreeMap<(u16, Stage), bool> {
    let origin = freeflyer::sim::time_origin(freeflyer::sim::DEFAULT_EPOCH_NS);
    assert!(tm.len() > 20, "{} telemetry packets", tm.len());
    let mut verified = BTreeMap::new();
    let mut counters: BTreeMap<(u8, u8, u16), u16> = BTreeMap::new();
    let mut last_seq: Option<u16> = None;
    for (i, p) in tm.iter().enumerate() {
        let d = decode_tm(p, origin).unwrap_or_else(|e| panic!("packet {i}: {e}"));
        if let Some(s) = last_seq {
            assert_eq!(
                d.seq,
                (s + 1) & 0x3FFF,
                "packet {i}: a gap in the sequence count"
            );
        }
        last_seq = Some(d.seq);
        let key = (p[7], p[8], d.dest);
        if let Some(c) = counters.get(&key) {
            assert_eq!(
                d.counter,
                c.wrapping_add(1),
                "packet {i}: TM({},{}) to {}",
                p[7],
                p[8],
                d.dest
            );
        }
        counters.insert(key, d.counter);
        if let Report::Verification {
            request,
            stage,
            result,
        } = d.report
            && d.dest == OUTSIDE
        {
            verified.insert((request.seq(), stage), result.is_ok());
        }
    }
    verified
}

/// Each outside command accepted, started and completed, reported to the outside ground.
fn assert_verified(verified: &BTreeMap<(u16, Stage), bool>) {
    for seq in [1, 2] {
        for stage in [Stage::Accepted, Stage::Started, Stage::Completed] {
            assert_eq!(
                verified.get(&(seq, stage)),
                Some(&true),
                "count {seq} {stage:?}: {verified:?}"
            );
        }
    }
}

/// The `/commands` records of the outside commands in the log at `path`: by count, the
/// command's name, its arguments and its stages in order.
fn outside_in_log(path: &std::path::Path) -> BTreeMap<u32, (String, String, Vec<String>)> {
    let bytes = std::fs::read(path).unwrap();
    let mut out: BTreeMap<u32, (String, String, Vec<String>)> = BTreeMap::new();
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        if m.channel.topic != "/commands" {
            continue;
        }
        let v: serde_json::Value = serde_json::from_slice(&m.data).unwrap();
        let args = v["arguments"].as_str().unwrap_or("").to_string();
        if !args.contains("from outside") {
            continue;
        }
        let e = out
            .entry(v["sequence"].as_u64().unwrap() as u32)
            .or_default();
        e.0 = v["command"].as_str().unwrap_or("").to_string();
        e.1 = args;
        e.2.push(v["stage_name"].as_str().unwrap_or("").to_string());
    }
    out
}

fn assert_logged(path: &std::path::Path) {
    let logged = outside_in_log(path);
    let stages = |s: &[&str]| s.iter().map(|x| x.to_string()).collect::<Vec<_>>();
    // The log records acceptance and completion (the start is not a record of its own).
    let full = stages(&["ISSUED", "ACCEPTED", "COMPLETED"]);
    assert_eq!(logged.len(), 2, "{logged:?}");
    assert_eq!(logged[&1].0, "set_mode", "{logged:?}");
    assert!(logged[&1].1.contains("idle"), "{logged:?}");
    assert_eq!(logged[&1].2, full, "{logged:?}");
    assert_eq!(logged[&2].0, "noop", "{logged:?}");
    assert_eq!(logged[&2].2, full, "{logged:?}");
}

/// A log path under the target directory, removed on drop.
struct Log(PathBuf);

impl Log {
    fn new(name: &str) -> Log {
        let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR"));
        let _ = std::fs::create_dir_all(&dir);
        Log(dir.join(format!("radio-{name}-{}.mcap", std::process::id())))
    }
    fn arg(&self) -> &str {
        self.0.to_str().unwrap()
    }
}

impl Drop for Log {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.0);
    }
}

/// The same flight with and without the endpoint (no outside command): the same digest.
fn assert_endpoint_leaves_the_flight(placement: &[&str]) {
    let mut args = vec!["--no-log", "-d", "3"];
    args.extend_from_slice(placement);
    let without = fly_sim(&args, Via::Off, &[]);
    let with = fly_sim(&args, Via::Udp, &[]);
    assert_eq!(
        (without.code, with.code),
        (Some(0), Some(0)),
        "{}",
        with.stdout
    );
    assert_eq!(
        with.digest, without.digest,
        "the endpoint changed the flight"
    );
    check_tm(&with.tm);
}

/// The summary of a run commanded from outside only (`--timeline off`): both commands
/// counted as the ground's, accepted, the robot left in Idle, nothing untrusted. (Its criteria
/// fail: station keeping is never asked for.)
fn assert_commanded(f: &Flown) {
    let s = &f.stdout;
    assert!(s.contains("2 telecommands from it (0 dropped)"), "{s}");
    assert!(
        s.contains("commands accepted 2, rejected 0; final mode idle"),
        "{s}"
    );
    assert!(
        !s.contains("INTEGRITY") && !s.contains("LINK FAILED"),
        "{s}"
    );
    assert_eq!(
        f.code,
        Some(1),
        "only the criteria of station keeping fail: {s}"
    );
}

/// Flies `placement` lockstep with the outside commands over UDP and a log, then checks the
/// socket, the log and the packets.
fn commanded_over_udp(name: &str, placement: &[&str]) -> Flown {
    let log = Log::new(name);
    let mut args = vec!["-d", "3", "--timeline", "off", "-o", log.arg()];
    args.extend_from_slice(placement);
    let f = fly_sim(&args, Via::Udp, &outside_commands());
    assert_commanded(&f);
    assert_verified(&check_tm(&f.tm));
    assert_logged(&log.0);
    f
}

#[test]
fn the_radio_endpoint_flies_with_the_flight_software_in_its_own_process() {
    let node = fsw_node::node();
    let node = node.to_str().unwrap();
    let placement = ["--fsw", "process", "--node", node];
    let t = std::time::Instant::now();
    commanded_over_udp("process", &placement);
    assert_endpoint_leaves_the_flight(&placement);
    // TCP, paced by the wall clock: the same commands verified on the stream.
    let mut args = vec!["--no-log", "-d", "3", "--realtime", "--timeline", "off"];
    args.extend_from_slice(&placement);
    let f = fly_sim(&args, Via::Tcp, &outside_commands());
    assert!(f.stdout.contains("paced by the wall clock"), "{}", f.stdout);
    assert_commanded(&f);
    assert_verified(&check_tm(&f.tm));
    println!(
        "--fsw process: udp lockstep, udp/no endpoint digests, tcp --realtime: {:.1} s",
        t.elapsed().as_secs_f64()
    );
}

#[test]
fn the_radio_endpoint_flies_against_a_flight_computer_started_by_hand() {
    let key = std::env::temp_dir().join(format!("freeflyer-radio-key-{}", std::process::id()));
    freeflyer::link::write_key_file(&key, &[0x6b; fsw::node::KEY_LEN]).unwrap();
    let node = std::process::Command::new(fsw_node::node())
        .args(["--listen", "udp:127.0.0.1:0", "--key-file"])
        .arg(&key)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let mut node = Ended(node);
    let at = fsw_node::listening_at(&mut node.0);
    let t = std::time::Instant::now();
    let placement = ["--connect", &at, "--key-file", key.to_str().unwrap()];
    commanded_over_udp("connect", &placement);
    assert_endpoint_leaves_the_flight(&placement);
    // Paced by the wall clock, over UDP.
    let mut args = vec!["--no-log", "-d", "3", "--realtime", "--timeline", "off"];
    args.extend_from_slice(&placement);
    let f = fly_sim(&args, Via::Udp, &outside_commands());
    assert!(f.stdout.contains("paced by the wall clock"), "{}", f.stdout);
    assert_commanded(&f);
    assert_verified(&check_tm(&f.tm));
    let still = node.0.try_wait().unwrap().is_none();
    let pid = node.0.id();
    drop(node);
    let _ = std::fs::remove_file(&key);
    assert!(still, "fsw-node (pid {pid}) serves run after run");
    println!(
        "--connect: udp lockstep, udp/no endpoint digests, udp --realtime: {:.1} s",
        t.elapsed().as_secs_f64()
    );
}

#[test]
fn the_radio_endpoint_flies_with_the_firmware_on_the_emulated_cortex_m7() {
    let required = std::env::var("FREEFLYER_REQUIRE_QEMU").is_ok_and(|v| v == "1");
    let skip = |why: &str| {
        assert!(!required, "FREEFLYER_REQUIRE_QEMU=1, but {why}");
        println!("SKIPPED the radio endpoint on QEMU: {why}");
        eprintln!("SKIPPED the radio endpoint on QEMU: {why}");
    };
    if freeflyer::qemu::find_qemu().is_none() {
        return skip(
            "qemu-system-arm is not on the PATH (Debian: apt-get install qemu-system-arm)",
        );
    }
    let firmware = match freeflyer::qemu::build_firmware() {
        Ok(f) => f,
        Err(e) => {
            return skip(&format!(
                "the firmware did not build ({e}; rustup target add thumbv7em-none-eabihf)"
            ));
        }
    };
    let t = std::time::Instant::now();
    let placement = ["--fsw", "qemu", "--firmware", firmware.to_str().unwrap()];
    let f = commanded_over_udp("qemu", &placement);
    assert!(
        f.stdout.contains("instructions per fast tick"),
        "{}",
        f.stdout
    );
    assert_endpoint_leaves_the_flight(&placement);
    println!(
        "--fsw qemu: udp lockstep, udp/no endpoint digests: {:.1} s",
        t.elapsed().as_secs_f64()
    );
}
