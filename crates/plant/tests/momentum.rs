//! Thrusters off, arms driven by random torques on an ideal table: momentum is conserved.

mod common;

use common::{TestRng, plant_with, scenario};
use fsw::hw::ActuatorFrame;
use plant::{Momentum, PlantConfig};

struct Drift {
    linear: f64,
    angular: f64,
    gap: f64,
}

/// Runs `seconds` with random joint torques (new values every 50 ms, up to `scale` of the peak)
/// and returns the largest relative momentum drift seen. With `centred`, a spring-damper term
/// towards the initial angles is added so that the arms stay off their mechanical stops (the
/// torques stay internal either way); without it the arms slam into the stops again and again.
fn run(config: &PlantConfig, seconds: f64, scale: f64, centred: bool) -> Drift {
    let mut sc = scenario();
    // A drifting, spinning base so that both momenta are far from zero.
    sc.initial.base_velocity.vx = 0.02;
    sc.initial.base_velocity.vy = -0.01;
    sc.initial.base_velocity.omega = 0.05;
    let mut p = plant_with(&sc, config);
    let m0 = p.momentum();
    let l0 = m0.linear[0].hypot(m0.linear[1]);
    let steps = (seconds / p.dt()).round() as usize;
    let hold = (0.05 / p.dt()).round() as usize;
    let mut rng = TestRng(0x1234_5678_9abc_def1);
    let max: Vec<f64> = (0..4)
        .map(|j| p.spec().joint(j).max_joint_torque())
        .collect();
    let mut tau = [0.0; 4];
    let mut d = Drift {
        linear: 0.0,
        angular: 0.0,
        gap: 0.0,
    };
    for k in 0..steps {
        if k % hold == 0 {
            for j in 0..4 {
                tau[j] = scale * max[j] * rng.signed();
            }
        }
        let mut applied = tau;
        if centred {
            let s = p.state();
            for (j, a) in applied.iter_mut().enumerate() {
                *a += -2.0 * (s.q[j] - sc.initial.joint_angles[j]) - 0.5 * s.qd[j];
            }
        }
        p.step_with_torques(applied, &ActuatorFrame::SAFE);
        let m: Momentum = p.momentum();
        let dl = (m.linear[0] - m0.linear[0]).hypot(m.linear[1] - m0.linear[1]) / l0;
        let dh = ((m.angular - m0.angular) / m0.angular).abs();
        d.linear = d.linear.max(dl);
        d.angular = d.angular.max(dh);
        d.gap = d.gap.max(p.max_joint_gap());
    }
    let b = p.base_state();
    assert!(
        b.pose.x.abs() < 1.0 && b.pose.y.abs() < 1.4,
        "base stayed clear of the walls"
    );
    d
}

#[test]
fn momentum_conserved_under_random_arm_torques_for_10_s() {
    let config = PlantConfig::default();
    let d = run(&config, 10.0, 0.5, true);
    println!(
        "default config ({} ns step, {} substeps): linear drift {:.3e}, angular drift {:.3e}, max joint gap {:.3e} m",
        config.step_ns, config.substeps, d.linear, d.angular, d.gap
    );
    assert!(d.linear <= 1e-9, "linear momentum drift {:e}", d.linear);
    assert!(d.angular <= 1e-3, "angular momentum drift {:e}", d.angular);
}

/// The tuning table behind [`PlantConfig::default`]; run with `--ignored --nocapture`.
#[test]
#[ignore]
fn momentum_drift_against_step_and_substeps() {
    for step_ns in [1_000_000u64, 500_000, 250_000] {
        for substeps in [1usize, 2, 4, 8, 16] {
            let cfg = PlantConfig {
                step_ns,
                substeps,
                stop_substeps: substeps,
                ..PlantConfig::default()
            };
            let t = std::time::Instant::now();
            let d = run(&cfg, 10.0, 0.5, true);
            let s = run(&cfg, 10.0, 0.8, false);
            println!(
                "step {:>7} ns substeps {:>2}: linear {:.2e} angular {:.2e} gap {:.2e} m | with stop impacts: linear {:.2e} angular {:.2e} gap {:.2e} m ({:.1} s wall)",
                step_ns,
                substeps,
                d.linear,
                d.angular,
                d.gap,
                s.linear,
                s.angular,
                s.gap,
                t.elapsed().as_secs_f64()
            );
        }
    }
}
