//! The estimator and the computed-torque controller of the ARL robot (paper §3–4, §8), plugged
//! into the executive through [`Controller`].
//!
//! # Estimator
//! Joint angles and rates come from the RVDT and analog-rate channels. The base is estimated
//! through the momenta, which the arms cannot change: L and the central H move only with the
//! thrust the flight software itself commanded, so
//! [J^L; J^H]_base v_base = [L; H] − [J^L; J^H]_joints q̇ gives the base velocity every cycle from
//! the joint rates, and the pose is its integral. The vision packets (late, noisy, 30 Hz) correct
//! the pose against the estimate of the instant the image was taken, and the momenta by the
//! velocity that correction implies (a fixed-gain observer). The momentum corrections are the
//! unmodelled force: they give the observed acceleration the thruster monitor compares with the
//! commanded one.
//!
//! # Control
//! Tip targets a = a_ff + k_p e + k_d ė, the momentum targets L̇ = ΣF, Ḣ = ΣT + Σ r×F from the
//! thrust the valves make in the same cycle, solved through the augmented Jacobian for u̇, then
//! the O(n) recursion gives the joint torques. Near a singularity (reciprocal condition below
//! [`CONTROL_MIN_RCOND`]) the solve falls back to damped least squares and says so. The base is
//! held or slewed by a PD law on its pose (station keeping) or on the system centre of mass
//! (slew), whose wrench the thruster allocation turns into valve patterns.

// Index loops over 2- and 3-vectors read like the equations they implement.
#![allow(clippy::needless_range_loop)]

use dynamics::arl::{ARL_CAPACITY, ArlParams, ArlRobot, Configuration, ObjectParams};
use dynamics::inverse::closed_chain_inverse_dynamics;
use dynamics::jacobian::AugmentedJacobian;
use dynamics::rows::Objective;
use dynamics::{BaseJoint, InverseDynamics, Kinematics, SVector, Vector2, inverse_dynamics};

use crate::cmd::ObjectMove;
use crate::exec::{ArmCommand, Controller, EstimatorStatus, FastContext};
use crate::hw::{JOINT_COUNT, MAX_VISION_OBJECTS, Pose2};
use crate::modes::Mode;
use crate::params::ParamId;
use crate::thrusters::Wrench;
use crate::time::Instant;

type V = SVector<f64, ARL_CAPACITY>;

/// Reciprocal condition of J^S below which the controller switches to damped least squares.
/// Measured on the ARL model: 1.0e-2 with the elbows bent 1 rad, 7.8e-4 with one arm stretched.
pub const CONTROL_MIN_RCOND: f64 = 2e-3;

/// Damping μ of the fallback solve (relative to the equilibrated rows).
const DLS_DAMPING: f64 = 0.05;

/// Distance from a tip's held position within which Capture sends it to its cup (m).
const CAPTURE_REACH: f64 = 0.08;

/// Capture extends a gripper when its tip is this close to its cup (m) and moves with it to
/// within this speed (m/s): over the plunger's 0.2 s stroke the tip then stays well inside the
/// cup's 1 cm lead-in.
const GRIP_DISTANCE: f64 = 0.004;
const GRIP_SPEED: f64 = 0.008;

/// Time over which a tip's reference moves from its held position onto its cup once the cup is
/// in reach (s): a step would ask the arm for several N·m.
const CAPTURE_BLEND: f64 = 1.5;

/// Peak acceleration the capture approach plans for (m/s²): a quarter of what the jets give
/// the 50 kg robot, leaving the rest for the feedback (a plan at the jets' limit saturates
/// them for seconds and the base estimate drifts).
const CAPTURE_ACCEL: f64 = 0.04;

/// Shortest capture approach (s).
const CAPTURE_MIN_DURATION: f64 = 2.0;

/// How far the base backs away from a released object (m), and in how long (s).
const RELEASE_BACKOFF: f64 = 0.1;
const RELEASE_TIME: f64 = 4.0;

/// Object hold gains in TwoArmCarry relative to the tip gains.
const CARRY_STIFFNESS_SCALE: f64 = 0.1;
const CARRY_DAMPING_SCALE: f64 = 0.3;
/// Base attitude stiffness while holding an object, relative to station keeping (damping scales by its
/// square root, keeping the damping ratio): every attitude pulse of the jets shakes the held
/// object, and softer attitude control pulses less often.
const CARRY_ATTITUDE_SCALE: f64 = 0.25;

/// Averaging time of the unmodelled-acceleration estimate (s).
const UNMODELLED_TIME: f64 = 1.0;

/// The held object's pin angle among the generalized coordinates: after the base (3) and the
/// four arm joints.
const OBJECT_COORDINATE: usize = 3 + JOINT_COUNT;

/// The row of J^S that the free pin's equation takes while one arm holds an object.
const FREE_PIN_ROW: usize = 7;

/// Past base poses kept for matching late vision packets (one per fast cycle).
const HISTORY: usize = 64;

/// Circles the tips follow in endpoint tracking and, with the base held, in station keeping.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TipCircle {
    /// Radius (m).
    pub radius: f64,
    /// Period of one revolution (s).
    pub period: f64,
    /// Time over which the angular rate ramps up from rest (s).
    pub ramp: f64,
}

/// A centre-of-mass slew.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SlewProfile {
    /// Duration of the minimum-jerk move (s).
    pub duration: f64,
}

/// Fixed settings of the controller.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ControlConfig {
    /// The robot's rigid-body parameters.
    pub model: ArlParams,
    /// Tip circles.
    pub circle: TipCircle,
    /// Slew timing.
    pub slew: SlewProfile,
    /// Vision correction gain on the position, per packet (0..1).
    pub vision_position_gain: f64,
    /// Vision correction gain on the velocity, per packet (0..1).
    pub vision_velocity_gain: f64,
    /// Vision correction gain on the heading, per packet (0..1).
    pub vision_heading_gain: f64,
    /// Vision correction gain on the angular rate, per packet (0..1).
    pub vision_rate_gain: f64,
    /// Joint damping while Idle (N·m·s/rad).
    pub idle_damping: f64,
    /// The object the grippers may close on, if the mission knows it.
    pub object: Option<KnownObject>,
}

/// An object the mission knows: its mass properties and cups in its own frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct KnownObject {
    /// Mass properties and cup positions; with one cup, `cups[1]` repeats `cups[0]`.
    pub params: ObjectParams,
    /// Number of cups (1 or 2): one arm holds a one-cup object, both arms a two-cup one.
    pub cups: usize,
}

impl ControlConfig {
    /// Defaults for `model`: 0.1 m circles in 10 s, 10 s slews, observer gains for 30 Hz vision
    /// with 1 mm and 3 mrad noise.
    pub fn new(model: ArlParams) -> Self {
        Self {
            model,
            circle: TipCircle {
                radius: 0.05,
                period: 10.0,
                ramp: 2.0,
            },
            slew: SlewProfile { duration: 12.0 },
            vision_position_gain: 0.15,
            vision_velocity_gain: 0.02,
            vision_heading_gain: 0.08,
            vision_rate_gain: 0.01,
            idle_damping: 0.3,
            object: None,
        }
    }
}

/// What the controller reports each fast cycle, for telemetry and the ground.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ControlTelemetry {
    /// Estimated base pose (m, m, rad).
    pub base: Pose2,
    /// Estimated base velocity [vx, vy (m/s), ω (rad/s)].
    pub base_velocity: [f64; 3],
    /// Estimated joint angles (rad).
    pub joint_angle: [f64; JOINT_COUNT],
    /// Estimated joint rates (rad/s).
    pub joint_rate: [f64; JOINT_COUNT],
    /// Estimated linear momentum (N·s) and central angular momentum (N·m·s).
    pub momentum: [f64; 3],
    /// Estimated system centre of mass (m).
    pub com: [f64; 2],
    /// Desired tip positions (m), when tips are controlled.
    pub tip_desired: [[f64; 2]; 2],
    /// Estimated tip positions (m).
    pub tip: [[f64; 2]; 2],
    /// Commanded joint torques (N·m).
    pub torque: [f64; JOINT_COUNT],
    /// Reciprocal condition of the last J^S.
    pub rcond: f64,
    /// The last solve used damped least squares.
    pub degraded: bool,
    /// Base residual of the recursion: ‖(F, M)‖ (N, N·m), the consistency check.
    pub base_residual: f64,
    /// Last vision position innovation (m).
    pub innovation: f64,
    /// Observed minus commanded base acceleration (m/s², table frame).
    pub unmodelled_accel: [f64; 2],
    /// Base wrench demanded (base frame).
    pub demand: Wrench,
    /// Tracked objects.
    pub objects: [Option<ObjectTrack>; MAX_VISION_OBJECTS],
    /// Both grippers hold the object: the model is the closed chain.
    pub holding: bool,
    /// Internal force along the grasp line the torques command (N, squeezing positive).
    pub internal_force: f64,
    /// Torque left on the passive grasp pin by the squeeze split (N·m).
    pub passive_torque: f64,
    /// Where the carried object's reference should be now (table frame), while carrying.
    pub object_desired: Option<Pose2>,
}

