//! The flight executive: the rate groups wired to modes, commands, FDIR, telemetry and thruster
//! allocation, with the estimator and controller plugged in through [`Controller`].
//!
//! # One base tick ([`FlightSoftware::tick`])
//!
//! 1. Poll the scheduler; lost releases raise [`EventArgs::CycleSlip`].
//! 2. Run the groups due, each bracketed by execution-time measurement; an overrun raises
//!    [`EventArgs::Overrun`]:
//!    - **fast** (250 Hz): estimate → base wrench demand → 256-pattern allocation and sigma-delta
//!      modulation into one valve pattern per base tick → arm torques given the thrust the valve
//!      model predicts for this cycle (delays included) → DAC counts (limited to `TorqueLimit`),
//!      grippers.
//!    - **medium** (50 Hz): guidance ([`Controller::guidance`]).
//!    - **slow** (10 Hz): telecommands (each verified on the downlink: accepted, started,
//!      completed or failed), then the scheduled telecommands now due ([`crate::components::timetag`]),
//!      executed the same way, FDIR, automatic mode transitions, housekeeping reports of the
//!      structures due.
//!    - **health** (1 Hz): heartbeat event, timing telemetry.
//! 3. Queue the tick's events for the downlink ([`crate::protocol::pus::Downlink`]).
//! 4. Write the actuator frame: the valve pattern of this tick's slot (shut outside a planned
//!    cycle and whenever the mode does not allow thrust), the torques and gripper bits of the
//!    latest fast cycle.
//!
//! Mode rules applied here: Safe writes [`ActuatorFrame::SAFE`] contents (valves shut, zero
//! torque, grippers retracted); modes without thrust shut the valves; Idle and up power the arms,
//! but for an arm FDIR disabled for a dead motor, whose motors get zero from the slow cycle that
//! isolates it on (the other arm goes on; a two-arm carry cannot, and goes Safe).

pub mod control;

use crate::base::hw::{
    ActuatorFrame, Calibration, JOINT_COUNT, Pose2, SensorFrame, THRUSTER_COUNT,
};
use crate::base::time::{Clock, Instant};
use crate::components::estimator::MotorFit;
use crate::components::fdir::{
    Fdir, FdirConfig, FdirInputs, MonitorId, Response as FdirResponse, Verdict,
};
use crate::components::grippers::{GripperInputs, GripperManager};
use crate::components::jets::JetHealth;
use crate::components::modes::{Facts, Mode, ModeManager, Transition};
use crate::components::sched::{GroupId, ROBOT_BASE_HZ, ROBOT_GROUPS, ScheduleError, Scheduler};
use crate::components::thrusters::{
    AllocWeights, Modulator, ModulatorError, PatternTable, ThrusterGeometry, ValveModel,
    ValveSchedule, ValveTiming, Wrench,
};
use crate::components::timetag::{Due, RELEASES_PER_CYCLE, TimeSchedule};
use crate::dict::cmd::{Command, HK_INTERVAL_S_PER_COUNT, ObjectMove, Reject};
use crate::dict::events::{EventArgs, EventLog, Sequence};
use crate::dict::params::{ParamError, ParamId, Params};
use crate::dict::tlm::{Point, Telemetry};
use crate::protocol::pus::{
    Accepted, Downlink, HK_COUNT, Housekeeping, RequestId, ScheduleTc, Stage, Tc, TcDecoder,
    UPLINK_MAX_LEN,
};

/// The fast group (250 Hz).
pub const FAST: GroupId = GroupId(0);
/// The medium group (50 Hz).
pub const MEDIUM: GroupId = GroupId(1);
/// The slow group (10 Hz).
pub const SLOW: GroupId = GroupId(2);
/// The health group (1 Hz).
pub const HEALTH: GroupId = GroupId(3);
/// Valve slots per fast cycle: one per base tick.
pub const SLOTS: usize = ROBOT_GROUPS[0].divisor as usize;
/// Capacity of the event queue.
pub const EVENT_QUEUE: usize = 64;
pub use crate::dict::capacity::UPLINK_QUEUE;

/// Refusals of telecommands dropped from the full uplink queue held for the next slow cycle.
pub const UPLINK_OVERFLOW: usize = 64;
/// Verification, event, ping and parameter reports the downlink queue holds.
pub const DOWNLINK_URGENT: usize = 32;
/// Housekeeping reports the downlink queue holds.
pub const DOWNLINK_HK: usize = 16;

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

/// What the flight software is built from.
#[derive(Clone, Copy, Debug)]
pub struct FswConfig {
    /// Instant of base tick 0.
    pub epoch: Instant,
    /// Thruster layout.
    pub geometry: ThrusterGeometry,
    /// Counts ↔ units.
    pub calibration: Calibration,
    /// FDIR settings.
    pub fdir: FdirConfig,
}

/// Why the flight software could not start.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum InitError {
    /// The schedule is invalid.
    Schedule(ScheduleError),
    /// The modulator settings are invalid.
    Modulator(ModulatorError),
}

impl core::fmt::Display for InitError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            InitError::Schedule(e) => write!(f, "the rate-group schedule is invalid: {e}"),
            InitError::Modulator(e) => write!(f, "the valve modulator settings are invalid: {e}"),
        }
    }
}

impl core::error::Error for InitError {
    fn source(&self) -> Option<&(dyn core::error::Error + 'static)> {
        match self {
            InitError::Schedule(e) => Some(e),
            InitError::Modulator(e) => Some(e),
        }
    }
}

#[derive(Clone, Copy, Debug)]
struct UplinkPacket {
    bytes: [u8; UPLINK_MAX_LEN],
    /// Length as received (may exceed `UPLINK_MAX_LEN`; then only the length matters).
    len: usize,
}

/// What the controller sees, kept apart so it can be lent while the controller is borrowed.
#[derive(Clone, Copy, Debug)]
struct Inputs {
    sensors: SensorFrame,
    calibration: Calibration,
    params: Params,
    /// The sensor frame carries a vision packet not yet shown to the fast group.
    new_vision: bool,
    /// Mean wrench of the current fast cycle's valve schedule (base frame).
    thrust: Wrench,
    /// Joint torques of the current fast cycle's DAC counts (N·m).
    torque: [f64; JOINT_COUNT],
}

impl Inputs {
    fn context(&self, now: Instant, tick: u64, mode: Mode) -> FastContext<'_> {
        FastContext {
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
}

/// The flight software.
pub struct FlightSoftware<C: Controller> {
    sched: Scheduler<4>,
    modes: ModeManager,
    decoder: TcDecoder,
    events: EventLog<EVENT_QUEUE>,
    tlm: Telemetry,
    /// The layout the allocation counts on: the rated one, less any jet FDIR judged weak.
    geometry: ThrusterGeometry,
    rated: ThrusterGeometry,
    table: PatternTable,
    jets: JetHealth,
    /// Share of the current fast cycle each jet is predicted to flow (1).
    flow: [f64; THRUSTER_COUNT],
    modulator: Modulator<SLOTS>,
    valves: ValveModel,
    fdir: Fdir,
    verdict: Verdict,
    controller: C,
    uplink: heapless::Deque<UplinkPacket, UPLINK_QUEUE>,
    downlink: Downlink<DOWNLINK_URGENT, DOWNLINK_HK>,
    hk: Housekeeping,
    timetag: TimeSchedule,
    tm_dropped_seen: u32,
    schedule: ValveSchedule<SLOTS>,
    schedule_tick: u64,
    frame: ActuatorFrame,
    torque_cmd: [f64; JOINT_COUNT],
    status: EstimatorStatus,
    grippers: GripperManager,
    fault_latched: bool,
    vision_seq: Option<u32>,
    vision_arrival: Option<Instant>,
    io: Inputs,
    slips_seen: u64,
    valve_slots: u64,
    uplink_dropped: u32,
    /// Telecommands dropped from the full uplink queue, to be refused at the next slow cycle.
    overflowed: heapless::Deque<RequestId, UPLINK_OVERFLOW>,
    /// Arms FDIR disabled for a dead motor (bit per arm): their motors get zero.
    disabled_arms: u8,
    /// How many gripper switches read engaged at the last fast cycle.
    engaged_seen: u8,
}

/// The valve timing the parameters describe, in base ticks.
fn valve_timing(p: &Params) -> ValveTiming {
    ValveTiming::from_secs(
        p.get(ParamId::ValveOpenDelay),
        p.get(ParamId::ValveCloseDelay),
        p.get(ParamId::ValveMinOn),
        1.0 / f64::from(ROBOT_BASE_HZ),
    )
}

fn weights(p: &Params) -> AllocWeights {
    AllocWeights {
        force: p.get(ParamId::AllocForceWeight),
        torque: p.get(ParamId::AllocTorqueWeight),
        gas: p.get(ParamId::AllocGasWeight),
    }
}

impl<C: Controller> FlightSoftware<C> {
    /// Builds everything (the only place that sets up tables), starting in Safe.
    pub fn new(config: FswConfig, controller: C) -> Result<Self, InitError> {
        let params = Params::new();
        let sched = Scheduler::new(ROBOT_BASE_HZ, config.epoch, &ROBOT_GROUPS)
            .map_err(InitError::Schedule)?;
        let timing = valve_timing(&params);
        let modulator = Modulator::for_valves(&timing, true).map_err(InitError::Modulator)?;
        Ok(Self {
            sched,
            modes: ModeManager::new(),
            decoder: TcDecoder::new(),
            table: PatternTable::new(&config.geometry, weights(&params)),
            events: EventLog::new(),
            tlm: Telemetry::new(),
            geometry: config.geometry,
            rated: config.geometry,
            jets: JetHealth::new(&config.geometry),
            flow: [0.0; THRUSTER_COUNT],
            modulator,
            valves: ValveModel::new(timing),
            fdir: Fdir::new(config.fdir),
            verdict: Verdict {
                tripped: 0,
                response: FdirResponse::None,
                fault_latched: false,
                rvdt_stuck: None,
                thruster_weak: None,
                motor_dead: None,
            },
            controller,
            uplink: heapless::Deque::new(),
            downlink: Downlink::new(),
            hk: Housekeeping::new(),
            timetag: TimeSchedule::new(),
            tm_dropped_seen: 0,
            schedule: ValveSchedule::SHUT,
            schedule_tick: 0,
            frame: ActuatorFrame::SAFE,
            torque_cmd: [0.0; JOINT_COUNT],
            status: EstimatorStatus::default(),
            grippers: GripperManager::new(),
            fault_latched: false,
            vision_seq: None,
            vision_arrival: None,
            io: Inputs {
                sensors: SensorFrame::default(),
                calibration: config.calibration,
                params,
                new_vision: false,
                thrust: Wrench::ZERO,
                torque: [0.0; JOINT_COUNT],
            },
            slips_seen: 0,
            valve_slots: 0,
            uplink_dropped: 0,
            overflowed: heapless::Deque::new(),
            disabled_arms: 0,
            engaged_seen: 0,
        })
    }

    /// The current mode.
    pub fn mode(&self) -> Mode {
        self.modes.mode()
    }

    /// The scheduler (timing statistics, next release).
    pub fn scheduler(&self) -> &Scheduler<4> {
        &self.sched
    }

    /// When the next base tick is due: what a lockstep driver sets its clock to, and what a
    /// wall-clock runner sleeps until.
    pub fn next_release_time(&self) -> Instant {
        self.sched.next_release_time()
    }

    /// Live parameters.
    pub fn params(&self) -> &Params {
        &self.io.params
    }

    /// The event queue: what this tick raised until it ends, when it goes to the downlink.
    pub fn events(&self) -> &EventLog<EVENT_QUEUE> {
        &self.events
    }

