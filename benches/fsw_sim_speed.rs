//! `fsw-sim` speed: the default scenario with and without the MCAP log, flown with the plant's
//! default integration and with [`PlantConfig::reference`] (the plant before issue 13, kept
//! for this comparison), and a campaign's throughput with one and with two jobs — all in one
//! run, so that the ratios are measured under the same load.
//!
//! `cargo bench --bench fsw_sim_speed [-- SECONDS]` (default: the scenario's 30 s). Each
//! configuration is flown three times, alternating, and the best run is reported (the least
//! disturbed by other work on the machine); the campaign (`assets/campaigns/smoke.toml`, 24
//! runs, no logs) is flown three times with each job count, alternating. The machine's load average
//! is printed before and after.

use std::path::PathBuf;
use std::process::Command;
use std::time::Instant;

use freeflyer::logging::RunLog;
use freeflyer::run::{Run, RunOptions};
use freeflyer::scenario::{DEFAULT_SCENARIO, ScenarioFile};
use plant::{PlantConfig, RobotSpec};

fn fly(duration: Option<f64>, log: bool, integration: &PlantConfig) -> (f64, f64) {
    let spec = RobotSpec::from_toml_str(plant::ROBOT_TOML, "robot.toml").expect("robot file");
    let file = ScenarioFile::builtin(DEFAULT_SCENARIO)
        .expect("shipped")
        .expect("parses");
    let path = std::env::temp_dir().join(format!("fsw-sim-bench-{}.mcap", std::process::id()));
    let started = Instant::now();
    let opts = RunOptions { seed: 1, duration };
    let mut run = Run::with_integration(file, &spec, &opts, integration).expect("builds");
    if log {
        let l = RunLog::create(&path, &run.file, &spec, plant::ROBOT_TOML, 1, true).expect("log");
        run.attach_log(l);
    }
    run.run_to_end();
    if let Some(l) = run.take_log() {
        l.finish().expect("log finishes");
    }
    let wall = started.elapsed().as_secs_f64();
    let _ = std::fs::remove_file(&path);
    (run.sim.time().as_secs_f64(), wall)
}

/// Enough runs that the campaign's own start and end do not decide the ratio (6 runs took 0.26 s
/// with 2 jobs once the plant was fast, and gave 1.55 ×).
const CAMPAIGN_RUNS: u32 = 24;

/// Wall time of `fsw-sim campaign smoke.toml --runs 24 --jobs J --logs none` (s).
fn campaign(jobs: u32) -> f64 {
    let file = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("assets/campaigns/smoke.toml");
    let out = std::env::temp_dir().join(format!(
        "fsw-sim-bench-campaign-{}-{jobs}",
        std::process::id()
    ));
    let _ = std::fs::remove_dir_all(&out);
    let started = Instant::now();
    let status = Command::new(env!("CARGO_BIN_EXE_fsw-sim"))
        .arg("campaign")
        .arg(&file)
        .arg("--out")
        .arg(&out)
        .args(["--runs", &CAMPAIGN_RUNS.to_string()])
        .args(["--jobs", &jobs.to_string()])
        .args(["--logs", "none"])
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .status()
        .expect("fsw-sim starts");
    let wall = started.elapsed().as_secs_f64();
    // Exit status 1 only says that a run failed its criteria; the timing stands.
    assert!(
        matches!(status.code(), Some(0 | 1)),
        "campaign failed: {status}"
    );
    let _ = std::fs::remove_dir_all(&out);
    wall
}

fn load() -> String {
    std::fs::read_to_string("/proc/loadavg")
        .unwrap_or_default()
        .split_whitespace()
        .take(3)
        .collect::<Vec<_>>()
        .join(" ")
}

fn main() {
    let duration = std::env::args()
        .skip(1)
        .find_map(|a| a.parse::<f64>().ok())
        .filter(|d| *d > 0.0);
    println!(
        "machine: {} logical CPUs, load average {} at the start",
        std::thread::available_parallelism().map_or(0, |n| n.get()),
        load()
    );
    let configs = [
        ("reference (before)", PlantConfig::reference()),
        ("default (after)", PlantConfig::default()),
    ];
    // best[config][log]
    let mut best = [[0.0f64; 2]; 2];
    for _ in 0..3 {
        for (c, (_, config)) in configs.iter().enumerate() {
            for (l, log) in [false, true].into_iter().enumerate() {
                let (sim, wall) = fly(duration, log, config);
                best[c][l] = best[c][l].max(sim / wall);
            }
        }
    }
    for (c, (name, config)) in configs.iter().enumerate() {
        println!(
            "fsw-sim {DEFAULT_SCENARIO}, plant {name} ({} substeps, {} stabilisation \
             iterations, stop rows {:?}): {:.2} sim s per wall s without logging, {:.2} with; \
             ratio with/without {:.3}",
            config.substeps,
            config.stabilization_iterations,
            config.limit_rows,
            best[c][0],
            best[c][1],
            best[c][1] / best[c][0]
        );
    }
    println!(
        "after/before: {:.2} x without logging, {:.2} x with",
        best[1][0] / best[0][0],
        best[1][1] / best[0][1]
    );
    let mut wall = [f64::INFINITY; 2];
    for _ in 0..3 {
        for (i, jobs) in [1, 2].into_iter().enumerate() {
            wall[i] = wall[i].min(campaign(jobs));
        }
    }
    for (i, jobs) in [1, 2].into_iter().enumerate() {
        println!(
            "campaign smoke ({CAMPAIGN_RUNS} runs of 6 s, default plant), {jobs} job(s): \
             {:.2} s, {:.2} runs per wall s",
            wall[i],
            f64::from(CAMPAIGN_RUNS) / wall[i]
        );
    }
    println!("campaign speed-up with 2 jobs: {:.2} x", wall[0] / wall[1]);
    println!("load average {} at the end", load());
}