/// A free object tracked from vision: pose and velocity by a fixed-gain α-β filter whose
/// measurements are carried forward from the instant of their image to now.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ObjectTrack {
    /// Vision id of the object.
    pub id: u8,
    /// Pose now (m, m, rad).
    pub pose: Pose2,
    /// Velocity [vx, vy (m/s), ω (rad/s)].
    pub velocity: [f64; 3],
    /// Time of the last image that saw it.
    pub seen: Instant,
}

/// α-β gains of the object tracker, per vision packet.
const OBJECT_ALPHA: f64 = 0.2;
const OBJECT_BETA: f64 = 0.01;

impl ObjectTrack {
    /// Where a point fixed in the object's frame is now, by the track (table frame, m).
    fn point(&self, local: Vector2<f64>) -> [f64; 2] {
        let r = rot(self.pose.theta, [local.x, local.y]);
        [self.pose.x + r[0], self.pose.y + r[1]]
    }

    fn predict(&mut self, dt: f64) {
        self.pose.x += self.velocity[0] * dt;
        self.pose.y += self.velocity[1] * dt;
        self.pose.theta += self.velocity[2] * dt;
    }

    /// Folds in a sighting taken at `stamp`, `age` seconds before now, `period` after the
    /// previous one.
    fn update(&mut self, z: Pose2, stamp: Instant, age: f64, period: f64) {
        let v = self.velocity;
        // Where the object was when the image was taken, by the track.
        let then = [
            self.pose.x - v[0] * age,
            self.pose.y - v[1] * age,
            self.pose.theta - v[2] * age,
        ];
        let e = [z.x - then[0], z.y - then[1], wrap(z.theta - then[2])];
        self.pose.x += OBJECT_ALPHA * e[0];
        self.pose.y += OBJECT_ALPHA * e[1];
        self.pose.theta += OBJECT_ALPHA * e[2];
        for i in 0..3 {
            self.velocity[i] += OBJECT_BETA * e[i] / period;
        }
        self.seen = stamp;
    }
}

/// The base's approach to a drifting target in Capture (paper §8): a quintic from the pose and
/// velocity at entry, (p0, v0), to the intercept and the target's velocity, (p1, v1), in
/// `duration` s, zero acceleration at both ends.
#[derive(Clone, Copy, Debug, PartialEq)]
struct CapturePlan {
    p0: [f64; 2],
    v0: [f64; 2],
    p1: [f64; 2],
    v1: [f64; 2],
    duration: f64,
}

impl CapturePlan {
    /// Position, velocity and acceleration of the plan `t` s after its start.
    fn at(&self, t: f64) -> ([f64; 2], [f64; 2], [f64; 2]) {
        let d = self.duration;
        let x = (t / d).clamp(0.0, 1.0);
        let (x2, x3) = (x * x, x * x * x);
        let (x4, x5) = (x3 * x, x3 * x2);
        // Cubic-Hermite-like quintic basis: p0, d·v0, p1, d·v1 with zero end accelerations.
        let h = [
            1.0 - 10.0 * x3 + 15.0 * x4 - 6.0 * x5,
            x - 6.0 * x3 + 8.0 * x4 - 3.0 * x5,
            10.0 * x3 - 15.0 * x4 + 6.0 * x5,
            -4.0 * x3 + 7.0 * x4 - 3.0 * x5,
        ];
        let dh = [
            -30.0 * x2 + 60.0 * x3 - 30.0 * x4,
            1.0 - 18.0 * x2 + 32.0 * x3 - 15.0 * x4,
            30.0 * x2 - 60.0 * x3 + 30.0 * x4,
            -12.0 * x2 + 28.0 * x3 - 15.0 * x4,
        ];
        let ddh = [
            -60.0 * x + 180.0 * x2 - 120.0 * x3,
            -36.0 * x + 96.0 * x2 - 60.0 * x3,
            60.0 * x - 180.0 * x2 + 120.0 * x3,
            -24.0 * x + 84.0 * x2 - 60.0 * x3,
        ];
        let (mut p, mut v, mut a) = ([0.0; 2], [0.0; 2], [0.0; 2]);
        for i in 0..2 {
            let k = [self.p0[i], d * self.v0[i], self.p1[i], d * self.v1[i]];
            for j in 0..4 {
                p[i] += h[j] * k[j];
                v[i] += dh[j] * k[j] / d;
                a[i] += ddh[j] * k[j] / (d * d);
            }
        }
        (p, v, a)
    }
}

/// Estimator and controller of the two-armed robot.
pub struct ArlController {
    robot: ArlRobot,
    cfg: ControlConfig,
    total_mass: f64,
    initialized: bool,
    pose: [f64; 3],
    momentum: [f64; 3],
    base_velocity: [f64; 3],
    q: [f64; JOINT_COUNT],
    qd: [f64; JOINT_COUNT],
    history: [(Instant, [f64; 3]); HISTORY],
    history_len: usize,
    history_head: usize,
    vision_seq: Option<u32>,
    vision_stamp: Option<Instant>,
    unmodelled: [f64; 2],
    mode: Mode,
    mode_entry: Instant,
    circle_centre: [[f64; 2]; 2],
    held_tips: [[f64; 2]; 2],
    slew_start: [f64; 2],
    slew_complete: bool,
    /// Object angle relative to arm 0's forearm and its rate, while held (rad, rad/s).
    object_q: f64,
    object_u: f64,
    /// Object reference pose in the base frame (m, m, rad): where it was at entry to
    /// TwoArmCarry, then where the last commanded move started.
    carry_goal: [f64; 3],
    /// The object move being flown from `carry_goal`, and when it was commanded.
    carry_move: Option<(ObjectMove, Instant)>,
    /// The cup each tip goes for in Capture (none: that tip stays held).
    capture_cups: [Option<usize>; 2],
    /// The base's approach in Capture.
    capture_plan: Option<CapturePlan>,
    /// When each tip's cup came within reach in this Capture.
    reach_since: [Option<Instant>; 2],
    /// Grippers Capture has sent down (bit per gripper); they stay down until the mode ends.
    grip_latched: u8,
    /// Base pose at entry to the current mode (m, m, rad).
    entry_pose: [f64; 3],
    /// Unit direction the base backs away along in Release (table frame).
    backoff: [f64; 2],
    /// Kinematics at the current estimate, refreshed when the estimate moves.
    kin: Kinematics<ARL_CAPACITY>,
    /// The momentum rows [J^L; J^H] at the current estimate (J does not depend on the speeds).
    momentum_jacobian: Option<AugmentedJacobian<ARL_CAPACITY>>,
    tlm: ControlTelemetry,
}

/// Why the controller could not be built.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ControlError {
    /// The model rejected the robot parameters.
    Model(dynamics::arl::ArlError),
}

fn wrap(a: f64) -> f64 {
    let two_pi = 2.0 * core::f64::consts::PI;
    let mut x = a % two_pi;
    if x > core::f64::consts::PI {
        x -= two_pi;
    } else if x < -core::f64::consts::PI {
        x += two_pi;
    }
    x
}

fn rot(theta: f64, v: [f64; 2]) -> [f64; 2] {
    let (s, c) = (libm::sin(theta), libm::cos(theta));
    [c * v[0] - s * v[1], s * v[0] + c * v[1]]
}

/// Minimum-jerk blend s(τ) = 10τ³ − 15τ⁴ + 6τ⁵ and its first two derivatives in τ.
fn min_jerk(tau: f64) -> (f64, f64, f64) {
    let t = tau.clamp(0.0, 1.0);
    let (t2, t3) = (t * t, t * t * t);
    (
        10.0 * t3 - 15.0 * t3 * t + 6.0 * t3 * t2,
        30.0 * t2 - 60.0 * t3 + 30.0 * t3 * t,
        60.0 * t - 180.0 * t2 + 120.0 * t3,
    )
}

