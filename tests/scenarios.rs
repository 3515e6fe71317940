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

/// The weak jet is named, with an efficiency near the half it gives, once.
#[test]
fn thruster_weak_is_isolated_and_the_slew_goes_on() {
    let file = ScenarioFile::builtin("thruster-weak").unwrap().unwrap();
    let mut run = Run::new(file, &spec(), &RunOptions::default()).expect("builds");
    run.run_to_end();
    let weak: Vec<_> = run
        .events
        .iter()
        .filter_map(|e| match e.args {
            fsw::events::EventArgs::ThrusterWeak {
                thruster,
                efficiency,
            } => Some((e.t, thruster, efficiency)),
            _ => None,
        })
        .collect();
    assert_eq!(weak.len(), 1, "{weak:?}");
    let (t, jet, eta) = weak[0];
    assert_eq!(jet, 5, "at {t} s");
    assert!((0.4..=0.6).contains(&eta), "efficiency {eta} at {t} s");
    assert_passes(&run.report(false));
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
        let c = run
            .sim
            .local()
            .expect("in process")
            .controller()
            .estimate()
            .robot
            .configuration();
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
fn link_loss_is_detected_safed_and_recovered_on_command() {
    let r = fly("link-loss", None);
    assert_passes(&r);
    assert_eq!(r.link.dropped, 200, "200 ms of frames lost");
    assert_eq!(r.event_counts.get("link_loss"), Some(&1));
}

#[test]
fn a_link_dropout_outside_the_run_is_refused() {
    let text = "name = \"x\"\ndescription = \"d\"\nduration = 5.0\n\
                [[link.dropouts]]\nstart = 4.0\nend = 6.0\n";
    let e = ScenarioFile::from_toml_str(text, "mine.toml").unwrap_err();
    assert_eq!(e.field, "link.dropouts[0].end");
    assert!(e.reason.contains("at most the run's duration (5 s)"), "{e}");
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
