//! The port for checking a dynamics model: set any state, step with exact torques, read back
//! finite-differenced accelerations.

mod common;

use common::{TestRng, plant_with, scenario};
use fsw::hw::{ActuatorFrame, Pose2};
use plant::{DOF, GeneralizedState, Plant, PlantConfig};

fn random_state(rng: &mut TestRng) -> GeneralizedState {
    GeneralizedState {
        base: Pose2 {
            x: 0.3 * rng.signed(),
            y: 0.3 * rng.signed(),
            theta: 3.0 * rng.signed(),
        },
        base_velocity: [0.05 * rng.signed(), 0.05 * rng.signed(), 0.3 * rng.signed()],
        q: core::array::from_fn(|_| 1.2 * rng.signed()),
        qd: core::array::from_fn(|_| 0.8 * rng.signed()),
    }
}

fn accel(p: &mut Plant, s: &GeneralizedState, tau: [f64; 4]) -> [f64; DOF] {
    p.set_state(s).unwrap();
    p.step_with_torques(tau, &ActuatorFrame::SAFE);
    p.accelerations()
}

#[test]
fn set_state_round_trips() {
    let mut p = plant_with(&scenario(), &PlantConfig::default());
    let mut rng = TestRng(5);
    for _ in 0..20 {
        let s = random_state(&mut rng);
        p.set_state(&s).unwrap();
        let r = p.state();
        let a = [s.base.x, s.base.y, s.base.theta];
        let b = [r.base.x, r.base.y, r.base.theta];
        for k in 0..3 {
            assert!((a[k] - b[k]).abs() < 1e-12);
        }
        for (x, y) in s.speeds().iter().zip(r.speeds()) {
            assert!((x - y).abs() < 1e-12, "{x} vs {y}");
        }
        for j in 0..4 {
            assert!((s.q[j] - r.q[j]).abs() < 1e-12);
        }
        assert!(
            p.max_joint_gap() < 1e-12,
            "placed consistently with the joints"
        );
    }
    assert!(
        p.set_state(&GeneralizedState {
            q: [f64::NAN; 4],
            ..Default::default()
        })
        .is_err()
    );
    let e = p.set_state(&GeneralizedState {
        q: [0.0, 3.0, 0.0, 0.0],
        ..Default::default()
    });
    assert_eq!(e.unwrap_err().field, "joint_angles[1]");
    let mut sc = scenario();
    sc.initial.joint_angles[2] = -2.0;
    let e = plant::Plant::new(&common::spec(), &sc, &PlantConfig::default())
        .err()
        .unwrap();
    assert_eq!(e.field, "initial.joint_angles[2]");
}

#[test]
fn accelerations_at_rest_are_linear_in_torque_and_conserve_momentum() {
    // At zero speed M(q) q̈ = τ exactly, so accelerations superpose, and the centre of mass does
    // not accelerate (ΣF = 0).
    let mut p = plant_with(&scenario(), &PlantConfig::default());
    let mut rng = TestRng(11);
    let mut s = random_state(&mut rng);
    s.base_velocity = [0.0; 3];
    s.qd = [0.0; 4];
    let t1 = [0.4, -0.2, 0.1, 0.3];
    let t2 = [-0.1, 0.25, 0.3, -0.2];
    let a1 = accel(&mut p, &s, t1);
    let a2 = accel(&mut p, &s, t2);
    let a12 = accel(&mut p, &s, core::array::from_fn(|j| t1[j] + t2[j]));
    let scale = a12.iter().map(|x| x.abs()).fold(0.0, f64::max);
    for k in 0..DOF {
        // First-order finite difference over 1 ms: superposition to ~1e-3 of the scale.
        assert!(
            (a1[k] + a2[k] - a12[k]).abs() < 2e-3 * scale,
            "dof {k}: {} vs {}",
            a1[k] + a2[k],
            a12[k]
        );
    }
    // Zero torque at rest: nothing moves, but for the joint solver's correction of anchor gaps
    // of ~1e-12 m (measured: 1.3e-9 rad/s² at 32 substeps, against accelerations of order 1 here).
    let a0 = accel(&mut p, &s, [0.0; 4]);
    assert!(a0.iter().all(|x| x.abs() < 1e-8 * scale), "{a0:?}");
    // A shoulder torque spins the link one way and the base the other.
    let a = accel(&mut p, &s, [0.5, 0.0, 0.0, 0.0]);
    assert!(a[3] > 0.0 && a[2] < 0.0, "{a:?}");
    let l = p.momentum().linear;
    assert!(
        l[0].hypot(l[1]) < 1e-12,
        "internal torques left momentum at {l:?}"
    );
    let h = p.momentum().angular;
    let link_h = p.spec().arms[0].upper.inertia * a[3].abs() * p.dt();
    assert!(h.abs() < 1e-3 * link_h, "H {h:e} vs one link's {link_h:e}");
}
