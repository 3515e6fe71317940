use super::*;
use crate::components::segment::Vector3;
use dynamics::arl::{ArlParams, ObjectParams};
use dynamics::jacobian::BOUND_MARGIN;
use dynamics::mass_matrix::bias_forces;
use dynamics::rows::generalized_loads;
use dynamics::{BaseJoint, Inertial, SMatrix, forward_dynamics, mass_matrix};

fn bar() -> ObjectParams {
    ObjectParams {
        inertial: Inertial {
            mass: 4.0,
            com: Vector2::zeros(),
            inertia: 0.065,
        },
        cups: [Vector2::new(-0.098, 0.146), Vector2::new(0.002, -0.176)],
    }
}

/// The robot in `config` in a general state (nothing aligned, every speed non-zero). The
/// pin angle of a closed chain is the one that closes it (found by Newton on the gap).
fn robot_in(config: Configuration) -> Estimate {
    let mut robot = ArlRobot::new(&ArlParams::representative(), BaseJoint::Free).unwrap();
    let q = V::from_column_slice(&[0.1, -0.2, 0.3, -0.25, -1.1, 0.3, 1.3, 0.4]);
    let u = V::from_column_slice(&[0.01, -0.02, 0.03, 0.2, -0.1, 0.15, 0.05, -0.3]);
    match config {
        Configuration::OneArmHolding { arm } => {
            let puck = ObjectParams {
                cups: [Vector2::new(-0.08, 0.01); 2],
                ..bar()
            };
            robot.grasp(arm, 0, &puck).unwrap();
        }
        Configuration::TwoArmHolding { first } => {
            robot.grasp(first, 0, &bar()).unwrap();
            robot.close_chain().unwrap();
            return closed(robot, q, u);
        }
        _ => {}
    }
    Estimate::at_state(robot, &q, &u)
}

/// Closes the loop: the other arm's two joints put its tip on the cut cup (Newton on the
/// gap, finite-difference Jacobian), and its two rates give the tip the cup's velocity.
fn closed(robot: ArlRobot, mut q: V, mut u: V) -> Estimate {
    let cut = robot.chain_cut().unwrap();
    let other = 1 - robot.first_grasp().unwrap().0;
    let (j0, j1) = (3 + 2 * other, 4 + 2 * other);
    let m = &robot.model;
    let gap = |q: &V, u: &V| {
        let k = Kinematics::new(m, q, u);
        (
            k.point_position(m, cut.tip).unwrap() - k.point_position(m, cut.object_cup).unwrap(),
            k.point_velocity(m, cut.tip).unwrap() - k.point_velocity(m, cut.object_cup).unwrap(),
        )
    };
    // Arms as the laboratory holds a bar, the bar's pin angle turned to put the cut cup
    // nearest the other tip, then the other arm's joints onto it.
    for (j, a) in [-0.2, -1.2, 0.2, 1.2].into_iter().enumerate() {
        q[3 + j] = a;
    }
    let best = (0..720)
        .map(|i| f64::from(i) * core::f64::consts::PI / 360.0)
        .min_by(|a, b| {
            let mut qa = q;
            let mut qb = q;
            qa[OBJECT_COORDINATE] = *a;
            qb[OBJECT_COORDINATE] = *b;
            gap(&qa, &u).0.norm().total_cmp(&gap(&qb, &u).0.norm())
        })
        .unwrap();
    q[OBJECT_COORDINATE] = best;
    for _ in 0..50 {
        let (g, _) = gap(&q, &u);
        if g.norm() < 1e-13 {
            break;
        }
        let h = 1e-7;
        let mut jm = dynamics::SMatrix::<f64, 2, 2>::zeros();
        for (c, j) in [j0, j1].into_iter().enumerate() {
            let mut dq = q;
            dq[j] += h;
            let d = (gap(&dq, &u).0 - g) / h;
            jm[(0, c)] = d.x;
            jm[(1, c)] = d.y;
        }
        let step = jm.lu().solve(&SVector::<f64, 2>::new(-g.x, -g.y)).unwrap();
        q[j0] += step[0];
        q[j1] += step[1];
    }
    // The velocity gap is linear in the two rates.
    let (g0, v0) = gap(&q, &u);
    assert!(g0.norm() < 1e-12, "the loop does not close: {g0:?}");
    let mut jm = dynamics::SMatrix::<f64, 2, 2>::zeros();
    for (c, j) in [j0, j1].into_iter().enumerate() {
        let mut du = u;
        du[j] += 1.0;
        let d = gap(&q, &du).1 - v0;
        jm[(0, c)] = d.x;
        jm[(1, c)] = d.y;
    }
    let step = jm
        .lu()
        .solve(&SVector::<f64, 2>::new(-v0.x, -v0.y))
        .unwrap();
    u[j0] += step[0];
    u[j1] += step[1];
    assert!(gap(&q, &u).1.norm() < 1e-12);
    Estimate::at_state(robot, &q, &u)
}

