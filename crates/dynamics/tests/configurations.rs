//! The paper's configurations: thrusters on the momentum rows, the closed chain with squeeze,
//! and singular poses.

mod common;

use common::*;
use dynamics::arl::{ArlParams, ArlRobot, Configuration};
use dynamics::inverse::closed_chain_inverse_dynamics;
use dynamics::jacobian::AugmentedJacobian;
use dynamics::mass_matrix::{bias_forces, forward_dynamics, mass_matrix};
use dynamics::model::BaseJoint;
use dynamics::rows::{ExternalLoad, Objective, generalized_loads, momentum_rates};
use dynamics::{Kinematics, SolveError, Vector2, inverse_dynamics};
use proptest::collection::vec;
use proptest::prop_assert;

fn jets(robot: &ArlRobot, k: &Kinematics<8>, d: &mut Draws) -> [ExternalLoad; 3] {
    core::array::from_fn(|i| {
        let jet = robot.thrusters[(i * 3 + (d.next(0.0, 2.0) as usize)) % 8];
        let a = d.next(-3.2, 3.2);
        ExternalLoad::at_point(&robot.model, k, jet, Vector2::new(a.cos(), a.sin())).unwrap()
    })
}

#[test]
fn thruster_forces_drive_the_momentum_rates() {
    let worst = std::cell::Cell::new(0.0f64);
    runner(128, 0x7E7)
        .run(&vec(0.0..1.0f64, 48), |unit| {
            let mut d = Draws::new(&unit);
            let mut robot = arl();
            if d.next(0.0, 1.0) < 0.5 {
                robot.grasp(0, 0, &object()).unwrap();
            }
            let m = &robot.model;
            let n = m.dofs();
            let q: Arl = random_vec(n, 1.2, &mut d);
            let u: Arl = random_vec(n, 1.0, &mut d);
            let mut tau: Arl = random_vec(n, 2.0, &mut d);
            tau[0] = 0.0;
            tau[1] = 0.0;
            tau[2] = 0.0;
            let k = Kinematics::new(m, &q, &u);
            let mut loads = jets(&robot, &k, &mut d);
            loads[2].torque = d.next(-0.5, 0.5);
            let udot = forward_dynamics(m, &k, &tau, &loads).unwrap();
            let js = AugmentedJacobian::assemble(
                m,
                &k,
                &[
                    Objective::LinearMomentumRate,
                    Objective::AngularMomentumRate,
                ],
            )
            .unwrap();
            let rates = js.evaluate(&udot);
            // L̇ = Σ F, Ḣ = Σ T + Σ (r − r_cm) × F, summed here by hand.
            let mut f = Vector2::zeros();
            let mut hdot = 0.0;
            for e in &loads {
                f += e.force;
                let r = e.point - k.system_com;
                hdot += e.torque + r.x * e.force.y - r.y * e.force.x;
            }
            let (l_target, h_target) = momentum_rates(&k, &loads);
            let e = (rates[0] - f.x)
                .abs()
                .max((rates[1] - f.y).abs())
                .max((rates[2] - hdot).abs());
            worst.set(worst.get().max(e));
            prop_assert!(e <= 1e-10, "momentum rates off by {e:e}");
            prop_assert!((l_target - f).norm() < 1e-14 && (h_target - hdot).abs() < 1e-14);
            Ok(())
        })
        .unwrap();
    println!("L̇ = ΣF, Ḣ = ΣT + Σr×F: worst error {:.2e}", worst.get());
}

/// Joint angles of a 2-link arm whose shoulder (at `shoulder`, ray angle `ray`) puts its tip at
/// `target`, elbow bent by `sign`.
fn two_link_ik(
    shoulder: Vector2<f64>,
    ray: f64,
    l1: f64,
    l2: f64,
    target: Vector2<f64>,
    sign: f64,
) -> (f64, f64) {
    let d = target - shoulder;
    let c2 = ((d.norm_squared() - l1 * l1 - l2 * l2) / (2.0 * l1 * l2)).clamp(-1.0, 1.0);
    let qe = sign * c2.acos();
    let phi = d.y.atan2(d.x) - (l2 * qe.sin()).atan2(l1 + l2 * qe.cos());
    (phi - ray, qe)
}

