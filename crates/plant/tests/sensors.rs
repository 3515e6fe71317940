//! Sensors sampled at their own rates, with seeded noise, latency and faults.

mod common;

use common::{plant_with, scenario};
use fsw::hw::ActuatorFrame;
use fsw::time::Duration;
use plant::{Fault, PlantConfig};

#[test]
fn joint_angles_read_through_the_rvdt_adc() {
    let mut p = plant_with(&scenario(), &PlantConfig::default());
    let cal = p.calibration();
    let mut err_sum = [0.0; 4];
    let n = 2000;
    for _ in 0..n {
        let f = p.step(&ActuatorFrame::SAFE);
        let q = p.state().q;
        for j in 0..4 {
            let e = cal.angle(f.joint_angle_adc[j]) - q[j];
            // 1e-4 rad noise and a 3.7e-4 rad count: never more than a few counts off.
            assert!(
                e.abs() < 4.0 * cal.angle_rad_per_count,
                "joint {j} error {e}"
            );
            err_sum[j] += e;
        }
    }
    for (j, e) in err_sum.iter().enumerate() {
        assert!(
            (e / f64::from(n)).abs() < 0.5 * cal.angle_rad_per_count,
            "joint {j} bias"
        );
    }
}

#[test]
fn joint_rate_channel_follows_a_spinning_joint() {
    let mut sc = scenario();
    sc.initial.joint_rates = [0.5, -0.3, 0.0, 0.0];
    let mut p = plant_with(&sc, &PlantConfig::default());
    let cal = p.calibration();
    for _ in 0..100 {
        p.step(&ActuatorFrame::SAFE);
    }
    let f = p.sensor_frame();
    let qd = p.state().qd;
    for (j, &rate) in qd.iter().enumerate() {
        let e = cal.rate(f.joint_rate_adc[j]) - rate;
        // Noise 5e-3 rad/s, count 2.4e-3 rad/s; 30 Hz bandwidth settled after 0.1 s.
        assert!(e.abs() < 0.03, "joint {j}: rate error {e}");
    }
}

#[test]
fn vision_packets_arrive_late_at_their_own_rate() {
    let mut p = plant_with(&scenario(), &PlantConfig::default());
    let spec = p.spec().sensors.vision.clone();
    let mut arrivals = Vec::new();
    let mut last_seq = 0;
    for _ in 0..1000 {
        let f = p.step(&ActuatorFrame::SAFE);
        if f.vision.seq != last_seq {
            last_seq = f.vision.seq;
            arrivals.push((f.stamp, f.vision.stamp));
            let b = f.vision.base.unwrap();
            assert!(
                b.x.hypot(b.y) < 6.0 * spec.position_noise,
                "base pose {b:?}"
            );
        }
    }
    // 30 Hz for one second.
    assert!(
        (29..=31).contains(&arrivals.len()),
        "{} packets",
        arrivals.len()
    );
    for (arrived, taken) in &arrivals {
        let late = arrived.seconds_since(*taken);
        assert!(
            late >= spec.latency - 1e-9 && late < spec.latency + 1.5e-3,
            "latency {late}"
        );
    }
    let gap = arrivals[5].1.seconds_since(arrivals[4].1);
    assert!((gap - 1.0 / spec.rate).abs() < 1e-3, "image interval {gap}");
}

#[test]
fn sensor_faults_freeze_drop_and_silence() {
    let mut sc = scenario();
    sc.initial.joint_rates = [0.4, 0.0, 0.0, 0.0];
    let mut p = plant_with(&sc, &PlantConfig::default());
    for _ in 0..10 {
        p.step(&ActuatorFrame::SAFE);
    }
    let before = p.sensor_frame();
    p.inject_fault(Fault::JointSensorFrozen { joint: 0 });
    p.inject_fault(Fault::JointSensorDropout { joint: 2 });
    p.inject_fault(Fault::VisionDropout);
    for _ in 0..200 {
        p.step(&ActuatorFrame::SAFE);
    }
    let f = p.sensor_frame();
    // The joint moved ~0.08 rad but the reading did not; dropout reads zero counts.
    assert_eq!(f.joint_angle_adc[0], before.joint_angle_adc[0]);
    assert!((p.state().q[0] - sc.initial.joint_angles[0]).abs() > 0.05);
    assert_eq!(f.joint_angle_adc[2], 0);
    assert_eq!(f.joint_rate_adc[2], 0);
    // At most the packets already in flight arrive after the dropout began.
    assert!(
        f.vision.seq <= before.vision.seq + 2,
        "{} vs {}",
        f.vision.seq,
        before.vision.seq
    );
    assert!(f.stamp.checked_duration_since(f.vision.stamp).unwrap() > Duration::from_millis(150));
    p.clear_faults();
    for _ in 0..100 {
        p.step(&ActuatorFrame::SAFE);
    }
    assert!(p.sensor_frame().vision.seq > f.vision.seq);
}

