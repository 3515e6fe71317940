//! `fsw-sim` speed on the default scenario: simulated seconds per wall second with and without
//! the MCAP log, and their ratio.
//!
//! `cargo bench --bench fsw_sim_speed [-- SECONDS]` (default: the scenario's 30 s). Each
//! configuration is flown three times, alternating, and the best run is reported (the least
//! disturbed by other work on the machine); the machine's load average is printed with it.

use std::time::Instant;

use freeflyer::logging::RunLog;
use freeflyer::run::{Run, RunOptions};
use freeflyer::scenario::{DEFAULT_SCENARIO, ScenarioFile};
use plant::RobotSpec;

fn fly(duration: Option<f64>, log: bool) -> (f64, f64) {
    let spec = RobotSpec::from_toml_str(plant::ROBOT_TOML, "robot.toml").expect("robot file");
    let file = ScenarioFile::builtin(DEFAULT_SCENARIO)
        .expect("shipped")
        .expect("parses");
    let path = std::env::temp_dir().join(format!("fsw-sim-bench-{}.mcap", std::process::id()));
    let started = Instant::now();
    let mut run = Run::new(file, &spec, &RunOptions { seed: 1, duration }).expect("builds");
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

fn main() {
    let duration = std::env::args()
        .skip(1)
        .find_map(|a| a.parse::<f64>().ok())
        .filter(|d| *d > 0.0);
    let mut best = [0.0f64; 2];
    for _ in 0..3 {
        for (i, log) in [false, true].into_iter().enumerate() {
            let (sim, wall) = fly(duration, log);
            best[i] = best[i].max(sim / wall);
        }
    }
    let load = std::fs::read_to_string("/proc/loadavg").unwrap_or_default();
    println!(
        "fsw-sim {DEFAULT_SCENARIO}: {:.2} sim s per wall s without logging, {:.2} with; \
         ratio with/without {:.3}",
        best[0],
        best[1],
        best[1] / best[0]
    );
    println!(
        "machine: {} logical CPUs, load average {}",
        std::thread::available_parallelism().map_or(0, |n| n.get()),
        load.split_whitespace()
            .take(3)
            .collect::<Vec<_>>()
            .join(" ")
    );
}
