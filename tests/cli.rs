//! The `fsw-sim` command line: listing, exit statuses, the log it writes.

use std::path::PathBuf;
use std::process::Command;

fn fsw_sim() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_fsw-sim"));
    c.current_dir(env!("CARGO_TARGET_TMPDIR"));
    c
}

#[test]
fn list_names_every_shipped_scenario() {
    let out = fsw_sim().arg("--list").output().unwrap();
    assert!(out.status.success());
    let text = String::from_utf8_lossy(&out.stdout);
    for (name, _) in freeflyer::scenario::BUILTIN {
        assert!(text.contains(name), "{name} missing from --list:\n{text}");
    }
}

#[test]
fn bad_input_exits_2_with_file_field_and_reason() {
    let out = fsw_sim().args(["--scenario", "no-such"]).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("station-keep"));

    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR"));
    let bad = dir.join(format!("bad-{}.toml", std::process::id()));
    std::fs::write(
        &bad,
        "name = \"x\"\ndescription = \"d\"\nduration = 2\n\
         [[timeline]]\nat = 1\nset_mode = \"hover\"\n",
    )
    .unwrap();
    let out = fsw_sim()
        .args(["--no-log", "--scenario"])
        .arg(&bad)
        .output()
        .unwrap();
    let _ = std::fs::remove_file(&bad);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("bad-") && err.contains("timeline[0].set_mode") && err.contains("hover"),
        "{err}"
    );

    let out = fsw_sim().args(["--duration", "0"]).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    let out = fsw_sim().arg("--bogus").output().unwrap();
    assert_eq!(out.status.code(), Some(2));
}

#[test]
fn a_failed_criterion_exits_1_and_a_short_run_logs_where_told() {
    // A scenario whose criterion cannot be met: no command ever asks for Slew.
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR"));
    let never = dir.join(format!("never-{}.toml", std::process::id()));
    std::fs::write(
        &never,
        "name = \"never\"\ndescription = \"d\"\nduration = 1.0\n\
         [[criteria]]\nkind = \"mode_reached\"\nmode = \"slew\"\nby = 1.0\n",
    )
    .unwrap();
    let out = fsw_sim()
        .args(["--no-log", "--scenario"])
        .arg(&never)
        .output()
        .unwrap();
    let _ = std::fs::remove_file(&never);
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stdout).contains("FAIL"));

    let log =
        PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(format!("cli-{}.mcap", std::process::id()));
    let out = fsw_sim()
        .args(["--duration", "0.5", "--out"])
        .arg(&log)
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout).to_string();
    let bytes = std::fs::read(&log).unwrap_or_default();
    let _ = std::fs::remove_file(&log);
    assert_eq!(out.status.code(), Some(0), "{text}");
    assert!(
        text.contains("logging to") && text.contains("sim s per wall s"),
        "{text}"
    );
    assert!(
        mcap::Summary::read(&bytes).unwrap().is_some(),
        "log finished"
    );
}

/// A scratch path in the test's directory, unique to this process and `tag`.
fn scratch(tag: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(format!("{tag}-{}", std::process::id()))
}

/// The partial files in `dir` whose name starts with `prefix`.
fn partials(dir: &std::path::Path, prefix: &str) -> Vec<PathBuf> {
    std::fs::read_dir(dir)
        .unwrap()
        .filter_map(Result::ok)
        .map(|e| e.path())
        .filter(|p| {
            let n = p.file_name().unwrap().to_string_lossy().to_string();
            n.starts_with(prefix) && n.ends_with(".partial")
        })
        .collect()
}

/// Starts `capture` logging to `log`, waits until `lines` progress lines are out, sends
/// `signal` with kill(1), and returns the exit status, the rest of stdout and the log's bytes.
#[cfg(unix)]
fn signalled_run(
    signal: &str,
    log: &std::path::Path,
    lines: usize,
) -> (std::process::ExitStatus, Vec<String>, u32) {
    use std::io::{BufRead, BufReader};
    use std::process::Stdio;

    let mut child = fsw_sim()
        .args(["--scenario", "capture", "--out"])
        .arg(log)
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    let mut out = BufReader::new(child.stdout.take().unwrap()).lines();
    // Wait until the run is under way (progress lines), then signal it.
    let mut seen = 0;
    for line in out.by_ref() {
        if line.unwrap().trim_start().starts_with("t =") {
            seen += 1;
            if seen == lines {
                break;
            }
        }
    }
    let sent = Command::new("kill")
        .args([signal, &child.id().to_string()])
        .status()
        .unwrap();
    assert!(sent.success());
    let rest: Vec<String> = out.map_while(Result::ok).collect();
    let pid = child.id();
    (child.wait().unwrap(), rest, pid)
}

