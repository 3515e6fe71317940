//! The flight executive: the topology. Each rate group is one ordered list of component calls,
//! each taking the typed outputs of the ones before; every command goes to the component the
//! command table names its owner ([`crate::dict::cmd::Owner`]).
//!
//! # One base tick ([`FlightSoftware::tick`])
//!
//! 1. Poll the scheduler; lost releases raise [`EventArgs::CycleSlip`].
//! 2. Run the groups due, each bracketed by execution-time measurement; an overrun raises
//!    [`EventArgs::Overrun`]:
//!    - **fast** (250 Hz): GNC ([`Gnc::fast`]: tracker → estimator → guidance sample → base law
//!      → propulsion → arm law) → motor drive (limit, DAC) → grippers → actuator frame →
//!      telemetry; a gripper seating or letting go is handed to the modes at once.
//!    - **medium** (50 Hz): guidance ([`Gnc::guidance`]).
//!    - **slow** (10 Hz): dispatch (each command to its owner, verified on the downlink) → FDIR
//!      (isolations to GNC and propulsion) → modes (automatic transitions) → housekeeping.
//!    - **health** (1 Hz): heartbeat event, timing telemetry.
//! 3. Write the actuator frame: the valve bits of this tick's slot from propulsion (shut outside
//!    a planned cycle and whenever the mode does not allow thrust), the torques and gripper bits
//!    of the latest fast cycle; propulsion's housekeeping points; the tick's events to the
//!    downlink.
//!
//! Mode rules applied here: Safe writes [`ActuatorFrame::SAFE`] contents (valves shut, zero
//! torque, grippers retracted); modes without thrust shut the valves; Idle and up power the arms,
//! but for an arm FDIR disabled for a dead motor, whose motors get zero from the slow cycle that
//! isolates it on (the other arm goes on; a two-arm carry cannot, and goes Safe).

pub mod gnc;

use crate::base::hw::{ActuatorFrame, Calibration, JOINT_COUNT, Pose2, SensorFrame};
use crate::base::num::clamp;
use crate::base::time::{Clock, Instant};
use crate::components::dispatch::{Dispatch, Reports};
pub use crate::components::estimator::Cycle;
use crate::components::estimator::MotorFit;
use crate::components::fdir::{Fdir, FdirConfig, FdirInputs, MonitorId, Response, Verdict};
use crate::components::grippers::{GripperInputs, GripperManager};
use crate::components::housekeeping::Housekeeper;
pub use crate::components::housekeeping::{DOWNLINK_HK, DOWNLINK_URGENT, TIME_REPORTS_OFF};
use crate::components::modes::{Facts, Mode, ModeManager, Transition};
use crate::components::propulsion::Propulsion;
use crate::components::sched::{GroupId, ROBOT_BASE_HZ, ROBOT_GROUPS, ScheduleError, Scheduler};
use crate::components::thrusters::{ModulatorError, ThrusterGeometry, ValveSchedule, Wrench};
use crate::components::timetag::TimeSchedule;
use crate::dict::cmd::{Command, ObjectMove, Owner, Reject};
use crate::dict::events::{EventArgs, EventLog};
use crate::dict::params::{ParamError, ParamId, Params};
use crate::dict::tlm::{Point, Telemetry};
use crate::protocol::pus::{Housekeeping, Tc, TimeOrigin};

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
pub use crate::components::dispatch::UPLINK_OVERFLOW;
pub use crate::dict::capacity::UPLINK_QUEUE;

mod plugin;
mod ports;

pub use plugin::*;
pub use ports::*;

/// What the latest fast cycle produced, for the frame of each tick and the slow group.
#[derive(Clone, Copy, Debug)]
struct Outputs {
    frame: ActuatorFrame,
    /// The estimator's report.
    status: EstimatorStatus,
    /// The arm law's torques, before the limit (N·m).
    torque_cmd: [f64; JOINT_COUNT],
    /// Gripper switches engaged at the last fast cycle.
    engaged: u8,
}

