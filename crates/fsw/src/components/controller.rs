//! The controller (fast group): computed torque through the augmented Jacobian for the arms
//! (paper §3–4) and a PD law on the base's reference for the thrusters.
//!
//! # Arms
//! Tip (or object) targets a = a_ref + k_p e + k_d ė, the momentum targets L̇ = ΣF and
//! Ḣ = ΣT + Σ r×F from the thrust the valves make in the same cycle, solved through the
//! augmented Jacobian J^S of the model's configuration for u̇; the O(n) recursion then gives the
//! joint torques. The rows by configuration:
//!
//! | configuration | rows of J^S |
//! |---|---|
//! | both arms free | tip 0, tip 1 (4), L̇, Ḣ (3) |
//! | one arm holds an object on its pin | tip 0, tip 1, L̇, Ḣ, and the pin's equation of motion M_pin·u̇ + C_pin = 0 |
//! | both arms hold it (closed chain) | object position and heading (3), L̇, Ḣ, closure at the second grasp (2); the recursion splits the cut force so the passive pin carries no torque and the commanded squeeze acts along the grasp line |
//!
//! An arm FDIR has disabled for a dead motor ([`Estimate::limp`]) is passive: its two tip rows
//! give way to its joints' equations of motion with zero torque (as the free pin's, paper §4),
//! so the other tip and the momenta are solved with the limp arm swinging as the model says it
//! will, and its joints are sent nothing in every law.
//!
//! Near a singularity (reciprocal condition below [`CONTROL_MIN_RCOND`]) the solve falls back to
//! damped least squares and says so; a torque that is not finite is never sent.
//!
//! # Base
//! F = m (a_ref + k_p (p_ref − p) + k_d (v_ref − v)) on the base's origin, or on the system's
//! centre of mass in a slew; T = I (α_ref + k_pθ e_θ + k_dθ (ω_ref − ω)) with I the system's
//! inertia about its centre of mass. Holding an object, the gains drop — position stiffness to
//! a sixteenth, attitude stiffness to a thirty-second, each damping by the square root, which
//! keeps the damping ratio (bandwidths 0.5 and 0.35 rad/s): every pulse of the jets shakes the
//! held object, and the pulses a stiff base law fires on the estimate's vision noise keep it
//! moving relative to the robot. Where the base is while it holds matters less than that.

// Index loops over 2- and 3-vectors read like the equations they implement.
#![allow(clippy::needless_range_loop)]

use dynamics::arl::{ARL_CAPACITY, ArlRobot, Configuration};
use dynamics::inverse::closed_chain_inverse_dynamics;
use dynamics::jacobian::AugmentedJacobian;
use dynamics::rows::Objective;
use dynamics::{
    BodyId, InverseDynamics, Kinematics, SVector, SolveError, Vector2, inverse_dynamics,
    momentum_rates, rotate_by, wrap_angle,
};

use crate::base::hw::JOINT_COUNT;
use crate::components::estimator::{Estimate, OBJECT_COORDINATE};
use crate::components::modes::Mode;
use crate::components::segment::Ref3;
use crate::components::thrusters::Wrench;
use crate::dict::params::{ParamId, Params};

type V = SVector<f64, ARL_CAPACITY>;

/// Reciprocal condition of J^S below which the controller switches to damped least squares.
/// Measured on the ARL model: 1.0e-2 with the elbows bent 1 rad, 7.8e-4 with one arm stretched.
pub const CONTROL_MIN_RCOND: f64 = 2e-3;

/// Damping μ of the fallback solve (relative to the equilibrated rows).
const DLS_DAMPING: f64 = 0.05;

/// Object hold gains (closed chain) and a holding tip's (one arm), relative to the tip gains:
/// the object's speed comes from four noisy joint rates (5 mrad/s each, ≈3.5 mm/s at the
/// object) and the damping term feeds that noise into it.
const HOLD_STIFFNESS_SCALE: f64 = 0.1;
const HOLD_DAMPING_SCALE: f64 = 0.3;

/// Base position and attitude stiffness while holding an object, relative to station keeping
/// (damping by the square root). Over 40 runs of the capture-robustness campaign (the camera
/// twice as noisy, the model 5 % off), the held bar's speed relative to the robot from 33 s on
/// was above 5 mm/s in 33 runs with the attitude at a quarter and the position as in station
/// keeping, in 15 with the position alone at a sixteenth, in 12 with the attitude alone at a
/// thirty-second, in none with both (worst 3.3 mm/s).
const HOLD_POSITION_SCALE: f64 = 1.0 / 16.0;
/// See [`HOLD_POSITION_SCALE`].
const HOLD_ATTITUDE_SCALE: f64 = 1.0 / 32.0;

