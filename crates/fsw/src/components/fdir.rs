//! Fault detection, isolation and recovery: persistence-counter monitors over measured values.
//!
//! # Monitor rule
//!
//! Each sample is either a violation or not. A monitor trips when it has seen `persistence`
//! consecutive violations; a single good sample resets the count. A tripped monitor raises its
//! event once, and asks for its [`Response`] every sample until it clears: after `clear_after`
//! consecutive good samples, or never when `clear_after = 0` (latched until a ground
//! [`Monitor::clear`]).
//!
//! # The monitors ([`Fdir`])
//!
//! | monitor | violation | response |
//! |---|---|---|
//! | joint-limit approach | any joint within `JointLimitMargin` of its limit | degrade |
//! | torque saturation | any `|τ_cmd| ≥ TorqueLimit` | degrade |
//! | estimator divergence | position innovation `> EstimatorInnovationLimit` | Safe |
//! | vision loss | `now − last vision packet > VisionTimeout` | degrade |
//! | gas low | tank pressure `< GasLowPressure` | degrade |
//! | thruster anomaly | `‖a_expected − a_observed‖ > ThrusterAnomalyAccel` | Safe |
//! | cycle slips | new slips in each of `persistence` samples | Safe |
//! | battery low | battery voltage `< BatteryLowVoltage` (a brown-out) | Safe |
//! | RVDT stuck | a joint's angle off its integrated rate by `> RvdtResidualLimit`; isolated to the joint furthest off | degrade: that joint's angle from its rate |
//! | link loss | the sensor frame is older than `LinkTimeout` (frames missing or stale) | Safe |
//! | thruster weak | the jet that best explains the acceleration residual ([`crate::components::jets`]) gives `< ThrusterWeakEfficiency` of its thrust but `≥ ThrusterDeadEfficiency`; isolated to that jet | degrade: the allocation counts the jet at its efficiency |
//! | motor dead | of the motors sent `≥ MotorDriveMin` RMS over the fit's window, the one whose torque least acted lost `> MotorLostLimit` of it ([`MotorFit`]); isolated to that joint | degrade: its arm limp, the other arm on its task (a two-arm carry: Safe) |
//!
//! They are pure logic: the caller measures, FDIR decides. A non-finite measurement counts as a
//! violation.

use crate::base::hw::JOINT_COUNT;
use crate::base::time::Instant;
use crate::components::estimator::MotorFit;
use crate::components::jets::JetSuspect;
use crate::dict::cmd::{Command, Reject};
use crate::dict::events::{EventArgs, EventId, EventLog};
pub use crate::dict::monitor::{MONITOR_COUNT, MonitorId};
use crate::dict::params::{ParamId, Params};

/// What a tripped monitor asks for.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum Response {
    /// Nothing.
    None,
    /// Keep the mode but degrade (limit motion, hold, use another sensor).
    Degrade,
    /// Go to Safe.
    Safe,
}

/// What one sample did to a monitor.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum MonitorState {
    /// No violation pending.
    Nominal,
    /// Violations counted, not yet persistent (count so far).
    Pending(u16),
    /// Tripped on this sample.
    Tripped,
    /// Still tripped.
    Active,
    /// Cleared on this sample.
    Cleared,
}

/// A generic persistence-counter monitor.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Monitor {
    persistence: u16,
    clear_after: u16,
    bad: u16,
    good: u16,
    tripped: bool,
    trips: u32,
}

impl Monitor {
    /// Trips after `persistence` (≥ 1) consecutive violations; clears after `clear_after`
    /// consecutive good samples (0 = latched).
    pub const fn new(persistence: u16, clear_after: u16) -> Self {
        Self {
            persistence: if persistence == 0 { 1 } else { persistence },
            clear_after,
            bad: 0,
            good: 0,
            tripped: false,
            trips: 0,
        }
    }