/// The flight software: its components and their wiring.
pub struct FlightSoftware<G: Gnc> {
    sched: Scheduler<4>,
    io: Inputs,
    gnc: G,
    propulsion: Propulsion,
    grippers: GripperManager,
    out: Outputs,
    dispatch: Dispatch,
    fdir: Fdir,
    modes: ModeManager,
    hk: Housekeeper,
    tlm: Telemetry,
    events: EventLog<EVENT_QUEUE>,
}

impl<G: Gnc> FlightSoftware<G> {
    /// Builds everything (the only place that sets up tables), starting in Safe.
    pub fn new(config: FswConfig, gnc: G) -> Result<Self, InitError> {
        let params = Params::new();
        let sched = Scheduler::new(ROBOT_BASE_HZ, config.epoch, &ROBOT_GROUPS)
            .map_err(InitError::Schedule)?;
        let propulsion = Propulsion::new(config.geometry, &params).map_err(InitError::Modulator)?;
        Ok(Self {
            sched,
            io: Inputs {
                sensors: SensorFrame::default(),
                calibration: config.calibration,
                params,
                vision_seq: None,
                vision_arrival: None,
                new_vision: false,
                thrust: Wrench::ZERO,
                torque: [0.0; JOINT_COUNT],
            },
            gnc,
            propulsion,
            grippers: GripperManager::new(),
            out: Outputs {
                frame: ActuatorFrame::SAFE,
                status: EstimatorStatus::default(),
                torque_cmd: [0.0; JOINT_COUNT],
                engaged: 0,
            },
            dispatch: Dispatch::new(config.origin),
            fdir: Fdir::new(config.fdir),
            modes: ModeManager::new(),
            hk: Housekeeper::new(config.origin, config.time_reports),
            tlm: Telemetry::new(),
            events: EventLog::new(),
        })
    }