/// The row of J^S that the free pin's equation takes while one arm holds an object.
const FREE_PIN_ROW: usize = 7;

/// Joint damping while the arms only hold still (N·m·s/rad).
pub const IDLE_DAMPING: f64 = 0.3;

/// Which point the base law flies.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BasePoint {
    /// The base's origin, and its heading.
    Origin,
    /// The system's centre of mass (paper §8: a slew moves it), and the base's heading.
    CentreOfMass,
}

/// The base's reference as flown: which point, and where it should be (table frame).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BaseReference {
    /// The point the reference is for.
    pub point: BasePoint,
    /// Position (m), heading (rad) and their rates.
    pub r: Ref3,
}

/// The references of one fast cycle, sampled from guidance's segments (table frame).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct References {
    /// The base's, when the thrusters fly it.
    pub base: Option<BaseReference>,
    /// Each tip's (θ unused), when tips are flown.
    pub tips: [Option<Ref3>; 2],
    /// The held object's reference point and heading, when both arms carry it.
    pub object: Option<Ref3>,
}

/// What the arms do this cycle.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ArmLaw {
    /// No torque (Safe).
    Limp,
    /// Joint damping only (Idle, or before the estimator's first fix).
    Damp,
    /// Computed torque on both tips, one of them holding an object on its pin if one is held.
    Tips,
    /// Computed torque on the object held by both arms, with this squeeze (N).
    Carry {
        /// Internal force commanded along the grasp line (N, squeezing positive).
        squeeze: f64,
    },
}

impl ArmLaw {
    /// The law for `mode` with the model in `config`. Squeeze only in TwoArmCarry; in Capture
    /// (both seated, the mode change due at the next slow cycle) and Release (until both
    /// plungers are out) a closed chain is just held.
    pub fn select(mode: Mode, config: Configuration, initialized: bool, squeeze: f64) -> Self {
        let closed = matches!(config, Configuration::TwoArmHolding { .. });
        match mode {
            Mode::Safe => ArmLaw::Limp,
            Mode::Idle => ArmLaw::Damp,
            _ if !initialized => ArmLaw::Damp,
            Mode::TwoArmCarry if closed => ArmLaw::Carry { squeeze },
            Mode::Capture | Mode::Release if closed => ArmLaw::Carry { squeeze: 0.0 },
            _ => ArmLaw::Tips,
        }
    }
}

/// What the arm law reports besides its torques.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ArmDiagnostics {
    /// Reciprocal condition of the last J^S.
    pub rcond: f64,
    /// The last solve used damped least squares.
    pub degraded: bool,
    /// Base residual of the recursion: ‖(F, M)‖ (N, N·m), the consistency check.
    pub base_residual: f64,
    /// Internal force along the grasp line the torques command (N, squeezing positive).
    pub internal_force: f64,
    /// Torque left on the passive pin (N·m).
    pub passive_torque: f64,
}

/// Arm torques (N·m) and what came with them.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ArmOutput {
    /// Joint torques (N·m), before the torque limit.
    pub torque: [f64; JOINT_COUNT],
    /// The tips' references flown (Tips law).
    pub tips_flown: Option<[Ref3; 2]>,
    /// The object's reference flown (Carry law).
    pub object_flown: Option<Ref3>,
    /// Diagnostics of the solve.
    pub diagnostics: ArmDiagnostics,
}

