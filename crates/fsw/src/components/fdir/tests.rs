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

/// The slips FDIR samples are those since its last sample, of the running total; a total that
/// went down (the statistics reset) counts none, and the count goes on from there.
#[test]
fn new_slips_are_those_since_the_last_sample() {
    let mut f = fdir();
    assert_eq!(f.new_slips(3), 3);
    assert_eq!(f.new_slips(3), 0);
    assert_eq!(f.new_slips(5), 2);
    assert_eq!(f.new_slips(1), 0);
    assert_eq!(f.new_slips(4), 3);
}

/// A sample's verdict is kept; a latched fault and a dead motor's arm outlive the sample that
/// found them, and `clear_faults` clears the latch and the verdict but not the arm.
#[test]
fn the_verdict_latch_and_disabled_arms_are_kept_until_cleared() {
    let mut f = fdir();
    let p = Params::new();
    let mut events = EventLog::<64>::new();
    let mut x = nominal();
    x.battery_voltage = 0.0;
    let mut latched = false;
    for _ in 0..20 {
        let v = f.sample(&x, &p, &mut events);
        assert_eq!(f.verdict(), &v);
        latched |= v.fault_latched;
    }
    assert!(
        f.verdict().is_tripped(MonitorId::BatteryLow),
        "{:?}",
        f.verdict()
    );
    assert_eq!(f.fault_latched(), latched);
    assert!(f.fault_latched(), "brown-out latches");
    let v = f.sample(&nominal(), &p, &mut events);
    assert!(f.fault_latched(), "the latch outlives the fault: {v:?}");
    assert_eq!(f.handle(&Command::ResetStats {}), Ok(()));
    assert!(f.fault_latched(), "another owner's command clears nothing");
    assert_eq!(f.handle(&Command::ClearFaults {}), Ok(()));
    assert!(!f.fault_latched());
    assert_eq!(f.verdict(), &Verdict::NONE);
    assert_eq!(f.disabled_arms(), 0);
}