/// Arm 0 holds cup 0, arm 1 holds cup 1: a consistent closed pose and closure-respecting speeds.
fn closed_chain_state(d: &mut Draws) -> (ArlRobot, Arl, Arl) {
    let mut robot = arl();
    robot.grasp(0, 0, &object()).unwrap();
    robot.close_chain().unwrap();
    let p = ArlParams::representative();
    let theta = d.next(-0.5, 0.5);
    let base = Vector2::new(d.next(1.0, 1.5), d.next(1.5, 2.0));
    let rot = |v: Vector2<f64>| {
        Vector2::new(
            theta.cos() * v.x - theta.sin() * v.y,
            theta.sin() * v.x + theta.cos() * v.y,
        )
    };
    // Object across the front of the base, cup 0 up (+y in the base frame), cup 1 down.
    let cup0 = base + rot(Vector2::new(d.next(0.50, 0.58), d.next(0.10, 0.16)));
    let heading = theta - core::f64::consts::FRAC_PI_2 + d.next(-0.2, 0.2);
    let cup1 = cup0 + Vector2::new(heading.cos(), heading.sin()) * 0.3;
    let mut q = Arl::zeros();
    q[0] = base.x;
    q[1] = base.y;
    q[2] = theta;
    for (arm, target, sign) in [(0, cup0, 1.0), (1, cup1, -1.0)] {
        let a = &p.arms[arm];
        let (qs, qe) = two_link_ik(
            base + rot(a.mount),
            theta + a.mount_angle,
            a.links[0].length,
            a.links[1].length,
            target,
            sign,
        );
        q[3 + 2 * arm] = qs;
        q[4 + 2 * arm] = qe;
    }
    // Object angle relative to arm 0's elbow link.
    q[7] = heading - (theta + p.arms[0].mount_angle + q[3] + q[4]);
    let n = robot.model.dofs();
    let mut u: Arl = random_vec(n, 0.5, d);
    // Project the speeds onto the closure's null space: u ← u − Jᶜᵀ (Jᶜ Jᶜᵀ)⁻¹ Jᶜ u.
    let cut = robot.chain_cut().unwrap();
    let k = Kinematics::new(&robot.model, &q, &u);
    let jc = AugmentedJacobian::assemble(
        &robot.model,
        &k,
        &[Objective::PinClosure(cut.tip, cut.object_cup)],
    )
    .unwrap();
    let jcu = jc.evaluate(&u) - jc.bias;
    let mut g = nalgebra::Matrix2::zeros();
    for a in 0..2 {
        for b in 0..2 {
            g[(a, b)] = (0..n).map(|c| jc.j[(a, c)] * jc.j[(b, c)]).sum();
        }
    }
    let y = g.try_inverse().unwrap() * nalgebra::Vector2::new(jcu[0], jcu[1]);
    for c in 0..n {
        u[c] -= jc.j[(0, c)] * y[0] + jc.j[(1, c)] * y[1];
    }
    (robot, q, u)
}

