//! Guidance, navigation and control's plug-in interface to the rate groups, and what crosses
//! it.

use super::*;

/// What the components read: the latest sensor frame, the live parameters, and what the last
/// fast cycle sent. Kept apart so it can be lent while a component is borrowed.
#[derive(Clone, Copy, Debug)]
pub(super) struct Inputs {
    pub(super) sensors: SensorFrame,
    pub(super) calibration: Calibration,
    pub(super) params: Params,
    /// The vision packet last seen, and when it arrived.
    pub(super) vision_seq: Option<u32>,
    pub(super) vision_arrival: Option<Instant>,
    /// The sensor frame carries a vision packet not yet shown to the fast group.
    pub(super) new_vision: bool,
    /// Mean wrench of the current fast cycle's valve schedule (base frame).
    pub(super) thrust: Wrench,
    /// Joint torques of the current fast cycle's DAC counts (N·m).
    pub(super) torque: [f64; JOINT_COUNT],
}

impl Inputs {
    pub(super) fn cycle(&self, now: Instant, tick: u64, mode: Mode) -> Cycle<'_> {
        Cycle {
            now,
            tick,
            dt: SLOTS as f64 / f64::from(ROBOT_BASE_HZ),
            mode,
            sensors: &self.sensors,
            calibration: &self.calibration,
            params: &self.params,
            new_vision: self.new_vision,
            last_thrust: self.thrust,
            last_torque: self.torque,
        }
    }

    pub(super) fn pressure(&self) -> f64 {
        self.calibration.pressure(self.sensors.tank_pressure_adc)
    }

    pub(super) fn battery(&self) -> f64 {
        self.calibration
            .battery_voltage(self.sensors.battery_voltage_adc)
    }

    /// How many gripper switches read engaged.
    pub(super) fn engaged(&self) -> u8 {
        self.sensors.grippers.iter().filter(|g| g.engaged).count() as u8
    }
}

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

/// Arm commands from one fast cycle.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ArmCommand {
    /// Joint torques (N·m), before the torque limit.
    pub torque: [f64; JOINT_COUNT],
    /// Grippers whose tips are ready over their cups (bit mask): the gripper manager seats them
    /// in Capture.
    pub seat_request: u8,
}

/// A ground command for guidance, navigation and control, delivered as a message in the slow
/// cycle that accepts it (the commands the table gives [`Owner::Gnc`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum GncCommand {
    /// A new station point (table frame).
    SetStationPoint(Pose2),
    /// The squeeze for a carry (N).
    SetSqueeze(f64),
    /// Move the carried object (base frame), from where it is now.
    MoveObject(ObjectMove),
}

impl GncCommand {
    /// The GNC's message for `c`, if `c` is one of its commands.
    pub const fn of(c: &Command) -> Option<GncCommand> {
        match *c {
            Command::SetStationPoint { x, y, theta } => {
                Some(GncCommand::SetStationPoint(Pose2 { x, y, theta }))
            }
            Command::SetSqueeze { force } => Some(GncCommand::SetSqueeze(force)),
            Command::MoveObject {
                dx,
                dy,
                dtheta,
                duration,
            } => Some(GncCommand::MoveObject(ObjectMove {
                dx,
                dy,
                dtheta,
                duration,
            })),
            _ => None,
        }
    }
}

/// What the GNC's fast cycle gives the rest of it.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct GncOutput {
    /// The estimator's report, for FDIR and the modes.
    pub status: EstimatorStatus,
    /// The base wrench demanded (base frame), none when the mode allows no thrust.
    pub demand: Option<Wrench>,
    /// The mean wrench the valves are predicted to make over this cycle (base frame).
    pub thrust: Wrench,
    /// The arm law's torques and seat requests.
    pub arms: ArmCommand,
}

/// Guidance, navigation and control: the plug-in point of the fast rate group.
///
/// The fast cycle enters it once ([`Gnc::fast`]). The allocation sits between the base law and
/// the arm law (the arm law's momentum targets use the thrust the valves will make in the same
/// cycle), so the GNC is handed [`Propulsion`] and calls it in its place: a different controller
/// is a different implementor, and the executive's rate groups do not change. Guidance
/// re-plans in the medium group ([`Gnc::guidance`]); a mode transition, a command of its own and
/// an isolation are delivered once, in the slow cycle they happen.
pub trait Gnc {
    /// One fast cycle, in this order: sense and estimate; the jet-health fit on the cycle just
    /// gone ([`Propulsion::observe`]); guidance's references sampled; the base law's wrench
    /// demand, if `cycle.mode` allows thrust; the allocation and modulation
    /// ([`Propulsion::plan`], with no demand otherwise); the arm law given the planned thrust;
    /// the GNC's own telemetry points into `tlm`.
    fn fast(
        &mut self,
        cycle: &Cycle<'_>,
        propulsion: &mut Propulsion,
        tlm: &mut Telemetry,
    ) -> GncOutput;
    /// Guidance, in the medium group.
    fn guidance(&mut self, _cycle: &Cycle<'_>) {}
    /// The mode changed (`cycle.mode` is the new one): entry and exit actions.
    fn on_transition(&mut self, _t: &Transition, _cycle: &Cycle<'_>) {}
    /// A ground command of its own.
    fn on_command(&mut self, _c: &GncCommand, _cycle: &Cycle<'_>) {}
    /// FDIR isolated a failed sensor or actuator: carry on without it.
    fn on_isolation(&mut self, _i: &Isolation, _cycle: &Cycle<'_>) {}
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

/// A stand-in GNC: fixed outputs, for tests and bring-up. It drives propulsion as
/// [`Gnc::fast`] says: the jet-health fit on its status, then the allocation of its wrench when
/// the mode allows thrust.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct FixedGnc {
    /// Status reported every cycle.
    pub status: EstimatorStatus,
    /// Wrench demanded every cycle.
    pub wrench: Wrench,
    /// Arm command every cycle.
    pub arms: ArmCommand,
}

impl Gnc for FixedGnc {
    fn fast(&mut self, c: &Cycle<'_>, propulsion: &mut Propulsion, _: &mut Telemetry) -> GncOutput {
        propulsion.observe(self.status.base.theta, self.status.unmodelled_wrench, c.dt);
        let demand = c.mode.thrusters_enabled().then_some(self.wrench);
        GncOutput {
            status: self.status,
            demand,
            thrust: propulsion.plan(c.tick, demand),
            arms: self.arms,
        }
    }
}
