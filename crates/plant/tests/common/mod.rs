#![allow(dead_code)]

use plant::{Plant, PlantConfig, RobotSpec, Scenario, TableSpec};

pub fn spec() -> RobotSpec {
    RobotSpec::from_toml_str(plant::ROBOT_TOML, "robot.toml").expect("shipped robot file parses")
}

/// An ideal table (no drag, no tilt), robot at the centre, both arms reaching forward with
/// their tips about 0.2 m apart, 0.84 m ahead of the base centre.
pub fn scenario() -> Scenario {
    let mut s = Scenario {
        table: TableSpec::ideal(),
        ..Scenario::default()
    };
    s.initial.joint_angles = [-0.6, -0.6, 0.6, 0.6];
    s
}

pub fn plant_with(scenario: &Scenario, config: &PlantConfig) -> Plant {
    Plant::new(&spec(), scenario, config).expect("plant builds")
}

/// A small deterministic generator for test inputs (xorshift64*).
pub struct TestRng(pub u64);

impl TestRng {
    pub fn next_f64(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        let x = self.0.wrapping_mul(0x2545_f491_4f6c_dd1d);
        (x >> 11) as f64 / (1u64 << 53) as f64
    }

    /// Uniform in [-1, 1).
    pub fn signed(&mut self) -> f64 {
        2.0 * self.next_f64() - 1.0
    }
}

/// Every body's pose and velocity, as bits: what "the same trajectory" compares.
pub fn body_bits(p: &Plant) -> Vec<u64> {
    p.bodies()
        .iter()
        .flat_map(|b| {
            [
                b.pose.x,
                b.pose.y,
                b.pose.theta,
                b.velocity[0],
                b.velocity[1],
                b.omega,
            ]
        })
        .map(f64::to_bits)
        .collect()
}