/// A minimum-jerk move from `start` by `delta` in `duration` s, `t` s after it began: position,
/// velocity and acceleration, each component p = start + s(τ) δ with τ = t / duration.
fn min_jerk_path<const K: usize>(
    start: [f64; K],
    delta: [f64; K],
    duration: f64,
    t: f64,
) -> ([f64; K], [f64; K], [f64; K]) {
    let (s, sd, sdd) = min_jerk(t / duration);
    (
        core::array::from_fn(|i| start[i] + s * delta[i]),
        core::array::from_fn(|i| sd / duration * delta[i]),
        core::array::from_fn(|i| sdd / (duration * duration) * delta[i]),
    )
}

impl ArlController {
    /// A controller for the robot of `cfg`, not yet initialized (it waits for the first vision
    /// packet before it reports a healthy estimate).
    pub fn new(cfg: ControlConfig) -> Result<Self, ControlError> {
        let robot = ArlRobot::new(&cfg.model, BaseJoint::Free).map_err(ControlError::Model)?;
        let total_mass = robot.model.total_mass();
        let kin = Kinematics::new(&robot.model, &V::zeros(), &V::zeros());
        Ok(Self {
            robot,
            cfg,
            total_mass,
            initialized: false,
            pose: [0.0; 3],
            momentum: [0.0; 3],
            base_velocity: [0.0; 3],
            q: [0.0; JOINT_COUNT],
            qd: [0.0; JOINT_COUNT],
            history: [(Instant::EPOCH, [0.0; 3]); HISTORY],
            history_len: 0,
            history_head: 0,
            vision_seq: None,
            vision_stamp: None,
            unmodelled: [0.0; 2],
            mode: Mode::Safe,
            mode_entry: Instant::EPOCH,
            circle_centre: [[0.0; 2]; 2],
            held_tips: [[0.0; 2]; 2],
            slew_start: [0.0; 2],
            slew_complete: false,
            object_q: 0.0,
            object_u: 0.0,
            carry_goal: [0.0; 3],
            carry_move: None,
            capture_cups: [None; 2],
            capture_plan: None,
            grip_latched: 0,
            reach_since: [None; 2],
            entry_pose: [0.0; 3],
            backoff: [0.0; 2],
            kin,
            momentum_jacobian: None,
            tlm: ControlTelemetry::default(),
        })
    }

    /// The latest telemetry.
    pub fn telemetry(&self) -> &ControlTelemetry {
        &self.tlm
    }

    fn state(&self) -> (V, V) {
        let mut q = V::zeros();
        let mut u = V::zeros();
        for i in 0..3 {
            q[i] = self.pose[i];
            u[i] = self.base_velocity[i];
        }
        for j in 0..JOINT_COUNT {
            q[3 + j] = self.q[j];
            u[3 + j] = self.qd[j];
        }
        if self.robot.held_object().is_some() {
            q[OBJECT_COORDINATE] = self.object_q;
            u[OBJECT_COORDINATE] = self.object_u;
        }
        (q, u)
    }

    /// Speeds beyond the base: the joint rates, and the object pin's while it is held.
    fn internal_speeds(&self) -> ([f64; ARL_CAPACITY - 3], usize) {
        let mut s = [0.0; ARL_CAPACITY - 3];
        s[..JOINT_COUNT].copy_from_slice(&self.qd);
        let mut n = JOINT_COUNT;
        if self.robot.held_object().is_some() {
            s[n] = self.object_u;
            n += 1;
        }
        (s, n)
    }

    /// Follows the grippers. On a known two-cup object, both seated make the model the closed
    /// chain (object on the first arm's forearm, loop cut at the other grasp); on a one-cup
    /// object, its gripper seated appends the object to that arm through the pin. When a grasp
    /// lets go, the open chains again. The object's angle and rate come from the two tips it is
    /// pinned to, or for one arm from the vision track.
    fn follow_grasp(&mut self, ctx: &FastContext<'_>) {
        let engaged: [bool; 2] = core::array::from_fn(|g| ctx.sensors.grippers[g].engaged);
        let count = engaged.iter().filter(|&&e| e).count();
        let let_go = match self.robot.configuration() {
            Configuration::TwoArmHolding { .. } => count < 2,
            Configuration::OneArmHolding { arm } => !engaged[arm],
            _ => false,
        };
        if let_go {
            let _ = self.robot.open_chain();
            let _ = self.robot.release();
            self.tlm.holding = false;
            self.refresh();
            if let Some(m) = self.momentum_for(self.base_velocity) {
                self.momentum = m;
            }
            return;
        }
        let Some(object) = self.cfg.object else {
            return;
        };
        match self.robot.configuration() {
            Configuration::FreeFlying if self.initialized => {
                if object.cups >= 2 && count == 2 {
                    let cup0 = self.nearer_cup_to_tip0();
                    if self.robot.grasp(0, cup0, &object.params).is_err()
                        || self.robot.close_chain().is_err()
                    {
                        return;
                    }
                    self.tlm.holding = true;
                    self.object_from_tips(&object.params);
                } else if object.cups == 1 && count == 1 {
                    let arm = usize::from(engaged[1]);
                    if self.robot.grasp(arm, 0, &object.params).is_err() {
                        return;
                    }
                    self.object_from_track(arm);
                } else {
                    return;
                }
                self.refresh();
                // The momenta now count the object, moving with the tips that hold it.
                if let Some(m) = self.momentum_for(self.base_velocity) {
                    self.momentum = m;
                }
                if self.tlm.holding {
                    self.hold_object_here();
                } else {
                    // Hold what was caught where it is: tips and base stay as they are now.
                    self.hold_here();
                }
            }
            Configuration::TwoArmHolding { .. } => {
                self.object_from_tips(&object.params);
                self.refresh();
            }
            Configuration::OneArmHolding { arm } => {
                self.object_from_track(arm);
                self.refresh();
            }
            _ => {}
        }
    }

    /// Tip `a`'s estimated position relative to the base, in the base frame (m).
    fn tip_in_base_frame(&self, a: usize) -> [f64; 2] {
        let tip = self
            .kin
            .point_position(&self.robot.model, self.robot.tips[a])
            .unwrap_or_else(Vector2::zeros);
        rot(-self.pose[2], [tip.x - self.pose[0], tip.y - self.pose[1]])
    }

    /// Object angle (relative to arm `arm`'s forearm) and rate from its vision track.
    fn object_from_track(&mut self, arm: usize) {
        let Some(track) = self.tlm.objects[0] else {
            return;
        };
        let forearm = self.robot.links[arm][1];
        self.object_q = wrap(track.pose.theta - self.kin.angle[forearm]);
        self.object_u = track.velocity[2] - self.kin.omega[forearm];
    }

    /// References from here: both tips held where they are relative to the base, the base held
    /// where it is, no approach under way.
    fn hold_here(&mut self) {
        self.held_tips = core::array::from_fn(|a| self.tip_in_base_frame(a));
        self.reach_since = [None; 2];
        self.capture_plan = None;
        self.entry_pose = self.pose;
    }

    /// Object angle (relative to arm 0's forearm) and rate from the two tip positions.
    fn object_from_tips(&mut self, object: &ObjectParams) {
        let m = &self.robot.model;
        let (Some(t0), Some(t1), Some(v0), Some(v1)) = (
            self.kin.point_position(m, self.robot.tips[0]),
            self.kin.point_position(m, self.robot.tips[1]),
            self.kin.point_velocity(m, self.robot.tips[0]),
            self.kin.point_velocity(m, self.robot.tips[1]),
        ) else {
            return;
        };
        let Some((first_arm, first_cup)) = self.robot.first_grasp() else {
            return;
        };
        let (a, b) = if first_arm == 0 { (t0, t1) } else { (t1, t0) };
        let (va, vb) = if first_arm == 0 { (v0, v1) } else { (v1, v0) };
        let d = b - a;
        let dd = vb - va;
        let c = object.cups[1 - first_cup] - object.cups[first_cup];
        let heading = libm::atan2(d.y, d.x) - libm::atan2(c.y, c.x);
        let omega = (d.x * dd.y - d.y * dd.x) / d.norm_squared().max(1e-9);
        let forearm = self.robot.links[first_arm][1];
        self.object_q = wrap(heading - self.kin.angle[forearm]);
        self.object_u = omega - self.kin.omega[forearm];
    }

    /// Recomputes the kinematics and the momentum rows at the current estimate.
    fn refresh(&mut self) {
        let (q, u) = self.state();
        self.kin = Kinematics::new(&self.robot.model, &q, &u);
        self.momentum_jacobian = AugmentedJacobian::assemble(
            &self.robot.model,
            &self.kin,
            &[
                Objective::LinearMomentumRate,
                Objective::AngularMomentumRate,
            ],
        )
        .ok();
    }