#[cfg(unix)]
#[test]
fn sigint_sigterm_and_sighup_finish_the_log_and_exit_128_plus_the_signal() {
    for (signal, code) in [("-INT", 130), ("-TERM", 143), ("-HUP", 129)] {
        let log = scratch(&format!("sig{}", &signal[1..])).with_extension("mcap");
        let (status, rest, _) = signalled_run(signal, &log, 1);
        let bytes = std::fs::read(&log).unwrap_or_default();
        let _ = std::fs::remove_file(&log);
        assert_eq!(status.code(), Some(code), "{signal}: {rest:?}");
        assert!(
            rest.iter().any(|l| l.starts_with("INTERRUPTED")),
            "{signal}: {rest:?}"
        );
        let summary = mcap::Summary::read(&bytes).unwrap();
        assert!(
            summary.is_some(),
            "{signal}: the interrupted log has its summary"
        );
    }
}

/// A run killed outright leaves only its partial file; `fsw-sim recover` makes it a complete,
/// indexed log that the mcap crate's indexed reader reads to the last message the linear reader
/// finds in the partial file.
#[cfg(unix)]
#[test]
fn a_sigkilled_log_is_recovered_complete_and_indexed() {
    let log = scratch("killed").with_extension("mcap");
    let (status, _, pid) = signalled_run("-KILL", &log, 3);
    assert_eq!(status.code(), None, "killed by the signal");
    assert!(!log.exists(), "nothing under the final name");
    let partial = log.with_file_name(format!(
        "{}.{pid}-0.partial",
        log.file_name().unwrap().to_string_lossy()
    ));
    let cut = std::fs::read(&partial).expect("the partial file is left");
    let linear = mcap::MessageStream::new(&cut)
        .unwrap()
        .take_while(Result::is_ok)
        .count();
    assert!(linear > 1000, "{linear} messages before the cut");

    let recovered = scratch("recovered").with_extension("mcap");
    let out = fsw_sim()
        .arg("recover")
        .arg(&partial)
        .arg("-o")
        .arg(&recovered)
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout).to_string();
    assert_eq!(
        out.status.code(),
        Some(0),
        "{text}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        text.contains(&format!("recovered {linear} messages")),
        "{text}"
    );
    let bytes = std::fs::read(&recovered).unwrap();
    let _ = std::fs::remove_file(&partial);
    let _ = std::fs::remove_file(&recovered);
    let summary = mcap::Summary::read(&bytes).unwrap().expect("indexed");
    let mut indexed = 0;
    let mut scenes = 0;
    let sdk = <foxglove::schemas::SceneUpdate as foxglove::Encode>::get_schema().unwrap();
    for chunk in &summary.chunk_indexes {
        for m in summary.stream_chunk(&bytes, chunk).unwrap() {
            let m = m.unwrap();
            indexed += 1;
            // The well-known channels keep Foxglove's schema and decode with it.
            if m.channel.topic == "/scene" {
                let schema = m.channel.schema.as_ref().unwrap();
                assert_eq!((&schema.name, &schema.encoding), (&sdk.name, &sdk.encoding));
                assert!(schema.data == sdk.data);
                <foxglove::schemas::SceneUpdate as prost::Message>::decode(&m.data[..]).unwrap();
                scenes += 1;
            }
        }
    }
    assert_eq!(indexed, linear);
    assert!(scenes > 10, "{scenes} /scene messages recovered");
    assert_eq!(summary.stats.unwrap().message_count, linear as u64);
    let attachments: Vec<&str> = summary
        .attachment_indexes
        .iter()
        .map(|a| a.name.as_str())
        .collect();
    assert_eq!(attachments, ["capture.toml", "robot.toml"]);
    assert!(
        summary
            .metadata_indexes
            .iter()
            .any(|m| m.name == "freeflyer.run")
    );
    // The default output name, beside the input.
    let out = fsw_sim()
        .arg("recover")
        .arg(scratch("no-such"))
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
}

