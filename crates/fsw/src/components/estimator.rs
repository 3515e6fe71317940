//! The base estimator (fast group): joint angles and rates from the RVDT and analog-rate
//! channels; the base from the momenta, which the arms cannot change.
//!
//! L and the central H move only with the thrust the flight software itself commanded
//! (L̇ = ΣF, Ḣ = ΣT + Σ (r − r_cm) × F, paper §3), so
//! [J^L; J^H]_base v_base = [L; H] − [J^L; J^H]_joints q̇ gives the base velocity every cycle
//! from the joint rates, and the pose is its integral. A vision packet (late, noisy, 30 Hz)
//! corrects the pose against the estimate of the instant its image was taken, and the momenta by
//! the velocity that correction implies (a fixed-gain observer). The momentum corrections are
//! the force nobody commanded: averaged, they give the observed acceleration the thruster monitor
//! compares with the commanded one.
//!
//! The model follows what the grippers hold ([`Estimator::follow_grasp`]): an object seated on
//! one gripper is appended to that arm through the pin at its tip (paper §4), on both grippers
//! the chain closes. The held object's pin angle comes from the two tips that hold it, or for one
//! arm from its vision track.

// Index loops over 2- and 3-vectors read like the equations they implement.
#![allow(clippy::needless_range_loop)]

use dynamics::arl::{ARL_CAPACITY, ArlError, ArlParams, ArlRobot, Configuration, ObjectParams};
use dynamics::jacobian::AugmentedJacobian;
use dynamics::rows::Objective;
use dynamics::{
    BaseJoint, ExternalLoad, Kinematics, SVector, Vector2, momentum_rates, rotate_by, wrap_angle,
};

use crate::base::hw::{Calibration, GRIPPER_COUNT, JOINT_COUNT, Pose2, SensorFrame};
use crate::base::time::Instant;
use crate::components::noise::NoiseMonitor;
use crate::components::segment::{BaseState, Vector3};
use crate::components::thrusters::Wrench;
use crate::components::tracker::Tracks;
use crate::dict::mode::Mode;
use crate::dict::params::Params;

type V = SVector<f64, ARL_CAPACITY>;

/// Past base poses kept for matching late vision packets (one per fast cycle: 256 ms).
const HISTORY: usize = 64;

/// Averaging time of the unmodelled-acceleration estimate (s).
const UNMODELLED_TIME: f64 = 1.0;

/// Vision's nominal period, before two packets have been seen (s).
const NOMINAL_PERIOD: f64 = 1.0 / 30.0;

/// Time constant of the RVDT-against-rate residual (s): long enough that little of the
/// disagreement leaks away before FDIR acts on it (the angle carried on from the rate starts
/// from the stuck reading less the residual), short enough that a rate channel's bias of a
/// count or two does not add up to the limit.
const RVDT_WINDOW: f64 = 3.0;

/// Time constant of each motor's torque fit (s): long enough that the joint rates' noise
/// (5 mrad/s, ≈ M·7 mrad/s / 0.5 s ≈ 3 mN·m on the torque it implies) averages out, short
/// enough that a dead amplifier is judged within a second of the arm needing it.
const MOTOR_WINDOW: f64 = 0.5;

/// The held object's pin angle among the generalized coordinates: after the base (3) and the
/// four arm joints.
pub const OBJECT_COORDINATE: usize = 3 + JOINT_COUNT;

/// Observer gains per vision packet (0..1).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct VisionGains {
    /// On the position.
    pub position: f64,
    /// On the velocity.
    pub velocity: f64,
    /// On the heading.
    pub heading: f64,
    /// On the angular rate.
    pub rate: f64,
}

/// The camera noise the gains are designed for (1σ per axis): position (m) and heading (rad).
/// A camera found noisier than this through the innovations gets lower gains
/// ([`crate::components::noise`]).
pub const DESIGN_POSITION_NOISE: f64 = 1.0e-3;
/// See [`DESIGN_POSITION_NOISE`].
pub const DESIGN_HEADING_NOISE: f64 = 3.0e-3;

impl VisionGains {
    /// Gains for 30 Hz vision with 1 mm and 3 mrad noise.
    pub const DEFAULT: VisionGains = VisionGains {
        position: 0.15,
        velocity: 0.02,
        heading: 0.08,
        rate: 0.01,
    };
}