    /// Base velocity from the momenta and the joint rates.
    fn base_velocity_from_momentum(&self) -> Option<[f64; 3]> {
        let js = self.momentum_jacobian.as_ref()?;
        let mut a = dynamics::SMatrix::<f64, 3, 3>::zeros();
        let mut b = SVector::<f64, 3>::zeros();
        let (w, n) = self.internal_speeds();
        for r in 0..3 {
            let mut s = self.momentum[r];
            for j in 0..n {
                s -= js.j[(r, 3 + j)] * w[j];
            }
            b[r] = s;
            for c in 0..3 {
                a[(r, c)] = js.j[(r, c)];
            }
        }
        let v = a.lu().solve(&b)?;
        Some([v[0], v[1], v[2]])
    }

    /// The momenta that make the base move at `v` with the current joint rates.
    fn momentum_for(&self, v: [f64; 3]) -> Option<[f64; 3]> {
        let js = self.momentum_jacobian.as_ref()?;
        let (w, n) = self.internal_speeds();
        let mut m = [0.0; 3];
        for (r, mr) in m.iter_mut().enumerate() {
            for c in 0..3 {
                *mr += js.j[(r, c)] * v[c];
            }
            for j in 0..n {
                *mr += js.j[(r, 3 + j)] * w[j];
            }
        }
        Some(m)
    }

    fn pose_at(&self, t: Instant) -> Option<[f64; 3]> {
        // Newest first; the first entry at or before `t`.
        for k in 0..self.history_len {
            let idx = (self.history_head + HISTORY - 1 - k) % HISTORY;
            if self.history[idx].0 <= t {
                return Some(self.history[idx].1);
            }
        }
        None
    }

    fn record(&mut self, now: Instant) {
        self.history[self.history_head] = (now, self.pose);
        self.history_head = (self.history_head + 1) % HISTORY;
        self.history_len = (self.history_len + 1).min(HISTORY);
    }

    fn shift_history(&mut self, d: [f64; 3]) {
        for h in self.history.iter_mut() {
            for i in 0..3 {
                h.1[i] += d[i];
            }
        }
    }

    fn read_joints(&mut self, ctx: &FastContext<'_>) {
        for j in 0..JOINT_COUNT {
            self.q[j] = ctx.calibration.angle(ctx.sensors.joint_angle_adc[j]);
            self.qd[j] = ctx.calibration.rate(ctx.sensors.joint_rate_adc[j]);
        }
    }

    /// Propagates the base over one cycle with the thrust the valves made.
    fn propagate(&mut self, ctx: &FastContext<'_>) {
        let f = rot(self.pose[2], [ctx.last_thrust.fx, ctx.last_thrust.fy]);
        let r = self.kin.origin[0] - self.kin.system_com;
        let h_dot = ctx.last_thrust.tz + r.x * f[1] - r.y * f[0];
        self.momentum[0] += f[0] * ctx.dt;
        self.momentum[1] += f[1] * ctx.dt;
        self.momentum[2] += h_dot * ctx.dt;
        if let Some(v) = self.base_velocity_from_momentum() {
            self.base_velocity = v;
        }
        for i in 0..3 {
            self.pose[i] += self.base_velocity[i] * ctx.dt;
        }
    }

    /// Folds in a new vision packet, if one arrived.
    fn correct(&mut self, ctx: &FastContext<'_>) {
        let v = &ctx.sensors.vision;
        if self.vision_seq == Some(v.seq) {
            return;
        }
        self.vision_seq = Some(v.seq);
        self.track_objects(ctx);
        let Some(z) = v.base else {
            return;
        };
        if !self.initialized {
            self.pose = [z.x, z.y, z.theta];
            self.refresh();
            self.momentum = self.momentum_for([0.0; 3]).unwrap_or([0.0; 3]);
            self.initialized = true;
            self.vision_stamp = Some(v.stamp);
            self.history_len = 0;
            return;
        }
        let period = match self.vision_stamp {
            Some(t0) if v.stamp > t0 => v.stamp.seconds_since(t0),
            _ => 1.0 / 30.0,
        };
        self.vision_stamp = Some(v.stamp);
        let then = self.pose_at(v.stamp).unwrap_or(self.pose);
        let e = [z.x - then[0], z.y - then[1], wrap(z.theta - then[2])];
        self.tlm.innovation = libm::hypot(e[0], e[1]);
        let c = self.cfg;
        let d = [
            c.vision_position_gain * e[0],
            c.vision_position_gain * e[1],
            c.vision_heading_gain * e[2],
        ];
        for i in 0..3 {
            self.pose[i] += d[i];
        }
        self.shift_history(d);
        let dv = [
            c.vision_velocity_gain * e[0] / period,
            c.vision_velocity_gain * e[1] / period,
            c.vision_rate_gain * e[2] / period,
        ];
        let v_new = [
            self.base_velocity[0] + dv[0],
            self.base_velocity[1] + dv[1],
            self.base_velocity[2] + dv[2],
        ];
        if let Some(m) = self.momentum_for(v_new) {
            // The momentum the corrections add per second is the force nobody commanded. One
            // packet's correction is mostly vision noise (≈0.02 m/s² for 1 mm), so average
            // over UNMODELLED_TIME: noise falls to ≈0.002 m/s², a 1 N jet on 50 kg is 0.02.
            let alpha = (period / UNMODELLED_TIME).min(1.0);
            for i in 0..2 {
                let a = (m[i] - self.momentum[i]) / (self.total_mass * period);
                self.unmodelled[i] += alpha * (a - self.unmodelled[i]);
            }
            self.momentum = m;
            self.base_velocity = v_new;
        }
    }

    /// Folds the packet's object sightings into their tracks.
    fn track_objects(&mut self, ctx: &FastContext<'_>) {
        let v = &ctx.sensors.vision;
        let age = ctx.now.seconds_since(v.stamp);
        let period = match self.vision_stamp {
            Some(t0) if v.stamp > t0 => v.stamp.seconds_since(t0),
            _ => 1.0 / 30.0,
        };
        for seen in v.objects.iter().flatten() {
            let slot = self
                .tlm
                .objects
                .iter()
                .position(|t| t.is_some_and(|t| t.id == seen.id))
                .or_else(|| self.tlm.objects.iter().position(|t| t.is_none()));
            let Some(k) = slot else { continue };
            match &mut self.tlm.objects[k] {
                Some(t) => t.update(seen.pose, v.stamp, age, period),
                empty => {
                    *empty = Some(ObjectTrack {
                        id: seen.id,
                        pose: seen.pose,
                        velocity: [0.0; 3],
                        seen: v.stamp,
                    })
                }
            }
        }
    }

    fn on_mode(&mut self, ctx: &FastContext<'_>, k: &Kinematics<ARL_CAPACITY>) {
        if ctx.mode == self.mode {
            return;
        }
        self.mode = ctx.mode;
        self.mode_entry = ctx.now;
        let r = self.cfg.circle.radius;
        for a in 0..2 {
            let tip = k
                .point_position(&self.robot.model, self.robot.tips[a])
                .unwrap_or_else(Vector2::zeros);
            self.circle_centre[a] = [tip.x - r, tip.y];
            self.held_tips[a] = self.tip_in_base_frame(a);
        }
        self.slew_start = [k.system_com.x, k.system_com.y];
        self.slew_complete = false;
        self.entry_pose = self.pose;
        self.capture_cups = self.capture_pairing();
        self.capture_plan = None;
        self.reach_since = [None; 2];
        if self.mode == Mode::Capture {
            self.capture_plan = self.plan_capture();
        }
        if self.mode == Mode::Release {
            self.backoff = self.backoff_direction();
        }
        self.hold_object_here();
    }

    /// The carry's reference: the held object where it is now, relative to the base (held still
    /// relative to the base, the base's own estimate error cancels), no move under way.
    fn hold_object_here(&mut self) {
        if let Some((body, reference, _)) = self.robot.held_object() {
            let p = self
                .kin
                .point_position(&self.robot.model, reference)
                .unwrap_or_else(Vector2::zeros);
            let rel = rot(-self.pose[2], [p.x - self.pose[0], p.y - self.pose[1]]);
            self.carry_goal = [rel[0], rel[1], wrap(self.kin.angle[body] - self.pose[2])];
            self.carry_move = None;
        }
    }

