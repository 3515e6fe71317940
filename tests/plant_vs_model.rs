//! The rapier plant against the flight software's model: at random states, the torques the
//! O(n) recursion computes for chosen accelerations u̇ make the plant accelerate by u̇.
//!
//! Each state is flown into: the robot is placed there, flown [`FLOWN_STEPS`] steps with the
//! torques held, and the comparison is made from where it then is. A step straight after the
//! placement is off by a first-order term in the substep length h, and only that step: rapier's
//! velocity-level joint rows leave out the centripetal term J̇u, and its position correction
//! makes it up one substep late. A robot in flight carries that one-substep lag in its
//! velocities (a_c·h, ~1e-6 m/s here) and accelerates as the model says; the step after a
//! placement builds the lag, and its mean acceleration is off by a_c/n for n substeps
//! (measured: 2.7 % at 6 substeps, 1.3 % at 12, 0.78 % at 20 against the model's step mean;
//! after one flown step 0.13 %, 0.003 %, 0.0006 %). The test checks that halving h halves it.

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

/// Steps flown from each placement before the comparison.
const FLOWN_STEPS: usize = 3;

/// What [`compare`] measured, relative to |u̇|∞ of each state.
struct Figures {
    /// Worst |a_plant − u̇|∞ over the states, in flight.
    worst: f64,
    /// Mean of the same.
    mean: f64,
    /// Worst against the model's own mean acceleration over the step (RK4, torque held).
    worst_step_mean: f64,
    /// Worst against the model's step mean on the step straight after a placement.
    first_step: f64,
}

fn compare(config: &PlantConfig) -> Figures {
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
    let mut f = Figures {
        worst: 0.0,
        mean: 0.0,
        worst_step_mean: 0.0,
        first_step: 0.0,
    };
    let cases = 40;
    // The torques for chosen tip accelerations, no thrust: u̇ from the augmented Jacobian
    // (paper §3), τ from the recursion.
    let command = |s: &GeneralizedState, targets: &V| {
        let (q, u) = q_u(s);
        let k = Kinematics::new(m, &q, &u);
        let js = AugmentedJacobian::assemble(m, &k, robot.objectives().as_slice()).unwrap();
        let udot = js.solve(targets).unwrap();
        let tau_full = inverse_dynamics(m, &k, &udot, &[]).tau;
        (udot, [tau_full[3], tau_full[4], tau_full[5], tau_full[6]])
    };
    // The model's own mean acceleration over one step from `s` with `tau` held (RK4).
    let step_mean = |s: &GeneralizedState, tau: [f64; 4]| {
        let (q, u) = q_u(s);
        let mut tq = V::zeros();
        for j in 0..4 {
            tq[3 + j] = tau[j];
        }
        let fd = |q: &V, u: &V| forward_dynamics(m, &Kinematics::new(m, q, u), &tq, &[]).unwrap();
        let k1 = fd(&q, &u);
        let k2 = fd(&(q + u * (dt / 2.0)), &(u + k1 * (dt / 2.0)));
        let k3 = fd(
            &(q + (u + k1 * (dt / 2.0)) * (dt / 2.0)),
            &(u + k2 * (dt / 2.0)),
        );
        let k4 = fd(&(q + (u + k2 * (dt / 2.0)) * dt), &(u + k3 * dt));
        (k1 + k2 * 2.0 + k3 * 2.0 + k4) / 6.0
    };
    let off = |a: &[f64], b: &V, scale: f64| {
        (0..7).map(|i| (a[i] - b[i]).abs()).fold(0.0, f64::max) / scale
    };
    for _ in 0..cases {
        // Joint angles inside the stops, elbows bent away from the singular pose.
        let elbow = |r: &mut Rng| 0.5 + 0.6 * r.signed().abs();
        let placed = GeneralizedState {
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
        let mut targets = V::zeros();
        for t in targets.iter_mut().take(4) {
            *t = 0.3 * rng.signed();
        }
        let (udot, tau) = command(&placed, &targets);
        plant.set_state(&placed).unwrap();
        plant.step_with_torques(tau, &ActuatorFrame::SAFE);
        let scale = (0..7).map(|i| udot[i].abs()).fold(0.0, f64::max);
        f.first_step =
            f.first_step
                .max(off(&plant.accelerations(), &step_mean(&placed, tau), scale));
        for _ in 1..FLOWN_STEPS {
            plant.step_with_torques(tau, &ActuatorFrame::SAFE);
        }
        // In flight: the same command worked out where the robot now is.
        let s = plant.state();
        let (udot, tau) = command(&s, &targets);
        plant.step_with_torques(tau, &ActuatorFrame::SAFE);
        let a = plant.accelerations();
        let scale = (0..7).map(|i| udot[i].abs()).fold(0.0, f64::max);
        let e = off(&a, &udot, scale);
        f.worst = f.worst.max(e);
        f.worst_step_mean = f.worst_step_mean.max(off(&a, &step_mean(&s, tau), scale));
        f.mean += e / cases as f64;
    }
    f
}

#[test]
fn plant_accelerates_as_the_model_commands() {
    for (name, config) in [
        ("default", PlantConfig::default()),
        ("reference", PlantConfig::reference()),
    ] {
        let f = compare(&config);
        println!(
            "plant ({name} integration, {} substeps) vs model, in flight: worst \
             |a_plant − u̇|∞/|u̇|∞ = {:.4} %, mean {:.4} %; against the model's own step-mean \
             acceleration {:.4} %; the step after a placement {:.3} %",
            config.substeps,
            f.worst * 100.0,
            f.mean * 100.0,
            f.worst_step_mean * 100.0,
            f.first_step * 100.0
        );
        assert!(
            f.worst <= 0.01,
            "{name}: plant departs from the model by {:.3} %",
            f.worst * 100.0
        );
    }
}

#[test]
fn the_step_after_a_placement_errs_at_first_order_in_the_substep() {
    let at = |substeps: usize| {
        compare(&PlantConfig {
            substeps,
            stop_substeps: substeps,
            ..PlantConfig::default()
        })
    };
    let (coarse, fine) = (at(6), at(12));
    let ratio = coarse.first_step / fine.first_step;
    println!(
        "the step after a placement: {:.3} % at 6 substeps, {:.3} % at 12 (ratio {ratio:.2}); \
         in flight {:.4} % and {:.4} % against the step mean",
        coarse.first_step * 100.0,
        fine.first_step * 100.0,
        coarse.worst_step_mean * 100.0,
        fine.worst_step_mean * 100.0
    );
    assert!(
        (1.8..=2.2).contains(&ratio),
        "halving the substep changed the placement step's error by {ratio:.2}, not 2"
    );
    // In flight the lag is carried, not rebuilt: far below the placement step's error.
    assert!(coarse.worst_step_mean < 0.2 * coarse.first_step);
}