    /// The telemetry points as last sampled.
    pub fn telemetry(&self) -> &Telemetry {
        &self.tlm
    }

    /// Which housekeeping structures are generated, and how often.
    pub fn housekeeping(&self) -> &Housekeeping {
        &self.hk
    }

    /// The time-based schedule (PUS 11).
    pub fn time_schedule(&self) -> &TimeSchedule {
        &self.timetag
    }

    /// The controller.
    pub fn controller(&self) -> &C {
        &self.controller
    }

    /// The controller, mutably (for a test or the simulator to steer a stand-in).
    pub fn controller_mut(&mut self) -> &mut C {
        &mut self.controller
    }

    /// The latest FDIR verdict.
    pub fn fdir_verdict(&self) -> &Verdict {
        &self.verdict
    }

    /// Arms disabled for a dead motor (bit per arm: joints 0, 1 are arm 0's).
    pub fn disabled_arms(&self) -> u8 {
        self.disabled_arms
    }

    /// The valve schedule of the current fast cycle.
    pub fn valve_schedule(&self) -> &ValveSchedule<SLOTS> {
        &self.schedule
    }

    /// Mean base wrench the valves are predicted to make over the current fast cycle (base
    /// frame), valve delays and minimum on-time included.
    pub fn thrust(&self) -> Wrench {
        self.io.thrust
    }

    /// Valve-seconds of gas spent since start (s), as the valve model predicts them flowing.
    pub fn gas_used(&self) -> f64 {
        self.valve_slots as f64 / f64::from(ROBOT_BASE_HZ)
    }

    /// Sets a parameter as the ground command does (bounds checked), and rebuilds what depends
    /// on it: the pattern table for the allocation weights, the modulator and valve model for the
    /// valve timing. For the binary to load its configuration before the first tick; it allocates
    /// nothing.
    pub fn set_param(&mut self, id: ParamId, value: f64) -> Result<(), ParamError> {
        self.io.params.set(id, value)?;
        match id {
            ParamId::AllocForceWeight | ParamId::AllocTorqueWeight | ParamId::AllocGasWeight => {
                self.table = PatternTable::new(&self.geometry, weights(&self.io.params));
            }
            ParamId::ValveMinOn | ParamId::ValveOpenDelay | ParamId::ValveCloseDelay => {
                let t = valve_timing(&self.io.params);
                if t != *self.valves.timing()
                    && let Ok(m) = Modulator::for_valves(&t, true)
                {
                    self.modulator = m;
                    self.valves.set_timing(t);
                }
            }
            _ => {}
        }
        Ok(())
    }

    /// A jet FDIR judged weak: the allocation counts it at `efficiency` (1) from the next fast
    /// cycle (a layout that would no longer make every wrench is not taken: the thruster-anomaly
    /// monitor answers that one), and the jet-health fit starts over on the new layout.
    fn derate(&mut self, jet: usize, efficiency: f64) {
        if let Some(g) = self.geometry.derated(jet, efficiency) {
            self.geometry = g;
            self.table = PatternTable::new(&self.geometry, weights(&self.io.params));
            self.jets.derated(jet, efficiency);
        }
    }

    /// Takes the next telemetry packet for the link into `out` (at least
    /// [`crate::protocol::pus::TM_MAX_LEN`] bytes): verification and events before housekeeping. Its
    /// length, or `None` when nothing waits.
    pub fn downlink(&mut self, out: &mut [u8]) -> Option<usize> {
        self.downlink.pop_packet(out)
    }

    /// Reports waiting for the link.
    pub fn downlink_len(&self) -> usize {
        self.downlink.len()
    }

    /// Reports dropped from the full downlink queue since start.
    pub fn downlink_dropped(&self) -> u32 {
        self.downlink.dropped()
    }

    /// Queues one uplinked packet for the next slow cycle; `false` if the queue is full: then
    /// the packet is dropped, counted, and refused at the next slow cycle with a PUS 1,2
    /// acceptance failure ([`Reject::UplinkFull`]) and a `command_rejected` event, so that the
    /// ground hears of every command not executed (past [`UPLINK_OVERFLOW`] refusals waiting,
    /// it is only counted: [`Fsw::uplink_dropped`]).
    pub fn uplink(&mut self, bytes: &[u8]) -> bool {
        let mut p = UplinkPacket {
            bytes: [0; UPLINK_MAX_LEN],
            len: bytes.len(),
        };
        let n = bytes.len().min(UPLINK_MAX_LEN);
        p.bytes[..n].copy_from_slice(&bytes[..n]);
        if self.uplink.push_back(p).is_err() {
            self.uplink_dropped = self.uplink_dropped.saturating_add(1);
            let _ = self.overflowed.push_back(RequestId::of(bytes));
            return false;
        }
        true
    }

    /// Uplinked packets dropped from the full queue since start.
    pub fn uplink_dropped(&self) -> u32 {
        self.uplink_dropped
    }

    /// Runs one base tick if it is due at `clock.now()`, measuring the groups with `clock`.
    /// Returns the actuator frame to write, or `None` when no tick is due yet.
    pub fn tick<K: Clock>(&mut self, clock: &K, sensors: &SensorFrame) -> Option<ActuatorFrame> {
        let now = clock.now();
        let rel = self.sched.poll(now)?;
        self.io.sensors = *sensors;
        if self.vision_seq != Some(sensors.vision.seq) {
            self.vision_seq = Some(sensors.vision.seq);
            self.vision_arrival = Some(now);
            self.io.new_vision = true;
        }
        for g in rel.slipped {
            let lost = self.sched.stats(g).map_or(0, |s| s.slips);
            self.events.emit(
                now,
                EventArgs::CycleSlip {
                    group: g.0,
                    lost: lost.min(u64::from(u32::MAX)) as u32,
                },
            );
        }
        for g in rel.due {
            // `g` came from this scheduler, so begin/end cannot fail; ignore rather than panic.
            let _ = self.sched.begin(g, clock.now());
            match g {
                FAST => self.fast(rel.time, rel.tick),
                MEDIUM => {
                    let ctx = self.io.context(rel.time, rel.tick, self.modes.mode());
                    self.controller.guidance(&ctx);
                }
                SLOW => self.slow(rel.time),
                HEALTH => self.health(rel.time),
                _ => {}
            }
            if let Ok(c) = self.sched.end(g, clock.now())
                && c.overrun
            {
                self.events.emit(now, EventArgs::Overrun { group: g.0 });
            }
        }
        let slot = rel.tick.saturating_sub(self.schedule_tick);
        // A frame older than the link timeout is no ground to act on: valves shut and motors
        // at zero from this tick, before FDIR's next sample takes the mode to Safe.
        let stale =
            now.seconds_since(self.io.sensors.stamp) > self.io.params.get(ParamId::LinkTimeout);
        if stale {
            self.frame.motor_dac = [0; JOINT_COUNT];
        }
        // A slot past the cycle's last reads shut (`slot` is bounded; the conversion keeps a
        // 32-bit target from wrapping a late tick into the cycle).
        let valves = match usize::try_from(slot) {
            Ok(s) if self.mode().thrusters_enabled() && !stale => self.schedule.slot(s),
            _ => 0,
        };
        let flowing = self.valves.step(valves);
        self.valve_slots += u64::from(flowing.count_ones());
        self.frame.seq = self.frame.seq.wrapping_add(1);
        self.frame.valves = valves;
        self.tlm.set(Point::Tick, rel.tick as f64);
        self.tlm.set(Point::Valves, f64::from(valves));
        while let Some(e) = self.events.pop() {
            self.downlink.event(&e);
        }
        Some(self.frame)
    }

    fn fast(&mut self, now: Instant, tick: u64) {
        let mode = self.modes.mode();
        let ctx = self.io.context(now, tick, mode);
        self.status = self.controller.estimate(&ctx);
        // The residual the estimate reports is of the thrust of the cycle just gone.
        self.jets.step(
            &self.geometry,
            &self.flow,
            self.status.base.theta,
            self.status.unmodelled_wrench,
            ctx.dt,
        );
        let demand = if mode.thrusters_enabled() {
            let d = self.controller.base_wrench(&ctx);
            self.schedule = self.modulator.plan(&self.table, d);
            d
        } else {
            self.modulator.force_shut();
            self.schedule = ValveSchedule::SHUT;
            Wrench::ZERO
        };
        self.schedule_tick = tick;
        // What the valves will actually push this cycle, delays and minimum on-time included.
        let flowing = self.valves.predict(&self.schedule);
        let thrust = flowing.mean_wrench(&self.table);
        self.flow = core::array::from_fn(|i| {
            (0..SLOTS)
                .filter(|&k| flowing.slot(k) & (1 << i) != 0)
                .count() as f64
                / SLOTS as f64
        });
        let arms = self.controller.arms(&ctx, &thrust);
        self.io.thrust = thrust;
        self.torque_cmd = arms.torque;
        let limit = self.io.params.get(ParamId::TorqueLimit);
        for j in 0..JOINT_COUNT {
            let t = arms.torque[j];
            let on = mode.arms_powered() && self.disabled_arms & (1 << (j / 2)) == 0;
            let t = if on && t.is_finite() {
                t.clamp(-limit, limit)
            } else {
                0.0
            };
            self.frame.motor_dac[j] = self.io.calibration.dac_counts(j, t);
            self.io.torque[j] = self.io.calibration.torque(j, self.frame.motor_dac[j]);
        }
        let grippers = self.grippers.step(&GripperInputs {
            mode,
            switches: self.io.sensors.grippers,
            seat_request: arms.seat_request,
        });
        for g in 0..8u32 {
            if grippers.missed & (1 << g) != 0 {
                self.events
                    .emit(now, EventArgs::GripperMiss { gripper: g as u8 });
            }
        }
        self.frame.gripper_extend = grippers.extend;
        let points = [
            (Point::DemandFx, demand.fx),
            (Point::DemandFy, demand.fy),
            (Point::DemandTz, demand.tz),
            (Point::ThrustFx, self.io.thrust.fx),
            (Point::ThrustFy, self.io.thrust.fy),
            (Point::ThrustTz, self.io.thrust.tz),
            (
                Point::Torque0,
                self.io.calibration.torque(0, self.frame.motor_dac[0]),
            ),
            (
                Point::Torque1,
                self.io.calibration.torque(1, self.frame.motor_dac[1]),
            ),
            (
                Point::Torque2,
                self.io.calibration.torque(2, self.frame.motor_dac[2]),
            ),
            (
                Point::Torque3,
                self.io.calibration.torque(3, self.frame.motor_dac[3]),
            ),
        ];
        for (p, v) in points {
            self.tlm.set(p, v);
        }
        self.tlm.set(Point::FastTick, tick as f64);
        self.controller.housekeeping(&mut self.tlm);
        self.io.new_vision = false;
        // A grasp is an event: the mode machine hears of a gripper seating or letting go in the
        // fast cycle its switch says so, not up to a slow period later (a capture completes
        // into TwoArmCarry at once). Every rule is checked, in its order, on the same facts.
        let engaged = self.engaged_count();
        if engaged != self.engaged_seen {
            self.engaged_seen = engaged;
            let facts = self.facts(now);
            if let Some(t) = self.modes.step(&facts) {
                self.mode_changed(&t, now);
            }
        }
    }

    /// How many gripper switches read engaged.
    fn engaged_count(&self) -> u8 {
        self.io
            .sensors
            .grippers
            .iter()
            .filter(|g| g.engaged)
            .count() as u8
    }