    /// Away from the object being let go: from its tracked centre to the base, or straight back
    /// along the base's −x (the arms reach along +x) when it is not tracked.
    fn backoff_direction(&self) -> [f64; 2] {
        if let Some(t) = self.tlm.objects[0] {
            let d = [self.pose[0] - t.pose.x, self.pose[1] - t.pose.y];
            let n = libm::hypot(d[0], d[1]);
            if n > 1e-3 {
                return [d[0] / n, d[1] / n];
            }
        }
        rot(self.pose[2], [-1.0, 0.0])
    }

    /// Desired tip position, velocity and acceleration for arm `a` at `t` s into the mode.
    fn circle(&self, a: usize, t: f64) -> ([f64; 2], [f64; 2], [f64; 2]) {
        let c = &self.cfg.circle;
        let w = 2.0 * core::f64::consts::PI / c.period;
        // φ̇ ramps linearly to ω over `ramp` seconds, then holds.
        let (phi, phid, phidd) = if t < c.ramp {
            (w * t * t / (2.0 * c.ramp), w * t / c.ramp, w / c.ramp)
        } else {
            (w * (t - c.ramp / 2.0), w, 0.0)
        };
        let s = if a == 0 { 1.0 } else { -1.0 };
        let (sn, cs) = (libm::sin(phi), libm::cos(phi));
        let r = c.radius;
        let o = self.circle_centre[a];
        let p = [o[0] + r * cs, o[1] + s * r * sn];
        let v = [-r * sn * phid, s * r * cs * phid];
        let acc = [
            -r * (sn * phidd + cs * phid * phid),
            s * r * (cs * phidd - sn * phid * phid),
        ];
        (p, v, acc)
    }

    /// Tip targets for the current mode: (position, velocity, feed-forward acceleration).
    fn tip_targets(&self, now: Instant, t: f64) -> [([f64; 2], [f64; 2], [f64; 2]); 2] {
        core::array::from_fn(
            |a| match (self.mode, self.reach_since[a], self.cup_target(a)) {
                (Mode::EndpointTrack | Mode::StationKeep, _, _) => self.circle(a, t),
                (Mode::Capture, Some(since), Some(cup)) => {
                    // Minimum-jerk blend from the held reference onto the cup.
                    let held = self.held_tip(a);
                    let (s, sd, sdd) = min_jerk(now.seconds_since(since) / CAPTURE_BLEND);
                    let (sd, sdd) = (sd / CAPTURE_BLEND, sdd / (CAPTURE_BLEND * CAPTURE_BLEND));
                    let mut out = ([0.0; 2], [0.0; 2], [0.0; 2]);
                    for i in 0..2 {
                        let d = cup.0[i] - held.0[i];
                        let dv = cup.1[i] - held.1[i];
                        out.0[i] = held.0[i] + s * d;
                        out.1[i] = held.1[i] + s * dv + sd * d;
                        out.2[i] = (1.0 - s) * held.2[i] + s * cup.2[i] + 2.0 * sd * dv + sdd * d;
                    }
                    out
                }
                _ => self.held_tip(a),
            },
        )
    }

    /// Tip `a` held where it was at mode entry in the base frame, following the base's
    /// estimated motion.
    fn held_tip(&self, a: usize) -> ([f64; 2], [f64; 2], [f64; 2]) {
        let off = rot(self.pose[2], self.held_tips[a]);
        let w = self.base_velocity[2];
        (
            [self.pose[0] + off[0], self.pose[1] + off[1]],
            [
                self.base_velocity[0] - w * off[1],
                self.base_velocity[1] + w * off[0],
            ],
            [0.0; 2],
        )
    }

    /// Starts a tip's move onto its cup when the cup comes within [`CAPTURE_REACH`] of where the
    /// tip is held; the move is dropped if the cup gets away to twice that.
    fn follow_reach(&mut self, now: Instant) {
        for a in 0..2 {
            let d = self.cup_distance_from_held(a);
            self.reach_since[a] = match (self.reach_since[a], d) {
                (None, Some(d)) if d <= CAPTURE_REACH => Some(now),
                (Some(t), Some(d)) if d <= 2.0 * CAPTURE_REACH => Some(t),
                _ => None,
            };
        }
    }

    /// The tracked cup that tip `a` is to meet in Capture: position, velocity and the
    /// centripetal acceleration of a point on the drifting object (paper §8: match position
    /// and velocity at the grasp). Tip 0 takes the cup nearer to it at entry.
    fn cup_target(&self, a: usize) -> Option<([f64; 2], [f64; 2], [f64; 2])> {
        let object = self.cfg.object?;
        let track = self.tlm.objects[0]?;
        let c = object.params.cups[self.capture_cups[a]?];
        let r = rot(track.pose.theta, [c.x, c.y]);
        let w = track.velocity[2];
        Some((
            [track.pose.x + r[0], track.pose.y + r[1]],
            [track.velocity[0] - w * r[1], track.velocity[1] + w * r[0]],
            [-w * w * r[0], -w * w * r[1]],
        ))
    }

    /// How far tip `a`'s cup is from where the tip is held (m): the arms reach only for what
    /// the base's approach has brought within a few cm.
    fn cup_distance_from_held(&self, a: usize) -> Option<f64> {
        let (p, _, _) = self.cup_target(a)?;
        let (held, _, _) = self.held_tip(a);
        Some(libm::hypot(p[0] - held[0], p[1] - held[1]))
    }

    /// Which cup of the known object is nearer tip 0, by the vision track.
    fn nearer_cup_to_tip0(&self) -> usize {
        let (Some(object), Some(track), Some(tip)) = (
            self.cfg.object,
            self.tlm.objects[0],
            self.kin
                .point_position(&self.robot.model, self.robot.tips[0]),
        ) else {
            return 0;
        };
        let dist = |c: usize| {
            let cup = track.point(object.params.cups[c]);
            libm::hypot(cup[0] - tip.x, cup[1] - tip.y)
        };
        usize::from(dist(1) < dist(0))
    }

    /// The cup each tip takes in Capture. Two cups: the pairing whose cup-to-cup line points the
    /// way the held tips' line does, so that one translation of the base brings both tips onto
    /// their cups. One cup: the tip held nearer to it; the other stays held.
    fn capture_pairing(&self) -> [Option<usize>; 2] {
        let (Some(object), Some(track)) = (self.cfg.object, self.tlm.objects[0]) else {
            return [None; 2];
        };
        if object.cups < 2 {
            let cup = track.point(object.params.cups[0]);
            let dist = |a: usize| {
                let (p, _, _) = self.held_tip(a);
                libm::hypot(cup[0] - p[0], cup[1] - p[1])
            };
            return if dist(1) < dist(0) {
                [None, Some(0)]
            } else {
                [Some(0), None]
            };
        }
        let tips = rot(
            self.pose[2],
            [
                self.held_tips[1][0] - self.held_tips[0][0],
                self.held_tips[1][1] - self.held_tips[0][1],
            ],
        );
        let d = object.params.cups[1] - object.params.cups[0];
        let cups = rot(track.pose.theta, [d.x, d.y]);
        let c0 = usize::from(tips[0] * cups[0] + tips[1] * cups[1] < 0.0);
        [Some(c0), Some(1 - c0)]
    }

    /// Where the base should be, and how fast it should move, for the tracked cups to sit where
    /// their tips were held at Capture entry (on average over the tips that have a cup), `ahead`
    /// s from now on the target's drift.
    fn intercept(&self, ahead: f64) -> Option<([f64; 2], [f64; 2])> {
        let object = self.cfg.object?;
        let track = self.tlm.objects[0]?;
        let (mut mid, mut held_mid, mut n) = (Vector2::zeros(), [0.0; 2], 0.0);
        for a in 0..2 {
            if let Some(c) = self.capture_cups[a] {
                mid += object.params.cups[c];
                held_mid[0] += self.held_tips[a][0];
                held_mid[1] += self.held_tips[a][1];
                n += 1.0;
            }
        }
        if n == 0.0 {
            return None;
        }
        let mid = mid / n;
        let heading = track.pose.theta + track.velocity[2] * ahead;
        let r = rot(heading, [mid.x, mid.y]);
        let cup_mid = [
            track.pose.x + track.velocity[0] * ahead + r[0],
            track.pose.y + track.velocity[1] * ahead + r[1],
        ];
        let off = rot(self.pose[2], [held_mid[0] / n, held_mid[1] / n]);
        let w = track.velocity[2];
        Some((
            [cup_mid[0] - off[0], cup_mid[1] - off[1]],
            [track.velocity[0] - w * r[1], track.velocity[1] + w * r[0]],
        ))
    }

