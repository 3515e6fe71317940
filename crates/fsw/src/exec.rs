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

use crate::base::hw::{ActuatorFrame, Calibration, JOINT_COUNT, Pose2, SensorFrame};
use crate::base::time::{Clock, Instant};
use crate::components::dispatch::{Dispatch, Reports};
use crate::components::estimator::MotorFit;
use crate::components::fdir::{
    Fdir, FdirConfig, FdirInputs, MonitorId, Response as FdirResponse, Verdict,
};
use crate::components::grippers::{GripperInputs, GripperManager};
use crate::components::modes::{Facts, Mode, ModeManager, Transition};
use crate::components::propulsion::Propulsion;
use crate::components::sched::{GroupId, ROBOT_BASE_HZ, ROBOT_GROUPS, ScheduleError, Scheduler};
use crate::components::thrusters::{ModulatorError, ThrusterGeometry, ValveSchedule, Wrench};
use crate::components::timetag::TimeSchedule;
use crate::dict::cmd::{Command, HK_INTERVAL_S_PER_COUNT, ObjectMove, Reject};
use crate::dict::events::{EventArgs, EventLog};
use crate::dict::params::{ParamError, ParamId, Params};
use crate::dict::tlm::{Point, Telemetry};
use crate::protocol::pus::{Downlink, HK_COUNT, Housekeeping, Tc};

/// The fast group (250 Hz).
pub const FAST: GroupId = GroupId(0);
/// The medium group (50 Hz).
pub const MEDIUM: GroupId = GroupId(1);
/// The slow group (10 Hz).
pub const SLOW: GroupId = GroupId(2);
/// The health group (1 Hz).
pub const HEALTH: GroupId = GroupId(3);
pub use crate::components::propulsion::SLOTS;
/// Capacity of the event queue.
pub const EVENT_QUEUE: usize = 64;
pub use crate::dict::capacity::UPLINK_QUEUE;

pub use crate::components::dispatch::UPLINK_OVERFLOW;
/// Verification, event, ping and parameter reports the downlink queue holds.
pub const DOWNLINK_URGENT: usize = 32;
/// Housekeeping reports the downlink queue holds.
pub const DOWNLINK_HK: usize = 16;

mod plugin;

pub use plugin::*;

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
    dispatch: Dispatch,
    events: EventLog<EVENT_QUEUE>,
    tlm: Telemetry,
    propulsion: Propulsion,
    fdir: Fdir,
    verdict: Verdict,
    controller: C,
    downlink: Downlink<DOWNLINK_URGENT, DOWNLINK_HK>,
    hk: Housekeeping,
    tm_dropped_seen: u32,
    frame: ActuatorFrame,
    torque_cmd: [f64; JOINT_COUNT],
    status: EstimatorStatus,
    grippers: GripperManager,
    fault_latched: bool,
    vision_seq: Option<u32>,
    vision_arrival: Option<Instant>,
    io: Inputs,
    slips_seen: u64,
    /// Arms FDIR disabled for a dead motor (bit per arm): their motors get zero.
    disabled_arms: u8,
    /// How many gripper switches read engaged at the last fast cycle.
    engaged_seen: u8,
}

impl<C: Controller> FlightSoftware<C> {
    /// Builds everything (the only place that sets up tables), starting in Safe.
    pub fn new(config: FswConfig, controller: C) -> Result<Self, InitError> {
        let params = Params::new();
        let sched = Scheduler::new(ROBOT_BASE_HZ, config.epoch, &ROBOT_GROUPS)
            .map_err(InitError::Schedule)?;
        let propulsion = Propulsion::new(config.geometry, &params).map_err(InitError::Modulator)?;
        Ok(Self {
            sched,
            modes: ModeManager::new(),
            dispatch: Dispatch::new(),
            events: EventLog::new(),
            tlm: Telemetry::new(),
            propulsion,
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
            downlink: Downlink::new(),
            hk: Housekeeping::new(),
            tm_dropped_seen: 0,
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
        self.dispatch.time_schedule()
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
        self.propulsion.schedule()
    }

    /// Mean base wrench the valves are predicted to make over the current fast cycle (base
    /// frame), valve delays and minimum on-time included.
    pub fn thrust(&self) -> Wrench {
        self.io.thrust
    }

    /// Valve-seconds of gas spent since start (s), as the valve model predicts them flowing.
    pub fn gas_used(&self) -> f64 {
        self.propulsion.gas_used()
    }

    /// Sets a parameter as the ground command does (bounds checked), and rebuilds what depends
    /// on it: the pattern table for the allocation weights, the modulator and valve model for the
    /// valve timing. For the binary to load its configuration before the first tick; it allocates
    /// nothing.
    pub fn set_param(&mut self, id: ParamId, value: f64) -> Result<(), ParamError> {
        self.io.params.set(id, value)?;
        self.propulsion.param_changed(id, &self.io.params);
        Ok(())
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
        self.dispatch.uplink(bytes)
    }

    /// Uplinked packets dropped from the full queue since start.
    pub fn uplink_dropped(&self) -> u32 {
        self.dispatch.uplink_dropped()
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
        // A frame older than the link timeout is no ground to act on: valves shut and motors
        // at zero from this tick, before FDIR's next sample takes the mode to Safe.
        let stale =
            now.seconds_since(self.io.sensors.stamp) > self.io.params.get(ParamId::LinkTimeout);
        if stale {
            self.frame.motor_dac = [0; JOINT_COUNT];
        }
        let allowed = self.mode().thrusters_enabled() && !stale;
        let valves = self.propulsion.valve_bits(rel.tick, allowed);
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
        self.propulsion.observe(
            self.status.base.theta,
            self.status.unmodelled_wrench,
            ctx.dt,
        );
        let demand = if mode.thrusters_enabled() {
            Some(self.controller.base_wrench(&ctx))
        } else {
            None
        };
        // What the valves will actually push this cycle, delays and minimum on-time included.
        let thrust = self.propulsion.plan(tick, demand);
        let demand = demand.unwrap_or(Wrench::ZERO);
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
        let mut facts = self.facts(now);
        self.dispatch.begin_cycle();
        loop {
            let mut out = Reports {
                downlink: &mut self.downlink,
                events: &mut self.events,
            };
            let Some(tc) = self
                .dispatch
                .next(now, self.modes.mode(), &self.io.params, &mut out)
            else {
                break;
            };
            let result = self.execute(&tc, &facts, now);
            let mut out = Reports {
                downlink: &mut self.downlink,
                events: &mut self.events,
            };
            self.dispatch.completed(&tc, result, now, &mut out);
            facts = self.facts(now);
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
            jet_suspect: self.propulsion.jet_suspect(),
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
            self.propulsion
                .derate(usize::from(jet), efficiency, &self.io.params);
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
            (Point::CmdAccepted, f64::from(self.dispatch.accepted())),
            (Point::CmdRejected, f64::from(self.dispatch.rejected())),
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

    fn execute(&mut self, tc: &Tc, facts: &Facts, now: Instant) -> Result<(), Reject> {
        match tc.command {
            Command::NoOp {} => {
                self.downlink.alive(now, tc.source);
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
                self.propulsion.restore(&self.io.params);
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
                    .parameter(now, tc.source, param, self.io.params.get(param));
            }
        }
        Ok(())
    }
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
mod tests;
