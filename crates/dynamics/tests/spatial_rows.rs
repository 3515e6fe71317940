//! The spatial rows a = J u̇ + b and the closed-chain split, against checks that do not use them:
//! finite differences of the momenta, forward dynamics by the mass matrix, and the constrained
//! (Lagrange-multiplier) forward dynamics of the closed chain.

mod common;

use common::{Draws, runner};
use dynamics::spatial::freeflyer::{DualArmFreeFlyer, FREE_FLYER_CAPACITY};
use dynamics::spatial::rows::{
    SpatialCut, SpatialObjective, spatial_augmented_jacobian, spatial_closed_chain,
    spatial_momentum_rates,
};
use dynamics::spatial::{
    ExternalWrench, Joint, SpatialBody, SpatialInertial, SpatialKinematics, SpatialModel,
    SpatialState, spatial_bias_forces, spatial_forward_dynamics, spatial_mass_matrix,
};
use nalgebra::{DMatrix, DVector, Isometry3, SVector, Vector3};
use proptest::collection::vec;

const C: usize = FREE_FLYER_CAPACITY;

/// The worst value seen, from inside the runner's `Fn` closures.
#[derive(Default)]
struct Worst(std::cell::Cell<f64>);

impl Worst {
    fn see(&self, v: f64) {
        self.0.set(self.0.get().max(v));
    }
    fn get(&self) -> f64 {
        self.0.get()
    }
}
type V = SVector<f64, C>;

fn random_motion(m: &SpatialModel<C>, s: &mut SpatialState<C>, d: &mut Draws) -> V {
    let mut udot = V::zeros();
    for k in 0..m.dofs() {
        if k >= 6 {
            s.q[k] += d.next(-0.3, 0.3);
        }
        s.u[k] = d.next(-0.5, 0.5);
        udot[k] = d.next(-1.0, 1.0);
    }
    udot
}

/// L̇ and Ḣ (about the moving centre of mass) rows against central differences of L and H
/// along the curve with accelerations u̇.
#[test]
fn momentum_rows_match_finite_differences() {
    let ff = DualArmFreeFlyer::new().unwrap();
    let m = &ff.model;
    let worst = Worst::default();
    runner(32, 11)
        .run(&vec(0.0f64..1.0, 64), |unit| {
            let mut d = Draws::new(&unit);
            let mut s = DualArmFreeFlyer::bent();
            let udot = random_motion(m, &mut s, &mut d);
            let k = SpatialKinematics::new(m, &s);
            let js = spatial_augmented_jacobian(
                m,
                &k,
                &[
                    SpatialObjective::LinearMomentumRate,
                    SpatialObjective::AngularMomentumRate,
                ],
            )
            .unwrap();
            let rate = js.evaluate(&udot);
            let h = 1e-5;
            let at = |sign: f64| {
                let mut c = s.displaced(m, &(s.u + udot * (0.5 * sign * h)), sign * h);
                c.u = s.u + udot * (sign * h);
                let kk = SpatialKinematics::new(m, &c);
                (kk.linear_momentum(), kk.central_angular_momentum(m))
            };
            let ((lp, hp), (lm, hm)) = (at(1.0), at(-1.0));
            let l_fd = (lp - lm) / (2.0 * h);
            let h_fd = (hp - hm) / (2.0 * h);
            let scale = l_fd.amax().max(h_fd.amax()).max(1.0);
            for a in 0..3 {
                let e = (rate[a] - l_fd[a]).abs().max((rate[a + 3] - h_fd[a]).abs()) / scale;
                worst.see(e);
                assert!(e < 1e-7, "momentum row {a}: {e:e}");
            }
            Ok(())
        })
        .unwrap();
    println!(
        "momentum rows against finite differences: worst relative {:.2e}",
        worst.get()
    );
}

