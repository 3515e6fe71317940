//! The robot flown from the real Yamcs over the secured space link: the shipped instance
//! `freeflyer-frames` (`ground/yamcs`, `mvn yamcs:run -Pframes`, copied to a temporary
//! directory with ports of its own) with its `UdpTcFrameLink` (COP-1 on virtual channel 0, the
//! CLCW from the TM frames' OCF) and `UdpTmFrameLink`, SDLS AES-256-GCM on both under a fresh
//! random key (a file of mode 0600 that Yamcs and `fsw-sim --sdls-key-file` both read), and
//! `fsw-sim --ground udp:... --space-link frames --realtime --timeline off`.
//!
//! Asserted: COP-1 initialised and active in Yamcs (its status by the HTTP API), every frame it
//! sent acknowledged by the robot's CLCW; set_mode, set_station_point and a command refused in
//! the wrong mode, each with its verifier stages in Yamcs's command history; every
//! housekeeping value Yamcs archived equal to the ground station's at the same generation time
//! (counted, none missing once Yamcs had the link); no TM frame invalid for Yamcs; and a TC
//! frame sealed under another key, sent to the robot's TC port mid-run, refused and counted on
//! board: `sl_bad_auth` as Yamcs archived it goes from 0 to 1, while the run's verdict is
//! PASSED.
//!
//! Without `mvn` and `java` the test says it skipped and why, and passes; with
//! `FREEFLYER_REQUIRE_YAMCS=1` (CI) it fails instead. Maven and the Yamcs it forks are ended by
//! their process group, the robot by its pid; loopback only.

use std::collections::BTreeMap;
use std::io::{Read, Write};
use std::net::UdpSocket;
use std::os::unix::fs::OpenOptionsExt;
use std::os::unix::process::CommandExt;
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use fsw::protocol::frames::onboard::uplink_sa;
use fsw::protocol::frames::sdls::SecurityAssociation;
use fsw::protocol::frames::tc;
use fsw::pus::{HK_STRUCTURES, Report, decode_tm};
use serde_json::Value;

#[path = "common/yamcs.rs"]
mod harness;
use harness::*;

const INSTANCE: &str = "freeflyer-frames";
/// Yamcs's FOP-1: the TC frame link's virtual channel 0.
const COP1: &str = "tc_frames.vc0";
/// Run length (s).
const DURATION: f64 = 60.0;

/// Station keeping as the shipped scenario flies it, its criteria timed for commands that come
/// from Yamcs once it keeps up with the downlink (seconds into the run, up to half a minute on
/// a busy machine) instead of the timeline's at 0.2–0.5 s, and one
/// refusal allowed: the test's own, in the wrong mode.
const SCENARIO: &str = r#"
name = "station-keep-from-yamcs"
description = "Station keeping commanded from Yamcs over the secured space link."
duration = 60.0

[ground_link]
space_link = "frames"

[plant.initial]
base = { x = 0.1, y = -0.2, theta = 0.3 }
joint_angles = [-0.2, -1.2, 0.2, 1.2]

[[criteria]]
kind = "mode_reached"
mode = "station_keep"
by = 40.0

[[criteria]]
kind = "mode_held"
mode = "station_keep"
from = 40.0

[[criteria]]
kind = "base_position_error"
from = 45.0
max = "3 mm"

[[criteria]]
kind = "base_attitude_error"
from = 45.0
max = "0.5 deg"

[[criteria]]
kind = "tip_error_rms"
from = 45.0
max = "2 mm"

[[criteria]]
kind = "estimate_error"
from = 5.0
max = "3 mm"

[[criteria]]
kind = "event_absent"
event = "thruster_anomaly"

[[criteria]]
kind = "commands_rejected"
max = 1
"#;

/// Yamcs's COP-1 status of the TC link.
fn cop1_status(port: u16) -> Value {
    http(
        port,
        "GET",
        &format!("/api/cop1/{INSTANCE}/{COP1}/status"),
        None,
    )
    .map_or(Value::Null, |(_, v)| v)
}

