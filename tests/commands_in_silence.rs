//! No command lost in silence: a hundred telecommands at one instant overflow the on-board
//! uplink queue (8 a slow cycle); each one dropped is refused with a PUS 1,2 failure
//! (`uplink_full`), and whatever still has no final report at the end is reported unfinished.
//! A station point where the base cannot stand on the table is refused before the run.

use freeflyer::run::{Run, RunOptions};
use freeflyer::scenario::ScenarioFile;
use plant::RobotSpec;

#[test]
fn an_overflowing_uplink_refuses_or_reports_every_command() {
    let mut text = String::from(
        "name = \"flood\"\ndescription = \"a hundred no-ops at once\"\nduration = 3.0\n",
    );
    const N: u32 = 100;
    for _ in 0..N {
        text.push_str("[[timeline]]\nat = 1.0\nnoop = true\n");
    }
    let file = ScenarioFile::from_toml_str(&text, "flood.toml").unwrap();
    let spec = RobotSpec::from_toml_str(plant::ROBOT_TOML, "robot.toml").unwrap();
    let mut run = Run::new(
        file,
        &spec,
        &RunOptions {
            seed: 1,
            duration: None,
        },
    )
    .unwrap();
    run.run_to_end();
    let r = run.report(false);
    let (accepted, rejected) = r.commands;
    println!(
        "uplink flood: {N} sent, {accepted} completed, {rejected} refused, {} unfinished, \
         events {:?}",
        r.unfinished, r.event_counts
    );
    // Every command is accounted for: completed, refused, or reported unfinished.
    assert_eq!(accepted + rejected + r.unfinished as u32, N, "{r:?}");
    assert!(rejected > 0, "the overflow is refused, not dropped unsaid");
    // Some execute; the downlink queue, flooded by the refusals, may drop the reports of
    // others: those are among the unfinished, not lost unsaid.
    assert!(accepted > 0, "the commands the queue held execute");
    assert!(
        r.unfinished > 0 && r.unfinished_first[0].contains("noop"),
        "{r:?}"
    );
    assert_eq!(r.unfinished_first.len(), r.unfinished.min(5));
}

#[test]
fn a_station_point_the_base_cannot_stand_on_is_refused() {
    let spec = RobotSpec::from_toml_str(plant::ROBOT_TOML, "robot.toml").unwrap();
    let half_width = {
        let f = ScenarioFile::builtin("station-keep").unwrap().unwrap();
        f.plant.table.width / 2.0
    };
    let build = |x: f64| {
        let text = format!(
            "name = \"edge\"\ndescription = \"a station point near the edge\"\nduration = 1.0\n\
             [[timeline]]\nat = 0.5\nset_station_point = {{ x = {x}, y = 0.0, theta = 0.0 }}\n"
        );
        let file = ScenarioFile::from_toml_str(&text, "edge.toml").unwrap();
        Run::new(
            file,
            &spec,
            &RunOptions {
                seed: 1,
                duration: None,
            },
        )
        .map(|_| ())
    };
    let r = spec.base.radius;
    // Just inside: the base's edge 1 mm from the table's.
    build(half_width - r - 1e-3).unwrap();
    let e = build(half_width - r + 1e-3).unwrap_err().to_string();
    assert!(
        e.contains("set_station_point at 0.5 s") && e.contains("not on the"),
        "{e}"
    );
}