/// An object the mission knows: its mass properties and cups in its own frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct KnownObject {
    /// Mass properties and cup positions; with one cup, `cups[1]` repeats `cups[0]`.
    pub params: ObjectParams,
    /// Number of cups (1 or 2): a one-cup object hangs on one arm's pin; a two-cup object on
    /// both arms closes the chain, and on one arm (the other missed) hangs on that arm's pin.
    pub cups: usize,
}

/// What one fast cycle starts from: the estimator's input, and what every later component of
/// the cycle (guidance, the base and arm laws) reads.
#[derive(Clone, Copy, Debug)]
pub struct Cycle<'a> {
    /// Release time of this cycle.
    pub now: Instant,
    /// Base tick of this cycle.
    pub tick: u64,
    /// Cycle period (s).
    pub dt: f64,
    /// Current mode.
    pub mode: Mode,
    /// The sensor frame.
    pub sensors: &'a SensorFrame,
    /// Counts ↔ units.
    pub calibration: &'a Calibration,
    /// Live parameters (gains, limits).
    pub params: &'a Params,
    /// The frame carries a vision packet not seen before.
    pub new_vision: bool,
    /// Mean wrench the valves made over the previous cycle (base frame: N, N, N·m).
    pub last_thrust: Wrench,
    /// Joint torques sent over the previous cycle (N·m): after the limit and the DAC, zero
    /// where the mode or a disabled arm left the motor off.
    pub last_torque: [f64; JOINT_COUNT],
}

/// One motor's torque fit over [`MOTOR_WINDOW`]: how much of what was sent the joints' motion
/// shows acting.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct MotorFit {
    /// Share of the sent torque that did not act (1): the residual's projection on the
    /// command, ∑ρτ / ∑τ². 0 for a healthy motor, 1 for a dead amplifier.
    pub lost: f64,
    /// RMS torque sent over the window (N·m): below a few mN·m the share says nothing.
    pub drive: f64,
}

/// A change of what the model holds, reported in the cycle it is made.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum GraspChange {
    /// The object is now held: by one arm on its pin, or by both (closed chain).
    Took(Configuration),
    /// Fewer grippers hold it than before (`Configuration` is what remains).
    LetGo(Configuration),
}

mod estimate;

pub use estimate::Estimate;

/// Settings of the estimator.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EstimatorConfig {
    /// The robot's rigid-body parameters.
    pub model: ArlParams,
    /// Vision observer gains.
    pub gains: VisionGains,
    /// The object the grippers may close on, if the mission knows it.
    pub object: Option<KnownObject>,
}

/// The estimator.
#[derive(Clone, Debug)]
pub struct Estimator {
    cfg: EstimatorConfig,
    est: Estimate,
    history: [(Instant, [f64; 3]); HISTORY],
    history_len: usize,
    history_head: usize,
    vision_stamp: Option<Instant>,
    /// Last cycle's joint readings (rad, rad/s), once there has been one.
    last_joints: Option<([f64; JOINT_COUNT], [f64; JOINT_COUNT])>,
    /// The camera's position and heading noise as the innovations show it.
    noise: [NoiseMonitor; 2],
    /// Last cycle's speeds and the configuration they were of, for the motor fit.
    last_speeds: Option<(V, Configuration)>,
    /// Per motor, the leaking sums ∑ρτ dt (N²·m²·s) and ∑τ² dt (N²·m²·s).
    motor_sums: [(f64, f64); JOINT_COUNT],
    /// Time the sums have run since they last started over (s).
    motor_age: f64,
}