    fn facts(&self, now: Instant) -> Facts {
        let engaged = self.engaged_count();
        let pressure = self
            .io
            .calibration
            .pressure(self.io.sensors.tank_pressure_adc);
        let vision_fresh = self
            .vision_arrival
            .is_some_and(|t| now.seconds_since(t) <= self.io.params.get(ParamId::VisionTimeout));
        Facts {
            estimator_healthy: self.status.healthy,
            gas_ok: pressure >= self.io.params.get(ParamId::GasLowPressure)
                && !self.verdict.is_tripped(MonitorId::GasLow),
            grippers_engaged: engaged,
            target_tracked: self.status.target_tracked && vision_fresh,
            fault_latched: self.fault_latched,
            safe_requested: self.verdict.response == FdirResponse::Safe
                || arms_short(self.modes.mode(), self.disabled_arms),
            slew_complete: self.status.slew_complete,
            release_complete: self.status.release_complete,
        }
    }

    fn slow(&mut self, now: Instant) {
        while let Some(request) = self.overflowed.pop_front() {
            self.decoder.note_rejected();
            self.refused(now, request, Reject::UplinkFull);
        }
        let mut facts = self.facts(now);
        while let Some(p) = self.uplink.pop_front() {
            self.handle(&p, &facts, now);
            facts = self.facts(now);
        }
        for _ in 0..RELEASES_PER_CYCLE {
            match self.timetag.pop_due(now) {
                Some(Due::Release(s)) => {
                    let mut p = UplinkPacket {
                        bytes: [0; UPLINK_MAX_LEN],
                        len: s.packet().len(),
                    };
                    p.bytes[..p.len].copy_from_slice(s.packet());
                    self.handle(&p, &facts, now);
                    facts = self.facts(now);
                }
                Some(Due::Dropped(s)) => {
                    self.decoder.note_rejected();
                    self.refused(now, s.request, Reject::ReleaseDisabled);
                }
                None => break,
            }
        }
        let slips: u64 = (0..self.sched.len())
            .filter_map(|i| self.sched.stats(GroupId(i as u8)))
            .map(|s| s.slips)
            .sum();
        let inputs = FdirInputs {
            now,
            joint_angle: core::array::from_fn(|j| {
                self.io
                    .calibration
                    .angle(self.io.sensors.joint_angle_adc[j])
            }),
            joint_torque_cmd: self.torque_cmd,
            innovation: self.status.innovation,
            last_vision: self.vision_arrival,
            tank_pressure: self
                .io
                .calibration
                .pressure(self.io.sensors.tank_pressure_adc),
            accel_expected: self.status.accel_expected,
            accel_observed: self.status.accel_observed,
            new_slips: slips - self.slips_seen.min(slips),
            battery_voltage: self
                .io
                .calibration
                .battery_voltage(self.io.sensors.battery_voltage_adc),
            rvdt_residual: self.status.rvdt_residual,
            sensor_age: now.seconds_since(self.io.sensors.stamp),
            jet_suspect: self.jets.suspect(),
            motor_fit: self.status.motor_fit,
        };
        self.slips_seen = slips;
        self.verdict = self
            .fdir
            .evaluate(&inputs, &self.io.params, &mut self.events);
        self.fault_latched |= self.verdict.fault_latched;
        if let Some(joint) = self.verdict.rvdt_stuck {
            let ctx = self
                .io
                .context(now, self.sched.next_tick(), self.modes.mode());
            self.controller
                .on_isolation(&Isolation::RvdtStuck { joint }, &ctx);
        }
        if let Some((jet, efficiency)) = self.verdict.thruster_weak {
            self.derate(usize::from(jet), efficiency);
        }
        if let Some(joint) = self.verdict.motor_dead {
            self.disabled_arms |= 1 << (joint / 2);
            let ctx = self
                .io
                .context(now, self.sched.next_tick(), self.modes.mode());
            self.controller
                .on_isolation(&Isolation::MotorDead { joint }, &ctx);
        }
        let facts = self.facts(now);
        if let Some(t) = self.modes.step(&facts) {
            self.mode_changed(&t, now);
        }
        let overruns: u64 = (0..self.sched.len())
            .filter_map(|i| self.sched.stats(GroupId(i as u8)))
            .map(|s| s.overruns)
            .sum();
        let points = [
            (Point::Mode, f64::from(self.modes.mode() as u8)),
            (Point::Slips, slips as f64),
            (Point::Overruns, overruns as f64),
            (Point::GasUsed, self.gas_used()),
            (Point::TankPressure, inputs.tank_pressure),
            (
                Point::Battery,
                self.io
                    .calibration
                    .battery_voltage(self.io.sensors.battery_voltage_adc),
            ),
            (Point::GrippersEngaged, f64::from(facts.grippers_engaged)),
            (Point::CmdAccepted, f64::from(self.decoder.accepted())),
            (Point::CmdRejected, f64::from(self.decoder.rejected())),
            (Point::EventsDropped, f64::from(self.events.dropped())),
            (Point::FdirTripped, f64::from(self.verdict.tripped)),
            (Point::TmDropped, f64::from(self.downlink.dropped())),
        ];
        for (p, v) in points {
            self.tlm.set(p, v);
        }
        let due = self.hk.step();
        for sid in 0..HK_COUNT as u8 {
            if due & (1 << sid) != 0 {
                self.downlink.housekeeping(now, sid, &self.tlm);
            }
        }
        let dropped = self.downlink.dropped();
        if dropped > self.tm_dropped_seen {
            self.tm_dropped_seen = dropped;
            self.events
                .emit(now, EventArgs::DownlinkOverflow { dropped });
        }
    }

    fn health(&mut self, now: Instant) {
        if let Some(s) = self.sched.stats(FAST) {
            self.tlm.set(Point::FastMaxExec, s.max_exec.as_secs_f64());
            self.tlm.set(Point::FastLastExec, s.last_exec.as_secs_f64());
        }
        for (group, point) in [
            (MEDIUM, Point::MediumMaxExec),
            (SLOW, Point::SlowMaxExec),
            (HEALTH, Point::HealthMaxExec),
        ] {
            if let Some(s) = self.sched.stats(group) {
                self.tlm.set(point, s.max_exec.as_secs_f64());
            }
        }
        self.events.emit(
            now,
            EventArgs::Heartbeat {
                mode: self.modes.mode(),
            },
        );
    }

    /// Delivers a mode change, once, to every component that acts on it.
    fn mode_changed(&mut self, t: &Transition, now: Instant) {
        self.grippers.on_transition(t);
        let ctx = self.io.context(now, self.sched.next_tick(), t.to);
        self.controller.on_transition(t, &ctx);
        self.events.emit(
            now,
            EventArgs::ModeChanged {
                from: t.from,
                to: t.to,
            },
        );
    }

    fn deliver(&mut self, c: ControllerCommand, now: Instant) {
        let ctx = self
            .io
            .context(now, self.sched.next_tick(), self.modes.mode());
        self.controller.on_command(&c, &ctx);
    }

    /// An acceptance failure: its report and event.
    fn refused(&mut self, now: Instant, request: RequestId, reason: Reject) {
        self.downlink
            .verification(now, Stage::Accepted, request, Err(reason));
        self.events.emit(
            now,
            EventArgs::CommandRejected {
                reason,
                seq: seq_of(request),
            },
        );
    }

    /// Decodes, checks and executes one telecommand, reporting each stage of its verification.
    fn handle(&mut self, p: &UplinkPacket, facts: &Facts, now: Instant) {
        let decoded = match p.bytes.get(..p.len) {
            Some(bytes) => self
                .decoder
                .decode_request(bytes, self.modes.mode(), &self.io.params),
            None => {
                self.decoder.note_rejected();
                Err(crate::protocol::pus::TcRefusal {
                    request: RequestId::NONE,
                    reason: Reject::TooLong { len: p.len },
                })
            }
        };
        let tc = match decoded {
            Ok(tc) => tc,
            Err(r) => return self.refused(now, r.request, r.reason),
        };
        let request = tc.request();
        self.downlink
            .verification(now, Stage::Accepted, request, Ok(()));
        self.downlink
            .verification(now, Stage::Started, request, Ok(()));
        let result = match tc {
            Accepted::Command(tc) => self.execute(&tc, facts, now),
            Accepted::Schedule { tc, .. } => self.schedule(&tc, now),
        };
        self.decoder.executed(request, result);
        self.downlink
            .verification(now, Stage::Completed, request, result);
        match (result, tc) {
            (Ok(()), Accepted::Command(tc)) => {
                self.events.emit(
                    now,
                    EventArgs::CommandAccepted {
                        opcode: tc.command.opcode(),
                        seq: request.seq(),
                    },
                );
            }
            // A scheduling request has no opcode: its verification reports say it.
            (Ok(()), Accepted::Schedule { .. }) => {}
            (Err(reason), _) => {
                self.events.emit(
                    now,
                    EventArgs::CommandRejected {
                        reason,
                        seq: seq_of(request),
                    },
                );
            }
        }
    }

    /// Executes a scheduling request (PUS 11).
    fn schedule(&mut self, tc: &ScheduleTc<'_>, now: Instant) -> Result<(), Reject> {
        match tc {
            ScheduleTc::Enable => self.timetag.set_enabled(true),
            ScheduleTc::Disable => self.timetag.set_enabled(false),
            ScheduleTc::Reset => self.timetag.reset(),
            ScheduleTc::Insert(a) => self.timetag.insert(now, a)?,
            ScheduleTc::Delete(r) => self.timetag.delete(r)?,
        }
        Ok(())
    }

    fn execute(&mut self, tc: &Tc, facts: &Facts, now: Instant) -> Result<(), Reject> {
        match tc.command {
            Command::NoOp {} => {
                self.downlink.alive(now);
            }
            Command::SetMode { mode } => {
                let t = self.modes.command(mode, facts).map_err(|reason| {
                    self.events
                        .emit(now, EventArgs::ModeRejected { to: mode, reason });
                    Reject::Mode(reason)
                })?;
                self.mode_changed(&t, now);
            }
            Command::SetParam { param: id, value } => {
                self.set_param(id, value).map_err(Reject::Param)?;
                let value = value as f32;
                self.events
                    .emit(now, EventArgs::ParameterSet { param: id, value });
            }
            Command::SetStationPoint { x, y, theta } => self.deliver(
                ControllerCommand::SetStationPoint(Pose2 { x, y, theta }),
                now,
            ),
            Command::Gripper { index, extend } => self.grippers.command(index, extend),
            Command::SetSqueeze { force } => {
                self.deliver(ControllerCommand::SetSqueeze(force), now)
            }
            Command::MoveObject {
                dx,
                dy,
                dtheta,
                duration,
            } => {
                let m = ObjectMove {
                    dx,
                    dy,
                    dtheta,
                    duration,
                };
                self.deliver(ControllerCommand::MoveObject(m), now)
            }
            Command::ClearFaults {} => {
                self.fdir.clear_all();
                self.geometry = self.rated;
                self.table = PatternTable::new(&self.geometry, weights(&self.io.params));
                self.jets.restart();
                self.fault_latched = false;
                self.verdict = Verdict {
                    tripped: 0,
                    response: FdirResponse::None,
                    fault_latched: false,
                    rvdt_stuck: None,
                    thruster_weak: None,
                    motor_dead: None,
                };
            }
            Command::ResetStats {} => self.sched.reset_stats(),
            Command::HkEnable { structure } => self.hk.set_enabled(structure, true),
            Command::HkDisable { structure } => self.hk.set_enabled(structure, false),
            Command::HkInterval {
                structure,
                interval,
            } => {
                // The dictionary holds the interval to 0.1..60 s, so the count fits.
                let cycles = libm::round(interval / HK_INTERVAL_S_PER_COUNT) as u16;
                self.hk.set_interval(structure, cycles);
            }
            Command::ReportParam { param } => {
                self.downlink
                    .parameter(now, param, self.io.params.get(param));
            }
        }
        Ok(())
    }
}

/// A request's sequence count for an event, unless it is no telecommand.
fn seq_of(r: RequestId) -> Sequence {
    Sequence((r != RequestId::NONE).then_some(r.seq()))
}

/// Whether `mode` cannot go on with the arms `disabled` leaves (bit per arm): a closed-chain
/// carry needs both; Capture and EndpointTrack need one. Station keeping and slewing need none.
fn arms_short(mode: Mode, disabled: u8) -> bool {
    match mode {
        Mode::TwoArmCarry => disabled & 0b11 != 0,
        Mode::Capture | Mode::EndpointTrack => disabled & 0b11 == 0b11,
        _ => false,
    }
}

/// Representative calibration for tests and bring-up: 12-bit-ish scales (assumed values).
pub const TEST_CALIBRATION: Calibration = Calibration {
    angle_rad_per_count: 1e-4,
    rate_rad_s_per_count: 1e-3,
    motor_nm_per_count: [1e-3; JOINT_COUNT],
    pressure_pa_per_count: 500.0,
    battery_v_per_count: 0.01,
};

#[cfg(test)]
mod tests {
    use super::*;
    use crate::base::time::LockstepClock;
    use crate::dict::events::EventId;
    use crate::protocol::pus::{Report, TM_MAX_LEN, TcBytes, decode_tm, encode_tc as encode};

