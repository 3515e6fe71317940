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

#[cfg(unix)]
#[test]
fn ctrl_c_finishes_the_log_and_exits_130() {
    use std::io::{BufRead, BufReader};
    use std::process::Stdio;

    let log =
        PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(format!("int-{}.mcap", std::process::id()));
    let mut child = fsw_sim()
        .args(["--scenario", "capture", "--out"])
        .arg(&log)
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    let mut lines = BufReader::new(child.stdout.take().unwrap()).lines();
    // Wait until the run is under way (the first progress line), then interrupt it.
    for line in lines.by_ref() {
        if line.unwrap().trim_start().starts_with("t =") {
            break;
        }
    }
    let sent = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(sent.success());
    let rest: Vec<String> = lines.map_while(Result::ok).collect();
    let status = child.wait().unwrap();
    let bytes = std::fs::read(&log).unwrap_or_default();
    let _ = std::fs::remove_file(&log);
    assert_eq!(status.code(), Some(130), "{rest:?}");
    assert!(
        rest.iter().any(|l| l.starts_with("INTERRUPTED")),
        "{rest:?}"
    );
    let summary = mcap::Summary::read(&bytes).unwrap();
    assert!(summary.is_some(), "the interrupted log has its summary");
}
