//! The estimator, guidance and controller's plug-in interface to the rate groups, and what
//! crosses it.

use super::*;

/// What the estimator reports each fast cycle.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct EstimatorStatus {
    /// Covariance and innovations within bounds.
    pub healthy: bool,
    /// Norm of the latest position innovation (m).
    pub innovation: f64,
    /// Base acceleration the commanded thrust should give (m/s², table frame).
    pub accel_expected: [f64; 2],
    /// Base acceleration observed (m/s², table frame), if estimated.
    pub accel_observed: Option<[f64; 2]>,
    /// Vision tracks the capture target.
    pub target_tracked: bool,
    /// The slew trajectory has finished.
    pub slew_complete: bool,
    /// The release's back-away from the object has finished.
    pub release_complete: bool,
    /// Estimated base pose (table frame): where station keeping holds once a release ends.
    pub base: Pose2,
    /// Each joint's RVDT against its integrated rate (rad): the stuck-RVDT monitor's input.
    pub rvdt_residual: [f64; JOINT_COUNT],
    /// Force and torque nobody commanded (N, N, N·m; table frame): the jet-health fit's input.
    pub unmodelled_wrench: [f64; 3],
    /// Each motor's torque sent against the torque its joint's motion took: the dead-motor
    /// monitor's input.
    pub motor_fit: [MotorFit; JOINT_COUNT],
}

/// What the controller may read in the fast and medium groups.
#[derive(Clone, Copy, Debug)]
pub struct FastContext<'a> {
    /// Release time of this cycle.
    pub now: Instant,
    /// Base tick of this cycle.
    pub tick: u64,
    /// Control period (s).
    pub dt: f64,
    /// Current mode.
    pub mode: Mode,
    /// Latest sensor frame.
    pub sensors: &'a SensorFrame,
    /// Counts ↔ units.
    pub calibration: &'a Calibration,
    /// Live parameters (gains, limits).
    pub params: &'a Params,
    /// The sensor frame carries a vision packet not seen before.
    pub new_vision: bool,
    /// Mean base wrench (base frame) the valves made over the previous cycle.
    pub last_thrust: Wrench,
    /// Joint torques sent over the previous cycle (N·m): after the limit and the DAC, zero
    /// where the mode or a disabled arm left the motor off.
    pub last_torque: [f64; JOINT_COUNT],
}

/// Arm commands from one fast cycle.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ArmCommand {
    /// Joint torques (N·m), before the torque limit.
    pub torque: [f64; JOINT_COUNT],
    /// Grippers whose tips are ready over their cups (bit mask): the gripper manager seats them
    /// in Capture.
    pub seat_request: u8,
}

/// A ground command for the controller's components, delivered as a message in the slow cycle
/// that accepts it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ControllerCommand {
    /// A new station point (table frame).
    SetStationPoint(Pose2),
    /// The squeeze for a carry (N).
    SetSqueeze(f64),
    /// Move the carried object (base frame), from where it is now.
    MoveObject(ObjectMove),
}

/// The estimator, guidance and controller, plugged into the rate groups.
///
/// Call order each fast cycle: [`Controller::estimate`], then (if the mode allows thrust)
/// [`Controller::base_wrench`], then [`Controller::arms`] with the mean wrench the valves will
/// actually make this cycle, so the arm controller's momentum targets use the thrust commanded in
/// the same cycle. [`Controller::guidance`] runs in the medium group. A mode transition is
/// delivered once, in the slow cycle it happens ([`Controller::on_transition`]); a command for
/// the controller likewise ([`Controller::on_command`]).
pub trait Controller {
    /// Sense and estimate.
    fn estimate(&mut self, ctx: &FastContext<'_>) -> EstimatorStatus;
    /// Base wrench demand (N, N, N·m; base frame).
    fn base_wrench(&mut self, ctx: &FastContext<'_>) -> Wrench;
    /// Arm torques given the thrust this cycle (base frame).
    fn arms(&mut self, ctx: &FastContext<'_>, thrust: &Wrench) -> ArmCommand;
    /// Guidance, in the medium group.
    fn guidance(&mut self, _ctx: &FastContext<'_>) {}
    /// The mode changed (`ctx.mode` is the new one): entry and exit actions.
    fn on_transition(&mut self, _t: &Transition, _ctx: &FastContext<'_>) {}
    /// A ground command for the controller.
    fn on_command(&mut self, _c: &ControllerCommand, _ctx: &FastContext<'_>) {}
    /// FDIR isolated a failed sensor or actuator: carry on without it.
    fn on_isolation(&mut self, _i: &Isolation, _ctx: &FastContext<'_>) {}
    /// Writes the controller's own housekeeping points (its estimate and the references it
    /// flew this cycle), at the end of each fast cycle.
    fn housekeeping(&self, _tlm: &mut Telemetry) {}
}

/// A failure FDIR has isolated, for the components to work around.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Isolation {
    /// This joint's RVDT is stuck: its angle is to come from its rate.
    RvdtStuck {
        /// Joint index.
        joint: u8,
    },
    /// This joint's motor gives no torque: its arm is to go limp and leave its task to the
    /// other.
    MotorDead {
        /// Joint index.
        joint: u8,
    },
}

/// A stand-in controller: fixed outputs, for tests and bring-up.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct FixedController {
    /// Status reported every cycle.
    pub status: EstimatorStatus,
    /// Wrench demanded every cycle.
    pub wrench: Wrench,
    /// Arm command every cycle.
    pub arms: ArmCommand,
}

impl Controller for FixedController {
    fn estimate(&mut self, _: &FastContext<'_>) -> EstimatorStatus {
        self.status
    }
    fn base_wrench(&mut self, _: &FastContext<'_>) -> Wrench {
        self.wrench
    }
    fn arms(&mut self, _: &FastContext<'_>, _: &Wrench) -> ArmCommand {
        self.arms
    }
}
