//! Grippers: engage and release conserve momentum; both arms on one object close the chain.

mod common;

use common::{TestRng, plant_with, scenario};
use fsw::hw::ActuatorFrame;
use plant::{
    CupSpec, Fault, GripperState, Momentum, ObjectSpec, Plant, PlantConfig, PoseSpec, Scenario,
};

fn grip(mask: u8) -> ActuatorFrame {
    ActuatorFrame {
        gripper_extend: mask,
        ..ActuatorFrame::SAFE
    }
}

/// Robot at the centre; an object whose cups sit exactly under the tips listed in `cups_at`.
fn with_object(cups_at: &[usize], velocity: [f64; 3]) -> (Scenario, Plant) {
    let mut sc = scenario();
    let probe = plant_with(&sc, &PlantConfig::default());
    let tips: Vec<[f64; 2]> = cups_at.iter().map(|&g| probe.tip(g)).collect();
    let n = tips.len() as f64;
    let c = [
        tips.iter().map(|t| t[0]).sum::<f64>() / n + 0.05,
        tips.iter().map(|t| t[1]).sum::<f64>() / n,
    ];
    sc.objects.push(ObjectSpec {
        name: "bar".into(),
        mass: 3.0,
        inertia: 0.05,
        radius: 0.08,
        pose: PoseSpec {
            x: c[0],
            y: c[1],
            theta: 0.0,
        },
        velocity: plant::TwistSpec {
            vx: velocity[0],
            vy: velocity[1],
            omega: velocity[2],
        },
        cups: tips
            .iter()
            .map(|t| CupSpec {
                position: [t[0] - c[0], t[1] - c[1]],
            })
            .collect(),
    });
    let p = plant_with(&sc, &PlantConfig::default());
    (sc, p)
}

/// Scale of angular momentum about the system centre of mass: Σ (I|ω| + m|(r − r_cm) × v|).
/// (The net can be near zero when contributions cancel, so relative errors are taken to this.)
fn h_scale(p: &Plant) -> f64 {
    let m = p.momentum();
    p.bodies()
        .iter()
        .map(|b| {
            let r = [b.com[0] - m.com[0], b.com[1] - m.com[1]];
            b.inertia * b.omega.abs() + b.mass * (r[0] * b.velocity[1] - r[1] * b.velocity[0]).abs()
        })
        .sum()
}

/// Linear change relative to |L|, angular change relative to `scale`.
fn rel(a: &Momentum, b: &Momentum, scale: f64) -> (f64, f64) {
    let l = (a.linear[0] - b.linear[0]).hypot(a.linear[1] - b.linear[1])
        / a.linear[0].hypot(a.linear[1]);
    let h = (a.angular - b.angular).abs() / scale;
    (l, h)
}

#[test]
fn engage_and_release_conserve_momentum() {
    // The object drifts at 5 mm/s relative to the robot: the plunger seats 1 mm off the cup
    // centre after its 0.2 s stroke, and the pin's impulse makes the capture inelastic.
    let (_, mut p) = with_object(&[0], [0.005, 0.0, 0.02]);
    let m0 = p.momentum();
    let mut engaged_at = None;
    let scale = h_scale(&p);
    for k in 0..800 {
        p.step(&grip(1));
        if engaged_at.is_none()
            && matches!(p.grippers()[0], GripperState::Engaged { object: 0, cup: 0 })
        {
            engaged_at = Some(k);
        }
    }
    let stroke_steps = (p.spec().arms[0].gripper.stroke_time / p.dt()).round() as usize;
    assert_eq!(
        engaged_at,
        Some(stroke_steps),
        "engages when the stroke ends"
    );
    assert!(p.sensor_frame().grippers[0].engaged && !p.sensor_frame().grippers[0].retracted);
    // Captured: the tip and the cup now move together.
    let t = p.truth();
    assert!(t.max_joint_gap < 1e-5, "pin gap {}", t.max_joint_gap);
    // Seated where it landed: 0.2 s of 5 mm/s drift (plus the spin) off the cup centre.
    let off = t.grasp_offsets[0].unwrap();
    let off = off[0].hypot(off[1]);
    assert!(
        off > 0.9e-3 && off < p.spec().arms[0].gripper.capture_radius,
        "offset {off}"
    );
    let m1 = p.momentum();
    let (dl, dh) = rel(&m0, &m1, scale);
    println!(
        "engage: linear {dl:.2e} angular {dh:.2e} relative (H scale {scale:.4e}, ΔH {:.2e} kg·m²/s)",
        m1.angular - m0.angular
    );
    assert!(dl < 1e-9 && dh < 1e-5, "engage: ΔL {dl:e} ΔH {dh:e}");
    // Release and back off.
    for _ in 0..400 {
        p.step(&grip(0));
    }
    assert_eq!(p.grippers()[0], GripperState::Retracted);
    assert!(p.sensor_frame().grippers[0].retracted);
    let m2 = p.momentum();
    let (dl, dh) = rel(&m1, &m2, scale);
    println!(
        "release: linear {dl:.2e} angular {dh:.2e} relative, ΔH {:.2e} kg·m²/s",
        m2.angular - m1.angular
    );
    assert!(dl < 1e-9 && dh < 1e-5, "release: ΔL {dl:e} ΔH {dh:e}");
    assert!(p.truth().pin_forces[0].is_none());
}

