//! Monte Carlo campaigns: seeds, draws, the files' ranges on drawn values, and shards merged
//! against one local run, value for value. A 1.5 s scenario keeps the runs quick.

use std::path::{Path, PathBuf};

use freeflyer::campaign::{Campaign, KeepLogs, Shard, run_seed, run_shard, summary};

/// A 1.5 s scenario (to Idle, a drifting puck tracked), shared with the campaign fault tests.
const SCENARIO: &str = include_str!("common/tiny-campaign-scenario.toml");

const CAMPAIGN: &str = r#"
name = "tiny-campaign"
scenario = "tiny.toml"
runs = 5
seed = 11

[[dispersions]]
to = "model"
field = "robot.base.mass"
op = "multiply"
normal = { sigma = 0.05, truncate = 1.0 }

[[dispersions]]
to = "plant"
field = "robot.thrusters[].open_delay"
shared = true
op = "multiply"
uniform = { min = 0.8, max = 1.2 }

[[dispersions]]
to = "plant"
fields = ["scenario.plant.objects[0].velocity.vx", "scenario.plant.objects[0].velocity.vy"]
op = "set"
polar = { min = "10 mm/s", max = "30 mm/s" }

[[dispersions]]
to = "plant"
field = "robot.sensors.vision.position_noise"
op = "multiply"
value = 3.0
"#;

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("freeflyer-campaign-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn campaign_in(dir: &Path, text: &str) -> PathBuf {
    std::fs::write(dir.join("tiny.toml"), SCENARIO).unwrap();
    let p = dir.join("tiny-campaign.toml");
    std::fs::write(&p, text).unwrap();
    p
}

#[test]
fn run_seeds_are_splitmix64_outputs() {
    // The reference SplitMix64 (Vigna's splitmix64.c) started at 1234567: its first outputs.
    let expected = [
        6457827717110365317u64,
        3203168211198807973,
        9817491932198370423,
        4593380528125082431,
        16408922859458223821,
    ];
    for (i, e) in expected.iter().enumerate() {
        assert_eq!(run_seed(1234567, i as u64), *e, "run {i}");
    }
}