    /// Everything the downlink holds, read back as the ground reads it.
    fn reports(fsw: &mut FlightSoftware<impl Controller>) -> std::vec::Vec<Report> {
        let mut buf = [0u8; TM_MAX_LEN];
        let mut out = std::vec::Vec::new();
        while let Some(n) = fsw.downlink(&mut buf) {
            let tm = decode_tm(&buf[..n]).expect("the flight software's own packets decode");
            out.push(tm.report);
        }
        out
    }

    /// The verification failures among `r`, with their stage, in order.
    fn failures(r: &[Report]) -> std::vec::Vec<(Stage, Reject)> {
        r.iter()
            .filter_map(|r| match r {
                Report::Verification {
                    stage,
                    result: Err(reason),
                    ..
                } => Some((*stage, *reason)),
                _ => None,
            })
            .collect()
    }

    fn config() -> FswConfig {
        FswConfig {
            epoch: Instant::EPOCH,
            geometry: ThrusterGeometry::square_pairs(0.25, 1.0).unwrap(),
            calibration: TEST_CALIBRATION,
            fdir: FdirConfig::with_joint_limits([(-2.5, 2.5); JOINT_COUNT]),
        }
    }

    fn healthy() -> FixedController {
        FixedController {
            status: EstimatorStatus {
                healthy: true,
                target_tracked: true,
                ..EstimatorStatus::default()
            },
            wrench: Wrench::new(0.3, -0.1, 0.02),
            arms: ArmCommand {
                torque: [0.5, -0.2, 5.0, f64::NAN],
                seat_request: 0,
            },
        }
    }

    /// Sensors with a full tank and a fresh vision packet every 40 ms.
    fn sensors(k: u64) -> SensorFrame {
        let mut s = SensorFrame {
            tank_pressure_adc: 2000,
            battery_voltage_adc: 2400,
            ..SensorFrame::default()
        };
        s.vision.seq = (k / 40) as u32;
        // Sampled at its tick (epoch 0, 1 kHz), as the plant's are.
        s.stamp = Instant::from_nanos(k * 1_000_000);
        s.seq = k as u32;
        s
    }

    /// Runs ticks until `until` (exclusive), uplinking `cmds` at their ticks; returns the frames
    /// of the last 64 ticks.
    fn run(
        fsw: &mut FlightSoftware<FixedController>,
        clock: &mut LockstepClock,
        from: u64,
        until: u64,
        cmds: &[(u64, TcBytes)],
    ) -> heapless::Vec<ActuatorFrame, 64> {
        let mut out = heapless::Deque::<ActuatorFrame, 64>::new();
        for k in from..until {
            for (_, c) in cmds.iter().filter(|(t, _)| *t == k) {
                fsw.uplink(c);
            }
            clock.set(fsw.next_release_time());
            let f = fsw.tick(clock, &sensors(k)).unwrap();
            if out.is_full() {
                out.pop_front();
            }
            let _ = out.push_back(f);
        }
        out.iter().copied().collect()
    }

    /// The accessors read the live state: the housekeeping the ground commanded, and every
    /// event queued, each of which came down.
    #[test]
    fn the_housekeeping_and_event_accessors_read_the_live_state() {
        let (mut fsw, mut clock) = fresh();
        let off = encode(1, &Command::HkDisable { structure: 1 });
        let slower = encode(
            2,
            &Command::HkInterval {
                structure: 0,
                interval: 2.5,
            },
        );
        run(&mut fsw, &mut clock, 0, 1100, &[(10, off), (20, slower)]);
        assert_eq!(fsw.disabled_arms(), 0, "both arms healthy");
        let hk = fsw.housekeeping();
        assert!(!hk.enabled(1) && hk.enabled(0));
        assert_eq!(f64::from(hk.interval(0)) * HK_INTERVAL_S_PER_COUNT, 2.5);
        let events = reports(&mut fsw)
            .iter()
            .filter(|r| matches!(r, Report::Event(_)))
            .count();
        assert!(events >= 2, "{events} events");
        assert_eq!(fsw.events().emitted() as usize, events);
    }

    /// The fast cycle tells the controller its own period: four base ticks of 1 ms.
    #[test]
    fn the_controller_is_told_the_fast_cycles_period() {
        struct Recording(FixedController, f64, u32);
        impl Controller for Recording {
            fn estimate(&mut self, ctx: &FastContext<'_>) -> EstimatorStatus {
                self.1 = ctx.dt;
                self.0.estimate(ctx)
            }
            fn guidance(&mut self, _: &FastContext<'_>) {
                self.2 += 1;
            }
            fn base_wrench(&mut self, ctx: &FastContext<'_>) -> Wrench {
                self.0.base_wrench(ctx)
            }
            fn arms(&mut self, ctx: &FastContext<'_>, w: &Wrench) -> ArmCommand {
                self.0.arms(ctx, w)
            }
        }
        let mut fsw = FlightSoftware::new(config(), Recording(healthy(), 0.0, 0)).unwrap();
        let mut clock = LockstepClock::new(Instant::EPOCH);
        for k in 0..100 {
            clock.set(fsw.next_release_time());
            fsw.tick(&clock, &sensors(k)).unwrap();
        }
        assert_eq!(fsw.controller().1, 0.004);
        // And guidance runs at 50 Hz: five times in 100 ms.
        assert_eq!(fsw.controller().2, 5);
    }

    /// The gas spent is the valve model's flowing time over the valve commands sent (1 ms a
    /// tick); the downlink's accessors count what waits and what was dropped.
    #[test]
    fn gas_is_the_valves_open_time_and_the_downlink_counts_what_waits() {
        let (mut fsw, mut clock) = fresh();
        let (idle, keep) = idle_and_keep();
        // The valve model's own tests hold its delays; here a second one is fed the frames.
        let mut model = ValveModel::new(*fsw.valves.timing());
        let (mut open_ms, mut flow_ms, mut checked) = (0u32, 0u32, 0u32);
        let mut cycle: Option<([f64; THRUSTER_COUNT], [f64; THRUSTER_COUNT])> = None;
        for k in 0..4000 {
            match k {
                150 => fsw.uplink(&idle),
                250 => fsw.uplink(&keep),
                _ => true,
            };
            clock.set(fsw.next_release_time());
            let valves = fsw.tick(&clock, &sensors(k)).unwrap().valves;
            open_ms += valves.count_ones();
            let flowing = model.step(valves);
            flow_ms += flowing.count_ones();
            // Each fast cycle's predicted share of its slots that each jet flows is what the
            // valves then do in them.
            if fsw.schedule_tick == k {
                if let Some((predicted, seen)) = cycle
                    && k >= 300
                {
                    let seen: [f64; THRUSTER_COUNT] = seen;
                    assert_eq!(
                        predicted,
                        seen.map(|n| n / SLOTS as f64),
                        "cycle before {k}"
                    );
                    checked += 1;
                }
                cycle = Some((fsw.flow, [0.0; THRUSTER_COUNT]));
            }
            if let Some((_, seen)) = &mut cycle {
                for (i, n) in seen.iter_mut().enumerate() {
                    *n += f64::from(flowing >> i & 1);
                }
            }
        }
        assert!(checked > 900, "{checked} cycles checked");
        assert_eq!(fsw.mode(), Mode::StationKeep);
        let flowed = fsw.gas_used();
        assert!(
            flowed > 1.0 && open_ms > 1000,
            "{flowed} valve-s, {open_ms} ms commanded"
        );
        assert!(
            (flowed - f64::from(flow_ms) * 1e-3).abs() < 1e-12,
            "{flowed} vs {flow_ms} ms"
        );
        let waiting = fsw.downlink_len();
        assert_eq!((reports(&mut fsw).len(), fsw.downlink_len()), (waiting, 0));
        // Four seconds never drained: the full queue dropped reports, and says how many.
        assert!(waiting > 0);
        assert!(fsw.downlink_dropped() > 1, "{}", fsw.downlink_dropped());
    }

    /// A start-up error says which part of the configuration is wrong, and keeps its cause.
    #[test]
    fn start_up_errors_say_what_is_wrong_and_keep_the_cause() {
        use core::error::Error;
        let e = InitError::Schedule(ScheduleError::NoGroups);
        assert!(
            e.to_string()
                .starts_with("the rate-group schedule is invalid: "),
            "{e}"
        );
        assert_eq!(
            e.source().map(std::string::ToString::to_string),
            Some(ScheduleError::NoGroups.to_string())
        );
        let e = InitError::Modulator(ModulatorError::ZeroMinOn);
        assert!(
            e.to_string()
                .starts_with("the valve modulator settings are invalid: "),
            "{e}"
        );
        assert!(e.source().is_some());
    }

    /// A clock that moves on by a microsecond at every reading: each rate group's run, timed
    /// from its begin to its end, lasts exactly one.
    struct SteppingClock(core::cell::Cell<Instant>);

    impl Clock for SteppingClock {
        fn now(&self) -> Instant {
            let t = self.0.get();
            self.0.set(t + crate::base::time::Duration::from_micros(1));
            t
        }
    }

    /// The health cycle (1 Hz) writes every rate group's longest run into the timing points
    /// and sends a heartbeat with the mode; before its first cycle neither is there. Its own
    /// run is timed when it ends, so its figure comes a cycle later than the others'.
    #[test]
    fn the_health_cycle_reports_each_groups_longest_run_and_a_heartbeat() {
        let mut fsw = FlightSoftware::new(config(), healthy()).unwrap();
        let clock = SteppingClock(core::cell::Cell::new(Instant::EPOCH));
        let points = [
            Point::FastMaxExec,
            Point::FastLastExec,
            Point::MediumMaxExec,
            Point::SlowMaxExec,
            Point::HealthMaxExec,
        ];
        let heartbeats = |fsw: &mut FlightSoftware<FixedController>| {
            reports(fsw)
                .iter()
                .filter(|r| {
                    matches!(r, Report::Event(e)
                        if e.args == EventArgs::Heartbeat { mode: Mode::Safe })
                })
                .count()
        };
        for k in 0..1004 {
            clock.0.set(fsw.next_release_time());
            fsw.tick(&clock, &sensors(k)).unwrap();
            if k == 2 {
                for p in points {
                    assert_eq!(fsw.telemetry().get(p), 0.0, "{p:?} before the health cycle");
                }
                assert_eq!(heartbeats(&mut fsw), 0);
            }
            if k == 3 {
                // The first health cycle.
                assert_eq!(fsw.telemetry().get(Point::HealthMaxExec), 0.0);
                assert_ne!(fsw.telemetry().get(Point::SlowMaxExec), 0.0);
                assert_eq!(heartbeats(&mut fsw), 1);
            }
        }
        // Points are kept as f32, the downlink's width.
        for p in points {
            assert_eq!(fsw.telemetry().get(p), f64::from(1e-6_f32), "{p:?}");
        }
        assert_eq!(heartbeats(&mut fsw), 1);
    }

