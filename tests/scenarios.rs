//! Every shipped scenario flown end to end over several seeds and judged by its own criteria.
//!
//! Each criterion's bound is within about twice the worst case measured over seeds 1–5 (the
//! figures the README quotes), so that a change that costs accuracy or time fails here; the
//! suite flies the first [`SEEDS`] of them, each run judged on its own, and a criterion left
//! unjudged (n/a: its window or deadline past the run's end) fails as well.

use freeflyer::run::{Report, Run, RunOptions, Verdict, evaluate_for};
use freeflyer::scenario::{BUILTIN, ScenarioFile};
use plant::RobotSpec;

/// The seeds (of the plant's sensor noise) every scenario is flown with.
const SEEDS: [u64; 3] = [1, 2, 3];

fn spec() -> RobotSpec {
    RobotSpec::from_toml_str(plant::ROBOT_TOML, "robot.toml").expect("shipped robot file")
}

fn build(name: &str, seed: u64) -> Run {
    let file = ScenarioFile::builtin(name)
        .expect("shipped scenario")
        .expect("parses");
    Run::new(
        file,
        &spec(),
        &RunOptions {
            seed,
            duration: None,
        },
    )
    .expect("builds")
}

/// Flies shipped scenario `name` with `seed` for its own duration and prints its outcomes.
fn fly(name: &str, seed: u64) -> Report {
    let mut run = build(name, seed);
    run.run_to_end();
    let report = run.report(false);
    print_outcomes(&report, seed);
    report
}

fn print_outcomes(r: &Report, seed: u64) {
    for o in &r.outcomes {
        println!(
            "{} seed {seed}: {:?} {} = {:?} {} ({}) {}",
            r.scenario, o.verdict, o.label, o.measured, o.unit, o.threshold, o.note
        );
    }
}

/// The criteria of `r` that did not pass (failed or unjudged), one line each.
fn not_passed(r: &Report, seed: u64) -> Vec<String> {
    r.outcomes
        .iter()
        .filter(|o| o.verdict != Verdict::Pass)
        .map(|o| {
            format!(
                "{} seed {seed}: {:?}: {} measured {:?} {} ({}) {}",
                r.scenario, o.verdict, o.label, o.measured, o.unit, o.threshold, o.note
            )
        })
        .collect()
}

/// Asserts every criterion passed, none left unjudged, and that there were criteria to judge.
fn assert_passes(r: &Report, seed: u64) {
    assert!(!r.outcomes.is_empty(), "{}: no criteria", r.scenario);
    let bad = not_passed(r, seed);
    assert!(bad.is_empty(), "{}", bad.join("\n"));
}

/// Flies `name` with each of [`SEEDS`] and asserts each run passes every criterion; every
/// seed is flown before the verdict, so that a failure lists all the seeds it fails for.
fn passes_over_seeds(name: &str) {
    let bad: Vec<String> = SEEDS
        .iter()
        .flat_map(|&seed| {
            let r = fly(name, seed);
            if r.outcomes.is_empty() {
                vec![format!("{name} seed {seed}: no criteria")]
            } else {
                not_passed(&r, seed)
            }
        })
        .collect();
    assert!(bad.is_empty(), "{}", bad.join("\n"));
}

#[test]
fn every_shipped_scenario_builds() {
    for (name, _) in BUILTIN {
        let file = ScenarioFile::builtin(name).unwrap().unwrap();
        Run::new(file, &spec(), &RunOptions::default()).unwrap_or_else(|e| panic!("{name}: {e}"));
    }
}

