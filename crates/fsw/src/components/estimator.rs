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

/// What the fast group hands the estimator each cycle.
#[derive(Clone, Copy, Debug)]
pub struct EstimatorInput<'a> {
    /// Release time of this cycle.
    pub now: Instant,
    /// Cycle period (s).
    pub dt: f64,
    /// The sensor frame.
    pub sensors: &'a SensorFrame,
    /// Counts ↔ units.
    pub calibration: &'a Calibration,
    /// The frame carries a vision packet not seen before.
    pub new_vision: bool,
    /// Mean wrench the valves made over the previous cycle (base frame: N, N, N·m).
    pub thrust: Wrench,
    /// Joint torques sent over the previous cycle (N·m), after the limit and the DAC.
    pub torque: [f64; JOINT_COUNT],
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

/// The estimate: the robot model in its configuration, the state, and the kinematics at it.
#[derive(Clone, Debug)]
pub struct Estimate {
    /// The model (bodies, points, what is held).
    pub robot: ArlRobot,
    /// Total mass of the model (kg).
    pub total_mass: f64,
    /// A vision fix has been taken: the base pose is known.
    pub initialized: bool,
    /// Base pose (m, m, rad), table frame.
    pub pose: [f64; 3],
    /// Base velocity (m/s, m/s, rad/s), table frame.
    pub velocity: [f64; 3],
    /// Joint angles (rad).
    pub q: [f64; JOINT_COUNT],
    /// Joint rates (rad/s).
    pub qd: [f64; JOINT_COUNT],
    /// Held object's angle relative to its holding forearm and its rate (rad, rad/s).
    pub object_q: f64,
    /// Rate of `object_q` (rad/s).
    pub object_u: f64,
    /// Linear momentum (N·s) and central angular momentum (N·m·s).
    pub momentum: [f64; 3],
    /// Norm of the last vision position innovation (m).
    pub innovation: f64,
    /// Observed minus commanded base acceleration (m/s², table frame), averaged over 1 s.
    pub unmodelled: [f64; 2],
    /// The torque about the centre of mass nobody commanded (N·m), averaged as
    /// [`Estimate::unmodelled`].
    pub unmodelled_torque: f64,
    /// Each joint's RVDT change minus its integrated rate, leaking over [`RVDT_WINDOW`] (rad):
    /// noise for a healthy pair, −∫q̇ dt for an RVDT stuck on a moving joint.
    pub rvdt_residual: [f64; JOINT_COUNT],
    /// Joints whose angle comes from their integrated rate, their RVDT judged stuck.
    pub angle_from_rate: [bool; JOINT_COUNT],
    /// Each motor's torque fit: the torque sent against the torque the joints' motion implies
    /// through the model (inverse dynamics at the measured accelerations).
    pub motor_fit: [MotorFit; JOINT_COUNT],
    /// Arms judged unable to act (a dead motor): their joints are passive, torques zero.
    pub limp: [bool; 2],
    /// Kinematics at the estimate.
    pub kin: Kinematics<ARL_CAPACITY>,
    /// [J^L; J^H] at the estimate (it does not depend on the speeds); `None` if the model would
    /// not assemble.
    pub momentum_rows: Option<AugmentedJacobian<ARL_CAPACITY>>,
}

impl Estimate {
    /// The estimate of `robot` (in its configuration) at coordinates `q` and speeds `u`
    /// ([x, y, θ, joints…, held object's pin]): a state to check the control laws at.
    pub fn at_state(robot: ArlRobot, q: &V, u: &V) -> Self {
        let mut e = Self {
            total_mass: robot.model.total_mass(),
            kin: Kinematics::new(&robot.model, q, u),
            robot,
            initialized: true,
            pose: [q[0], q[1], q[2]],
            velocity: [u[0], u[1], u[2]],
            q: core::array::from_fn(|j| q[3 + j]),
            qd: core::array::from_fn(|j| u[3 + j]),
            object_q: q[OBJECT_COORDINATE],
            object_u: u[OBJECT_COORDINATE],
            momentum: [0.0; 3],
            innovation: 0.0,
            unmodelled: [0.0; 2],
            unmodelled_torque: 0.0,
            rvdt_residual: [0.0; JOINT_COUNT],
            angle_from_rate: [false; JOINT_COUNT],
            motor_fit: [MotorFit::default(); JOINT_COUNT],
            limp: [false; 2],
            momentum_rows: None,
        };
        e.refresh();
        e
    }

    /// Base pose and velocity as the segments carry base-frame references.
    pub fn base(&self) -> BaseState {
        BaseState {
            pose: Vector3::from(self.pose),
            velocity: Vector3::from(self.velocity),
        }
    }

    /// Base pose.
    pub fn pose2(&self) -> Pose2 {
        Pose2 {
            x: self.pose[0],
            y: self.pose[1],
            theta: self.pose[2],
        }
    }

    /// Tip `a`'s position (m, table frame).
    pub fn tip(&self, a: usize) -> Vector2<f64> {
        self.kin
            .point_position(&self.robot.model, self.robot.tips[a])
            .unwrap_or_else(Vector2::zeros)
    }

    /// Tip `a`'s velocity (m/s, table frame).
    pub fn tip_velocity(&self, a: usize) -> Vector2<f64> {
        self.kin
            .point_velocity(&self.robot.model, self.robot.tips[a])
            .unwrap_or_else(Vector2::zeros)
    }

    /// Tip `a`'s position relative to the base, in the base frame (m).
    pub fn tip_in_base_frame(&self, a: usize) -> Vector2<f64> {
        let tip = self.tip(a);
        rotate_by(
            -self.pose[2],
            &Vector2::new(tip.x - self.pose[0], tip.y - self.pose[1]),
        )
    }

    /// The held object's reference point (its centre of mass) and heading, table frame, and
    /// their rates; `None` unless one is held.
    pub fn object(&self) -> Option<(Vector3, Vector3)> {
        let (body, reference, _) = self.robot.held_object()?;
        let m = &self.robot.model;
        let p = self.kin.point_position(m, reference)?;
        let v = self.kin.point_velocity(m, reference)?;
        Some((
            Vector3::new(p.x, p.y, *self.kin.angle.get(body)?),
            Vector3::new(v.x, v.y, *self.kin.omega.get(body)?),
        ))
    }

    /// Rotational inertia the base sees: the system's about its centre of mass (kg·m²).
    pub fn system_inertia(&self) -> f64 {
        self.momentum_rows
            .as_ref()
            .map_or(1.0, |js| js.j[(2, 2)].max(1e-3))
    }

    /// The thrust `w` (base frame) as a load on the base at the estimate.
    pub fn thrust_load(&self, w: &Wrench) -> ExternalLoad {
        let f = rotate_by(self.pose[2], &Vector2::new(w.fx, w.fy));
        ExternalLoad {
            body: 0,
            point: self.kin.origin[0],
            force: f,
            torque: w.tz,
        }
    }

    /// Base acceleration the thrust `w` (base frame) gives the whole robot (m/s², table frame).
    pub fn thrust_acceleration(&self, w: &Wrench) -> [f64; 2] {
        let f = rotate_by(self.pose[2], &Vector2::new(w.fx, w.fy));
        [f.x / self.total_mass, f.y / self.total_mass]
    }

