//! The flight software on the emulated Cortex-M7: the firmware, built for
//! `thumbv7em-none-eabihf` with `-C target-cpu=cortex-m7`, boots on QEMU's `mps2-an500` and
//! flies `station-keep` over semihosting FIFOs; its frames are bit for bit those of the
//! in-process run (the same digest), and it reports its instructions per fast tick.
//!
//! Without `qemu-system-arm` on the PATH, or without the target installed, the test says it
//! skipped and why, and passes; with `FREEFLYER_REQUIRE_QEMU=1` (CI, once it installed both)
//! it fails instead.

use std::path::Path;

#[path = "common/watchdog.rs"]
mod watchdog;

use freeflyer::link::Placement;
use freeflyer::qemu::{build_firmware, find_qemu};
use freeflyer::run::{Report, Run, RunOptions};
use freeflyer::scenario::ScenarioFile;
use plant::RobotSpec;

fn required() -> bool {
    std::env::var("FREEFLYER_REQUIRE_QEMU").is_ok_and(|v| v == "1")
}

fn skip(why: &str) {
    assert!(!required(), "FREEFLYER_REQUIRE_QEMU=1, but {why}");
    println!("SKIPPED the QEMU test: {why}");
    eprintln!("SKIPPED the QEMU test: {why}");
}

fn fly(placement: &Placement) -> Report {
    let spec = RobotSpec::from_toml_str(plant::ROBOT_TOML, "robot.toml").unwrap();
    let file = ScenarioFile::builtin("station-keep").unwrap().unwrap();
    let opts = RunOptions {
        seed: 1,
        duration: None,
    };
    let mut run = Run::placed(file, &spec, &opts, placement).unwrap();
    let pid = run.sim.flight_pid();
    run.run_to_end();
    run.finish().unwrap();
    let report = run.report(false);
    drop(run);
    if let Some(pid) = pid {
        #[cfg(target_os = "linux")]
        assert!(
            !Path::new(&format!("/proc/{pid}")).exists(),
            "QEMU (pid {pid}) still running"
        );
    }
    report
}

#[test]
fn station_keep_on_the_emulated_cortex_m7_gives_the_in_process_frames() {
    let Some(qemu) = find_qemu() else {
        skip("qemu-system-arm is not on the PATH (Debian: apt-get install qemu-system-arm)");
        return;
    };
    let firmware = match build_firmware() {
        Ok(f) => f,
        Err(e) => {
            skip(&format!(
                "the firmware did not build ({e}; rustup target add thumbv7em-none-eabihf)"
            ));
            return;
        }
    };
    let inproc = fly(&Placement::InProcess);
    let board = fly(&Placement::Qemu { qemu, firmware });
    assert!(board.passed(), "station-keep passes on the board");
    assert_eq!(board.outcomes, inproc.outcomes);
    assert_eq!(
        format!("{:016x}", board.digest),
        format!("{:016x}", inproc.digest),
        "the same frames"
    );
    let remote = board.remote.expect("the board's summary");
    assert_eq!(remote.digest, board.digest, "the board saw the same frames");
    assert_eq!(remote.ticks, 30_000);
    let m = remote.meter;
    assert_eq!(m.ticks, 7_500, "every fast tick measured");
    let mean = m.total / m.ticks;
    println!(
        "station-keep on QEMU mps2-an500: digest {:016x}; instructions per fast tick mean {mean}, \
         max {}",
        board.digest, m.max
    );
    assert!((10_000..1_000_000).contains(&mean), "mean {mean}");
    assert!(m.max >= mean && m.max < 2_000_000, "max {}", m.max);
}

/// A hung board (QEMU stopped by SIGSTOP) is caught by the plant's watchdog within a second:
/// the FIFOs' reads are timed by a reader thread, the run ends with the link lost, the
/// actuators safe (valves shut, motors zero), and QEMU ended by its pid.
#[test]
fn a_stopped_board_is_caught_within_a_second_with_the_actuators_safe() {
    let Some(qemu) = find_qemu() else {
        skip("qemu-system-arm is not on the PATH (Debian: apt-get install qemu-system-arm)");
        return;
    };
    let firmware = match build_firmware() {
        Ok(f) => f,
        Err(e) => {
            skip(&format!(
                "the firmware did not build ({e}; rustup target add thumbv7em-none-eabihf)"
            ));
            return;
        }
    };
    let spec = RobotSpec::from_toml_str(plant::ROBOT_TOML, "robot.toml").unwrap();
    let file = ScenarioFile::builtin("station-keep").unwrap().unwrap();
    let placement = Placement::Qemu { qemu, firmware };
    let run = Run::placed(file, &spec, &RunOptions::default(), &placement).unwrap();
    let caught = watchdog::stop_and_catch(run, "QEMU");
    println!("QEMU SIGSTOP: caught in {:.3} s", caught.as_secs_f64());
}

/// The space link's end on the board: lossy-link (TC and TM frames, COP-1, SDLS) flown on the
/// image with the space link gives the in-process frames and the same on-board counts in
/// housekeeping, and its instructions per fast tick are reported beside the bare packets'.
#[test]
fn lossy_link_over_frames_on_the_emulated_cortex_m7_gives_the_in_process_frames() {
    let Some(qemu) = find_qemu() else {
        skip("qemu-system-arm is not on the PATH (Debian: apt-get install qemu-system-arm)");
        return;
    };
    let firmware = match freeflyer::qemu::build_firmware_space_link() {
        Ok(f) => f,
        Err(e) => {
            skip(&format!(
                "the firmware did not build ({e}; rustup target add thumbv7em-none-eabihf)"
            ));
            return;
        }
    };
    let fly = |placement: &Placement| {
        let spec = RobotSpec::from_toml_str(plant::ROBOT_TOML, "robot.toml").unwrap();
        let file = ScenarioFile::builtin("lossy-link").unwrap().unwrap();
        assert_eq!(
            file.ground_link.space_link,
            freeflyer::scenario::SpaceLinkMode::Frames
        );
        let opts = RunOptions {
            seed: 1,
            // Half the scenario: its commands and a COP-1 retransmission or two.
            duration: Some(10.0),
        };
        let mut run = Run::placed(file, &spec, &opts, placement).unwrap();
        run.run_to_end();
        run.finish().unwrap();
        let counts = freeflyer::spacelink::onboard_counts(&run.ground).expect("space_link HK");
        (run.report(false), counts)
    };
    let (inproc, inproc_counts) = fly(&Placement::InProcess);
    let (board, counts) = fly(&Placement::Qemu { qemu, firmware });
    assert_eq!(
        format!("{:016x}", board.digest),
        format!("{:016x}", inproc.digest),
        "the same frames"
    );
    assert_eq!(board.outcomes, inproc.outcomes);
    assert_eq!(counts, inproc_counts, "the same on-board counts");
    assert!(counts.accepted > 0 && counts.tm_frames > 0, "{counts:?}");
    let m = board.remote.expect("the board's summary").meter;
    let mean = m.total / m.ticks;
    println!(
        "lossy-link (frames, 10 s) on QEMU mps2-an500: digest {:016x}; instructions per fast \
         tick mean {mean}, max {}; on board {counts:?}",
        board.digest, m.max
    );
}
