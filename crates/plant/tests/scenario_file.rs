//! Scenario text parses into the plain structs, with units, and errors name the field.

use plant::{Fault, Scenario};

const TEXT: &str = r#"
[table]
drag_ratio = 1e-4
tilt = ["2e-6 g", 0.0]

[initial]
base = { x = 0.1, y = "-20 cm", theta = "90 deg" }
joint_angles = [-0.6, -0.6, 0.6, 0.6]

[[objects]]
name = "target"
mass = "2500 g"
inertia = 0.03
radius = 0.1
pose = { x = 0.9, y = 0.0 }
velocity = { vx = "-5 mm/s" }
cups = [{ position = [0.0, 0.05] }, { position = [0.0, -0.05] }]

[[faults]]
start = 12.0
end = "12500 ms"
fault = { kind = "valve_stuck_open", thruster = 3 }

[[faults]]
start = 3.0
fault = { kind = "vision_dropout" }
"#;

#[test]
fn scenario_parses_with_units() {
    let s = Scenario::from_toml_str(TEXT, "intercept.toml").unwrap();
    assert!((s.table.tilt[0] - 2e-6 * plant::G).abs() < 1e-18);
    assert!((s.initial.base.y + 0.2).abs() < 1e-15);
    assert!((s.initial.base.theta - core::f64::consts::FRAC_PI_2).abs() < 1e-15);
    assert_eq!(s.objects[0].mass, 2.5);
    assert!((s.objects[0].velocity.vx + 0.005).abs() < 1e-15);
    assert_eq!(s.objects[0].cups.len(), 2);
    assert_eq!(s.faults[0].fault, Fault::ValveStuckOpen { thruster: 3 });
    assert_eq!(s.faults[0].end, Some(12.5));
    assert_eq!(s.faults[1].fault, Fault::VisionDropout);
    // Defaults: the paper's table.
    assert_eq!(s.table.width, 2.743);
}

#[test]
fn scenario_errors_name_the_field() {
    let bad = TEXT.replace("mass = \"2500 g\"", "mass = \"2500 s\"");
    let e = Scenario::from_toml_str(&bad, "intercept.toml").unwrap_err();
    assert_eq!(e.field, "objects[0].mass", "{e}");
    let bad = TEXT.replace("radius = 0.1\n", "");
    let e = Scenario::from_toml_str(&bad, "intercept.toml").unwrap_err();
    assert_eq!(e.field, "objects[0].radius", "{e}");
}

#[test]
fn plant_rejects_bad_objects_naming_the_field() {
    let mut s = Scenario::from_toml_str(TEXT, "intercept.toml").unwrap();
    s.objects[0].mass = -1.0;
    let spec = plant::RobotSpec::from_toml_str(plant::ROBOT_TOML, "robot.toml").unwrap();
    let e = plant::Plant::new(&spec, &s, &plant::PlantConfig::default())
        .err()
        .unwrap();
    assert_eq!(e.field, "objects[0].mass");
    assert_eq!(e.part, plant::Part::Scenario);
    s.objects[0].mass = 1.0;
    s.objects[0].pose.x = 5.0;
    let e = plant::Plant::new(&spec, &s, &plant::PlantConfig::default())
        .err()
        .unwrap();
    assert_eq!(e.field, "objects[0].pose.x");
    assert!(e.reason.contains("not on the"), "{e}");
}

/// Loads `TEXT` with `from` replaced by `to`; the error's field and reason.
fn refused(from: &str, to: &str) -> (String, String) {
    assert!(TEXT.contains(from), "{from}");
    let e = Scenario::from_toml_str(&TEXT.replacen(from, to, 1), "intercept.toml").unwrap_err();
    assert_eq!(e.file, "intercept.toml");
    (e.field, e.reason)
}

