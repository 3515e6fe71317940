//! Free-floating computed torque with thrusters off (paper §3–4), integrated with the crate's own
//! forward dynamics: the recursion's base residual, the commanded tip accelerations, and the
//! conservation of L and H.

mod common;

use common::*;
use dynamics::jacobian::AugmentedJacobian;
use dynamics::mass_matrix::forward_dynamics;
use dynamics::{Kinematics, Vector2, inverse_dynamics};

const H: f64 = 1e-3;

fn accel(robot: &dynamics::ArlRobot, q: &Arl, u: &Arl, tau: &Arl) -> Arl {
    let k = Kinematics::new(&robot.model, q, u);
    forward_dynamics(&robot.model, &k, tau, &[]).unwrap()
}

#[test]
fn computed_torque_conserves_momentum_and_reproduces_tip_accelerations() {
    let robot = arl();
    let m = &robot.model;
    let n = m.dofs();
    let mut q = Arl::from_column_slice(&[1.2, 1.8, 0.2, 0.3, 1.1, -0.4, -1.2, 0.0]);
    // Small initial momenta (nonzero, so that their drift is measurable): the base keeps its
    // attitude well enough over 10 s for both tips to stay inside their reach.
    let mut u = Arl::from_column_slice(&[0.004, -0.003, 0.002, 0.005, -0.004, 0.003, 0.006, 0.0]);
    let objectives = robot.objectives();
    let k0 = Kinematics::new(m, &q, &u);
    let l0 = k0.linear_momentum();
    let h0 = k0.central_angular_momentum(m);
    let v_cm = k0.system_com_velocity;
    let centre: [Vector2<f64>; 2] =
        core::array::from_fn(|a| k0.point_position(m, robot.tips[a]).unwrap());
    // Tips follow 5 cm circles (0.2 Hz, opposite senses) carried along with the centre of mass.
    let (radius, w) = (0.05, 2.0 * core::f64::consts::PI * 0.2);
    let desired = |a: usize, t: f64| {
        let s = if a == 0 { 1.0 } else { -1.0 };
        let (sn, cs) = (w * t).sin_cos();
        let c = centre[a] + v_cm * t - Vector2::new(radius, 0.0);
        let p = c + Vector2::new(radius * cs, s * radius * sn);
        let v = v_cm + Vector2::new(-radius * w * sn, s * radius * w * cs);
        let acc = Vector2::new(-radius * w * w * cs, -s * radius * w * w * sn);
        (p, v, acc)
    };
    let (kp, kd) = (400.0, 40.0);
    let (mut worst_residual, mut worst_fd, mut worst_track) = (0.0f64, 0.0f64, 0.0f64);
    for step in 0..10_000 {
        let t = step as f64 * H;
        let k = Kinematics::new(m, &q, &u);
        let mut targets = Arl::zeros();
        for a in 0..2 {
            let (p, v, acc) = desired(a, t);
            let e = p - k.point_position(m, robot.tips[a]).unwrap();
            let ev = v - k.point_velocity(m, robot.tips[a]).unwrap();
            if t >= 1.0 {
                // After the start-up transient (the initial speeds are not the circle's).
                worst_track = worst_track.max(e.norm());
            }
            let cmd = acc + e * kp + ev * kd;
            targets[2 * a] = cmd.x;
            targets[2 * a + 1] = cmd.y;
        }
        // Rows 4..7: L̇ = 0, Ḣ = 0 (thrusters off).
        let js = AugmentedJacobian::assemble(m, &k, objectives.as_slice()).unwrap();
        let udot = js.solve(&targets).unwrap();
        let id = inverse_dynamics(m, &k, &udot, &[]);
        let (f, moment) = id.base_residual();
        let scale = id.tau.norm().max(1.0);
        worst_residual = worst_residual.max(f.norm().max(moment.abs()) / scale);
        // Apply the joint torques only: the base has no actuator.
        let mut tau = id.tau;
        tau[0] = 0.0;
        tau[1] = 0.0;
        tau[2] = 0.0;
        let udot_fd = forward_dynamics(m, &k, &tau, &[]).unwrap();
        let achieved = js.evaluate(&udot_fd);
        worst_fd = worst_fd.max(rel_diff(&achieved, &targets, 4, 1e-3));
        // RK4 with the torque held over the step, as a digital controller does.
        let k1u = udot_fd;
        let k1q = u;
        let k2q = u + k1u * (H / 2.0);
        let k2u = accel(&robot, &(q + k1q * (H / 2.0)), &k2q, &tau);
        let k3q = u + k2u * (H / 2.0);
        let k3u = accel(&robot, &(q + k2q * (H / 2.0)), &k3q, &tau);
        let k4q = u + k3u * H;
        let k4u = accel(&robot, &(q + k3q * H), &k4q, &tau);
        q += (k1q + k2q * 2.0 + k3q * 2.0 + k4q) * (H / 6.0);
        u += (k1u + k2u * 2.0 + k3u * 2.0 + k4u) * (H / 6.0);
    }
    let k = Kinematics::new(m, &q, &u);
    let dl = (k.linear_momentum() - l0).norm() / l0.norm();
    let dh = (k.central_angular_momentum(m) - h0).abs() / h0.abs();
    println!(
        "10 s free-floating, RK4 at 1 kHz, L0 = {:.3e} N s, H0 = {h0:.3e} N m s: base residual {worst_residual:.1e}, tip accel from forward \
         dynamics {worst_fd:.1e} rel, |ΔL|/|L| {dl:.1e}, |ΔH|/|H| {dh:.1e}, tip error after 1 s ≤ {:.4} mm, \
         n = {n}",
        l0.norm(),
        worst_track * 1e3
    );
    assert!(worst_residual <= 1e-9, "base residual {worst_residual:e}");
    assert!(
        worst_fd <= 1e-9,
        "tip accelerations reproduced to {worst_fd:e}"
    );
    assert!(dl <= 1e-9, "linear momentum drift {dl:e}");
    assert!(dh <= 1e-9, "angular momentum drift {dh:e}");
    // Held torques over a 1 ms step lag the commanded motion slightly; the loop still tracks.
    assert!(worst_track < 1e-4, "tip tracking error {worst_track:e} m");
}