fn tip_refs() -> References {
    References {
        base: None,
        tips: [
            Some(Ref3 {
                p: Vector3::new(0.75, 0.2, 0.0),
                v: Vector3::new(0.01, -0.02, 0.0),
                a: Vector3::new(0.05, 0.01, 0.0),
            }),
            Some(Ref3 {
                p: Vector3::new(0.5, -0.6, 0.0),
                v: Vector3::new(-0.01, 0.0, 0.0),
                a: Vector3::new(0.0, -0.03, 0.0),
            }),
        ],
        object: None,
    }
}

/// The applied generalized forces: arm torques, nothing on the base's or the pin's
/// coordinates (the hardware has no actuator there).
fn applied(torque: &[f64; JOINT_COUNT]) -> V {
    let mut t = V::zeros();
    for j in 0..JOINT_COUNT {
        t[3 + j] = torque[j];
    }
    t
}

/// The tip accelerations the PD law asks for, computed here from its definition.
fn wanted_tip_accel(est: &Estimate, refs: &References, gains: [(f64, f64); 2]) -> [f64; 4] {
    let mut w = [0.0; 4];
    for a in 0..2 {
        let r = refs.tips[a].unwrap();
        let (tip, tv) = (est.tip(a), est.tip_velocity(a));
        for i in 0..2 {
            w[2 * a + i] = r.a[i] + gains[a].0 * (r.p[i] - tip[i]) + gains[a].1 * (r.v[i] - tv[i]);
        }
    }
    w
}

fn tip_accel_of(est: &Estimate, udot: &V) -> [f64; 4] {
    let r = &est.robot;
    let js = AugmentedJacobian::assemble(
        &r.model,
        &est.kin,
        &[
            Objective::PointAcceleration(r.tips[0]),
            Objective::PointAcceleration(r.tips[1]),
        ],
    )
    .unwrap();
    let a = js.evaluate(udot);
    [a[0], a[1], a[2], a[3]]
}

fn close(a: &[f64], b: &[f64], tol: f64) -> bool {
    let scale = b.iter().fold(0.0f64, |m, x| m.max(x.abs())).max(1e-3);
    a.iter().zip(b).all(|(x, y)| (x - y).abs() <= tol * scale)
}

