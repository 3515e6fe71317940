//! The ARL robot's guidance, navigation and control, plugged into the executive through
//! [`Gnc`]: the components wired in their rate groups.
//!
//! | group | component | in | out |
//! |---|---|---|---|
//! | fast (250 Hz) | [`ObjectTracker`] | vision packets | [`Tracks`](crate::components::tracker::Tracks) |
//! | fast | [`Estimator`] | sensor frame, last cycle's thrust, tracks | [`Estimate`], grasp changes |
//! | fast | guidance's segments, sampled | estimate | [`References`] |
//! | fast | [`controller`] | estimate, references, this cycle's thrust | base wrench demand, arm torques, seat requests |
//! | medium (50 Hz) | [`Guidance`] | estimate, tracks | re-planned segments |
//! | slow (10 Hz), as they happen | mode transitions, commands | — | entry and exit actions |
//!
//! Telemetry ([`GncTelemetry`]) is written from the components' outputs; nothing reads its
//! state back from it.

use dynamics::arl::{ArlError, ArlParams, Configuration};

use crate::base::hw::{JOINT_COUNT, Pose2};
use crate::components::controller::{
    self, ArmDiagnostics, ArmLaw, BasePoint, BaseReference, References, arm_torques,
};
use crate::components::estimator::{Cycle, Estimate, Estimator, EstimatorConfig, VisionGains};
use crate::components::guidance::{Guidance, GuidanceConfig};
use crate::components::modes::Transition;
use crate::components::propulsion::Propulsion;
use crate::components::thrusters::Wrench;
use crate::components::tracker::{ObjectTracker, Tracks};
use crate::dict::params::ParamId;
use crate::dict::tlm::{Point, Telemetry, ref_flags};
use crate::exec::{ArmCommand, EstimatorStatus, Gnc, GncCommand, GncOutput, Isolation};

pub use crate::components::controller::CONTROL_MIN_RCOND;
pub use crate::components::estimator::KnownObject;
pub use crate::components::guidance::{SlewProfile, TipCircle};

/// Fixed settings of the robot's estimation, guidance and control.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GncConfig {
    /// The robot's rigid-body parameters.
    pub model: ArlParams,
    /// Tip circles.
    pub circle: TipCircle,
    /// Slew timing.
    pub slew: SlewProfile,
    /// Vision observer gains.
    pub vision: VisionGains,
    /// The object the grippers may close on, if the mission knows it.
    pub object: Option<KnownObject>,
}

impl GncConfig {
    /// Defaults for `model`: guidance's defaults, observer gains for 30 Hz vision with 1 mm and
    /// 3 mrad noise, no object.
    pub fn new(model: ArlParams) -> Self {
        let g = GuidanceConfig::DEFAULT;
        Self {
            model,
            circle: g.circle,
            slew: g.slew,
            vision: VisionGains::DEFAULT,
            object: None,
        }
    }
}

/// What the components report each fast cycle, for telemetry and the ground.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct GncTelemetry {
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
    /// The tips' references flown this cycle (m), when the arms fly the tips.
    pub tip_desired: Option<[[f64; 2]; 2]>,
    /// Estimated tip positions (m).
    pub tip: [[f64; 2]; 2],
    /// The base's reference flown this cycle: the point it is for and where it should be.
    pub base_desired: Option<(BasePoint, Pose2)>,
    /// The carried object's reference flown this cycle (table frame), while carrying.
    pub object_desired: Option<Pose2>,
    /// Commanded joint torques (N·m).
    pub torque: [f64; JOINT_COUNT],
    /// The arm law's solve.
    pub arms: ArmDiagnostics,
    /// Last vision position innovation (m).
    pub innovation: f64,
    /// Observed minus commanded base acceleration (m/s², table frame).
    pub unmodelled_accel: [f64; 2],
    /// Base wrench demanded (base frame).
    pub demand: Wrench,
    /// Tracked objects.
    pub objects: Tracks,
    /// Both grippers hold the object: the model is the closed chain.
    pub holding: bool,
}

/// Why the controller could not be built.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum GncError {
    /// The model rejected the robot parameters.
    Model(ArlError),
}

impl core::fmt::Display for GncError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            GncError::Model(e) => write!(f, "the robot parameters do not make a model: {e}"),
        }
    }
}

impl core::error::Error for GncError {
    fn source(&self) -> Option<&(dyn core::error::Error + 'static)> {
        match self {
            GncError::Model(e) => Some(e),
        }
    }
}

/// The ARL robot's components.
pub struct ArlGnc {
    tracker: ObjectTracker,
    estimator: Estimator,
    guidance: Guidance,
    /// Squeeze commanded for a carry (N).
    squeeze: f64,
    /// This fast cycle's base reference, when the base law flew one.
    base_ref: Option<BaseReference>,
    tlm: GncTelemetry,
}