#[test]
fn an_absurd_duration_is_refused_before_anything_is_allocated() {
    let out = fsw_sim()
        .args(["--duration", "1e6", "--no-log"])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains("--duration 1000000") && err.contains("at most 3600 s"),
        "{err}"
    );
    // A negative value is a value, not a flag.
    let out = fsw_sim()
        .args(["--duration", "-1", "--no-log"])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("--duration -1: -1 s is outside"), "{err}");
    let long = scratch("long").with_extension("toml");
    std::fs::write(
        &long,
        "name = \"long\"\ndescription = \"d\"\nduration = 1e12\n",
    )
    .unwrap();
    let out = fsw_sim()
        .args(["--no-log", "--scenario"])
        .arg(&long)
        .output()
        .unwrap();
    let _ = std::fs::remove_file(&long);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("field `duration`"), "{err}");
}

#[test]
fn robot_errors_name_the_robot_file_and_field() {
    let robot = scratch("robot").with_extension("toml");
    for (from, to, field) in [
        (
            "sample_rate = 1000.0",
            "sample_rate = 1e12",
            "sensors.rvdt.sample_rate",
        ),
        (
            "open_delay = 0.008",
            "open_delay = 0.2",
            "thrusters[0].open_delay",
        ),
        (
            "min_on_time = 0.012",
            "min_on_time = 0",
            "thrusters[0].min_on_time",
        ),
        ("thrust = 1.0", "thrust = 1e300", "thrusters[0].thrust"),
        (
            "latency = 0.033",
            "latency = 1e11",
            "sensors.vision.latency",
        ),
    ] {
        std::fs::write(&robot, plant::ROBOT_TOML.replacen(from, to, 1)).unwrap();
        let out = fsw_sim()
            .args(["--no-log", "--robot"])
            .arg(&robot)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{to}: {err}");
        assert!(
            err.contains(&format!("{}: field `{field}`", robot.display())),
            "{to}: {err}"
        );
        assert!(
            !err.contains("station-keep.toml"),
            "{to}: blamed on the scenario: {err}"
        );
    }
    let _ = std::fs::remove_file(&robot);
}

#[test]
fn out_refuses_an_input_of_the_run_and_any_file_not_a_log() {
    let scenario = scratch("own").with_extension("toml");
    let text = "name = \"own\"\ndescription = \"d\"\nduration = 0.2\n";
    std::fs::write(&scenario, text).unwrap();
    let out = fsw_sim()
        .arg("--scenario")
        .arg(&scenario)
        .arg("--out")
        .arg(&scenario)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr).to_string();
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("is the scenario of this run"), "{err}");
    assert_eq!(std::fs::read_to_string(&scenario).unwrap(), text);

    let robot = scratch("own-robot").with_extension("toml");
    std::fs::write(&robot, plant::ROBOT_TOML).unwrap();
    let out = fsw_sim()
        .args(["--duration", "0.2", "--robot"])
        .arg(&robot)
        .arg("--out")
        .arg(&robot)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr).to_string();
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("is the robot file of this run"), "{err}");
    assert_eq!(std::fs::read_to_string(&robot).unwrap(), plant::ROBOT_TOML);

    // A file that is no input but not a log either is not replaced.
    let notes = scratch("notes").with_extension("txt");
    std::fs::write(&notes, "keep me").unwrap();
    let out = fsw_sim()
        .args(["--duration", "0.2", "--out"])
        .arg(&notes)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr).to_string();
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("is not an MCAP log"), "{err}");
    assert_eq!(std::fs::read_to_string(&notes).unwrap(), "keep me");
    for f in [scenario, robot, notes] {
        let _ = std::fs::remove_file(f);
    }
}