/// Open chains: the torques alone, with the thrust, give the tips the accelerations the
/// law commands, by the mass-matrix forward dynamics (a second algorithm).
#[test]
fn open_chain_torques_give_the_commanded_tip_accelerations() {
    let est = robot_in(Configuration::FreeFlying);
    let p = Params::new();
    let refs = tip_refs();
    let thrust = Wrench::new(0.6, -0.3, 0.05);
    let out = arm_torques(&est, ArmLaw::Tips, &refs, &thrust, &p);
    assert!(!out.diagnostics.degraded && out.diagnostics.rcond > CONTROL_MIN_RCOND);
    // The figure reported: the exact 1/κ₁ of the J^S flown, or a lower bound on it that clears
    // the limit by the margin.
    let m = &est.robot.model;
    let exact = AugmentedJacobian::assemble(m, &est.kin, est.robot.objectives().as_slice())
        .unwrap()
        .rcond();
    let d = out.diagnostics;
    if d.rcond_exact {
        assert_eq!(d.rcond, exact);
    } else {
        assert!(
            d.rcond <= exact && d.rcond >= BOUND_MARGIN * CONTROL_MIN_RCOND,
            "{d:?} {exact}"
        );
    }
    assert!(
        out.diagnostics.base_residual < 1e-10,
        "{:?}",
        out.diagnostics
    );
    let udot = forward_dynamics(
        m,
        &est.kin,
        &applied(&out.torque),
        &[est.thrust_load(&thrust)],
    )
    .unwrap();
    let g = (p.get(ParamId::TipKp), p.get(ParamId::TipKd));
    let want = wanted_tip_accel(&est, &refs, [g, g]);
    assert!(
        close(&tip_accel_of(&est, &udot), &want, 1e-9),
        "{:?} vs {want:?}",
        tip_accel_of(&est, &udot)
    );
    assert_eq!(
        out.tips_flown,
        Some([refs.tips[0].unwrap(), refs.tips[1].unwrap()])
    );
}

/// One arm holding an object on its free pin: the same, with the pin given nothing.
#[test]
fn one_arm_torques_leave_the_pin_free_and_give_the_commanded_accelerations() {
    for arm in [0, 1] {
        let est = robot_in(Configuration::OneArmHolding { arm });
        let p = Params::new();
        let refs = tip_refs();
        let thrust = Wrench::new(-0.2, 0.5, -0.03);
        let out = arm_torques(&est, ArmLaw::Tips, &refs, &thrust, &p);
        assert!(
            out.diagnostics.passive_torque.abs() < 1e-12,
            "{:?}",
            out.diagnostics
        );
        assert!(out.diagnostics.base_residual < 1e-10);
        let udot = forward_dynamics(
            &est.robot.model,
            &est.kin,
            &applied(&out.torque),
            &[est.thrust_load(&thrust)],
        )
        .unwrap();
        let (kp, kd) = (p.get(ParamId::TipKp), p.get(ParamId::TipKd));
        let soft = (HOLD_STIFFNESS_SCALE * kp, HOLD_DAMPING_SCALE * kd);
        let gains = if arm == 0 {
            [soft, (kp, kd)]
        } else {
            [(kp, kd), soft]
        };
        let want = wanted_tip_accel(&est, &refs, gains);
        assert!(close(&tip_accel_of(&est, &udot), &want, 1e-9), "arm {arm}");
    }
}

/// A limp arm (a dead motor): its joints are sent nothing, and the torques on the other
/// arm, with the thrust, give the other tip the acceleration its law commands by the
/// mass-matrix forward dynamics with the limp joints free; free flying and with the healthy
/// arm holding an object on its pin (which is left free too). Without the passive rows the
/// limp arm's own torques would be needed for that: zeroing them afterwards misses it.
#[test]
fn a_limp_arm_is_sent_nothing_and_the_other_tip_still_gets_its_acceleration() {
    for limp in [0, 1] {
        let healthy = 1 - limp;
        for config in [
            Configuration::FreeFlying,
            Configuration::OneArmHolding { arm: healthy },
        ] {
            let mut est = robot_in(config);
            est.limp[limp] = true;
            let p = Params::new();
            let refs = tip_refs();
            let thrust = Wrench::new(0.3, -0.4, 0.02);
            let out = arm_torques(&est, ArmLaw::Tips, &refs, &thrust, &p);
            assert_eq!(
                (out.torque[2 * limp], out.torque[2 * limp + 1]),
                (0.0, 0.0),
                "{config:?}"
            );
            assert!(out.torque[2 * healthy].abs() > 1e-3, "{:?}", out.torque);
            assert!(out.diagnostics.passive_torque.abs() < 1e-12);
            assert!(
                out.diagnostics.base_residual < 1e-10,
                "{:?}",
                out.diagnostics
            );
            let udot = forward_dynamics(
                &est.robot.model,
                &est.kin,
                &applied(&out.torque),
                &[est.thrust_load(&thrust)],
            )
            .unwrap();
            let (kp, kd) = (p.get(ParamId::TipKp), p.get(ParamId::TipKd));
            let gains = match config {
                Configuration::OneArmHolding { .. } => {
                    (HOLD_STIFFNESS_SCALE * kp, HOLD_DAMPING_SCALE * kd)
                }
                _ => (kp, kd),
            };
            let want = wanted_tip_accel(&est, &refs, [gains; 2]);
            let got = tip_accel_of(&est, &udot);
            let h = 2 * healthy;
            assert!(
                close(&got[h..h + 2], &want[h..h + 2], 1e-9),
                "limp {limp} {config:?}: {got:?} vs {want:?}"
            );
            // The limp tip is not flown: reported where it is.
            let flown = out.tips_flown.unwrap()[limp];
            let tip = est.tip(limp);
            assert_eq!((flown.p[0], flown.p[1]), (tip.x, tip.y));
            // The damping law sends the limp arm nothing either.
            let damp = arm_torques(&est, ArmLaw::Damp, &refs, &thrust, &p);
            assert_eq!(damp.torque[2 * limp..2 * limp + 2], [0.0, 0.0]);
            assert!(damp.torque[2 * healthy] != 0.0);
        }
    }
}

