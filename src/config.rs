//! The robot file mapped into the flight software's model.

use dynamics::Vector2;
use dynamics::arl::{ArlParams, ArmParams, LinkParams};
use dynamics::model::Inertial;
use fsw::hw::JOINT_COUNT;
use fsw::params::ParamId;
use plant::{LinkSpec, RobotSpec, SpecError};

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

/// Reads robot TOML text (`source` names it in errors) as the plant does, then checks what the
/// flight software takes from it against the flight software's own bounds: the flight
/// software limits every joint to the weakest joint's peak torque (its `TorqueLimit`).
pub fn robot_for_flight(text: &str, source: &str) -> Result<RobotSpec, SpecError> {
    let spec = RobotSpec::from_toml_str(text, source)?;
    check_flight_bounds(&spec).map_err(|e| SpecError {
        file: source.to_string(),
        field: e.field,
        reason: e.reason,
    })?;
    Ok(spec)
}

/// The robot's figures the flight software is booted with, against the flight software's
/// parameter bounds.
pub fn check_flight_bounds(spec: &RobotSpec) -> Result<(), ConfigError> {
    if spec.arms.len() * 2 != JOINT_COUNT {
        return Ok(());
    }
    let limit = ParamId::TorqueLimit.spec();
    let (weakest, torque) = (0..JOINT_COUNT)
        .map(|j| (j, spec.joint(j).max_joint_torque()))
        .fold((0, f64::INFINITY), |a, b| if b.1 < a.1 { b } else { a });
    if limit.accepts(torque).is_ok() {
        return Ok(());
    }
    let name = if weakest % 2 == 0 {
        "shoulder"
    } else {
        "elbow"
    };
    Err(ConfigError {
        field: format!("arms[{}].{name}.motor_max_torque", weakest / 2),
        reason: format!(
            "the weakest joint's peak torque, motor_max_torque × drive_ratio = {torque} N·m, is \
             outside the flight software's TorqueLimit bounds, {} to {} N·m",
            limit.min, limit.max
        ),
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

    #[test]
    fn the_weakest_joint_must_fit_the_torque_limit() {
        let mut text = plant::ROBOT_TOML.to_string();
        for _ in 0..4 {
            text = text.replacen("motor_max_torque = 3.0 ", "motor_max_torque = 20.0 ", 1);
            text = text.replacen("motor_max_torque = 1.0 ", "motor_max_torque = 20.0 ", 1);
        }
        // The plant takes such motors; the flight software cannot be booted with them.
        assert!(RobotSpec::from_toml_str(&text, "strong.toml").is_ok());
        let e = robot_for_flight(&text, "strong.toml").unwrap_err();
        assert_eq!(e.file, "strong.toml");
        assert_eq!(e.field, "arms[0].shoulder.motor_max_torque", "{e}");
        assert!(e.reason.contains("TorqueLimit bounds, 0 to 10 N·m"), "{e}");
        assert!(robot_for_flight(plant::ROBOT_TOML, "robot.toml").is_ok());
    }

    /// The plant declares the valve timings' ranges as numbers; they are the flight software's
    /// parameter bounds, since the flight software models every valve with them.
    #[test]
    fn valve_ranges_are_the_flight_softwares_parameter_bounds() {
        use plant::ranges::{End, ROBOT, find};
        for (path, id) in [
            ("thrusters[0].open_delay", ParamId::ValveOpenDelay),
            ("thrusters[7].close_delay", ParamId::ValveCloseDelay),
            ("thrusters[2].min_on_time", ParamId::ValveMinOn),
        ] {
            let r = find(ROBOT, path).unwrap();
            assert_eq!(r.low, End::Closed(id.spec().min), "{path}");
            assert_eq!(r.high, End::Closed(id.spec().max), "{path}");
        }
    }
}