    /// The approach: its duration from the distance at [`CAPTURE_ACCEL`] (a minimum-jerk move
    /// of length d in T peaks at 5.77 d / T²), aimed at where the target will be by then.
    fn plan_capture(&self) -> Option<CapturePlan> {
        let (p_now, _) = self.intercept(0.0)?;
        let dist = libm::hypot(p_now[0] - self.pose[0], p_now[1] - self.pose[1]);
        let duration = libm::sqrt(5.77 * dist / CAPTURE_ACCEL).max(CAPTURE_MIN_DURATION);
        let (p1, v1) = self.intercept(duration)?;
        Some(CapturePlan {
            p0: [self.pose[0], self.pose[1]],
            v0: [self.base_velocity[0], self.base_velocity[1]],
            p1,
            v1,
            duration,
        })
    }

    /// The base reference in Capture: the planned approach, then the live intercept (position
    /// and velocity matched to the target's track).
    fn capture_reference(
        &self,
        plan: &CapturePlan,
        now: Instant,
    ) -> ([f64; 2], [f64; 2], [f64; 2]) {
        let t = now.seconds_since(self.mode_entry);
        if t >= plan.duration
            && let Some((p, v)) = self.intercept(0.0)
        {
            return (p, v, [0.0; 2]);
        }
        plan.at(t)
    }

    /// Grippers ready to go down in Capture: a tip within [`GRIP_DISTANCE`] of its cup and
    /// moving with it to within [`GRIP_SPEED`] (bit per gripper).
    fn grip_ready(&self) -> u8 {
        let m = &self.robot.model;
        let mut bits = 0;
        for a in 0..2 {
            if self.reach_since[a].is_none() {
                continue;
            }
            let (Some((p, v, _)), Some(tip), Some(tv)) = (
                self.cup_target(a),
                self.kin.point_position(m, self.robot.tips[a]),
                self.kin.point_velocity(m, self.robot.tips[a]),
            ) else {
                continue;
            };
            if libm::hypot(p[0] - tip.x, p[1] - tip.y) < GRIP_DISTANCE
                && libm::hypot(v[0] - tv.x, v[1] - tv.y) < GRIP_SPEED
            {
                bits |= 1 << a;
            }
        }
        bits
    }

    /// Writes the momentum targets of this cycle's thrust at rows `row..row + 3` (L̇ = ΣF,
    /// Ḣ = ΣT + Σ r×F, paper §3), solves the augmented Jacobian of the current configuration
    /// for u̇ (damped least squares below [`CONTROL_MIN_RCOND`]), and returns u̇ with the thrust
    /// as a load on the base for the recursion.
    ///
    /// `objectives` are the rows in order; with `passive` = Some(r), row r (whatever objective
    /// holds its place) is replaced by the held object's free pin: zero torque on it.
    fn solve_accelerations(
        &mut self,
        k: &Kinematics<ARL_CAPACITY>,
        thrust: &Wrench,
        targets: &mut V,
        row: usize,
        objectives: &[Objective],
        passive: Option<usize>,
    ) -> Option<(V, dynamics::ExternalLoad)> {
        let f = rot(self.pose[2], [thrust.fx, thrust.fy]);
        let r = k.origin[0] - k.system_com;
        targets[row] = f[0];
        targets[row + 1] = f[1];
        targets[row + 2] = thrust.tz + r.x * f[1] - r.y * f[0];
        let m = &self.robot.model;
        let mut js = AugmentedJacobian::assemble(m, k, objectives).ok()?;
        if let Some(p) = passive {
            free_pin_row(m, k, &mut js, p);
            targets[p] = 0.0;
        }
        let udot = match js.solve_with_rcond(targets, CONTROL_MIN_RCOND) {
            Ok((x, rcond)) => {
                self.tlm.rcond = rcond;
                self.tlm.degraded = false;
                x
            }
            Err(e) => {
                self.tlm.rcond = match e {
                    dynamics::SolveError::Singular { rcond } => rcond,
                    _ => 0.0,
                };
                self.tlm.degraded = true;
                js.solve_damped(targets, DLS_DAMPING).ok()?
            }
        };
        let jet = dynamics::ExternalLoad {
            body: 0,
            point: k.origin[0],
            force: Vector2::new(f[0], f[1]),
            torque: thrust.tz,
        };
        Some((udot, jet))
    }

    fn computed_torque(
        &mut self,
        ctx: &FastContext<'_>,
        thrust: &Wrench,
        k: &Kinematics<ARL_CAPACITY>,
    ) -> [f64; JOINT_COUNT] {
        let m = &self.robot.model;
        let t = ctx.now.seconds_since(self.mode_entry);
        // One arm holding an object on its pin: both tips, the momenta, and the pin torque-free.
        let held = match self.robot.configuration() {
            Configuration::OneArmHolding { arm } => {
                self.robot.held_object().map(|(body, _, _)| (arm, body))
            }
            _ => None,
        };
        let mut targets = V::zeros();
        let goals = self.tip_targets(ctx.now, t);
        for (a, (p, v, acc)) in goals.iter().enumerate() {
            // The holding tip is softer: its damping term feeds joint-rate noise (≈3.5 mm/s at
            // the tip) straight into the swing of the object on its pin.
            let (kp, kd) = match held {
                Some((arm, _)) if arm == a => (
                    CARRY_STIFFNESS_SCALE * ctx.params.get(ParamId::TipKp),
                    CARRY_DAMPING_SCALE * ctx.params.get(ParamId::TipKd),
                ),
                _ => (
                    ctx.params.get(ParamId::TipKp),
                    ctx.params.get(ParamId::TipKd),
                ),
            };
            let tip = k
                .point_position(m, self.robot.tips[a])
                .unwrap_or_else(Vector2::zeros);
            let tv = k
                .point_velocity(m, self.robot.tips[a])
                .unwrap_or_else(Vector2::zeros);
            self.tlm.tip[a] = [tip.x, tip.y];
            self.tlm.tip_desired[a] = *p;
            for i in 0..2 {
                targets[2 * a + i] = acc[i] + kp * (p[i] - tip[i]) + kd * (v[i] - tv[i]);
            }
        }
        let objectives = self.robot.objectives();
        let one_arm_rows;
        let rows: &[Objective] = match held {
            Some((_, body)) => {
                one_arm_rows = one_arm_objectives(&self.robot, body);
                &one_arm_rows
            }
            None => objectives.as_slice(),
        };
        let passive = held.map(|_| FREE_PIN_ROW);
        let Some((udot, jet)) = self.solve_accelerations(k, thrust, &mut targets, 4, rows, passive)
        else {
            return [0.0; JOINT_COUNT];
        };
        let m = &self.robot.model;
        let id = inverse_dynamics(m, k, &udot, &[jet]);
        if held.is_some() {
            self.tlm.passive_torque = id.tau[OBJECT_COORDINATE];
        }
        self.arm_torques(&id)
    }

    /// The arm joints' entries of the recursion's result, with its base residual reported;
    /// zero torques rather than a non-finite one.
    fn arm_torques(&mut self, id: &InverseDynamics<ARL_CAPACITY>) -> [f64; JOINT_COUNT] {
        let (fr, mr) = id.base_residual();
        self.tlm.base_residual = libm::hypot(fr.norm(), mr);
        let tau: [f64; JOINT_COUNT] = core::array::from_fn(|j| id.tau[3 + j]);
        if tau.iter().all(|x| x.is_finite()) {
            tau
        } else {
            [0.0; JOINT_COUNT]
        }
    }