/// The free flyer's computed-torque step: both tool frames' accelerations (12 rows), the
/// momenta (6) and the elbows (2), solved; the recursion's torques, applied through the
/// mass-matrix forward dynamics, give back the accelerations, the tips' targets and, with the
/// thrusters off, a base wrench of zero.
#[test]
fn free_flyer_computed_torque_step_closes_through_the_mass_matrix() {
    let ff = DualArmFreeFlyer::new().unwrap();
    let m = &ff.model;
    let worst = Worst::default();
    runner(32, 5)
        .run(&vec(0.0f64..1.0, 96), |unit| {
            let mut d = Draws::new(&unit);
            let mut s = DualArmFreeFlyer::bent();
            let _ = random_motion(m, &mut s, &mut d);
            let k = SpatialKinematics::new(m, &s);
            let objectives = [
                SpatialObjective::FrameAcceleration(ff.tips[0]),
                SpatialObjective::FrameAcceleration(ff.tips[1]),
                SpatialObjective::LinearMomentumRate,
                SpatialObjective::AngularMomentumRate,
                SpatialObjective::SpeedRate(ff.arm_speeds[0] + 2),
                SpatialObjective::SpeedRate(ff.arm_speeds[1] + 2),
            ];
            let js = spatial_augmented_jacobian(m, &k, &objectives).unwrap();
            assert_eq!((js.rows(), js.cols()), (20, 20));
            let mut target = V::zeros();
            for r in 0..12 {
                target[r] = d.next(-1.0, 1.0);
            }
            // Thrusters off: zero momentum rates; elbows held.
            let udot = js.solve(&target).unwrap();
            let id = dynamics::spatial::spatial_inverse_dynamics(m, &k, &udot, &[]);
            let (f, mo) = id.base_wrench();
            let tscale = id.tau.amax().max(1.0);
            worst.see(f.amax().max(mo.amax()) / tscale);
            assert!(
                f.amax().max(mo.amax()) < 1e-10 * tscale,
                "base wrench {f:?} {mo:?}"
            );
            let mut tau = id.tau;
            for a in 0..6 {
                tau[a] = 0.0;
            }
            let back = spatial_forward_dynamics(m, &k, &tau, &[]).unwrap();
            let e = (back - udot).amax() / udot.amax().max(1.0);
            worst.see(e);
            assert!(e < 1e-10, "forward dynamics gave u̇ back to {e:e}");
            let a = js.evaluate(&back);
            for r in 0..20 {
                assert!(
                    (a[r] - target[r]).abs() < 1e-9,
                    "row {r}: {} vs {}",
                    a[r],
                    target[r]
                );
            }
            Ok(())
        })
        .unwrap();
    println!(
        "free-flyer computed torque through the mass matrix: worst relative {:.2e}",
        worst.get()
    );
}

/// The constrained forward dynamics [M −J_cᵀ; J_c 0] [u̇; λ] = [τ − C; −b_c] of a closed chain
/// (dense, by LU), with λ ordered as the closure rows: (moment; force) for a rigid closure,
/// force for a spherical one.
fn constrained_forward(
    m: &SpatialModel<C>,
    k: &SpatialKinematics<C>,
    tau: &V,
    closure: SpatialObjective,
) -> (DVector<f64>, DVector<f64>) {
    let n = m.dofs();
    let rows = closure.rows();
    let js = spatial_augmented_jacobian(m, k, &[closure]).unwrap();
    let mm = spatial_mass_matrix(m, k);
    let c = spatial_bias_forces(m, k);
    let mut a = DMatrix::<f64>::zeros(n + rows, n + rows);
    let mut rhs = DVector::<f64>::zeros(n + rows);
    for i in 0..n {
        for j in 0..n {
            a[(i, j)] = mm[(i, j)];
        }
        rhs[i] = tau[i] - c[i];
        for r in 0..rows {
            a[(i, n + r)] = -js.j[(r, i)];
            a[(n + r, i)] = js.j[(r, i)];
        }
    }
    for r in 0..rows {
        rhs[n + r] = -js.bias[r];
    }
    let x = a.lu().solve(&rhs).unwrap();
    (x.rows(0, n).into_owned(), x.rows(n, rows).into_owned())
}