    /// The modes that cannot go on with the arms left: every mode and arm mask.
    #[test]
    fn the_modes_short_of_arms() {
        for mode in Mode::ALL {
            assert!(!arms_short(mode, 0), "{mode}");
            for one in [0b01, 0b10] {
                assert_eq!(
                    arms_short(mode, one),
                    mode == Mode::TwoArmCarry,
                    "{mode} {one}"
                );
            }
            let none_left = matches!(
                mode,
                Mode::TwoArmCarry | Mode::Capture | Mode::EndpointTrack
            );
            assert_eq!(arms_short(mode, 0b11), none_left, "{mode}");
        }
    }

    /// Station keeping is refused as soon as the tank reads below the gas-low pressure, before
    /// the gas-low monitor has judged it.
    #[test]
    fn a_low_tank_refuses_station_keeping_at_once() {
        let (mut fsw, mut clock) = fresh();
        let (idle, keep) = idle_and_keep();
        for k in 0..320 {
            match k {
                150 => fsw.uplink(&idle),
                295 => fsw.uplink(&keep),
                _ => true,
            };
            let mut s = sensors(k);
            if k >= 290 {
                s.tank_pressure_adc = 0;
            }
            clock.set(fsw.next_release_time());
            fsw.tick(&clock, &s).unwrap();
        }
        assert_eq!(fsw.mode(), Mode::Idle);
        assert!(!fsw.verdict.is_tripped(MonitorId::GasLow));
        // Accepted and started; refused by the mode logic at completion.
        assert_eq!(
            failures(&reports(&mut fsw)),
            [(
                Stage::Completed,
                Reject::Mode(crate::components::modes::ModeReject::GasLow)
            )]
        );
    }

    /// A gripper's switch changing makes the mode machine look at once, but only then: a gas
    /// low that comes later waits for the slow cycle, as every other automatic rule does.
    #[test]
    fn a_grasp_change_is_heard_in_its_fast_cycle_and_nothing_else_is() {
        let (mut fsw, mut clock) = fresh();
        let (idle, keep) = idle_and_keep();
        let mut changes = std::vec::Vec::new();
        let mut mode_at_seat = None;
        for k in 0..420 {
            match k {
                150 => fsw.uplink(&idle),
                295 => fsw.uplink(&keep),
                _ => true,
            };
            let mut s = sensors(k);
            s.grippers[0].engaged = k >= 320;
            if k >= 330 {
                s.tank_pressure_adc = 0;
            }
            clock.set(fsw.next_release_time());
            fsw.tick(&clock, &s).unwrap();
            if k == 325 {
                mode_at_seat = Some(fsw.mode());
            }
            for r in reports(&mut fsw) {
                if let Report::Event(e) = r
                    && let EventArgs::ModeChanged { from, to } = e.args
                {
                    changes.push((from, to, e.time));
                }
            }
        }
        // The seat at 320 was looked at (nothing to do with the gas still there) ...
        assert_eq!(mode_at_seat, Some(Mode::StationKeep));
        let at = |ms: u64| Instant::EPOCH + crate::base::time::Duration::from_millis(ms);
        // ... and the tank read low from 330 leaves station keeping at the slow cycle of 402,
        // for Release since a gripper holds something.
        assert_eq!(
            changes,
            [
                (Mode::Safe, Mode::Idle, at(202)),
                (Mode::Idle, Mode::StationKeep, at(302)),
                (Mode::StationKeep, Mode::Release, at(402)),
            ]
        );
    }

    /// Each enabled structure comes down once per interval of slow cycles, a disabled one
    /// never; a drained link never tells of an overflow, and one left undrained does, with the
    /// count dropped.
    #[test]
    fn housekeeping_comes_down_per_interval_and_an_overflow_is_told() {
        let (mut fsw, mut clock) = fresh();
        let defaults = Housekeeping::new();
        let mut counts = [0u32; HK_COUNT];
        let mut overflow_events = 0;
        let slow_cycles = 200;
        for k in 0..slow_cycles * 100 {
            clock.set(fsw.next_release_time());
            fsw.tick(&clock, &sensors(k)).unwrap();
            for r in reports(&mut fsw) {
                match r {
                    Report::Housekeeping { sid, .. } => counts[usize::from(sid)] += 1,
                    Report::Event(e) if e.id() == EventId::DownlinkOverflow => overflow_events += 1,
                    _ => {}
                }
            }
        }
        for sid in 0..HK_COUNT as u8 {
            let want = if defaults.enabled(sid) {
                (slow_cycles as u32).div_ceil(u32::from(defaults.interval(sid)))
            } else {
                0
            };
            let got = counts[usize::from(sid)];
            assert!(
                got.abs_diff(want) <= 1,
                "structure {sid}: {got} reports, {want} due"
            );
        }
        assert!(counts.iter().filter(|&&n| n > 0).count() >= 2, "{counts:?}");
        assert_eq!(overflow_events, 0, "a drained link overflowed");
        assert_eq!(fsw.downlink_dropped(), 0);
        // Four seconds undrained.
        for k in slow_cycles * 100..slow_cycles * 100 + 4000 {
            clock.set(fsw.next_release_time());
            fsw.tick(&clock, &sensors(k)).unwrap();
        }
        let dropped = fsw.downlink_dropped();
        let told: std::vec::Vec<u32> = reports(&mut fsw)
            .iter()
            .filter_map(|r| match r {
                Report::Event(e) => match e.args {
                    EventArgs::DownlinkOverflow { dropped } => Some(dropped),
                    _ => None,
                },
                _ => None,
            })
            .collect();
        assert!(!told.is_empty() && dropped > 0, "{told:?} of {dropped}");
        assert!(
            told.iter().all(|&n| n > 0 && n <= dropped),
            "{told:?} of {dropped}"
        );
    }

    /// Healthy flight software at the epoch and its clock.
    fn fresh() -> (FlightSoftware<FixedController>, LockstepClock) {
        let fsw = FlightSoftware::new(config(), healthy()).unwrap();
        (fsw, LockstepClock::new(Instant::EPOCH))
    }

    /// The two commands that take the flight software from Safe to station keeping.
    fn idle_and_keep() -> (TcBytes, TcBytes) {
        let idle = encode(1, &Command::SetMode { mode: Mode::Idle });
        let keep = encode(
            2,
            &Command::SetMode {
                mode: Mode::StationKeep,
            },
        );
        (idle, keep)
    }

    /// Flight software whose controller's motor fit shows `joint`'s torque not acting (0.9 of
    /// its command lost), from the epoch.
    fn with_dead_motor(joint: usize) -> (FlightSoftware<FixedController>, LockstepClock) {
        let mut sick = healthy();
        sick.status.motor_fit[joint] = MotorFit {
            lost: 0.9,
            drive: 0.2,
        };
        let fsw = FlightSoftware::new(config(), sick).unwrap();
        (fsw, LockstepClock::new(Instant::EPOCH))
    }

    /// The same for arm 1: joint 2's motor dead disables arm 1 alone.
    #[test]
    fn a_dead_motor_on_arm_1_disables_arm_1() {
        let (mut fsw, mut clock) = with_dead_motor(2);
        let idle = encode(1, &Command::SetMode { mode: Mode::Idle });
        let frames = run(&mut fsw, &mut clock, 0, 250, &[(150, idle)]);
        assert_eq!(fsw.disabled_arms(), 0b10);
        let dac = frames.last().unwrap().motor_dac;
        assert_eq!((dac[2], dac[3]), (0, 0));
        assert!(dac[0] != 0 && dac[1] != 0, "{dac:?}");
    }

    /// A motor fit that shows joint 1's torque not acting: after the monitor's three slow
    /// samples the motor is evented dead and arm 0 (joints 0 and 1) is sent nothing from then
    /// on, in every powered mode, while arm 1 keeps its torques and the mode stays; a ground
    /// clear of the faults does not power the arm again.
    #[test]
    fn a_dead_motor_disables_its_arm_and_the_other_goes_on() {
        let (mut fsw, mut clock) = with_dead_motor(1);
        let (idle, keep) = idle_and_keep();
        // Idle at tick 150 (slow cycle 200), station keeping at 250 (slow cycle 300).
        let frames = run(&mut fsw, &mut clock, 0, 250, &[(150, idle)]);
        assert_eq!(fsw.mode(), Mode::Idle);
        assert_eq!(
            fsw.disabled_arms(),
            0b01,
            "three samples of the fit: 0, 100, 200"
        );
        assert_eq!(frames.last().unwrap().motor_dac, [0, 0, 2000, 0]);
        let dead: std::vec::Vec<_> = reports(&mut fsw)
            .into_iter()
            .filter_map(|r| match r {
                Report::Event(e) if e.id() == EventId::MotorDead => Some(e),
                _ => None,
            })
            .collect();
        assert_eq!(dead.len(), 1);
        assert_eq!(
            dead[0].args,
            EventArgs::MotorDead {
                joint: 1,
                arm: 0,
                lost: 0.9
            }
        );
        // The slow group is released 2 ms into its period.
        assert_eq!(dead[0].time, Instant::from_nanos(202_000_000));
        let clear = encode(3, &Command::ClearFaults {});
        let frames = run(&mut fsw, &mut clock, 250, 500, &[(250, keep), (350, clear)]);
        assert_eq!(fsw.mode(), Mode::StationKeep);
        for f in &frames {
            assert_eq!(f.motor_dac, [0, 0, 2000, 0]);
        }
        assert_eq!(fsw.disabled_arms(), 0b01);
    }

    /// The events of `id` among `r`, in order.
    fn events_of(r: &[Report], id: EventId) -> std::vec::Vec<crate::dict::events::Event> {
        r.iter()
            .filter_map(|r| match r {
                Report::Event(e) if e.id() == id => Some(*e),
                _ => None,
            })
            .collect()
    }

    /// Releases lost at once are counted once: the slow sample after them sees four new slips and the next ones none, so the cycle-slip monitor (three samples in a row)
    /// never trips and the mode stays; the slips telemetry keeps the total.
    #[test]
    fn a_burst_of_slips_is_counted_once() {
        let (mut fsw, mut clock) = fresh();
        let (idle, keep) = idle_and_keep();
        run(&mut fsw, &mut clock, 0, 400, &[(150, idle), (250, keep)]);
        assert_eq!(fsw.mode(), Mode::StationKeep);
        reports(&mut fsw);
        // Ticks 400 to 404 are never polled, and with them four releases: the fast group's at
        // 400 and 404, the medium group's at 401 and the slow group's at 402.
        clock.set(Instant::from_nanos(405_000_000));
        fsw.tick(&clock, &sensors(405)).unwrap();
        run(&mut fsw, &mut clock, 406, 1000, &[]);
        let r = reports(&mut fsw);
        let slips = events_of(&r, EventId::CycleSlip);
        // The first is evented; the event's rate limit holds back the rest of the burst.
        assert_eq!(slips.len(), 1, "{slips:?}");
        assert!(
            matches!(slips[0].args, EventArgs::CycleSlip { group: 0, lost: 2 }),
            "{:?}",
            slips[0].args
        );
        assert_eq!(events_of(&r, EventId::SlipsPersistent), []);
        assert_eq!(fsw.mode(), Mode::StationKeep);
        assert_eq!(fsw.telemetry().get(Point::Slips), 4.0);
    }

