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
    /// Whether monitor `m` is tripped.
    pub const fn is_tripped(&self, m: MonitorId) -> bool {
        self.tripped & (1 << m as u16) != 0
    }
}

/// All the monitors.
#[derive(Clone, Copy, Debug)]
pub struct Fdir {
    config: FdirConfig,
    monitors: [Monitor; MONITOR_COUNT],
}

impl Fdir {
    /// Monitors built from `config`.
    pub fn new(config: FdirConfig) -> Self {
        let mut monitors = [Monitor::new(1, 0); MONITOR_COUNT];
        for (m, (p, c)) in monitors.iter_mut().zip(config.persistence) {
            *m = Monitor::new(p, c);
        }
        Self { config, monitors }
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
mod tests {
    use super::*;

    fn nominal() -> FdirInputs {
        FdirInputs {
            now: Instant::from_nanos(10_000_000_000),
            joint_angle: [0.0; JOINT_COUNT],
            joint_torque_cmd: [0.1; JOINT_COUNT],
            innovation: 0.001,
            last_vision: Some(Instant::from_nanos(9_900_000_000)),
            tank_pressure: 1.0e6,
            accel_expected: [0.01, 0.0],
            accel_observed: Some([0.011, 0.0]),
            new_slips: 0,
            battery_voltage: 24.0,
            rvdt_residual: [0.001, -0.002, 0.0, 0.001],
            sensor_age: 0.0,
            jet_suspect: None,
            motor_fit: [MotorFit {
                lost: 0.02,
                drive: 0.1,
            }; JOINT_COUNT],
        }
    }

    fn fdir() -> Fdir {
        Fdir::new(FdirConfig::with_joint_limits([(-2.0, 2.0); JOINT_COUNT]))
    }

    #[test]
    fn persistence_counter() {
        let mut m = Monitor::new(3, 2);
        assert_eq!(m.update(true), MonitorState::Pending(1));
        assert_eq!(m.update(true), MonitorState::Pending(2));
        assert_eq!(m.update(false), MonitorState::Nominal);
        assert_eq!(m.update(true), MonitorState::Pending(1));
        assert_eq!(m.update(true), MonitorState::Pending(2));
        assert_eq!(m.update(true), MonitorState::Tripped);
        assert_eq!(m.update(true), MonitorState::Active);
        assert_eq!(m.update(false), MonitorState::Active);
        assert_eq!(m.update(false), MonitorState::Cleared);
        assert!(!m.is_tripped());
        assert_eq!(m.trips(), 1);
        let mut latched = Monitor::new(1, 0);
        assert_eq!(latched.update(true), MonitorState::Tripped);
        for _ in 0..100 {
            assert_eq!(latched.update(false), MonitorState::Active);
        }
        latched.clear();
        assert_eq!(latched.update(false), MonitorState::Nominal);
    }

    #[test]
    fn nominal_inputs_trip_nothing() {
        let mut f = fdir();
        let mut ev = EventLog::<16>::new();
        for _ in 0..50 {
            let v = f.evaluate(&nominal(), &Params::new(), &mut ev);
            assert_eq!(v.tripped, 0);
            assert_eq!(v.response, Response::None);
        }
        assert!(ev.is_empty());
    }

    /// Each fault, held, trips exactly its own monitor after its persistence, with its event and
    /// its response.
    #[test]
    fn each_fault_trips_its_monitor() {
        let p = Params::new();
        type Inject = fn(&mut FdirInputs);
        let faults: [(MonitorId, Inject); MONITOR_COUNT] = [
            (MonitorId::JointLimit, |x| x.joint_angle[2] = 1.95),
            (MonitorId::TorqueSaturation, |x| {
                x.joint_torque_cmd[1] = -2.0
            }),
            (MonitorId::EstimatorDivergence, |x| x.innovation = 0.2),
            (MonitorId::VisionLoss, |x| {
                x.last_vision = Some(Instant::from_nanos(9_000_000_000))
            }),
            (MonitorId::GasLow, |x| x.tank_pressure = 4.0e5),
            (MonitorId::ThrusterAnomaly, |x| {
                x.accel_observed = Some([-0.01, 0.0])
            }),
            (MonitorId::CycleSlips, |x| x.new_slips = 2),
            (MonitorId::BatteryLow, |x| x.battery_voltage = 19.5),
            (MonitorId::RvdtStuck, |x| x.rvdt_residual[2] = -0.03),
            (MonitorId::LinkLoss, |x| x.sensor_age = 0.5),
            (MonitorId::ThrusterWeak, |x| {
                x.jet_suspect = Some(weak_jet(3, 0.5))
            }),
            (MonitorId::MotorDead, |x| x.motor_fit[3].lost = 0.9),
        ];
        for (id, inject) in faults {
            let mut f = fdir();
            let mut ev = EventLog::<16>::new();
            let mut x = nominal();
            inject(&mut x);
            let persistence = f.config.persistence[id as usize].0;
            for k in 1..=persistence {
                let v = f.evaluate(&x, &p, &mut ev);
                assert_eq!(v.is_tripped(id), k == persistence, "{id:?} sample {k}");
                assert_eq!(v.tripped & !(1 << id as u16), 0, "{id:?} only");
                if k == persistence {
                    assert_eq!(v.response, id.response());
                }
                // The isolation is reported on the sample that trips, and only for its monitor.
                let isolated = id == MonitorId::RvdtStuck && k == persistence;
                assert_eq!(v.rvdt_stuck, isolated.then_some(2), "{id:?} sample {k}");
                let isolated = id == MonitorId::ThrusterWeak && k == persistence;
                assert_eq!(
                    v.thruster_weak,
                    isolated.then_some((3, 0.5)),
                    "{id:?} sample {k}"
                );
                let isolated = id == MonitorId::MotorDead && k == persistence;
                assert_eq!(v.motor_dead, isolated.then_some(3), "{id:?} sample {k}");
            }
            let e = ev.pop().unwrap();
            assert_eq!(e.id(), id.event());
            // Safe-response monitors raise a critical event, the others an error.
            let sev = match id.response() {
                Response::Safe => crate::dict::events::Severity::Critical,
                _ => crate::dict::events::Severity::Error,
            };
            assert_eq!(e.severity(), sev, "{id:?}");
            if id == MonitorId::JointLimit {
                assert_eq!(e.args, EventArgs::JointLimitApproach { joint: 2 });
            }
            if id == MonitorId::GasLow {
                assert_eq!(e.args, EventArgs::GasLow { pressure: 4.0e5 });
            }
            if id == MonitorId::BatteryLow {
                assert_eq!(e.args, EventArgs::BatteryLow { voltage: 19.5 });
            }
            if id == MonitorId::RvdtStuck {
                assert_eq!(
                    e.args,
                    EventArgs::RvdtStuck {
                        joint: 2,
                        residual: -0.03
                    }
                );
            }
            if id == MonitorId::ThrusterWeak {
                assert_eq!(
                    e.args,
                    EventArgs::ThrusterWeak {
                        thruster: 3,
                        efficiency: 0.5
                    }
                );
            }
            if id == MonitorId::MotorDead {
                assert_eq!(
                    e.args,
                    EventArgs::MotorDead {
                        joint: 3,
                        arm: 1,
                        lost: 0.9
                    }
                );
            }
            assert!(ev.is_empty());
        }
    }

    fn weak_jet(thruster: u8, efficiency: f64) -> JetSuspect {
        JetSuspect {
            thruster,
            efficiency,
            explained: 0.9,
        }
    }

    /// A jet is weak below `ThrusterWeakEfficiency` and down to `ThrusterDeadEfficiency`
    /// itself; at the weak limit it is healthy, below the dead limit it is the thruster
    /// anomaly's (a stuck-shut valve), not this monitor's.
    #[test]
    fn thruster_weak_between_its_limits() {
        let p = Params::new();
        let (weak, dead) = (
            p.get(ParamId::ThrusterWeakEfficiency),
            p.get(ParamId::ThrusterDeadEfficiency),
        );
        let judged = |eta: f64| {
            let mut x = nominal();
            x.jet_suspect = Some(weak_jet(5, eta));
            fdir().violations(&x, &p)[MonitorId::ThrusterWeak as usize]
        };
        assert!(!judged(weak).0);
        assert!(!judged(1.2).0);
        assert!(judged(weak - 1e-3).0);
        assert!(judged(dead).0);
        assert!(!judged(dead - 1e-3).0);
        assert!(!judged(0.0).0);
        assert_eq!(
            judged(0.5).1,
            EventArgs::ThrusterWeak {
                thruster: 5,
                efficiency: 0.5
            }
        );
        assert!(!fdir().violations(&nominal(), &p)[MonitorId::ThrusterWeak as usize].0);
    }

    /// The RVDT limit itself is good, either sign; just past it is not, and the isolation names
    /// the joint furthest off.
    #[test]
    fn rvdt_stuck_at_its_threshold_names_the_joint() {
        let p = Params::new();
        let limit = p.get(ParamId::RvdtResidualLimit);
        let mut x = nominal();
        x.rvdt_residual = [0.0, limit, -limit, 0.0];
        assert!(!fdir().violations(&x, &p)[MonitorId::RvdtStuck as usize].0);
        x.rvdt_residual = [0.0, 0.9 * limit, -1.001 * limit, 0.5 * limit];
        let v = fdir().violations(&x, &p)[MonitorId::RvdtStuck as usize];
        assert!(v.0);
        assert_eq!(
            v.1,
            EventArgs::RvdtStuck {
                joint: 2,
                residual: (-1.001 * limit) as f32
            }
        );
        x.rvdt_residual = [1.5 * limit, 0.0, 0.0, -2.0 * limit];
        let v = fdir().violations(&x, &p)[MonitorId::RvdtStuck as usize];
        assert_eq!(
            v.1,
            EventArgs::RvdtStuck {
                joint: 3,
                residual: (-2.0 * limit) as f32
            }
        );
    }

    /// The lost-share limit itself is good, just past it is not; a motor driven just under the
    /// drive floor is not judged at all, one at the floor is; the event names the joint that
    /// lost most, and its arm.
    #[test]
    fn motor_dead_at_its_thresholds_names_the_joint_and_arm() {
        let p = Params::new();
        let (limit, floor) = (
            p.get(ParamId::MotorLostLimit),
            p.get(ParamId::MotorDriveMin),
        );
        let judged = |fits: [(f64, f64); JOINT_COUNT]| {
            let mut x = nominal();
            x.motor_fit = fits.map(|(lost, drive)| MotorFit { lost, drive });
            fdir().violations(&x, &p)[MonitorId::MotorDead as usize]
        };
        let ok = (0.0, 0.1);
        assert!(!judged([ok, (limit, 0.1), ok, ok]).0);
        let v = judged([ok, (limit + 1e-6, 0.1), ok, ok]);
        assert!(v.0);
        assert_eq!(
            v.1,
            EventArgs::MotorDead {
                joint: 1,
                arm: 0,
                lost: (limit + 1e-6) as f32
            }
        );
        assert!(!judged([ok, ok, (1.0, floor - 1e-6), ok]).0);
        let v = judged([ok, ok, (1.0, floor), ok]);
        assert!(v.0);
        assert_eq!(
            v.1,
            EventArgs::MotorDead {
                joint: 2,
                arm: 1,
                lost: 1.0
            }
        );
        // The undriven joint's share, however large, does not name it.
        let v = judged([(5.0, 0.0), (0.6, 0.1), ok, (0.9, 0.05)]);
        assert_eq!(
            v.1,
            EventArgs::MotorDead {
                joint: 3,
                arm: 1,
                lost: 0.9
            }
        );
        assert!(!judged([(5.0, 0.0), ok, ok, ok]).0);
        // A negative share (the joint moved more than sent) is no dead motor.
        assert!(!judged([(-3.0, 0.5), ok, ok, ok]).0);
    }

    /// Of two motors that lost as much, the first is named; a non-finite share is named.
    #[test]
    fn motor_isolation_names_the_first_of_equals() {
        let fit = |lost, drive| MotorFit { lost, drive };
        let f = [fit(0.1, 1.0), fit(0.8, 1.0), fit(0.8, 1.0), fit(0.2, 1.0)];
        assert_eq!(least_acting(&f, 0.02), Some((1, 0.8)));
        let f = [
            fit(0.1, 1.0),
            fit(f64::NAN, 1.0),
            fit(0.9, 1.0),
            fit(0.2, 1.0),
        ];
        assert_eq!(least_acting(&f, 0.02).map(|w| w.0), Some(1));
        let f = [
            fit(0.1, 1.0),
            fit(0.3, f64::NAN),
            fit(0.2, 1.0),
            fit(0.0, 0.0),
        ];
        assert_eq!(least_acting(&f, 0.02), Some((1, 0.3)));
        assert_eq!(least_acting(&[fit(1.0, 0.01); JOINT_COUNT], 0.02), None);
    }

    /// The brown-out limit itself is good; a millivolt below it is not.
    #[test]
    fn battery_low_at_its_threshold() {
        let p = Params::new();
        let limit = p.get(ParamId::BatteryLowVoltage);
        let mut x = nominal();
        x.battery_voltage = limit;
        assert!(!fdir().violations(&x, &p)[MonitorId::BatteryLow as usize].0);
        x.battery_voltage = limit - 1e-3;
        assert!(fdir().violations(&x, &p)[MonitorId::BatteryLow as usize].0);
    }

    #[test]
    fn non_finite_measurements_are_violations() {
        let mut x = nominal();
        x.joint_angle[0] = f64::NAN;
        x.joint_torque_cmd[3] = f64::INFINITY;
        x.innovation = f64::NAN;
        x.tank_pressure = f64::NAN;
        x.accel_observed = Some([f64::NAN, 0.0]);
        x.battery_voltage = f64::NAN;
        x.rvdt_residual[1] = f64::NAN;
        x.motor_fit[2].lost = f64::NAN;
        let v = fdir().violations(&x, &Params::new());
        // Vision loss is judged on time stamps, not values.
        for m in [0, 1, 2, 4, 5, 7, 8, 11] {
            assert!(v[m].0, "{m}: {v:?}");
        }
        assert_eq!(v[1].1, EventArgs::TorqueSaturation { joint: 3 });
    }

    /// A joint is judged by both stops: at `lo + margin` or `hi − margin` it is still clear; a
    /// hair inside either it is approaching, and the event names that joint.
    #[test]
    fn joint_limits_at_both_margins() {
        let p = Params::new();
        let margin = p.get(ParamId::JointLimitMargin);
        let f = Fdir::new(FdirConfig::with_joint_limits([
            (-2.0, 2.0),
            (-1.5, 0.5),
            (-2.5, 1.0),
            (0.2, 2.2),
        ]));
        let judged = |j: usize, q: f64| {
            let mut x = nominal();
            x.joint_angle = [0.0, -0.5, 0.0, 1.0];
            x.joint_angle[j] = q;
            f.violations(&x, &p)[MonitorId::JointLimit as usize]
        };
        for (j, (lo, hi)) in f.config.joint_limits.iter().copied().enumerate() {
            assert!(!judged(j, lo + margin).0, "joint {j} at its lower margin");
            assert!(!judged(j, hi - margin).0, "joint {j} at its upper margin");
            let low = judged(j, lo + margin - 1e-6);
            assert!(low.0, "joint {j} toward its lower stop");
            assert_eq!(low.1, EventArgs::JointLimitApproach { joint: j as u8 });
            assert!(
                judged(j, hi - margin + 1e-6).0,
                "joint {j} toward its upper stop"
            );
        }
    }

    /// Every threshold: the limit itself is on the good side of `>` or `<`, and the torque
    /// limit (`≥`) on the bad side.
    #[test]
    fn every_threshold_at_its_limit() {
        let p = Params::new();
        let f = fdir();
        let at = |m: MonitorId, set: &dyn Fn(&mut FdirInputs)| {
            let mut x = nominal();
            set(&mut x);
            f.violations(&x, &p)[m as usize].0
        };
        let innov = p.get(ParamId::EstimatorInnovationLimit);
        assert!(!at(MonitorId::EstimatorDivergence, &|x| x.innovation = innov));
        assert!(at(MonitorId::EstimatorDivergence, &|x| x.innovation =
            innov + 1e-9));
        let torque = p.get(ParamId::TorqueLimit);
        assert!(at(MonitorId::TorqueSaturation, &|x| x.joint_torque_cmd
            [2] = -torque));
        assert!(!at(MonitorId::TorqueSaturation, &|x| x.joint_torque_cmd
            [2] =
            torque - 1e-9));
        let gas = p.get(ParamId::GasLowPressure);
        assert!(!at(MonitorId::GasLow, &|x| x.tank_pressure = gas));
        assert!(at(MonitorId::GasLow, &|x| x.tank_pressure = gas - 1.0));
        let timeout = p.get(ParamId::VisionTimeout);
        let nanos = (timeout * 1e9) as u64;
        assert!(!at(MonitorId::VisionLoss, &|x| x.last_vision =
            Some(Instant::from_nanos(10_000_000_000 - nanos))));
        assert!(at(MonitorId::VisionLoss, &|x| x.last_vision =
            Some(Instant::from_nanos(10_000_000_000 - nanos - 1_000))));
        assert!(at(MonitorId::VisionLoss, &|x| x.last_vision = None));
        let anomaly = p.get(ParamId::ThrusterAnomalyAccel);
        assert!(!at(MonitorId::ThrusterAnomaly, &|x| {
            x.accel_expected = [anomaly, 0.0];
            x.accel_observed = Some([0.0, 0.0]);
        }));
        assert!(at(MonitorId::ThrusterAnomaly, &|x| {
            x.accel_expected = [anomaly + 1e-9, 0.0];
            x.accel_observed = Some([0.0, 0.0]);
        }));
        assert!(!at(MonitorId::ThrusterAnomaly, &|x| x.accel_observed = None));
        let age = p.get(ParamId::LinkTimeout);
        assert!(!at(MonitorId::LinkLoss, &|x| x.sensor_age = age));
        assert!(at(MonitorId::LinkLoss, &|x| x.sensor_age = age + 1e-9));
        assert!(!at(MonitorId::CycleSlips, &|x| x.new_slips = 0));
        assert!(at(MonitorId::CycleSlips, &|x| x.new_slips = 1));
    }

    /// The anomaly is the norm of the error in x and y: an error mostly in y, just inside the
    /// limit, is not one; the same with y a little larger is, and the event carries the norm.
    #[test]
    fn thruster_anomaly_is_the_norm_of_both_axes() {
        let p = Params::new();
        let mut x = nominal();
        x.accel_expected = [0.004, 0.02];
        x.accel_observed = Some([0.0, 0.011]);
        let v = fdir().violations(&x, &p)[MonitorId::ThrusterAnomaly as usize];
        assert!(!v.0, "‖(0.004, 0.009)‖ = 0.00985 m/s²");
        x.accel_observed = Some([0.0, 0.0105]);
        let v = fdir().violations(&x, &p)[MonitorId::ThrusterAnomaly as usize];
        assert!(v.0, "‖(0.004, 0.0095)‖ = 0.01031 m/s²");
        let EventArgs::ThrusterAnomaly { accel_error } = v.1 else {
            panic!("{:?}", v.1)
        };
        assert!((f64::from(accel_error) - libm::hypot(0.004, 0.0095)).abs() < 1e-7);
    }

    /// A degrade monitor that clears raises `monitor_cleared` naming it, and a latched degrade
    /// monitor (gas low) is no latched fault: only a latched Safe one is.
    #[test]
    fn clearing_is_evented_and_only_safe_monitors_latch_a_fault() {
        let p = Params::new();
        let mut f = fdir();
        let mut ev = EventLog::<16>::new();
        let mut x = nominal();
        x.joint_angle[1] = 1.95;
        let v = f.evaluate(&x, &p, &mut ev);
        assert!(v.is_tripped(MonitorId::JointLimit) && !v.fault_latched);
        assert_eq!(ev.pop().unwrap().id(), EventId::JointLimitApproach);
        let clear_after = f.config.persistence[MonitorId::JointLimit as usize].1;
        for k in 1..=clear_after {
            let v = f.evaluate(&nominal(), &p, &mut ev);
            assert_eq!(
                v.is_tripped(MonitorId::JointLimit),
                k < clear_after,
                "good {k}"
            );
        }
        let e = ev.pop().expect("a cleared event");
        assert_eq!(
            e.args,
            EventArgs::MonitorCleared {
                monitor: MonitorId::JointLimit
            }
        );
        assert_eq!(e.severity(), crate::dict::events::Severity::Info);
        assert!(ev.is_empty());

        let mut x = nominal();
        x.tank_pressure = 1.0e5;
        let mut v = f.evaluate(&x, &p, &mut ev);
        for _ in 1..20 {
            v = f.evaluate(&x, &p, &mut ev);
        }
        assert!(v.is_tripped(MonitorId::GasLow), "{v:?}");
        assert_eq!(v.response, Response::Degrade);
        assert!(!v.fault_latched, "gas low latches its monitor, not a fault");
        assert_eq!(f.monitor(MonitorId::GasLow).trips(), 1);
    }

    /// Trips are counted, each time.
    #[test]
    fn trips_are_counted() {
        let mut m = Monitor::new(1, 1);
        for _ in 0..3 {
            assert_eq!(m.update(true), MonitorState::Tripped);
            assert_eq!(m.update(false), MonitorState::Cleared);
        }
        assert_eq!(m.trips(), 3);
    }

    /// Names, index round trip and display.
    #[test]
    fn monitor_names_and_indices() {
        let names = [
            "joint_limit",
            "torque_saturation",
            "estimator_divergence",
            "vision_loss",
            "gas_low",
            "thruster_anomaly",
            "cycle_slips",
            "battery_low",
            "rvdt_stuck",
            "link_loss",
            "thruster_weak",
            "motor_dead",
        ];
        for (i, m) in MonitorId::ALL.iter().enumerate() {
            assert_eq!(MonitorId::from_u8(i as u8), Some(*m));
            assert_eq!(*m as usize, i);
            assert_eq!(m.name(), names[i]);
            assert_eq!(std::format!("{m}"), names[i]);
        }
        assert_eq!(MonitorId::from_u8(MONITOR_COUNT as u8), None);
        assert_eq!(MonitorId::from_u8(u8::MAX), None);
    }

    /// Of two joints equally far off, the first is named.
    #[test]
    fn rvdt_isolation_names_the_first_of_equals() {
        assert_eq!(furthest_off(&[0.0, 0.03, -0.03, 0.01]), (1, 0.03));
        assert_eq!(furthest_off(&[0.0, 0.0, 0.0, 0.0]), (0, 0.0));
        assert_eq!(furthest_off(&[0.01, f64::NAN, 0.5, 0.0]).0, 1);
    }

    #[test]
    fn safe_faults_latch_and_clear_by_command() {
        let mut f = fdir();
        let mut ev = EventLog::<16>::new();
        let mut x = nominal();
        x.innovation = 1.0;
        for _ in 0..3 {
            f.evaluate(&x, &Params::new(), &mut ev);
        }
        let v = f.evaluate(&nominal(), &Params::new(), &mut ev);
        assert!(v.fault_latched);
        assert_eq!(v.response, Response::Safe);
        f.clear_all();
        let v = f.evaluate(&nominal(), &Params::new(), &mut ev);
        assert_eq!((v.tripped, v.fault_latched), (0, false));
    }
}