    fn state(&self) -> (V, V) {
        let mut q = V::zeros();
        let mut u = V::zeros();
        for i in 0..3 {
            q[i] = self.pose[i];
            u[i] = self.velocity[i];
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

    /// Recomputes the kinematics and the momentum rows at the current state.
    fn refresh(&mut self) {
        let (q, u) = self.state();
        self.kin = Kinematics::new(&self.robot.model, &q, &u);
        self.momentum_rows = AugmentedJacobian::assemble(
            &self.robot.model,
            &self.kin,
            &[
                Objective::LinearMomentumRate,
                Objective::AngularMomentumRate,
            ],
        )
        .ok();
    }

    /// Base velocity from the momenta and the internal speeds.
    fn base_velocity_from_momentum(&self) -> Option<[f64; 3]> {
        let js = self.momentum_rows.as_ref()?;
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

    /// The momenta that make the base move at `v` with the current internal speeds.
    fn momentum_for(&self, v: [f64; 3]) -> Option<[f64; 3]> {
        let js = self.momentum_rows.as_ref()?;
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
}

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
    pub fn step(&mut self, input: &EstimatorInput<'_>, tracks: &Tracks) -> Option<GraspChange> {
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
    fn fit_motors(&mut self, input: &EstimatorInput<'_>) {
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
        let load = e.thrust_load(&input.thrust);
        let implied = dynamics::inverse_dynamics(&e.robot.model, &e.kin, &udot, &[load]).tau;
        let leak = 1.0 - (input.dt / MOTOR_WINDOW).min(1.0);
        for j in 0..JOINT_COUNT {
            let tau = input.torque[j];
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
    fn read_joints(&mut self, input: &EstimatorInput<'_>) {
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
    fn propagate(&mut self, input: &EstimatorInput<'_>) {
        let e = &mut self.est;
        let (l_dot, h_dot) = momentum_rates(&e.kin, &[e.thrust_load(&input.thrust)]);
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
    fn correct(&mut self, input: &EstimatorInput<'_>) {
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
        let object = self.cfg.object;
        let before = self.est.robot.configuration();
        let robot = &mut self.est.robot;
        match (before, object) {
            (Configuration::TwoArmHolding { first }, Some(_)) if count < 2 => {
                // The arm in the tree keeps the object if it still holds; else let go of it
                // all (the other arm takes it next cycle, on its own pin).
                let _ = robot.open_chain();
                if !engaged[first] {
                    let _ = robot.release();
                }
            }
            (Configuration::OneArmHolding { arm }, _) if !engaged[arm] => {
                let _ = robot.release();
            }
            (Configuration::OneArmHolding { arm }, Some(o)) if o.cups >= 2 && engaged[1 - arm] => {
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
mod tests {
    use super::*;
    use crate::base::hw::{GripperSwitches, VisionPacket};
    use crate::base::time::Duration;

    /// Calibration fine enough that quantisation is far below the figures tested.
    const CAL: Calibration = Calibration {
        angle_rad_per_count: 1e-4,
        rate_rad_s_per_count: 1e-4,
        motor_nm_per_count: [1e-3; JOINT_COUNT],
        pressure_pa_per_count: 500.0,
        battery_v_per_count: 0.01,
    };

    /// A known trajectory of the free-floating robot, integrated with the model's own forward
    /// dynamics (RK4 at 1 kHz) under a constant thrust and joint torques that swing the arms
    /// about their starting angles (internal torques: the momenta do not see them): the truth
    /// the synthesised sensor frames are read from.
    struct Truth {
        robot: ArlRobot,
        q: V,
        u: V,
        t: f64,
        /// Torques held over the step instead of the swing (N·m), as a flight computer's DAC
        /// holds them; the dead joint's motor gives none of its own.
        held: Option<[f64; JOINT_COUNT]>,
        dead: Option<usize>,
    }

    impl Truth {
        fn new() -> Self {
            let robot = ArlRobot::new(&ArlParams::representative(), BaseJoint::Free).unwrap();
            let q = V::from_column_slice(&[0.1, -0.2, 0.3, -0.2, -1.2, 0.2, 1.2, 0.0]);
            let u = V::from_column_slice(&[0.0, 0.0, 0.0, 0.05, -0.04, -0.03, 0.06, 0.0]);
            Self {
                robot,
                q,
                u,
                t: 0.0,
                held: None,
                dead: None,
            }
        }

        fn accel(&self, q: &V, u: &V, w: &Wrench, t: f64) -> V {
            let m = &self.robot.model;
            let k = Kinematics::new(m, q, u);
            let start = [-0.2, -1.2, 0.2, 1.2];
            let mut tau = V::zeros();
            for j in 0..JOINT_COUNT {
                let swing = 0.2 * libm::sin(0.7 * t + j as f64);
                tau[3 + j] = match self.held {
                    Some(_) if self.dead == Some(j) => 0.0,
                    Some(h) => h[j],
                    None => 0.1 * swing - 0.3 * (q[3 + j] - start[j]) - 0.1 * u[3 + j],
                };
            }
            let f = rotate_by(q[2], &Vector2::new(w.fx, w.fy));
            let load = ExternalLoad {
                body: 0,
                point: k.origin[0],
                force: f,
                torque: w.tz,
            };
            dynamics::forward_dynamics(m, &k, &tau, &[load]).unwrap()
        }

        fn step(&mut self, dt: f64, w: &Wrench) {
            let (q, u, t) = (self.q, self.u, self.t);
            let h = dt / 2.0;
            let k1 = self.accel(&q, &u, w, t);
            let k2 = self.accel(&(q + u * h), &(u + k1 * h), w, t + h);
            let k3 = self.accel(&(q + (u + k1 * h) * h), &(u + k2 * h), w, t + h);
            let k4 = self.accel(&(q + (u + k2 * h) * dt), &(u + k3 * dt), w, t + dt);
            self.t += dt;
            self.q = q + (u * 6.0 + (k1 + k2 + k3) * dt) * (dt / 6.0);
            self.u = u + (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (dt / 6.0);
        }

        fn frame(&self, stamp: Instant) -> SensorFrame {
            SensorFrame {
                stamp,
                joint_angle_adc: core::array::from_fn(|j| {
                    crate::base::hw::quantize_signed(self.q[3 + j] / CAL.angle_rad_per_count)
                }),
                joint_rate_adc: core::array::from_fn(|j| {
                    crate::base::hw::quantize_signed(self.u[3 + j] / CAL.rate_rad_s_per_count)
                }),
                ..SensorFrame::default()
            }
        }
    }

    /// A cycle of 4 ms with no vision packet, thrust or torque.
    fn quiet(now: Instant, frame: &SensorFrame) -> EstimatorInput<'_> {
        EstimatorInput {
            now,
            dt: 0.004,
            sensors: frame,
            calibration: &CAL,
            new_vision: false,
            thrust: Wrench::ZERO,
            torque: [0.0; JOINT_COUNT],
        }
    }

    fn estimator() -> Estimator {
        Estimator::new(EstimatorConfig {
            model: ArlParams::representative(),
            gains: VisionGains::DEFAULT,
            object: None,
        })
        .unwrap()
    }

    /// Flies `seconds` of a known trajectory with `thrust` (base frame), vision at 30 Hz,
    /// `latency` s late, with `noise` m (and 3× that in rad) of deterministic noise. Returns
    /// the worst base position error after the first 0.5 s and the final estimate.
    fn fly(seconds: f64, thrust: Wrench, latency: f64, noise: f64) -> (f64, Estimator, Truth) {
        fly_told(seconds, thrust, thrust, latency, noise)
    }

    /// As [`fly`], with the truth thrusting `actual` while the estimator is told `told`.
    fn fly_told(
        seconds: f64,
        actual: Wrench,
        told: Wrench,
        latency: f64,
        noise: f64,
    ) -> (f64, Estimator, Truth) {
        fly_at(seconds, actual, told, latency, noise, 30.0)
    }

    /// As [`fly_told`], with images at `rate` Hz.
    fn fly_at(
        seconds: f64,
        actual: Wrench,
        told: Wrench,
        latency: f64,
        noise: f64,
        rate: f64,
    ) -> (f64, Estimator, Truth) {
        let mut truth = Truth::new();
        let mut est = estimator();
        let mut s = 0x9e37_79b9_7f4a_7c15u64;
        let mut rnd = move || {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            (s >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
        };
        let tracks = [None; crate::base::hw::MAX_VISION_OBJECTS];
        let mut vision = VisionPacket::default();
        let mut pending: heapless::Deque<(f64, VisionPacket), 8> = heapless::Deque::new();
        let mut next_image = 0.0;
        let mut seen = 0;
        let mut worst: f64 = 0.0;
        let steps = (seconds * 1000.0) as u32;
        for k in 0..steps {
            let t = f64::from(k) * 1e-3;
            let now = Instant::EPOCH + Duration::from_micros(u64::from(k) * 1000);
            if t + 1e-9 >= next_image {
                let p = Pose2 {
                    x: truth.q[0] + noise * rnd(),
                    y: truth.q[1] + noise * rnd(),
                    theta: truth.q[2] + 3.0 * noise * rnd(),
                };
                let _ = pending.push_back((
                    next_image + latency,
                    VisionPacket {
                        seq: 0,
                        stamp: now,
                        base: Some(p),
                        objects: [None; 2],
                    },
                ));
                next_image += 1.0 / rate;
            }
            while pending.front().is_some_and(|(due, _)| *due <= t + 1e-9) {
                if let Some((_, mut p)) = pending.pop_front() {
                    p.seq = vision.seq + 1;
                    vision = p;
                }
            }
            // The fast group at 250 Hz; the thrust is constant, so last cycle's is this one's.
            let flying = est.estimate().initialized;
            if k % 4 == 0 {
                let mut frame = truth.frame(now);
                frame.vision = vision;
                let input = EstimatorInput {
                    now,
                    dt: 0.004,
                    sensors: &frame,
                    calibration: &CAL,
                    new_vision: vision.seq != seen,
                    thrust: if flying { told } else { Wrench::ZERO },
                    torque: [0.0; JOINT_COUNT],
                };
                seen = vision.seq;
                est.step(&input, &tracks);
                let e = est.estimate();
                if t >= 0.5 {
                    worst = worst.max(libm::hypot(e.pose[0] - truth.q[0], e.pose[1] - truth.q[1]));
                }
            }
            // Thrust acts only once the estimator flies (as the flight software thrusts only
            // once healthy).
            truth.step(1e-3, &if flying { actual } else { Wrench::ZERO });
        }
        (worst, est, truth)
    }

    #[test]
    fn dead_reckons_through_the_momenta_with_the_arms_moving() {
        // Noise-free, on time: the estimate follows a base driven by the arms' reaction and a
        // thrust. An image is matched to the fast cycle at or before it, up to 4 ms early: the
        // error that leaves is the base's speed times 4 ms (0.3 mm at the end's 8 cm/s).
        let thrust = Wrench::new(0.4, -0.2, 0.02);
        let (worst, est, truth) = fly(10.0, thrust, 0.0, 0.0);
        let speed = libm::hypot(truth.u[0], truth.u[1]);
        assert!(speed > 0.05, "the base should be moving: {speed}");
        assert!(worst < speed * 0.004 + 5e-5, "worst {worst} at {speed} m/s");
        let e = est.estimate();
        for i in 0..3 {
            assert!(
                (e.velocity[i] - truth.u[i]).abs() < 2e-4,
                "v{i}: {} vs {}",
                e.velocity[i],
                truth.u[i]
            );
        }
        // What the thrust should give is what it gave: nothing unmodelled.
        assert!(
            libm::hypot(e.unmodelled[0], e.unmodelled[1]) < 1e-3,
            "{:?}",
            e.unmodelled
        );
    }

    #[test]
    fn late_noisy_vision_is_matched_against_its_own_instant() {
        let thrust = Wrench::new(0.4, -0.2, 0.02);
        let (worst, est, _) = fly(20.0, thrust, 0.033, 0.001);
        // 1 mm of noise per packet, 33 ms late, filtered: within 2 mm throughout.
        assert!(worst < 2e-3, "worst {worst}");
        assert!(est.estimate().innovation < 5e-3);
    }

    /// A camera twice as noisy as the gains' design (2 mm and 6 mrad, 1σ) is found so through
    /// the innovations, under thrust and 33 ms late; one quieter than the design leaves the
    /// gains alone.
    #[test]
    fn a_noisier_camera_is_found_in_the_innovations() {
        let thrust = Wrench::new(0.4, -0.2, 0.02);
        // The test's noise is uniform on ±a: σ = a/√3, the heading's three times that.
        let a = 2.0 * DESIGN_POSITION_NOISE * libm::sqrt(3.0);
        let (_, est, _) = fly(20.0, thrust, 0.033, a);
        let [p, h] = est.vision_noise();
        assert!((1.7..2.4).contains(&p), "position {p}");
        assert!((1.7..2.4).contains(&h), "heading {h}");
        let (_, est, _) = fly(20.0, thrust, 0.033, 0.001);
        assert_eq!(est.vision_noise(), [1.0, 1.0]);
    }

    /// The innovations' mean square is averaged over time, not over packets: a camera twice
    /// as noisy as the design, seen at 10 Hz or at 30 Hz, is found as far in the same 5 s (one
    /// averaging time; a mean square 1 − 1/e of the way would give √(1 + 3·0.63) = 1.70).
    /// Measured: 1.55 at 10 Hz, 1.64 at 30 Hz; counting every packet as a 30 Hz one leaves
    /// the 10 Hz monitor at 1.32.
    #[test]
    fn the_camera_noise_is_averaged_over_time_at_any_frame_rate() {
        let thrust = Wrench::new(0.4, -0.2, 0.02);
        let a = 2.0 * DESIGN_POSITION_NOISE * libm::sqrt(3.0);
        let found = |rate| {
            let (_, est, _) = fly_at(
                crate::components::noise::NOISE_TIME,
                thrust,
                thrust,
                0.033,
                a,
                rate,
            );
            est.vision_noise()[0]
        };
        let (slow, fast) = (found(10.0), found(30.0));
        assert!((1.5..1.9).contains(&fast), "30 Hz: {fast}");
        assert!((slow - fast).abs() < 0.12, "10 Hz: {slow}, 30 Hz: {fast}");
    }

    /// Motors sent nothing show nothing lost and no drive: an empty window is no evidence.
    #[test]
    fn motors_sent_nothing_show_nothing() {
        let (_, est, _) = fly(2.0, Wrench::new(0.4, -0.2, 0.02), 0.0, 0.0);
        assert!(est.estimate().initialized);
        assert_eq!(est.estimate().motor_fit, [MotorFit::default(); JOINT_COUNT]);
    }

    /// An arm FDIR disables is limp in the estimate from then on; an index past the arms
    /// changes nothing.
    #[test]
    fn a_disabled_arm_is_limp_in_the_estimate() {
        let mut est = estimator();
        est.disable_arm(2);
        assert_eq!(est.estimate().limp, [false, false]);
        est.disable_arm(1);
        assert_eq!(est.estimate().limp, [false, true]);
        est.disable_arm(0);
        assert_eq!(est.estimate().limp, [true, true]);
    }

    /// A rate channel biased by two counts against a still joint: the RVDT residual is a leaky
    /// sum that settles at the bias times its window (3 s), far below FDIR's stuck limit, and
    /// does not grow on however long it runs.
    #[test]
    fn a_rate_bias_settles_in_the_rvdt_residual_at_the_window_s_worth() {
        let mut truth = Truth::new();
        truth.u = V::zeros();
        let mut est = estimator();
        let tracks = [None; crate::base::hw::MAX_VISION_OBJECTS];
        let bias = 2.0 * CAL.rate_rad_s_per_count;
        for k in 0..10_000u64 {
            let now = Instant::EPOCH + Duration::from_micros(k * 4000);
            let mut frame = truth.frame(now);
            frame.joint_rate_adc[1] = frame.joint_rate_adc[1].saturating_add(2);
            let input = quiet(now, &frame);
            est.step(&input, &tracks);
        }
        // 40 s, thirteen windows: settled to within e^-13.
        let r = est.estimate().rvdt_residual;
        let want = -bias * RVDT_WINDOW;
        assert!((r[1] / want - 1.0).abs() < 1e-3, "{} against {want}", r[1]);
        assert_eq!([r[0], r[2], r[3]], [0.0; 3]);
    }

    /// Distrusting an RVDT moves its angle back by the residual once: a second call (FDIR
    /// judging it again) and a joint index past the last change nothing.
    #[test]
    fn an_rvdt_is_distrusted_once() {
        let mut est = estimator();
        est.est.rvdt_residual[2] = 0.01;
        let q = est.estimate().q;
        est.distrust_rvdt(JOINT_COUNT);
        assert_eq!(est.estimate().q, q);
        assert_eq!(est.estimate().angle_from_rate, [false; JOINT_COUNT]);
        est.distrust_rvdt(2);
        est.distrust_rvdt(2);
        assert_eq!(est.estimate().q[2], q[2] - 0.01);
        assert_eq!(est.estimate().angle_from_rate, [false, false, true, false]);
    }

    #[test]
    fn an_unmodelled_force_shows_as_unmodelled_acceleration() {
        // The truth thrusts 1 N more along the base's x than the estimator is told.
        let (_, est, truth) = fly_told(
            8.0,
            Wrench::new(1.4, -0.2, 0.0),
            Wrench::new(0.4, -0.2, 0.0),
            0.033,
            0.0,
        );
        let e = est.estimate();
        // 1 N on the whole robot, in the table frame: rotated by the heading.
        let want = rotate_by(truth.q[2], &Vector2::new(1.0 / e.total_mass, 0.0));
        let got = Vector2::new(e.unmodelled[0], e.unmodelled[1]);
        assert!(
            (got - want).norm() < 0.25 * want.norm(),
            "{got:?} vs {want:?}"
        );
        // And nothing like it when told the truth.
        let (_, est, _) = fly(8.0, Wrench::new(1.4, -0.2, 0.0), 0.033, 0.0);
        let u = est.estimate().unmodelled;
        assert!(libm::hypot(u[0], u[1]) < 0.05 * want.norm(), "{u:?}");
    }

    /// A joint's RVDT stuck while the arms swing: its residual grows past 0.02 rad while the
    /// healthy joints' stay within noise; once distrusted, its angle follows the truth from the
    /// rate channel.
    #[test]
    fn a_stuck_rvdt_shows_in_its_residual_and_the_rate_carries_the_angle() {
        let mut truth = Truth::new();
        let mut est = estimator();
        let tracks = [None; crate::base::hw::MAX_VISION_OBJECTS];
        let stuck_from = 3000u32;
        let mut stuck_counts = 0i16;
        let mut detected = None;
        let mut healthy_worst: f64 = 0.0;
        let mut after_worst: f64 = 0.0;
        for k in 0..9000u32 {
            let now = Instant::EPOCH + Duration::from_micros(u64::from(k) * 1000);
            if k % 4 == 0 {
                let mut frame = truth.frame(now);
                if k < stuck_from {
                    stuck_counts = frame.joint_angle_adc[1];
                } else {
                    frame.joint_angle_adc[1] = stuck_counts;
                }
                let input = quiet(now, &frame);
                est.step(&input, &tracks);
                let e = est.estimate();
                for j in [0, 2, 3] {
                    healthy_worst = healthy_worst.max(e.rvdt_residual[j].abs());
                }
                if k < stuck_from {
                    healthy_worst = healthy_worst.max(e.rvdt_residual[1].abs());
                }
                if detected.is_none() && e.rvdt_residual[1].abs() > 0.02 {
                    detected = Some(k);
                    est.distrust_rvdt(1);
                }
                if detected.is_some() {
                    after_worst = after_worst.max((est.estimate().q[1] - truth.q[4]).abs());
                }
            }
            truth.step(1e-3, &Wrench::ZERO);
        }
        let k = detected.expect("the stuck RVDT stood out");
        assert!(
            k - stuck_from < 1500,
            "detected {} ms after sticking",
            k - stuck_from
        );
        assert!(healthy_worst < 0.005, "healthy residual {healthy_worst}");
        assert!(est.estimate().angle_from_rate[1] && !est.estimate().angle_from_rate[0]);
        // The residual's leak loses a little of the disagreement before the switch, and the
        // rate's counts are 1e-4 rad/s.
        // Measured: detected 436 ms after sticking, the angle within 1.5 mrad afterwards.
        assert!(after_worst < 3e-3, "angle off by {after_worst}");
    }

    /// Motors driven hard enough to judge (0.3 N·m swings), held over each 4 ms cycle, with
    /// white rate noise of 5 mrad/s RMS and the base seen by vision at 30 Hz. Joint 2's
    /// amplifier dies at 3 s: its fit's lost share climbs through `MotorLostLimit`'s 0.5 within
    /// 0.6 s and ends near 1; every other motor's stays near 0, before and after (the fault
    /// does not spread to the joints it is coupled to, as it would in acceleration).
    #[test]
    fn a_dead_motor_shows_in_its_own_fit_and_no_other() {
        let mut truth = Truth::new();
        let mut est = estimator();
        let tracks = [None; crate::base::hw::MAX_VISION_OBJECTS];
        let mut s = 0x2545_f491_4f6c_dd1du64;
        let mut rnd = move || {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            (s >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
        };
        let start = [-0.2, -1.2, 0.2, 1.2];
        let thrust = Wrench::new(0.3, -0.2, 0.01);
        let mut vision = VisionPacket::default();
        let mut sent = [0.0; JOINT_COUNT];
        let (mut healthy_worst, mut before_worst): (f64, f64) = (0.0, 0.0);
        // Samples of healthy motors, and those driven past FDIR's 0.02 N·m floor.
        let (mut samples, mut judged) = (0u32, 0u32);
        let mut crossed = None;
        let mut first_driven = None;
        // The torques sent in the last window's cycles, joint by joint.
        let mut last_window = std::collections::VecDeque::new();
        for k in 0..6000u32 {
            let t = f64::from(k) * 1e-3;
            let now = Instant::EPOCH + Duration::from_micros(u64::from(k) * 1000);
            if k % 33 == 0 {
                vision = VisionPacket {
                    seq: vision.seq + 1,
                    stamp: now,
                    base: Some(Pose2 {
                        x: truth.q[0],
                        y: truth.q[1],
                        theta: truth.q[2],
                    }),
                    objects: [None; 2],
                };
            }
            if k == 3000 {
                truth.dead = Some(2);
            }
            let flying = est.estimate().initialized;
            if k % 4 == 0 {
                let mut frame = truth.frame(now);
                frame.vision = vision;
                for r in frame.joint_rate_adc.iter_mut() {
                    let n = 5e-3 * libm::sqrt(3.0) * rnd() / CAL.rate_rad_s_per_count;
                    *r = r.saturating_add(n as i16);
                }
                let input = EstimatorInput {
                    now,
                    dt: 0.004,
                    sensors: &frame,
                    calibration: &CAL,
                    new_vision: k % 33 < 4,
                    thrust: if flying { thrust } else { Wrench::ZERO },
                    torque: sent,
                };
                est.step(&input, &tracks);
                last_window.push_back(sent);
                if last_window.len() > (MOTOR_WINDOW / 0.004) as usize {
                    last_window.pop_front();
                }
                let fit = est.estimate().motor_fit;
                if first_driven.is_none() && fit.iter().any(|f| f.drive > 0.0) {
                    first_driven = Some(t);
                }
                if t >= 1.0 {
                    for j in 0..JOINT_COUNT {
                        let driven = fit[j].drive >= 0.02;
                        if j != 2 || t < 3.0 {
                            samples += 1;
                            judged += u32::from(driven);
                        }
                        if j != 2 && driven {
                            healthy_worst = healthy_worst.max(fit[j].lost.abs());
                        } else if j == 2 && t < 3.0 {
                            before_worst = before_worst.max(fit[j].lost.abs());
                        }
                    }
                    if crossed.is_none() && fit[2].lost > 0.5 {
                        crossed = Some(t);
                    }
                }
                sent = core::array::from_fn(|j| {
                    let (q, u) = (truth.q[3 + j], truth.u[3 + j]);
                    0.3 * libm::sin(2.0 * t + j as f64) - 1.0 * (q - start[j]) - 0.3 * u
                });
                truth.held = Some(sent);
            }
            truth.step(1e-3, &if flying { thrust } else { Wrench::ZERO });
        }
        let fit = est.estimate().motor_fit;
        let crossed = crossed.expect("the dead motor's share passed 0.5");
        std::println!(
            "crossed at {crossed:.3} s; healthy worst {healthy_worst:.4}, joint 2 before \
             {before_worst:.4}, judged {judged} of {samples}, end {fit:?}"
        );
        // The first vision fix at 0 s starts the estimator; the fit's first cycle is the next,
        // and nothing is reported driven until its window has run whole.
        let first_driven = first_driven.expect("driven");
        assert!(
            (0.5..0.51).contains(&first_driven),
            "first driven at {first_driven} s"
        );
        assert!(
            (3.0..3.6).contains(&crossed),
            "joint 2 judged at {crossed} s"
        );
        // White noise at 250 Hz is harsher than the plant's, band-limited to 30 Hz. Measured:
        // crossed 0.26 s after the fault, healthy shares within 0.11, joint 2's within 0.05
        // before it, every sample driven past the floor.
        assert!(
            healthy_worst < 0.2,
            "a healthy motor's share {healthy_worst}"
        );
        assert!(before_worst < 0.2, "joint 2's share before {before_worst}");
        assert!(judged > samples * 9 / 10, "judged {judged} of {samples}");
        assert!((fit[2].lost - 1.0).abs() < 0.05, "{:?}", fit[2]);
        // The drive is the RMS torque sent over the window: the fading sums weigh the last
        // 0.5 s as a boxcar over it would, for a command that changes over seconds. Measured:
        // 0.93 to 1.04 of the boxcar's RMS.
        for j in 0..JOINT_COUNT {
            let n = last_window.len() as f64;
            let rms = libm::sqrt(last_window.iter().map(|t| t[j] * t[j]).sum::<f64>() / n);
            assert!(
                (fit[j].drive / rms - 1.0).abs() < 0.1,
                "joint {j}: drive {} against an RMS of {rms} N·m",
                fit[j].drive
            );
        }
        // A cycle with no time since the last tells nothing of the motors: the fit starts over.
        let now = Instant::EPOCH + Duration::from_secs(6);
        let mut frame = truth.frame(now);
        frame.vision = vision;
        let input = EstimatorInput {
            now,
            dt: 0.0,
            sensors: &frame,
            calibration: &CAL,
            new_vision: false,
            thrust,
            torque: sent,
        };
        est.step(&input, &tracks);
        assert_eq!(est.estimate().motor_fit, [MotorFit::default(); JOINT_COUNT]);
    }

    fn switches(engaged: [bool; 2]) -> SensorFrame {
        let mut f = Truth::new().frame(Instant::EPOCH);
        for g in 0..2 {
            f.grippers[g] = GripperSwitches {
                retracted: false,
                extended: true,
                engaged: engaged[g],
            };
        }
        f.vision = VisionPacket {
            seq: 1,
            stamp: Instant::EPOCH,
            base: Some(Pose2::default()),
            objects: [None; 2],
        };
        f
    }

    /// A quiet cycle `k` (4 ms each) with the seat switches `engaged`, the first one with the
    /// base's fix: its grasp change, the kinematics checked fresh after it.
    fn seat_cycle(
        e: &mut Estimator,
        engaged: [bool; 2],
        k: u64,
        tracks: &Tracks,
    ) -> Option<GraspChange> {
        let frame = switches(engaged);
        let mut input = quiet(Instant::EPOCH + Duration::from_millis(4 * k), &frame);
        input.new_vision = k == 0;
        let change = e.step(&input, tracks);
        kinematics_are_fresh(e, k);
        change
    }

    /// What the controller reads after cycle `k` is the kinematics of the model as it now is.
    fn kinematics_are_fresh(e: &Estimator, k: u64) {
        let est = e.estimate();
        let (q, u) = est.state();
        let fresh = Kinematics::new(&est.robot.model, &q, &u);
        let n = est.robot.model.n_bodies();
        assert_eq!(est.kin.n_bodies(), n, "cycle {k}");
        assert_eq!(est.kin.com[..n], fresh.com[..n], "cycle {k}");
        assert_eq!(est.kin.omega[..n], fresh.omega[..n], "cycle {k}");
    }

    /// The model follows the seat switches through every configuration, a two-cup object held
    /// by one gripper included, and the momenta are recounted at each change.
    #[test]
    fn model_follows_the_grippers() {
        let mut est = Estimator::new(EstimatorConfig {
            model: ArlParams::representative(),
            gains: VisionGains::DEFAULT,
            object: Some(test_puck()),
        })
        .unwrap();
        let tracks = [None; crate::base::hw::MAX_VISION_OBJECTS];
        let step = |e: &mut Estimator, engaged: [bool; 2], k: u64| {
            let change = seat_cycle(e, engaged, k, &tracks);
            (change, e.estimate().robot.configuration())
        };
        use Configuration::*;
        assert_eq!(step(&mut est, [false, false], 0), (None, FreeFlying));
        let m0 = est.estimate().total_mass;
        // Gripper 1 alone on a two-cup object: one arm holds it on its pin.
        assert_eq!(
            step(&mut est, [false, true], 1),
            (
                Some(GraspChange::Took(OneArmHolding { arm: 1 })),
                OneArmHolding { arm: 1 }
            )
        );
        assert!((est.estimate().robot.model.total_mass() - m0 - 4.0).abs() < 1e-12);
        assert_eq!(
            step(&mut est, [false, true], 2),
            (None, OneArmHolding { arm: 1 })
        );
        // The other seats: the chain closes, cut at gripper 0.
        assert_eq!(
            step(&mut est, [true, true], 3),
            (
                Some(GraspChange::Took(TwoArmHolding { first: 1 })),
                TwoArmHolding { first: 1 }
            )
        );
        assert_eq!(
            step(&mut est, [true, true], 4),
            (None, TwoArmHolding { first: 1 })
        );
        // Gripper 0 lets go: arm 1 still holds.
        assert_eq!(
            step(&mut est, [false, true], 4),
            (
                Some(GraspChange::LetGo(OneArmHolding { arm: 1 })),
                OneArmHolding { arm: 1 }
            )
        );
        // Both seat again, then the tree's arm (1) lets go: freed, then taken by arm 0 alone.
        step(&mut est, [true, true], 5);
        assert_eq!(
            step(&mut est, [true, false], 6),
            (Some(GraspChange::LetGo(FreeFlying)), FreeFlying)
        );
        assert_eq!(
            step(&mut est, [true, false], 7),
            (
                Some(GraspChange::Took(OneArmHolding { arm: 0 })),
                OneArmHolding { arm: 0 }
            )
        );
        assert_eq!(
            step(&mut est, [false, false], 8),
            (Some(GraspChange::LetGo(FreeFlying)), FreeFlying)
        );
        assert!((est.estimate().robot.model.total_mass() - m0).abs() < 1e-12);
        // Both at once: closed chain on arm 0 directly.
        assert_eq!(
            step(&mut est, [true, true], 9),
            (
                Some(GraspChange::Took(TwoArmHolding { first: 0 })),
                TwoArmHolding { first: 0 }
            )
        );
    }

    /// One gripper seating on a two-cup object takes the cup the track puts on its tip, and
    /// while one arm holds, the object's angle on the pin is the track's heading less the
    /// forearm's, cycle by cycle, in the kinematics the controller reads too.
    #[test]
    fn one_arm_takes_the_cup_on_its_tip_and_follows_the_track() {
        let mut est = Estimator::new(EstimatorConfig {
            model: ArlParams::representative(),
            gains: VisionGains::DEFAULT,
            object: Some(test_puck()),
        })
        .unwrap();
        let object = test_puck();
        let step = seat_cycle;
        step(&mut est, [false, false], 0, &[None; 2]);
        // Cup 1 on arm 1's tip, the object turned by `theta`.
        let tip = est.estimate().tip(1);
        let track = |theta: f64| {
            let c = rotate_by(theta, &object.params.cups[1]);
            crate::components::tracker::Track {
                id: 0,
                pose: Pose2 {
                    x: tip.x - c.x,
                    y: tip.y - c.y,
                    theta,
                },
                velocity: [0.0, 0.0, 0.2],
                seen: Instant::EPOCH,
            }
        };
        let change = step(&mut est, [false, true], 1, &[Some(track(0.3)), None]);
        assert_eq!(
            change,
            Some(GraspChange::Took(Configuration::OneArmHolding { arm: 1 }))
        );
        assert_eq!(est.estimate().robot.first_grasp(), Some((1, 1)));
        for (k, theta) in [(1, 0.3), (2, 0.5), (3, -0.4)] {
            if k > 1 {
                assert_eq!(
                    step(&mut est, [false, true], k, &[Some(track(theta)), None]),
                    None
                );
            }
            let e = est.estimate();
            let forearm = e.robot.links[1][1];
            let want = wrap_angle(theta - e.kin.angle[forearm]);
            assert!(
                (e.object_q - want).abs() < 1e-12,
                "{k}: {} vs {want}",
                e.object_q
            );
            assert!((e.object_u - (0.2 - e.kin.omega[forearm])).abs() < 1e-12);
        }
    }

    /// The recount keeps the base velocity: taking the object changes the momenta, not the
    /// motion the base is estimated to have.
    #[test]
    fn a_grasp_recounts_the_momenta_not_the_velocity() {
        let mut est = Estimator::new(EstimatorConfig {
            model: ArlParams::representative(),
            gains: VisionGains::DEFAULT,
            object: Some(test_puck()),
        })
        .unwrap();
        let tracks = [None; crate::base::hw::MAX_VISION_OBJECTS];
        let mut frame = switches([false, false]);
        fn input(frame: &SensorFrame, k: u64) -> EstimatorInput<'_> {
            EstimatorInput {
                now: Instant::EPOCH + Duration::from_millis(4 * k),
                dt: 0.004,
                sensors: frame,
                calibration: &CAL,
                new_vision: k == 0,
                thrust: Wrench::new(0.5, 0.0, 0.0),
                torque: [0.0; JOINT_COUNT],
            }
        }
        for k in 0..50 {
            est.step(&input(&frame, k), &tracks);
        }
        let v = est.estimate().velocity;
        frame.grippers[0].engaged = true;
        frame.grippers[1].engaged = true;
        est.step(&input(&frame, 50), &tracks);
        let after = est.estimate();
        assert!(matches!(
            after.robot.configuration(),
            Configuration::TwoArmHolding { .. }
        ));
        // One cycle of thrust on the heavier robot, nothing more.
        for i in 0..2 {
            assert!(
                (after.velocity[i] - v[i]).abs() < 0.5 * 0.004 / 40.0 + 1e-9,
                "{i}"
            );
        }
    }

    /// The base pose read back as a `Pose2`, and the system's inertia about its centre of mass
    /// against the mass matrix (a second algorithm): the arms locked and the base moving at
    /// (v, ω), the kinetic energy uᵀMu/2 is m|v_com|²/2 + Iω²/2.
    #[test]
    fn pose2_and_the_system_inertia_against_the_mass_matrix() {
        let robot = ArlRobot::new(&ArlParams::representative(), BaseJoint::Free).unwrap();
        let q = V::from_column_slice(&[0.1, -0.2, 0.3, -0.2, -1.2, 0.2, 1.2, 0.0]);
        let w = 0.3;
        let u = V::from_column_slice(&[0.02, -0.01, w, 0.0, 0.0, 0.0, 0.0, 0.0]);
        let est = Estimate::at_state(robot, &q, &u);
        assert_eq!(
            est.pose2(),
            Pose2 {
                x: 0.1,
                y: -0.2,
                theta: 0.3
            }
        );
        let mm = dynamics::mass_matrix(&est.robot.model, &est.kin);
        let twice_t = u.dot(&(mm * u));
        let vc = est.kin.system_com_velocity;
        let inertia = (twice_t - est.total_mass * vc.norm_squared()) / (w * w);
        assert!(inertia > 0.1, "{inertia}");
        assert!(
            (est.system_inertia() - inertia).abs() < 1e-9 * inertia,
            "{} {inertia}",
            est.system_inertia()
        );
    }

    /// One fast cycle of 4 ms on frame `f` with a new sighting, no thrust and no torque sent.
    fn sighted(f: &SensorFrame) -> EstimatorInput<'_> {
        EstimatorInput {
            now: f.stamp,
            dt: 0.004,
            sensors: f,
            calibration: &CAL,
            new_vision: true,
            thrust: Wrench::default(),
            torque: [0.0; JOINT_COUNT],
        }
    }

    /// A base sighting stamped no later than the one before has no interval of its own: the
    /// velocity correction takes vision's nominal 1/30 s, g e / (1/30 s) on each axis
    /// (0.02 · 1 mm · 30, 0.02 · −2 mm · 30, 0.01 · 3 mrad · 30, each gain as the camera-noise
    /// monitor scaled it); the momentum it adds, over
    /// that period and averaged over 1 s (a share of 1/30), is the unmodelled force and torque.
    /// The correction moves the recorded past with it.
    #[test]
    fn a_sighting_with_no_interval_takes_the_nominal_period() {
        let mut est = estimator();
        let tracks = [None; crate::base::hw::MAX_VISION_OBJECTS];
        let mut frame = Truth::new().frame(Instant::EPOCH);
        let input = |frame: &SensorFrame, k: u64| {
            let mut f = *frame;
            f.stamp = Instant::EPOCH + Duration::from_millis(4 * k);
            f
        };
        let sighting = |p: [f64; 3]| VisionPacket {
            seq: 1,
            stamp: Instant::EPOCH,
            base: Some(Pose2 {
                x: p[0],
                y: p[1],
                theta: p[2],
            }),
            objects: [None; 2],
        };
        let mut before = [0.0; 3];
        for (k, p) in [(0, [0.0; 3]), (1, [0.001, -0.002, 0.003])] {
            frame.vision = sighting(p);
            let f = input(&frame, k);
            est.step(&sighted(&f), &tracks);
            if k == 0 {
                assert_eq!(est.estimate().velocity, [0.0; 3]);
                before = est.estimate().momentum;
            }
        }
        let e = est.estimate();
        let g = VisionGains::DEFAULT;
        // The rate gains as the noise monitor left them after this innovation (β / k).
        let [kp, kh] = est.vision_noise();
        assert!(kp >= 1.0 && kh >= 1.0);
        let want = [
            g.velocity * 0.001 * 30.0 / kp,
            g.velocity * -0.002 * 30.0 / kp,
            g.rate * 0.003 * 30.0 / kh,
        ];
        for i in 0..3 {
            assert!(
                (e.velocity[i] - want[i]).abs() < 1e-9,
                "{i}: {:?}",
                e.velocity
            );
        }
        let dm: [f64; 3] = core::array::from_fn(|i| e.momentum[i] - before[i]);
        assert!(dm.iter().all(|d| d.abs() > 1e-6), "{dm:?}");
        for i in 0..2 {
            let want = dm[i] / e.total_mass;
            assert!((e.unmodelled[i] - want).abs() < 1e-9 * want.abs(), "{i}");
        }
        assert!((e.unmodelled_torque - dm[2]).abs() < 1e-9 * dm[2].abs());
        // The correction moved the recorded past with the estimate: the same sighting again,
        // of the same instant, finds the past g_p of the way there (0.15 / √k as the noise
        // monitor scaled it).
        let z = libm::hypot(0.001, 0.002);
        assert!((e.innovation - z).abs() < 1e-12, "{}", e.innovation);
        let f = input(&frame, 2);
        est.step(&sighted(&f), &tracks);
        let innovation = est.estimate().innovation;
        let moved = g.position / libm::sqrt(kp);
        assert!(
            (innovation - (1.0 - moved) * z).abs() < 1e-12,
            "{innovation}"
        );
    }

    /// A sighting after a dropout longer than the averaging time (1.5 s against 1 s) is the
    /// whole of the unmodelled figure: the momentum its correction adds, over its own 1.5 s.
    #[test]
    fn a_sighting_after_a_long_dropout_replaces_the_unmodelled_figure() {
        let mut est = estimator();
        let tracks = [None; crate::base::hw::MAX_VISION_OBJECTS];
        let mut frame = Truth::new().frame(Instant::EPOCH);
        let mut before = [0.0; 3];
        for (ms, p) in [(0, [0.0; 3]), (1500, [0.001, -0.002, 0.003])] {
            let at = Instant::EPOCH + Duration::from_millis(ms);
            frame.stamp = at;
            frame.vision = VisionPacket {
                seq: 1 + ms as u32,
                stamp: at,
                base: Some(Pose2 {
                    x: p[0],
                    y: p[1],
                    theta: p[2],
                }),
                objects: [None; 2],
            };
            est.step(&sighted(&frame), &tracks);
            if ms == 0 {
                before = est.estimate().momentum;
            }
        }
        let e = est.estimate();
        let dm: [f64; 3] = core::array::from_fn(|i| e.momentum[i] - before[i]);
        assert!(dm.iter().all(|d| d.abs() > 1e-6), "{dm:?}");
        for i in 0..2 {
            let want = dm[i] / (e.total_mass * 1.5);
            assert!((e.unmodelled[i] - want).abs() < 1e-9 * want.abs(), "{i}");
        }
        let want = dm[2] / 1.5;
        assert!((e.unmodelled_torque - want).abs() < 1e-9 * want.abs());
    }

    /// A torque nobody commanded (0.05 N·m more than the estimator is told) shows as the
    /// unmodelled torque, the rate of the angular momentum the corrections add; told the
    /// truth, it shows nothing like it.
    #[test]
    fn an_unmodelled_torque_shows_as_unmodelled_torque() {
        let told = Wrench::new(0.4, -0.2, 0.02);
        let actual = Wrench::new(0.4, -0.2, 0.07);
        let (_, est, _) = fly_told(8.0, actual, told, 0.033, 0.0);
        // Measured: 0.0499 N·m, and −7e-5 told the truth.
        let t = est.estimate().unmodelled_torque;
        assert!((t - 0.05).abs() < 0.1 * 0.05, "{t}");
        let (_, est, _) = fly(8.0, actual, 0.033, 0.0);
        let t = est.estimate().unmodelled_torque;
        assert!(t.abs() < 0.01 * 0.05, "{t}");
    }

    /// Both grippers seating at once close the chain with the object laid along the tips: the
    /// line from the first tip (its pinned cup) to the cut cup is parallel to the line between
    /// the tips, and the object turns at the rate that line turns, (d × ḋ) / |d|².
    #[test]
    fn a_chain_closed_by_both_tips_lies_along_them() {
        // Untracked, arm 0 takes cup 0; with a track putting cup 1 on tip 0, cup 1.
        for first_cup in [0, 1] {
            let mut est = Estimator::new(EstimatorConfig {
                model: ArlParams::representative(),
                gains: VisionGains::DEFAULT,
                object: Some(test_puck()),
            })
            .unwrap();
            let mut tracks = [None; crate::base::hw::MAX_VISION_OBJECTS];
            for (k, engaged) in [(0, [false, false]), (1, [true, true])] {
                if k == 1 && first_cup == 1 {
                    let tip = est.estimate().tip(0);
                    let c = test_puck().params.cups[1];
                    tracks[0] = Some(crate::components::tracker::Track {
                        id: 0,
                        pose: Pose2 {
                            x: tip.x - c.x,
                            y: tip.y - c.y,
                            theta: 0.0,
                        },
                        velocity: [0.0; 3],
                        seen: Instant::EPOCH,
                    });
                }
                let mut frame = switches(engaged);
                // The base turned, so that the tips' line is along neither axis.
                frame.vision.base = Some(Pose2 {
                    x: 0.0,
                    y: 0.0,
                    theta: 0.3,
                });
                let input = EstimatorInput {
                    now: Instant::EPOCH + Duration::from_millis(4 * k),
                    dt: 0.004,
                    sensors: &frame,
                    calibration: &CAL,
                    new_vision: k == 0,
                    thrust: Wrench::ZERO,
                    torque: [0.0; JOINT_COUNT],
                };
                est.step(&input, &tracks);
            }
            let e = est.estimate();
            assert_eq!(
                e.robot.configuration(),
                Configuration::TwoArmHolding { first: 0 }
            );
            assert_eq!(e.robot.first_grasp(), Some((0, first_cup)));
            let m = &e.robot.model;
            let cut = e.robot.chain_cut().unwrap();
            let cup = e.kin.point_position(m, cut.object_cup).unwrap();
            let (a, b) = (e.tip(0), e.tip(1));
            let (va, vb) = (e.tip_velocity(0), e.tip_velocity(1));
            let (d, r) = (b - a, cup - a);
            let cross = d.x * r.y - d.y * r.x;
            assert!(cross.abs() < 1e-9 * d.norm() * r.norm(), "{d:?} {r:?}");
            assert!(d.dot(&r) > 0.0);
            let dd = vb - va;
            let line_rate = (d.x * dd.y - d.y * dd.x) / d.norm_squared();
            assert!(line_rate.abs() > 1e-3, "{line_rate}");
            let (_, rate) = e.object().unwrap();
            assert!(
                (rate[2] - line_rate).abs() < 1e-9,
                "{} {line_rate}",
                rate[2]
            );
        }
    }

    /// The nearer cup by the track: the object placed with cup 1 (then cup 0) exactly on a
    /// tip, at any heading, picks that cup for that tip; untracked, cup 0.
    #[test]
    fn the_nearer_cup_by_the_track() {
        let robot = ArlRobot::new(&ArlParams::representative(), BaseJoint::Free).unwrap();
        let q = V::from_column_slice(&[0.1, -0.2, 0.3, -0.2, -1.2, 0.2, 1.2, 0.0]);
        let est = Estimate::at_state(robot, &q, &V::zeros());
        let object = test_puck();
        // Either tip, the object at several headings.
        for arm in [0, 1] {
            let tip = est.tip(arm);
            for theta in [0.0, 1.0, 2.5, -2.0] {
                let on_tip = |cup: usize| {
                    let c = rotate_by(theta, &object.params.cups[cup]);
                    crate::components::tracker::Track {
                        id: 0,
                        pose: Pose2 {
                            x: tip.x - c.x,
                            y: tip.y - c.y,
                            theta,
                        },
                        velocity: [0.0; 3],
                        seen: Instant::EPOCH,
                    }
                };
                for cup in [0, 1] {
                    assert_eq!(
                        nearer_cup(&est, &object, &[Some(on_tip(cup)), None], arm),
                        cup,
                        "arm {arm}, heading {theta}"
                    );
                }
            }
        }
        assert_eq!(nearer_cup(&est, &object, &[None, None], 0), 0);
    }

    /// With an object on one pin the momenta count every speed of the model: the base's, the
    /// four joints' and the pin's. Their linear part is the mass matrix's base rows times the
    /// speeds; the base velocity read back from the momenta is the one they came from.
    #[test]
    fn the_momenta_count_the_joints_and_the_pin_of_a_held_object() {
        let mut robot = ArlRobot::new(&ArlParams::representative(), BaseJoint::Free).unwrap();
        robot.grasp(0, 0, &test_puck().params).unwrap();
        let q = V::from_column_slice(&[0.1, -0.2, 0.3, -0.2, -1.2, 0.2, 1.2, 0.4]);
        let u = V::from_column_slice(&[0.02, -0.01, 0.05, 0.1, -0.2, 0.15, 0.3, -0.25]);
        let mut est = Estimate::at_state(robot, &q, &u);
        let v = [u[0], u[1], u[2]];
        let p = est.momentum_for(v).unwrap();
        let pm = dynamics::mass_matrix(&est.robot.model, &est.kin) * u;
        for r in 0..2 {
            assert!(
                (p[r] - pm[r]).abs() < 1e-12,
                "row {r}: {} vs {}",
                p[r],
                pm[r]
            );
        }
        // The pin's speed counts: without it the momentum is another.
        let mut still = u;
        still[OBJECT_COORDINATE] = 0.0;
        let pm_still = dynamics::mass_matrix(&est.robot.model, &est.kin) * still;
        assert!((pm_still[0] - pm[0]).abs() + (pm_still[1] - pm[1]).abs() > 1e-4);
        est.momentum = p;
        let back = est.base_velocity_from_momentum().unwrap();
        for k in 0..3 {
            assert!((back[k] - v[k]).abs() < 1e-12, "{back:?} vs {v:?}");
        }
    }

    /// The jets' force (base frame) accelerates the whole robot's mass (the mass matrix's
    /// translational entry), turned into the table frame by the heading.
    #[test]
    fn thrust_accelerates_the_whole_robot_in_the_table_frame() {
        let robot = ArlRobot::new(&ArlParams::representative(), BaseJoint::Free).unwrap();
        let q = V::from_column_slice(&[0.1, -0.2, 0.3, -0.2, -1.2, 0.2, 1.2, 0.0]);
        let est = Estimate::at_state(robot, &q, &V::zeros());
        let mass = dynamics::mass_matrix(&est.robot.model, &est.kin)[(0, 0)];
        let a = est.thrust_acceleration(&Wrench::new(2.0, -1.0, 0.3));
        let (c, s) = (libm::cos(0.3), libm::sin(0.3));
        let want = [(2.0 * c + s) / mass, (2.0 * s - c) / mass];
        assert!(
            (a[0] - want[0]).abs() < 1e-12 && (a[1] - want[1]).abs() < 1e-12,
            "{a:?} vs {want:?}"
        );
    }
}
