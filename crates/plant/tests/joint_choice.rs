//! Why the arms are impulse joints: the same robot built with rapier's reduced-coordinate
//! multibodies, driven by the same random torques, measured side by side. Run with
//! `--ignored --nocapture` for the figures; the test asserts only the impulse-joint results.

mod common;

use common::{TestRng, spec};
use rapier2d_f64::prelude::*;

#[derive(Clone, Copy, PartialEq)]
enum Kind {
    Impulse,
    Multibody { zero_damping: bool },
}

struct Rig {
    world: PhysicsWorld,
    bodies: Vec<(RigidBodyHandle, f64, f64)>,
}

fn build(kind: Kind, substeps: usize) -> Rig {
    let s = spec();
    let mut world = PhysicsWorld::new();
    world.gravity = Vector::ZERO;
    world.integration_parameters.dt = 1e-3;
    world.integration_parameters.num_solver_iterations = substeps;
    let base = world.insert_body(
        RigidBodyBuilder::dynamic()
            .can_sleep(false)
            .additional_mass_properties(MassProperties::new(
                Vector::ZERO,
                s.base.mass,
                s.base.inertia,
            )),
    );
    let mut bodies = vec![(base, s.base.mass, s.base.inertia)];
    let angles = [-0.6, -0.6, 0.6, 0.6];
    for a in 0..2 {
        let arm = &s.arms[a];
        let mut parent = base;
        let mut origin = arm.mount;
        let mut heading = arm.mount_angle;
        for (k, (link, joint)) in [(&arm.upper, &arm.shoulder), (&arm.fore, &arm.elbow)]
            .into_iter()
            .enumerate()
        {
            heading += angles[2 * a + k];
            let h = world.insert_body(
                RigidBodyBuilder::dynamic()
                    .can_sleep(false)
                    .translation(Vector::new(origin[0], origin[1]))
                    .rotation(heading)
                    .additional_mass_properties(MassProperties::new(
                        Vector::new(link.com, 0.0),
                        link.mass,
                        link.inertia,
                    )),
            );
            let frame1 = if k == 0 {
                Pose::new(Vector::new(arm.mount[0], arm.mount[1]), arm.mount_angle)
            } else {
                Pose::new(Vector::new(arm.upper.length, 0.0), 0.0)
            };
            let mut g: GenericJoint = RevoluteJointBuilder::new().contacts_enabled(false).into();
            g.set_local_frame1(frame1);
            g.set_limits(JointAxis::AngX, [joint.lower_limit, joint.upper_limit]);
            match kind {
                Kind::Impulse => {
                    world.insert_impulse_joint(parent, h, g);
                }
                Kind::Multibody { zero_damping } => {
                    let mh = world
                        .insert_multibody_joint(parent, h, g)
                        .expect("tree joint");
                    if zero_damping && let Some((mb, _)) = world.multibody_joints.get_mut(mh) {
                        mb.damping_mut().fill(0.0);
                    }
                }
            }
            bodies.push((h, link.mass, link.inertia));
            let (sn, cs) = heading.sin_cos();
            origin = [origin[0] + link.length * cs, origin[1] + link.length * sn];
            parent = h;
        }
    }
    Rig { world, bodies }
}

/// Momenta and their scales: (L, H, Σ m|v|, Σ (I|ω| + m|r × v|)).
fn momentum(r: &Rig) -> ([f64; 2], f64, f64, f64) {
    let m: f64 = r.bodies.iter().map(|b| b.1).sum();
    let mut c = [0.0; 2];
    let mut l = [0.0; 2];
    for &(h, mass, _) in &r.bodies {
        let rb = &r.world.bodies[h];
        let com = rb.center_of_mass();
        c = [c[0] + mass * com.x / m, c[1] + mass * com.y / m];
        l = [l[0] + mass * rb.linvel().x, l[1] + mass * rb.linvel().y];
    }
    let (mut h, mut ls, mut hs) = (0.0, 0.0, 0.0);
    for &(b, mass, inertia) in &r.bodies {
        let rb = &r.world.bodies[b];
        let com = rb.center_of_mass();
        let d = [com.x - c[0], com.y - c[1]];
        let v = rb.linvel();
        let orbital = mass * (d[0] * v.y - d[1] * v.x);
        h += inertia * rb.angvel() + orbital;
        ls += mass * v.x.hypot(v.y);
        hs += inertia * rb.angvel().abs() + orbital.abs();
    }
    (l, h, ls, hs)
}

/// Largest drift of |L| and H over 10 s of random joint torques from rest, relative to the
/// largest momentum scale of the motion (Σ m|v|, Σ (I|ω| + m|r × v|)).
fn drift(kind: Kind, substeps: usize) -> (f64, f64) {
    let mut r = build(kind, substeps);
    // One empty step so that rapier has computed mass properties and world centres of mass.
    r.world.integration_parameters.dt = 0.0;
    r.world.step();
    r.world.integration_parameters.dt = 1e-3;
    let (l0, h0, _, _) = momentum(&r);
    let (mut ls, mut hs) = (0.0f64, 0.0f64);
    let mut rng = TestRng(0x1234_5678_9abc_def1);
    let mut tau = [0.0; 4];
    let (mut dl, mut dh) = (0.0f64, 0.0f64);
    for k in 0..10_000 {
        if k % 50 == 0 {
            tau = core::array::from_fn(|_| 0.5 * rng.signed());
        }
        for rb in r.world.bodies.iter_mut().map(|(_, b)| b) {
            rb.reset_forces(false);
            rb.reset_torques(false);
        }
        // Joint j acts between body 1 + j and its parent (base for shoulders).
        for (j, &t) in tau.iter().enumerate() {
            let child = r.bodies[1 + j].0;
            let parent = if j.is_multiple_of(2) {
                r.bodies[0].0
            } else {
                r.bodies[j].0
            };
            r.world.bodies[child].add_torque(t, true);
            r.world.bodies[parent].add_torque(-t, true);
        }
        r.world.step();
        let (l, h, lsk, hsk) = momentum(&r);
        ls = ls.max(lsk);
        hs = hs.max(hsk);
        dl = dl.max((l[0] - l0[0]).hypot(l[1] - l0[1]));
        dh = dh.max((h - h0).abs());
    }
    (dl / ls, dh / hs)
}

#[test]
fn impulse_joints_conserve_linear_momentum_to_rounding() {
    let (dl, dh) = drift(Kind::Impulse, 8);
    assert!(dl < 1e-9, "linear {dl:e}");
    assert!(dh < 1e-3, "angular {dh:e}");
}

#[test]
#[ignore]
fn impulse_joints_against_multibodies() {
    for (name, kind) in [
        ("impulse joints", Kind::Impulse),
        (
            "multibody, default damping",
            Kind::Multibody {
                zero_damping: false,
            },
        ),
        (
            "multibody, zero damping",
            Kind::Multibody { zero_damping: true },
        ),
    ] {
        for substeps in [1, 8] {
            let (dl, dh) = drift(kind, substeps);
            println!(
                "{name:<28} substeps {substeps}: linear drift {dl:.2e}, angular drift {dh:.2e}"
            );
        }
    }
}
