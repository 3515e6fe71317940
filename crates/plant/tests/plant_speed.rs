//! The default integration against [`PlantConfig::reference`] (the plant before issue 13,
//! "Speed"): what each of its changes does to the trajectory.

mod common;

use common::{TestRng, body_bits, plant_with, scenario};
use fsw::hw::ActuatorFrame;
use plant::{LimitRows, Plant, PlantConfig};

/// Random joint torques at 0.8 of the peak, held 50 ms, nothing pulling the arms back: they
/// slam into their stops again and again. Calls `each` after every step.
fn slam(config: &PlantConfig, steps: usize, mut each: impl FnMut(&Plant)) {
    let mut sc = scenario();
    sc.initial.base_velocity.vx = 0.02;
    sc.initial.base_velocity.omega = 0.05;
    let mut p = plant_with(&sc, config);
    let max: Vec<f64> = (0..4)
        .map(|j| p.spec().joint(j).max_joint_torque())
        .collect();
    let mut rng = TestRng(0x1234_5678_9abc_def1);
    let mut tau = [0.0; 4];
    for k in 0..steps {
        if k % 50 == 0 {
            tau = core::array::from_fn(|j| 0.8 * max[j] * rng.signed());
        }
        p.step_with_torques(tau, &ActuatorFrame::SAFE);
        each(&p);
    }
}

#[test]
fn stop_rows_near_the_stops_only_leave_the_trajectory_unchanged() {
    let always = PlantConfig::reference();
    let near = PlantConfig {
        limit_rows: LimitRows::NearStops,
        ..always
    };
    let steps = 4000;
    let mut reference = Vec::with_capacity(steps);
    slam(&always, steps, |p| reference.push(body_bits(p)));
    let spec = common::spec();
    let (mut at_stop, mut rows_out, mut rows_in) = (0usize, 0usize, 0usize);
    let mut k = 0;
    slam(&near, steps, |p| {
        assert_eq!(
            body_bits(p),
            reference[k],
            "step {k}: the trajectories part"
        );
        let s = p.state();
        for (j, on) in p.stop_rows().into_iter().enumerate() {
            let js = spec.joint(j);
            if s.q[j] <= js.lower_limit + 1e-4 || s.q[j] >= js.upper_limit - 1e-4 {
                at_stop += 1;
                assert!(on, "step {k}: joint {j} at its stop without its row");
            }
            if on {
                rows_in += 1;
            } else {
                rows_out += 1;
            }
        }
        k += 1;
    });
    println!(
        "{steps} steps: {at_stop} joint-steps at a stop, stop rows in {rows_in}, out {rows_out}"
    );
    // The comparison means something only if the stops were hit and the rows left out often.
    assert!(at_stop > 50, "only {at_stop} joint-steps at a stop");
    assert!(
        rows_out > steps,
        "rows left out on only {rows_out} joint-steps"
    );
}

#[test]
fn default_integration_holds_the_joints_as_the_reference_does() {
    // Against the stops: the joint anchors' largest separation and the angular momentum drift.
    let run = |config: &PlantConfig| {
        let (mut gap, mut h0, mut dh) = (0.0f64, None, 0.0f64);
        slam(config, 4000, |p| {
            gap = gap.max(p.max_joint_gap());
            let h = p.momentum().angular;
            let h0 = *h0.get_or_insert(h);
            dh = dh.max(((h - h0) / h0).abs());
        });
        (gap, dh)
    };
    let (gap_ref, dh_ref) = run(&PlantConfig::reference());
    let (gap, dh) = run(&PlantConfig::default());
    println!(
        "slamming the stops for 4 s: joint gap {gap:.2e} m (reference {gap_ref:.2e} m), \
         angular momentum drift {dh:.2e} (reference {dh_ref:.2e})"
    );
    // Measured: gap 7.0e-6 m against 9.3e-6 m, drift 1.3e-3 against 7.1e-4 (with 6 substeps
    // on every step, 2.3e-4 m and 5.8e-3: hence the fine substeps near the stops). Without the
    // stabilisation iteration the stops' position correction stays in the velocities (off the
    // stops that is what makes angular momentum drift less: tests/momentum.rs); at an impact
    // it acts as a couple for longer.
    assert!(gap <= 2.0 * gap_ref, "joint gap {gap:e} m");
    assert!(dh <= 3.0 * dh_ref, "angular momentum drift {dh:e}");
}

#[test]
fn only_steps_within_reach_of_a_stop_take_the_fine_substeps() {
    let config = PlantConfig::default();
    assert!(config.stop_substeps > config.substeps);
    let (mut fine, mut coarse) = (0usize, 0usize);
    slam(&config, 4000, |p| {
        let near = p.stop_rows().contains(&true);
        let expected = if near {
            config.stop_substeps
        } else {
            config.substeps
        };
        assert_eq!(p.last_substeps(), expected, "stop rows {:?}", p.stop_rows());
        if near {
            fine += 1;
        } else {
            coarse += 1;
        }
    });
    println!("4000 steps slamming the stops: {fine} at the fine substeps, {coarse} at the coarse");
    assert!(fine > 100 && coarse > 1000, "fine {fine}, coarse {coarse}");
}