/// The frame digest (FNV-1a over the CRC-32 of every sensor and actuator frame, both ways) of
/// every shipped scenario at seed 1 over its own duration, in process.
///
/// The guard of every change that must not alter the flight (a refactor, a panic path removed,
/// a host-side feature): the frames are the flight software's whole effect on the robot, so an
/// equal digest is the same flight to the bit. A change that alters the frames on purpose
/// updates this table and says why in its commit.
const PINNED_DIGESTS: &[(&str, u64)] = &[
    ("station-keep", 0x9b6d81ff26957fac),
    ("free-float-track", 0xa07b4c030f2c6b6e),
    ("slew", 0xba6492a6c799a656),
    ("grasp-one", 0xc5148160c69cb010),
    ("grasp-one-of-two", 0x2f2ec759ce06a11a),
    ("two-arm-carry", 0x4db30398c7f34871),
    ("capture", 0xbf5b98623b506b7c),
    ("valve-stuck-open", 0x689cc859bf7e7bbc),
    ("valve-stuck-shut", 0x4928aec07ae4dcf9),
    ("vision-dropout", 0x1291dd933eeeb874),
    ("gas-out", 0x10feb88e1eec336b),
    ("brown-out", 0xe7ef404a72f2b9b3),
    ("rvdt-stuck", 0xdef08811ce181e9e),
    ("thruster-weak", 0x07b0e1186e234d79),
    ("motor-dead", 0x5c173e6b9492d457),
    ("gripper-miss", 0x98cbe31ff5db376f),
    ("link-loss", 0xd9e05a8fb78287cf),
    // Flown on the space link's frames since issue 27 (COP-1, SDLS, the robot's end on the
    // flight computer): the commands' arrival ticks are the frames', so the flight differs from
    // the bare packets' 0x4041117f2fb006f2.
    ("lossy-link", 0x847f14e2981a7501),
    ("scheduled-timeline", 0x77676647940cb2b8),
];

#[test]
fn every_shipped_scenario_flies_its_pinned_digest() {
    assert_eq!(
        PINNED_DIGESTS.len(),
        BUILTIN.len(),
        "a shipped scenario without a pinned digest"
    );
    let changed: Vec<String> = PINNED_DIGESTS
        .iter()
        .filter_map(|&(name, pinned)| {
            let mut run = build(name, 1);
            run.keep_samples();
            run.run_to_end();
            let report = run.report(false);
            let digest = report.digest;
            // The criteria judged as the samples came, against the same over the whole run.
            let samples = run.kept_samples().unwrap();
            let (end, nominal) = (report.simulated, run.file.duration);
            for (c, o) in run.file.criteria.iter().zip(&report.outcomes) {
                let batch = evaluate_for(c, &samples, &run.events, end, nominal, report.commands.1);
                assert_eq!(
                    o, &batch,
                    "{name}: judged as it came and over the whole run"
                );
            }
            (digest != pinned)
                .then(|| format!("{name}: digest {digest:016x}, pinned {pinned:016x}"))
        })
        .collect();
    assert!(
        changed.is_empty(),
        "the flight changed:\n{}",
        changed.join("\n")
    );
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
    assert_passes(&run.report(false), 1);
    let executed = run
        .sim
        .local()
        .expect("in process")
        .telemetry()
        .get(fsw::tlm::Point::CmdAccepted);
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
    let dropped = run.sim.local().expect("in process").downlink_dropped();
    assert!(dropped > 0, "the narrow downlink thins housekeeping");
    // Every event came down: urgent reports go before housekeeping, none was dropped on board,
    // and the ground holds as many as the flight software emitted (the throttled ones are
    // counted in the next one's `suppressed`, not emitted).
    let fsw = run.sim.local().expect("in process");
    assert_eq!(fsw.events().dropped(), 0);
    assert_eq!(run.events.len(), fsw.events().emitted() as usize);
    // No structure starved despite the thinning. Over the space link's fixed 187-octet frames
    // about half as many reports come down as over bare packets (96 against 203 in 20 s), so
    // the bound is 5 each where bare packets gave 10 (the 1 Hz timing structure: 9).
    let report = run.report(false);
    for s in fsw::pus::HK_STRUCTURES {
        if s.sid == fsw::dict::hk::LAB_LINK_SID {
            // Generated only once the laboratory link refuses something: never here.
            assert_eq!(report.housekeeping[usize::from(s.sid)], 0, "a clean link");
            continue;
        }
        assert!(
            report.housekeeping[usize::from(s.sid)] >= 5,
            "{}: {:?}",
            s.name,
            report.housekeeping
        );
    }
    let resent: usize = g.tracked.values().map(|t| t.sent.len() - 1).sum();
    println!(
        "lossy-link: {commands} commands, {resent} resends, {} gaps, {} HK reports ({:?} by \
         structure), {dropped} dropped on board, {} events, uplink {:?}, downlink {:?}",
        g.gaps,
        g.hk_reports,
        report.housekeeping,
        run.events.len(),
        run.up.stats(),
        run.down.stats()
    );
}