    /// A plunger the ground drove out that reaches full stroke without seating is a miss: one
    /// event naming that gripper, its drive off from the same cycle.
    #[test]
    fn a_gripper_that_finds_no_cup_is_evented_once_by_its_index() {
        let (mut fsw, mut clock) = fresh();
        let idle = encode(1, &Command::SetMode { mode: Mode::Idle });
        let out = encode(
            2,
            &Command::Gripper {
                index: 1,
                extend: true,
            },
        );
        let frames = run(&mut fsw, &mut clock, 0, 350, &[(150, idle), (250, out)]);
        assert_eq!(frames.last().unwrap().gripper_extend, 0b10);
        reports(&mut fsw);
        for k in 350..450 {
            let mut s = sensors(k);
            s.grippers[0].retracted = true;
            // Full stroke from tick 372, a fast release.
            s.grippers[1].extended = k >= 372;
            clock.set(fsw.next_release_time());
            let f = fsw.tick(&clock, &s).unwrap();
            assert_eq!(f.gripper_extend, if k < 372 { 0b10 } else { 0 }, "tick {k}");
        }
        let missed = events_of(&reports(&mut fsw), EventId::GripperMiss);
        assert_eq!(missed.len(), 1, "{missed:?}");
        assert_eq!(missed[0].args, EventArgs::GripperMiss { gripper: 1 });
        assert_eq!(missed[0].time, Instant::from_nanos(372_000_000));
    }

    /// The target is tracked only while vision is fresh: with the estimator still saying it
    /// tracks, a camera silent for longer than the vision timeout (0.5 s) refuses Capture, and
    /// the same request with fresh packets is taken.
    #[test]
    fn capture_needs_a_fresh_vision_packet_as_well_as_a_track() {
        let capture = |seq| {
            encode(
                seq,
                &Command::SetMode {
                    mode: Mode::Capture,
                },
            )
        };
        for silent in [false, true] {
            let (mut fsw, mut clock) = fresh();
            let (idle, keep) = idle_and_keep();
            run(&mut fsw, &mut clock, 0, 400, &[(150, idle), (250, keep)]);
            assert_eq!(fsw.mode(), Mode::StationKeep);
            reports(&mut fsw);
            for k in 400..1100 {
                let mut s = sensors(k);
                if silent {
                    // The last packet came at tick 400.
                    s.vision.seq = sensors(400).vision.seq;
                }
                if k == 1000 {
                    fsw.uplink(&capture(3));
                }
                clock.set(fsw.next_release_time());
                fsw.tick(&clock, &s).unwrap();
            }
            let refused = failures(&reports(&mut fsw));
            if silent {
                assert_eq!(fsw.mode(), Mode::StationKeep);
                assert_eq!(
                    refused,
                    [(
                        Stage::Completed,
                        Reject::Mode(crate::components::modes::ModeReject::TargetNotTracked)
                    )]
                );
            } else {
                assert_eq!(fsw.mode(), Mode::Capture);
                assert_eq!(refused, []);
            }
        }
    }

    /// A jet derated to half is counted at half from the next fast cycle, and the allocation
    /// makes up for it: against valves whose jet really gives half (a model of its own, fed the
    /// frames), the mean wrench misses the demand before the derating and meets it after.
    #[test]
    fn a_derated_jet_is_made_up_for_by_the_allocation() {
        let (mut fsw, mut clock) = fresh();
        let (idle, keep) = idle_and_keep();
        run(&mut fsw, &mut clock, 0, 400, &[(150, idle), (250, keep)]);
        assert_eq!(fsw.mode(), Mode::StationKeep);
        let mut valves = ValveModel::new(valve_timing(&Params::new()));
        // Each jet's open ticks over 4 s (the minimum on-time makes a pattern that repeats
        // only over seconds) and the mean wrench of `truth` over them.
        let mut fly = |fsw: &mut FlightSoftware<FixedController>, from, truth: &PatternTable| {
            let mut open = [0u32; 8];
            let mut sum = Wrench::ZERO;
            for k in from..from + 4000 {
                clock.set(fsw.next_release_time());
                let f = fsw.tick(&clock, &sensors(k)).unwrap();
                for (j, n) in open.iter_mut().enumerate() {
                    *n += u32::from(f.valves >> j & 1);
                }
                sum += truth.wrench(valves.step(f.valves)) * (1.0 / 4000.0);
            }
            (open, sum)
        };
        let w = weights(&Params::new());
        let (open, _) = fly(&mut fsw, 400, &PatternTable::new(&config().geometry, w));
        let jet = (0..8).max_by_key(|&j| open[j]).unwrap();
        assert!(open[jet] > 400 && open[jet] < 2000, "{open:?}");
        let weak = PatternTable::new(&config().geometry.derated(jet, 0.5).unwrap(), w);
        let demand = healthy().wrench;
        let off = |w: Wrench| {
            let e = w - demand;
            e.fx.hypot(e.fy)
        };
        let (_, before) = fly(&mut fsw, 4400, &weak);
        assert!(
            off(before) > 0.04,
            "jet {jet} weak, not derated: {before:?}"
        );
        fsw.derate(jet, 0.5);
        let (_, after) = fly(&mut fsw, 8400, &weak);
        assert!(off(after) < 0.01, "jet {jet} weak and derated: {after:?}");
        assert!((after.tz - demand.tz).abs() < 0.003, "{after:?}");
    }

    /// Sensor frames that stop coming: the actuators off from the first tick the frame is older
    /// than the link timeout (20 ms), link loss evented and Safe at the next FDIR sample,
    /// latched; with the frames back, the ground clears the fault and the mode can be left.
    #[test]
    fn a_lost_link_shuts_the_actuators_at_once_and_goes_safe_until_cleared() {
        let (mut fsw, mut clock) = fresh();
        let idle = |seq| encode(seq, &Command::SetMode { mode: Mode::Idle });
        let keep = encode(
            2,
            &Command::SetMode {
                mode: Mode::StationKeep,
            },
        );
        run(&mut fsw, &mut clock, 0, 400, &[(150, idle(1)), (250, keep)]);
        assert_eq!(fsw.mode(), Mode::StationKeep);
        reports(&mut fsw);
        // The last frame to arrive was sampled at tick 399.
        let last = sensors(399);
        for k in 400..600 {
            clock.set(fsw.next_release_time());
            let f = fsw.tick(&clock, &last).unwrap();
            // Tick 419's frame is exactly the timeout old, still fresh; tick 420's is past it.
            if k <= 419 {
                assert_eq!(f.motor_dac, [500, -200, 2000, 0], "tick {k}: still fresh");
            } else {
                assert_eq!((f.valves, f.motor_dac), (0, [0; 4]), "tick {k}: stale");
            }
            // The FDIR sample at tick 502 sees a frame 103 ms old.
            let want = if k < 502 {
                Mode::StationKeep
            } else {
                Mode::Safe
            };
            assert_eq!(fsw.mode(), want, "tick {k}");
        }
        // (The stand-in controller's 5 N·m saturates the torque limit too.)
        let mut link = None;
        for r in reports(&mut fsw) {
            if let Report::Event(e) = r
                && e.id() == EventId::LinkLoss
            {
                assert!(link.replace(e).is_none(), "one link loss event");
            }
        }
        let e = link.expect("link loss evented");
        assert_eq!(e.time, Instant::from_nanos(502_000_000));
        assert!(matches!(e.args, EventArgs::LinkLoss { age } if (age - 0.103).abs() < 1e-6));
        // Frames again from tick 600: the fault stays latched until cleared.
        run(
            &mut fsw,
            &mut clock,
            600,
            850,
            &[
                (610, idle(3)),
                (650, encode(4, &Command::ClearFaults {})),
                (750, idle(5)),
            ],
        );
        // Each telecommand's final verification: 3 refused at completion, 4 and 5 completed.
        let ends: std::vec::Vec<(u16, Result<(), Reject>)> = reports(&mut fsw)
            .iter()
            .filter_map(|r| match r {
                Report::Verification {
                    request,
                    stage: Stage::Completed,
                    result,
                } => Some((request.seq(), *result)),
                _ => None,
            })
            .collect();
        assert_eq!(
            ends,
            [
                (
                    3,
                    Err(Reject::Mode(
                        crate::components::modes::ModeReject::FaultLatched
                    ))
                ),
                (4, Ok(())),
                (5, Ok(()))
            ]
        );
        assert_eq!(fsw.mode(), Mode::Idle);
    }

    #[test]
    fn safe_until_commanded_then_thrusts_and_limits_torque() {
        let (mut fsw, mut clock) = fresh();
        let frames = run(&mut fsw, &mut clock, 0, 100, &[]);
        assert_eq!(fsw.mode(), Mode::Safe);
        assert!(
            frames
                .iter()
                .all(|f| f.valves == 0 && f.motor_dac == [0; 4])
        );
        // Idle then StationKeep: commands take effect at the next slow cycle (ticks 202, 302).
        run(
            &mut fsw,
            &mut clock,
            100,
            310,
            &[
                (150, encode(1, &Command::SetMode { mode: Mode::Idle })),
                (
                    250,
                    encode(
                        2,
                        &Command::SetMode {
                            mode: Mode::StationKeep,
                        },
                    ),
                ),
            ],
        );
        assert_eq!(fsw.mode(), Mode::StationKeep);
        // Each telecommand's verification trail, in order: accepted, started, completed.
        let trail: std::vec::Vec<(u16, Stage)> = reports(&mut fsw)
            .iter()
            .filter_map(|r| match r {
                Report::Verification {
                    request,
                    stage,
                    result: Ok(()),
                } => Some((request.seq(), *stage)),
                _ => None,
            })
            .collect();
        use Stage::{Accepted, Completed, Started};
        assert_eq!(
            trail,
            [
                (1, Accepted),
                (1, Started),
                (1, Completed),
                (2, Accepted),
                (2, Started),
                (2, Completed)
            ]
        );
        let frames = run(&mut fsw, &mut clock, 310, 374, &[]);
        // Torques: 0.5 N·m → 500 counts; 5 N·m limited to 2 N·m; NaN → 0.
        assert_eq!(frames[0].motor_dac, [500, -200, 2000, 0]);
        assert!(frames.iter().any(|f| f.valves != 0));
        // Valve patterns change only at base ticks and follow the fast cycle's schedule.
        let t = fsw.thrust();
        assert!(t.is_finite());
        assert!(fsw.gas_used() > 0.0);
    }

    #[test]
    fn commands_rejected_with_reasons_and_faults_go_safe() {
        let (mut fsw, mut clock) = fresh();
        let mut bad_crc = encode(5, &Command::NoOp {});
        bad_crc[3] ^= 0x10;
        run(
            &mut fsw,
            &mut clock,
            0,
            110,
            &[
                (10, encode(3, &Command::SetMode { mode: Mode::Slew })),
                (11, bad_crc),
                (12, encode(4, &Command::SetSqueeze { force: 1.0 })),
            ],
        );
        fsw.uplink(&[0u8; 40]);
        run(&mut fsw, &mut clock, 110, 210, &[]);
        assert_eq!(
            failures(&reports(&mut fsw)),
            [
                // Accepted, then refused by the mode's guard when executed.
                (
                    Stage::Completed,
                    Reject::Mode(crate::components::modes::ModeReject::NotReachable)
                ),
                (Stage::Accepted, Reject::BadCrc),
                (Stage::Accepted, Reject::NotInMode(Mode::Safe)),
                (Stage::Accepted, Reject::TooLong { len: 40 }),
            ]
        );
        // Estimator goes bad in StationKeep: automatic Safe at the next slow cycle.
        run(
            &mut fsw,
            &mut clock,
            210,
            410,
            &[
                (210, encode(6, &Command::SetMode { mode: Mode::Idle })),
                (
                    310,
                    encode(
                        7,
                        &Command::SetMode {
                            mode: Mode::StationKeep,
                        },
                    ),
                ),
            ],
        );
        assert_eq!(fsw.mode(), Mode::StationKeep);
        fsw.controller_mut().status.healthy = false;
        let frames = run(&mut fsw, &mut clock, 410, 510, &[]);
        assert_eq!(fsw.mode(), Mode::Safe);
        let last = frames.last().unwrap();
        assert_eq!(
            (last.valves, last.motor_dac, last.gripper_extend),
            (0, [0; 4], 0)
        );
        let saw_change = reports(&mut fsw).iter().any(|r| {
            matches!(r, Report::Event(e) if e.args == EventArgs::ModeChanged {
                from: Mode::StationKeep,
                to: Mode::Safe,
            })
        });
        assert!(saw_change);
    }

