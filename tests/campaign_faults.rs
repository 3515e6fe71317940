//! Campaigns under what clusters and disks do to them: stopped mid-way and resumed (the summary
//! byte for byte an uninterrupted campaign's), a torn journal line, SIGTERM from outside, a file
//! size limit (`ulimit -f`), shards tampered with before a merge, replays of runs or inputs the
//! campaign does not have, and inputs that are devices or FIFOs. Each prints its counts.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::atomic::{AtomicUsize, Ordering};

use freeflyer::campaign::{
    Campaign, KeepLogs, Shard, ShardEnd, ShardOptions, journal, run_shard, run_shard_with, summary,
};

/// A 1.5 s scenario (to Idle, a drifting puck tracked), shared with the campaign fault tests.
const SCENARIO: &str = include_str!("common/tiny-campaign-scenario.toml");

const CAMPAIGN: &str = r#"
name = "tiny-campaign"
scenario = "tiny.toml"
runs = 8
seed = 11

[[dispersions]]
to = "model"
field = "robot.base.mass"
op = "multiply"
normal = { sigma = 0.05, truncate = 1.0 }

[[dispersions]]
to = "plant"
field = "robot.sensors.vision.position_noise"
op = "multiply"
uniform = { min = 1.0, max = 4.0 }
"#;

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("freeflyer-faults-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn campaign_in(dir: &Path) -> PathBuf {
    std::fs::write(dir.join("tiny.toml"), SCENARIO).unwrap();
    let p = dir.join("tiny-campaign.toml");
    std::fs::write(&p, CAMPAIGN).unwrap();
    p
}

fn exe() -> &'static str {
    env!("CARGO_BIN_EXE_fsw-sim")
}

fn run(args: &[&str]) -> (Option<i32>, String) {
    let o = Command::new(exe()).args(args).output().unwrap();
    (
        o.status.code(),
        format!(
            "{}{}",
            String::from_utf8_lossy(&o.stdout),
            String::from_utf8_lossy(&o.stderr)
        ),
    )
}

/// Every file under `dir` whose name marks it temporary or partial.
fn leftovers(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap().flatten() {
            let p = e.path();
            if p.is_dir() {
                stack.push(p);
            } else if p.file_name().is_some_and(|n| {
                n.to_string_lossy().contains(".tmp") || n.to_string_lossy().contains("partial")
            }) {
                out.push(p);
            }
        }
    }
    out
}

/// The campaign's output up to its first line that holds `needle` (its first run's progress).
fn read_until(out: &mut impl std::io::BufRead, needle: &str) -> String {
    let mut seen = String::new();
    loop {
        let mut line = String::new();
        let n = out.read_line(&mut line).unwrap();
        assert!(n > 0, "the campaign ended before its first run: {seen}");
        seen.push_str(&line);
        if line.contains(needle) {
            return seen;
        }
    }
}

fn summed(dir: &Path) -> (Vec<u8>, Vec<u8>) {
    let (s, _) = summary::merge(dir).unwrap();
    summary::write_summary(dir, &s, "").unwrap();
    (
        std::fs::read(dir.join("summary.json")).unwrap(),
        std::fs::read(dir.join("summary.csv")).unwrap(),
    )
}

