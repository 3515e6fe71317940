//! One jet fires: force and torque on the base, valve timing, gas use.

mod common;

use common::{plant_with, scenario};
use fsw::hw::ActuatorFrame;
use plant::{Fault, PlantConfig};

fn valve(mask: u8) -> ActuatorFrame {
    ActuatorFrame {
        valves: mask,
        ..ActuatorFrame::SAFE
    }
}

#[test]
fn one_jet_pushes_the_base_as_computed_by_hand() {
    let mut p = plant_with(&scenario(), &PlantConfig::default());
    let spec = p.spec().clone();
    let jet = &spec.thrusters[0];
    let dt = p.dt();
    let m0 = p.momentum();
    let gas0 = p.gas().mass;
    let pulse_steps = 100; // 100 ms command
    let mut firing_steps = 0u32;
    let mut first_firing = None;
    // Hand-integrated change of angular momentum about the moving system centre of mass.
    let mut dh_expected = 0.0;
    let mut j = [0.0; 2];
    for k in 0..300u32 {
        let cmd = valve(if k < pulse_steps { 1 } else { 0 });
        let before = p.truth();
        p.step(&cmd);
        let t = p.truth();
        if t.thrusters_firing & 1 != 0 {
            firing_steps += 1;
            first_firing.get_or_insert(k);
            // Jet 0 on the corner at (r, 0), pushing along (−1, 1)/√2: 1 N, torque r/√2 CCW.
            let th = before.base.pose.theta;
            let (s, c) = th.sin_cos();
            let d = [
                c * jet.direction[0] - s * jet.direction[1],
                s * jet.direction[0] + c * jet.direction[1],
            ];
            assert!(
                (t.thrust_force[0] - d[0]).abs() < 1e-12
                    && (t.thrust_force[1] - d[1]).abs() < 1e-12
            );
            assert!(
                (t.thrust_torque - 0.25 / 2f64.sqrt()).abs() < 1e-9,
                "torque {}",
                t.thrust_torque
            );
            let nozzle = [
                before.base.pose.x + c * jet.position[0] - s * jet.position[1],
                before.base.pose.y + s * jet.position[0] + c * jet.position[1],
            ];
            let r = [
                nozzle[0] - before.momentum.com[0],
                nozzle[1] - before.momentum.com[1],
            ];
            dh_expected += (r[0] * d[1] - r[1] * d[0]) * dt;
            j = [j[0] + d[0] * dt, j[1] + d[1] * dt];
        }
        assert_eq!(t.thrusters_firing & !1, 0, "no other jet fires");
    }
    // Valve timing: opens 8 ms after the command, shuts 6 ms after it is cleared.
    let expected_steps = ((0.1 - jet.open_delay + jet.close_delay) / dt).round() as u32;
    assert_eq!(first_firing, Some((jet.open_delay / dt).round() as u32));
    assert_eq!(firing_steps, expected_steps);
    let m1 = p.momentum();
    let impulse = f64::from(firing_steps) * dt;
    // L̇ = ΣF: the whole system's momentum changes by the jet's impulse only.
    let dl = [m1.linear[0] - m0.linear[0], m1.linear[1] - m0.linear[1]];
    assert!(
        (dl[0] - j[0]).hypot(dl[1] - j[1]) < 1e-9 * impulse,
        "ΔL {dl:?} vs {j:?}"
    );
    let dh = m1.angular - m0.angular;
    println!(
        "ΔH {dh:.9e} expected {dh_expected:.9e}, rel err {:.2e}",
        (dh - dh_expected).abs() / dh_expected.abs()
    );
    assert!(
        (dh - dh_expected).abs() < 1e-5 * dh_expected.abs(),
        "ΔH {dh} vs {dh_expected}"
    );
    // Gas: the jet's flow over its open time, plus the bearings' flow over the run.
    let used = p.gas().used_by_thrusters;
    assert!((used - jet.mass_flow * impulse).abs() < 1e-15, "gas {used}");
    let floated = spec.gas.flotation_mass_flow * 300.0 * dt;
    assert!((gas0 - p.gas().mass - used - floated).abs() < 1e-12);
}

#[test]
fn short_pulse_honours_minimum_on_time() {
    let mut p = plant_with(&scenario(), &PlantConfig::default());
    let jet = p.spec().thrusters[3].clone();
    let dt = p.dt();
    let mut firing = 0;
    for k in 0..100 {
        p.step(&valve(if k == 0 { 1 << 3 } else { 0 }));
        if p.truth().thrusters_firing & (1 << 3) != 0 {
            firing += 1;
        }
    }
    assert_eq!(
        firing,
        ((jet.min_on_time + jet.close_delay) / dt).round() as i32
    );
}

#[test]
fn stuck_valves_ignore_the_command() {
    let mut p = plant_with(&scenario(), &PlantConfig::default());
    p.inject_fault(Fault::ValveStuckOpen { thruster: 5 });
    p.inject_fault(Fault::ValveStuckShut { thruster: 2 });
    for _ in 0..50 {
        p.step(&valve(1 << 2));
    }
    let t = p.truth();
    assert_eq!(t.thrusters_firing, 1 << 5);
    assert!(
        t.momentum.linear[0].hypot(t.momentum.linear[1]) > 0.04,
        "stuck-open jet pushed"
    );
}

#[test]
fn empty_tank_stops_thrust_and_flotation() {
    let mut sc = scenario();
    sc.initial.base_velocity.vx = 0.05;
    let mut p = plant_with(&sc, &PlantConfig::default());
    // A big leak empties the tank within a few steps.
    p.inject_fault(Fault::GasLeak { mass_flow: 1e3 });
    for _ in 0..5 {
        p.step(&valve(0xff));
    }
    assert_eq!(p.gas().mass, 0.0);
    assert!(!p.truth().floating);
    let v0 = p.base_state().velocity[0];
    for _ in 0..200 {
        p.step(&valve(0xff));
    }
    let t = p.truth();
    assert_eq!(t.thrusters_firing, 0);
    // Grounded friction (μ g ≈ 2 m/s²) stops a 5 cm/s drift well within 0.2 s.
    assert!(
        v0 > 0.04 && t.base.velocity[0].abs() < 1e-3,
        "v0 {v0} v {}",
        t.base.velocity[0]
    );
    assert_eq!(p.sensor_frame().tank_pressure_adc, 0);
}