#[test]
fn two_runs_with_the_same_out_leave_one_whole_log() {
    let log = scratch("same").with_extension("mcap");
    let run = |seed: &str| {
        fsw_sim()
            .args(["--duration", "2", "--seed", seed, "--out"])
            .arg(&log)
            .stdout(std::process::Stdio::null())
            .spawn()
            .unwrap()
    };
    let (mut a, mut b) = (run("1"), run("2"));
    let (sa, sb) = (a.wait().unwrap(), b.wait().unwrap());
    assert!(sa.success() && sb.success());
    let bytes = std::fs::read(&log).unwrap();
    let _ = std::fs::remove_file(&log);
    let summary = mcap::Summary::read(&bytes)
        .unwrap()
        .expect("a finished log");
    let mut count = 0u64;
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        m.expect("every message readable");
        count += 1;
    }
    assert_eq!(summary.stats.unwrap().message_count, count);
    let meta = summary
        .metadata_indexes
        .iter()
        .find(|m| m.name == "freeflyer.run")
        .unwrap();
    let seed = mcap::read::metadata(&bytes, meta).unwrap().metadata["seed"].clone();
    assert!(seed == "1" || seed == "2", "{seed}");
    let dir = log.parent().unwrap();
    let stem = log.file_name().unwrap().to_string_lossy().to_string();
    assert!(partials(dir, &stem).is_empty(), "no partial file left");
}

/// A log that cannot be written (the file-size limit stands for a full disk) gives exit 3 with
/// the OS's reason, even when a criterion failed too.
#[cfg(target_os = "linux")]
#[test]
fn a_failed_log_write_keeps_the_os_reason_and_its_status_wins() {
    let never = scratch("never-full").with_extension("toml");
    std::fs::write(
        &never,
        "name = \"never\"\ndescription = \"d\"\nduration = 3.0\n\
         [[criteria]]\nkind = \"mode_reached\"\nmode = \"slew\"\nby = 1.0\n",
    )
    .unwrap();
    let log = scratch("full").with_extension("mcap");
    // A file-size limit of 100 blocks (50 to 100 KB) with SIGXFSZ ignored: writes past it fail
    // with EFBIG, as a full disk fails them with ENOSPC.
    let out = Command::new("sh")
        .current_dir(env!("CARGO_TARGET_TMPDIR"))
        .arg("-c")
        .arg("ulimit -f 100 && trap '' XFSZ && exec \"$0\" \"$@\"")
        .arg(env!("CARGO_BIN_EXE_fsw-sim"))
        .arg("--scenario")
        .arg(&never)
        .arg("--out")
        .arg(&log)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr).to_string();
    let stdout = String::from_utf8_lossy(&out.stdout).to_string();
    let dir = log.parent().unwrap();
    let stem = log.file_name().unwrap().to_string_lossy().to_string();
    let left = partials(dir, &stem);
    for p in &left {
        let _ = std::fs::remove_file(p);
    }
    let _ = std::fs::remove_file(&never);
    assert!(stdout.contains("FAIL"), "{stdout}");
    assert_eq!(out.status.code(), Some(3), "{err}");
    assert!(err.contains("File too large"), "{err}");
    assert!(!log.exists(), "a broken log never takes its final name");
    assert_eq!(left.len(), 1, "the part written is left: {err}");
}

#[test]
fn a_run_without_criteria_is_not_judged_and_gas_is_held_pro_rata() {
    let bare = scratch("bare").with_extension("toml");
    std::fs::write(
        &bare,
        "name = \"bare\"\ndescription = \"d\"\nduration = 0.5\n",
    )
    .unwrap();
    let out = fsw_sim()
        .args(["--no-log", "--scenario"])
        .arg(&bare)
        .output()
        .unwrap();
    let _ = std::fs::remove_file(&bare);
    let text = String::from_utf8_lossy(&out.stdout);
    assert_eq!(out.status.code(), Some(0), "{text}");
    assert!(
        text.contains("NOT JUDGED: the scenario has no criteria"),
        "{text}"
    );
    assert!(!text.contains("PASSED"), "{text}");

    // Twice the nominal 30 s: the 50 g gas bound becomes 100 g.
    let out = fsw_sim()
        .args(["--no-log", "--duration", "60"])
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert_eq!(out.status.code(), Some(0), "{text}");
    assert!(text.contains("≤ 100.00 g (≤ 50.00 g per 30 s)"), "{text}");
}
