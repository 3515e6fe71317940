//! The plant's watchdog against a stopped flight computer, shared by the process and QEMU
//! placements' tests.

use std::time::{Duration, Instant};

use freeflyer::run::Run;

/// Flies `run` 300 ticks, stops its flight computer process (SIGSTOP) and flies on to the end;
/// checks that the watchdog declared the link lost, the actuators are safe (valves shut, motors
/// zero), the run did not pass and the stopped process was ended by its pid. How long the
/// watchdog took.
pub fn stop_and_catch(mut run: Run, what: &str) -> Duration {
    let pid = run.sim.flight_pid().expect("a flight computer process");
    for _ in 0..300 {
        run.step();
    }
    let stopped = std::process::Command::new("kill")
        .args(["-STOP", &pid.to_string()])
        .status()
        .unwrap();
    assert!(stopped.success());
    let t0 = Instant::now();
    while !run.done() {
        run.step();
    }
    let caught = t0.elapsed();
    let e = run.sim.link_error().expect("the link is lost").to_string();
    assert!(e.contains("watchdog"), "{e}");
    assert!(caught < Duration::from_secs(1), "{caught:?}");
    assert_eq!(
        *run.sim.actuators(),
        fsw::hw::ActuatorFrame::SAFE,
        "valves shut, motors zero"
    );
    let report = run.report(false);
    assert!(!report.passed() && !report.integrity.is_empty());
    drop(run);
    #[cfg(target_os = "linux")]
    assert!(
        !std::path::Path::new(&format!("/proc/{pid}")).exists(),
        "the stopped {what} {pid} was ended"
    );
    caught
}
