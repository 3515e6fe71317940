//! Constraint forces reported from rapier match Newton's second law on the pinned object.

mod common;

use common::{plant_with, scenario};
use fsw::hw::ActuatorFrame;
use plant::{CupSpec, GripperState, ObjectSpec, PlantConfig, PoseSpec};

#[test]
fn pin_force_is_the_force_on_the_object() {
    let mut sc = scenario();
    let probe = plant_with(&sc, &PlantConfig::default());
    let tip = probe.tip(0);
    sc.objects.push(ObjectSpec {
        name: "puck".into(),
        mass: 2.0,
        inertia: 0.02,
        radius: 0.06,
        pose: PoseSpec {
            x: tip[0] + 0.03,
            y: tip[1],
            theta: 0.0,
        },
        velocity: Default::default(),
        cups: vec![CupSpec {
            position: [-0.03, 0.0],
        }],
    });
    let mut p = plant_with(&sc, &PlantConfig::default());
    let grip = ActuatorFrame {
        gripper_extend: 1,
        ..ActuatorFrame::SAFE
    };
    for _ in 0..250 {
        p.step(&grip);
    }
    assert!(matches!(p.grippers()[0], GripperState::Engaged { .. }));
    let mut worst: f64 = 0.0;
    let mut peak: f64 = 0.0;
    for k in 0..200 {
        let v0 = p.object_state(0).unwrap().velocity;
        let tau = [0.8 * (k as f64 * 0.05).sin(), 0.3, 0.0, 0.0];
        p.step_with_torques(tau, &grip);
        let o = p.object_state(0).unwrap();
        let f_newton = [
            2.0 * (o.velocity[0] - v0[0]) / p.dt(),
            2.0 * (o.velocity[1] - v0[1]) / p.dt(),
        ];
        let f = p.truth().pin_forces[0].unwrap();
        let e = (f[0] - f_newton[0]).hypot(f[1] - f_newton[1]);
        // Rapier reports its last substep; on the step where the load jumps that differs from
        // the step's average, so skip the first few steps after the torques come on.
        if k >= 5 {
            worst = worst.max(e);
        }
        peak = peak.max(f_newton[0].hypot(f_newton[1]));
    }
    println!("pin force vs m·a of the object: worst error {worst:.3e} N of peak {peak:.3e} N");
    assert!(peak > 0.1, "the arm pushed the object");
    assert!(
        worst < 0.03 * peak,
        "reported pin force off by {worst} N (peak {peak} N)"
    );
}