    /// Runs one base tick if it is due at `clock.now()`, measuring the groups with `clock`.
    /// Returns the actuator frame to write, or `None` when no tick is due yet.
    pub fn tick<K: Clock>(&mut self, clock: &K, sensors: &SensorFrame) -> Option<ActuatorFrame> {
        let now = clock.now();
        let rel = self.sched.poll(now)?;
        self.io.sensors = *sensors;
        if self.io.vision_seq != Some(sensors.vision.seq) {
            self.io.vision_seq = Some(sensors.vision.seq);
            self.io.vision_arrival = Some(now);
            self.io.new_vision = true;
        }
        for g in rel.slipped {
            let lost = self.sched.stats(g).map_or(0, |s| s.slips);
            let lost = lost.min(u64::from(u32::MAX)) as u32;
            self.events
                .emit(now, EventArgs::CycleSlip { group: g.0, lost });
        }
        for g in rel.due {
            // `g` came from this scheduler, so begin/end cannot fail; ignore rather than panic.
            let _ = self.sched.begin(g, clock.now());
            match g {
                FAST => self.fast(rel.time, rel.tick),
                MEDIUM => {
                    let cycle = self.io.cycle(rel.time, rel.tick, self.modes.mode());
                    self.gnc.guidance(&cycle);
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
        let frame = &mut self.out.frame;
        if stale {
            frame.motor_dac = [0; JOINT_COUNT];
        }
        let allowed = self.modes.mode().thrusters_enabled() && !stale;
        frame.valves = self.propulsion.valve_bits(rel.tick, allowed);
        frame.seq = frame.seq.wrapping_add(1);
        self.tlm.set(Point::Tick, rel.tick as f64);
        self.propulsion.housekeeping(&mut self.tlm);
        self.hk.send_events(&mut self.events);
        Some(self.out.frame)
    }

    /// The fast group: GNC → motor drive → grippers → actuator frame → telemetry.
    fn fast(&mut self, now: Instant, tick: u64) {
        let mode = self.modes.mode();
        let cycle = self.io.cycle(now, tick, mode);
        let gnc = self.gnc.fast(&cycle, &mut self.propulsion, &mut self.tlm);
        self.out.status = gnc.status;
        self.io.thrust = gnc.thrust;
        self.out.torque_cmd = gnc.arms.torque;
        let limit = self.io.params.get(ParamId::TorqueLimit);
        let disabled = self.fdir.disabled_arms();
        let frame = &mut self.out.frame;
        for j in 0..JOINT_COUNT {
            let t = gnc.arms.torque[j];
            let on = mode.arms_powered() && disabled & (1 << (j / 2)) == 0;
            let t = if on && t.is_finite() {
                clamp(t, -limit, limit)
            } else {
                0.0
            };
            frame.motor_dac[j] = self.io.calibration.dac_counts(j, t);
            self.io.torque[j] = self.io.calibration.torque(j, frame.motor_dac[j]);
        }
        let grippers = self.grippers.step(&GripperInputs {
            mode,
            switches: self.io.sensors.grippers,
            seat_request: gnc.arms.seat_request,
        });
        for g in 0..8u8 {
            if grippers.missed & (1 << g) != 0 {
                self.events.emit(now, EventArgs::GripperMiss { gripper: g });
            }
        }
        frame.gripper_extend = grippers.extend;
        let demand = gnc.demand.unwrap_or(Wrench::ZERO);
        let (thrust, torque) = (gnc.thrust, self.io.torque);
        let points = [
            (Point::DemandFx, demand.fx),
            (Point::DemandFy, demand.fy),
            (Point::DemandTz, demand.tz),
            (Point::ThrustFx, thrust.fx),
            (Point::ThrustFy, thrust.fy),
            (Point::ThrustTz, thrust.tz),
            (Point::Torque0, torque[0]),
            (Point::Torque1, torque[1]),
            (Point::Torque2, torque[2]),
            (Point::Torque3, torque[3]),
            (Point::FastTick, tick as f64),
        ];
        for (p, v) in points {
            self.tlm.set(p, v);
        }
        self.io.new_vision = false;
        // A grasp is an event: the mode machine hears of a gripper seating or letting go in the
        // fast cycle its switch says so, not up to a slow period later (a capture completes
        // into TwoArmCarry at once). Every rule is checked, in its order, on the same facts.
        let engaged = self.io.engaged();
        if engaged != self.out.engaged {
            self.out.engaged = engaged;
            self.automatic_transition(now);
        }
    }

    fn facts(&self, now: Instant) -> Facts {
        let (status, verdict) = (&self.out.status, self.fdir.verdict());
        let vision_timeout = self.io.params.get(ParamId::VisionTimeout);
        let vision_fresh = self
            .io
            .vision_arrival
            .is_some_and(|t| now.seconds_since(t) <= vision_timeout);
        Facts {
            estimator_healthy: status.healthy,
            gas_ok: self.io.pressure() >= self.io.params.get(ParamId::GasLowPressure)
                && !verdict.is_tripped(MonitorId::GasLow),
            grippers_engaged: self.io.engaged(),
            target_tracked: status.target_tracked && vision_fresh,
            fault_latched: self.fdir.fault_latched(),
            safe_requested: verdict.response == Response::Safe
                || arms_short(self.modes.mode(), self.fdir.disabled_arms()),
            slew_complete: status.slew_complete,
            release_complete: status.release_complete,
        }
    }

    /// The slow group: dispatch → FDIR → modes → housekeeping.
    fn slow(&mut self, now: Instant) {
        self.dispatch.begin_cycle();
        loop {
            let mut out = Reports {
                downlink: self.hk.downlink_mut(),
                events: &mut self.events,
            };
            let mode = self.modes.mode();
            let Some(tc) = self.dispatch.next(now, mode, &self.io.params, &mut out) else {
                break;
            };
            let result = self.route(&tc, now);
            let mut out = Reports {
                downlink: self.hk.downlink_mut(),
                events: &mut self.events,
            };
            self.dispatch.completed(&tc, result, now, &mut out);
        }
        let slips = self.sched.total_slips();
        let inputs = self.fdir_inputs(now, slips);
        let verdict = self.fdir.sample(&inputs, &self.io.params, &mut self.events);
        let cycle = self
            .io
            .cycle(now, self.sched.next_tick(), self.modes.mode());
        if let Some(joint) = verdict.rvdt_stuck {
            self.gnc
                .on_isolation(&Isolation::RvdtStuck { joint }, &cycle);
        }
        if let Some((jet, efficiency)) = verdict.thruster_weak {
            self.propulsion
                .derate(usize::from(jet), efficiency, &self.io.params);
        }
        if let Some(joint) = verdict.motor_dead {
            self.gnc
                .on_isolation(&Isolation::MotorDead { joint }, &cycle);
        }
        self.automatic_transition(now);
        let points = [
            (Point::Mode, f64::from(self.modes.mode() as u8)),
            (Point::Slips, slips as f64),
            (Point::Overruns, self.sched.total_overruns() as f64),
            (Point::TankPressure, inputs.tank_pressure),
            (Point::Battery, inputs.battery_voltage),
            (Point::GrippersEngaged, f64::from(self.io.engaged())),
            (Point::CmdAccepted, f64::from(self.dispatch.accepted())),
            (Point::CmdRejected, f64::from(self.dispatch.rejected())),
            (Point::EventsDropped, f64::from(self.events.dropped())),
            (Point::FdirTripped, f64::from(self.fdir.verdict().tripped)),
            (Point::TmDropped, f64::from(self.hk.downlink().dropped())),
        ];
        for (p, v) in points {
            self.tlm.set(p, v);
        }
        self.hk.report(now, &self.tlm, &mut self.events);
    }

    /// One FDIR sample's measurements, `slips` the cycle slips of all groups so far.
    fn fdir_inputs(&mut self, now: Instant, slips: u64) -> FdirInputs {
        let (io, status) = (&self.io, &self.out.status);
        FdirInputs {
            now,
            joint_angle: core::array::from_fn(|j| {
                io.calibration.angle(io.sensors.joint_angle_adc[j])
            }),
            joint_torque_cmd: self.out.torque_cmd,
            innovation: status.innovation,
            last_vision: io.vision_arrival,
            tank_pressure: io.pressure(),
            accel_expected: status.accel_expected,
            accel_observed: status.accel_observed,
            new_slips: self.fdir.new_slips(slips),
            battery_voltage: io.battery(),
            rvdt_residual: status.rvdt_residual,
            sensor_age: now.seconds_since(io.sensors.stamp),
            jet_suspect: self.propulsion.jet_suspect(),
            motor_fit: status.motor_fit,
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
        let mode = self.modes.mode();
        self.events.emit(now, EventArgs::Heartbeat { mode });
    }

    /// The modes' automatic transition due on the facts now, if any, delivered.
    fn automatic_transition(&mut self, now: Instant) {
        let facts = self.facts(now);
        if let Some(t) = self.modes.step(&facts) {
            self.mode_changed(&t, now);
        }
    }

    /// Delivers a mode change, once, to every component that acts on it.
    fn mode_changed(&mut self, t: &Transition, now: Instant) {
        self.grippers.on_transition(t);
        let cycle = self.io.cycle(now, self.sched.next_tick(), t.to);
        self.gnc.on_transition(t, &cycle);
        let (from, to) = (t.from, t.to);
        self.events.emit(now, EventArgs::ModeChanged { from, to });
    }

    /// Routes a telecommand to the component that owns its command, which handles it.
    fn route(&mut self, tc: &Tc, now: Instant) -> Result<(), Reject> {
        let c = &tc.command;
        match c.owner() {
            Owner::Modes => {
                let facts = self.facts(now);
                let t = self.modes.handle(c, &facts, now, &mut self.events)?;
                if let Some(t) = t {
                    self.mode_changed(&t, now);
                }
            }
            Owner::Parameters => {
                if let Command::SetParam { param, value } = *c {
                    self.set_param(param, value).map_err(Reject::Param)?;
                    let value = value as f32;
                    self.events
                        .emit(now, EventArgs::ParameterSet { param, value });
                }
            }
            Owner::Gnc => {
                if let Some(m) = GncCommand::of(c) {
                    let cycle = self
                        .io
                        .cycle(now, self.sched.next_tick(), self.modes.mode());
                    self.gnc.on_command(&m, &cycle);
                }
            }
            Owner::Grippers => self.grippers.handle(c)?,
            Owner::Fdir => {
                self.fdir.handle(c)?;
                // Faults cleared: the allocation counts on the rated layout again.
                self.propulsion.restore(&self.io.params);
            }
            Owner::Scheduler => self.sched.handle(c)?,
            Owner::Housekeeping => self.hk.handle(c, tc.source, now, &self.io.params)?,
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

#[cfg(test)]
mod tests;
