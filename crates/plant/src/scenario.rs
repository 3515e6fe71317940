//! What a run starts from: the table, the robot's initial state, free objects with their cups,
//! and faults to inject. Plain serde structs; the scenario files that fill them belong to the
//! binary. Quantities follow [`crate::units`] (bare number = SI).
//!
//! World frame: origin at the table's centre, x along the 2.743 m side, y along the 3.658 m side.

use serde::Deserialize;

use crate::units;

fn default_table_width() -> f64 {
    2.743
}
fn default_table_length() -> f64 {
    3.658
}
fn default_drag_ratio() -> f64 {
    1e-4
}
fn default_tilt() -> [f64; 2] {
    // 5e-6 g along +x: below the paper's < 1e-5 g.
    [5e-6 * crate::G, 0.0]
}
fn default_wall_restitution() -> f64 {
    0.3
}

/// The granite table with its edge walls.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TableSpec {
    /// Extent along x (m); paper: 9 ft.
    #[serde(default = "default_table_width", deserialize_with = "units::m")]
    pub width: f64,
    /// Extent along y (m); paper: 12 ft.
    #[serde(default = "default_table_length", deserialize_with = "units::m")]
    pub length: f64,
    /// Air-film drag as a fraction of each body's weight, opposing its motion (1); paper ≈ 1e-4.
    #[serde(default = "default_drag_ratio", deserialize_with = "units::ratio")]
    pub drag_ratio: f64,
    /// In-plane gravity from the table's tilt (m/s²); paper: below 1e-5 g.
    #[serde(default = "default_tilt", deserialize_with = "units::accel2")]
    pub tilt: [f64; 2],
    /// Coefficient of restitution of the edge bumpers (1).
    #[serde(
        default = "default_wall_restitution",
        deserialize_with = "units::ratio"
    )]
    pub wall_restitution: f64,
}

impl Default for TableSpec {
    fn default() -> Self {
        TableSpec {
            width: default_table_width(),
            length: default_table_length(),
            drag_ratio: default_drag_ratio(),
            tilt: default_tilt(),
            wall_restitution: default_wall_restitution(),
        }
    }
}

impl TableSpec {
    /// The same table with no drag and no tilt: momentum is then conserved when no jet fires.
    pub fn ideal() -> Self {
        TableSpec {
            drag_ratio: 0.0,
            tilt: [0.0, 0.0],
            ..TableSpec::default()
        }
    }
}

/// A planar pose in the world frame, in the scenario file's terms.
#[derive(Clone, Copy, Debug, Default, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PoseSpec {
    /// x (m).
    #[serde(default, deserialize_with = "units::m")]
    pub x: f64,
    /// y (m).
    #[serde(default, deserialize_with = "units::m")]
    pub y: f64,
    /// Heading (rad).
    #[serde(default, deserialize_with = "units::rad")]
    pub theta: f64,
}

/// A planar velocity in the world frame.
#[derive(Clone, Copy, Debug, Default, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TwistSpec {
    /// x velocity (m/s).
    #[serde(default, deserialize_with = "units::m_s")]
    pub vx: f64,
    /// y velocity (m/s).
    #[serde(default, deserialize_with = "units::m_s")]
    pub vy: f64,
    /// Angular velocity (rad/s).
    #[serde(default, deserialize_with = "units::rad_s")]
    pub omega: f64,
}

/// The robot at time zero.
#[derive(Clone, Copy, Debug, Default, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InitialState {
    /// Pose of the base frame.
    #[serde(default)]
    pub base: PoseSpec,
    /// Velocity of the base frame's origin, and the base's angular velocity.
    #[serde(default)]
    pub base_velocity: TwistSpec,
    /// Joint angles (rad), joint order of [`fsw::hw`].
    #[serde(default)]
    pub joint_angles: [f64; 4],
    /// Joint rates (rad/s).
    #[serde(default)]
    pub joint_rates: [f64; 4],
}

/// A cup grasp point on an object.
#[derive(Clone, Copy, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CupSpec {
    /// Cup centre in the object's frame (m).
    #[serde(deserialize_with = "units::m2")]
    pub position: [f64; 2],
}