    /// Closed-chain hold (paper §3–4): the object's reference point and heading held where they
    /// were at entry relative to the base, momentum rows from this cycle's thrust, the pin closure at arm 1's grasp;
    /// the recursion then splits the cut force so the passive grasp pin carries no torque and
    /// the commanded squeeze acts along the grasp line.
    fn carry(
        &mut self,
        ctx: &FastContext<'_>,
        thrust: &Wrench,
        k: &Kinematics<ARL_CAPACITY>,
        squeeze: f64,
    ) -> [f64; JOINT_COUNT] {
        let m = &self.robot.model;
        let (Some((body, reference, _)), Some(cut)) =
            (self.robot.held_object(), self.robot.chain_cut())
        else {
            return [0.0; JOINT_COUNT];
        };
        // Softer than the tips' gains: the object's speed comes from four noisy joint rates
        // (5 mrad/s each, ≈3.5 mm/s at the object) and the damping term feeds that noise back.
        let kp = CARRY_STIFFNESS_SCALE * ctx.params.get(ParamId::TipKp);
        let kd = CARRY_DAMPING_SCALE * ctx.params.get(ParamId::TipKd);
        let p = k
            .point_position(m, reference)
            .unwrap_or_else(Vector2::zeros);
        let v = k
            .point_velocity(m, reference)
            .unwrap_or_else(Vector2::zeros);
        // The goal lives in the base frame (held, or on its commanded path) and moves rigidly
        // with the base: p = r_b + R g, ṗ = v_b + ω × R g + R ġ, feed-forward R g̈.
        let (g, gd, gdd) = self.carry_reference(ctx);
        let off = rot(self.pose[2], [g[0], g[1]]);
        let off_d = rot(self.pose[2], [gd[0], gd[1]]);
        let acc = rot(self.pose[2], [gdd[0], gdd[1]]);
        let w = self.base_velocity[2];
        let goal = [self.pose[0] + off[0], self.pose[1] + off[1]];
        let goal_v = [
            self.base_velocity[0] - w * off[1] + off_d[0],
            self.base_velocity[1] + w * off[0] + off_d[1],
        ];
        self.tlm.object_desired = Some(Pose2 {
            x: goal[0],
            y: goal[1],
            theta: wrap(self.pose[2] + g[2]),
        });
        let mut targets = V::zeros();
        targets[0] = acc[0] + kp * (goal[0] - p.x) + kd * (goal_v[0] - v.x);
        targets[1] = acc[1] + kp * (goal[1] - p.y) + kd * (goal_v[1] - v.y);
        targets[2] = gdd[2]
            + kp * wrap(self.pose[2] + g[2] - k.angle[body])
            + kd * (w + gd[2] - k.omega[body]);
        // Rows 3..6: momentum; rows 6, 7: closure acceleration zero.
        let objectives = self.robot.objectives();
        let Some((udot, jet)) =
            self.solve_accelerations(k, thrust, &mut targets, 3, objectives.as_slice(), None)
        else {
            return [0.0; JOINT_COUNT];
        };
        let m = &self.robot.model;
        let squeeze = squeeze.clamp(0.0, ctx.params.get(ParamId::SqueezeMax));
        let Ok(cc) = closed_chain_inverse_dynamics(m, k, &udot, &[jet], &cut, squeeze) else {
            return [0.0; JOINT_COUNT];
        };
        self.tlm.internal_force = cc.internal_force;
        self.tlm.passive_torque = cc.passive_torque;
        self.arm_torques(&cc.dynamics)
    }

    /// The carried object's reference in the base frame: pose, rate and acceleration (m, rad).
    /// A newly commanded move starts from where the reference is, so moves chain; each runs on
    /// a minimum-jerk profile, s(τ) with τ = t / duration.
    fn carry_reference(&mut self, ctx: &FastContext<'_>) -> ([f64; 3], [f64; 3], [f64; 3]) {
        if let Some((mv, stamp)) = ctx.object_move
            && self.carry_move.is_none_or(|(_, t)| t != stamp)
        {
            if let Some((old, t0)) = self.carry_move {
                let (s, _, _) = min_jerk(ctx.now.seconds_since(t0) / old.duration);
                let d = [old.dx, old.dy, old.dtheta];
                for i in 0..3 {
                    self.carry_goal[i] += s * d[i];
                }
            }
            self.carry_move = Some((mv, stamp));
        }
        let g = self.carry_goal;
        let Some((mv, t0)) = self.carry_move else {
            return (g, [0.0; 3], [0.0; 3]);
        };
        min_jerk_path(
            g,
            [mv.dx, mv.dy, mv.dtheta],
            mv.duration.max(1e-3),
            ctx.now.seconds_since(t0),
        )
    }
}

/// The rows of one arm holding an object on its pin: both tips (rows 0–3), L̇ and Ḣ (4–6), and
/// at [`FREE_PIN_ROW`] a placeholder whose place [`free_pin_row`] takes.
fn one_arm_objectives(robot: &ArlRobot, body: dynamics::BodyId) -> [Objective; 5] {
    [
        Objective::PointAcceleration(robot.tips[0]),
        Objective::PointAcceleration(robot.tips[1]),
        Objective::LinearMomentumRate,
        Objective::AngularMomentumRate,
        Objective::BodyAngularAcceleration(body),
    ]
}

/// Writes at row `row` of J^S the held object's free pin (paper §4: a passive joint carries no
/// torque): τ_pin = M_pin· u̇ + C_pin = 0, with b = C_pin. By symmetry of M the row is the
/// column M·e_pin, which the O(n) recursion gives as τ(e_pin) − τ(0) at the current speeds; τ(0)
/// is C. Loads on the base do not reach the pin's generalized force, so none are needed here.
fn free_pin_row(
    m: &dynamics::Model<ARL_CAPACITY>,
    k: &Kinematics<ARL_CAPACITY>,
    js: &mut AugmentedJacobian<ARL_CAPACITY>,
    row: usize,
) {
    let c = inverse_dynamics(m, k, &V::zeros(), &[]).tau;
    let mut e = V::zeros();
    e[OBJECT_COORDINATE] = 1.0;
    let column = inverse_dynamics(m, k, &e, &[]).tau;
    for i in 0..ARL_CAPACITY {
        js.j[(row, i)] = column[i] - c[i];
    }
    js.bias[row] = c[OBJECT_COORDINATE];
}

impl Controller for ArlController {
    fn estimate(&mut self, ctx: &FastContext<'_>) -> EstimatorStatus {
        self.read_joints(ctx);
        if self.initialized {
            self.refresh();
            self.propagate(ctx);
        }
        for t in self.tlm.objects.iter_mut().flatten() {
            t.predict(ctx.dt);
        }
        self.correct(ctx);
        if self.initialized {
            self.record(ctx.now);
        }
        // The kinematics the base and arm laws of this cycle use.
        self.refresh();
        self.follow_grasp(ctx);
        let k = &self.kin;
        self.tlm.base = Pose2 {
            x: self.pose[0],
            y: self.pose[1],
            theta: self.pose[2],
        };
        self.tlm.base_velocity = self.base_velocity;
        self.tlm.joint_angle = self.q;
        self.tlm.joint_rate = self.qd;
        self.tlm.momentum = self.momentum;
        self.tlm.com = [k.system_com.x, k.system_com.y];
        self.tlm.unmodelled_accel = self.unmodelled;
        let f = rot(self.pose[2], [ctx.last_thrust.fx, ctx.last_thrust.fy]);
        let expected = [f[0] / self.total_mass, f[1] / self.total_mass];
        EstimatorStatus {
            healthy: self.initialized
                && self.tlm.innovation <= ctx.params.get(ParamId::EstimatorInnovationLimit),
            innovation: self.tlm.innovation,
            accel_expected: expected,
            accel_observed: self.initialized.then(|| {
                [
                    expected[0] + self.unmodelled[0],
                    expected[1] + self.unmodelled[1],
                ]
            }),
            target_tracked: self
                .tlm
                .objects
                .iter()
                .flatten()
                .any(|t| ctx.now.seconds_since(t.seen) <= ctx.params.get(ParamId::VisionTimeout)),
            slew_complete: self.slew_complete,
            release_complete: ctx.mode == Mode::Release
                && self.mode == Mode::Release
                && self.robot.held_object().is_none()
                && ctx.now.seconds_since(self.mode_entry) >= RELEASE_TIME,
            base: self.tlm.base,
        }
    }

