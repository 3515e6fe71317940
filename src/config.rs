//! The robot file mapped into the flight software's model.

use dynamics::Vector2;
use dynamics::arl::{ArlParams, ArmParams, LinkParams};
use dynamics::model::Inertial;
use plant::{LinkSpec, RobotSpec};

/// Why a robot file cannot serve as the flight software's model.
#[derive(Clone, Debug, PartialEq)]
pub struct ConfigError {
    /// The field at fault, dotted as in the file.
    pub field: String,
    /// Why.
    pub reason: String,
}

impl core::fmt::Display for ConfigError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(f, "{}: {}", self.field, self.reason)
    }
}

impl std::error::Error for ConfigError {}

fn link(l: &LinkSpec) -> LinkParams {
    LinkParams {
        length: l.length,
        mass: l.mass,
        com: l.com,
        inertia: l.inertia,
    }
}

/// The flight software's rigid-body parameters from the robot file: base mass properties, the
/// two arms and the eight thruster mounts.
pub fn arl_params(spec: &RobotSpec) -> Result<ArlParams, ConfigError> {
    if spec.arms.len() != 2 {
        return Err(ConfigError {
            field: "arms".into(),
            reason: format!("the model has two arms, the file gives {}", spec.arms.len()),
        });
    }
    if spec.thrusters.len() != 8 {
        return Err(ConfigError {
            field: "thrusters".into(),
            reason: format!(
                "the model has eight thrusters, the file gives {}",
                spec.thrusters.len()
            ),
        });
    }
    let arm = |i: usize| {
        let a = &spec.arms[i];
        ArmParams {
            mount: Vector2::new(a.mount[0], a.mount[1]),
            mount_angle: a.mount_angle,
            links: [link(&a.upper), link(&a.fore)],
        }
    };
    Ok(ArlParams {
        base: Inertial {
            mass: spec.base.mass,
            com: Vector2::new(spec.base.com[0], spec.base.com[1]),
            inertia: spec.base.inertia,
        },
        arms: [arm(0), arm(1)],
        thruster_mounts: core::array::from_fn(|k| {
            let p = spec.thrusters[k].position;
            Vector2::new(p[0], p[1])
        }),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shipped_robot_maps_to_the_model() {
        let spec = RobotSpec::from_toml_str(plant::ROBOT_TOML, "robot.toml").unwrap();
        let p = arl_params(&spec).unwrap();
        let robot = dynamics::ArlRobot::new(&p, dynamics::BaseJoint::Free).unwrap();
        assert_eq!(robot.model.dofs(), 7);
        assert!((robot.model.total_mass() - spec.total_mass()).abs() < 1e-12);
        let mut short = spec.clone();
        short.thrusters.pop();
        assert_eq!(arl_params(&short).unwrap_err().field, "thrusters");
    }
}