/// A free-floating object or target on its own air bearings (it never runs out of gas).
/// Its frame's origin is its centre of mass.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObjectSpec {
    /// A name for logs.
    pub name: String,
    /// Mass (kg).
    #[serde(deserialize_with = "units::kg")]
    pub mass: f64,
    /// Moment of inertia about the centre of mass (kg·m²).
    #[serde(deserialize_with = "units::kg_m2")]
    pub inertia: f64,
    /// Radius of its round footprint, for contacts (m).
    #[serde(deserialize_with = "units::m")]
    pub radius: f64,
    /// Initial pose.
    #[serde(default)]
    pub pose: PoseSpec,
    /// Initial velocity.
    #[serde(default)]
    pub velocity: TwistSpec,
    /// Grasp points.
    #[serde(default)]
    pub cups: Vec<CupSpec>,
}

/// A hardware fault.
#[derive(Clone, Copy, Debug, PartialEq, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum Fault {
    /// Thruster valve stuck open: the jet fires whatever the command.
    ValveStuckOpen {
        /// Thruster index.
        thruster: usize,
    },
    /// Thruster valve stuck shut: the jet never fires.
    ValveStuckShut {
        /// Thruster index.
        thruster: usize,
    },
    /// Joint sensor channels read zero counts (angle and rate).
    JointSensorDropout {
        /// Joint index.
        joint: usize,
    },
    /// Joint sensor channels freeze at their last reading.
    JointSensorFrozen {
        /// Joint index.
        joint: usize,
    },
    /// No vision packets arrive.
    VisionDropout,
    /// The tank leaks.
    GasLeak {
        /// Leak rate (kg/s).
        #[serde(deserialize_with = "units::kg_s")]
        mass_flow: f64,
    },
    /// The motor or its amplifier is dead: no torque.
    MotorDead {
        /// Joint index.
        joint: usize,
    },
    /// The gripper's plunger never seats: every attempt is a miss.
    GripperNoEngage {
        /// Gripper index.
        gripper: usize,
    },
}

/// A fault active from `start` until `end` (forever if absent).
#[derive(Clone, Copy, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScheduledFault {
    /// Onset (s, plant time).
    #[serde(deserialize_with = "units::s")]
    pub start: f64,
    /// Clearing time (s, plant time); `None` keeps it for the rest of the run.
    #[serde(default, deserialize_with = "opt_s")]
    pub end: Option<f64>,
    /// What fails.
    pub fault: Fault,
}

fn opt_s<'de, D: serde::Deserializer<'de>>(d: D) -> Result<Option<f64>, D::Error> {
    units::s(d).map(Some)
}

/// Everything the plant needs besides the robot file.
#[derive(Clone, Debug, Default, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// The table.
    #[serde(default)]
    pub table: TableSpec,
    /// The robot at time zero.
    #[serde(default)]
    pub initial: InitialState,
    /// Free objects; the first [`fsw::hw::MAX_VISION_OBJECTS`] are seen by vision.
    #[serde(default)]
    pub objects: Vec<ObjectSpec>,
    /// Faults to inject.
    #[serde(default)]
    pub faults: Vec<ScheduledFault>,
}

impl Scenario {
    /// Parses scenario TOML text; `file` names the source in errors, which name the field.
    pub fn from_toml_str(text: &str, file: &str) -> Result<Scenario, crate::SpecError> {
        toml::from_str(text).map_err(|e| crate::spec::toml_error(text, file, &e))
    }
}

/// Integration settings.
#[derive(Clone, Copy, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlantConfig {
    /// Plant step (ns); at most 1 ms.
    pub step_ns: u64,
    /// Rapier solver substeps per step.
    pub substeps: usize,
    /// Seed of the sensor-noise generator.
    pub seed: u64,
}

impl Default for PlantConfig {
    /// 1 kHz with 32 substeps. The joint solve's error is first order in the substep length:
    /// against the flight software's model (tests/plant_vs_model.rs) the worst acceleration
    /// departs by 1.56 % at 16 substeps, 0.80 % at 32, 0.42 % at 64; at 16 substeps
    /// (tests/momentum.rs, 10 s of random arm torques, ideal table) linear momentum drifts
    /// ~7e-14 relative, angular ~2e-5 with the arms off their stops and ~1.3e-3 when they slam
    /// into the stops again and again, and both halve at 32.
    fn default() -> Self {
        PlantConfig {
            step_ns: 1_000_000,
            substeps: 32,
            seed: 1,
        }
    }
}