    /// At the actuator frames, every commanded valve pulse lasts at least minimum on-time plus
    /// opening delay (20 ticks), across fast-cycle boundaries, and the thrust of valves behaving as
    /// the robot description says follows the demand on average.
    #[test]
    fn frames_honour_min_on_time_and_follow_demand() {
        let mut fsw = FlightSoftware::new(config(), healthy()).unwrap();
        fsw.controller_mut().wrench = Wrench::new(0.15, -0.05, 0.01);
        let mut clock = LockstepClock::new(Instant::EPOCH);
        run(
            &mut fsw,
            &mut clock,
            0,
            310,
            &[
                (10, encode(1, &Command::SetMode { mode: Mode::Idle })),
                (
                    110,
                    encode(
                        2,
                        &Command::SetMode {
                            mode: Mode::StationKeep,
                        },
                    ),
                ),
            ],
        );
        assert_eq!(fsw.mode(), Mode::StationKeep);
        let table = PatternTable::new(&config().geometry, weights(&Params::new()));
        let mut truth = ValveModel::new(valve_timing(&Params::new()));
        let mut run_len = [0u32; 8];
        let mut shortest = u32::MAX;
        let mut sum = Wrench::ZERO;
        let n = 10_000u64;
        // The thrust predicted at each fast release against what the valves then do.
        let mut predicted = Wrench::ZERO;
        let mut cycle = Wrench::ZERO;
        let mut worst: f64 = 0.0;
        for k in 310..310 + n {
            clock.set(fsw.next_release_time());
            let f = fsw.tick(&clock, &sensors(k)).unwrap();
            let w = table.wrench(truth.step(f.valves));
            sum += w;
            if k % 4 == 0 {
                predicted = fsw.thrust();
                cycle = Wrench::ZERO;
            }
            cycle += w * 0.25;
            // After 1 s the two models have seen the same commands long enough to agree.
            if k % 4 == 3 && k > 1310 {
                let d = cycle - predicted;
                worst = worst.max(d.fx.abs() + d.fy.abs() + d.tz.abs());
            }
            for (i, r) in run_len.iter_mut().enumerate() {
                if f.valves & (1 << i) != 0 {
                    *r += 1;
                } else if *r > 0 {
                    shortest = shortest.min(*r);
                    *r = 0;
                }
            }
        }
        assert!(worst < 1e-12, "predicted thrust off by {worst}");
        // Commanded pulses: at least minimum open (12) + opening delay (8) ticks.
        assert_eq!(fsw.modulator.min_on(), 20);
        assert!((20..u32::MAX).contains(&shortest), "{shortest}");
        let mean = sum * (1.0 / n as f64);
        let e = mean - Wrench::new(0.15, -0.05, 0.01);
        assert!(
            e.fx.abs() < 5e-3 && e.fy.abs() < 5e-3 && e.tz.abs() < 1e-3,
            "{mean:?}"
        );
    }

    /// A stand-in that records every transition and command delivered to it, with the
    /// instant of delivery.
    struct Recorder {
        inner: FixedController,
        transitions: heapless::Vec<(Transition, Instant, Mode), 16>,
        commands: heapless::Vec<(ControllerCommand, Instant), 16>,
    }

    impl Controller for Recorder {
        fn estimate(&mut self, ctx: &FastContext<'_>) -> EstimatorStatus {
            self.inner.estimate(ctx)
        }
        fn base_wrench(&mut self, ctx: &FastContext<'_>) -> Wrench {
            self.inner.base_wrench(ctx)
        }
        fn arms(&mut self, ctx: &FastContext<'_>, thrust: &Wrench) -> ArmCommand {
            self.inner.arms(ctx, thrust)
        }
        fn on_transition(&mut self, t: &Transition, ctx: &FastContext<'_>) {
            let _ = self.transitions.push((*t, ctx.now, ctx.mode));
        }
        fn on_command(&mut self, c: &ControllerCommand, ctx: &FastContext<'_>) {
            let _ = self.commands.push((*c, ctx.now));
        }
    }

    /// Every mode change — commanded or automatic — reaches the controller exactly once, in
    /// the cycle it happens, with the new mode in its context; and matches the mode
    /// manager's own record (the ModeChanged events). Commands reach it as messages, once each,
    /// only when accepted.
    #[test]
    fn every_transition_and_command_is_delivered_once() {
        let recorder = Recorder {
            inner: healthy(),
            transitions: heapless::Vec::new(),
            commands: heapless::Vec::new(),
        };
        let mut fsw = FlightSoftware::new(config(), recorder).unwrap();
        let mut clock = LockstepClock::new(Instant::EPOCH);
        let mv = ObjectMove {
            dx: 0.05,
            dy: -0.02,
            dtheta: 0.1,
            duration: 5.0,
        };
        // Exact in the packet's f32.
        let point = Pose2 {
            x: 0.125,
            y: 0.25,
            theta: 0.0,
        };
        let mode = |m| Command::SetMode { mode: m };
        let cmds = [
            (10, encode(1, &mode(Mode::Idle))),
            (20, encode(2, &Command::set_station_point(point))),
            (110, encode(3, &mode(Mode::StationKeep))),
            // Refused outside the carry: nothing delivered.
            (150, encode(4, &Command::move_object(mv))),
            (210, encode(5, &mode(Mode::Capture))),
            // Both grippers seat from tick 350: Capture → TwoArmCarry in the fast cycle that
            // reads it, 352 (the slow cycle would have been 402).
            (410, encode(6, &Command::move_object(mv))),
            (420, encode(7, &Command::SetSqueeze { force: 1.5 })),
            (550, encode(8, &mode(Mode::Release))),
        ];
        let mut changes = heapless::Vec::<(Mode, Mode, Instant), 16>::new();
        let mut all = std::vec::Vec::new();
        for k in 0..610u64 {
            for (_, c) in cmds.iter().filter(|(t, _)| *t == k) {
                fsw.uplink(c);
            }
            let mut s = sensors(k);
            if (350..560).contains(&k) {
                for g in &mut s.grippers {
                    g.engaged = true;
                }
            }
            clock.set(fsw.next_release_time());
            fsw.tick(&clock, &s).unwrap();
            for r in reports(&mut fsw) {
                if let Report::Event(e) = r
                    && let EventArgs::ModeChanged { from, to } = e.args
                {
                    let _ = changes.push((from, to, e.time));
                }
                all.push(r);
            }
        }
        // Release with nothing engaged, back-away not reported done: stays in Release.
        let got: heapless::Vec<(Mode, Mode, Instant), 16> = fsw
            .controller()
            .transitions
            .iter()
            .map(|(t, at, mode)| {
                assert_eq!(*mode, t.to, "context carries the new mode");
                (t.from, t.to, *at)
            })
            .collect();
        assert_eq!(got, changes);
        let at = |ms: u64| Instant::EPOCH + crate::base::time::Duration::from_millis(ms);
        assert_eq!(
            got,
            [
                (Mode::Safe, Mode::Idle, at(102)),
                (Mode::Idle, Mode::StationKeep, at(202)),
                (Mode::StationKeep, Mode::Capture, at(302)),
                (Mode::Capture, Mode::TwoArmCarry, at(352)),
                (Mode::TwoArmCarry, Mode::Release, at(602)),
            ]
        );
        assert_eq!(
            fsw.controller().commands,
            [
                (ControllerCommand::SetStationPoint(point), at(102)),
                (ControllerCommand::MoveObject(mv), at(502)),
                (ControllerCommand::SetSqueeze(1.5), at(502)),
            ]
        );
        assert_eq!(
            failures(&all),
            [(Stage::Accepted, Reject::NotInMode(Mode::StationKeep))]
        );
    }

    /// The whole flight state is one fixed-size value; keep it within a small RAM budget.
    #[test]
    fn state_fits_in_32_kib() {
        let n = core::mem::size_of::<FlightSoftware<FixedController>>();
        std::println!("FlightSoftware<FixedController>: {n} bytes");
        assert!(n < 32 * 1024, "{n}");
    }

    #[test]
    fn set_param_directly() {
        let mut fsw = FlightSoftware::new(config(), healthy()).unwrap();
        assert_eq!(fsw.set_param(ParamId::ValveOpenDelay, 0.0), Ok(()));
        assert_eq!(fsw.modulator.min_on(), 12);
        assert_eq!(
            fsw.set_param(ParamId::ValveOpenDelay, 1.0),
            Err(ParamError::OutOfBounds)
        );
        assert_eq!(fsw.params().get(ParamId::ValveOpenDelay), 0.0);
    }

    #[test]
    fn parameter_changes_rebuild_allocation() {
        let (mut fsw, mut clock) = fresh();
        run(
            &mut fsw,
            &mut clock,
            0,
            110,
            &[
                (
                    1,
                    encode(
                        1,
                        &Command::SetParam {
                            param: ParamId::ValveMinOn,
                            value: 0.004,
                        },
                    ),
                ),
                (
                    2,
                    encode(
                        2,
                        &Command::SetParam {
                            param: ParamId::AllocGasWeight,
                            value: 3.0,
                        },
                    ),
                ),
            ],
        );
        assert!((fsw.params().get(ParamId::ValveMinOn) - 0.004).abs() < 1e-9);
        assert_eq!(fsw.modulator.min_on(), 4 + 8);
        assert_eq!(fsw.table.weights().gas, 3.0);
    }

    fn ms(t: u64) -> Instant {
        Instant::from_nanos(t * 1_000_000)
    }

    /// The verification reports of `request` among `r`, in order.
    fn trail(r: &[Report], request: RequestId) -> std::vec::Vec<(Stage, Result<(), Reject>)> {
        r.iter()
            .filter_map(|x| match x {
                Report::Verification {
                    request: q,
                    stage,
                    result,
                } if *q == request => Some((*stage, *result)),
                _ => None,
            })
            .collect()
    }

    const DONE: [(Stage, Result<(), Reject>); 3] = [
        (Stage::Accepted, Ok(())),
        (Stage::Started, Ok(())),
        (Stage::Completed, Ok(())),
    ];

    fn insert(seq: u16, acts: &[(Instant, &[u8])]) -> crate::protocol::pus::UplinkBytes {
        crate::protocol::pus::encode_insert(seq, acts).unwrap()
    }

    fn alive(r: &[Report]) -> usize {
        r.iter().filter(|x| **x == Report::Alive).count()
    }