#[test]
fn scheduled_faults_start_and_end_on_time() {
    let mut sc = scenario();
    sc.faults.push(plant::ScheduledFault {
        start: 0.1,
        end: Some(0.2),
        fault: Fault::MotorDead { joint: 1 },
    });
    let mut p = plant_with(&sc, &PlantConfig::default());
    let cmd = ActuatorFrame {
        motor_dac: [0, 1000, 0, 0],
        ..ActuatorFrame::SAFE
    };
    let mut dead = 0;
    for _ in 0..300 {
        p.step(&cmd);
        if p.truth().joint_torques[1] == 0.0 {
            dead += 1;
        }
    }
    assert_eq!(dead, 100);
    let t = p.truth().joint_torques[1];
    assert!((t - p.calibration().torque(1, 1000)).abs() < 1e-12);
}

#[test]
fn battery_drains_with_load_and_reads_through_its_adc() {
    let mut p = plant_with(&scenario(), &PlantConfig::default());
    let e0 = p.battery().energy;
    let v0 = p.sensor_frame().battery_voltage_adc;
    let cmd = ActuatorFrame {
        motor_dac: [2047; 4],
        valves: 0,
        ..ActuatorFrame::SAFE
    };
    for _ in 0..1000 {
        p.step(&cmd);
    }
    let spec = p.spec().clone();
    // One second at the base load plus four motors at peak torque.
    let load = spec.battery.base_load
        + (0..4)
            .map(|j| spec.joint(j).power_at_max_torque)
            .sum::<f64>();
    let used = e0 - p.battery().energy;
    assert!(
        (used - load).abs() < 1e-6 * load,
        "used {used} J vs {load} J"
    );
    let cal = p.calibration();
    let volts = cal.battery_voltage(p.sensor_frame().battery_voltage_adc);
    assert!((volts - p.battery().voltage()).abs() <= cal.battery_v_per_count);
    assert!(p.sensor_frame().battery_voltage_adc <= v0);
}

#[test]
fn dac_counts_saturate_at_the_motor_limit() {
    let mut p = plant_with(&scenario(), &PlantConfig::default());
    let cmd = ActuatorFrame {
        motor_dac: [i16::MAX, i16::MIN, 100, -100],
        ..ActuatorFrame::SAFE
    };
    p.step(&cmd);
    let t = p.truth().joint_torques;
    let s = p.spec().clone();
    assert_eq!(t[0], s.joint(0).max_joint_torque());
    assert_eq!(t[1], -s.joint(1).max_joint_torque());
    assert!((t[2] - 100.0 * p.calibration().motor_nm_per_count[2]).abs() < 1e-15);
}

/// A battery sag drops the voltage the sensor frame reports (and the truth) by its amount, from
/// its start to its end.
#[test]
fn battery_sag_lowers_the_reported_voltage() {
    let mut sc = scenario();
    sc.faults.push(plant::ScheduledFault {
        start: 0.5,
        end: Some(1.0),
        fault: Fault::BatterySag { drop: 6.0 },
    });
    let mut p = plant_with(&sc, &PlantConfig::default());
    let cal = p.calibration();
    let read = |p: &mut plant::Plant| {
        let f = p.step(&ActuatorFrame::SAFE);
        cal.battery_voltage(f.battery_voltage_adc)
    };
    let before = read(&mut p);
    while p.time().as_secs_f64() < 0.7 {
        read(&mut p);
    }
    let sagged = read(&mut p);
    assert!(
        (before - sagged - 6.0).abs() < 2.0 * cal.battery_v_per_count,
        "{before} → {sagged}"
    );
    assert!((p.truth().battery_voltage - sagged).abs() < 2.0 * cal.battery_v_per_count);
    while p.time().as_secs_f64() < 1.2 {
        read(&mut p);
    }
    let after = read(&mut p);
    assert!(
        (after - before).abs() < 2.0 * cal.battery_v_per_count,
        "{before} → {after}"
    );
}