#[test]
fn a_stopped_campaign_resumes_to_the_same_summary_byte_for_byte() {
    let dir = scratch("resume");
    let c = Campaign::from_file(&campaign_in(&dir)).unwrap();
    let (whole, cut) = (dir.join("whole"), dir.join("cut"));
    run_shard(&c, &whole, Shard::ALL, 2, KeepLogs::None, |_| {}).unwrap();
    let expected = summed(&whole);

    // Stopped after the third finished run, as a signal would: the runs under way abandoned.
    let stop = AtomicUsize::new(0);
    let opts = ShardOptions {
        jobs: 2,
        logs: KeepLogs::All,
        resume: false,
        stop: &stop,
    };
    let end = run_shard_with(&c, &cut, Shard::ALL, &opts, |p| {
        if p.done == 3 {
            stop.store(15, Ordering::SeqCst);
        }
    })
    .unwrap();
    let ShardEnd::Stopped { done, total } = end else {
        panic!("not stopped: {end:?}");
    };
    // A run that ended as the stop was asked is kept too.
    assert!((3..8).contains(&done) && total == 8, "{done} of {total}");
    let jpath = journal::journal_path(&cut, Shard::ALL);
    let fp = c.inputs.fingerprint();
    let kept = journal::read(&jpath, &fp, Shard::ALL).unwrap().unwrap();
    assert_eq!(kept.len(), done);
    // Only finished runs keep a log; nothing half-written is left.
    let logs = std::fs::read_dir(cut.join("logs")).unwrap().count();
    assert_eq!(logs, done);
    assert!(leftovers(&cut).is_empty(), "{:?}", leftovers(&cut));
    // Without --resume the journal is not overwritten.
    let no = ShardOptions {
        resume: false,
        ..opts
    };
    let fresh = AtomicUsize::new(0);
    let no = ShardOptions { stop: &fresh, ..no };
    let e = run_shard_with(&c, &cut, Shard::ALL, &no, |_| {}).unwrap_err();
    assert!(e.reason.contains("--resume"), "{e}");
    // A crash in the middle of a line leaves it torn: it is dropped, its run flown again.
    let mut bytes = std::fs::read(&jpath).unwrap();
    bytes.extend_from_slice(b"{\"run\": 7, \"seed\": 12");
    std::fs::write(&jpath, &bytes).unwrap();
    let yes = ShardOptions { resume: true, ..no };
    let flown = AtomicUsize::new(0);
    let end = run_shard_with(&c, &cut, Shard::ALL, &yes, |p| {
        flown.fetch_add(1, Ordering::SeqCst);
        assert!(p.done > done);
    })
    .unwrap();
    assert!(matches!(end, ShardEnd::Finished(_)));
    assert_eq!(
        flown.load(Ordering::SeqCst),
        8 - done,
        "only the runs not done fly"
    );
    assert!(
        !jpath.exists(),
        "the journal of a finished shard is removed"
    );
    assert_eq!(summed(&cut), expected);
    println!(
        "resume: stopped at {done} of 8, resumed {}, summary.json and summary.csv identical",
        8 - done
    );

    // A journal line edited (a failed run turned into a pass) refuses the resume.
    std::fs::remove_file(summary::shard_path(&cut, Shard::ALL)).unwrap();
    let j = journal::Journal::create(&jpath, &fp, Shard::ALL);
    let mut j = j.unwrap();
    let mut row = expected_row(&whole, 1);
    row.passed = !row.passed;
    j.push(&row).unwrap();
    drop(j);
    let e = run_shard_with(&c, &cut, Shard::ALL, &yes, |_| {}).unwrap_err();
    assert!(e.reason.contains("passed"), "{e}");
    let _ = std::fs::remove_dir_all(&dir);
}

fn expected_row(dir: &Path, run: u64) -> summary::RunRow {
    summary::read_summary(dir).unwrap().rows[run as usize].clone()
}

/// One tampering of a shard file's JSON, and the words its refusal must hold.
type Tamper = (&'static str, fn(&mut serde_json::Value), &'static str);