#[test]
fn draws_follow_their_distributions_and_sides() {
    let dir = scratch("draws");
    let c = Campaign::from_file(&campaign_in(&dir, CAMPAIGN)).unwrap();
    let nominal_mass = c.robot.base.mass;
    for run in 0..200 {
        let d = c.draw(run).unwrap();
        assert_eq!(d.seed, run_seed(11, run));
        // Model error only: the plant keeps the file's mass, the model's is within 1σ.
        assert_eq!(d.plant_robot.base.mass, nominal_mass);
        let m = d.model_robot.base.mass / nominal_mass;
        assert!((0.95..=1.05).contains(&m), "run {run}: factor {m}");
        // One shared delay for every jet, on the plant side only.
        let delay = d.plant_robot.thrusters[0].open_delay;
        assert!(
            d.plant_robot
                .thrusters
                .iter()
                .all(|t| t.open_delay == delay)
        );
        assert!((0.8 * 0.008..=1.2 * 0.008).contains(&delay), "{delay}");
        assert_eq!(d.model_robot.thrusters[0].open_delay, 0.008);
        let v = d.plant_scenario.plant.objects[0].velocity;
        let speed = v.vx.hypot(v.vy);
        assert!((0.01 - 1e-12..=0.03 + 1e-12).contains(&speed), "{speed}");
        assert_eq!(d.model_scenario.plant.objects[0].velocity.vx, 0.0);
        assert!((d.plant_robot.sensors.vision.position_noise - 3e-3).abs() < 1e-15);
        // What the summary records is what the files hold.
        let got = |name: &str| d.values.iter().find(|(n, _)| n == name).unwrap().1;
        assert_eq!(got("model:robot.base.mass"), d.model_robot.base.mass);
        assert_eq!(got("plant:robot.thrusters[].open_delay"), delay);
        assert_eq!(got("plant:scenario.plant.objects[0].velocity.vx"), v.vx);
    }
    // The same run drawn again is the same draw.
    assert_eq!(c.draw(17).unwrap().values, c.draw(17).unwrap().values);
    assert_ne!(c.draw(17).unwrap().values, c.draw(18).unwrap().values);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_draw_outside_a_fields_range_is_an_error_naming_it() {
    let dir = scratch("bad-draw");
    let text = CAMPAIGN.replace(
        "normal = { sigma = 0.05, truncate = 1.0 }",
        "uniform = { min = -2.0, max = -1.0 }",
    );
    let c = Campaign::from_file(&campaign_in(&dir, &text)).unwrap();
    let e = c.draw(0).unwrap_err();
    assert_eq!(e.field, "dispersions[0]", "{e}");
    assert!(e.to_string().contains("base.mass"), "{e}");
    assert!(e.to_string().contains("outside the field's range"), "{e}");
    assert!(e.to_string().contains("run 0"), "{e}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn campaign_file_errors_name_file_field_and_reason() {
    let dir = scratch("errors");
    for (from, to, field, reason) in [
        (
            "field = \"robot.base.mass\"",
            "field = \"robot.base.masss\"",
            "dispersions[0].field",
            "no key `masss`",
        ),
        (
            "field = \"robot.base.mass\"",
            "field = \"robot.sensors.rvdt.adc_bits\"",
            "dispersions[0].field",
            "whole number",
        ),
        (
            "sigma = 0.05",
            "sigma = -0.05",
            "dispersions[0].normal.sigma",
            "negative",
        ),
        (
            "truncate = 1.0",
            "truncate = 0.1",
            "dispersions[0].normal.truncate",
            "0.5 to 10",
        ),
        (
            "op = \"set\"",
            "op = \"multiply\"",
            "dispersions[2].op",
            "polar",
        ),
        (
            "to = \"model\"",
            "to = \"fsw\"",
            "dispersions[0].to",
            "plant, model or both",
        ),
        ("runs = 5", "runs = 0", "runs", "1 to"),
        (
            "field = \"robot.base.mass\"",
            "field = \"scenario.criteria[0].max\"",
            "dispersions[0].field",
            "the same in every run",
        ),
    ] {
        let text = CAMPAIGN.replacen(from, to, 1);
        assert_ne!(text, CAMPAIGN, "{from}");
        let path = campaign_in(&dir, &text);
        let e = Campaign::from_file(&path).unwrap_err();
        assert_eq!(e.file, path.display().to_string());
        assert_eq!(e.field, field, "{e}");
        assert!(e.reason.contains(reason), "{e}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn shards_merged_equal_one_local_run() {
    let dir = scratch("shards");
    let file = campaign_in(&dir, CAMPAIGN);
    let c = Campaign::from_file(&file).unwrap();
    let (local, split) = (dir.join("local"), dir.join("split"));
    run_shard(&c, &local, Shard::ALL, 2, KeepLogs::None, |_| {}).unwrap();
    let (whole, _) = summary::merge(&local).unwrap();
    for k in 1..=3 {
        let s = run_shard(&c, &split, Shard { k, n: 3 }, 1, KeepLogs::Failed, |_| {}).unwrap();
        let runs: Vec<u64> = s.rows.iter().map(|r| r.run).collect();
        let expected: Vec<u64> = (k - 1..5).step_by(3).collect();
        assert_eq!(runs, expected, "shard {k}/3");
    }
    let (merged, shards) = summary::merge(&split).unwrap();
    assert_eq!(shards.len(), 3);
    assert_eq!(merged, whole);
    assert_eq!(merged.rows.len(), 5);
    // Read back from disk, the summary is the same, value for value.
    summary::write_summary(&split, &merged, "").unwrap();
    assert_eq!(summary::read_summary(&split).unwrap(), whole);
    // Each run's row holds its seed and what its own flight gives.
    let d = c.draw(3).unwrap();
    let again = freeflyer::campaign::fly(&c, &d, None).unwrap();
    assert_eq!(again, whole.rows[3]);
    assert_eq!(again.seed, run_seed(11, 3));
    // A kept log carries the run's seed and drawn values in its metadata.
    let log = freeflyer::campaign::log_path(&dir, 3);
    freeflyer::campaign::fly(&c, &d, Some(&log)).unwrap();
    let bytes = std::fs::read(&log).unwrap();
    let summary = mcap::Summary::read(&bytes).unwrap().expect("summary");
    let index = summary
        .metadata_indexes
        .iter()
        .find(|m| m.name == "freeflyer.campaign")
        .expect("campaign metadata");
    let meta = mcap::read::metadata(&bytes, index).unwrap().metadata;
    assert_eq!(meta["seed"], run_seed(11, 3).to_string());
    assert_eq!(meta["run"], "3");
    for (field, value) in &d.values {
        assert_eq!(
            meta[&format!("drawn.{field}")].parse::<f64>().unwrap(),
            *value
        );
    }
    // A missing shard is named.
    std::fs::remove_file(summary::shard_path(&split, Shard { k: 2, n: 3 })).unwrap();
    let e = summary::merge(&split).unwrap_err();
    assert!(e.reason.contains("2/3"), "{e}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn the_command_line_flies_merges_and_replays() {
    let dir = scratch("cli");
    let file = campaign_in(&dir, CAMPAIGN);
    let out = dir.join("out");
    let exe = env!("CARGO_BIN_EXE_fsw-sim");
    let run = |args: &[&str]| {
        let o = std::process::Command::new(exe).args(args).output().unwrap();
        (
            o.status.code(),
            String::from_utf8_lossy(&o.stdout).into_owned(),
            String::from_utf8_lossy(&o.stderr).into_owned(),
        )
    };
    let (f, o) = (file.to_str().unwrap(), out.to_str().unwrap());
    let (code, stdout, stderr) = run(&[
        "campaign", f, "--out", o, "--runs", "2", "--jobs", "2", "--logs", "all",
    ]);
    assert_eq!(code, Some(0), "{stdout}{stderr}");
    assert!(stdout.contains("of 2 runs passed"), "{stdout}");
    let csv = std::fs::read_to_string(out.join("summary.csv")).unwrap();
    assert_eq!(csv.lines().count(), 3, "{csv}");
    assert!(
        csv.lines()
            .next()
            .unwrap()
            .contains("model:robot.base.mass")
    );
    let html = std::fs::read_to_string(out.join("report.html")).unwrap();
    assert!(html.contains("Wilson") && html.contains("<svg"));
    assert!(html.contains(&format!("fsw-sim campaign replay {o} 1")));
    assert!(freeflyer::campaign::log_path(&out, 1).exists());
    // Replayed alone, run 1 gives the summary's row.
    let (code, stdout, stderr) = run(&["campaign", "replay", o, "1"]);
    let s = summary::read_summary(&out).unwrap();
    assert_eq!(
        code,
        Some(if s.rows[1].passed { 0 } else { 1 }),
        "{stdout}{stderr}"
    );
    assert!(
        stdout.contains("same results as the campaign's run 1"),
        "{stdout}"
    );
    // A merge of a directory with no shards is refused with the reason.
    let (code, _, stderr) = run(&["campaign", "merge", dir.to_str().unwrap()]);
    assert_eq!(code, Some(2));
    assert!(stderr.contains("inputs.json"), "{stderr}");
    let _ = std::fs::remove_dir_all(&dir);
}