#[test]
fn joint_arrays_take_exactly_four_entries() {
    let line = "joint_angles = [-0.6, -0.6, 0.6, 0.6]";
    let (field, reason) = refused(line, "joint_angles = [-0.2, -1.2, 0.2, 1.2, 99]");
    assert_eq!(field, "initial.joint_angles");
    assert!(
        reason.contains("invalid length 5") && reason.contains("exactly 4"),
        "{reason}"
    );
    let (field, reason) = refused(line, "joint_angles = [-0.2, -1.2, 0.2]");
    assert_eq!(field, "initial.joint_angles");
    assert!(reason.contains("invalid length 3"), "{reason}");
    // Units are accepted in them, as everywhere.
    let s = Scenario::from_toml_str(
        &TEXT.replacen(line, "joint_angles = [\"-30 deg\", 0, 0, 0]", 1),
        "x.toml",
    )
    .unwrap();
    assert!((s.initial.joint_angles[0] + 30f64.to_radians()).abs() < 1e-15);
}

#[test]
fn cups_nan_huge_or_off_the_table_are_refused() {
    let cups = "cups = [{ position = [0.0, 0.05] }";
    let (field, reason) = refused(cups, "cups = [{ position = [nan, 0.0] }");
    assert_eq!(field, "objects[0].cups[0].position[0]");
    assert!(
        reason.starts_with("NaN is not a number: must be ±1 m"),
        "{reason}"
    );
    let (field, _) = refused(cups, "cups = [{ position = [1e300, 0] }");
    assert_eq!(field, "objects[0].cups[0].position[0]");
    // 0.9 m + 0.9 m puts the cup past the table's 1.37 m half-width.
    let (field, reason) = refused(cups, "cups = [{ position = [0.9, 0] }");
    assert_eq!(field, "objects[0].cups[0].position");
    assert!(reason.contains("off its 2.743 m × 3.658 m"), "{reason}");
}

#[test]
fn absurd_poses_velocities_and_tables_are_refused() {
    let (field, reason) = refused(
        "velocity = { vx = \"-5 mm/s\" }",
        "velocity = { vx = 1e300 }",
    );
    assert_eq!(field, "objects[0].velocity.vx");
    assert!(reason.contains("must be ±1 m/s"), "{reason}");
    let (field, _) = refused("theta = \"90 deg\"", "theta = 1e300");
    assert_eq!(field, "initial.base.theta");
    let (field, _) = refused("theta = \"90 deg\"", "theta = nan");
    assert_eq!(field, "initial.base.theta");
    let (field, reason) = refused("[table]\n", "[table]\nwidth = 1e300\n");
    assert_eq!(field, "table.width");
    assert!(reason.contains("0.5 to 20 m"), "{reason}");
    let (field, _) = refused(
        "base = { x = 0.1,",
        "base_velocity = { vx = 1e10 }\nbase = { x = 0.1,",
    );
    assert_eq!(field, "initial.base_velocity.vx");
    // A NaN base pose is named at its coordinate.
    let (field, _) = refused("base = { x = 0.1,", "base = { x = nan,");
    assert_eq!(field, "initial.base.x");
    let (field, reason) = refused("thruster = 3", "thruster = 8");
    assert_eq!(field, "faults[0].fault.thruster");
    assert!(reason.contains("0 to 7"), "{reason}");
    let (field, reason) = refused("end = \"12500 ms\"", "end = 11.0");
    assert_eq!(field, "faults[0].end");
    assert!(reason.contains("after `start`"), "{reason}");
}

/// A date-time where a table belongs is named at that table's key, with what it is, and not at
/// the TOML reader's private key for date-times.
#[test]
fn a_date_time_for_a_table_is_named_at_the_table() {
    let (field, reason) = refused("pose = { x = 0.9, y = 0.0 }", "pose = 1989-05-15T12:00:00Z");
    assert_eq!(field, "objects[0].pose");
    assert!(
        reason.starts_with("invalid type: date-time, expected a table"),
        "{reason}"
    );
    assert!(!reason.contains("$__"), "{reason}");
}