#[test]
fn closed_chain_squeeze_split() {
    let worst = std::cell::Cell::new([0.0f64; 4]);
    runner(64, 0xC10)
        .run(&vec(0.0..1.0f64, 48), |unit| {
            let mut d = Draws::new(&unit);
            let (robot, q, u) = closed_chain_state(&mut d);
            let m = &robot.model;
            let n = m.dofs();
            assert_eq!(n, 8);
            assert_eq!(
                robot.configuration(),
                Configuration::TwoArmHolding { first: 0 }
            );
            let k = Kinematics::new(m, &q, &u);
            let cut = robot.chain_cut().unwrap();
            let gap = k.point_position(m, cut.tip).unwrap()
                - k.point_position(m, cut.object_cup).unwrap();
            prop_assert!(
                gap.norm() < 1e-12,
                "pose closes the chain: gap {}",
                gap.norm()
            );
            let loads = jets(&robot, &k, &mut d);
            let (l_dot, h_dot) = momentum_rates(&k, &loads);
            let objectives = robot.objectives();
            let js = AugmentedJacobian::assemble(m, &k, objectives.as_slice()).unwrap();
            // Rows: object point (2), object angle (1), L̇ (2), Ḣ (1), closure (2).
            let mut targets = Arl::zeros();
            targets[0] = d.next(-0.2, 0.2);
            targets[1] = d.next(-0.2, 0.2);
            targets[2] = d.next(-0.5, 0.5);
            targets[3] = l_dot.x;
            targets[4] = l_dot.y;
            targets[5] = h_dot;
            let udot = js.solve(&targets).unwrap();
            let achieved = js.evaluate(&udot);
            let closure = achieved[6].abs().max(achieved[7].abs());
            let squeeze = d.next(0.0, 20.0);
            let cc = closed_chain_inverse_dynamics(m, &k, &udot, &loads, &cut, squeeze).unwrap();
            let scale = cc.dynamics.tau.norm().max(1.0);
            let passive = cc.passive_torque.abs() / scale;
            let internal = (cc.internal_force - squeeze).abs() / squeeze.max(1.0);
            // Independent check through the mass-matrix method: with the recursion's actuator torques
            // (arm joints only), M u̇ + C − Q_ext − τ must be exactly the cut force's generalized
            // force (J_cup − J_tip)ᵀ λ. Solve that for λ by least squares and compare.
            let mm = mass_matrix(m, &k);
            let mut r = bias_forces(m, &k) - generalized_loads(m, &k, &loads);
            for a in 0..n {
                for b in 0..n {
                    r[a] += mm[(a, b)] * udot[b];
                }
            }
            for j in 3..7 {
                r[j] -= cc.dynamics.tau[j];
            }
            let jcut = AugmentedJacobian::assemble(
                m,
                &k,
                &[Objective::PinClosure(cut.object_cup, cut.tip)],
            )
            .unwrap();
            let mut ata = nalgebra::Matrix2::zeros();
            let mut atb = nalgebra::Vector2::zeros();
            for c in 0..n {
                let col = nalgebra::Vector2::new(jcut.j[(0, c)], jcut.j[(1, c)]);
                ata += col * col.transpose();
                atb += col * r[c];
            }
            let lambda = ata.try_inverse().unwrap() * atb;
            let mut resid = 0.0f64;
            for c in 0..n {
                resid = resid
                    .max((r[c] - jcut.j[(0, c)] * lambda[0] - jcut.j[(1, c)] * lambda[1]).abs());
            }
            let lam = Vector2::new(lambda[0], lambda[1]);
            let lambda_err = (lam - cc.cut_force).norm() / cc.cut_force.norm().max(1.0);
            let along = lam.dot(&cc.grasp_line);
            let along_err = (along - squeeze).abs() / squeeze.max(1.0);
            let base = {
                let (f, mz) = cc.dynamics.base_residual();
                f.norm().max(mz.abs()) / scale
            };
            let w = worst.get();
            worst.set([
                w[0].max(passive),
                w[1].max(internal.max(along_err)),
                w[2].max(closure),
                w[3].max(lambda_err.max(resid / scale).max(base)),
            ]);
            prop_assert!(passive <= 1e-10, "passive pin torque {passive:e}");
            prop_assert!(
                internal <= 1e-10 && along_err <= 1e-10,
                "squeeze {internal:e} {along_err:e}"
            );
            prop_assert!(closure <= 1e-10, "closure acceleration {closure:e}");
            prop_assert!(
                lambda_err <= 1e-9 && resid <= 1e-9 * scale,
                "mass-matrix check {lambda_err:e} {resid:e}"
            );
            prop_assert!(base <= 1e-9, "base residual {base:e}");
            // The grasp line runs from the cut cup towards the first grasp.
            let ab = k.origin[cut.passive_body] - k.point_position(m, cut.object_cup).unwrap();
            prop_assert!((ab.normalize() - cc.grasp_line).norm() < 1e-9);
            Ok(())
        })
        .unwrap();
    let w = worst.get();
    println!(
        "closed chain: passive torque {:.1e}, squeeze {:.1e}, closure accel {:.1e} m/s², \
         mass-matrix λ check {:.1e}",
        w[0], w[1], w[2], w[3]
    );
}