#[test]
fn no_cup_in_reach_is_a_miss() {
    let mut p = plant_with(&scenario(), &PlantConfig::default());
    for _ in 0..300 {
        p.step(&grip(0b10));
    }
    assert_eq!(p.grippers()[1], GripperState::Missed);
    let sw = p.sensor_frame().grippers[1];
    assert!(sw.extended && !sw.engaged && !sw.retracted);
}

#[test]
fn gripper_fault_misses_even_on_the_cup() {
    let (_, mut p) = with_object(&[0], [0.0; 3]);
    p.inject_fault(Fault::GripperNoEngage { gripper: 0 });
    for _ in 0..300 {
        p.step(&grip(1));
    }
    assert_eq!(p.grippers()[0], GripperState::Missed);
}

#[test]
fn both_arms_on_one_object_form_a_closed_chain() {
    let (sc, mut p) = with_object(&[0, 1], [0.0, 0.0, 0.0]);
    for _ in 0..250 {
        p.step(&grip(0b11));
    }
    assert!(
        p.grippers()
            .iter()
            .all(|g| matches!(g, GripperState::Engaged { object: 0, .. }))
    );
    let m0 = p.momentum();
    // Squeeze and twist with random torques for 5 s (both pins and all four joints loaded).
    let mut rng = TestRng(42);
    let mut tau = [0.0; 4];
    let mut gap: f64 = 0.0;
    let mut dh: f64 = 0.0;
    let mut dl: f64 = 0.0;
    for k in 0..5000 {
        if k % 50 == 0 {
            tau = core::array::from_fn(|_| 0.4 * rng.signed());
        }
        let s = p.state();
        let applied: [f64; 4] = core::array::from_fn(|j| {
            tau[j] - 2.0 * (s.q[j] - sc.initial.joint_angles[j]) - 0.5 * s.qd[j]
        });
        p.step_with_torques(applied, &grip(0b11));
        gap = gap.max(p.max_joint_gap());
        let m = p.momentum();
        dl = dl.max((m.linear[0] - m0.linear[0]).hypot(m.linear[1] - m0.linear[1]));
        dh = dh.max((m.angular - m0.angular).abs());
    }
    let t = p.truth();
    let moved = t.objects[0].pose.x - sc.objects[0].pose.x;
    println!(
        "closed chain: max joint gap {gap:.3e} m, |ΔL| {dl:.2e} kg·m/s, |ΔH| {dh:.2e} kg·m²/s, object moved {moved:.3e} m"
    );
    assert!(gap < 1e-5, "closed-chain joint gap {gap:e} m");
    assert!(dl < 1e-9, "linear momentum {dl:e}");
    // Started at rest: compare with the momentum scale of the motion (|H| of one link swinging).
    let link_scale = p.spec().arms[0].upper.inertia * 1.0;
    assert!(dh < 1e-3 * link_scale.max(1e-3), "angular momentum {dh:e}");
    assert!(t.pin_forces.iter().all(|f| f.is_some()));
}
