//! The robot file: the shipped one parses; broken ones give errors naming the field.

use plant::RobotSpec;

mod toml_paths;
use toml_paths::{numeric_leaves, set_leaf};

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
    assert_eq!(
        e.reason,
        "-1.6 kg is outside the field's range: must be more than 0, at most 100 kg \
         (a laboratory-sized rigid body)"
    );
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

/// `text` with the `n`-th (from 0) occurrence of `from` replaced by `to`.
fn replace_nth(text: &str, from: &str, to: &str, n: usize) -> String {
    let at = text
        .match_indices(from)
        .nth(n)
        .unwrap_or_else(|| panic!("{from} #{n}"))
        .0;
    format!("{}{to}{}", &text[..at], &text[at + from.len()..])
}

fn refused(from: &str, to: &str, n: usize) -> plant::SpecError {
    load(&replace_nth(plant::ROBOT_TOML, from, to, n)).unwrap_err()
}

#[test]
fn vision_latency_past_the_estimators_history_is_refused() {
    let e = refused("latency = 0.033", "latency = 1e11", 0);
    assert_eq!(e.field, "sensors.vision.latency");
    assert!(e.reason.contains("must be 0 to 0.25 s"), "{e}");
}

#[test]
fn valve_timings_name_their_thruster_and_the_flight_softwares_bounds() {
    let e = refused("open_delay = 0.008", "open_delay = 0.2", 0);
    assert_eq!(e.field, "thrusters[0].open_delay");
    assert!(
        e.reason.contains("0 to 0.05 s") && e.reason.contains("ValveOpenDelay"),
        "{e}"
    );
    let e = refused("min_on_time = 0.012", "min_on_time = 0", 0);
    assert_eq!(e.field, "thrusters[0].min_on_time");
    assert!(e.reason.contains("0.001 to 0.05 s"), "{e}");
    // Every jet's delays reach the one value the flight software has, or are refused.
    let e = refused("open_delay = 0.008", "open_delay = 0.009", 3);
    assert_eq!(e.field, "thrusters[3].open_delay");
    assert!(
        e.reason.contains("differs from thrusters[0].open_delay"),
        "{e}"
    );
    let e = refused("close_delay = 0.006", "close_delay = 0.004", 7);
    assert_eq!(e.field, "thrusters[7].close_delay");
}

#[test]
fn absurd_thrusts_and_directions_are_refused() {
    let e = refused("thrust = 1.0", "thrust = 1e300", 0);
    assert_eq!(e.field, "thrusters[0].thrust");
    assert!(e.reason.contains("at most 100 N"), "{e}");
    let e = refused(
        "direction = [-0.707107, 0.707107]",
        "direction = [1e308, 1e308]",
        0,
    );
    assert_eq!(e.field, "thrusters[0].direction[0]");
    let e = refused("direction = [-0.707107, 0.707107]", "direction = [0, 0]", 0);
    assert_eq!(e.field, "thrusters[0].direction");
    assert!(e.reason.contains("zero vector"), "{e}");
}

#[test]
fn sample_rates_are_refused_in_the_robot_file() {
    let e = refused("sample_rate = 1000.0", "sample_rate = 1e12", 0);
    assert_eq!(e.file, "robot.toml");
    assert_eq!(e.field, "sensors.rvdt.sample_rate");
}

#[test]
fn duplicate_keys_and_deep_nesting_name_the_field_and_say_why() {
    let e = refused("radius = 0.25 ", "radius = 0.25\nradius = 0.3 ", 0);
    assert_eq!(e.field, "base.radius", "{e}");
    assert!(
        e.reason.contains("duplicate key") && e.reason.contains("once"),
        "{e}"
    );
    let deep = format!(
        "{}x = {}1{}\n",
        plant::ROBOT_TOML,
        "[".repeat(200),
        "]".repeat(200)
    );
    let e = load(&deep).unwrap_err();
    assert!(e.reason.contains("nests arrays or tables deeper"), "{e}");
    assert_eq!(e.field, "battery.x", "{e}");
}