/// Generation time (ms since 1970) of the newest `tick` Yamcs has processed.
fn tick_ms(port: u16) -> Option<i64> {
    let (_, v) = http(
        port,
        "GET",
        &format!("/api/processors/{INSTANCE}/realtime/parameters/freeflyer/tick"),
        None,
    )?;
    v["generationTime"].as_str().map(parse_ms)
}

/// A fresh AES-256 key, the 32 octets, in a file of mode 0600.
fn write_key(path: &Path) {
    let mut key = [0u8; 32];
    std::fs::File::open("/dev/urandom")
        .and_then(|mut f| f.read_exact(&mut key))
        .expect("random key");
    std::fs::OpenOptions::new()
        .create_new(true)
        .write(true)
        .mode(0o600)
        .open(path)
        .and_then(|mut f| f.write_all(&key))
        .expect("key file");
}

/// Every housekeeping value the ground station received, by (point, generation time in ms).
fn ground_values(tm_bin: &Path) -> BTreeMap<(String, i64), f64> {
    let bytes = std::fs::read(tm_bin).unwrap();
    let origin = freeflyer::sim::time_origin(freeflyer::sim::DEFAULT_EPOCH_NS);
    let mut ours = BTreeMap::new();
    let mut at = 0;
    while at + 6 <= bytes.len() {
        let n = usize::from(u16::from_be_bytes([bytes[at + 4], bytes[at + 5]])) + 7;
        let tm = decode_tm(&bytes[at..at + n], origin).unwrap();
        at += n;
        if let Report::Housekeeping { sid, values } = tm.report {
            let ms = EPOCH_MS + (tm.time.as_secs_f64() * 1000.0).round() as i64;
            for (p, v) in HK_STRUCTURES[usize::from(sid)].points.iter().zip(values) {
                ours.insert((p.spec().name.to_string(), ms), v);
            }
        }
    }
    ours
}