#[test]
fn merges_refuse_tampered_shards() {
    let dir = scratch("tamper");
    let c = Campaign::from_file(&campaign_in(&dir)).unwrap();
    let out = dir.join("out");
    for k in 1..=2 {
        run_shard(&c, &out, Shard { k, n: 2 }, 1, KeepLogs::None, |_| {}).unwrap();
    }
    let good = summary::merge(&out).unwrap().0;
    let path = summary::shard_path(&out, Shard { k: 1, n: 2 });
    let original = std::fs::read(&path).unwrap();
    let cases: &[Tamper] = &[
        (
            "passed flipped",
            |v| {
                let p = &mut v["rows"][0]["passed"];
                *p = (!p.as_bool().unwrap()).into();
            },
            "passed",
        ),
        (
            "criterion failed, passed left",
            |v| {
                v["rows"][0]["criteria"][0]["verdict"] = "fail".into();
                v["rows"][0]["passed"] = true.into();
            },
            "passed",
        ),
        (
            "a criterion fewer",
            |v| {
                v["rows"][1]["criteria"].as_array_mut().unwrap().pop();
            },
            "criteria",
        ),
        (
            "short criterion heads",
            |v| {
                v["criteria"].as_array_mut().unwrap().pop();
            },
            "criteria",
        ),
        (
            "seed changed",
            |v| {
                v["rows"][0]["seed"] = 12345.into();
            },
            "seed",
        ),
        (
            "row moved to another shard",
            |v| {
                v["rows"][0]["run"] = 1.into();
            },
            "shard",
        ),
        (
            "draws emptied",
            |v| {
                v["rows"][2]["drawn"] = serde_json::json!([]);
            },
            "drawn",
        ),
        (
            "a drawn value changed",
            |v| {
                v["rows"][2]["drawn"][0]["value"] = 1.5.into();
            },
            "drawn",
        ),
        (
            "a verdict made up",
            |v| {
                v["rows"][0]["criteria"][1]["verdict"] = "maybe".into();
            },
            "verdict",
        ),
        (
            "a run of another campaign",
            |v| {
                v["rows"][3]["run"] = 100.into();
            },
            "not a run",
        ),
        (
            "split a hundred million ways",
            |v| {
                v["shard"]["n"] = 100_000_000u64.into();
            },
            "at most",
        ),
    ];
    for (what, f, words) in cases {
        let mut v: serde_json::Value = serde_json::from_slice(&original).unwrap();
        f(&mut v);
        std::fs::write(&path, serde_json::to_vec(&v).unwrap()).unwrap();
        let e = summary::merge(&out).expect_err(what);
        assert!(e.reason.contains(words), "{what}: {e}");
    }
    // Random bytes changed anywhere: refused with a reason or (a change to the wall time, a
    // note) merged into the same verdicts; never a panic.
    let mut state = 28u64;
    let (mut refused, mut merged) = (0, 0);
    for _ in 0..200 {
        state = freeflyer::campaign::mix64(state.wrapping_add(0x9E37_79B9_7F4A_7C15));
        let mut b = original.clone();
        let at = (state % b.len() as u64) as usize;
        b[at] = b"0123456789\"{}[],:aeflnrstu -."[(state >> 32) as usize % 29];
        std::fs::write(&path, &b).unwrap();
        match summary::merge(&out) {
            Err(_) => refused += 1,
            Ok((s, _)) => {
                merged += 1;
                let verdicts = |s: &summary::Summary| -> Vec<(u64, bool)> {
                    s.rows.iter().map(|r| (r.run, r.passed)).collect()
                };
                assert_eq!(verdicts(&s), verdicts(&good));
            }
        }
    }
    println!(
        "merge tampering: {} named cases refused; 200 random edits: {refused} refused, {merged} \
         merged with the same verdicts",
        cases.len()
    );
    std::fs::write(&path, &original).unwrap();
    // A missing shard's message is bounded: a count and the first few.
    std::fs::remove_file(&path).unwrap();
    let mut v: serde_json::Value = serde_json::from_slice(
        &std::fs::read(summary::shard_path(&out, Shard { k: 2, n: 2 })).unwrap(),
    )
    .unwrap();
    v["shard"]["n"] = 8.into();
    v["rows"] = serde_json::json!([]);
    std::fs::remove_file(summary::shard_path(&out, Shard { k: 2, n: 2 })).unwrap();
    std::fs::write(
        summary::shard_path(&out, Shard { k: 2, n: 8 }),
        serde_json::to_vec(&v).unwrap(),
    )
    .unwrap();
    let e = summary::merge(&out).unwrap_err();
    assert!(
        e.reason
            .contains("7 of 8 shards have not finished: 1/8, 3/8, 4/8, 5/8, 6/8 and 2 more"),
        "{e}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn the_command_line_survives_signals_size_limits_and_bad_inputs() {
    let dir = scratch("cli");
    let file = campaign_in(&dir);
    let f = file.to_str().unwrap();
    let (whole, cut, full) = (dir.join("whole"), dir.join("cut"), dir.join("full"));
    let (w, o, d) = (
        whole.to_str().unwrap(),
        cut.to_str().unwrap(),
        full.to_str().unwrap(),
    );
    let (code, text) = run(&["campaign", f, "--out", w, "--jobs", "2", "--logs", "none"]);
    assert_eq!(code, Some(0), "{text}");
    let expected = (
        std::fs::read(whole.join("summary.json")).unwrap(),
        std::fs::read(whole.join("summary.csv")).unwrap(),
    );

    // SIGTERM once the first run has finished: exit 143, the finished runs kept.
    let mut child = Command::new(exe())
        .args(["campaign", f, "--out", o, "--jobs", "1", "--logs", "all"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut stdout = std::io::BufReader::new(child.stdout.take().unwrap());
    let seen = read_until(&mut stdout, "1/8 done");
    let killed = Command::new("kill")
        .args(["-TERM", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(killed.success());
    let mut rest = String::new();
    std::io::Read::read_to_string(&mut stdout, &mut rest).unwrap();
    let status = child.wait().unwrap();
    assert_eq!(status.code(), Some(143), "{seen}{rest}");
    assert!(rest.contains("--resume"), "{rest}");
    assert!(leftovers(&cut).is_empty(), "{:?}", leftovers(&cut));
    let (code, text) = run(&[
        "campaign", f, "--out", o, "--jobs", "2", "--logs", "all", "--resume",
    ]);
    assert_eq!(code, Some(0), "{text}");
    assert_eq!(std::fs::read(cut.join("summary.json")).unwrap(), expected.0);
    assert_eq!(std::fs::read(cut.join("summary.csv")).unwrap(), expected.1);

    // A file size limit (`ulimit -f`: 50 kB, half a log): the logs cannot be
    // written; exit 3 naming the file, not SIGXFSZ's 153; no temp file; a resume without the
    // limit ends the same.
    let limited = Command::new("sh")
        .args([
            "-c",
            &format!(
                "ulimit -f 100 && exec '{}' campaign '{f}' --out '{d}' --jobs 1 --logs all",
                exe()
            ),
        ])
        .output()
        .unwrap();
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&limited.stdout),
        String::from_utf8_lossy(&limited.stderr)
    );
    assert_eq!(limited.status.code(), Some(3), "{text}");
    assert!(
        text.contains("run-0000") && text.contains("too large"),
        "{text}"
    );
    assert!(leftovers(&full).is_empty(), "{:?}", leftovers(&full));
    let (code, text) = run(&[
        "campaign", f, "--out", d, "--jobs", "2", "--logs", "all", "--resume",
    ]);
    assert_eq!(code, Some(0), "{text}");
    assert_eq!(
        std::fs::read(full.join("summary.json")).unwrap(),
        expected.0
    );

    // Replays of a run the campaign does not have, and of an edited inputs.json, are refused.
    let (code, text) = run(&["campaign", "replay", w, "8"]);
    assert_eq!(code, Some(2), "{text}");
    assert!(text.contains("runs 0 to 7"), "{text}");
    let inputs = whole.join("inputs.json");
    let t = std::fs::read_to_string(&inputs).unwrap();
    std::fs::write(&inputs, t.replace("seed = 11", "seed = 12")).unwrap();
    let (code, text) = run(&["campaign", "replay", w, "1"]);
    assert_eq!(code, Some(2), "{text}");
    assert!(text.contains("changed"), "{text}");

    // Shards beyond the runs, and inputs that are devices or FIFOs, are refused at once.
    let (code, text) = run(&["campaign", f, "--out", d, "--shard", "3/9"]);
    assert_eq!(code, Some(2), "{text}");
    assert!(text.contains("at most 8 shards"), "{text}");
    let fifo = dir.join("fifo.toml");
    let made = Command::new("mkfifo").arg(&fifo).status().unwrap();
    assert!(made.success());
    let mut refused = 0;
    for (what, text) in [
        ("campaign file", None),
        ("scenario", Some(CAMPAIGN.replace("tiny.toml", "fifo.toml"))),
        ("scenario", Some(CAMPAIGN.replace("tiny.toml", "/dev/zero"))),
        (
            "robot",
            Some(CAMPAIGN.replace(
                "scenario = \"tiny.toml\"",
                "scenario = \"tiny.toml\"\nrobot = \"fifo.toml\"",
            )),
        ),
    ] {
        let path = match &text {
            None => fifo.clone(),
            Some(t) => {
                let p = dir.join("bad.toml");
                std::fs::write(&p, t).unwrap();
                p
            }
        };
        let (code, out) = run(&["campaign", path.to_str().unwrap(), "--out", d]);
        assert_eq!(code, Some(2), "{what}: {out}");
        assert!(out.contains("not a regular file"), "{what}: {out}");
        refused += 1;
    }
    println!(
        "command line: SIGTERM at 1 of 8 then --resume identical; ulimit -f exit 3 then --resume \
         identical; 2 replays and 1 shard split refused; {refused} FIFO or device inputs refused"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn two_campaigns_into_one_directory_cannot_both_start() {
    let dir = scratch("race");
    let file = campaign_in(&dir);
    let other = dir.join("other.toml");
    std::fs::write(&other, CAMPAIGN.replace("seed = 11", "seed = 99")).unwrap();
    let out = dir.join("out");
    let mut wins = 0;
    for _ in 0..5 {
        let _ = std::fs::remove_dir_all(&out);
        let spawn = |f: &Path| {
            Command::new(exe())
                .args([
                    "campaign",
                    f.to_str().unwrap(),
                    "--out",
                    out.to_str().unwrap(),
                ])
                .args(["--runs", "1", "--logs", "none"])
                .stdout(Stdio::null())
                .stderr(Stdio::null())
                .spawn()
                .unwrap()
        };
        let (mut a, mut b) = (spawn(&file), spawn(&other));
        let (a, b) = (a.wait().unwrap(), b.wait().unwrap());
        assert!(
            !(a.success() && b.success()),
            "both campaigns ran into one directory"
        );
        wins += usize::from(a.success() || b.success());
    }
    assert_eq!(wins, 5, "one of the two always runs");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn the_same_shard_cannot_be_flown_twice_at_once() {
    // The same command given twice (or a task requeued while its first attempt still runs):
    // the second is refused while the first flies, and the first ends as if alone.
    let dir = scratch("twice");
    let file = campaign_in(&dir);
    let f = file.to_str().unwrap();
    let (alone, out) = (dir.join("alone"), dir.join("out"));
    let (code, text) = run(&[
        "campaign",
        f,
        "--out",
        alone.to_str().unwrap(),
        "--jobs",
        "2",
        "--logs",
        "none",
        "--runs",
        "64",
    ]);
    assert_eq!(code, Some(0), "{text}");
    let o = out.to_str().unwrap();
    let mut first = Command::new(exe())
        .args(["campaign", f, "--out", o, "--jobs", "1", "--logs", "none"])
        .args(["--runs", "64"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut stdout = std::io::BufReader::new(first.stdout.take().unwrap());
    let seen = read_until(&mut stdout, "1/64 done");
    let (code, text) = run(&[
        "campaign", f, "--out", o, "--jobs", "1", "--logs", "none", "--runs", "64", "--resume",
    ]);
    let mut rest = String::new();
    std::io::Read::read_to_string(&mut stdout, &mut rest).unwrap();
    let status = first.wait().unwrap();
    println!("second flight of the shard: exit {code:?}: {}", text.trim());
    assert_eq!(code, Some(2), "{text}");
    assert!(
        text.contains("shard-1-of-1.lock") && text.contains("another process"),
        "{text}"
    );
    assert!(status.success(), "{seen}{rest}");
    assert_eq!(
        std::fs::read(out.join("summary.json")).unwrap(),
        std::fs::read(alone.join("summary.json")).unwrap()
    );
    let _ = std::fs::remove_dir_all(&dir);
}