/// An object (a 0.4 m bar, 2 kg) welded to tip 0, with frames at both grasps; tip 1 placed on
/// its far cup by arm 1's joint coordinates found by Newton on the closure.
fn holding(spherical_first: bool) -> (DualArmFreeFlyer, SpatialState<C>, [usize; 3], SpatialCut) {
    let mut ff = DualArmFreeFlyer::new().unwrap();
    let bar = SpatialInertial::new(
        2.0,
        Vector3::new(0.0, -0.2, 0.0),
        Vector3::new(0.03, 0.002, 0.03),
    );
    let tip_body = ff.model.frame(ff.tips[0]).unwrap().body;
    let at_tip = Isometry3::translation(0.0, 0.0, 0.126);
    let mut passive = [0usize; 3];
    let object = if spherical_first {
        // Three revolutes about x, y, z through one point; the first two links massless.
        let massless = SpatialInertial::new(0.0, Vector3::zeros(), Vector3::zeros());
        let mut parent = tip_body;
        for (i, axis) in [Vector3::x(), Vector3::y(), Vector3::z()]
            .iter()
            .enumerate()
        {
            let origin = if i == 0 {
                at_tip
            } else {
                Isometry3::identity()
            };
            parent = ff
                .model
                .add_body(SpatialBody {
                    parent,
                    joint: Joint::revolute(origin, *axis),
                    inertial: if i == 2 { bar } else { massless },
                })
                .unwrap();
            passive[i] = ff.model.joint_dof(parent).unwrap();
        }
        parent
    } else {
        ff.model
            .add_body(SpatialBody {
                parent: tip_body,
                joint: Joint::fixed(at_tip),
                inertial: bar,
            })
            .unwrap()
    };
    let cup0 = ff
        .model
        .add_frame("cup0", object, Isometry3::identity())
        .unwrap();
    let cup1 = ff
        .model
        .add_frame("cup1", object, Isometry3::translation(0.0, -0.4, 0.0))
        .unwrap();
    let mut s = DualArmFreeFlyer::bent();
    // Newton on arm 1's joints to bring tip 1 onto cup 1 (positions only).
    let m = &ff.model;
    for _ in 0..50 {
        let k = SpatialKinematics::new(m, &s);
        let p1 = k.frame_pose(m, cup1).unwrap().translation.vector;
        let fr = m.frame(ff.tips[1]).unwrap();
        let pt = k.world_point(fr.body, &fr.local.translation.vector);
        let e = p1 - pt;
        if e.norm() < 1e-14 {
            break;
        }
        let j = k.point_jacobian(m, fr.body, &pt);
        let ja = DMatrix::<f64>::from_fn(3, 7, |r, c| j[(r, ff.arm_speeds[1] + c)]);
        let dq = ja.pseudo_inverse(1e-12).unwrap() * DVector::from_column_slice(e.as_slice());
        for c in 0..7 {
            s.q[ff.arm_speeds[1] + c] += dq[c];
        }
    }
    let cut = SpatialCut {
        object_frame: cup1,
        tip: ff.tips[1],
        first_grasp: cup0,
        rigid: !spherical_first,
    };
    (ff, s, passive, cut)
}

fn check_closed_chain(spherical: bool) -> (f64, f64, f64) {
    let (ff, s0, passive, cut) = holding(spherical);
    let m = &ff.model;
    let closure = if cut.rigid {
        SpatialObjective::RigidClosure(cut.object_frame, cut.tip)
    } else {
        SpatialObjective::SphericalClosure(cut.object_frame, cut.tip)
    };
    let (worst_res, worst_sq, worst_u) = (Worst::default(), Worst::default(), Worst::default());
    runner(16, if spherical { 9 } else { 8 })
        .run(&vec(0.0f64..1.0, 96), |unit| {
            let mut d = Draws::new(&unit);
            let mut s = s0;
            // Speeds on the closure's tangent: u projected as u̇ is (b = 0 for velocities).
            let mut u = V::zeros();
            for i in 0..m.dofs() {
                u[i] = d.next(-0.3, 0.3);
            }
            let k0 = SpatialKinematics::new(m, &s);
            let js = spatial_augmented_jacobian(m, &k0, &[closure]).unwrap();
            let jc = DMatrix::<f64>::from_fn(closure.rows(), m.dofs(), |r, c| js.j[(r, c)]);
            let uu = DVector::<f64>::from_fn(m.dofs(), |i, _| u[i]);
            let fix = jc.clone().pseudo_inverse(1e-12).unwrap() * (&jc * &uu);
            for i in 0..m.dofs() {
                s.u[i] = u[i] - fix[i];
            }
            let k = SpatialKinematics::new(m, &s);
            // Accelerations the chain can have: from random active torques (passive ones zero)
            // through the constrained forward dynamics. (With spherical grasps at both ends the
            // object's spin about the grasp line is not commanded but follows from the rest.)
            let mut tau0 = V::zeros();
            for i in 0..m.dofs() {
                tau0[i] = d.next(-5.0, 5.0);
            }
            for &p in &passive[..if spherical { 3 } else { 0 }] {
                tau0[p] = 0.0;
            }
            let (ud0, _) = constrained_forward(m, &k, &tau0, closure);
            let udot = V::from_fn(|i, _| if i < m.dofs() { ud0[i] } else { 0.0 });
            let residual = spatial_augmented_jacobian(m, &k, &[closure])
                .unwrap()
                .evaluate(&udot);
            for r in 0..closure.rows() {
                worst_res.see(residual[r].abs());
            }
            let squeeze = d.next(5.0, 40.0);
            let thrust = [ExternalWrench {
                body: 0,
                point: k.origin[0] + Vector3::new(-0.5, 0.2, 0.1),
                force: Vector3::new(d.next(-5.0, 5.0), d.next(-5.0, 5.0), d.next(-5.0, 5.0)),
                torque: Vector3::zeros(),
            }];
            let split = spatial_closed_chain(
                m,
                &k,
                &udot,
                &thrust,
                &cut,
                &passive[..if spherical { 3 } else { 0 }],
                squeeze,
            )
            .unwrap();
            assert!((split.internal_force - squeeze).abs() < 1e-12 * squeeze);
            let tscale = split.dynamics.tau.amax().max(1.0);
            assert!(
                split.passive_residual < 1e-10 * tscale,
                "passive {:e}",
                split.passive_residual
            );
            // Apply the torques (and, on the base, what the recursion says the base still needs
            // besides the thrust) in the constrained forward dynamics: u̇ and λ must come back.
            let (ud, lambda) = {
                // Forward dynamics has the thrust as a load: τ + Q_thrust.
                let q = dynamics::spatial::spatial_generalized_loads(m, &k, &thrust);
                constrained_forward(m, &k, &(split.dynamics.tau + q), closure)
            };
            for i in 0..m.dofs() {
                worst_u.see((ud[i] - udot[i]).abs() / udot.amax().max(1.0));
            }
            let force = if cut.rigid {
                Vector3::new(lambda[3], lambda[4], lambda[5])
            } else {
                Vector3::new(lambda[0], lambda[1], lambda[2])
            };
            let sq = force.dot(&split.grasp_line);
            worst_sq.see((sq - squeeze).abs());
            assert!((sq - squeeze).abs() < 1e-9, "squeeze {sq} vs {squeeze}");
            assert!(
                (force - split.cut_force).amax() < 1e-9,
                "{force:?} vs {:?}",
                split.cut_force
            );
            Ok(())
        })
        .unwrap();
    let (r, q, u) = (worst_res.get(), worst_sq.get(), worst_u.get());
    assert!(r <= 1e-12, "closure residual {r:e}");
    assert!(u < 1e-9, "u̇ back to {u:e}");
    (r, q, u)
}

