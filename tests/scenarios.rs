//! Every shipped scenario flown end to end and judged by its own criteria.
//!
//! Runs are shortened only where the scenario's criteria still fit the shorter run (a window
//! the run does not reach is reported n/a, which would hide a failure, so every test also
//! checks that nothing it relies on came out n/a).

use freeflyer::run::{Report, Run, RunOptions, Verdict};
use freeflyer::scenario::{BUILTIN, ScenarioFile};
use plant::RobotSpec;

fn spec() -> RobotSpec {
    RobotSpec::from_toml_str(plant::ROBOT_TOML, "robot.toml").expect("shipped robot file")
}

/// Flies shipped scenario `name` for `duration` s (its own if `None`) and prints its outcomes.
fn fly(name: &str, duration: Option<f64>) -> Report {
    let file = ScenarioFile::builtin(name)
        .expect("shipped scenario")
        .expect("parses");
    let mut run = Run::new(file, &spec(), &RunOptions { seed: 1, duration }).expect("builds");
    run.run_to_end();
    let report = run.report(false);
    for o in &report.outcomes {
        println!(
            "{name}: {:?} {} = {:?} {} ({}) {}",
            o.verdict, o.label, o.measured, o.unit, o.threshold, o.note
        );
    }
    report
}

/// Asserts every criterion passed and none was left unjudged.
fn assert_passes(r: &Report) {
    let bad: Vec<String> = r
        .outcomes
        .iter()
        .filter(|o| o.verdict != Verdict::Pass)
        .map(|o| {
            format!(
                "{:?}: {} measured {:?} {} ({}) {}",
                o.verdict, o.label, o.measured, o.unit, o.threshold, o.note
            )
        })
        .collect();
    assert!(bad.is_empty(), "{}:\n{}", r.scenario, bad.join("\n"));
}

#[test]
fn every_shipped_scenario_builds() {
    for (name, _) in BUILTIN {
        let file = ScenarioFile::builtin(name).unwrap().unwrap();
        Run::new(file, &spec(), &RunOptions::default()).unwrap_or_else(|e| panic!("{name}: {e}"));
    }
}

/// Over the lossy link every timeline command executes exactly once, each with its whole
/// verification trail as the ground heard it, and housekeeping is thinned on board.
#[test]
fn lossy_link_executes_every_command_once() {
    let file = ScenarioFile::builtin("lossy-link").unwrap().unwrap();
    let commands = file.timeline.len() as u32;
    let mut run = Run::new(
        file,
        &spec(),
        &RunOptions {
            seed: 1,
            duration: None,
        },
    )
    .unwrap();
    run.run_to_end();
    assert_passes(&run.report(false));
    let executed = run.sim.fsw.telemetry().get(fsw::tlm::Point::CmdAccepted);
    assert_eq!(executed, f64::from(commands));
    let g = &run.ground;
    assert_eq!(g.tracked.len(), commands as usize);
    for (seq, t) in &g.tracked {
        assert!(t.failed.is_none() && t.completed.is_some(), "{seq}: {t:?}");
        if !t.by_repeat {
            let (a, s, c) = (
                t.accepted.unwrap(),
                t.started.unwrap(),
                t.completed.unwrap(),
            );
            assert!(t.sent[0] < a && a <= s && s <= c, "{seq}: {t:?}");
        }
    }
    assert_eq!(g.point(fsw::tlm::Point::CmdAccepted), Some(executed));
    let dropped = run.sim.fsw.downlink_dropped();
    assert!(dropped > 0, "the narrow downlink thins housekeeping");
    let resent: usize = g.tracked.values().map(|t| t.sent.len() - 1).sum();
    println!(
        "lossy-link: {commands} commands, {resent} resends, {} gaps, {} HK reports, {dropped} \
         dropped on board, uplink {:?}, downlink {:?}",
        g.gaps,
        g.hk_reports,
        run.up.stats(),
        run.down.stats()
    );
}

#[test]
fn station_keep_meets_its_criteria() {
    assert_passes(&fly("station-keep", None));
}