/// A passive coordinate's row — the free pin's, a limp arm's joints' — is the
/// composite-rigid-body M's row and Kane's velocity terms.
#[test]
fn passive_rows_are_the_mass_matrix_rows_and_bias() {
    let est = robot_in(Configuration::OneArmHolding { arm: 0 });
    let robot = &est.robot;
    let m = &robot.model;
    let body = robot.held_object().unwrap().0;
    let mut js =
        AugmentedJacobian::assemble(m, &est.kin, &one_arm_objectives(robot, body)).unwrap();
    let bias = inverse_dynamics(m, &est.kin, &V::zeros(), &[]).tau;
    let mm = mass_matrix(m, &est.kin);
    let c = bias_forces(m, &est.kin);
    let scale = mm.abs().max();
    for (row, coord) in [(FREE_PIN_ROW, OBJECT_COORDINATE), (2, 5), (3, 6)] {
        passive_row(m, &est.kin, &mut js, row, coord, &bias);
        for col in 0..m.dofs() {
            let d = (js.j[(row, col)] - mm[(coord, col)]).abs();
            assert!(d <= 1e-12 * scale, "row {row}, column {col}: {d}");
        }
        let d = (js.bias[row] - c[coord]).abs();
        assert!(d <= 1e-12 * c.abs().max().max(1e-3), "row {row} bias: {d}");
    }
}

/// A row or a coordinate out of range writes nothing (either alone is enough to refuse), so a
/// bad index cannot corrupt the Jacobian or panic.
#[test]
fn passive_row_out_of_range_writes_nothing() {
    let est = robot_in(Configuration::OneArmHolding { arm: 0 });
    let robot = &est.robot;
    let m = &robot.model;
    let body = robot.held_object().unwrap().0;
    let mut js =
        AugmentedJacobian::assemble(m, &est.kin, &one_arm_objectives(robot, body)).unwrap();
    let bias = inverse_dynamics(m, &est.kin, &V::zeros(), &[]).tau;
    let (j, b) = (js.j, js.bias);
    for (row, coord) in [
        (FREE_PIN_ROW, ARL_CAPACITY),
        (ARL_CAPACITY, OBJECT_COORDINATE),
        (ARL_CAPACITY, ARL_CAPACITY),
        (usize::MAX, 0),
    ] {
        passive_row(m, &est.kin, &mut js, row, coord, &bias);
        assert_eq!(js.j, j, "row {row}, coordinate {coord}");
        assert_eq!(js.bias, b, "row {row}, coordinate {coord}");
    }
    // In range, the row is written: the guard is what kept it.
    passive_row(m, &est.kin, &mut js, FREE_PIN_ROW, OBJECT_COORDINATE, &bias);
    assert_ne!(js.j, j);
}