impl Estimator {
    /// An estimator for the robot of `cfg`, waiting for its first vision fix.
    pub fn new(cfg: EstimatorConfig) -> Result<Self, ArlError> {
        let robot = ArlRobot::new(&cfg.model, BaseJoint::Free)?;
        let total_mass = robot.model.total_mass();
        let kin = Kinematics::new(&robot.model, &V::zeros(), &V::zeros());
        Ok(Self {
            cfg,
            est: Estimate {
                robot,
                total_mass,
                initialized: false,
                pose: [0.0; 3],
                velocity: [0.0; 3],
                q: [0.0; JOINT_COUNT],
                qd: [0.0; JOINT_COUNT],
                object_q: 0.0,
                object_u: 0.0,
                momentum: [0.0; 3],
                innovation: 0.0,
                unmodelled: [0.0; 2],
                unmodelled_torque: 0.0,
                rvdt_residual: [0.0; JOINT_COUNT],
                angle_from_rate: [false; JOINT_COUNT],
                motor_fit: [MotorFit::default(); JOINT_COUNT],
                limp: [false; 2],
                kin,
                momentum_rows: None,
            },
            history: [(Instant::EPOCH, [0.0; 3]); HISTORY],
            history_len: 0,
            history_head: 0,
            vision_stamp: None,
            last_joints: None,
            noise: [
                NoiseMonitor::new(DESIGN_POSITION_NOISE, cfg.gains.position),
                NoiseMonitor::new(DESIGN_HEADING_NOISE, cfg.gains.heading),
            ],
            last_speeds: None,
            motor_sums: [(0.0, 0.0); JOINT_COUNT],
            motor_age: 0.0,
        })
    }

    /// The latest estimate.
    pub fn estimate(&self) -> &Estimate {
        &self.est
    }

    /// The camera's position and heading noise as the innovations show it, over the noise the
    /// gains are designed for (1..[`crate::components::noise::MAX_RATIO`]; 1 at the design noise or below).
    pub fn vision_noise(&self) -> [f64; 2] {
        [self.noise[0].ratio(), self.noise[1].ratio()]
    }

    /// One fast cycle: joints, propagation with last cycle's thrust, the vision correction if a
    /// packet came, and the model following the grippers (`tracks` give a one-arm object's
    /// angle). Returns the change of what is held, if any.
    pub fn step(&mut self, input: &Cycle<'_>, tracks: &Tracks) -> Option<GraspChange> {
        self.read_joints(input);
        if self.est.initialized {
            self.est.refresh();
            self.propagate(input);
        }
        if input.new_vision {
            self.correct(input);
        }
        if self.est.initialized {
            self.record(input.now);
        }
        self.est.refresh();
        if self.est.initialized {
            self.fit_motors(input);
        }
        let engaged = core::array::from_fn(|g| input.sensors.grippers[g].engaged);
        self.follow_grasp(engaged, tracks)
    }

    /// Each motor's fit: the torque the model says the joints' motion took, by inverse
    /// dynamics at the speeds' change over the cycle with the thrust the valves made, against
    /// the torque sent. A healthy motor's residual ρ = τ_sent − τ_implied is noise; a dead
    /// amplifier's is the whole command on its own joint (and on no other: in torque, unlike in
    /// acceleration, the fault does not spread to the joints it is coupled to). Not judged in a
    /// closed chain: the cut's force, which the tree's recursion does not see, acts on the
    /// joints too; the sums start over on every change of what is held, and no motor is
    /// reported driven until they have run a whole [`MOTOR_WINDOW`].
    fn fit_motors(&mut self, input: &Cycle<'_>) {
        let e = &mut self.est;
        let config = e.robot.configuration();
        let (_, u) = e.state();
        let last = self.last_speeds.replace((u, config));
        let closed = matches!(config, Configuration::TwoArmHolding { .. });
        let Some((u0, _)) = last.filter(|(_, c)| *c == config && !closed && input.dt > 0.0) else {
            self.motor_sums = [(0.0, 0.0); JOINT_COUNT];
            self.motor_age = 0.0;
            e.motor_fit = [MotorFit::default(); JOINT_COUNT];
            return;
        };
        self.motor_age += input.dt;
        // A window not yet full is a few cycles' worth: the grasp's contact, the pin's first
        // swing would decide it. Until it is, nothing is reported driven.
        let settled = self.motor_age >= MOTOR_WINDOW;
        let udot = (u - u0) / input.dt;
        let load = e.thrust_load(&input.last_thrust);
        let implied = dynamics::inverse_dynamics(&e.robot.model, &e.kin, &udot, &[load]).tau;
        let leak = 1.0 - (input.dt / MOTOR_WINDOW).min(1.0);
        for j in 0..JOINT_COUNT {
            let tau = input.last_torque[j];
            let rho = tau - implied[3 + j];
            // A non-finite torque or model leaves the sums as they were (a non-finite τ makes
            // ρ non-finite).
            if !rho.is_finite() {
                continue;
            }
            let (rt, tt) = &mut self.motor_sums[j];
            *rt = leak * *rt + rho * tau * input.dt;
            *tt = leak * *tt + tau * tau * input.dt;
            e.motor_fit[j] = MotorFit {
                lost: if *tt > 0.0 { *rt / *tt } else { 0.0 },
                drive: if settled {
                    libm::sqrt(*tt / MOTOR_WINDOW)
                } else {
                    0.0
                },
            };
        }
    }

