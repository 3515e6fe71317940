//! The table: edge walls keep the robot on it; drag and tilt act as specified.

mod common;

use common::{plant_with, scenario, spec};
use fsw::hw::ActuatorFrame;
use plant::{G, PlantConfig, TableSpec};

#[test]
fn base_meets_a_table_edge_and_stays_on_the_table() {
    let mut sc = scenario();
    sc.initial.base_velocity.vx = 0.4;
    sc.initial.base_velocity.vy = 0.25;
    let mut p = plant_with(&sc, &PlantConfig::default());
    let r = spec().base.radius;
    let (hw, hl) = (sc.table.width / 2.0, sc.table.length / 2.0);
    // Rapier lets contacts overlap by a few millimetres at most.
    let tol = 5e-3;
    let mut bounced_x = false;
    let mut bounced_y = false;
    for _ in 0..20_000 {
        p.step(&ActuatorFrame::SAFE);
        let b = p.base_state();
        assert!(
            b.com[0].abs() <= hw - r + tol && b.com[1].abs() <= hl - r + tol,
            "base left the table at {:?}",
            b.com
        );
        bounced_x |= b.velocity[0] < -0.05;
        bounced_y |= b.velocity[1] < -0.05;
    }
    assert!(
        bounced_x && bounced_y,
        "the base hit both walls and came back"
    );
    let b = p.base_state();
    assert!(b.com[0].abs() < hw && b.com[1].abs() < hl);
}

#[test]
fn air_film_drag_is_a_ten_thousandth_of_the_weight() {
    let mut sc = scenario();
    sc.table = TableSpec {
        tilt: [0.0, 0.0],
        ..TableSpec::default()
    };
    sc.initial.base_velocity.vy = 0.05;
    let mut p = plant_with(&sc, &PlantConfig::default());
    let v0 = p.momentum().com_velocity[1];
    for _ in 0..5000 {
        p.step(&ActuatorFrame::SAFE);
    }
    let v1 = p.momentum().com_velocity[1];
    let expected = -sc.table.drag_ratio * G * 5.0;
    let got = v1 - v0;
    assert!(
        (got - expected).abs() < 0.01 * expected.abs(),
        "Δv {got} vs {expected}"
    );
}

#[test]
fn tilt_accelerates_the_centre_of_mass() {
    let mut sc = scenario();
    sc.table = TableSpec {
        drag_ratio: 0.0,
        tilt: [3e-5, -4e-5],
        ..TableSpec::default()
    };
    let mut p = plant_with(&sc, &PlantConfig::default());
    for _ in 0..4000 {
        p.step(&ActuatorFrame::SAFE);
    }
    let v = p.momentum().com_velocity;
    assert!(
        (v[0] - 3e-5 * 4.0).abs() < 1e-9 && (v[1] + 4e-5 * 4.0).abs() < 1e-9,
        "{v:?}"
    );
}