/// Closed chain: the torques, the thrust and the loop's constraint force, solved together
/// from M u̇ + C = τ + Q + J_cᵀ λ and J_c u̇ + b_c = 0 (mass matrix with Lagrange
/// multipliers, independent of the recursion), give the object the commanded acceleration,
/// and the constraint force squeezes it by the commanded amount.
#[test]
fn closed_chain_torques_give_the_commanded_object_motion_and_squeeze() {
    for first in [0, 1] {
        let est = robot_in(Configuration::TwoArmHolding { first });
        let p = Params::new();
        let (pose, rate) = est.object().unwrap();
        let refs = References {
            object: Some(Ref3 {
                p: pose + Vector3::new(0.004, -0.003, 0.02),
                v: rate + Vector3::new(0.01, 0.0, -0.02),
                a: Vector3::new(0.02, -0.01, 0.05),
            }),
            ..References::default()
        };
        let thrust = Wrench::new(0.4, 0.3, -0.02);
        let squeeze = 2.0;
        let out = arm_torques(&est, ArmLaw::Carry { squeeze }, &refs, &thrust, &p);
        assert!(
            (out.diagnostics.internal_force - squeeze).abs() < 1e-9,
            "{:?}",
            out.diagnostics
        );
        assert!(out.diagnostics.passive_torque.abs() < 1e-12);
        let r = &est.robot;
        let m = &r.model;
        let k = &est.kin;
        let n = m.dofs();
        let cut = r.chain_cut().unwrap();
        let jc =
            AugmentedJacobian::assemble(m, k, &[Objective::PinClosure(cut.tip, cut.object_cup)])
                .unwrap();
        let mm = mass_matrix(m, k);
        let rhs_f = applied(&out.torque) + generalized_loads(m, k, &[est.thrust_load(&thrust)])
            - bias_forces(m, k);
        let mut a = SMatrix::<f64, 10, 10>::zeros();
        let mut b = SVector::<f64, 10>::zeros();
        for i in 0..n {
            for j in 0..n {
                a[(i, j)] = mm[(i, j)];
            }
            for c in 0..2 {
                a[(i, n + c)] = -jc.j[(c, i)];
                a[(n + c, i)] = jc.j[(c, i)];
            }
            b[i] = rhs_f[i];
        }
        b[n] = -jc.bias[0];
        b[n + 1] = -jc.bias[1];
        // Eight coordinates with the object, two multipliers.
        assert_eq!(n + 2, 10);
        let sol = a.lu().solve(&b).unwrap();
        let mut udot = V::zeros();
        for i in 0..n {
            udot[i] = sol[i];
        }
        let lambda = Vector2::new(sol[n], sol[n + 1]);
        // Object accelerations against the law's own targets.
        let (body, reference, cups) = r.held_object().unwrap();
        let rows = AugmentedJacobian::assemble(
            m,
            k,
            &[
                Objective::PointAcceleration(reference),
                Objective::BodyAngularAcceleration(body),
            ],
        )
        .unwrap();
        let got = rows.evaluate(&udot);
        let o = refs.object.unwrap();
        let (kp, kd) = (
            HOLD_STIFFNESS_SCALE * p.get(ParamId::TipKp),
            HOLD_DAMPING_SCALE * p.get(ParamId::TipKd),
        );
        let want = [
            o.a[0] + kp * (o.p[0] - pose[0]) + kd * (o.v[0] - rate[0]),
            o.a[1] + kp * (o.p[1] - pose[1]) + kd * (o.v[1] - rate[1]),
            o.a[2] + kp * wrap_angle(o.p[2] - pose[2]) + kd * (o.v[2] - rate[2]),
        ];
        assert!(
            close(&[got[0], got[1], got[2]], &want, 1e-8),
            "first {first}: {got:?} vs {want:?}"
        );
        // The loop's force along the grasp line: J_cᵀλ pushes the tip by λ and the cut cup
        // by −λ; squeezing pushes the cup towards the other grasp.
        let cut_cup = k.point_position(m, cut.object_cup).unwrap();
        let other = k
            .point_position(
                m,
                cups[1 - cups.iter().position(|c| *c == cut.object_cup).unwrap()],
            )
            .unwrap();
        let inward = (other - cut_cup).normalize();
        let squeeze_seen = (-lambda).dot(&inward);
        assert!(
            (squeeze_seen - squeeze).abs() < 1e-8,
            "first {first}: {squeeze_seen}"
        );
    }
}