    /// FDIR judged a motor of arm `a` dead: the arm's joints are passive from now on (the
    /// controller sends them nothing and counts them as free in its solve).
    pub fn disable_arm(&mut self, a: usize) {
        if let Some(l) = self.est.limp.get_mut(a) {
            *l = true;
        }
    }

    /// The joints from their RVDT and rate channels, and each pair's consistency: the angle's
    /// change against the rate integrated over the cycle (trapezoid). A joint whose RVDT FDIR
    /// has judged stuck takes its angle from its rate.
    fn read_joints(&mut self, input: &Cycle<'_>) {
        let (s, c) = (input.sensors, input.calibration);
        let angle: [f64; JOINT_COUNT] = core::array::from_fn(|j| c.angle(s.joint_angle_adc[j]));
        let rate: [f64; JOINT_COUNT] = core::array::from_fn(|j| c.rate(s.joint_rate_adc[j]));
        let e = &mut self.est;
        let leak = 1.0 - (input.dt / RVDT_WINDOW).min(1.0);
        for j in 0..JOINT_COUNT {
            let moved = self
                .last_joints
                .map(|(a, r)| (angle[j] - a[j], 0.5 * (rate[j] + r[j]) * input.dt));
            if let Some((by_rvdt, by_rate)) = moved {
                e.rvdt_residual[j] = leak * e.rvdt_residual[j] + by_rvdt - by_rate;
            }
            e.q[j] = match (e.angle_from_rate[j], moved) {
                (true, Some((_, by_rate))) => e.q[j] + by_rate,
                (true, None) => e.q[j],
                (false, _) => angle[j],
            };
            e.qd[j] = rate[j];
        }
        self.last_joints = Some((angle, rate));
    }

    /// FDIR judged joint `j`'s RVDT stuck: from now on its angle is its rate's integral, from
    /// the stuck reading less the disagreement that built up since it stuck (the residual).
    pub fn distrust_rvdt(&mut self, j: usize) {
        let e = &mut self.est;
        if j < JOINT_COUNT && !e.angle_from_rate[j] {
            e.angle_from_rate[j] = true;
            e.q[j] -= e.rvdt_residual[j];
        }
    }

    /// Propagates the base over one cycle with the thrust the valves made.
    fn propagate(&mut self, input: &Cycle<'_>) {
        let e = &mut self.est;
        let (l_dot, h_dot) = momentum_rates(&e.kin, &[e.thrust_load(&input.last_thrust)]);
        e.momentum[0] += l_dot.x * input.dt;
        e.momentum[1] += l_dot.y * input.dt;
        e.momentum[2] += h_dot * input.dt;
        if let Some(v) = e.base_velocity_from_momentum() {
            e.velocity = v;
        }
        for i in 0..3 {
            e.pose[i] += e.velocity[i] * input.dt;
        }
    }

