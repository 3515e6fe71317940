//! What a run starts from: the table, the robot's initial state, free objects with their cups,
//! and faults to inject. Plain serde structs; the scenario files that fill them belong to the
//! binary. Quantities follow [`crate::units`] (bare number = SI).
//!
//! World frame: origin at the table's centre, x along the 2.743 m side, y along the 3.658 m side.

use serde::Deserialize;

use crate::ranges::{self, Checker};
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
    /// Joint angles (rad), joint order of [`fsw::hw`]: exactly four.
    #[serde(default, deserialize_with = "units::rad4")]
    pub joint_angles: [f64; 4],
    /// Joint rates (rad/s): exactly four.
    #[serde(default, deserialize_with = "units::rad_s4")]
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

/// A hardware fault, written `{ kind = "valve_stuck_open", thruster = 0 }`.
#[derive(Clone, Copy, Debug, PartialEq, Deserialize)]
#[serde(try_from = "FaultTable")]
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
    /// The jet gives only a fraction of its thrust (a partly blocked nozzle, a regulator
    /// starving it); its valve works. A fraction of 0 is a jet that never fires.
    ThrusterWeak {
        /// Thruster index.
        thruster: usize,
        /// Thrust given over thrust rated (1).
        efficiency: f64,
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
    /// The joint's RVDT (its angle channel) sticks at its last reading; the rate channel goes
    /// on working.
    RvdtStuck {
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
    /// The battery's terminal voltage falls by `drop` (a failed cell, a shorted load): a
    /// brown-out once it is below what the motor amplifiers and valve drivers need.
    BatterySag {
        /// Voltage lost (V).
        #[serde(deserialize_with = "units::v")]
        drop: f64,
    },
}

/// A fault's table as written: its kind and the keys of every kind, each read at its own path
/// (an internally tagged enum would report a bad index at the table, not at the key).
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct FaultTable {
    kind: String,
    thruster: Option<usize>,
    joint: Option<usize>,
    gripper: Option<usize>,
    #[serde(default, deserialize_with = "opt_kg_s")]
    mass_flow: Option<f64>,
    #[serde(default, deserialize_with = "opt_v")]
    drop: Option<f64>,
    #[serde(default, deserialize_with = "opt_ratio")]
    efficiency: Option<f64>,
}

fn opt_kg_s<'de, D: serde::Deserializer<'de>>(d: D) -> Result<Option<f64>, D::Error> {
    units::kg_s(d).map(Some)
}

fn opt_ratio<'de, D: serde::Deserializer<'de>>(d: D) -> Result<Option<f64>, D::Error> {
    units::ratio(d).map(Some)
}

fn opt_v<'de, D: serde::Deserializer<'de>>(d: D) -> Result<Option<f64>, D::Error> {
    units::v(d).map(Some)
}

/// The kinds of fault as written, each with the keys it takes.
const FAULT_KINDS: &[(&str, &[&str])] = &[
    ("valve_stuck_open", &["thruster"]),
    ("valve_stuck_shut", &["thruster"]),
    ("thruster_weak", &["thruster", "efficiency"]),
    ("joint_sensor_dropout", &["joint"]),
    ("joint_sensor_frozen", &["joint"]),
    ("rvdt_stuck", &["joint"]),
    ("vision_dropout", &[]),
    ("gas_leak", &["mass_flow"]),
    ("motor_dead", &["joint"]),
    ("gripper_no_engage", &["gripper"]),
    ("battery_sag", &["drop"]),
];

impl TryFrom<FaultTable> for Fault {
    type Error = String;

    fn try_from(t: FaultTable) -> Result<Fault, String> {
        let Some((_, keys)) = FAULT_KINDS.iter().find(|(k, _)| *k == t.kind) else {
            let names: Vec<&str> = FAULT_KINDS.iter().map(|(k, _)| *k).collect();
            return Err(format!(
                "unknown variant `{}`, expected one of {}",
                t.kind,
                names.join(", ")
            ));
        };
        let given = [
            ("thruster", t.thruster.is_some()),
            ("joint", t.joint.is_some()),
            ("gripper", t.gripper.is_some()),
            ("mass_flow", t.mass_flow.is_some()),
            ("drop", t.drop.is_some()),
            ("efficiency", t.efficiency.is_some()),
        ];
        if let Some((other, _)) = given.iter().find(|(k, g)| *g && !keys.contains(k)) {
            let takes = match *keys {
                [] => "no other key".to_string(),
                _ => keys
                    .iter()
                    .map(|k| format!("`{k}`"))
                    .collect::<Vec<_>>()
                    .join(" and "),
            };
            return Err(format!("unknown field `{other}`, {} takes {takes}", t.kind));
        }
        let missing = |k: &str| format!("missing field `{k}`");
        Ok(match t.kind.as_str() {
            "valve_stuck_open" => Fault::ValveStuckOpen {
                thruster: t.thruster.ok_or_else(|| missing("thruster"))?,
            },
            "valve_stuck_shut" => Fault::ValveStuckShut {
                thruster: t.thruster.ok_or_else(|| missing("thruster"))?,
            },
            "thruster_weak" => Fault::ThrusterWeak {
                thruster: t.thruster.ok_or_else(|| missing("thruster"))?,
                efficiency: t.efficiency.ok_or_else(|| missing("efficiency"))?,
            },
            "joint_sensor_dropout" => Fault::JointSensorDropout {
                joint: t.joint.ok_or_else(|| missing("joint"))?,
            },
            "joint_sensor_frozen" => Fault::JointSensorFrozen {
                joint: t.joint.ok_or_else(|| missing("joint"))?,
            },
            "rvdt_stuck" => Fault::RvdtStuck {
                joint: t.joint.ok_or_else(|| missing("joint"))?,
            },
            "vision_dropout" => Fault::VisionDropout,
            "gas_leak" => Fault::GasLeak {
                mass_flow: t.mass_flow.ok_or_else(|| missing("mass_flow"))?,
            },
            "motor_dead" => Fault::MotorDead {
                joint: t.joint.ok_or_else(|| missing("joint"))?,
            },
            "battery_sag" => Fault::BatterySag {
                drop: t.drop.ok_or_else(|| missing("drop"))?,
            },
            _ => Fault::GripperNoEngage {
                gripper: t.gripper.ok_or_else(|| missing("gripper"))?,
            },
        })
    }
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
    /// Parses scenario TOML text and checks every field's range; `file` names the source in
    /// errors, which name the field.
    pub fn from_toml_str(text: &str, file: &str) -> Result<Scenario, crate::SpecError> {
        let s: Scenario =
            toml::from_str(text).map_err(|e| crate::spec::toml_error(text, file, &e))?;
        s.validate().map_err(|(field, reason)| crate::SpecError {
            file: file.to_string(),
            field,
            reason,
        })?;
        Ok(s)
    }

    /// Checks every field against its declared range ([`crate::ranges::SCENARIO_PLANT`], under
    /// `plant.`) and the table, the base, the objects, their cups and the faults against each
    /// other. Errors: (the field's path in this table, reason).
    pub fn validate(&self) -> Result<(), (String, String)> {
        let mut c = Checker::new(ranges::SCENARIO_PLANT, "plant.");
        let t = &self.table;
        c.range("table.width", t.width);
        c.range("table.length", t.length);
        c.range("table.drag_ratio", t.drag_ratio);
        c.each("table.tilt", &t.tilt);
        c.range("table.wall_restitution", t.wall_restitution);
        let i = &self.initial;
        c.range("initial.base.x", i.base.x);
        c.range("initial.base.y", i.base.y);
        c.range("initial.base.theta", i.base.theta);
        c.range("initial.base_velocity.vx", i.base_velocity.vx);
        c.range("initial.base_velocity.vy", i.base_velocity.vy);
        c.range("initial.base_velocity.omega", i.base_velocity.omega);
        c.each("initial.joint_angles", &i.joint_angles);
        c.each("initial.joint_rates", &i.joint_rates);
        for (k, o) in self.objects.iter().enumerate() {
            let p = |f: &str| format!("objects[{k}].{f}");
            c.range(&p("mass"), o.mass);
            c.range(&p("inertia"), o.inertia);
            c.range(&p("radius"), o.radius);
            c.range(&p("pose.x"), o.pose.x);
            c.range(&p("pose.y"), o.pose.y);
            c.range(&p("pose.theta"), o.pose.theta);
            c.range(&p("velocity.vx"), o.velocity.vx);
            c.range(&p("velocity.vy"), o.velocity.vy);
            c.range(&p("velocity.omega"), o.velocity.omega);
            for (n, cup) in o.cups.iter().enumerate() {
                c.each(&p(&format!("cups[{n}].position")), &cup.position);
            }
            if c.failed() {
                break;
            }
            let (x, y) = (o.pose.x, o.pose.y);
            if let Some(field) = off_table(t, x, y, o.radius) {
                c.fail(
                    &p(&format!("pose.{field}")),
                    format!(
                        "the object (radius {} m) at ({x}, {y}) m is not on the {} m × {} m \
                         table",
                        o.radius, t.width, t.length
                    ),
                );
            }
            for (n, cup) in o.cups.iter().enumerate() {
                // The cup in the table frame, where a gripper would have to reach it.
                let (s, co) = o.pose.theta.sin_cos();
                let [cx, cy] = cup.position;
                let (wx, wy) = (x + co * cx - s * cy, y + s * cx + co * cy);
                if off_table(t, wx, wy, 0.0).is_some() {
                    c.fail(
                        &p(&format!("cups[{n}].position")),
                        format!(
                            "the cup at ({cx}, {cy}) m on the object is at ({wx:.3}, {wy:.3}) m \
                             on the table, off its {} m × {} m",
                            t.width, t.length
                        ),
                    );
                }
            }
        }
        for (k, f) in self.faults.iter().enumerate() {
            let p = |x: &str| format!("faults[{k}].{x}");
            c.range(&p("start"), f.start);
            if let Some(end) = f.end {
                c.range(&p("end"), end);
                if !c.failed() && end <= f.start {
                    c.fail(
                        &p("end"),
                        format!("{end} s must be after `start` ({} s)", f.start),
                    );
                }
            }
            match f.fault {
                Fault::ValveStuckOpen { thruster } | Fault::ValveStuckShut { thruster } => {
                    c.whole(&p("fault.thruster"), thruster as f64)
                }
                Fault::ThrusterWeak {
                    thruster,
                    efficiency,
                } => {
                    c.whole(&p("fault.thruster"), thruster as f64);
                    c.range(&p("fault.efficiency"), efficiency);
                }
                Fault::JointSensorDropout { joint }
                | Fault::JointSensorFrozen { joint }
                | Fault::RvdtStuck { joint }
                | Fault::MotorDead { joint } => c.whole(&p("fault.joint"), joint as f64),
                Fault::GripperNoEngage { gripper } => c.whole(&p("fault.gripper"), gripper as f64),
                Fault::GasLeak { mass_flow } => c.range(&p("fault.mass_flow"), mass_flow),
                Fault::BatterySag { drop } => c.range(&p("fault.drop"), drop),
                Fault::VisionDropout => {}
            }
        }
        c.result()
    }

    /// [`Scenario::validate`], then the robot against the scenario: the base on the table and
    /// the joints within their stops. Errors: (the field's path in this table, reason).
    pub fn validate_for(&self, spec: &crate::RobotSpec) -> Result<(), (String, String)> {
        self.validate()?;
        let (t, i) = (&self.table, &self.initial);
        let r = spec.base.radius;
        if let Some(field) = off_table(t, i.base.x, i.base.y, r) {
            return Err((
                format!("initial.base.{field}"),
                format!(
                    "the base (radius {r} m) at ({}, {}) m is not on the {} m × {} m table",
                    i.base.x, i.base.y, t.width, t.length
                ),
            ));
        }
        if spec.arms.len() * 2 == fsw::hw::JOINT_COUNT {
            for (j, q) in i.joint_angles.iter().enumerate() {
                let js = spec.joint(j);
                if !(js.lower_limit..=js.upper_limit).contains(q) {
                    return Err((
                        format!("initial.joint_angles[{j}]"),
                        format!(
                            "{q} rad is outside the joint's stops, {} to {} rad (robot file)",
                            js.lower_limit, js.upper_limit
                        ),
                    ));
                }
            }
        }
        Ok(())
    }
}

/// Which coordinate (`x` or `y`) puts a disc of `radius` at (`x`, `y`) off the table, if any.
fn off_table(t: &TableSpec, x: f64, y: f64, radius: f64) -> Option<&'static str> {
    if x.abs() + radius > t.width / 2.0 {
        Some("x")
    } else if y.abs() + radius > t.length / 2.0 {
        Some("y")
    } else {
        None
    }
}

