//! A closed chain under a pure internal squeeze, no flight software: both grippers seated in the
//! cups of the two-arm-carry scenario's bar, joint torques τ = Jᵀf for equal and opposite tip
//! forces ±f along the tip-to-tip line. Internal forces move nothing, so the reported constraint
//! forces must be the static ones: ±f at the pins, and each link in balance.

mod common;

use common::{plant_with, scenario};
use fsw::hw::ActuatorFrame;
use plant::{CupSpec, GripperState, ObjectSpec, Plant, PlantConfig, PoseSpec, Scenario};

/// The robot of scenario two-arm-carry: tips at about (0.771, 0.184) and (0.871, −0.138) m.
fn carry_robot() -> Scenario {
    let mut sc = scenario();
    sc.initial.base.x = 0.1;
    sc.initial.base.y = -0.2;
    sc.initial.base.theta = 0.3;
    sc.initial.joint_angles = [-0.2, -1.2, 0.2, 1.2];
    sc
}

fn cross(a: [f64; 2], b: [f64; 2]) -> f64 {
    a[0] * b[1] - a[1] * b[0]
}

/// Static joint torques for arm `g`'s tip pushing the object with `f[g]`: τⱼ = (tip − jointⱼ) × f.
fn torques_for(p: &Plant, f: [[f64; 2]; 2]) -> [f64; 4] {
    core::array::from_fn(|j| {
        let g = j / 2;
        let tip = p.tip(g);
        let o = p.link_state(j).pose;
        cross([tip[0] - o.x, tip[1] - o.y], f[g])
    })
}

/// The two-arm-carry bar (4 kg, 0.065 kg·m², cups 0.34 m apart, 0.18 m from its centre) with
/// its cups exactly under the tips, both grippers seated, then `squeeze` (N) applied. Returns the
/// plant after `settle` steps under the squeeze, and the unit vector from tip 0 to tip 1.
fn squeezed(substeps: usize, squeeze: f64, settle: usize) -> (Plant, [f64; 2]) {
    let robot = carry_robot();
    let probe = plant_with(&robot, &PlantConfig::default());
    let (t0, t1) = (probe.tip(0), probe.tip(1));
    let c = [0.869, 0.038];
    let mut sc = robot.clone();
    sc.objects.push(ObjectSpec {
        name: "bar".into(),
        mass: 4.0,
        inertia: 0.065,
        radius: 0.18,
        pose: PoseSpec {
            x: c[0],
            y: c[1],
            theta: 0.0,
        },
        velocity: Default::default(),
        cups: vec![
            CupSpec {
                position: [t0[0] - c[0], t0[1] - c[1]],
            },
            CupSpec {
                position: [t1[0] - c[0], t1[1] - c[1]],
            },
        ],
    });
    let config = PlantConfig {
        substeps,
        stop_substeps: substeps,
        ..PlantConfig::default()
    };
    let mut p = plant_with(&sc, &config);
    let grip = ActuatorFrame {
        gripper_extend: 0b11,
        ..ActuatorFrame::SAFE
    };
    for _ in 0..300 {
        p.step(&grip);
    }
    for g in 0..2 {
        assert!(
            matches!(p.grippers()[g], GripperState::Engaged { .. }),
            "gripper {g} seated"
        );
    }
    let (a, b) = (p.tip(0), p.tip(1));
    let n = (b[0] - a[0]).hypot(b[1] - a[1]);
    let u = [(b[0] - a[0]) / n, (b[1] - a[1]) / n];
    let f = [
        [squeeze * u[0], squeeze * u[1]],
        [-squeeze * u[0], -squeeze * u[1]],
    ];
    let tau = torques_for(&p, f);
    for _ in 0..settle {
        p.step_with_torques(tau, &grip);
    }
    (p, u)
}

#[test]
fn pin_forces_under_a_static_squeeze_are_the_squeeze() {
    let squeeze = 2.0;
    for substeps in [16, 32, 64] {
        // 0.5 s: settled, while the (statically unstable) squeezed chain has hardly moved.
        let (p, u) = squeezed(substeps, squeeze, 500);
        let t = p.truth();
        let speed = t.objects[0].velocity[0].hypot(t.objects[0].velocity[1]);
        assert!(speed < 1e-6, "the chain stays put: object at {speed} m/s");
        let (f0, f1) = (t.pin_forces[0].unwrap(), t.pin_forces[1].unwrap());
        let along = |f: [f64; 2]| f[0] * u[0] + f[1] * u[1];
        let across = |f: [f64; 2]| cross(u, f);
        let measured = 0.5 * (along(f0) - along(f1));
        let net = (f0[0] + f1[0]).hypot(f0[1] + f1[1]);
        println!(
            "{substeps} substeps: squeeze {measured:.6} N for {squeeze} N; across the line \
             {:.2e} and {:.2e} N; net force on the object {net:.2e} N",
            across(f0),
            across(f1)
        );
        assert!(
            (measured - squeeze).abs() < 1e-4 * squeeze,
            "squeeze read {measured} N for {squeeze} N"
        );
        assert!(across(f0).abs() < 1e-4 && across(f1).abs() < 1e-4);
        assert!(net < 1e-5, "pin forces leave {net} N on a still object");
        // Every arm joint carries the same force as its pin: each link is in balance.
        for g in 0..2 {
            let pin = if g == 0 { f0 } else { f1 };
            for j in [2 * g, 2 * g + 1] {
                let fj = t.joint_forces[j];
                let e = (fj[0] - pin[0]).hypot(fj[1] - pin[1]);
                assert!(e < 1e-4, "joint {j} force {fj:?} against pin {pin:?}");
            }
        }
    }
}
