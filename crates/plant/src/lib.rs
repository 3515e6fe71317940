//! The air-cushion table and the robot's hardware, simulated on rapier2d.
//!
//! The plant reads an [`fsw::hw::ActuatorFrame`] and produces an [`fsw::hw::SensorFrame`], as the
//! laboratory's I/O boards did. It never calls `dynamics` for its physics, so that it is an
//! independent check of the model.
//!
//! - [`RobotSpec`] is `assets/robot.toml`, parsed and validated ([`RobotSpec::from_file`]).
//! - [`Scenario`] (table, initial state, [`ObjectSpec`]s, [`ScheduledFault`]s) and
//!   [`PlantConfig`] (step, substeps, noise seed) say what a run starts from.
//! - [`Plant::new`] builds the world; [`Plant::step`] advances it one step under an actuator
//!   frame; [`Plant::truth`] gives ground truth; [`Plant::set_state`] and
//!   [`Plant::accelerations`] serve model checks.
//!
//! Mechanics: every body is a rapier dynamic body; arm joints and gripper pins are impulse
//! joints (contacts between linked bodies off, sleeping off). Joint torques are applied as equal
//! and opposite torques on the joint's two bodies, jets as forces at their nozzles; all user
//! forces are reset every step.

mod gripper;
mod noise;
mod plant;
mod power;
pub mod scenario;
pub mod spec;
mod thrusters;
pub mod units;

pub use gripper::{Gripper, GripperState};
pub use noise::Noise;
pub use plant::{BodyState, DOF, GeneralizedState, Momentum, Plant, PlantError, Truth};
pub use power::{Battery, GasTank};
pub use scenario::{
    CupSpec, Fault, InitialState, ObjectSpec, PlantConfig, PoseSpec, Scenario, ScheduledFault,
    TableSpec, TwistSpec,
};
pub use spec::{
    ArmSpec, BaseSpec, BatterySpec, GasSpec, GripperSpec, JointSpec, LinkSpec, RateSensorSpec,
    RobotSpec, RvdtSpec, SensorSpec, SpecError, ThrusterSpec, VisionSpec,
};
pub use thrusters::{Thruster, ThrusterBank, ValveFault, ValvePhase};

/// Standard gravity (m/s²).
pub const G: f64 = 9.80665;

/// The robot file shipped with the project, for tests and defaults.
pub const ROBOT_TOML: &str = include_str!("../../../assets/robot.toml");