/// The base law: the wrench the thrusters are to make (base frame: N, N, N·m).
pub fn base_wrench(est: &Estimate, r: &BaseReference, p: &Params) -> Wrench {
    let k = &est.kin;
    let (kp, kd) = (p.get(ParamId::StationKpPos), p.get(ParamId::StationKdPos));
    let (kpa, kda) = (p.get(ParamId::StationKpAtt), p.get(ParamId::StationKdAtt));
    let (soft, soft_att) = if est.robot.held_object().is_some() {
        (HOLD_POSITION_SCALE, HOLD_ATTITUDE_SCALE)
    } else {
        (1.0, 1.0)
    };
    let (kp, kd) = (soft * kp, libm::sqrt(soft) * kd);
    let (kpa, kda) = (soft_att * kpa, libm::sqrt(soft_att) * kda);
    let (pos, vel) = match r.point {
        BasePoint::Origin => (
            Vector2::new(est.pose[0], est.pose[1]),
            Vector2::new(est.velocity[0], est.velocity[1]),
        ),
        BasePoint::CentreOfMass => (k.system_com, k.system_com_velocity),
    };
    let m = est.total_mass;
    let force = Vector2::new(
        m * (r.r.a[0] + kp * (r.r.p[0] - pos.x) + kd * (r.r.v[0] - vel.x)),
        m * (r.r.a[1] + kp * (r.r.p[1] - pos.y) + kd * (r.r.v[1] - vel.y)),
    );
    let e_theta = wrap_angle(r.r.p[2] - est.pose[2]);
    let tz = est.system_inertia() * (r.r.a[2] + kpa * e_theta + kda * (r.r.v[2] - est.velocity[2]));
    let fb = rotate_by(-est.pose[2], &force);
    Wrench {
        fx: fb.x,
        fy: fb.y,
        tz,
    }
}

/// The arm law of this cycle: torques for `law` on the references `refs`, with the thrust
/// `thrust` (base frame) the valves make this cycle.
pub fn arm_torques(
    est: &Estimate,
    law: ArmLaw,
    refs: &References,
    thrust: &Wrench,
    p: &Params,
) -> ArmOutput {
    let mut out = match law {
        ArmLaw::Limp => ArmOutput::default(),
        ArmLaw::Damp => ArmOutput {
            torque: core::array::from_fn(|j| -IDLE_DAMPING * est.qd[j]),
            ..ArmOutput::default()
        },
        ArmLaw::Tips => tips(est, refs, thrust, p),
        ArmLaw::Carry { squeeze } => carry(est, refs, thrust, p, squeeze),
    };
    for j in 0..JOINT_COUNT {
        if est.limp[j / 2] {
            out.torque[j] = 0.0;
        }
    }
    out
}

/// The reference a limp arm's tip reports: where it is, at rest (it flies none).
fn limp_reference(est: &Estimate, a: usize) -> Ref3 {
    let t = est.tip(a);
    Ref3::at_rest(crate::components::segment::Vector3::new(t.x, t.y, 0.0))
}

/// The reference for tip `a`, or the tip held where it is if guidance gave none.
fn tip_reference(est: &Estimate, refs: &References, a: usize) -> Ref3 {
    refs.tips[a].unwrap_or_else(|| {
        let t = est.tip(a);
        Ref3::at_rest(crate::components::segment::Vector3::new(t.x, t.y, 0.0))
    })
}

/// Both tips (one of them possibly holding an object on its pin).
fn tips(est: &Estimate, refs: &References, thrust: &Wrench, p: &Params) -> ArmOutput {
    let robot = &est.robot;
    let k = &est.kin;
    let held = match robot.configuration() {
        Configuration::OneArmHolding { arm } => robot.held_object().map(|(body, _, _)| (arm, body)),
        _ => None,
    };
    let flown: [Ref3; 2] = core::array::from_fn(|a| {
        if est.limp[a] {
            limp_reference(est, a)
        } else {
            tip_reference(est, refs, a)
        }
    });
    let mut targets = V::zeros();
    for (a, r) in flown.iter().enumerate() {
        // The holding tip is softer: its damping term feeds joint-rate noise (≈3.5 mm/s at
        // the tip) straight into the swing of the object on its pin.
        let (kp, kd) = match held {
            Some((arm, _)) if arm == a => (
                HOLD_STIFFNESS_SCALE * p.get(ParamId::TipKp),
                HOLD_DAMPING_SCALE * p.get(ParamId::TipKd),
            ),
            _ => (p.get(ParamId::TipKp), p.get(ParamId::TipKd)),
        };
        let (tip, tv) = (est.tip(a), est.tip_velocity(a));
        for i in 0..2 {
            targets[2 * a + i] = r.a[i] + kp * (r.p[i] - tip[i]) + kd * (r.v[i] - tv[i]);
        }
    }
    let objectives = robot.objectives();
    let one_arm_rows;
    let rows: &[Objective] = match held {
        Some((_, body)) => {
            one_arm_rows = one_arm_objectives(robot, body);
            &one_arm_rows
        }
        None => objectives.as_slice(),
    };
    let mut out = ArmOutput {
        tips_flown: Some(flown),
        ..ArmOutput::default()
    };
    // (row, coordinate) of each passive equation: the held object's pin, a limp arm's joints
    // in place of its tip's rows.
    let mut passive = [(0, 0); 5];
    let mut n = 0;
    if held.is_some() {
        passive[n] = (FREE_PIN_ROW, OBJECT_COORDINATE);
        n += 1;
    }
    for a in 0..2 {
        if est.limp[a] && n + 2 <= passive.len() {
            passive[n] = (2 * a, 3 + 2 * a);
            passive[n + 1] = (2 * a + 1, 4 + 2 * a);
            n += 2;
        }
    }
    let Some((udot, jet)) = solve_accelerations(
        est,
        k,
        thrust,
        &mut targets,
        4,
        rows,
        &passive[..n],
        &mut out.diagnostics,
    ) else {
        return out;
    };
    let id = inverse_dynamics(&robot.model, k, &udot, &[jet]);
    if held.is_some() {
        out.diagnostics.passive_torque = id.tau[OBJECT_COORDINATE];
    }
    out.torque = joint_torques(&id, &mut out.diagnostics);
    out
}