    /// Feeds one sample.
    pub fn update(&mut self, violated: bool) -> MonitorState {
        if violated {
            self.good = 0;
            self.bad = self.bad.saturating_add(1);
            if self.tripped {
                MonitorState::Active
            } else if self.bad >= self.persistence {
                self.tripped = true;
                self.trips = self.trips.saturating_add(1);
                MonitorState::Tripped
            } else {
                MonitorState::Pending(self.bad)
            }
        } else {
            self.bad = 0;
            if !self.tripped {
                return MonitorState::Nominal;
            }
            self.good = self.good.saturating_add(1);
            if self.clear_after > 0 && self.good >= self.clear_after {
                self.tripped = false;
                self.good = 0;
                MonitorState::Cleared
            } else {
                MonitorState::Active
            }
        }
    }

    /// Whether tripped.
    pub const fn is_tripped(&self) -> bool {
        self.tripped
    }

    /// Times tripped since start.
    pub const fn trips(&self) -> u32 {
        self.trips
    }

    /// Clears a trip (ground command).
    pub fn clear(&mut self) {
        self.tripped = false;
        self.bad = 0;
        self.good = 0;
    }
}

impl MonitorId {
    /// The event raised when it trips.
    pub const fn event(self) -> EventId {
        match self {
            MonitorId::JointLimit => EventId::JointLimitApproach,
            MonitorId::TorqueSaturation => EventId::TorqueSaturation,
            MonitorId::EstimatorDivergence => EventId::EstimatorDivergence,
            MonitorId::VisionLoss => EventId::VisionLoss,
            MonitorId::GasLow => EventId::GasLow,
            MonitorId::ThrusterAnomaly => EventId::ThrusterAnomaly,
            MonitorId::CycleSlips => EventId::SlipsPersistent,
            MonitorId::BatteryLow => EventId::BatteryLow,
            MonitorId::RvdtStuck => EventId::RvdtStuck,
            MonitorId::LinkLoss => EventId::LinkLoss,
            MonitorId::ThrusterWeak => EventId::ThrusterWeak,
            MonitorId::MotorDead => EventId::MotorDead,
        }
    }

    /// What it asks for when tripped.
    pub const fn response(self) -> Response {
        match self {
            MonitorId::EstimatorDivergence
            | MonitorId::ThrusterAnomaly
            | MonitorId::CycleSlips
            | MonitorId::BatteryLow
            | MonitorId::LinkLoss => Response::Safe,
            _ => Response::Degrade,
        }
    }
}

/// Per-monitor persistence settings (samples) and joint limits.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FdirConfig {
    /// Joint angle limits (rad), (min, max) per joint.
    pub joint_limits: [(f64, f64); JOINT_COUNT],
    /// (persistence, clear_after) per monitor, in [`MonitorId`] order.
    pub persistence: [(u16, u16); MONITOR_COUNT],
}

impl FdirConfig {
    /// Representative settings for a 10 Hz FDIR sample: joint-limit and vision 1 sample, torque
    /// saturation 5 (0.5 s), estimator 3, gas 10 (1 s, latched), thruster anomaly 5 (latched),
    /// slips 3 (latched), battery 3 (latched: a brown-out is not trusted to recover by itself),
    /// RVDT 2 (latched: the joint stays on its rate until the ground clears it), link loss 1
    /// (latched), thruster weak 3 (latched: the jet stays derated until the ground clears it),
    /// motor dead 3 (latched: the arm stays limp); the other degrade monitors clear after 5 good
    /// samples.
    pub const fn with_joint_limits(joint_limits: [(f64, f64); JOINT_COUNT]) -> Self {
        Self {
            joint_limits,
            persistence: [
                (1, 5),
                (5, 5),
                (3, 0),
                (1, 5),
                (10, 0),
                (5, 0),
                (3, 0),
                (3, 0),
                (2, 0),
                (1, 0),
                (3, 0),
                (3, 0),
            ],
        }
    }
}

