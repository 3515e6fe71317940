//! No command lost in silence: a hundred telecommands at one instant overflow the on-board
//! uplink queue (8 a slow cycle); each one dropped is refused with a PUS 1,2 failure
//! (`uplink_full`), and whatever still has no final report at the end is reported unfinished.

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