    fn base_wrench(&mut self, ctx: &FastContext<'_>) -> Wrench {
        let k = self.kin.clone();
        self.on_mode(ctx, &k);
        let p = &ctx.params;
        let goal = ctx.station_point;
        let m = self.total_mass;
        // Rotational inertia the base sees: the system's about its centre of mass.
        let inertia = self
            .momentum_jacobian
            .as_ref()
            .map_or(1.0, |js| js.j[(2, 2)].max(1e-3));
        let (kp, kd) = (p.get(ParamId::StationKpPos), p.get(ParamId::StationKdPos));
        let (kpa, kda) = (p.get(ParamId::StationKpAtt), p.get(ParamId::StationKdAtt));
        let held = self.robot.held_object().is_some();
        let soft = if held { CARRY_ATTITUDE_SCALE } else { 1.0 };
        let (kpa, kda) = (soft * kpa, libm::sqrt(soft) * kda);
        let approach = self
            .capture_plan
            .filter(|_| self.mode == Mode::Capture && !held);
        let t = ctx.now.seconds_since(self.mode_entry);
        let still = |p: [f64; 2]| (p, [0.0; 2], [0.0; 2]);
        let entry = [self.entry_pose[0], self.entry_pose[1]];
        // The reference (position, velocity, acceleration) of the base's reference point, or in
        // a slew of the system centre of mass, and the heading goal.
        let ((pd, vd, ad), heading_goal) = match (self.mode, approach) {
            (Mode::Capture, Some(plan)) => (self.capture_reference(&plan, ctx.now), goal.theta),
            // Back away on a minimum-jerk line from where the release began.
            (Mode::Release, _) => (
                min_jerk_path(
                    entry,
                    [
                        RELEASE_BACKOFF * self.backoff[0],
                        RELEASE_BACKOFF * self.backoff[1],
                    ],
                    RELEASE_TIME,
                    t,
                ),
                self.entry_pose[2],
            ),
            // Hold where the grasp was made, not at a station point set before the approach.
            (Mode::TwoArmCarry, _) | (Mode::Capture, _) if held => {
                (still(entry), self.entry_pose[2])
            }
            // Centre of mass along a minimum-jerk line to the station point (paper §8).
            (Mode::Slew, _) => (
                min_jerk_path(
                    self.slew_start,
                    [goal.x - self.slew_start[0], goal.y - self.slew_start[1]],
                    self.cfg.slew.duration,
                    t,
                ),
                goal.theta,
            ),
            _ => (still([goal.x, goal.y]), goal.theta),
        };
        let (p, v) = if self.mode == Mode::Slew {
            let (c, cv) = (k.system_com, k.system_com_velocity);
            let err = libm::hypot(goal.x - c.x, goal.y - c.y);
            if t >= self.cfg.slew.duration && err < 0.01 && libm::hypot(cv.x, cv.y) < 0.005 {
                self.slew_complete = true;
            }
            ([c.x, c.y], [cv.x, cv.y])
        } else {
            (
                [self.pose[0], self.pose[1]],
                [self.base_velocity[0], self.base_velocity[1]],
            )
        };
        let force: [f64; 2] =
            core::array::from_fn(|i| m * (ad[i] + kp * (pd[i] - p[i]) + kd * (vd[i] - v[i])));
        let eth = wrap(heading_goal - self.pose[2]);
        let tz = inertia * (kpa * eth - kda * self.base_velocity[2]);
        let fb = rot(-self.pose[2], force);
        let w = Wrench {
            fx: fb[0],
            fy: fb[1],
            tz,
        };
        self.tlm.demand = w;
        w
    }

    fn arms(&mut self, ctx: &FastContext<'_>, thrust: &Wrench) -> ArmCommand {
        let k = self.kin.clone();
        self.on_mode(ctx, &k);
        if !ctx.mode.thrusters_enabled() {
            self.tlm.demand = Wrench::ZERO;
        }
        if self.mode == Mode::Capture && self.robot.held_object().is_none() {
            self.follow_reach(ctx.now);
        }
        self.tlm.object_desired = None;
        let torque = match self.mode {
            Mode::Safe => [0.0; JOINT_COUNT],
            Mode::EndpointTrack
            | Mode::StationKeep
            | Mode::Slew
            | Mode::Capture
            | Mode::Release
                if self.initialized && !self.tlm.holding =>
            {
                self.computed_torque(ctx, thrust, &k)
            }
            // The chain is closed: carry. Squeeze only in TwoArmCarry; in Capture (both seated,
            // the mode change due at the next slow cycle) and Release (until both plungers are
            // out) the object is just held.
            Mode::TwoArmCarry | Mode::Release | Mode::Capture if self.tlm.holding => {
                let squeeze = if self.mode == Mode::TwoArmCarry {
                    ctx.squeeze
                } else {
                    0.0
                };
                self.carry(ctx, thrust, &k, squeeze)
            }
            _ => core::array::from_fn(|j| -self.cfg.idle_damping * self.qd[j]),
        };
        self.tlm.torque = torque;
        // A plunger sent down stays down through the capture and the carry that follows: the
        // grasp latches until the mode is left.
        match self.mode {
            Mode::Capture if self.initialized => self.grip_latched |= self.grip_ready(),
            Mode::Capture | Mode::TwoArmCarry => {}
            _ => self.grip_latched = 0,
        }
        ArmCommand {
            torque,
            gripper_extend: self.grip_latched,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use dynamics::{BodyId, Inertial, forward_dynamics, mass_matrix};

    /// The ARL robot holding a puck on arm 0's pin, in a general state (nothing aligned, every
    /// speed non-zero).
    fn one_arm_holding() -> (ArlRobot, Kinematics<ARL_CAPACITY>, BodyId) {
        let mut robot = ArlRobot::new(&ArlParams::representative(), BaseJoint::Free).unwrap();
        let puck = ObjectParams {
            inertial: Inertial {
                mass: 5.0,
                com: Vector2::zeros(),
                inertia: 0.025,
            },
            cups: [Vector2::new(-0.08, 0.01); 2],
        };
        robot.grasp(0, 0, &puck).unwrap();
        let q = V::from_column_slice(&[0.1, -0.2, 0.3, -0.25, -1.1, 0.3, 1.3, 0.4]);
        let u = V::from_column_slice(&[0.01, -0.02, 0.03, 0.2, -0.1, 0.15, 0.05, -0.3]);
        let kin = Kinematics::new(&robot.model, &q, &u);
        let body = robot.held_object().unwrap().0;
        (robot, kin, body)
    }

    #[test]
    fn free_pin_row_is_the_mass_matrix_row_and_bias() {
        let (robot, kin, body) = one_arm_holding();
        let m = &robot.model;
        let mut js =
            AugmentedJacobian::assemble(m, &kin, &one_arm_objectives(&robot, body)).unwrap();
        free_pin_row(m, &kin, &mut js, FREE_PIN_ROW);
        // The composite-rigid-body M and Kane's velocity terms: a second algorithm.
        let mm = mass_matrix(m, &kin);
        let c = dynamics::mass_matrix::bias_forces(m, &kin);
        let scale = mm.abs().max();
        for col in 0..m.dofs() {
            let d = (js.j[(FREE_PIN_ROW, col)] - mm[(OBJECT_COORDINATE, col)]).abs();
            assert!(d <= 1e-12 * scale, "column {col}: {d}");
        }
        let d = (js.bias[FREE_PIN_ROW] - c[OBJECT_COORDINATE]).abs();
        assert!(d <= 1e-12 * c.abs().max().max(1e-3), "bias: {d}");
    }

    #[test]
    fn one_arm_torques_leave_the_pin_free_and_give_the_commanded_accelerations() {
        let (robot, kin, body) = one_arm_holding();
        let m = &robot.model;
        let mut js =
            AugmentedJacobian::assemble(m, &kin, &one_arm_objectives(&robot, body)).unwrap();
        free_pin_row(m, &kin, &mut js, FREE_PIN_ROW);
        // Tip accelerations (m/s²), then L̇ and Ḣ of a jet on the base (N, N·m), then τ_pin = 0.
        let jet = dynamics::ExternalLoad {
            body: 0,
            point: kin.origin[0],
            force: Vector2::new(0.6, -0.3),
            torque: 0.05,
        };
        let r = kin.origin[0] - kin.system_com;
        let targets = V::from_column_slice(&[
            0.02,
            -0.01,
            0.015,
            0.03,
            0.6,
            -0.3,
            0.05 + r.x * -0.3 - r.y * 0.6,
            0.0,
        ]);
        let udot = js.solve(&targets).unwrap();
        let id = inverse_dynamics(m, &kin, &udot, &[jet]);
        assert!(
            id.tau[OBJECT_COORDINATE].abs() < 1e-12,
            "pin torque {}",
            id.tau[7]
        );
        let (fr, mr) = id.base_residual();
        assert!(
            fr.norm() < 1e-12 && mr.abs() < 1e-12,
            "base residual {fr} {mr}"
        );
        // Apply only what the hardware can (arm torques; the pin and the base get nothing but
        // the jet) and integrate forward with the mass matrix: the same accelerations come back.
        let mut applied = V::zeros();
        for j in 0..JOINT_COUNT {
            applied[3 + j] = id.tau[3 + j];
        }
        let back = forward_dynamics(m, &kin, &applied, &[jet]).unwrap();
        let d = (back - udot).abs().max();
        assert!(
            d <= 1e-10 * udot.abs().max(),
            "forward dynamics differ by {d}"
        );
    }
}