#[test]
fn stretched_arm_is_singular_not_nan() {
    let params = ArlParams::representative();
    // Fixed base: the classic kinematic singularity of a 2-link arm at zero elbow angle.
    let fixed = ArlRobot::new(
        &params,
        BaseJoint::Fixed {
            x: 1.0,
            y: 1.0,
            theta: 0.0,
        },
    )
    .unwrap();
    let q = Arl::from_column_slice(&[0.3, 0.0, -0.3, 1.0, 0.0, 0.0, 0.0, 0.0]);
    let u = Arl::from_column_slice(&[0.1, 0.2, -0.1, 0.3, 0.0, 0.0, 0.0, 0.0]);
    let k = Kinematics::new(&fixed.model, &q, &u);
    let js = AugmentedJacobian::assemble(&fixed.model, &k, fixed.objectives().as_slice()).unwrap();
    let targets = Arl::from_column_slice(&[0.1, 0.1, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
    match js.solve(&targets) {
        Err(SolveError::Singular { rcond }) => assert!(rcond < 1e-12, "rcond {rcond:e}"),
        other => panic!("expected a singular error, got {other:?}"),
    }
    let damped = js.solve_damped(&targets, 1e-2).unwrap();
    assert!(damped.iter().all(|v| v.is_finite()));
    // A slightly bent elbow solves, with a poor but finite condition.
    let q_bent = Arl::from_column_slice(&[0.3, 0.05, -0.3, 1.0, 0.0, 0.0, 0.0, 0.0]);
    let k = Kinematics::new(&fixed.model, &q_bent, &u);
    let js = AugmentedJacobian::assemble(&fixed.model, &k, fixed.objectives().as_slice()).unwrap();
    assert!(js.solve(&targets).is_ok());
    let rc = js.rcond();
    assert!(rc > 1e-6 && rc < 0.05, "bent-elbow rcond {rc:e}");

    // Free-flying, arm 1 stretched out. Here J^S is not exactly singular: the base's reaction
    // to the other arm can still move the tip radially, at a high price. The reciprocal
    // condition falls from 1.0e-2 (elbows bent 1 rad) to 7.8e-4; a controller sets its own
    // limit between the two and gets the error with the figure.
    const CONTROL_MIN_RCOND: f64 = 2e-3;
    let robot = arl();
    let bent = Arl::from_column_slice(&[1.0, 1.0, 0.1, 0.3, 1.0, -0.2, -1.0, 0.0]);
    let k = Kinematics::new(&robot.model, &bent, &u);
    let js = AugmentedJacobian::assemble(&robot.model, &k, robot.objectives().as_slice()).unwrap();
    assert!(
        js.solve_with(&targets, CONTROL_MIN_RCOND).is_ok(),
        "rcond {:e}",
        js.rcond()
    );
    let q = Arl::from_column_slice(&[1.0, 1.0, 0.1, 0.3, 1.0, -0.2, 0.0, 0.0]);
    let k = Kinematics::new(&robot.model, &q, &u);
    let js = AugmentedJacobian::assemble(&robot.model, &k, robot.objectives().as_slice()).unwrap();
    let res = js.solve_with(&targets, CONTROL_MIN_RCOND);
    assert!(
        matches!(res, Err(SolveError::Singular { rcond }) if rcond < CONTROL_MIN_RCOND / 2.0),
        "free-flying stretched arm: {res:?}"
    );
    let damped = js.solve_damped(&targets, 1e-2).unwrap();
    let tau = inverse_dynamics(&robot.model, &k, &damped, &[]).tau;
    assert!(tau.iter().all(|v| v.is_finite()));
    // Non-finite targets are refused, not propagated.
    let mut bad = targets;
    bad[0] = f64::NAN;
    assert_eq!(js.solve(&bad), Err(SolveError::NonFinite));
    assert_eq!(js.solve_damped(&targets, 0.0), Err(SolveError::BadDamping));
}

#[test]
fn configurations_switch_at_run_time() {
    let mut robot = arl();
    assert_eq!(robot.configuration(), Configuration::FreeFlying);
    assert_eq!(robot.objectives().rows(), robot.model.dofs());
    robot.grasp(1, 0, &object()).unwrap();
    assert_eq!(
        robot.configuration(),
        Configuration::OneArmHolding { arm: 1 }
    );
    assert_eq!(robot.model.dofs(), 8);
    assert_eq!(robot.objectives().rows(), 8);
    assert!(
        robot.grasp(0, 1, &object()).is_err(),
        "one object at a time"
    );
    robot.close_chain().unwrap();
    assert_eq!(
        robot.configuration(),
        Configuration::TwoArmHolding { first: 1 }
    );
    assert_eq!(robot.objectives().rows(), 8);
    assert!(robot.release().is_err(), "open the chain before letting go");
    robot.open_chain().unwrap();
    robot.release().unwrap();
    assert_eq!(robot.configuration(), Configuration::FreeFlying);
    assert_eq!(robot.model.dofs(), 7);
    // Tips and thrusters keep their ids through the switch.
    assert_eq!(robot.model.point(robot.tips[1]).unwrap().name(), "tip1");
    assert_eq!(
        robot.model.point(robot.thrusters[7]).unwrap().name(),
        "jet7"
    );
    let fixed = ArlRobot::new(
        &ArlParams::representative(),
        BaseJoint::Fixed {
            x: 0.0,
            y: 0.0,
            theta: 0.0,
        },
    )
    .unwrap();
    assert_eq!(fixed.configuration(), Configuration::FixedBase);
    assert_eq!(fixed.objectives().rows(), fixed.model.dofs());
    let mut fixed = fixed;
    assert!(fixed.grasp(0, 0, &object()).is_err());
}