    /// Folds in the new vision packet's base sighting.
    fn correct(&mut self, input: &Cycle<'_>) {
        let v = &input.sensors.vision;
        let Some(z) = v.base else {
            return;
        };
        if !self.est.initialized {
            let e = &mut self.est;
            e.pose = [z.x, z.y, z.theta];
            e.refresh();
            e.momentum = e.momentum_for([0.0; 3]).unwrap_or([0.0; 3]);
            e.initialized = true;
            self.vision_stamp = Some(v.stamp);
            self.history_len = 0;
            return;
        }
        let period = match self.vision_stamp {
            Some(t0) if v.stamp > t0 => v.stamp.seconds_since(t0),
            _ => NOMINAL_PERIOD,
        };
        self.vision_stamp = Some(v.stamp);
        let then = self.pose_at(v.stamp).unwrap_or(self.est.pose);
        let e = [z.x - then[0], z.y - then[1], wrap_angle(z.theta - then[2])];
        self.est.innovation = libm::hypot(e[0], e[1]);
        // The gains for the noise the innovations show (never above the design's).
        self.noise[0].update(&e[..2], period);
        self.noise[1].update(&e[2..], period);
        let (position, velocity) =
            self.noise[0].scale(self.cfg.gains.position, self.cfg.gains.velocity);
        let (heading, rate) = self.noise[1].scale(self.cfg.gains.heading, self.cfg.gains.rate);
        let g = VisionGains {
            position,
            velocity,
            heading,
            rate,
        };
        let d = [g.position * e[0], g.position * e[1], g.heading * e[2]];
        for i in 0..3 {
            self.est.pose[i] += d[i];
        }
        self.shift_history(d);
        let dv = [
            g.velocity * e[0] / period,
            g.velocity * e[1] / period,
            g.rate * e[2] / period,
        ];
        let est = &mut self.est;
        let v_new: [f64; 3] = core::array::from_fn(|i| est.velocity[i] + dv[i]);
        if let Some(m) = est.momentum_for(v_new) {
            // The momentum the corrections add per second is the force nobody commanded. One
            // packet's correction is mostly vision noise (≈0.02 m/s² for 1 mm), so average
            // over UNMODELLED_TIME: noise falls to ≈0.002 m/s², a 1 N jet on 50 kg is 0.02.
            let alpha = (period / UNMODELLED_TIME).min(1.0);
            for i in 0..2 {
                let a = (m[i] - est.momentum[i]) / (est.total_mass * period);
                est.unmodelled[i] += alpha * (a - est.unmodelled[i]);
            }
            let torque = (m[2] - est.momentum[2]) / period;
            est.unmodelled_torque += alpha * (torque - est.unmodelled_torque);
            est.momentum = m;
            est.velocity = v_new;
        }
    }

    /// The estimated pose of the last fast cycle at or before `t`. An image taken between two
    /// cycles is matched up to a cycle early: an error of the base's speed times up to 4 ms
    /// (interpolating between the cycles was tried: over five seeds of every scenario it raised
    /// the gas used in station keeping by 3 % and the estimate error of the slew by up to 9 %).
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
        if let Some(slot) = self.history.get_mut(self.history_head) {
            *slot = (now, self.est.pose);
        }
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

    /// Follows the grippers' seat switches. A known object seated on one gripper is appended
    /// to that arm through the pin (its cup: the one nearer that tip by the track); seated on
    /// both (two cups), the chain closes, cut at the second grasp. A gripper letting go opens
    /// the chain back to the arm that still holds, or frees the model. The momenta are recounted
    /// at every change: the object moves with what holds it.
    fn follow_grasp(
        &mut self,
        engaged: [bool; GRIPPER_COUNT],
        tracks: &Tracks,
    ) -> Option<GraspChange> {
        let count = engaged.iter().filter(|&&e| e).count();
        // An arm index from the configuration is 0 or 1; `get` keeps the bounds panic out.
        let holds = |arm: usize| engaged.get(arm).copied().unwrap_or(false);
        let object = self.cfg.object;
        let before = self.est.robot.configuration();
        let robot = &mut self.est.robot;
        match (before, object) {
            (Configuration::TwoArmHolding { first }, Some(_)) if count < 2 => {
                // The arm in the tree keeps the object if it still holds; else let go of it
                // all (the other arm takes it next cycle, on its own pin).
                let _ = robot.open_chain();
                if !holds(first) {
                    let _ = robot.release();
                }
            }
            (Configuration::OneArmHolding { arm }, _) if !holds(arm) => {
                let _ = robot.release();
            }
            (Configuration::OneArmHolding { arm }, Some(o)) if o.cups >= 2 && holds(arm ^ 1) => {
                let _ = robot.close_chain();
            }
            (Configuration::FreeFlying, Some(o)) if self.est.initialized && count > 0 => {
                if o.cups >= 2 && count == 2 {
                    let cup0 = nearer_cup(&self.est, &o, tracks, 0);
                    let robot = &mut self.est.robot;
                    // A chain that will not close leaves arm 0 holding: reported as such.
                    if robot.grasp(0, cup0, &o.params).is_ok() {
                        let _ = robot.close_chain();
                    }
                } else {
                    let arm = usize::from(!engaged[0]);
                    let cup = if o.cups >= 2 {
                        nearer_cup(&self.est, &o, tracks, arm)
                    } else {
                        0
                    };
                    let _ = self.est.robot.grasp(arm, cup, &o.params);
                }
            }
            _ => {}
        }
        let after = self.est.robot.configuration();
        match after {
            Configuration::TwoArmHolding { .. } => self.object_from_tips(),
            Configuration::OneArmHolding { arm } => self.object_from_track(arm, tracks),
            _ => {}
        }
        if after != before || !matches!(after, Configuration::FreeFlying) {
            self.est.refresh();
        }
        if after == before {
            return None;
        }
        // The momenta now count what is held, moving with what holds it.
        let e = &mut self.est;
        if let Some(m) = e.momentum_for(e.velocity) {
            e.momentum = m;
        }
        Some(if held_count(after) > held_count(before) {
            GraspChange::Took(after)
        } else {
            GraspChange::LetGo(after)
        })
    }