#[test]
fn scheduled_timeline_meets_its_criteria() {
    passes_over_seeds("scheduled-timeline");
}

/// Uploaded ahead, each scheduled command's verification comes down when the flight software
/// releases it, not when it went up: the ground's trail of each, the squeeze's refusal for the
/// mode at its release, the inserts verified at the start.
#[test]
fn a_timeline_uploaded_ahead_runs_at_its_times() {
    let mut run = build("scheduled-timeline", 1);
    run.run_to_end();
    let g = &run.ground;
    let scheduled: Vec<_> = g
        .tracked
        .values()
        .filter(|t| t.scheduled.is_some())
        .collect();
    let inserts: Vec<_> = g.tracked.values().filter(|t| t.command.is_none()).collect();
    // Five commands; hold_here went live as a station point.
    assert_eq!(scheduled.len(), 5);
    assert!(!inserts.is_empty());
    for i in &inserts {
        assert!(i.completed.is_some_and(|c| c < 0.3), "{i:?}");
    }
    for t in &scheduled {
        let (release, _) = t.scheduled.unwrap();
        assert!(t.sent[0] < 0.01, "{t:?}");
        let first = t.accepted.or(t.failed.map(|f| f.0)).expect("heard of");
        // Released at the slow cycle that reaches its time; its report is down within 0.2 s.
        assert!(first >= release && first < release + 0.2, "{t:?}");
        match t.command {
            Some(fsw::cmd::Command::SetSqueeze { .. }) => assert_eq!(
                t.failed.map(|f| f.1),
                Some(fsw::cmd::Reject::NotInMode(fsw::modes::Mode::StationKeep))
            ),
            _ => assert!(t.completed.is_some() && t.failed.is_none(), "{t:?}"),
        }
    }
    // The inserts, the live station point, four released commands executed once each.
    let executed = run
        .sim
        .local()
        .expect("in process")
        .telemetry()
        .get(fsw::tlm::Point::CmdAccepted);
    assert_eq!(executed, (inserts.len() + 1 + 4) as f64);
    assert!(
        run.pending.is_empty(),
        "every trail closed: {:?}",
        run.pending
    );
}

#[test]
fn station_keep_meets_its_criteria() {
    passes_over_seeds("station-keep");
}

#[test]
fn free_float_track_meets_its_criteria() {
    passes_over_seeds("free-float-track");
}

#[test]
fn slew_meets_its_criteria() {
    passes_over_seeds("slew");
}

#[test]
fn valve_stuck_open_is_detected_and_answered() {
    passes_over_seeds("valve-stuck-open");
}

#[test]
fn valve_stuck_shut_is_detected_and_answered() {
    passes_over_seeds("valve-stuck-shut");
}

#[test]
fn vision_dropout_is_detected_and_answered() {
    passes_over_seeds("vision-dropout");
}

#[test]
fn gas_out_is_detected_and_answered() {
    passes_over_seeds("gas-out");
}

#[test]
fn brown_out_is_detected_and_answered() {
    passes_over_seeds("brown-out");
}

#[test]
fn rvdt_stuck_is_isolated_and_flown_through() {
    passes_over_seeds("rvdt-stuck");
}

/// The weak jet is named, with an efficiency near the half it gives, once, on every seed.
#[test]
fn thruster_weak_is_isolated_and_the_slew_goes_on() {
    for seed in SEEDS {
        let file = ScenarioFile::builtin("thruster-weak").unwrap().unwrap();
        let opts = RunOptions {
            seed,
            duration: None,
        };
        let mut run = Run::new(file, &spec(), &opts).expect("builds");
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
        assert_eq!(weak.len(), 1, "seed {seed}: {weak:?}");
        let (t, jet, eta) = weak[0];
        assert_eq!(jet, 5, "seed {seed}: at {t} s");
        assert!(
            (0.4..=0.6).contains(&eta),
            "seed {seed}: efficiency {eta} at {t} s"
        );
        assert_passes(&run.report(false), seed);
    }
}

