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
    s.objects[0].mass = 1.0;
    s.objects[0].pose.x = 5.0;
    let e = plant::Plant::new(&spec, &s, &plant::PlantConfig::default())
        .err()
        .unwrap();
    assert_eq!(e.field, "objects[0].pose");
}