    /// A scheduled command takes effect in the slow cycle that reaches its release time, not
    /// the one before, with its own verification trail: a mode change due exactly at a slow
    /// cycle (1.002 s) and a parameter due 0.1 ms after one (executed at 1.102 s).
    #[test]
    fn equal_release_times_go_in_the_order_inserted() {
        let (mut fsw, mut clock) = fresh();
        let set = |seq, value| {
            encode(
                seq,
                &Command::SetParam {
                    param: ParamId::TipKd,
                    value,
                },
            )
        };
        let (first, second) = (set(11, 12.5), set(12, 13.5));
        let ins = insert(10, &[(ms(1_002), &first), (ms(1_002), &second)]);
        fsw.uplink(&ins);
        run(&mut fsw, &mut clock, 0, 1_002, &[]);
        assert_eq!(fsw.time_schedule().len(), 2);
        assert!(!fsw.time_schedule().is_empty());
        run(&mut fsw, &mut clock, 1_002, 1_003, &[]);
        // Both released in the one cycle, the second inserted last: its value stands.
        assert!(fsw.time_schedule().is_empty());
        assert_eq!(fsw.params().get(ParamId::TipKd), 13.5);
    }

    #[test]
    fn a_scheduled_command_is_released_in_the_cycle_that_reaches_its_time() {
        let (mut fsw, mut clock) = fresh();
        let idle = encode(11, &Command::SetMode { mode: Mode::Idle });
        let kd = encode(
            12,
            &Command::SetParam {
                param: ParamId::TipKd,
                value: 12.5,
            },
        );
        let before = fsw.params().get(ParamId::TipKd);
        assert_ne!(before, 12.5);
        let ins = insert(
            10,
            &[
                (Instant::from_nanos(1_002_100_000), &kd),
                (ms(1_002), &idle),
            ],
        );
        fsw.uplink(&ins);
        run(&mut fsw, &mut clock, 0, 1_002, &[]);
        let r = reports(&mut fsw);
        assert_eq!(trail(&r, RequestId::of(&ins)), DONE);
        assert_eq!(fsw.time_schedule().len(), 2);
        // Held in release order, whatever the insert's order.
        assert_eq!(fsw.time_schedule().next_release(), Some(ms(1_002)));
        assert_eq!(fsw.mode(), Mode::Safe, "not before its time");
        assert!(trail(&r, RequestId::of(&idle)).is_empty());
        run(&mut fsw, &mut clock, 1_002, 1_003, &[]);
        assert_eq!(fsw.mode(), Mode::Idle, "in the cycle at its time");
        let r = reports(&mut fsw);
        assert_eq!(trail(&r, RequestId::of(&idle)), DONE);
        run(&mut fsw, &mut clock, 1_003, 1_102, &[]);
        assert_eq!(fsw.params().get(ParamId::TipKd), before);
        run(&mut fsw, &mut clock, 1_102, 1_103, &[]);
        assert_eq!(fsw.params().get(ParamId::TipKd), 12.5);
        assert_eq!(trail(&reports(&mut fsw), RequestId::of(&kd)), DONE);
        assert!(fsw.time_schedule().is_empty());
        // The insert and both commands executed.
        assert_eq!(fsw.telemetry().get(Point::CmdAccepted), 3.0);
    }

    /// A command scheduled from Safe for a mode the robot is not in when it comes due is
    /// refused at release by the mode check, under its own request ID, and not executed.
    #[test]
    fn a_scheduled_command_that_no_longer_fits_the_mode_is_refused_at_release() {
        let (mut fsw, mut clock) = fresh();
        let squeeze = encode(21, &Command::SetSqueeze { force: 1.0 });
        let ins = insert(20, &[(ms(502), &squeeze)]);
        fsw.uplink(&ins);
        run(&mut fsw, &mut clock, 0, 600, &[]);
        let r = reports(&mut fsw);
        assert_eq!(
            trail(&r, RequestId::of(&ins)),
            DONE,
            "accepted at insertion"
        );
        assert_eq!(
            trail(&r, RequestId::of(&squeeze)),
            [(Stage::Accepted, Err(Reject::NotInMode(Mode::Safe)))]
        );
        let rejected: std::vec::Vec<_> = r
            .iter()
            .filter_map(|x| match x {
                Report::Event(e) => Some(e.args),
                _ => None,
            })
            .filter(|a| matches!(a, EventArgs::CommandRejected { .. }))
            .collect();
        assert_eq!(
            rejected,
            [EventArgs::CommandRejected {
                reason: Reject::NotInMode(Mode::Safe),
                seq: Sequence(Some(21)),
            }]
        );
        assert_eq!(fsw.telemetry().get(Point::CmdRejected), 1.0);
        assert!(fsw.time_schedule().is_empty());
    }

    /// An insert the schedule cannot take fails its completion and changes nothing: a release
    /// time not after now, a request already scheduled, no room; an embedded packet that fails
    /// its own checks fails the insert's acceptance.
    #[test]
    fn a_refused_insert_changes_nothing() {
        let (mut fsw, mut clock) = fresh();
        let noops: std::vec::Vec<TcBytes> =
            (100..140).map(|s| encode(s, &Command::NoOp {})).collect();
        // Executed at the slow cycle of 2 ms: 2 ms itself is not in the future.
        let past = insert(1, &[(ms(5_000), &noops[0]), (ms(2), &noops[1])]);
        let dup_inside = insert(2, &[(ms(5_000), &noops[2]), (ms(6_000), &noops[2])]);
        let first = insert(3, &[(ms(5_000), &noops[3])]);
        let again = insert(4, &[(ms(7_000), &noops[4]), (ms(8_000), &noops[3])]);
        let mut crc = noops[5].clone();
        crc[3] ^= 1;
        let bad = insert(5, &[(ms(5_000), &noops[6]), (ms(5_000), &crc)]);
        for p in [&past, &dup_inside, &first, &again, &bad] {
            fsw.uplink(p);
        }
        run(&mut fsw, &mut clock, 0, 100, &[]);
        let r = reports(&mut fsw);
        let failed = |why| {
            [
                (Stage::Accepted, Ok(())),
                (Stage::Started, Ok(())),
                (Stage::Completed, Err(why)),
            ]
        };
        assert_eq!(
            trail(&r, RequestId::of(&past)),
            failed(Reject::ReleasePast { index: 1 })
        );
        assert_eq!(
            trail(&r, RequestId::of(&dup_inside)),
            failed(Reject::AlreadyScheduled { seq: 102 })
        );
        assert_eq!(trail(&r, RequestId::of(&first)), DONE);
        assert_eq!(
            trail(&r, RequestId::of(&again)),
            failed(Reject::AlreadyScheduled { seq: 103 })
        );
        assert_eq!(
            trail(&r, RequestId::of(&bad)),
            [(Stage::Accepted, Err(Reject::BadCrc))]
        );
        assert_eq!(fsw.time_schedule().len(), 1, "only the good insert went in");
        // Fill it: 31 more in inserts of six (and one), then one that does not fit.
        let (mut seq, mut k, mut t) = (10, 7, 100);
        while fsw.time_schedule().len() < crate::components::timetag::SCHEDULE_CAPACITY {
            let room = crate::components::timetag::SCHEDULE_CAPACITY - fsw.time_schedule().len();
            let n = room.min(crate::protocol::pus::INSERT_MAX);
            let acts: std::vec::Vec<(Instant, &[u8])> = (k..k + n)
                .map(|i| (ms(9_000 + i as u64), &noops[i][..]))
                .collect();
            k += n;
            fsw.uplink(&insert(seq, &acts));
            seq += 1;
            run(&mut fsw, &mut clock, t, t + 100, &[]);
            t += 100;
        }
        let full = insert(seq, &[(ms(9_500), &noops[k])]);
        fsw.uplink(&full);
        run(&mut fsw, &mut clock, t, t + 100, &[]);
        assert_eq!(
            trail(&reports(&mut fsw), RequestId::of(&full)),
            failed(Reject::ScheduleFull)
        );
        assert_eq!(
            fsw.time_schedule().len(),
            crate::components::timetag::SCHEDULE_CAPACITY
        );
    }

    /// Disabled, an activity that comes due is dropped and reported; enabled again, the next
    /// is released; 11,5 deletes by request ID (a request not scheduled is refused) and 11,3
    /// deletes everything.
    #[test]
    fn release_disabled_enabled_deleted_and_reset() {
        let (mut fsw, mut clock) = fresh();
        let n: std::vec::Vec<TcBytes> = (30..34).map(|s| encode(s, &Command::NoOp {})).collect();
        let ins = insert(
            29,
            &[
                (ms(502), &n[0]),
                (ms(702), &n[1]),
                (ms(902), &n[2]),
                (ms(1_102), &n[3]),
            ],
        );
        fsw.uplink(&ins);
        fsw.uplink(&crate::protocol::pus::encode_schedule(40, 2));
        run(&mut fsw, &mut clock, 0, 600, &[]);
        assert!(!fsw.time_schedule().enabled());
        let r = reports(&mut fsw);
        assert_eq!(
            trail(&r, RequestId::of(&n[0])),
            [(Stage::Accepted, Err(Reject::ReleaseDisabled))]
        );
        assert_eq!(alive(&r), 0, "not executed");
        fsw.uplink(&crate::protocol::pus::encode_schedule(41, 1));
        run(&mut fsw, &mut clock, 600, 800, &[]);
        let r = reports(&mut fsw);
        assert_eq!(trail(&r, RequestId::of(&n[1])), DONE);
        assert_eq!(alive(&r), 1);
        let del = crate::protocol::pus::encode_delete(42, &[RequestId::of(&n[2])]).unwrap();
        fsw.uplink(&del);
        let del_again = crate::protocol::pus::encode_delete(43, &[RequestId::of(&n[2])]).unwrap();
        run(&mut fsw, &mut clock, 800, 850, &[]);
        fsw.uplink(&del_again);
        run(&mut fsw, &mut clock, 850, 950, &[]);
        let r = reports(&mut fsw);
        assert_eq!(trail(&r, RequestId::of(&del)), DONE);
        assert_eq!(
            trail(&r, RequestId::of(&del_again)).last(),
            Some(&(Stage::Completed, Err(Reject::NotScheduled { seq: 32 })))
        );
        assert!(
            trail(&r, RequestId::of(&n[2])).is_empty(),
            "deleted, never released"
        );
        assert_eq!(fsw.time_schedule().len(), 1);
        fsw.uplink(&crate::protocol::pus::encode_schedule(44, 3));
        run(&mut fsw, &mut clock, 950, 1_300, &[]);
        let r = reports(&mut fsw);
        assert!(fsw.time_schedule().is_empty());
        assert!(trail(&r, RequestId::of(&n[3])).is_empty());
        assert_eq!(alive(&r), 0);
    }

    /// A resent insert is refused as a repeat: its activities are inserted and executed once.
    #[test]
    fn a_resent_insert_executes_once() {
        let (mut fsw, mut clock) = fresh();
        let noop = encode(51, &Command::NoOp {});
        let ins = insert(50, &[(ms(502), &noop)]);
        fsw.uplink(&ins);
        run(&mut fsw, &mut clock, 0, 100, &[]);
        fsw.uplink(&ins);
        run(&mut fsw, &mut clock, 100, 200, &[]);
        assert_eq!(fsw.time_schedule().len(), 1);
        fsw.uplink(&ins);
        run(&mut fsw, &mut clock, 200, 700, &[]);
        let r = reports(&mut fsw);
        let mut want = DONE.to_vec();
        want.push((Stage::Accepted, Err(Reject::Duplicate { failed: None })));
        want.push((Stage::Accepted, Err(Reject::Duplicate { failed: None })));
        assert_eq!(trail(&r, RequestId::of(&ins)), want);
        assert_eq!(trail(&r, RequestId::of(&noop)), DONE);
        assert_eq!(alive(&r), 1);
        assert_eq!(fsw.telemetry().get(Point::CmdAccepted), 2.0);
    }
}
