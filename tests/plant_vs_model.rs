//! The rapier plant against the flight software's model: at random states, the torques the
//! O(n) recursion computes for chosen accelerations u̇ make the plant accelerate by u̇.
//!
//! The figure is the plant's own limit: rapier's joint solve errs at first order in the substep
//! length (worst 1.56 % at 16 substeps, 0.80 % at 32, 0.42 % at 64 with rapier's
//! stabilisation iteration, [`PlantConfig::reference`]; 0.82 % at the default 20 without it), and
//! comparing with the model's own mean acceleration over the plant's step changes it little, so
//! sampling is not the cause.

use dynamics::jacobian::AugmentedJacobian;
use dynamics::mass_matrix::forward_dynamics;
use dynamics::{ArlRobot, BaseJoint, Kinematics, SVector, inverse_dynamics};
use freeflyer::config::arl_params;
use fsw::hw::{ActuatorFrame, Pose2};
use plant::{GeneralizedState, Plant, PlantConfig, RobotSpec, Scenario, TableSpec};

type V = SVector<f64, 8>;

/// xorshift64*: fixed inputs without a dependency.
struct Rng(u64);

impl Rng {
    fn signed(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        let x = self.0.wrapping_mul(0x2545_f491_4f6c_dd1d);
        2.0 * ((x >> 11) as f64 / (1u64 << 53) as f64) - 1.0
    }
}

fn q_u(s: &GeneralizedState) -> (V, V) {
    let mut q = V::zeros();
    let mut u = V::zeros();
    q[0] = s.base.x;
    q[1] = s.base.y;
    q[2] = s.base.theta;
    for i in 0..3 {
        u[i] = s.base_velocity[i];
    }
    for j in 0..4 {
        q[3 + j] = s.q[j];
        u[3 + j] = s.qd[j];
    }
    (q, u)
}

/// Worst and mean relative error over the states, and the worst against the model's step mean.
fn compare(config: &PlantConfig) -> (f64, f64, f64) {
    let spec = RobotSpec::from_toml_str(plant::ROBOT_TOML, "robot.toml").unwrap();
    let robot = ArlRobot::new(&arl_params(&spec).unwrap(), BaseJoint::Free).unwrap();
    let m = &robot.model;
    let scenario = Scenario {
        table: TableSpec::ideal(),
        ..Scenario::default()
    };
    let mut plant = Plant::new(&spec, &scenario, config).unwrap();
    let dt = plant.dt();
    let mut rng = Rng(0x9E37_79B9);
    let (mut worst, mut worst_mean, mut sum) = (0.0f64, 0.0f64, 0.0);
    let cases = 40;
    for _ in 0..cases {
        // Joint angles inside the stops, elbows bent away from the singular pose.
        let elbow = |r: &mut Rng| 0.5 + 0.6 * r.signed().abs();
        let s = GeneralizedState {
            base: Pose2 {
                x: 0.2 * rng.signed(),
                y: 0.2 * rng.signed(),
                theta: 3.0 * rng.signed(),
            },
            base_velocity: [0.02 * rng.signed(), 0.02 * rng.signed(), 0.1 * rng.signed()],
            q: [
                0.4 * rng.signed(),
                -elbow(&mut rng),
                0.4 * rng.signed(),
                elbow(&mut rng),
            ],
            qd: core::array::from_fn(|_| 0.2 * rng.signed()),
        };
        let (q, u) = q_u(&s);
        let k = Kinematics::new(m, &q, &u);
        // Chosen tip accelerations, no thrust: u̇ from the augmented Jacobian (paper §3).
        let mut targets = V::zeros();
        for t in targets.iter_mut().take(4) {
            *t = 0.3 * rng.signed();
        }
        let js = AugmentedJacobian::assemble(m, &k, robot.objectives().as_slice()).unwrap();
        let udot = js.solve(&targets).unwrap();
        let tau_full = inverse_dynamics(m, &k, &udot, &[]).tau;
        let tau = [tau_full[3], tau_full[4], tau_full[5], tau_full[6]];
        plant.set_state(&s).unwrap();
        plant.step_with_torques(tau, &ActuatorFrame::SAFE);
        let a = plant.accelerations();
        // The plant reports the mean acceleration over its step; the model's own mean over the
        // same step (RK4 with the torque held) separates physics from sampling.
        let mut tq = V::zeros();
        for j in 0..4 {
            tq[3 + j] = tau[j];
        }
        let f = |q: &V, u: &V| forward_dynamics(m, &Kinematics::new(m, q, u), &tq, &[]).unwrap();
        let k1 = f(&q, &u);
        let k2 = f(&(q + u * (dt / 2.0)), &(u + k1 * (dt / 2.0)));
        let k3 = f(
            &(q + (u + k1 * (dt / 2.0)) * (dt / 2.0)),
            &(u + k2 * (dt / 2.0)),
        );
        let k4 = f(&(q + (u + k2 * (dt / 2.0)) * dt), &(u + k3 * dt));
        let mean = (k1 + k2 * 2.0 + k3 * 2.0 + k4) / 6.0;
        let scale = (0..7).map(|i| udot[i].abs()).fold(0.0, f64::max);
        let e = (0..7).map(|i| (a[i] - udot[i]).abs()).fold(0.0, f64::max) / scale;
        let e_mean = (0..7).map(|i| (a[i] - mean[i]).abs()).fold(0.0, f64::max) / scale;
        worst = worst.max(e);
        worst_mean = worst_mean.max(e_mean);
        sum += e;
    }
    (worst, sum / cases as f64, worst_mean)
}

#[test]
fn plant_accelerates_as_the_model_commands() {
    for (name, config) in [
        ("default", PlantConfig::default()),
        ("reference", PlantConfig::reference()),
    ] {
        let (worst, mean, worst_mean) = compare(&config);
        println!(
            "plant ({name} integration, {} substeps) vs model: worst |a_plant − u̇|∞/|u̇|∞ = \
             {:.3} %, mean {:.3} %; against the model's own step-mean acceleration {:.3} %",
            config.substeps,
            worst * 100.0,
            mean * 100.0,
            worst_mean * 100.0
        );
        assert!(
            worst <= 0.01,
            "{name}: plant departs from the model by {:.3} %",
            worst * 100.0
        );
    }
}