/// Flies `run` with the motor of `joint` dead and checks the answer: that motor named once,
/// with most of its command lost; from the isolation on its arm's motors are sent nothing; the
/// puck ends on the other arm's pin; every criterion of the file passes.
fn dead_motor_answered(mut run: Run, seed: u64, joint: u8) {
    let (limp, healthy) = (usize::from(joint / 2), usize::from(1 - joint / 2));
    let mut isolated_at = None;
    let mut sent_after = 0i16;
    while !run.done() {
        run.step();
        let t = run.sim.time().as_secs_f64();
        let fsw = run.sim.local().expect("in process");
        if isolated_at.is_none() && fsw.disabled_arms() != 0 {
            isolated_at = Some(t);
        }
        // From the next fast cycle the DAC counts are through.
        if isolated_at.is_some_and(|t0| t > t0 + 0.01) {
            let dac = run.sim.actuators().motor_dac;
            sent_after = sent_after
                .max(dac[2 * limp].abs())
                .max(dac[2 * limp + 1].abs());
        }
    }
    let fsw = run.sim.local().expect("in process");
    assert_eq!(fsw.disabled_arms(), 1 << limp, "seed {seed}");
    let est = fsw.gnc().estimate();
    assert!(est.limp[limp] && !est.limp[healthy], "seed {seed}");
    assert_eq!(
        est.robot.configuration(),
        dynamics::Configuration::OneArmHolding { arm: healthy },
        "seed {seed}"
    );
    assert_eq!(sent_after, 0, "seed {seed}: torque after {isolated_at:?}");
    let dead: Vec<_> = run
        .events
        .iter()
        .filter_map(|e| match e.args {
            fsw::events::EventArgs::MotorDead { joint, arm, lost } => Some((e.t, joint, arm, lost)),
            _ => None,
        })
        .collect();
    assert_eq!(dead.len(), 1, "seed {seed}: {dead:?}");
    let (t, named, arm, lost) = dead[0];
    assert_eq!((named, arm), (joint, joint / 2), "seed {seed}: at {t} s");
    assert!(
        lost > 0.5 && lost < 1.5,
        "seed {seed}: lost {lost} at {t} s"
    );
    let report = run.report(false);
    print_outcomes(&report, seed);
    assert_passes(&report, seed);
}

/// Arm 1's elbow dies (the arm not doing the task): joint 3 named, arm 1 limp, arm 0 catches.
#[test]
fn motor_dead_is_isolated_and_the_other_arm_catches() {
    for seed in SEEDS {
        dead_motor_answered(build("motor-dead", seed), seed, 3);
    }
}

/// The same file with arm 0's elbow dead instead (the arm that would have caught the puck):
/// Capture gives the cup to arm 1, which reaches further and seats later (13.27–13.53 s over
/// seeds 1–10 against the file's 13 s, so the variant's deadline is 14 s; isolated at
/// 3.60–4.40 s).
#[test]
fn motor_dead_on_the_catching_arm_moves_the_catch_to_the_other() {
    let text = BUILTIN
        .iter()
        .find(|(n, _)| *n == "motor-dead")
        .expect("shipped")
        .1
        .replace("joint = 3 }", "joint = 1 }")
        .replace("by = 13.0", "by = 14.0");
    for seed in SEEDS {
        let file = ScenarioFile::from_toml_str(&text, "motor-dead-arm0.toml").expect("parses");
        let opts = RunOptions {
            seed,
            duration: None,
        };
        let run = Run::new(file, &spec(), &opts).expect("builds");
        dead_motor_answered(run, seed, 1);
    }
}

#[test]
fn grasp_one_meets_its_criteria() {
    passes_over_seeds("grasp-one");
}

#[test]
fn two_arm_carry_meets_its_criteria() {
    passes_over_seeds("two-arm-carry");
}

#[test]
fn capture_meets_its_criteria() {
    passes_over_seeds("capture");
}

/// A seed on which the first gripper seated before the second was sent down: guidance used to
/// stop every reach at the first grasp, and the bar stayed on one pin (Capture, never
/// TwoArmCarry). The tip still reaching now goes on and seats.
#[test]
fn capture_seats_the_second_gripper_after_the_first() {
    let seed = 3437518673575675991;
    assert_passes(&fly("capture", seed), seed);
}