/// Each numeric field of the shipped robot file, set to NaN, ±1e300 or a huge whole number, is
/// refused with an error at that very field: no field goes unchecked.
#[test]
fn every_numeric_field_of_the_robot_file_is_range_checked() {
    let root: toml::Value = toml::from_str(plant::ROBOT_TOML).unwrap();
    let mut leaves = Vec::new();
    numeric_leaves(&root, String::new(), &mut leaves);
    assert!(leaves.len() > 150, "{}", leaves.len());
    for path in &leaves {
        for bad in [
            toml::Value::Float(f64::NAN),
            toml::Value::Float(1e300),
            toml::Value::Float(-1e300),
            toml::Value::Integer(1 << 40),
            toml::Value::Integer(-(1 << 40)),
        ] {
            let mut v = root.clone();
            set_leaf(&mut v, path, bad.clone());
            let text = toml::to_string(&v).unwrap();
            let e = load(&text).expect_err(&format!("{path} = {bad} accepted"));
            assert_eq!(&e.field, path, "{path} = {bad}: {e}");
        }
    }
}

/// The path of a key from its offset: each array of tables it is in at its current entry, a
/// nested array starting afresh in each new entry of its parent, dotted keys as written with
/// spaces or quotes in the form the messages use.
#[test]
fn field_paths_index_nested_arrays_of_tables() {
    use plant::spec::field_at;
    let text = "name = \"x\"\n\
                [[plant.objects]]\nmass = 1.0\n\
                [[plant.objects.cups]]\nposition = [0.0, 0.1]\n\
                [[plant.objects.cups]]\nposition = [0.0, 0.2]\n\
                [[plant.objects]]\nmass = 2.0\n\
                [[plant.objects.cups]]\nposition = [0.0, 0.3]\n\
                [plant.objects.pose]\nx = 1.0\n\
                [ control ]\n\"circle radius\" . 'm' = 5\n";
    let at = |needle: &str| field_at(text, text.find(needle).expect("in the text"));
    assert_eq!(at("[0.0, 0.1]"), "plant.objects[0].cups[0].position");
    assert_eq!(at("[0.0, 0.2]"), "plant.objects[0].cups[1].position");
    assert_eq!(at("mass = 2.0"), "plant.objects[1].mass");
    // The second object's cups count from 0 again.
    assert_eq!(at("[0.0, 0.3]"), "plant.objects[1].cups[0].position");
    assert_eq!(at("x = 1.0"), "plant.objects[1].pose.x");
    assert_eq!(at("= 5"), "control.circle radius.m");
    assert_eq!(at("name"), "name");
}

/// A scratch file under the target directory, for the file-reading checks.
fn scratch(name: &str, bytes: &[u8]) -> std::path::PathBuf {
    let p = std::path::Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join(format!("spec-file-{}-{name}", std::process::id()));
    std::fs::write(&p, bytes).unwrap();
    p
}

/// A file too large, not UTF-8 or not there is refused as a whole, with the reason, before it
/// is parsed; one just under the limit is read.
#[test]
fn files_too_large_or_not_utf8_are_refused_as_a_whole() {
    use plant::spec::MAX_FILE_BYTES;
    let limit = MAX_FILE_BYTES as usize;
    let mut big = plant::ROBOT_TOML.as_bytes().to_vec();
    big.push(b'#');
    big.resize(limit + 1, b'x');
    let p = scratch("big.toml", &big);
    let e = RobotSpec::from_file(&p).unwrap_err();
    assert_eq!(
        (e.file.as_str(), e.field.as_str()),
        (p.to_str().unwrap(), "")
    );
    assert!(e.reason.contains("larger than 1 MiB"), "{e}");
    // One byte less is read and parses: the padding is a comment.
    big.truncate(limit);
    std::fs::write(&p, &big).unwrap();
    assert!(RobotSpec::from_file(&p).is_ok());
    std::fs::remove_file(&p).unwrap();

    // A Latin-1 'é' on the third line.
    let mut text = b"# robot\n# two\n# caf".to_vec();
    text.push(0xe9);
    text.extend_from_slice(b"\n");
    text.extend_from_slice(plant::ROBOT_TOML.as_bytes());
    let p = scratch("latin1.toml", &text);
    let e = RobotSpec::from_file(&p).unwrap_err();
    assert_eq!(e.field, "", "{e}");
    assert!(
        e.reason.contains("not UTF-8") && e.reason.contains("byte 19 (line 3)"),
        "{e}"
    );
    std::fs::remove_file(&p).unwrap();

    let e = RobotSpec::from_file(std::path::Path::new("no/such/robot.toml")).unwrap_err();
    assert!(e.reason.starts_with("cannot read the file: "), "{e}");
}