fn pose(r: &crate::components::segment::Ref3) -> Pose2 {
    Pose2 {
        x: r.p[0],
        y: r.p[1],
        theta: r.p[2],
    }
}

impl ArlGnc {
    /// The components for the robot of `cfg`, the estimator waiting for its first vision fix.
    pub fn new(cfg: GncConfig) -> Result<Self, GncError> {
        let estimator = Estimator::new(EstimatorConfig {
            model: cfg.model,
            gains: cfg.vision,
            object: cfg.object,
        })
        .map_err(GncError::Model)?;
        Ok(Self {
            tracker: ObjectTracker::new(),
            estimator,
            guidance: Guidance::new(GuidanceConfig {
                circle: cfg.circle,
                slew: cfg.slew,
                object: cfg.object,
            }),
            squeeze: 0.0,
            base_ref: None,
            tlm: GncTelemetry::default(),
        })
    }

    /// The latest telemetry.
    pub fn telemetry(&self) -> &GncTelemetry {
        &self.tlm
    }

    /// The latest estimate.
    pub fn estimate(&self) -> &Estimate {
        self.estimator.estimate()
    }

    /// The tracks as they stand.
    pub fn tracks(&self) -> &Tracks {
        self.tracker.tracks()
    }

    fn write_estimate_telemetry(&mut self) {
        let e = self.estimator.estimate();
        let t = &mut self.tlm;
        t.base = e.pose2();
        t.base_velocity = e.velocity;
        t.joint_angle = e.q;
        t.joint_rate = e.qd;
        t.momentum = e.momentum;
        t.com = [e.kin.system_com.x, e.kin.system_com.y];
        t.tip = core::array::from_fn(|a| {
            let p = e.tip(a);
            [p.x, p.y]
        });
        t.innovation = e.innovation;
        t.unmodelled_accel = e.unmodelled;
        t.objects = *self.tracker.tracks();
        t.holding = matches!(e.robot.configuration(), Configuration::TwoArmHolding { .. });
    }
}

impl ArlGnc {
    /// Tracker and estimator: the estimate of this cycle, and what it tells FDIR and the modes.
    fn navigate(&mut self, ctx: &Cycle<'_>) -> EstimatorStatus {
        self.tracker.predict(ctx.dt);
        if ctx.new_vision {
            self.tracker.update(&ctx.sensors.vision, ctx.now);
        }
        if let Some(change) = self.estimator.step(ctx, self.tracker.tracks()) {
            self.guidance
                .on_grasp(change, ctx.now, self.estimator.estimate());
        }
        self.base_ref = None;
        self.write_estimate_telemetry();
        let est = self.estimator.estimate();
        let expected = est.thrust_acceleration(&ctx.last_thrust);
        EstimatorStatus {
            healthy: est.initialized
                && est.innovation <= ctx.params.get(ParamId::EstimatorInnovationLimit),
            innovation: est.innovation,
            accel_expected: expected,
            accel_observed: est.initialized.then(|| {
                [
                    expected[0] + est.unmodelled[0],
                    expected[1] + est.unmodelled[1],
                ]
            }),
            target_tracked: self
                .tracker
                .any_fresh(ctx.now, ctx.params.get(ParamId::VisionTimeout)),
            slew_complete: self.guidance.slew_complete(),
            release_complete: self.guidance.release_complete(ctx.now, est),
            base: est.pose2(),
            rvdt_residual: est.rvdt_residual,
            unmodelled_wrench: [
                est.total_mass * est.unmodelled[0],
                est.total_mass * est.unmodelled[1],
                est.unmodelled_torque,
            ],
            motor_fit: est.motor_fit,
        }
    }

    /// Guidance's base reference sampled, and the base law's wrench demand (base frame).
    fn base_law(&mut self, ctx: &Cycle<'_>) -> Wrench {
        let est = self.estimator.estimate();
        self.base_ref = self.guidance.sample_base(ctx.now, est);
        let demand = match &self.base_ref {
            Some(r) => controller::base_wrench(est, r, ctx.params),
            None => Wrench::ZERO,
        };
        self.tlm.demand = demand;
        demand
    }