/// One FDIR sample's measurements.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FdirInputs {
    /// Flight time of the sample.
    pub now: Instant,
    /// Joint angles (rad).
    pub joint_angle: [f64; JOINT_COUNT],
    /// Joint torque commands before limiting (N·m).
    pub joint_torque_cmd: [f64; JOINT_COUNT],
    /// Norm of the estimator's position innovation (m); 0 when no vision update.
    pub innovation: f64,
    /// Arrival time of the latest vision packet, if any has arrived.
    pub last_vision: Option<Instant>,
    /// Tank pressure (Pa).
    pub tank_pressure: f64,
    /// Base acceleration the commanded thrust should give (m/s², table frame).
    pub accel_expected: [f64; 2],
    /// Base acceleration observed by the estimator, if it has one (m/s², table frame).
    pub accel_observed: Option<[f64; 2]>,
    /// Cycle slips since the previous sample (all groups).
    pub new_slips: u64,
    /// Battery voltage (V).
    pub battery_voltage: f64,
    /// Each joint's RVDT against its integrated rate (rad), from the estimator.
    pub rvdt_residual: [f64; JOINT_COUNT],
    /// Age of the sensor frame in hand: the flight time now less its sampling time (s).
    pub sensor_age: f64,
    /// The jet that best explains the acceleration residual, if one does.
    pub jet_suspect: Option<JetSuspect>,
    /// Each motor's torque sent against the torque its joint's motion took, from the estimator.
    pub motor_fit: [MotorFit; JOINT_COUNT],
}

/// The outcome of one FDIR sample.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Verdict {
    /// Monitors tripped now (bit mask by [`MonitorId`]).
    pub tripped: u16,
    /// The strongest response asked for.
    pub response: Response,
    /// Some Safe-response monitor is tripped and latched (fault to clear from the ground).
    pub fault_latched: bool,
    /// A joint whose RVDT was judged stuck on this sample (isolation, reported once).
    pub rvdt_stuck: Option<u8>,
    /// A jet judged weak on this sample and its efficiency (1) (isolation, reported once).
    pub thruster_weak: Option<(u8, f64)>,
    /// A joint whose motor was judged dead on this sample (isolation, reported once).
    pub motor_dead: Option<u8>,
}

impl Verdict {
    /// Nothing tripped, nothing isolated.
    pub const NONE: Verdict = Verdict {
        tripped: 0,
        response: Response::None,
        fault_latched: false,
        rvdt_stuck: None,
        thruster_weak: None,
        motor_dead: None,
    };

    /// Whether monitor `m` is tripped.
    pub const fn is_tripped(&self, m: MonitorId) -> bool {
        self.tripped & (1 << m as u16) != 0
    }
}

/// All the monitors, the latest verdict and what FDIR has isolated.
#[derive(Clone, Copy, Debug)]
pub struct Fdir {
    config: FdirConfig,
    monitors: [Monitor; MONITOR_COUNT],
    verdict: Verdict,
    /// A Safe-response fault has latched since the last `clear_faults`.
    latched: bool,
    /// Arms disabled for a dead motor (bit per arm): their motors get zero.
    disabled_arms: u8,
    /// Cycle slips of all groups as last sampled.
    slips_seen: u64,
}

impl Fdir {
    /// Monitors built from `config`.
    pub fn new(config: FdirConfig) -> Self {
        let mut monitors = [Monitor::new(1, 0); MONITOR_COUNT];
        for (m, (p, c)) in monitors.iter_mut().zip(config.persistence) {
            *m = Monitor::new(p, c);
        }
        Self {
            config,
            monitors,
            verdict: Verdict::NONE,
            latched: false,
            disabled_arms: 0,
            slips_seen: 0,
        }
    }

    /// The latest sample's verdict.
    pub fn verdict(&self) -> &Verdict {
        &self.verdict
    }

    /// Whether a Safe-response fault has latched since faults were last cleared.
    pub fn fault_latched(&self) -> bool {
        self.latched
    }

    /// Arms disabled for a dead motor (bit per arm: joints 0, 1 are arm 0's).
    pub fn disabled_arms(&self) -> u8 {
        self.disabled_arms
    }

    /// Slips since the previous call, of the `total` counted so far (all groups).
    pub fn new_slips(&mut self, total: u64) -> u64 {
        let new = total - self.slips_seen.min(total);
        self.slips_seen = total;
        new
    }

    /// One slow cycle's sample ([`Fdir::evaluate`]), kept as the latest verdict; a latched
    /// fault stays latched and a dead motor's arm stays disabled.
    pub fn sample<const Q: usize>(
        &mut self,
        x: &FdirInputs,
        p: &Params,
        events: &mut EventLog<Q>,
    ) -> Verdict {
        let v = self.evaluate(x, p, events);
        self.verdict = v;
        self.latched |= v.fault_latched;
        if let Some(joint) = v.motor_dead {
            self.disabled_arms |= 1 << (joint / 2);
        }
        v
    }