/// Which angular-limit (joint stop) rows the arm joints hand rapier's solver.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LimitRows {
    /// Every joint carries its stop row on every step.
    Always,
    /// A joint carries its stop row only on steps that start within reach of a stop
    /// ([`LIMIT_ROW_MARGIN`] plus four steps at the joint's present rate). Rapier's row bounds
    /// its impulse to zero while the joint is inside its range, so a row left out there would
    /// have changed nothing; leaving it out saves its assembly, its `atan2` and its solve in
    /// every substep (tests/plant_speed.rs: the same trajectory, bit for bit, as `Always`).
    #[default]
    NearStops,
}

/// Angle from a stop inside which a joint's stop row is always built (rad), see
/// [`LimitRows::NearStops`].
pub const LIMIT_ROW_MARGIN: f64 = 0.05;

/// Integration settings.
#[derive(Clone, Copy, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlantConfig {
    /// Plant step (ns); at most 1 ms.
    pub step_ns: u64,
    /// Rapier solver substeps per step while every arm joint is clear of its stops.
    pub substeps: usize,
    /// Rapier solver substeps per step while an arm joint is within reach of a stop (see
    /// [`LimitRows::NearStops`] for the reach); never fewer than [`Self::substeps`].
    #[serde(default)]
    pub stop_substeps: usize,
    /// Rapier's stabilisation (bias-free) iterations per substep.
    #[serde(default)]
    pub stabilization_iterations: usize,
    /// Which joint-stop rows the solver gets.
    #[serde(default)]
    pub limit_rows: LimitRows,
    /// Seed of the sensor-noise generator.
    pub seed: u64,
}