    /// The arm law for the mode and grasp, given the thrust planned for this cycle, on the
    /// references it flies.
    fn arm_law(&mut self, ctx: &Cycle<'_>, thrust: &Wrench) -> ArmCommand {
        let est = self.estimator.estimate();
        if !ctx.mode.thrusters_enabled() {
            self.tlm.demand = Wrench::ZERO;
        }
        let law = ArmLaw::select(
            ctx.mode,
            est.robot.configuration(),
            est.initialized,
            self.squeeze,
        );
        // Only the references the law flies.
        let refs = References {
            base: None,
            tips: match law {
                ArmLaw::Tips => self.guidance.sample_tips(ctx.now, est),
                _ => [None; 2],
            },
            object: match law {
                ArmLaw::Carry { .. } => self.guidance.sample_object(ctx.now, est),
                _ => None,
            },
        };
        let out = arm_torques(est, law, &refs, thrust, ctx.params);
        let t = &mut self.tlm;
        t.torque = out.torque;
        t.arms = out.diagnostics;
        t.tip_desired = out
            .tips_flown
            .map(|r| core::array::from_fn(|a| [r[a].p[0], r[a].p[1]]));
        t.object_desired = out.object_flown.as_ref().map(pose);
        t.base_desired = self
            .base_ref
            .map(|BaseReference { point, r }| (point, pose(&r)));
        ArmCommand {
            torque: out.torque,
            seat_request: self.guidance.seat_request(est, self.tracker.tracks()),
        }
    }

    /// Writes its housekeeping points: its estimate and the references it flew this cycle.
    fn housekeeping(&self, tlm: &mut Telemetry) {
        let t = &self.tlm;
        let mut flags = 0;
        let tips = t.tip_desired.unwrap_or_default();
        let base = match t.base_desired {
            Some((point, p)) => {
                flags |= ref_flags::BASE;
                if point == BasePoint::CentreOfMass {
                    flags |= ref_flags::BASE_AT_COM;
                }
                p
            }
            None => Pose2::default(),
        };
        if t.tip_desired.is_some() {
            flags |= ref_flags::TIPS;
        }
        if t.object_desired.is_some() {
            flags |= ref_flags::OBJECT;
        }
        let object = t.object_desired.unwrap_or_default();
        let points = [
            (Point::EstX, t.base.x),
            (Point::EstY, t.base.y),
            (Point::EstTheta, t.base.theta),
            (Point::EstVx, t.base_velocity[0]),
            (Point::EstVy, t.base_velocity[1]),
            (Point::EstOmega, t.base_velocity[2]),
            (Point::RefFlags, f64::from(flags)),
            (Point::TipRef0X, tips[0][0]),
            (Point::TipRef0Y, tips[0][1]),
            (Point::TipRef1X, tips[1][0]),
            (Point::TipRef1Y, tips[1][1]),
            (Point::BaseRefX, base.x),
            (Point::BaseRefY, base.y),
            (Point::BaseRefTheta, base.theta),
            (Point::ObjectRefX, object.x),
            (Point::ObjectRefY, object.y),
            (Point::ObjectRefTheta, object.theta),
        ];
        for (p, v) in points {
            tlm.set(p, v);
        }
    }
}

impl Gnc for ArlGnc {
    fn fast(
        &mut self,
        cycle: &Cycle<'_>,
        propulsion: &mut Propulsion,
        tlm: &mut Telemetry,
    ) -> GncOutput {
        let status = self.navigate(cycle);
        // The residual the estimate reports is of the thrust of the cycle just gone.
        propulsion.observe(status.base.theta, status.unmodelled_wrench, cycle.dt);
        let demand = cycle.mode.thrusters_enabled().then(|| self.base_law(cycle));
        // What the valves will actually push this cycle, delays and minimum on-time included.
        let thrust = propulsion.plan(cycle.tick, demand);
        let arms = self.arm_law(cycle, &thrust);
        self.housekeeping(tlm);
        GncOutput {
            status,
            demand,
            thrust,
            arms,
        }
    }

    fn guidance(&mut self, ctx: &Cycle<'_>) {
        self.guidance
            .step(ctx.now, self.estimator.estimate(), self.tracker.tracks());
    }

    fn on_transition(&mut self, t: &Transition, ctx: &Cycle<'_>) {
        self.guidance
            .on_transition(t, ctx.now, self.estimator.estimate(), self.tracker.tracks());
    }

    fn on_isolation(&mut self, i: &Isolation, ctx: &Cycle<'_>) {
        match *i {
            Isolation::RvdtStuck { joint } => self.estimator.distrust_rvdt(usize::from(joint)),
            Isolation::MotorDead { joint } => {
                self.estimator.disable_arm(usize::from(joint / 2));
                self.guidance.on_arm_disabled(
                    ctx.now,
                    self.estimator.estimate(),
                    self.tracker.tracks(),
                );
            }
        }
    }

    fn on_command(&mut self, c: &GncCommand, ctx: &Cycle<'_>) {
        let est = self.estimator.estimate();
        match *c {
            GncCommand::SetStationPoint(p) => self.guidance.set_station_point(p, ctx.now, est),
            GncCommand::SetSqueeze(f) => self.squeeze = f,
            GncCommand::MoveObject(m) => {
                self.guidance.move_object(&m, ctx.now, est);
            }
        }
    }
}

#[cfg(test)]
mod tests;
