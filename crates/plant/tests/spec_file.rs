//! The robot file: the shipped one parses; broken ones give errors naming the field.

use plant::RobotSpec;

fn load(text: &str) -> Result<RobotSpec, plant::SpecError> {
    RobotSpec::from_toml_str(text, "robot.toml")
}

#[test]
fn shipped_robot_parses_with_paper_values() {
    let s = load(plant::ROBOT_TOML).unwrap();
    assert_eq!(s.thrusters.len(), 8);
    assert_eq!(s.arms.len(), 2);
    // Paper: ≈ 50 kg, Ø 0.5 m; jets ≈ 1 N.
    assert!(
        (s.total_mass() - 50.0).abs() < 1.0,
        "total mass {}",
        s.total_mass()
    );
    assert_eq!(s.base.radius, 0.25);
    // Jets on the inscribed square's corners, i.e. on the base circle.
    for t in &s.thrusters {
        assert!((t.position[0].hypot(t.position[1]) - s.base.radius).abs() < 1e-6);
        assert!((t.direction[0].hypot(t.direction[1]) - 1.0).abs() < 1e-12);
    }
    // Arms on rays 90° apart.
    let d = s.arms[0].mount_angle - s.arms[1].mount_angle;
    assert!((d.abs() - core::f64::consts::FRAC_PI_2).abs() < 1e-5);
    let cal = s.calibration();
    assert!((cal.torque(0, 2047) - s.arms[0].shoulder.max_joint_torque()).abs() < 1e-12);
    assert!((cal.angle(8191) - s.sensors.rvdt.full_scale).abs() < 1e-12);
}

#[test]
fn missing_field_is_named() {
    let text = plant::ROBOT_TOML.replacen("inertia = 1.40", "", 1);
    let e = load(&text).unwrap_err();
    assert_eq!(e.file, "robot.toml");
    assert_eq!(e.field, "base.inertia", "{e}");
    assert!(e.reason.contains("missing"), "{e}");
}

#[test]
fn missing_field_in_second_arm_is_named_with_its_index() {
    // Remove the second `[arms.fore]` mass line.
    let first = plant::ROBOT_TOML.find("mass = 1.0 ").unwrap();
    let second = first + 1 + plant::ROBOT_TOML[first + 1..].find("mass = 1.0 ").unwrap();
    let mut text = plant::ROBOT_TOML.to_string();
    text.replace_range(second..second + "mass = 1.0".len(), "");
    let e = load(&text).unwrap_err();
    assert_eq!(e.field, "arms[1].fore.mass", "{e}");
}

#[test]
fn wrong_unit_is_named() {
    let text = plant::ROBOT_TOML.replacen("mass = 44.8", "mass = \"44.8 m\"", 1);
    let e = load(&text).unwrap_err();
    assert_eq!(e.field, "base.mass", "{e}");
    assert!(e.reason.contains("not a mass"), "{e}");
    // The right unit in another scale is accepted and converted.
    let text = plant::ROBOT_TOML.replacen("mass = 44.8", "mass = \"44800 g\"", 1);
    assert!((load(&text).unwrap().base.mass - 44.8).abs() < 1e-12);
}

#[test]
fn wrong_type_is_named() {
    let text = plant::ROBOT_TOML.replacen("dac_bits = 12", "dac_bits = \"twelve\"", 1);
    let e = load(&text).unwrap_err();
    assert_eq!(e.field, "arms[0].shoulder.dac_bits", "{e}");
}

#[test]
fn negative_mass_is_named() {
    let text = plant::ROBOT_TOML.replacen("mass = 1.6", "mass = -1.6", 1);
    let e = load(&text).unwrap_err();
    assert_eq!(e.field, "arms[0].upper.mass", "{e}");
    assert!(e.reason.contains("positive"), "{e}");
    assert!(e.to_string().contains("robot.toml") && e.to_string().contains("arms[0].upper.mass"));
}

#[test]
fn unknown_field_is_named() {
    let text = plant::ROBOT_TOML.replacen("radius = 0.25", "radius = 0.25\nradius_ft = 0.8", 1);
    let e = load(&text).unwrap_err();
    assert_eq!(e.field, "base.radius_ft", "{e}");
}

#[test]
fn garbage_does_not_panic() {
    for text in [
        "",
        "[base",
        "base = 3",
        "\u{0}\u{1}",
        "[[arms]]\nmount = [1]",
    ] {
        assert!(load(text).is_err());
    }
    assert!(RobotSpec::from_file(std::path::Path::new("/nonexistent/robot.toml")).is_err());
}