    /// Object angle (relative to arm `arm`'s forearm) and rate from its vision track.
    fn object_from_track(&mut self, arm: usize, tracks: &Tracks) {
        let Some(track) = tracks[0] else {
            return;
        };
        let e = &mut self.est;
        let Some(&[_, forearm]) = e.robot.links.get(arm) else {
            return;
        };
        let (Some(&angle), Some(&omega)) = (e.kin.angle.get(forearm), e.kin.omega.get(forearm))
        else {
            return;
        };
        e.object_q = wrap_angle(track.pose.theta - angle);
        e.object_u = track.velocity[2] - omega;
    }

    /// Object angle (relative to the first arm's forearm) and rate from the two tip positions.
    fn object_from_tips(&mut self) {
        let Some(object) = self.cfg.object else {
            return;
        };
        let e = &mut self.est;
        let (t0, t1, v0, v1) = (e.tip(0), e.tip(1), e.tip_velocity(0), e.tip_velocity(1));
        let Some((first_arm, first_cup)) = e.robot.first_grasp() else {
            return;
        };
        let (a, b) = if first_arm == 0 { (t0, t1) } else { (t1, t0) };
        let (va, vb) = if first_arm == 0 { (v0, v1) } else { (v1, v0) };
        let d = b - a;
        let dd = vb - va;
        let (Some(&other), Some(&first)) = (
            object.params.cups.get(1usize.wrapping_sub(first_cup)),
            object.params.cups.get(first_cup),
        ) else {
            return;
        };
        let c = other - first;
        let heading = libm::atan2(d.y, d.x) - libm::atan2(c.y, c.x);
        let omega = (d.x * dd.y - d.y * dd.x) / d.norm_squared().max(1e-9);
        let Some(&[_, forearm]) = e.robot.links.get(first_arm) else {
            return;
        };
        let (Some(&angle), Some(&rate)) = (e.kin.angle.get(forearm), e.kin.omega.get(forearm))
        else {
            return;
        };
        e.object_q = wrap_angle(heading - angle);
        e.object_u = omega - rate;
    }
}

fn held_count(c: Configuration) -> u8 {
    match c {
        Configuration::OneArmHolding { .. } => 1,
        Configuration::TwoArmHolding { .. } => 2,
        _ => 0,
    }
}

/// Which cup of `object` is nearer tip `arm`, by the vision track (cup 0 if not tracked).
fn nearer_cup(est: &Estimate, object: &KnownObject, tracks: &Tracks, arm: usize) -> usize {
    let Some(track) = tracks[0] else {
        return 0;
    };
    let tip = est.tip(arm);
    let dist = |c: usize| (track.point(&object.params.cups[c]) - tip).norm();
    usize::from(dist(1) < dist(0))
}

/// A 4 kg two-cup object for the tests of the components that hold it.
#[cfg(test)]
pub(crate) fn test_puck() -> KnownObject {
    KnownObject {
        params: ObjectParams {
            inertial: dynamics::Inertial {
                mass: 4.0,
                com: Vector2::zeros(),
                inertia: 0.06,
            },
            cups: [Vector2::new(-0.1, 0.15), Vector2::new(0.0, -0.18)],
        },
        cups: 2,
    }
}

#[cfg(test)]
mod tests;
