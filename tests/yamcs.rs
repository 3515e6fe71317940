//! The robot flown from the real Yamcs: the shipped instance (`ground/yamcs`, copied to a
//! temporary directory with ports of its own and its data there) started with Maven, station
//! keeping flown with `fsw-sim --ground udp --realtime --timeline off`, commanded only through
//! Yamcs's HTTP API. Asserted: each command's Acceptance, Start and Completion in Yamcs's command
//! history (OK, or NOK with the dictionary's reason), every housekeeping value Yamcs archived
//! equal to the one the ground received at the same generation time (all points of all
//! structures, counted), every event in Yamcs's event log with its severity, every packet taken
//! by its link.
//!
//! Without `mvn` and `java` the test says it skipped and why, and passes; with
//! `FREEFLYER_REQUIRE_YAMCS=1` (CI, once it installed them) it fails instead. Every process it
//! starts is ended by its id (Maven and the Yamcs it forks, by their process group); loopback
//! only. `FREEFLYER_MAVEN_REPO` names another local Maven repository.

use std::collections::BTreeMap;
use std::io::Read;
use std::os::unix::process::CommandExt;
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use fsw::pus::{HK_STRUCTURES, Report, decode_tm};
use serde_json::Value;

#[path = "common/yamcs.rs"]
mod harness;
use harness::*;

/// Copies the shipped instance into `dir` with its ports replaced.
fn instance(dir: &Path, http: u16, tm: u16, tc: u16) {
    instance_with(dir, http, tm, tc, |t| t)
}

/// The shipped instance with its radio links on TCP, as the README tells a user to set them
/// for `fsw-sim --ground tcp`: Yamcs's TCP links are clients of the robot's two servers.
fn instance_over_tcp(dir: &Path, http: u16, tm: u16, tc: u16) {
    instance_with(dir, http, tm, tc, |t| {
        t.replace(
            "class: org.yamcs.tctm.UdpTmDataLink\n    stream: tm_realtime\n",
            "class: org.yamcs.tctm.TcpTmDataLink\n    stream: tm_realtime\n    host: 127.0.0.1\n",
        )
        .replace("    maxLength: 2048\n", "")
        .replace(
            "class: org.yamcs.tctm.UdpTcDataLink",
            "class: org.yamcs.tctm.TcpTcDataLink",
        )
    })
}

/// Yamcs serves every shipped display and stack, and knows every parameter and command they
/// name.
fn check_operator_files(port: u16) -> usize {
    let mut refs = 0;
    for bucket in OPERATOR_BUCKETS {
        let (status, v) = http(
            port,
            "GET",
            &format!("/api/storage/buckets/{bucket}/objects"),
            None,
        )
        .unwrap_or((0, Value::Null));
        assert_eq!(status, 200, "bucket {bucket}: {v}");
        let listed: Vec<&str> = v["objects"]
            .as_array()
            .map(|a| a.iter().filter_map(|o| o["name"].as_str()).collect())
            .unwrap_or_default();
        for name in shipped_in(bucket) {
            assert!(
                listed.contains(&name.as_str()),
                "{bucket}/{name} not served: {v}"
            );
            let path = Path::new(env!("CARGO_MANIFEST_DIR"))
                .join("ground/yamcs/src/main/yamcs")
                .join(bucket)
                .join(&name);
            let file: Value =
                serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
            let mut names: Vec<(&str, String)> = Vec::new();
            for p in file["parameters"].as_array().into_iter().flatten() {
                names.push(("parameters", p.as_str().unwrap_or_default().to_string()));
            }
            for step in file["steps"].as_array().into_iter().flatten() {
                if let Some(c) = step["name"].as_str() {
                    names.push(("commands", c.to_string()));
                }
                for p in step["parameters"].as_array().into_iter().flatten() {
                    names.push((
                        "parameters",
                        p["parameter"].as_str().unwrap_or_default().to_string(),
                    ));
                }
            }
            assert!(!names.is_empty(), "{bucket}/{name} names nothing");
            for (kind, qualified) in names {
                let (status, v) = http(
                    port,
                    "GET",
                    &format!("/api/mdb/freeflyer/{kind}{qualified}"),
                    None,
                )
                .unwrap_or((0, Value::Null));
                assert_eq!(
                    status, 200,
                    "{bucket}/{name}: {qualified} unknown to Yamcs: {v}"
                );
                refs += 1;
            }
        }
    }
    refs
}