#[test]
fn the_law_follows_mode_and_configuration() {
    use Configuration::*;
    let two = TwoArmHolding { first: 0 };
    let one = OneArmHolding { arm: 1 };
    assert_eq!(ArmLaw::select(Mode::Safe, two, true, 2.0), ArmLaw::Limp);
    assert_eq!(
        ArmLaw::select(Mode::Idle, FreeFlying, true, 2.0),
        ArmLaw::Damp
    );
    assert_eq!(
        ArmLaw::select(Mode::StationKeep, FreeFlying, false, 2.0),
        ArmLaw::Damp
    );
    for m in [
        Mode::StationKeep,
        Mode::EndpointTrack,
        Mode::Slew,
        Mode::Capture,
        Mode::Release,
    ] {
        assert_eq!(
            ArmLaw::select(m, FreeFlying, true, 2.0),
            ArmLaw::Tips,
            "{m:?}"
        );
        assert_eq!(ArmLaw::select(m, one, true, 2.0), ArmLaw::Tips, "{m:?}");
    }
    assert_eq!(
        ArmLaw::select(Mode::TwoArmCarry, two, true, 2.0),
        ArmLaw::Carry { squeeze: 2.0 }
    );
    assert_eq!(
        ArmLaw::select(Mode::Capture, two, true, 2.0),
        ArmLaw::Carry { squeeze: 0.0 }
    );
    assert_eq!(
        ArmLaw::select(Mode::Release, two, true, 2.0),
        ArmLaw::Carry { squeeze: 0.0 }
    );
    // A carry that lost one grasp holds on with the other arm's pin.
    assert_eq!(
        ArmLaw::select(Mode::TwoArmCarry, one, true, 2.0),
        ArmLaw::Tips
    );
}

/// The base law: a reference at the estimate asks for its feed-forward only; a position
/// error asks m·k_p·e, in the base's frame; a slew flies the centre of mass.
#[test]
fn base_law_is_pd_on_the_reference_point() {
    let est = robot_in(Configuration::FreeFlying);
    let p = Params::new();
    let mut r = BaseReference {
        point: BasePoint::Origin,
        r: Ref3 {
            p: Vector3::from(est.pose),
            v: Vector3::from(est.velocity),
            a: Vector3::new(0.01, -0.02, 0.003),
        },
    };
    let w = base_wrench(&est, &r, &p);
    let f = rotate_by(est.pose[2], &Vector2::new(w.fx, w.fy));
    assert!((f - Vector2::new(0.01, -0.02) * est.total_mass).norm() < 1e-12);
    assert!((w.tz - est.system_inertia() * 0.003).abs() < 1e-12);
    r.r.a = Vector3::zeros();
    r.r.p[0] += 0.01;
    let w = base_wrench(&est, &r, &p);
    let f = rotate_by(est.pose[2], &Vector2::new(w.fx, w.fy));
    let kp = p.get(ParamId::StationKpPos);
    assert!(
        (f - Vector2::new(est.total_mass * kp * 0.01, 0.0)).norm() < 1e-12,
        "{f:?}"
    );
    // The centre of mass: the same reference, the centre of mass's error.
    let c = est.kin.system_com;
    let cv = est.kin.system_com_velocity;
    r.point = BasePoint::CentreOfMass;
    r.r.p = Vector3::new(c.x, c.y, est.pose[2]);
    r.r.v = Vector3::new(cv.x, cv.y, est.velocity[2]);
    let w = base_wrench(&est, &r, &p);
    assert!(
        libm::hypot(w.fx, w.fy) < 1e-12 && w.tz.abs() < 1e-12,
        "{w:?}"
    );
}