#[test]
fn rigid_grasp_split_meets_the_squeeze_in_the_constrained_dynamics() {
    let (r, s, u) = check_closed_chain(false);
    println!("rigid grasp: closure residual {r:.2e} m/s², squeeze error {s:.2e} N, u̇ {u:.2e}");
}

#[test]
fn spherical_grasp_split_frees_the_passive_joints_and_meets_the_squeeze() {
    let (r, s, u) = check_closed_chain(true);
    println!("spherical grasp: closure residual {r:.2e} m/s², squeeze error {s:.2e} N, u̇ {u:.2e}");
}

/// Thrust: with a base wrench commanded, the momentum rows' targets come from it, and the
/// recursion's base wrench equals it.
#[test]
fn thrusters_held_base_wrench_equals_the_momentum_targets() {
    let ff = DualArmFreeFlyer::new().unwrap();
    let m = &ff.model;
    let mut s = DualArmFreeFlyer::bent();
    let mut d_unit = [0.0; 64];
    for (i, v) in d_unit.iter_mut().enumerate() {
        *v = (i as f64 * 0.754_877_666) % 1.0;
    }
    let mut d = Draws::new(&d_unit);
    let _ = random_motion(m, &mut s, &mut d);
    let k = SpatialKinematics::new(m, &s);
    let jet = ExternalWrench {
        body: 0,
        point: k.world_point(0, &Vector3::new(-0.5, 0.4, 0.3)),
        force: Vector3::new(2.0, -1.0, 0.5),
        torque: Vector3::new(0.1, 0.0, -0.2),
    };
    let (lf, hm) = spatial_momentum_rates(&k.system_com, &[jet]);
    let objectives = [
        SpatialObjective::FrameAcceleration(ff.tips[0]),
        SpatialObjective::FrameAcceleration(ff.tips[1]),
        SpatialObjective::LinearMomentumRate,
        SpatialObjective::AngularMomentumRate,
        SpatialObjective::SpeedRate(ff.arm_speeds[0] + 2),
        SpatialObjective::SpeedRate(ff.arm_speeds[1] + 2),
    ];
    let js = spatial_augmented_jacobian(m, &k, &objectives).unwrap();
    let mut target = V::zeros();
    for a in 0..3 {
        target[12 + a] = lf[a];
        target[15 + a] = hm[a];
    }
    let udot = js.solve(&target).unwrap();
    // Without the jet in the recursion, the base needs exactly the jet's wrench.
    let id = dynamics::spatial::spatial_inverse_dynamics(m, &k, &udot, &[]);
    let (f, mo) = id.base_wrench();
    let m_jet = jet.torque + (jet.point - k.origin[0]).cross(&jet.force);
    assert!((f - jet.force).amax() < 1e-10, "{f:?}");
    assert!((mo - m_jet).amax() < 1e-10, "{mo:?} vs {m_jet:?}");
    // Damped least squares with a small damping agrees with the exact solve here.
    let damped = js.solve_damped(&target, 1e-7).unwrap();
    assert!((damped - udot).amax() < 1e-6 * udot.amax().max(1.0));
    assert!(js.rcond() > 1e-6);
}