/// Closed-chain hold or carry (paper §3–4): the object's reference point and heading, momentum
/// rows from this cycle's thrust, the pin closure at the second grasp; the recursion then splits
/// the cut force so the passive grasp pin carries no torque and `squeeze` acts along the grasp
/// line.
fn carry(
    est: &Estimate,
    refs: &References,
    thrust: &Wrench,
    p: &Params,
    squeeze: f64,
) -> ArmOutput {
    let robot = &est.robot;
    let k = &est.kin;
    let mut out = ArmOutput::default();
    let (Some((body, _, _)), Some(cut), Some((pose, rate))) =
        (robot.held_object(), robot.chain_cut(), est.object())
    else {
        return out;
    };
    let r = refs.object.unwrap_or_else(|| Ref3::at_rest(pose));
    out.object_flown = Some(r);
    let kp = HOLD_STIFFNESS_SCALE * p.get(ParamId::TipKp);
    let kd = HOLD_DAMPING_SCALE * p.get(ParamId::TipKd);
    let mut targets = V::zeros();
    for i in 0..2 {
        targets[i] = r.a[i] + kp * (r.p[i] - pose[i]) + kd * (r.v[i] - rate[i]);
    }
    let (Some(&angle), Some(&omega)) = (k.angle.get(body), k.omega.get(body)) else {
        return out;
    };
    targets[2] = r.a[2] + kp * wrap_angle(r.p[2] - angle) + kd * (r.v[2] - omega);
    // Rows 3..6: momentum; rows 6, 7: closure acceleration zero.
    let objectives = robot.objectives();
    let Some((udot, jet)) = solve_accelerations(
        est,
        k,
        thrust,
        &mut targets,
        3,
        objectives.as_slice(),
        &[],
        &mut out.diagnostics,
    ) else {
        return out;
    };
    let squeeze = crate::base::num::clamp(squeeze, 0.0, p.get(ParamId::SqueezeMax));
    let Ok(cc) = closed_chain_inverse_dynamics(&robot.model, k, &udot, &[jet], &cut, squeeze)
    else {
        return out;
    };
    out.diagnostics.internal_force = cc.internal_force;
    out.diagnostics.passive_torque = cc.passive_torque;
    out.torque = joint_torques(&cc.dynamics, &mut out.diagnostics);
    out
}

/// Writes the momentum targets of this cycle's thrust at rows `row..row + 3` (L̇ = ΣF,
/// Ḣ = ΣT + Σ r×F, paper §3), solves the augmented Jacobian of `objectives` for u̇ (damped
/// least squares below [`CONTROL_MIN_RCOND`]), and returns u̇ with the thrust as a load on the
/// base for the recursion. Each `(row, coordinate)` of `passive` replaces that row by the
/// coordinate's equation of motion with zero torque on it (the held object's free pin, a limp
/// arm's joints).
#[allow(clippy::too_many_arguments)]
fn solve_accelerations(
    est: &Estimate,
    k: &Kinematics<ARL_CAPACITY>,
    thrust: &Wrench,
    targets: &mut V,
    row: usize,
    objectives: &[Objective],
    passive: &[(usize, usize)],
    diag: &mut ArmDiagnostics,
) -> Option<(V, dynamics::ExternalLoad)> {
    let jet = est.thrust_load(thrust);
    let (l_dot, h_dot) = momentum_rates(k, &[jet]);
    targets[row] = l_dot.x;
    targets[row + 1] = l_dot.y;
    targets[row + 2] = h_dot;
    let m = &est.robot.model;
    let mut js = AugmentedJacobian::assemble(m, k, objectives).ok()?;
    if !passive.is_empty() {
        let bias = inverse_dynamics(m, k, &V::zeros(), &[]).tau;
        for &(r, c) in passive {
            passive_row(m, k, &mut js, r, c, &bias);
            if let Some(t) = targets.get_mut(r) {
                *t = 0.0;
            }
        }
    }
    let udot = match js.solve_with_rcond(targets, CONTROL_MIN_RCOND) {
        Ok((x, rcond)) => {
            diag.rcond = rcond;
            diag.degraded = false;
            x
        }
        Err(e) => {
            diag.rcond = match e {
                SolveError::Singular { rcond } => rcond,
                _ => 0.0,
            };
            diag.degraded = true;
            js.solve_damped(targets, DLS_DAMPING).ok()?
        }
    };
    Some((udot, jet))
}

