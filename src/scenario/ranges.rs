//! The declared ranges of the scenario file's fields that the simulator reads (its duration,
//! timeline, `control` overrides, ground link, sensor-link dropouts and criteria), declared
//! here where they are read; the `plant` table's are the plant's own
//! ([`plant::ranges::SCENARIO_PLANT`]). docs/ranges.md is generated from both.

use fsw::hw::GRIPPER_COUNT;
use fsw::params::{ParamId, SPECS as PARAMS};
use plant::ranges::End::{Closed, Open};
use plant::ranges::{FieldRange, MAX_DURATION, Quantity, RUN_TIME, real, whole};
use plant::units::Dim;

/// The scenario file's fields outside its `plant` table.
pub const SCENARIO: &[FieldRange] = &[
    real(
        "duration",
        Dim::Time,
        Open(0.0),
        Closed(MAX_DURATION),
        "samples are kept in memory for the criteria, and a full tank floats the robot for \
         37 minutes",
    ),
    real(
        "timeline[].at",
        Dim::Time,
        Closed(0.0),
        Closed(MAX_DURATION),
        RUN_TIME,
    ),
    real(
        "control.circle_radius",
        Dim::Length,
        Open(0.0),
        Closed(0.2),
        "the tips' circles stay within the arms' reach around their held points",
    ),
    real(
        "control.circle_period",
        Dim::Time,
        Closed(1.0),
        Closed(600.0),
        "a revolution the arms can follow",
    ),
    real(
        "control.circle_ramp",
        Dim::Time,
        Closed(0.0),
        Closed(600.0),
        "the time the circles' rate takes to build up",
    ),
    real(
        "control.slew_duration",
        Dim::Time,
        Closed(1.0),
        Closed(600.0),
        "a slew the jets can fly",
    ),
    real(
        "ground_link.uplink_bandwidth",
        Dim::Frequency,
        Closed(100.0),
        Closed(1e9),
        "bits per second: at least a telecommand in a quarter of a second",
    ),
    real(
        "ground_link.downlink_bandwidth",
        Dim::Frequency,
        Closed(100.0),
        Closed(1e9),
        "bits per second: at least a report in a quarter of a second",
    ),
    real(
        "ground_link.latency",
        Dim::Time,
        Closed(0.0),
        Closed(10.0),
        "one way; the ground's resend timeout should exceed twice it",
    ),
    real(
        "ground_link.uplink_loss",
        Dim::Ratio,
        Closed(0.0),
        Open(1.0),
        "a probability; at 1 nothing would arrive",
    ),
    real(
        "ground_link.downlink_loss",
        Dim::Ratio,
        Closed(0.0),
        Open(1.0),
        "a probability; at 1 nothing would arrive",
    ),
    real(
        "ground_link.bit_error_rate",
        Dim::Ratio,
        Closed(0.0),
        Closed(1e-3),
        "a probability per bit; past 1e-3 hardly a packet passes its CRC",
    ),
    real(
        "ground_link.resend_timeout",
        Dim::Time,
        Open(0.0),
        Closed(600.0),
        "the wait for a telecommand's final verification before it is sent again",
    ),
    whole(
        "ground_link.max_resends",
        0.0,
        100.0,
        "resends of one telecommand",
    ),
    real(
        "link.dropouts[].start",
        Dim::Time,
        Closed(0.0),
        Closed(MAX_DURATION),
        "a time in the run: every sensor frame is lost from here",
    ),
    real(
        "link.dropouts[].end",
        Dim::Time,
        Open(0.0),
        Closed(MAX_DURATION),
        "a time in the run, after `start`, at most the run's duration",
    ),
    real(
        "criteria[].from",
        Dim::Time,
        Closed(0.0),
        Open(MAX_DURATION),
        "a time in the run, before its end",
    ),
    real(
        "criteria[].to",
        Dim::Time,
        Open(0.0),
        Closed(MAX_DURATION),
        "a time in the run, after `from`",
    ),
    real(
        "criteria[].after",
        Dim::Time,
        Closed(0.0),
        Open(MAX_DURATION),
        "a time in the run, before `by`",
    ),
    real(
        "criteria[].by",
        Dim::Time,
        Open(0.0),
        Closed(MAX_DURATION),
        "a deadline in the run",
    ),
    FieldRange {
        path: "criteria[].max",
        quantity: Quantity::KindUnit,
        low: Closed(0.0),
        high: Closed(1e6),
        why: "a bound in the kind's SI unit; a larger one would pass any run",
    },
    FieldRange {
        path: "criteria[].min",
        quantity: Quantity::KindUnit,
        low: Closed(0.0),
        high: Closed(1e6),
        why: "a bound in the kind's SI unit; a larger one would pass any run",
    },
    real(
        "criteria[].force",
        Dim::Force,
        Closed(0.0),
        Closed(PARAMS[ParamId::SqueezeMax as usize].max),
        "a squeeze the flight software can be asked for (SqueezeMax's bounds)",
    ),
    real(
        "criteria[].x",
        Dim::Length,
        Closed(-10.0),
        Closed(10.0),
        "a goal on a table of at most 20 m",
    ),
    real(
        "criteria[].y",
        Dim::Length,
        Closed(-10.0),
        Closed(10.0),
        "a goal on a table of at most 20 m",
    ),
    whole(
        "criteria[].count",
        1.0,
        GRIPPER_COUNT as f64,
        "grippers engaged",
    ),
    whole(
        "criteria[].gripper",
        0.0,
        (GRIPPER_COUNT - 1) as f64,
        "a gripper's index",
    ),
    whole(
        "criteria[].object",
        0.0,
        255.0,
        "an index into `plant.objects`; the object must exist",
    ),
];