/// Holding an object (on one pin or both), the base law is the station law with its
/// stiffnesses scaled and its dampings by their square roots; feed-forward unchanged.
#[test]
fn holding_softens_the_base_law_at_the_same_damping_ratio() {
    let p = Params::new();
    let (kp, kd) = (p.get(ParamId::StationKpPos), p.get(ParamId::StationKdPos));
    let (kpa, kda) = (p.get(ParamId::StationKpAtt), p.get(ParamId::StationKdAtt));
    for config in [
        Configuration::OneArmHolding { arm: 1 },
        Configuration::TwoArmHolding { first: 0 },
    ] {
        let est = robot_in(config);
        let (m, i) = (est.total_mass, est.system_inertia());
        let at = |dp: [f64; 3], dv: [f64; 3], a: [f64; 3]| {
            let r = BaseReference {
                point: BasePoint::Origin,
                r: Ref3 {
                    p: Vector3::from(est.pose) + Vector3::from(dp),
                    v: Vector3::from(est.velocity) + Vector3::from(dv),
                    a: Vector3::from(a),
                },
            };
            let w = base_wrench(&est, &r, &p);
            let f = rotate_by(est.pose[2], &Vector2::new(w.fx, w.fy));
            [f.x, f.y, w.tz]
        };
        let close = |got: [f64; 3], want: [f64; 3]| {
            (0..3).all(|k| (got[k] - want[k]).abs() < 1e-9 * (1.0 + want[k].abs()))
        };
        let ff = at([0.0; 3], [0.0; 3], [0.01, -0.02, 0.003]);
        assert!(
            close(ff, [0.01 * m, -0.02 * m, 0.003 * i]),
            "{config:?} {ff:?}"
        );
        let stiff = at([0.01, 0.0, 0.02], [0.0; 3], [0.0; 3]);
        let want = [
            m * HOLD_POSITION_SCALE * kp * 0.01,
            0.0,
            i * HOLD_ATTITUDE_SCALE * kpa * 0.02,
        ];
        assert!(close(stiff, want), "{config:?} {stiff:?} vs {want:?}");
        let damp = at([0.0; 3], [0.0, 0.004, 0.01], [0.0; 3]);
        let want = [
            0.0,
            m * libm::sqrt(HOLD_POSITION_SCALE) * kd * 0.004,
            i * libm::sqrt(HOLD_ATTITUDE_SCALE) * kda * 0.01,
        ];
        assert!(close(damp, want), "{config:?} {damp:?} vs {want:?}");
        // Softer than station keeping, at the same damping ratio kd / (2√kp).
        assert!(want[1] < m * kd * 0.004);
    }
}
/// The attitude law's gains, one term at a time: a heading error alone asks I·k_pθ·e, a
/// rate error alone I·k_dθ·ė; holding an object they drop by the holding scale and its
/// square root, the damping ratio kept.
#[test]
fn attitude_gains_soften_by_the_holding_scale_one_term_at_a_time() {
    let p = Params::new();
    let (kpa, kda) = (p.get(ParamId::StationKpAtt), p.get(ParamId::StationKdAtt));
    for (config, kp_scale, kd_scale) in [
        (Configuration::FreeFlying, 1.0, 1.0),
        (
            Configuration::OneArmHolding { arm: 0 },
            HOLD_ATTITUDE_SCALE,
            libm::sqrt(HOLD_ATTITUDE_SCALE),
        ),
    ] {
        let est = robot_in(config);
        assert_eq!(est.robot.held_object().is_some(), kp_scale < 1.0);
        let at = Ref3 {
            p: Vector3::from(est.pose),
            v: Vector3::from(est.velocity),
            a: Vector3::zeros(),
        };
        let inertia = est.system_inertia();
        let mut r = BaseReference {
            point: BasePoint::Origin,
            r: at,
        };
        r.r.p[2] += 0.02;
        let w = base_wrench(&est, &r, &p);
        let want = inertia * kp_scale * kpa * 0.02;
        assert!(
            (w.tz - want).abs() < 1e-12 * want.abs().max(1.0),
            "{config:?}: {w:?}"
        );
        assert!(libm::hypot(w.fx, w.fy) < 1e-12);
        r.r = at;
        r.r.v[2] -= 0.03;
        let w = base_wrench(&est, &r, &p);
        let want = -inertia * kd_scale * kda * 0.03;
        assert!(
            (w.tz - want).abs() < 1e-12 * want.abs().max(1.0),
            "{config:?}: {w:?}"
        );
    }
}