/// A two-cup bar on one gripper (the other misses) is held on that gripper's pin: the flight
/// model is one arm holding an object, as for a one-cup puck, and the bar moves with the robot.
#[test]
fn a_two_cup_object_on_one_gripper_hangs_on_its_pin() {
    for seed in SEEDS {
        let mut run = build("grasp-one-of-two", seed);
        let mut seen = Vec::new();
        while !run.done() {
            run.step();
            let t = run.sim.time().as_secs_f64();
            let c = run
                .sim
                .local()
                .expect("in process")
                .gnc()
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
            "seed {seed}: {seen:?}"
        );
        // Taken when gripper 0 seats, let go in the Release commanded at 10 s.
        assert!((1.1..1.4).contains(&seen[1].0), "seed {seed}: {seen:?}");
        assert!((10.0..11.0).contains(&seen[2].0), "seed {seed}: {seen:?}");
        let report = run.report(false);
        print_outcomes(&report, seed);
        assert_passes(&report, seed);
    }
}

#[test]
fn link_loss_is_detected_safed_and_recovered_on_command() {
    for seed in SEEDS {
        let r = fly("link-loss", seed);
        assert_passes(&r, seed);
        assert_eq!(r.link.dropped, 200, "seed {seed}: 200 ms of frames lost");
        assert_eq!(r.event_counts.get("link_loss"), Some(&1), "seed {seed}");
    }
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
    passes_over_seeds("gripper-miss");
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

/// `ground_link.upload` is `live` or `ahead`; uploaded ahead, a command due before its insert
/// can arrive, or more commands than the on-board schedule holds, is refused at load, naming
/// the file and the field.
#[test]
fn an_upload_ahead_that_cannot_work_is_refused_at_load() {
    let head = "name = \"x\"\ndescription = \"d\"\nduration = 50.0\n";
    let e = ScenarioFile::from_toml_str(
        &format!("{head}[ground_link]\nupload = \"soon\"\n"),
        "mine.toml",
    )
    .unwrap_err();
    assert_eq!(
        (e.file.as_str(), e.field.as_str()),
        ("mine.toml", "ground_link.upload")
    );
    assert!(
        e.reason.contains("live") && e.reason.contains("ahead"),
        "{e}"
    );
    let entry = |at: f64| format!("[[timeline]]\nat = {at}\nnoop = true\n");
    let early = format!(
        "{head}[ground_link]\nupload = \"ahead\"\nlatency = 0.2\n{}{}",
        entry(0.25),
        entry(1.0)
    );
    let e = ScenarioFile::from_toml_str(&early, "mine.toml").unwrap_err();
    assert_eq!(e.field, "timeline[0].at", "{e}");
    assert!(e.reason.contains("(0.3 s)"), "{e}");
    // Live, the same entry is fine, and so is a hold_here at any time uploaded ahead.
    let live = format!("{head}[ground_link]\nlatency = 0.2\n{}", entry(0.25));
    assert!(ScenarioFile::from_toml_str(&live, "mine.toml").is_ok());
    let hold = format!(
        "{head}[ground_link]\nupload = \"ahead\"\n[[timeline]]\nat = 0.0\nhold_here = true\n"
    );
    assert!(ScenarioFile::from_toml_str(&hold, "mine.toml").is_ok());
    let cap = fsw::timetag::SCHEDULE_CAPACITY;
    let many: String = (0..=cap).map(|i| entry(1.0 + i as f64)).collect();
    let e = ScenarioFile::from_toml_str(
        &format!("{head}[ground_link]\nupload = \"ahead\"\n{many}"),
        "mine.toml",
    )
    .unwrap_err();
    assert_eq!(e.field, "ground_link.upload", "{e}");
    assert!(e.reason.contains(&format!("{}", cap + 1)), "{e}");
    let fits: String = (0..cap).map(|i| entry(1.0 + i as f64)).collect();
    assert!(
        ScenarioFile::from_toml_str(
            &format!("{head}[ground_link]\nupload = \"ahead\"\n{fits}"),
            "mine.toml"
        )
        .is_ok()
    );
}