/// The declared range of the scenario field at `path` (array indices written or as `[]`),
/// wherever it is declared: here or in the plant's table.
pub fn find(path: &str) -> Option<&'static FieldRange> {
    plant::ranges::find(SCENARIO, path)
        .or_else(|| plant::ranges::find(plant::ranges::SCENARIO_PLANT, path))
}

/// `value` of the scenario field at `path` against its declared range. Errors: (path, reason).
pub fn check(path: &str, value: f64) -> Result<(), (String, String)> {
    if plant::ranges::find(SCENARIO, path).is_some() {
        plant::ranges::check(SCENARIO, path, value)
    } else {
        plant::ranges::check(plant::ranges::SCENARIO_PLANT, path, value)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_scenario_path_is_declared_once_in_one_place() {
        let mut paths: Vec<&str> = SCENARIO
            .iter()
            .chain(plant::ranges::SCENARIO_PLANT)
            .map(|f| f.path)
            .collect();
        let n = paths.len();
        paths.sort_unstable();
        paths.dedup();
        assert_eq!(paths.len(), n, "a path declared twice");
        assert!(SCENARIO.iter().all(|f| !f.path.starts_with("plant.")));
        assert!(
            plant::ranges::SCENARIO_PLANT
                .iter()
                .all(|f| f.path.starts_with("plant."))
        );
    }

    #[test]
    fn a_path_is_found_and_checked_in_either_table() {
        assert_eq!(find("duration").unwrap().path, "duration");
        assert_eq!(
            find("plant.initial.base.theta").unwrap().path,
            "plant.initial.base.theta"
        );
        assert!(find("plant.no_such").is_none());
        assert!(
            check("duration", 4000.0)
                .unwrap_err()
                .1
                .contains("at most 3600 s")
        );
        assert!(
            check("plant.initial.base.theta", 1e300)
                .unwrap_err()
                .1
                .contains("±2π rad")
        );
        let e = check("criteria[0].force", 25.0).unwrap_err();
        assert!(e.1.contains("must be 0 to 20 N"), "{}", e.1);
    }
}
