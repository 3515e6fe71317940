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
    /// Reciprocal condition of the last row-equilibrated J^S as its solve decided on it: while
    /// the O(n²) bound clears [`CONTROL_MIN_RCOND`] by 10 %, that proven lower bound on 1/κ₁ (the
    /// exact figure is at least this), otherwise the exact 1/κ₁ (`rcond_exact`). Near the limit,
    /// where it matters, and whenever the solve damps, it is exact; the O(n³) exact figure every
    /// cycle is not paid for a value only read as a margin.
    pub rcond: f64,
    /// `rcond` is the exact 1/κ₁, not the bound.
    pub rcond_exact: bool,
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
    // Built in this frame rather than moved out of a `Result`.
    let mut js = AugmentedJacobian::empty();
    js.assemble_in(m, k, objectives).ok()?;
    if !passive.is_empty() {
        let bias = inverse_dynamics(m, k, &V::zeros(), &[]).tau;
        for &(r, c) in passive {
            passive_row(m, k, &mut js, r, c, &bias);
            if let Some(t) = targets.get_mut(r) {
                *t = 0.0;
            }
        }
    }
    // The decision and u̇ are the exact figure's to the bit; the figure is exact only near the
    // limit (`AugmentedJacobian::solve_with_conditioning`).
    let udot = match js.solve_with_conditioning(targets, CONTROL_MIN_RCOND) {
        Ok((x, c)) => {
            diag.rcond = c.rcond;
            diag.rcond_exact = c.exact;
            diag.degraded = false;
            x
        }
        Err(e) => {
            diag.rcond = match e {
                SolveError::Singular { rcond } => rcond,
                _ => 0.0,
            };
            diag.rcond_exact = true;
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
mod tests;