/// The position law with every term non-zero on both axes at once: m (a + k_p e + k_d ė),
/// the sum written out per axis, in the table frame.
#[test]
fn position_law_sums_every_term_on_both_axes() {
    let est = robot_in(Configuration::FreeFlying);
    let p = Params::new();
    let (kp, kd) = (p.get(ParamId::StationKpPos), p.get(ParamId::StationKdPos));
    assert!(kp > 0.0 && kd > 0.0);
    let (a, e, ed) = ([0.01, -0.02], [0.03, -0.05], [0.007, 0.011]);
    let r = BaseReference {
        point: BasePoint::Origin,
        r: Ref3 {
            p: Vector3::new(est.pose[0] + e[0], est.pose[1] + e[1], est.pose[2]),
            v: Vector3::new(
                est.velocity[0] + ed[0],
                est.velocity[1] + ed[1],
                est.velocity[2],
            ),
            a: Vector3::new(a[0], a[1], 0.0),
        },
    };
    let w = base_wrench(&est, &r, &p);
    let f = rotate_by(est.pose[2], &Vector2::new(w.fx, w.fy));
    let m = est.total_mass;
    let want = Vector2::new(
        m * (a[0] + kp * e[0] + kd * ed[0]),
        m * (a[1] + kp * e[1] + kd * ed[1]),
    );
    assert!((f - want).norm() < 1e-12 * want.norm(), "{f:?} {want:?}");
    assert!(w.tz.abs() < 1e-12, "{w:?}");
}

/// Idle's law is joint damping alone, 0.3 N·m·s/rad against each joint's rate (the state's
/// joint rates are 0.2, −0.1, 0.15, 0.05 rad/s); Safe's is no torque at all.
#[test]
fn damp_opposes_each_joint_rate_and_limp_is_zero() {
    let est = robot_in(Configuration::FreeFlying);
    let (p, refs, thrust) = (Params::new(), tip_refs(), Wrench::default());
    let out = arm_torques(&est, ArmLaw::Damp, &refs, &thrust, &p);
    let want = [-0.06, 0.03, -0.045, -0.015];
    assert!(close(&out.torque, &want, 1e-12), "{:?}", out.torque);
    assert_eq!(out.tips_flown, None);
    let out = arm_torques(&est, ArmLaw::Limp, &refs, &thrust, &p);
    assert_eq!(out, ArmOutput::default());
}

/// Near a singularity (arm 0's elbow straight, its tip at full reach) the solve falls back
/// to damped least squares and reports the reciprocal condition it measured: positive, below
/// the threshold, not a zero standing in for it.
#[test]
fn a_stretched_arm_degrades_the_solve_and_reports_its_condition() {
    let robot = ArlRobot::new(&ArlParams::representative(), BaseJoint::Free).unwrap();
    let q = V::from_column_slice(&[0.1, -0.2, 0.3, -0.25, 0.0, 0.3, 1.3, 0.4]);
    let u = V::from_column_slice(&[0.01, -0.02, 0.03, 0.2, -0.1, 0.15, 0.05, -0.3]);
    let est = Estimate::at_state(robot, &q, &u);
    let out = arm_torques(
        &est,
        ArmLaw::Tips,
        &tip_refs(),
        &Wrench::default(),
        &Params::new(),
    );
    let d = out.diagnostics;
    assert!(d.degraded, "{d:?}");
    assert!(d.rcond > 0.0 && d.rcond < CONTROL_MIN_RCOND, "{d:?}");
    // Damped: the exact figure decided, and is reported.
    assert!(d.rcond_exact, "{d:?}");
    assert!(out.torque.iter().all(|t| t.is_finite()));
}