    /// Handles a command it owns: `clear_faults` clears every monitor, the latch and the
    /// verdict (an arm disabled for a dead motor stays disabled). Others change nothing.
    pub fn handle(&mut self, c: &Command) -> Result<(), Reject> {
        if let Command::ClearFaults {} = c {
            self.clear_all();
            self.latched = false;
            self.verdict = Verdict::NONE;
        }
        Ok(())
    }

    /// Monitor `m`.
    pub fn monitor(&self, m: MonitorId) -> &Monitor {
        &self.monitors[m as usize]
    }

    /// Clears every monitor (ground command).
    pub fn clear_all(&mut self) {
        for m in self.monitors.iter_mut() {
            m.clear();
        }
    }

    /// The violations of one sample, by monitor, each with the event it raises on tripping
    /// (naming the joint, the innovation, the pressure, ...).
    pub fn violations(&self, x: &FdirInputs, p: &Params) -> [(bool, EventArgs); MONITOR_COUNT] {
        let bad = |v: f64, limit: f64| !v.is_finite() || v > limit;
        let margin = p.get(ParamId::JointLimitMargin);
        let mut joint = None;
        let mut torque = None;
        for j in 0..JOINT_COUNT {
            let q = x.joint_angle[j];
            let (lo, hi) = self.config.joint_limits[j];
            if joint.is_none() && (!q.is_finite() || q < lo + margin || q > hi - margin) {
                joint = Some(j as u8);
            }
            let t = x.joint_torque_cmd[j];
            if torque.is_none() && (!t.is_finite() || libm::fabs(t) >= p.get(ParamId::TorqueLimit))
            {
                torque = Some(j as u8);
            }
        }
        let vision = match x.last_vision {
            None => true,
            Some(t) => x.now.seconds_since(t) > p.get(ParamId::VisionTimeout),
        };
        let accel_error = x.accel_observed.map(|a| {
            let dx = x.accel_expected[0] - a[0];
            let dy = x.accel_expected[1] - a[1];
            libm::sqrt(dx * dx + dy * dy)
        });
        let thruster = accel_error.is_some_and(|e| bad(e, p.get(ParamId::ThrusterAnomalyAccel)));
        // A jet below the dead limit is a stuck-shut valve: the thruster anomaly's to answer.
        let weak = x.jet_suspect.filter(|s| {
            s.efficiency < p.get(ParamId::ThrusterWeakEfficiency)
                && s.efficiency >= p.get(ParamId::ThrusterDeadEfficiency)
        });
        [
            (
                joint.is_some(),
                EventArgs::JointLimitApproach {
                    joint: joint.unwrap_or(0),
                },
            ),
            (
                torque.is_some(),
                EventArgs::TorqueSaturation {
                    joint: torque.unwrap_or(0),
                },
            ),
            (
                bad(x.innovation, p.get(ParamId::EstimatorInnovationLimit)),
                EventArgs::EstimatorDivergence {
                    innovation: x.innovation as f32,
                },
            ),
            (vision, EventArgs::VisionLoss {}),
            (
                !x.tank_pressure.is_finite() || x.tank_pressure < p.get(ParamId::GasLowPressure),
                EventArgs::GasLow {
                    pressure: x.tank_pressure as f32,
                },
            ),
            (
                thruster,
                EventArgs::ThrusterAnomaly {
                    accel_error: accel_error.unwrap_or(0.0) as f32,
                },
            ),
            (
                x.new_slips > 0,
                EventArgs::SlipsPersistent {
                    slips: x.new_slips.min(u64::from(u32::MAX)) as u32,
                },
            ),
            (
                !x.battery_voltage.is_finite()
                    || x.battery_voltage < p.get(ParamId::BatteryLowVoltage),
                EventArgs::BatteryLow {
                    voltage: x.battery_voltage as f32,
                },
            ),
            {
                let (joint, residual) = furthest_off(&x.rvdt_residual);
                (
                    bad(libm::fabs(residual), p.get(ParamId::RvdtResidualLimit)),
                    EventArgs::RvdtStuck {
                        joint,
                        residual: residual as f32,
                    },
                )
            },
            (
                bad(x.sensor_age, p.get(ParamId::LinkTimeout)),
                EventArgs::LinkLoss {
                    age: x.sensor_age as f32,
                },
            ),
            (
                weak.is_some(),
                EventArgs::ThrusterWeak {
                    thruster: weak.map_or(0, |s| s.thruster),
                    efficiency: weak.map_or(1.0, |s| s.efficiency) as f32,
                },
            ),
            {
                let (joint, lost) =
                    least_acting(&x.motor_fit, p.get(ParamId::MotorDriveMin)).unwrap_or((0, 0.0));
                (
                    bad(lost, p.get(ParamId::MotorLostLimit)),
                    EventArgs::MotorDead {
                        joint,
                        arm: joint / 2,
                        lost: lost as f32,
                    },
                )
            },
        ]
    }

