//! Every numeric field of the shipped scenario files is range-checked at load, through the same
//! entry points as `fsw-sim`, and docs/ranges.md lists the declared ranges as they are declared.

use freeflyer::run::{Run, RunOptions};
use freeflyer::scenario::{BUILTIN, ScenarioFile};
use plant::RobotSpec;

#[path = "../crates/plant/tests/toml_paths/mod.rs"]
mod toml_paths;
use toml_paths::{numeric_leaves, set_leaf};

/// Each numeric field of each shipped scenario, set to NaN, ±1e300 or a huge whole number, is
/// refused at load (or, for a check against the robot, when the run is built) with an error
/// naming the scenario file and that very field.
#[test]
fn every_numeric_field_of_every_shipped_scenario_is_range_checked() {
    let spec = RobotSpec::from_toml_str(plant::ROBOT_TOML, "assets/robot.toml").unwrap();
    let mut checked = 0;
    for (name, text) in BUILTIN {
        let root: toml::Value = toml::from_str(text).unwrap();
        let mut leaves = Vec::new();
        numeric_leaves(&root, String::new(), &mut leaves);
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
                let mutated = toml::to_string(&v).unwrap();
                let source = format!("{name}.toml");
                let e = match ScenarioFile::from_toml_str(&mutated, &source) {
                    Err(e) => (e.file, e.field, e.reason),
                    Ok(file) => match Run::new(file, &spec, &RunOptions::default()) {
                        Err(freeflyer::run::RunError::Scenario(e)) => (e.file, e.field, e.reason),
                        Err(other) => panic!("{name}: {path} = {bad}: blamed elsewhere: {other}"),
                        Ok(_) => panic!("{name}: {path} = {bad} accepted"),
                    },
                };
                assert_eq!(e.0, source, "{path} = {bad}");
                assert_eq!(&e.1, path, "{name}: {path} = {bad}: {}", e.2);
                checked += 1;
            }
        }
    }
    assert!(checked > 1000, "{checked}");
}

/// The range tables of `docs/ranges.md` (which the README links) are the declarations,
/// generated.
#[test]
fn the_reference_page_lists_the_declared_ranges() {
    let page = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/docs/ranges.md"))
        .unwrap_or_default();
    let generated = format!(
        "<!-- generated from plant::ranges and freeflyer::scenario::ranges (tests/input_ranges.rs \
         checks it): edit the declarations, not this table -->\n\n\
         ## Robot file (`assets/robot.toml`)\n\n{}\n\
         ## Scenario file (`assets/scenarios/*.toml`)\n\n{}\n\
         ### Its `plant` table\n\n{}\n\
         <!-- end of the generated tables -->\n",
        plant::ranges::markdown(plant::ranges::ROBOT),
        plant::ranges::markdown(freeflyer::scenario::ranges::SCENARIO),
        plant::ranges::markdown(plant::ranges::SCENARIO_PLANT),
    );
    assert!(
        page.contains(&generated),
        "docs/ranges.md does not hold the tables plant::ranges declares; put this in it:\n\
         ----8<----\n{generated}----8<----"
    );
}