/// Generation time (ms since 1970) of parameter `name`'s current value in Yamcs.
fn current_ms(port: u16, name: &str) -> Option<i64> {
    let (_, v) = http(
        port,
        "GET",
        &format!("/api/processors/freeflyer/realtime/parameters/freeflyer/{name}"),
        None,
    )?;
    v["generationTime"].as_str().map(parse_ms)
}

/// One Yamcs at a time: the tests fly in real time and each starts a JVM.
static ONE_YAMCS: std::sync::Mutex<()> = std::sync::Mutex::new(());

#[test]
fn yamcs_flies_the_robot() {
    let _one = ONE_YAMCS
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner);
    let started = Instant::now();
    if !runs("mvn", "-v") || !runs("java", "-version") {
        return skip("mvn or java is not on the PATH");
    }
    let dir = std::env::temp_dir().join(format!("freeflyer-yamcs-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let (http_port, tm, tc) = (free_tcp(), free_udp(), free_udp());
    instance(&dir, http_port, tm, tc);
    let mut yamcs = start_yamcs(&dir);
    wait_running(http_port, &dir);
    let up = started.elapsed().as_secs_f64();
    let operator_refs = check_operator_files(http_port);

    // Long enough that the commands after a slow restart (under load Yamcs takes 40 s to start)
    // still find the robot flying; the run is stopped once they are done.
    let duration = 100.0;
    let mut robot = Command::new(env!("CARGO_BIN_EXE_fsw-sim"));
    robot
        .args([
            "--scenario",
            "station-keep",
            "--realtime",
            "--timeline",
            "off",
        ])
        .arg("--ground")
        .arg(format!("udp:127.0.0.1:{tm},127.0.0.1:{tc}"))
        .arg("-d")
        .arg(duration.to_string())
        .arg("--packets")
        .arg(dir.join("packets"))
        .arg("-o")
        .arg(dir.join("run.mcap"))
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .stdin(Stdio::null())
        .process_group(0);
    let mut robot = Group(robot.spawn().unwrap(), false);
    std::thread::sleep(Duration::from_secs(2));

    // (command, arguments, expected stages: OK, or the dictionary's reason)
    let plan: &[(&str, &str, &str)] = &[
        // Time reports (PUS 9,2) every 2³ slow cycles, asked for with a TC(9,1).
        ("time_report_rate", r#"{"exponent": 3}"#, "OK"),
        ("set_mode", r#"{"mode": "idle"}"#, "OK"),
        ("set_squeeze", r#"{"force": 1.0}"#, "not_in_mode"),
        (
            "set_station_point",
            r#"{"x": 0.1, "y": -0.2, "theta": 0.5}"#,
            "OK",
        ),
        ("set_mode", r#"{"mode": "station_keep"}"#, "OK"),
        ("set_param", r#"{"param": "TipKp", "value": 90.0}"#, "OK"),
        (
            "set_param",
            r#"{"param": "TipKp", "value": 9000.0}"#,
            "bad_argument",
        ),
        ("noop", "{}", "OK"),
    ];
    for (name, args, want) in plan {
        command(http_port, name, args, want);
    }

    // PUS 11 from Yamcs: a noop time-tagged 3 s ahead of the latest on-board time Yamcs knows.
    // Its post-processor wraps it in a TC(11,4) (sub-schedule 1, N = 1, the release time as CUC
    // of its instant: TAI since 1970, the on-board time); its verification comes when released.
    let tag_ms = current_ms(http_port, "tick").expect("a tick before the time tag") + 3000;
    let (tagged, tagged_stages, tagged_seq, insert_seq) = time_tagged(http_port, "noop", tag_ms);
    for st in ["Acceptance", "Start", "Completion"] {
        assert_eq!(
            tagged_stages.get(st).map(String::as_str),
            Some("OK"),
            "time-tagged noop {tagged}: {tagged_stages:?}"
        );
    }
    println!(
        "yamcs: noop time-tagged for {} (PUS 11,4 seq {insert_seq}, its noop seq {tagged_seq}): {tagged_stages:?}",
        utc_of_ms(tag_ms)
    );

    // Yamcs restarted mid-run. Its sequence count starts again at 0: the flight software
    // takes a count of 0 as a new session of Yamcs's source and forgets its earlier counts
    // (the repeat check is keyed on source and count), so the commands after it execute
    // with nothing moved by hand.
    let stop_ms = current_ms(http_port, "tick").expect("a tick before the restart");
    yamcs.end();
    // Yamcs's clock is this machine's: what the restarted one receives is stamped later.
    let cut = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .unwrap()
        .as_secs_f64();
    let mut yamcs = start_yamcs(&dir);
    wait_running(http_port, &dir);
    let back = Instant::now() + Duration::from_secs(60);
    let resume_ms = loop {
        match current_ms(http_port, "tick") {
            Some(t) if t > stop_ms => break t,
            _ if Instant::now() > back => panic!(
                "no housekeeping reached the restarted Yamcs within 60 s of its start; its log \
                 ends:\n{}",
                log_tail(&dir, 40)
            ),
            _ => std::thread::sleep(Duration::from_millis(200)),
        }
    };
    // A JVM just started compiles its hot paths for seconds (on 2 cores, beside the real-time
    // robot): commanding waits until the restarted Yamcs has kept up with 3 s of housekeeping,
    // so that its reports are not read by a Yamcs still catching its breath.
    let settled = Instant::now() + Duration::from_secs(30);
    while current_ms(http_port, "tick").is_none_or(|t| t < resume_ms + 3000) {
        assert!(
            Instant::now() < settled,
            "the restarted Yamcs did not keep up: on-board time {:?} ms 30 s after {resume_ms} \
             ms ({}); its log ends:\n{}",
            current_ms(http_port, "tick"),
            udp_drops_note(),
            log_tail(&dir, 40)
        );
        std::thread::sleep(Duration::from_millis(200));
    }
    println!(
        "yamcs: restarted; on-board time {:.1} s to {:.1} s without it",
        (stop_ms - EPOCH_MS) as f64 / 1e3,
        (resume_ms - EPOCH_MS) as f64 / 1e3
    );
    let after: &[(&str, &str, &str)] = &[
        ("set_mode", r#"{"mode": "idle"}"#, "OK"),
        (
            "set_station_point",
            r#"{"x": 0.0, "y": 0.0, "theta": 0.0}"#,
            "OK",
        ),
        ("set_mode", r#"{"mode": "station_keep"}"#, "OK"),
    ];
    for (name, args, want) in after {
        command(http_port, name, args, want);
    }
    // A resend: the same sequence count again is refused as a repeat, not executed twice.
    let again = http(
        http_port,
        "POST",
        "/api/links/freeflyer/tc_radio/actions/change-seq-count",
        Some(r#"{"apid": 101, "seq-count": 2}"#),
    )
    .unwrap();
    assert_eq!(again.0, 200, "{again:?}");
    command(
        http_port,
        "set_mode",
        r#"{"mode": "station_keep"}"#,
        "duplicate",
    );

    // The commands are done: the run is stopped as an operator stops one, by SIGINT, rather
    // than flown to the end of the margin its duration leaves for a slow restart. It ends
    // cleanly, judged on the part that ran, with 128 + 2.
    kill_group("-INT", robot.0.id());
    let status = robot.0.wait().unwrap();
    let mut out = String::new();
    let _ = robot.0.stdout.take().unwrap().read_to_string(&mut out);
    assert_eq!(status.code(), Some(130), "{out}");
    assert!(out.contains("telecommands from it (0 dropped)"), "{out}");
    // Yamcs's commands are the ground segment's: their reports are not taken for those of
    // commands nobody sent.
    assert!(!out.contains("INTEGRITY"), "{out}");
    std::thread::sleep(Duration::from_secs(3));

    // What the ground received, as the ground station reads it: on-board time back to the
    // flight clock with the run's origin (the scenario's default epoch).
    let origin = freeflyer::sim::time_origin(freeflyer::sim::DEFAULT_EPOCH_NS);
    let tm_bytes = std::fs::read(dir.join("packets/tm.bin")).unwrap();
    let mut ours: BTreeMap<(String, i64), f64> = BTreeMap::new();
    let mut events = Vec::new();
    // Verification reports by (sequence count, stage): success, on-board time (ms since 1970).
    let mut verified: BTreeMap<(u16, fsw::pus::Stage), (bool, i64)> = BTreeMap::new();
    let mut time_reports = 0;
    let mut time_secs: BTreeMap<i64, u64> = BTreeMap::new();
    let mut at = 0;
    let mut packets = 0;
    let mut values_received = 0;
    while at + 6 <= tm_bytes.len() {
        let n = usize::from(u16::from_be_bytes([tm_bytes[at + 4], tm_bytes[at + 5]])) + 7;
        let tm = decode_tm(&tm_bytes[at..at + n], origin).unwrap();
        at += n;
        packets += 1;
        let ms = EPOCH_MS + (tm.time.as_secs_f64() * 1000.0).round() as i64;
        match tm.report {
            Report::Housekeeping { sid, values } => {
                let s = &HK_STRUCTURES[usize::from(sid)];
                for (p, v) in s.points.iter().zip(values) {
                    ours.insert((p.spec().name.to_string(), ms), v);
                    values_received += 1;
                }
            }
            Report::Event(e) => events.push((ms, e)),
            Report::Verification {
                request,
                stage,
                result,
            } => {
                verified.insert((request.seq(), stage), (result.is_ok(), ms));
            }
            Report::Time { obt, .. } => {
                // The on-board time it carries is its packet's, on the mission epoch.
                assert_eq!(obt, tm.obt);
                time_reports += 1;
                time_secs.insert(ms, obt.as_nanos() / 1_000_000_000);
            }
            _ => {}
        }
    }
    // The time-tagged noop ran on board at its time: released by the first slow cycle at or
    // after the tag (10 Hz), its completion stamped there; the insert itself completed at once.
    use fsw::pus::Stage;
    let done = verified.get(&(tagged_seq, Stage::Completed));
    let (ok, at_ms) = *done.expect("the time-tagged noop's completion came down");
    assert!(ok, "time-tagged noop failed on board");
    assert!(
        (tag_ms..=tag_ms + 100).contains(&at_ms),
        "time-tagged noop completed at {} for {}",
        utc_of_ms(at_ms),
        utc_of_ms(tag_ms)
    );
    let inserted = verified.get(&(insert_seq, Stage::Completed));
    assert!(
        inserted.is_some_and(|(ok, t)| *ok && *t < tag_ms),
        "the TC(11,4) {inserted:?}"
    );
    assert!(time_reports > 0, "no time report came down");
    // Yamcs decoded the time reports with the MDB: each one's on-board seconds, at its
    // generation time, as the ground read them.
    let v = archive(
        http_port,
        "/api/archive/freeflyer/parameters/freeflyer/time_report_seconds?start=2026-01-01T00:00:00Z&stop=2026-01-02T00:00:00Z&limit=1000&order=asc&source=replay",
    );
    let mut time_compared = 0;
    for s in v["parameter"].as_array().into_iter().flatten() {
        let ms = parse_ms(s["generationTime"].as_str().unwrap());
        let got = s["engValue"]["uint32Value"].as_u64();
        assert_eq!(got, time_secs.get(&ms).copied(), "time report at {ms}: {s}");
        time_compared += 1;
    }
    assert!(time_compared > 0, "Yamcs archived no time report: {v}");

    // Yamcs's archive, point by point: replayed from the packets Yamcs archived and decoded
    // by its MDB (`source=replay`, not the merge of its parameter archive and caches).
    let mut compared = 0;
    let mut archived = 0;
    let mut seen = std::collections::BTreeSet::new();
    for p in fsw::tlm::POINTS {
        let mut next: Option<String> = None;
        loop {
            let mut path = format!(
                "/api/archive/freeflyer/parameters/freeflyer/{}?start=2026-01-01T00:00:00Z&stop=2026-01-02T00:00:00Z&limit=1000&order=asc&source=replay",
                p.name
            );
            if let Some(t) = &next {
                path.push_str(&format!("&next={t}"));
            }
            let v = archive(http_port, &path);
            for s in v["parameter"].as_array().into_iter().flatten() {
                archived += 1;
                let generated = s["generationTime"].as_str().unwrap();
                let ms = parse_ms(generated);
                let Some(want) = ours.get(&(p.name.to_string(), ms)) else {
                    panic!(
                        "{} at {generated}: archived by Yamcs, not received by the ground",
                        p.name
                    );
                };
                let got = eng_value(s, p.name);
                assert_eq!(got, *want as f32 as f64, "{} at {generated}", p.name);
                seen.insert((p.name.to_string(), ms));
                compared += 1;
            }
            next = v["continuationToken"].as_str().map(str::to_string);
            if next.is_none() {
                break;
            }
        }
    }
    // Yamcs was up before the robot: it archived every value the ground received, but for
    // those that came while it restarted.
    assert_eq!(compared, archived);
    let lost: Vec<String> = ours
        .keys()
        .filter(|k| {
            let while_restarting = k.1 > stop_ms && k.1 <= resume_ms;
            !seen.contains(*k) && !while_restarting
        })
        .map(|(name, ms)| format!("{name} at {} s", (*ms - EPOCH_MS) as f64 / 1e3))
        .collect();
    assert!(
        lost.is_empty(),
        "{} values received by the ground outside Yamcs's restart are not in its archive \
         (first: {:?}); Yamcs's log ends:\n{}",
        lost.len(),
        &lost[..lost.len().min(8)],
        log_tail(&dir, 40)
    );

    // Events, with their severity.
    let v = archive(
        http_port,
        "/api/archive/freeflyer/events?start=2026-01-01T00:00:00Z&stop=2026-01-02T00:00:00Z&limit=1000&source=",
    );
    let theirs: Vec<(i64, String, String)> = v["events"]
        .as_array()
        .into_iter()
        .flatten()
        .filter(|e| {
            e["generationTime"]
                .as_str()
                .is_some_and(|g| g.starts_with("2026-01-01"))
        })
        .map(|e| {
            (
                parse_ms(e["generationTime"].as_str().unwrap()),
                e["type"].as_str().unwrap_or("").to_string(),
                e["severity"].as_str().unwrap_or("").to_string(),
            )
        })
        .collect();
    let mut matched = 0;
    let events: Vec<_> = events
        .into_iter()
        .filter(|(ms, _)| *ms <= stop_ms || *ms > resume_ms)
        .collect();
    for (ms, e) in &events {
        let severity = match freeflyer::dictionary::event_subtype(e.severity()) {
            1 => "INFO",
            2 => "WATCH",
            3 => "DISTRESS",
            _ => "CRITICAL",
        };
        if theirs
            .iter()
            .any(|(t, ty, sv)| t == ms && ty == e.id().name() && sv == severity)
        {
            matched += 1;
        }
    }
    assert!(
        matched == events.len() && matched > 0,
        "{matched} of {} events in Yamcs's log",
        events.len()
    );

    // No packet was invalid: since its restart (its counts start again there) Yamcs's link
    // took in every packet the radio sent after the link was up, and its PUS preprocessor
    // passed every one on; the archive holds them all.
    let (received, passed) = tm_counts(http_port, "tm_radio");
    let since_restart = received_after(http_port, cut, stop_ms - 10_000);
    let first = since_restart
        .first()
        .expect("packets archived after the restart");
    let sent = sent_from(&tm_bytes, origin, first.1, first.2);
    assert_eq!(
        (received, passed, since_restart.len() as u64),
        (sent, sent, sent),
        "radio packets after Yamcs's restart, taken by its link, passed by its preprocessor, \
         archived ({})",
        udp_drops_note()
    );
    // The check can fail: the last packet again with one bit of its data flipped (its CRC
    // no longer matches) is taken in by the link and refused by the preprocessor.
    let mut bad = split_packets(&tm_bytes).last().unwrap().to_vec();
    let k = bad.len() - 3;
    bad[k] ^= 0x01;
    std::net::UdpSocket::bind("127.0.0.1:0")
        .unwrap()
        .send_to(&bad, ("127.0.0.1", tm))
        .unwrap();
    let counts = wait_counts(http_port, "tm_radio", received + 1);
    assert_eq!(
        counts,
        (received + 1, passed),
        "a corrupted packet taken in, refused"
    );

    yamcs.end();
    println!(
        "yamcs: {} commands verified (one time-tagged, PUS 11, executed {} ms after its tag); {time_reports} time reports ({time_compared} archived by Yamcs, equal); {compared} housekeeping values archived by Yamcs, all equal to the ground's ({values_received} received, {} missed while it restarted); {matched} of {} events in its log outside the restart; {packets} packets sent, {sent} after its restart, {received} taken by its link and {passed} passed by its PUS preprocessor (a corrupted one then refused); the shipped displays and stacks served, their {operator_refs} parameters and commands known to Yamcs; Yamcs up in {up:.0} s, {:.0} s in all",
        plan.len() + after.len() + 2,
        at_ms - tag_ms,
        ours.len() - seen.len(),
        events.len(),
        started.elapsed().as_secs_f64()
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// Sends `name` (no arguments) from Yamcs time-tagged for `tag_ms` (ms since 1970, UTC):
/// its command id, its final stages, its own sequence count and its TC(11,4)'s.
fn time_tagged(port: u16, name: &str, tag_ms: i64) -> (String, BTreeMap<String, String>, u16, u16) {
    let body = format!(
        r#"{{"args": {{}}, "extra": {{"pus11ScheduleAt": {{"type": "STRING", "stringValue": "{}"}}}}}}"#,
        utc_of_ms(tag_ms)
    );
    let (status, v) = http(
        port,
        "POST",
        &format!("/api/processors/freeflyer/realtime/commands/freeflyer/{name}"),
        Some(&body),
    )
    .expect("Yamcs answers");
    assert_eq!(status, 200, "{name} time-tagged: {v}");
    let id = v["id"].as_str().unwrap().to_string();
    let s = stages(port, &id);
    let (_, h) = http(
        port,
        "GET",
        &format!("/api/archive/freeflyer/commands/{id}"),
        None,
    )
    .unwrap_or((0, Value::Null));
    let attr = |n: &str| -> u16 {
        h["attr"]
            .as_array()
            .into_iter()
            .flatten()
            .find(|a| a["name"] == n)
            .and_then(|a| {
                let v = &a["value"];
                v["sint32Value"]
                    .as_i64()
                    .or(v["uint32Value"].as_i64())
                    .or(v["sint64Value"].as_str().and_then(|t| t.parse().ok()))
            })
            .unwrap_or_else(|| panic!("{n} not in the command history: {h}")) as u16
    };
    (id, s, attr("ccsds-seqcount"), attr("pus11-ccsds-seqcount"))
}

/// An RFC 3339 UTC time of the run's day for `ms` since 1970.
fn utc_of_ms(ms: i64) -> String {
    let t = ms - EPOCH_MS;
    assert!((0..86_400_000).contains(&t), "{ms} is not on the run's day");
    format!(
        "2026-01-01T{:02}:{:02}:{:02}.{:03}Z",
        t / 3_600_000,
        t / 60_000 % 60,
        t / 1000 % 60,
        t % 1000
    )
}

/// `fsw-sim --ground tcp` against Yamcs's TCP links (packets back to back, each read by its
/// CCSDS length): the robot serves both; Yamcs connects to them, commands are verified and
/// every housekeeping value it archived is the ground's, none missing after the first.
#[test]
fn yamcs_flies_the_robot_over_tcp() {
    let _one = ONE_YAMCS
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner);
    if !runs("mvn", "-v") || !runs("java", "-version") {
        return skip("mvn or java is not on the PATH");
    }
    let dir = std::env::temp_dir().join(format!("freeflyer-yamcs-tcp-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let (http_port, tm, tc) = (free_tcp(), free_tcp(), free_tcp());
    instance_over_tcp(&dir, http_port, tm, tc);
    // Yamcs first (it may take a minute to come up under load), then the robot: Yamcs's TCP
    // links are its clients and connect again every 10 s until it serves.
    let mut yamcs = start_yamcs(&dir);
    let until = Instant::now() + Duration::from_secs(600);
    while !http(http_port, "GET", "/api/instances/freeflyer", None)
        .is_some_and(|(code, v)| code == 200 && v["state"] == "RUNNING")
    {
        assert!(Instant::now() < until, "Yamcs did not start");
        std::thread::sleep(Duration::from_millis(500));
    }
    let mut robot = Command::new(env!("CARGO_BIN_EXE_fsw-sim"));
    robot
        .args([
            "--scenario",
            "station-keep",
            "--realtime",
            "--timeline",
            "off",
        ])
        .arg("--ground")
        .arg(format!("tcp:127.0.0.1:{tm},127.0.0.1:{tc}"))
        .args(["-d", "60", "--no-log"])
        .arg("--packets")
        .arg(dir.join("packets"))
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .stdin(Stdio::null())
        .process_group(0);
    let mut robot = Group(robot.spawn().unwrap(), false);
    wait_running(http_port, &dir);
    command(http_port, "set_mode", r#"{"mode": "idle"}"#, "OK");
    command(http_port, "set_squeeze", r#"{"force": 1.0}"#, "not_in_mode");
    command(http_port, "set_mode", r#"{"mode": "station_keep"}"#, "OK");

    let status = robot.0.wait().unwrap();
    let mut out = String::new();
    let _ = robot.0.stdout.take().unwrap().read_to_string(&mut out);
    assert!(status.code().is_some(), "{out}");
    assert!(!out.contains("INTEGRITY"), "{out}");
    std::thread::sleep(Duration::from_secs(3));

    let tm_bytes = std::fs::read(dir.join("packets/tm.bin")).unwrap();
    let origin = freeflyer::sim::time_origin(freeflyer::sim::DEFAULT_EPOCH_NS);
    let mut ours: BTreeMap<(String, i64), f64> = BTreeMap::new();
    let mut at = 0;
    while at + 6 <= tm_bytes.len() {
        let n = usize::from(u16::from_be_bytes([tm_bytes[at + 4], tm_bytes[at + 5]])) + 7;
        let tm = decode_tm(&tm_bytes[at..at + n], origin).unwrap();
        at += n;
        if let Report::Housekeeping { sid, values } = tm.report {
            let ms = EPOCH_MS + (tm.time.as_secs_f64() * 1000.0).round() as i64;
            for (p, v) in HK_STRUCTURES[usize::from(sid)].points.iter().zip(values) {
                ours.insert((p.spec().name.to_string(), ms), v);
            }
        }
    }
    // Yamcs connected a moment after the robot started: from then on nothing is missing.
    let names = ["tick", "mode", "est_x", "battery"];
    let (samples, first) = archived_equal_to_ours(http_port, "freeflyer", &names, &ours);
    let compared: usize = samples.values().map(Vec::len).sum();
    assert!(compared > 100, "{compared} compared");
    // No packet was invalid: the link took in every packet the radio handed it (from the
    // moment it connected) and its PUS preprocessor passed them all on.
    let sent = out
        .lines()
        .find_map(|l| {
            l.strip_prefix("radio: ")?
                .split(' ')
                .next()?
                .parse::<u64>()
                .ok()
        })
        .unwrap_or_else(|| panic!("no radio line:\n{out}"));
    let (received, passed) = tm_counts(http_port, "tm_radio");
    assert_eq!(
        (received, passed),
        (sent, sent),
        "packets the radio handed Yamcs, taken by its link, passed by its preprocessor"
    );
    yamcs.end();
    println!(
        "yamcs over TCP: 3 commands verified; {compared} archived values equal to the ground's, \
         none missing after Yamcs connected at {:.1} s; {sent} packets handed to Yamcs, \
         {received} taken by its link, {passed} passed by its PUS preprocessor",
        (first - EPOCH_MS) as f64 / 1e3
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// The space packets of a file written back to back (`--packets DIR`'s tm.bin).
fn split_packets(bytes: &[u8]) -> Vec<&[u8]> {
    let mut out = Vec::new();
    let mut at = 0;
    while at + 6 <= bytes.len() {
        let n = usize::from(u16::from_be_bytes([bytes[at + 4], bytes[at + 5]])) + 7;
        out.push(&bytes[at..(at + n).min(bytes.len())]);
        at += n;
    }
    out
}

/// An int64 of Yamcs's JSON (written as a string), 0 when absent.
fn int64(v: &Value) -> u64 {
    v.as_str()
        .and_then(|s| s.parse().ok())
        .or(v.as_u64())
        .unwrap_or(0)
}

/// What Yamcs's TM link `link` took in and what its PUS preprocessor passed on: the link's
/// `dataInCount` (`/api/links/freeflyer/{link}`: every datagram or framed packet, counted
/// before the preprocessor) and the `tm_realtime` stream's `dataCount`
/// (`/api/archive/freeflyer/streams/tm_realtime`: the packets the link emitted). A packet the
/// preprocessor refuses (shorter than its headers, no secondary header: dropped; a CRC that
/// does not match: invalid, which the link drops by default) is taken in and not passed on.
fn tm_counts(port: u16, link: &str) -> (u64, u64) {
    let (_, l) = http(port, "GET", &format!("/api/links/freeflyer/{link}"), None).unwrap();
    let (_, st) = http(
        port,
        "GET",
        "/api/archive/freeflyer/streams/tm_realtime",
        None,
    )
    .unwrap();
    (int64(&l["dataInCount"]), int64(&st["dataCount"]))
}

/// [`tm_counts`] once the link has taken in `received` packets (at most 10 s).
fn wait_counts(port: u16, link: &str, received: u64) -> (u64, u64) {
    let until = Instant::now() + Duration::from_secs(10);
    loop {
        let c = tm_counts(port, link);
        if c.0 >= received || Instant::now() > until {
            return c;
        }
        std::thread::sleep(Duration::from_millis(200));
    }
}

/// Seconds since 1970 of a time Yamcs writes (RFC 3339, UTC, e.g. its reception times).
fn unix_secs(t: &str) -> f64 {
    let (date, clock) = t.split_once('T').unwrap_or_else(|| panic!("time {t:?}"));
    let num = |x: Option<&str>| -> i64 { x.and_then(|x| x.parse().ok()).unwrap() };
    let mut d = date.split('-');
    let (y, m, day) = (num(d.next()), num(d.next()), num(d.next()));
    // Days from 1970-01-01 of a proleptic Gregorian date (H. Hinnant's days_from_civil).
    let y = if m <= 2 { y - 1 } else { y };
    let era = y.div_euclid(400);
    let yoe = y - era * 400;
    let doy = (153 * (if m > 2 { m - 3 } else { m + 9 }) + 2) / 5 + day - 1;
    let days = era * 146_097 + yoe * 365 + yoe / 4 - yoe / 100 + doy - 719_468;
    let mut c = clock.trim_end_matches('Z').split(':');
    let (h, mi) = (num(c.next()), num(c.next()));
    let s: f64 = c.next().and_then(|x| x.parse().ok()).unwrap();
    (days * 86_400 + h * 3600 + mi * 60) as f64 + s
}

/// The packets Yamcs archived that it received after `cut` (s since 1970), generated from
/// `from_ms` on: (reception time, generation time in ms since 1970, sequence count), first
/// received first.
fn received_after(port: u16, cut: f64, from_ms: i64) -> Vec<(f64, i64, u16)> {
    assert_eq!(
        unix_secs("2026-01-01T00:00:00.5Z"),
        EPOCH_MS as f64 / 1e3 + 0.5
    );
    let mut out = Vec::new();
    let mut next: Option<String> = None;
    loop {
        let mut path = format!(
            "/api/archive/freeflyer/packets?start={}&stop=2026-01-02T00:00:00Z&limit=1000&order=asc",
            utc_of_ms(from_ms.max(EPOCH_MS))
        );
        if let Some(t) = &next {
            path.push_str(&format!("&next={t}"));
        }
        let v = archive(port, &path);
        for p in v["packet"].as_array().into_iter().flatten() {
            let r = unix_secs(p["receptionTime"].as_str().unwrap());
            if r > cut {
                let ms = parse_ms(p["generationTime"].as_str().unwrap());
                // Yamcs keeps the primary header's sequence field: flags, then the count.
                let seq = p["sequenceNumber"].as_u64().unwrap() as u16 & 0x3FFF;
                out.push((r, ms, seq));
            }
        }
        next = v["continuationToken"].as_str().map(str::to_string);
        if next.is_none() {
            break;
        }
    }
    out.sort_by(|a, b| a.0.total_cmp(&b.0));
    out
}

/// How many packets of tm.bin the radio sent from the one generated at `ms` with sequence
/// count `seq` on, that one included.
fn sent_from(tm_bytes: &[u8], origin: fsw::pus::TimeOrigin, ms: i64, seq: u16) -> u64 {
    let packets = split_packets(tm_bytes);
    let at = packets
        .iter()
        .position(|p| {
            let tm = decode_tm(p, origin).unwrap();
            tm.seq == seq && EPOCH_MS + (tm.time.as_secs_f64() * 1000.0).round() as i64 == ms
        })
        .unwrap_or_else(|| panic!("the packet of count {seq} at {ms} is not in tm.bin"));
    (packets.len() - at) as u64
}