#[test]
fn yamcs_flies_the_robot_over_the_secured_space_link() {
    if !runs("mvn", "-v") || !runs("java", "-version") {
        return skip("mvn or java is not on the PATH");
    }
    let started = Instant::now();
    let dir = std::env::temp_dir().join(format!("freeflyer-yamcs-frames-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let (http_port, tm, tc_port) = (free_tcp(), free_udp(), free_udp());
    instance_with(&dir, http_port, tm, tc_port, |t| {
        t.replace("port: 10017", &format!("port: {tm}"))
            .replace("port: 10018", &format!("port: {tc_port}"))
    });
    let key = dir.join("sdls.key");
    write_key(&key);
    let scenario = dir.join("station-keep-from-yamcs.toml");
    std::fs::write(&scenario, SCENARIO).unwrap();

    // Yamcs first: its TM frame link listens, its TC frame link sends to the robot's port.
    let mut yamcs = start_yamcs_with(
        &dir,
        &[
            "-Pframes".into(),
            format!("-DsdlsKeyFile={}", key.display()),
        ],
    );
    wait_running_in(http_port, INSTANCE, &dir);
    let yamcs_up = started.elapsed().as_secs_f64();

    let mut robot = Command::new(env!("CARGO_BIN_EXE_fsw-sim"));
    robot
        .arg("--scenario")
        .arg(&scenario)
        .args(["--realtime", "--timeline", "off", "--space-link", "frames"])
        .arg("--ground")
        .arg(format!("udp:127.0.0.1:{tm},127.0.0.1:{tc_port}"))
        .arg("--sdls-key-file")
        .arg(&key)
        .args(["-d", &DURATION.to_string(), "--no-log"])
        .arg("--packets")
        .arg(dir.join("packets"))
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .stdin(Stdio::null())
        .process_group(0);
    let mut robot = Group(robot.spawn().unwrap(), false);
    let flying = Instant::now();

    // Yamcs keeping up with the downlink first: a cold JVM on a busy machine reads the frames
    // seconds late at the start, and so the CLCW that acknowledges COP-1's frames. The wall
    // time less the newest on-board time Yamcs has read (plus the robot's constant start-up)
    // stops changing once it keeps up: three seconds in a row within 0.2 s.
    let until = Instant::now() + Duration::from_secs(90);
    let mut lags: Vec<f64> = Vec::new();
    loop {
        std::thread::sleep(Duration::from_secs(1));
        if let Some(ms) = tick_ms(http_port) {
            lags.push(flying.elapsed().as_secs_f64() - (ms - EPOCH_MS) as f64 / 1e3);
        }
        let steady = lags.len() >= 4
            && lags[lags.len() - 4..]
                .windows(2)
                .all(|w| (w[1] - w[0]).abs() < 0.2);
        if steady {
            break;
        }
        assert!(
            Instant::now() < until,
            "Yamcs does not keep up with the downlink: {lags:.1?}\n{}",
            log_tail(&dir, 40)
        );
    }
    let caught_up = flying.elapsed().as_secs_f64();

    // COP-1: once a CLCW has come down, initialised with the CLCW check (V(S) := N(R)).
    let until = Instant::now() + Duration::from_secs(20);
    while cop1_status(http_port)["clcw"]["receptionTime"].is_null() {
        assert!(
            Instant::now() < until,
            "no CLCW reached Yamcs: {}\n{}",
            cop1_status(http_port),
            log_tail(&dir, 40)
        );
        std::thread::sleep(Duration::from_millis(200));
    }
    let (status, v) = http(
        http_port,
        "POST",
        &format!("/api/cop1/{INSTANCE}/{COP1}:initialize"),
        Some(r#"{"type": "WITH_CLCW_CHECK", "clcwCheckInitializeTimeout": 5000}"#),
    )
    .expect("Yamcs answers");
    assert_eq!(status, 200, "COP-1 initialise: {v}");
    let until = Instant::now() + Duration::from_secs(10);
    while cop1_status(http_port)["state"] != "ACTIVE" {
        assert!(
            Instant::now() < until,
            "COP-1 not active: {}",
            cop1_status(http_port)
        );
        std::thread::sleep(Duration::from_millis(100));
    }
    let active = cop1_status(http_port);
    println!(
        "yamcs frames: Yamcs up in {yamcs_up:.1} s, keeping up with the downlink at {caught_up:.1} s of flight (wall less on-board time {lags:.2?} s); COP-1 {} after {:.1} s: {}",
        active["state"],
        flying.elapsed().as_secs_f64(),
        active
    );

    let mut commands = Vec::new();
    for (name, args, want) in [
        ("set_mode", r#"{"mode": "idle"}"#, "OK"),
        (
            "set_station_point",
            r#"{"x": 0.1, "y": -0.2, "theta": 0.3}"#,
            "OK",
        ),
        ("set_squeeze", r#"{"force": 1.0}"#, "not_in_mode"),
        ("set_mode", r#"{"mode": "station_keep"}"#, "OK"),
    ] {
        let s = command_in(http_port, INSTANCE, name, args, want);
        commands.push(format!("{name} {args}: {s:?}"));
    }
    println!(
        "yamcs frames: 4 commands verified by {:.1} s of flight",
        flying.elapsed().as_secs_f64()
    );

    // Mid-run, a TC frame carrying set_mode safe sealed under another key, to the robot's TC
    // port: refused on board, counted in the space_link housekeeping.
    std::thread::sleep(Duration::from_secs(3));
    let mut forger = SecurityAssociation::new(&uplink_sa(&[0x5A; 32]), 1, None);
    let packet = fsw::pus::encode_tc(
        9000,
        &fsw::cmd::Command::SetMode {
            mode: fsw::modes::Mode::Safe,
        },
    );
    let mut frame = [0u8; tc::FRAME_MAX];
    let n = tc::write_secured(tc::FrameType::Ad, 4, &packet, &mut forger, &mut frame).unwrap();
    UdpSocket::bind("127.0.0.1:0")
        .unwrap()
        .send_to(&frame[..n], ("127.0.0.1", tc_port))
        .unwrap();
    let forged_at = flying.elapsed().as_secs_f64();

    let status = robot.0.wait().unwrap();
    robot.1 = true;
    let mut out = String::new();
    let _ = robot.0.stdout.take().unwrap().read_to_string(&mut out);
    let mut err = String::new();
    let _ = robot.0.stderr.take().unwrap().read_to_string(&mut err);
    assert_eq!(status.code(), Some(0), "{out}\n{err}");
    assert!(out.contains("PASSED"), "{out}");
    let onboard = out
        .lines()
        .find(|l| l.contains("on board (housekeeping)"))
        .unwrap_or_else(|| panic!("{out}"));
    assert!(
        onboard.contains(" 1 unauthenticated") && onboard.contains(" 0 replayed"),
        "{onboard}"
    );
    // The downlink's last reports have reached Yamcs.
    std::thread::sleep(Duration::from_secs(3));

    // COP-1: still active, every frame Yamcs sent acknowledged by the CLCW.
    let end = cop1_status(http_port);
    assert_eq!(end["state"], "ACTIVE", "{end}");
    assert_eq!(end["cop1Active"], true, "{end}");
    assert_eq!(end["vS"], end["nnR"], "frames unacknowledged: {end}");
    assert!(end["vS"].as_u64().unwrap_or(0) >= 4, "{end}");
    // Yamcs took every TM frame.
    let (_, links) = http(http_port, "GET", &format!("/api/links/{INSTANCE}"), None).unwrap();
    let tm_link = links["links"]
        .as_array()
        .and_then(|ls| ls.iter().find(|l| l["name"] == "tm_frames"))
        .cloned()
        .unwrap_or(Value::Null);
    let valid: u64 = tm_link["extra"]["Valid frames"]
        .as_str()
        .and_then(|t| t.parse().ok())
        .unwrap_or(0);
    assert_eq!(tm_link["extra"]["Invalid frames"], "0", "{tm_link}");
    assert!(valid > 100, "{tm_link}");

    // Housekeeping as Yamcs archived it against the ground station's.
    let ours = ground_values(&dir.join("packets/tm.bin"));
    let names = [
        "tick",
        "mode",
        "est_x",
        "battery",
        "sl_tc_frames",
        "sl_tc_accepted",
        "sl_bad_auth",
    ];
    let (samples, first) = archived_equal_to_ours(http_port, INSTANCE, &names, &ours);
    let compared: usize = samples.values().map(Vec::len).sum();
    assert!(compared > 200, "{compared} compared");
    let bad_auth = samples.get("sl_bad_auth").cloned().unwrap_or_default();
    // sl_bad_auth: 0 until the forged frame, then 1, never more.
    assert_eq!(bad_auth.first(), Some(&0.0), "{bad_auth:?}");
    assert_eq!(bad_auth.last(), Some(&1.0), "{bad_auth:?}");
    assert!(bad_auth.windows(2).all(|w| w[0] <= w[1]), "{bad_auth:?}");
    yamcs.end();
    for c in &commands {
        println!("yamcs frames: {c}");
    }
    println!("yamcs frames: COP-1 at the end: {end}");
    println!("yamcs frames: TM frames valid in Yamcs {valid}, invalid 0");
    println!(
        "yamcs frames: forged frame (another key) sent at {forged_at:.1} s: sl_bad_auth archived {} samples at 0, {} at 1; robot: {}",
        bad_auth.iter().filter(|v| **v == 0.0).count(),
        bad_auth.iter().filter(|v| **v == 1.0).count(),
        onboard.trim()
    );
    println!(
        "yamcs frames: {compared} archived values equal to the ground's ({} points), none missing after {:.1} s; verdict PASSED; wall {:.1} s",
        names.len(),
        (first - EPOCH_MS) as f64 / 1e3,
        started.elapsed().as_secs_f64()
    );
    let _ = std::fs::remove_dir_all(&dir);
}