/// The arm joints' entries of the recursion's result, with its base residual reported; zero
/// torques rather than a non-finite one.
fn joint_torques(
    id: &InverseDynamics<ARL_CAPACITY>,
    diag: &mut ArmDiagnostics,
) -> [f64; JOINT_COUNT] {
    let (fr, mr) = id.base_residual();
    diag.base_residual = libm::hypot(fr.norm(), mr);
    let tau: [f64; JOINT_COUNT] = core::array::from_fn(|j| id.tau[3 + j]);
    if tau.iter().all(|x| x.is_finite()) {
        tau
    } else {
        [0.0; JOINT_COUNT]
    }
}

/// The rows of one arm holding an object on its pin: both tips (rows 0–3), L̇ and Ḣ (4–6), and
/// at [`FREE_PIN_ROW`] a placeholder whose place [`passive_row`] takes.
fn one_arm_objectives(robot: &ArlRobot, body: BodyId) -> [Objective; 5] {
    [
        Objective::PointAcceleration(robot.tips[0]),
        Objective::PointAcceleration(robot.tips[1]),
        Objective::LinearMomentumRate,
        Objective::AngularMomentumRate,
        Objective::BodyAngularAcceleration(body),
    ]
}

/// Writes at row `row` of J^S the equation of motion of the passive coordinate `coord` (the held
/// object's free pin, paper §4, or a limp arm's joint: no torque on it):
/// τ_c = M_c· u̇ + C_c = 0, with b = C_c. By symmetry of M the row is the column M·e_c, which
/// the O(n) recursion gives as τ(e_c) − τ(0) at the current speeds; τ(0) is C, `bias`. Loads on
/// the base do not reach a joint's or the pin's generalized force, so none are needed here.
fn passive_row(
    m: &dynamics::Model<ARL_CAPACITY>,
    k: &Kinematics<ARL_CAPACITY>,
    js: &mut AugmentedJacobian<ARL_CAPACITY>,
    row: usize,
    coord: usize,
    c: &V,
) {
    // Both come from the model's own coordinates; out of range, nothing is written.
    if coord >= ARL_CAPACITY || row >= ARL_CAPACITY {
        return;
    }
    let mut e = V::zeros();
    e[coord] = 1.0;
    let column = inverse_dynamics(m, k, &e, &[]).tau;
    for i in 0..ARL_CAPACITY {
        js.j[(row, i)] = column[i] - c[i];
    }
    js.bias[row] = c[coord];
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::components::segment::Vector3;
    use dynamics::arl::{ArlParams, ObjectParams};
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
                k.point_position(m, cut.tip).unwrap()
                    - k.point_position(m, cut.object_cup).unwrap(),
                k.point_velocity(m, cut.tip).unwrap()
                    - k.point_velocity(m, cut.object_cup).unwrap(),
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
                w[2 * a + i] =
                    r.a[i] + gains[a].0 * (r.p[i] - tip[i]) + gains[a].1 * (r.v[i] - tv[i]);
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
        assert!(
            out.diagnostics.base_residual < 1e-10,
            "{:?}",
            out.diagnostics
        );
        let m = &est.robot.model;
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
            let jc = AugmentedJacobian::assemble(
                m,
                k,
                &[Objective::PinClosure(cut.tip, cut.object_cup)],
            )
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
        assert!(out.torque.iter().all(|t| t.is_finite()));
    }
}