#[test]
fn free_float_track_meets_its_criteria() {
    assert_passes(&fly("free-float-track", None));
}

#[test]
fn slew_meets_its_criteria() {
    assert_passes(&fly("slew", None));
}

#[test]
fn valve_stuck_open_is_detected_and_answered() {
    assert_passes(&fly("valve-stuck-open", None));
}

#[test]
fn valve_stuck_shut_is_detected_and_answered() {
    assert_passes(&fly("valve-stuck-shut", None));
}

#[test]
fn vision_dropout_is_detected_and_answered() {
    assert_passes(&fly("vision-dropout", None));
}

#[test]
fn gas_out_is_detected_and_answered() {
    assert_passes(&fly("gas-out", None));
}

#[test]
fn brown_out_is_detected_and_answered() {
    assert_passes(&fly("brown-out", None));
}

#[test]
fn rvdt_stuck_is_isolated_and_flown_through() {
    assert_passes(&fly("rvdt-stuck", None));
}

#[test]
fn grasp_one_meets_its_criteria() {
    assert_passes(&fly("grasp-one", None));
}

#[test]
fn two_arm_carry_meets_its_criteria() {
    assert_passes(&fly("two-arm-carry", None));
}

#[test]
fn capture_meets_its_criteria() {
    assert_passes(&fly("capture", None));
}

/// A two-cup bar on one gripper (the other misses) is held on that gripper's pin: the flight
/// model is one arm holding an object, as for a one-cup puck, and the bar moves with the robot.
#[test]
fn a_two_cup_object_on_one_gripper_hangs_on_its_pin() {
    let file = ScenarioFile::builtin("grasp-one-of-two").unwrap().unwrap();
    let mut run = Run::new(file, &spec(), &RunOptions::default()).unwrap();
    let mut seen = Vec::new();
    while !run.done() {
        run.step();
        let t = run.sim.time().as_secs_f64();
        let c = run.sim.fsw.controller().estimate().robot.configuration();
        if seen.last().is_none_or(|(_, last)| *last != c) {
            seen.push((t, c));
        }
    }
    use dynamics::Configuration::*;
    let configs: Vec<_> = seen.iter().map(|(_, c)| *c).collect();
    assert_eq!(
        configs,
        [FreeFlying, OneArmHolding { arm: 0 }, FreeFlying],
        "{seen:?}"
    );
    // Taken when gripper 0 seats, let go in the Release commanded at 10 s.
    assert!((1.1..1.4).contains(&seen[1].0), "{seen:?}");
    assert!((10.0..11.0).contains(&seen[2].0), "{seen:?}");
    assert_passes(&run.report(false));
}

#[test]
fn gripper_miss_is_detected_and_answered() {
    assert_passes(&fly("gripper-miss", None));
}

#[test]
fn a_bad_scenario_names_file_field_and_reason() {
    let text = "name = \"x\"\ndescription = \"d\"\nduration = 5.0\n\
                [[criteria]]\nkind = \"mode_reached\"\nmode = \"hover\"\nby = 1.0\n";
    let e = ScenarioFile::from_toml_str(text, "mine.toml").unwrap_err();
    assert_eq!(e.file, "mine.toml");
    assert_eq!(e.field, "criteria[0].mode");
    assert!(e.reason.contains("unknown mode `hover`"), "{e}");

    // A plant field the plant rejects is named as in the scenario file.
    let text = "name = \"x\"\ndescription = \"d\"\nduration = 5.0\n\
                [plant.initial]\njoint_angles = [3.0, 0.0, 0.0, 0.0]\n";
    let file = ScenarioFile::from_toml_str(text, "mine.toml").unwrap();
    let e = match Run::new(file, &spec(), &RunOptions::default()) {
        Err(e) => e.to_string(),
        Ok(_) => panic!("joint angle outside the stops accepted"),
    };
    assert!(
        e.contains("mine.toml") && e.contains("plant.initial"),
        "{e}"
    );
}