    /// Feeds one sample to every monitor, raises events for trips and clears, and returns the
    /// verdict.
    pub fn evaluate<const Q: usize>(
        &mut self,
        x: &FdirInputs,
        p: &Params,
        events: &mut EventLog<Q>,
    ) -> Verdict {
        let v = self.violations(x, p);
        let mut tripped = 0u16;
        let mut response = Response::None;
        let mut fault_latched = false;
        let mut rvdt_stuck = None;
        let mut thruster_weak = None;
        let mut motor_dead = None;
        for (i, id) in MonitorId::ALL.iter().enumerate() {
            let (violated, event) = v[i];
            let m = &mut self.monitors[i];
            match m.update(violated) {
                MonitorState::Tripped => {
                    match event {
                        EventArgs::RvdtStuck { joint, .. } => rvdt_stuck = Some(joint),
                        EventArgs::ThrusterWeak { thruster, .. } => {
                            // The estimate itself, not the event's narrowed copy.
                            let eta = x.jet_suspect.map_or(1.0, |s| s.efficiency);
                            thruster_weak = Some((thruster, eta));
                        }
                        EventArgs::MotorDead { joint, .. } => motor_dead = Some(joint),
                        _ => {}
                    }
                    events.emit(x.now, event);
                }
                MonitorState::Cleared => {
                    events.emit(x.now, EventArgs::MonitorCleared { monitor: *id });
                }
                _ => {}
            }
            if m.is_tripped() {
                tripped |= 1 << i;
                response = response.max(id.response());
                if id.response() == Response::Safe && m.clear_after == 0 {
                    fault_latched = true;
                }
            }
        }
        Verdict {
            tripped,
            response,
            fault_latched,
            rvdt_stuck,
            thruster_weak,
            motor_dead,
        }
    }
}

/// Of the motors sent at least `drive_min` RMS (N·m), the one whose torque least acted: the
/// largest lost share (a non-finite one counts as the largest; the first of equals), and that
/// share. `None` if no motor was driven enough to judge.
fn least_acting(fits: &[MotorFit; JOINT_COUNT], drive_min: f64) -> Option<(u8, f64)> {
    let mut worst: Option<(u8, f64)> = None;
    for (j, f) in fits.iter().enumerate() {
        // `!(a < b)` rather than `a >= b`: a non-finite drive is judged, not passed over.
        #[allow(clippy::neg_cmp_op_on_partial_ord)]
        let driven = !(f.drive < drive_min);
        if !driven {
            continue;
        }
        match worst {
            Some((_, w)) if !w.is_finite() => break,
            Some((_, w)) if f.lost.is_finite() && f.lost <= w => {}
            _ => worst = Some((j as u8, f.lost)),
        }
    }
    worst
}

/// The joint whose residual is largest in magnitude, and that residual (a non-finite one
/// counts as the largest).
fn furthest_off(r: &[f64; JOINT_COUNT]) -> (u8, f64) {
    let mut worst = (0u8, r[0]);
    for (j, v) in r.iter().enumerate().skip(1) {
        if !worst.1.is_finite() {
            break;
        }
        if !v.is_finite() || libm::fabs(*v) > libm::fabs(worst.1) {
            worst = (j as u8, *v);
        }
    }
    worst
}

#[cfg(test)]
mod tests;
