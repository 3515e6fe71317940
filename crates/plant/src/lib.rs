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
//! ```
//! use fsw::hw::ActuatorFrame;
//! use plant::{Plant, PlantConfig, RobotSpec, Scenario};
//!
//! let spec = RobotSpec::from_toml_str(plant::ROBOT_TOML, "robot.toml")?;
//! let calibration = spec.calibration(); // shared with the flight software
//! let mut plant = Plant::new(&spec, &Scenario::default(), &PlantConfig::default())?;
//! let cmd = ActuatorFrame { valves: 0b1, ..ActuatorFrame::SAFE };
//! for _ in 0..100 {
//!     let frame = plant.step(&cmd);
//!     assert_eq!(frame.stamp, plant.time());
//! }
//! let truth = plant.truth();
//! assert!(truth.thrusters_firing & 1 != 0); // open after its 8 ms delay
//! assert!(calibration.angle(plant.sensor_frame().joint_angle_adc[0]).abs() < 1e-2);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
//!
//! Mechanics: every body is a rapier dynamic body; arm joints and gripper pins are impulse
//! joints (contacts between linked bodies off, sleeping off). Joint torques are applied as equal
//! and opposite torques on the joint's two bodies, jets as forces at their nozzles; all user
//! forces are reset every step.
//!
//! Choices, by measurement (10 s of random arm torques, thrusters off, ideal table; see
//! `tests/momentum.rs` and `tests/joint_choice.rs`):
//!
//! - Impulse joints keep linear momentum to ~1e-13 relative; rapier's multibodies drifted by
//!   7e-5..4e-3 (linear) and 5e-4..7e-2 (angular, default joint damping) of the motion's
//!   momentum scale, and discarded body velocities set before their first step.
//! - Angular momentum about the system centre of mass drifts at first order in the substep
//!   (joint-anchor gaps acting as couples): at 1 kHz, 16 substeps give ~2e-5 relative with
//!   the arms kept off their stops and ~1.3e-3 when they slam into them again and again, 32
//!   substeps 9.9e-6 off the stops, the default (6 substeps, no stabilisation iteration)
//!   3.5e-6; the joint gap stays below 4e-7 m (stops: ~1e-5 m at impact). In flight, accelerations are the flight software's model's to 0.002 % at 6
//!   substeps (tests/plant_vs_model.rs): rapier's velocity-level joint rows make up the
//!   centripetal term one substep late, a lag the velocities carry, so only the step after a
//!   placement errs at first order in the substep (2.7 % at 6 substeps, 1.3 % at 12).
//!   Rapier's stabilisation iteration would remove that correction from the velocities, and
//!   joint stop rows change nothing away from the stops. Hence the default [`PlantConfig`]:
//!   1 ms step, 6 substeps, 20 on a step within reach of a joint stop (an impact, where the
//!   substep does matter), no stabilisation iteration, stop rows only near the stops;
//!   [`PlantConfig::reference`] is the earlier 32 substeps with the iteration and every row.
//! - Gripper pins are made where the plunger lands (within the capture radius of the cup
//!   centre): a pin whose anchors start apart changes angular momentum through rapier's joint
//!   correction. Capture then changes H by ~5e-10 kg·m²/s; the offset is in [`Truth`].

//!
//! Simplifications (each a modelling assumption, not a property of the testbed):
//! thrust is constant while the tank has gas (regulated supply); grippers draw no gas; the
//! motors are ideal torque sources up to their peak (no back-EMF, no angle dependence); the
//! elbow cable is rigid (a pure ratio); grounded friction acts on the base only; the links ride
//! above objects and bumpers and touch nothing, while base, objects and walls collide; vision
//! reports the first [`fsw::hw::MAX_VISION_OBJECTS`] objects; a flat battery cuts motors,
//! valves and gripper solenoids.

mod gripper;
mod noise;
mod plant;
mod power;
pub mod ranges;
pub mod scenario;
pub mod spec;
mod thrusters;
pub mod units;

pub use gripper::{Gripper, GripperState};
pub use noise::Noise;
pub use plant::{
    BodyState, DOF, GeneralizedState, JetLoad, Momentum, Part, Plant, PlantError, Truth,
};
pub use power::{Battery, GasTank};
pub use scenario::{
    CupSpec, Fault, InitialState, LIMIT_ROW_MARGIN, LimitRows, ObjectSpec, PlantConfig, PoseSpec,
    Scenario, ScheduledFault, TableSpec, TwistSpec,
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