impl PlantConfig {
    /// The integration the plant used up to issue 13 ("Speed"): 32 substeps, rapier's default
    /// one stabilisation iteration per substep, every stop row on every step. Kept for the
    /// speed benchmark and the fidelity tests that measure the default against it.
    pub fn reference() -> Self {
        PlantConfig {
            step_ns: 1_000_000,
            substeps: 32,
            stop_substeps: 32,
            stabilization_iterations: 1,
            limit_rows: LimitRows::Always,
            seed: 1,
        }
    }
}

impl Default for PlantConfig {
    /// 1 kHz with 6 substeps in free flight and 20 within reach of a joint stop, no
    /// stabilisation iterations, stop rows near the stops only.
    ///
    /// In flight the joint solve's error does not grow with the substep length: rapier's
    /// velocity-level rows leave out the centripetal term J̇u and its position correction makes
    /// it up one substep late, so the velocities carry a lag of a_c·h (about 1e-6 m/s here)
    /// and the accelerations are the model's: against the flight software's model
    /// (tests/plant_vs_model.rs, the model's step mean) 0.0019 % worst at 6 substeps, 0.0010 %
    /// for [`PlantConfig::reference`]. Only the step after a placement ([`Plant::set_state`])
    /// builds the lag, and errs by a_c/n (2.7 % at 6 substeps, 1.3 % at 12). Rapier's
    /// stabilisation iteration removes the correction from the velocities, so it is off.
    /// A stop is an impact: there the error is the penetration per substep, so a step that
    /// starts within reach of a stop takes 20 substeps (tests/plant_speed.rs: while slamming
    /// the stops, joint gap 7.0e-6 m against the reference's 9.3e-6 m; 6 substeps throughout
    /// gave 2.3e-4 m).
    ///
    /// [`Plant::set_state`]: crate::Plant::set_state
    fn default() -> Self {
        PlantConfig {
            step_ns: 1_000_000,
            substeps: 6,
            stop_substeps: 20,
            stabilization_iterations: 0,
            limit_rows: LimitRows::NearStops,
            seed: 1,
        }
    }
}
