//! The declared range of every numeric field of the robot file and of the scenario file's
//! `plant` table, with the field's unit and why the range is what it is; and the machinery
//! ([`FieldRange`], [`check`], [`Checker`], [`markdown`]) with which the simulator declares the
//! rest of the scenario file's fields where it reads them. The loaders check every field
//! against its entry ([`check`]), and the range tables of docs/ranges.md are generated from
//! the declarations ([`markdown`]).
//!
//! Ranges are static: what any robot or run of this kind can make sense of. Checks between
//! fields (a joint's lower stop below its upper one, the base and the objects on the table, a
//! criterion's window inside the run, the initial joint angles within the stops) are made where
//! both fields are known, and the entries here say so in their reason. The valve timings'
//! ranges are the flight software's parameter bounds written out (the plant does not read the
//! flight parameter table; the simulator's tests hold the two equal).
//!
//! A field is named by its path as written in its file, array indices as `[]`:
//! `thrusters[].thrust`, `plant.objects[].cups[].position[]`.

use core::f64::consts::PI;

use crate::units::Dim;

/// One end of a range.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum End {
    /// The value itself is allowed.
    Closed(f64),
    /// Only values strictly beyond it are allowed.
    Open(f64),
}

impl End {
    fn value(self) -> f64 {
        match self {
            End::Closed(v) | End::Open(v) => v,
        }
    }
}

/// What a field holds.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Quantity {
    /// A real number of this dimension, in its SI unit.
    Real(Dim),
    /// A whole number (a converter's bits, an index, a count).
    Whole,
    /// A real number in the unit of the criterion's kind (see the README's criteria).
    KindUnit,
}

impl Quantity {
    /// The unit shown after a value: the SI symbol, nothing for a whole number or a ratio.
    pub fn unit(self) -> &'static str {
        match self {
            Quantity::Real(Dim::Ratio) | Quantity::Whole => "",
            Quantity::Real(d) => d.si(),
            Quantity::KindUnit => "",
        }
    }
}

/// A field's declared range.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FieldRange {
    /// The field's path as written in its file, array indices as `[]`.
    pub path: &'static str,
    /// What it holds.
    pub quantity: Quantity,
    /// Lower end.
    pub low: End,
    /// Upper end.
    pub high: End,
    /// Why: what the range protects, and the checks against other fields.
    pub why: &'static str,
}

impl FieldRange {
    /// Whether `v` lies in the range (NaN never does).
    pub fn admits(&self, v: f64) -> bool {
        let above = match self.low {
            End::Closed(a) => v >= a,
            End::Open(a) => v > a,
        };
        let below = match self.high {
            End::Closed(b) => v <= b,
            End::Open(b) => v < b,
        };
        above && below && (self.quantity != Quantity::Whole || v.fract() == 0.0)
    }

    /// The range for people: `0 to 0.25 s`, `more than 0, at most 1000 kg`, `±3.14159 rad`.
    pub fn text(&self) -> String {
        self.text_in(self.quantity.unit())
    }

    /// The range with `unit` after its numbers (none if empty).
    fn text_in(&self, unit: &str) -> String {
        let with = |s: String| {
            if unit.is_empty() {
                s
            } else {
                format!("{s} {unit}")
            }
        };
        let (a, b) = (self.low.value(), self.high.value());
        let (a, b) = (number(a), number(b));
        match (self.low, self.high) {
            (End::Closed(_), _) if self.high.value() == f64::INFINITY => {
                with(format!("at least {a}"))
            }
            (End::Open(_), _) if self.high.value() == f64::INFINITY => {
                with(format!("more than {a}"))
            }
            (End::Closed(_), End::Closed(_)) if self.symmetric() => with(format!("±{b}")),
            (End::Open(_), End::Open(_)) if self.symmetric() => {
                with(format!("strictly within ±{b}"))
            }
            (End::Closed(_), End::Closed(_)) => with(format!("{a} to {b}")),
            (End::Open(_), End::Closed(_)) => with(format!("more than {a}, at most {b}")),
            (End::Closed(_), End::Open(_)) => with(format!("at least {a}, less than {b}")),
            (End::Open(_), End::Open(_)) => with(format!("more than {a}, less than {b}")),
        }
    }

    fn symmetric(&self) -> bool {
        let (a, b) = (self.low.value(), self.high.value());
        a == -b && b > 0.0
    }

    /// Checks `v`; the error is the reason, with the value, the range and why.
    pub fn check(&self, v: f64) -> Result<(), String> {
        if self.admits(v) {
            return Ok(());
        }
        let unit = self.quantity.unit();
        let value = if v.is_finite() && v != 0.0 && !(1e-4..1e6).contains(&v.abs()) {
            format!("{v:e}")
        } else {
            format!("{v}")
        };
        let shown = if unit.is_empty() {
            value
        } else {
            format!("{value} {unit}")
        };
        let what = if v.is_nan() {
            "NaN is not a number".to_string()
        } else if self.quantity == Quantity::Whole && v.fract() != 0.0 {
            format!("{shown} is not a whole number")
        } else {
            format!("{shown} is outside the field's range")
        };
        Err(format!("{what}: must be {} ({})", self.text(), self.why))
    }
}

/// A range's end for people: `π` and `2π` for those, `1e9` for large round numbers.
fn number(v: f64) -> String {
    for (k, name) in [(1.0, "π"), (2.0, "2π")] {
        if (v.abs() - k * PI).abs() < 1e-12 {
            return format!("{}{name}", if v < 0.0 { "-" } else { "" });
        }
    }
    if v.abs() >= 1e5 && v.fract() == 0.0 {
        format!("{v:e}")
    } else {
        format!("{v}")
    }
}

/// A field's path with its array indices written `[]`: `thrusters[3].thrust` → `thrusters[].thrust`.
pub fn pattern(path: &str) -> String {
    let mut out = String::with_capacity(path.len());
    let mut in_index = false;
    for c in path.chars() {
        match c {
            '[' => {
                in_index = true;
                out.push('[');
            }
            ']' => {
                in_index = false;
                out.push(']');
            }
            _ if in_index => {}
            _ => out.push(c),
        }
    }
    out
}

/// The declared range of the field at `path` (indices as written) in `table`.
pub fn find(table: &'static [FieldRange], path: &str) -> Option<&'static FieldRange> {
    let p = pattern(path);
    table.iter().find(|f| f.path == p)
}

/// Checks `value` of the field at `path` against its entry in `table`. Errors: (path, reason).
/// A path with no entry is a gap in the declarations, reported as such.
pub fn check(table: &'static [FieldRange], path: &str, value: f64) -> Result<(), (String, String)> {
    match find(table, path) {
        Some(range) => range.check(value).map_err(|r| (path.to_string(), r)),
        None => Err((
            path.to_string(),
            "has no declared range (a gap in plant::ranges)".to_string(),
        )),
    }
}

/// Collects the first range error of a series of checks, so that a validation reads as a list.
#[derive(Debug, Default)]
pub struct Checker {
    first: Option<(String, String)>,
    table: Option<&'static [FieldRange]>,
    prefix: &'static str,
}

impl Checker {
    /// Checks against `table`, looking each path up as `prefix` + path (`plant.` for the plant
    /// part of a scenario) while naming it as given.
    pub fn new(table: &'static [FieldRange], prefix: &'static str) -> Self {
        Self {
            first: None,
            table: Some(table),
            prefix,
        }
    }

    /// Records `reason` at `field` unless an earlier error was recorded.
    pub fn fail(&mut self, field: &str, reason: impl Into<String>) {
        if self.first.is_none() {
            self.first = Some((field.to_string(), reason.into()));
        }
    }

    /// Whether an error has been recorded.
    pub fn failed(&self) -> bool {
        self.first.is_some()
    }

    /// `value` of the field at `path` against its declared range.
    pub fn range(&mut self, path: &str, value: f64) {
        if self.first.is_some() {
            return;
        }
        let Some(table) = self.table else { return };
        let full = format!("{}{path}", self.prefix);
        let found = find(table, &full);
        match found {
            Some(r) => {
                if let Err(reason) = r.check(value) {
                    self.fail(path, reason);
                }
            }
            None => self.fail(path, "has no declared range (a gap in plant::ranges)"),
        }
    }

    /// Each element of an array field `path` (`path[0]`, `path[1]`, ...).
    pub fn each(&mut self, path: &str, values: &[f64]) {
        for (i, v) in values.iter().enumerate() {
            self.range(&format!("{path}[{i}]"), *v);
        }
    }

    /// A whole-number field.
    pub fn whole(&mut self, path: &str, value: impl Into<f64>) {
        self.range(path, value.into());
    }

    /// The first error: (path, reason).
    pub fn result(self) -> Result<(), (String, String)> {
        match self.first {
            Some(e) => Err(e),
            None => Ok(()),
        }
    }
}

/// A real-valued field's range.
pub const fn real(
    path: &'static str,
    dim: Dim,
    low: End,
    high: End,
    why: &'static str,
) -> FieldRange {
    FieldRange {
        path,
        quantity: Quantity::Real(dim),
        low,
        high,
        why,
    }
}

/// A whole-numbered field's range (both ends closed).
pub const fn whole(path: &'static str, low: f64, high: f64, why: &'static str) -> FieldRange {
    FieldRange {
        path,
        quantity: Quantity::Whole,
        low: End::Closed(low),
        high: End::Closed(high),
        why,
    }
}

use End::{Closed, Open};

const BITS: &str = "a converter of 2 to 16 bits including sign, as the I/O boards have";
const MASS: &str = "a laboratory-sized rigid body";
const INERTIA: &str = "a laboratory-sized rigid body";
const ON_BASE: &str = "a point on or near the 0.5 m base, in the base frame";
const POWER: &str = "a laboratory-sized electrical load";
const NOISE_ANGLE: &str = "one standard deviation of a sensor's noise";
const SAMPLE_RATE: &str =
    "sampled at least once a second and at most ten times per 1 ms plant step";
const STOP: &str = "a mechanical stop strictly within a half turn; the lower below the upper";
const HEADING: &str = "a heading within one turn either way";
const ON_TABLE: &str =
    "a position on a table of at most 20 m; the body must also lie on this table";
const SPEED: &str = "a body drifting on the table: at most 1 m/s";
const SPIN: &str = "a body turning on the table: at most one turn per second";
const JOINT_ANGLE: &str = "a joint angle strictly within a half turn, and within the joint's stops";
const JOINT_RATE: &str = "a joint rate within the rate sensor's reach";
/// Why a time of a run is bounded so.
pub const RUN_TIME: &str = "a time in the run: at most the run's duration";

/// The robot file (`assets/robot.toml`).
pub const ROBOT: &[FieldRange] = &[
    real("base.mass", Dim::Mass, Open(0.0), Closed(1000.0), MASS),
    real(
        "base.inertia",
        Dim::Inertia,
        Open(0.0),
        Closed(1000.0),
        INERTIA,
    ),
    real(
        "base.radius",
        Dim::Length,
        Open(0.0),
        Closed(1.0),
        "a base that fits on the table with room to move",
    ),
    real(
        "base.com[]",
        Dim::Length,
        Closed(-1.0),
        Closed(1.0),
        ON_BASE,
    ),
    real(
        "thrusters[].position[]",
        Dim::Length,
        Closed(-1.0),
        Closed(1.0),
        ON_BASE,
    ),
    real(
        "thrusters[].direction[]",
        Dim::Ratio,
        Closed(-1000.0),
        Closed(1000.0),
        "a direction, normalised on load; it must not be the zero vector",
    ),
    real(
        "thrusters[].thrust",
        Dim::Force,
        Open(0.0),
        Closed(100.0),
        "a cold-gas jet of a table-top vehicle",
    ),
    real(
        "thrusters[].open_delay",
        Dim::Time,
        Closed(0.0),
        Closed(0.05),
        "the flight software's ValveOpenDelay bounds; every jet must have the same value, \
         since the flight software models all valves with one",
    ),
    real(
        "thrusters[].close_delay",
        Dim::Time,
        Closed(0.0),
        Closed(0.05),
        "the flight software's ValveCloseDelay bounds; every jet must have the same value",
    ),
    real(
        "thrusters[].min_on_time",
        Dim::Time,
        Closed(0.001),
        Closed(0.05),
        "the flight software's ValveMinOn bounds; every jet must have the same value",
    ),
    real(
        "thrusters[].mass_flow",
        Dim::MassFlow,
        Closed(0.0),
        Closed(1.0),
        "gas drawn by one open jet",
    ),
    real(
        "thrusters[].solenoid_power",
        Dim::Power,
        Closed(0.0),
        Closed(1000.0),
        POWER,
    ),
    real(
        "arms[].mount[]",
        Dim::Length,
        Closed(-1.0),
        Closed(1.0),
        ON_BASE,
    ),
    real(
        "arms[].mount_angle",
        Dim::Angle,
        Closed(-PI),
        Closed(PI),
        "a direction within a half turn either way",
    ),
    real(
        "arms[].upper.length",
        Dim::Length,
        Open(0.0),
        Closed(2.0),
        "a link that fits on the table",
    ),
    real(
        "arms[].fore.length",
        Dim::Length,
        Open(0.0),
        Closed(2.0),
        "a link that fits on the table",
    ),
    real(
        "arms[].upper.mass",
        Dim::Mass,
        Open(0.0),
        Closed(100.0),
        MASS,
    ),
    real(
        "arms[].fore.mass",
        Dim::Mass,
        Open(0.0),
        Closed(100.0),
        MASS,
    ),
    real(
        "arms[].upper.com",
        Dim::Length,
        Closed(-2.0),
        Closed(2.0),
        "a centre of mass near the link",
    ),
    real(
        "arms[].fore.com",
        Dim::Length,
        Closed(-2.0),
        Closed(2.0),
        "a centre of mass near the link",
    ),
    real(
        "arms[].upper.inertia",
        Dim::Inertia,
        Open(0.0),
        Closed(100.0),
        INERTIA,
    ),
    real(
        "arms[].fore.inertia",
        Dim::Inertia,
        Open(0.0),
        Closed(100.0),
        INERTIA,
    ),
    real(
        "arms[].upper.half_width",
        Dim::Length,
        Open(0.0),
        Closed(0.5),
        "a link's collision capsule",
    ),
    real(
        "arms[].fore.half_width",
        Dim::Length,
        Open(0.0),
        Closed(0.5),
        "a link's collision capsule",
    ),
    real(
        "arms[].shoulder.lower_limit",
        Dim::Angle,
        Open(-PI),
        Open(PI),
        STOP,
    ),
    real(
        "arms[].shoulder.upper_limit",
        Dim::Angle,
        Open(-PI),
        Open(PI),
        STOP,
    ),
    real(
        "arms[].elbow.lower_limit",
        Dim::Angle,
        Open(-PI),
        Open(PI),
        STOP,
    ),
    real(
        "arms[].elbow.upper_limit",
        Dim::Angle,
        Open(-PI),
        Open(PI),
        STOP,
    ),
    real(
        "arms[].shoulder.motor_max_torque",
        Dim::Torque,
        Open(0.0),
        Closed(100.0),
        "a limited-angle torque motor; the weakest joint's peak torque must also lie within \
         the flight software's TorqueLimit bounds",
    ),
    real(
        "arms[].elbow.motor_max_torque",
        Dim::Torque,
        Open(0.0),
        Closed(100.0),
        "a limited-angle torque motor; the weakest joint's peak torque must also lie within \
         the flight software's TorqueLimit bounds",
    ),
    real(
        "arms[].shoulder.drive_ratio",
        Dim::Ratio,
        Open(0.0),
        Closed(100.0),
        "a direct drive (1) or a cable reduction",
    ),
    real(
        "arms[].elbow.drive_ratio",
        Dim::Ratio,
        Open(0.0),
        Closed(100.0),
        "a direct drive (1) or a cable reduction",
    ),
    whole("arms[].shoulder.dac_bits", 2.0, 16.0, BITS),
    whole("arms[].elbow.dac_bits", 2.0, 16.0, BITS),
    real(
        "arms[].shoulder.power_at_max_torque",
        Dim::Power,
        Closed(0.0),
        Closed(10_000.0),
        POWER,
    ),
    real(
        "arms[].elbow.power_at_max_torque",
        Dim::Power,
        Closed(0.0),
        Closed(10_000.0),
        POWER,
    ),
    real(
        "arms[].gripper.stroke_time",
        Dim::Time,
        Open(0.0),
        Closed(10.0),
        "a pneumatic plunger's stroke",
    ),
    real(
        "arms[].gripper.capture_radius",
        Dim::Length,
        Open(0.0),
        Closed(0.1),
        "a cup's lead-in chamfer",
    ),
    real(
        "arms[].gripper.solenoid_power",
        Dim::Power,
        Closed(0.0),
        Closed(1000.0),
        POWER,
    ),
    whole("sensors.rvdt.adc_bits", 2.0, 16.0, BITS),
    real(
        "sensors.rvdt.full_scale",
        Dim::Angle,
        Open(0.0),
        Closed(2.0 * PI),
        "an angle sensor's reach: at most a turn",
    ),
    real(
        "sensors.rvdt.noise",
        Dim::Angle,
        Closed(0.0),
        Closed(1.0),
        NOISE_ANGLE,
    ),
    real(
        "sensors.rvdt.sample_rate",
        Dim::Frequency,
        Closed(1.0),
        Closed(10_000.0),
        SAMPLE_RATE,
    ),
    whole("sensors.rate.adc_bits", 2.0, 16.0, BITS),
    real(
        "sensors.rate.full_scale",
        Dim::AngularRate,
        Open(0.0),
        Closed(100.0),
        "a joint rate channel's reach",
    ),
    real(
        "sensors.rate.noise",
        Dim::AngularRate,
        Closed(0.0),
        Closed(10.0),
        NOISE_ANGLE,
    ),
    real(
        "sensors.rate.bandwidth",
        Dim::Frequency,
        Open(0.0),
        Closed(10_000.0),
        "an analog differentiator's bandwidth",
    ),
    real(
        "sensors.rate.sample_rate",
        Dim::Frequency,
        Closed(1.0),
        Closed(10_000.0),
        SAMPLE_RATE,
    ),
    real(
        "sensors.vision.rate",
        Dim::Frequency,
        Closed(1.0),
        Closed(1000.0),
        "an overhead camera: at least one image a second, at most one per plant step",
    ),
    real(
        "sensors.vision.latency",
        Dim::Time,
        Closed(0.0),
        Closed(0.25),
        "the estimator matches a late packet to its own past, of which it keeps 64 fast \
         cycles (256 ms)",
    ),
    real(
        "sensors.vision.position_noise",
        Dim::Length,
        Closed(0.0),
        Closed(1.0),
        "one standard deviation of the camera's position noise",
    ),
    real(
        "sensors.vision.heading_noise",
        Dim::Angle,
        Closed(0.0),
        Closed(PI),
        "one standard deviation of the camera's heading noise",
    ),
    real(
        "gas.mass",
        Dim::Mass,
        Closed(0.0),
        Closed(100.0),
        "a tank the base carries",
    ),
    real(
        "gas.full_pressure",
        Dim::Pressure,
        Open(0.0),
        Closed(1e9),
        "a gas tank's pressure",
    ),
    real(
        "gas.flotation_mass_flow",
        Dim::MassFlow,
        Closed(0.0),
        Closed(1.0),
        "gas drawn by the air bearings",
    ),
    whole("gas.adc_bits", 2.0, 16.0, BITS),
    real(
        "gas.adc_full_scale",
        Dim::Pressure,
        Open(0.0),
        Closed(1e9),
        "a pressure converter's reach",
    ),
    real(
        "gas.grounded_friction",
        Dim::Ratio,
        Closed(0.0),
        Closed(10.0),
        "a coefficient of friction",
    ),
    real(
        "battery.capacity",
        Dim::Energy,
        Open(0.0),
        Closed(1e9),
        "a battery the base carries",
    ),
    real(
        "battery.full_voltage",
        Dim::Voltage,
        Open(0.0),
        Closed(1000.0),
        "a battery's voltage; above empty_voltage",
    ),
    real(
        "battery.empty_voltage",
        Dim::Voltage,
        Closed(0.0),
        Closed(1000.0),
        "a battery's voltage; below full_voltage",
    ),
    real(
        "battery.base_load",
        Dim::Power,
        Closed(0.0),
        Closed(100_000.0),
        POWER,
    ),
    whole("battery.adc_bits", 2.0, 16.0, BITS),
    real(
        "battery.adc_full_scale",
        Dim::Voltage,
        Open(0.0),
        Closed(1000.0),
        "a voltage converter's reach",
    ),
];

/// The longest run (s): samples are kept in memory for the criteria (about 1 MB per simulated
/// minute), and a full tank floats the robot for 37 minutes.
pub const MAX_DURATION: f64 = 3600.0;

/// The scenario file's `plant` table (`assets/scenarios/*.toml`): the fields the plant reads.
/// The rest of the scenario file is declared where it is read (the simulator's `scenario`).
pub const SCENARIO_PLANT: &[FieldRange] = &[
    real(
        "plant.table.width",
        Dim::Length,
        Closed(0.5),
        Closed(20.0),
        "a table the base fits on",
    ),
    real(
        "plant.table.length",
        Dim::Length,
        Closed(0.5),
        Closed(20.0),
        "a table the base fits on",
    ),
    real(
        "plant.table.drag_ratio",
        Dim::Ratio,
        Closed(0.0),
        Closed(1.0),
        "air-film drag as a fraction of weight",
    ),
    real(
        "plant.table.tilt[]",
        Dim::Acceleration,
        Closed(-1.0),
        Closed(1.0),
        "a table levelled to within a tenth of a g",
    ),
    real(
        "plant.table.wall_restitution",
        Dim::Ratio,
        Closed(0.0),
        Closed(1.0),
        "a coefficient of restitution",
    ),
    real(
        "plant.initial.base.x",
        Dim::Length,
        Closed(-10.0),
        Closed(10.0),
        ON_TABLE,
    ),
    real(
        "plant.initial.base.y",
        Dim::Length,
        Closed(-10.0),
        Closed(10.0),
        ON_TABLE,
    ),
    real(
        "plant.initial.base.theta",
        Dim::Angle,
        Closed(-2.0 * PI),
        Closed(2.0 * PI),
        HEADING,
    ),
    real(
        "plant.initial.base_velocity.vx",
        Dim::Speed,
        Closed(-1.0),
        Closed(1.0),
        SPEED,
    ),
    real(
        "plant.initial.base_velocity.vy",
        Dim::Speed,
        Closed(-1.0),
        Closed(1.0),
        SPEED,
    ),
    real(
        "plant.initial.base_velocity.omega",
        Dim::AngularRate,
        Closed(-2.0 * PI),
        Closed(2.0 * PI),
        SPIN,
    ),
    real(
        "plant.initial.joint_angles[]",
        Dim::Angle,
        Open(-PI),
        Open(PI),
        JOINT_ANGLE,
    ),
    real(
        "plant.initial.joint_rates[]",
        Dim::AngularRate,
        Closed(-10.0),
        Closed(10.0),
        JOINT_RATE,
    ),
    real(
        "plant.objects[].mass",
        Dim::Mass,
        Open(0.0),
        Closed(1000.0),
        MASS,
    ),
    real(
        "plant.objects[].inertia",
        Dim::Inertia,
        Open(0.0),
        Closed(1000.0),
        INERTIA,
    ),
    real(
        "plant.objects[].radius",
        Dim::Length,
        Open(0.0),
        Closed(1.0),
        "an object that fits on the table",
    ),
    real(
        "plant.objects[].pose.x",
        Dim::Length,
        Closed(-10.0),
        Closed(10.0),
        ON_TABLE,
    ),
    real(
        "plant.objects[].pose.y",
        Dim::Length,
        Closed(-10.0),
        Closed(10.0),
        ON_TABLE,
    ),
    real(
        "plant.objects[].pose.theta",
        Dim::Angle,
        Closed(-2.0 * PI),
        Closed(2.0 * PI),
        HEADING,
    ),
    real(
        "plant.objects[].velocity.vx",
        Dim::Speed,
        Closed(-1.0),
        Closed(1.0),
        SPEED,
    ),
    real(
        "plant.objects[].velocity.vy",
        Dim::Speed,
        Closed(-1.0),
        Closed(1.0),
        SPEED,
    ),
    real(
        "plant.objects[].velocity.omega",
        Dim::AngularRate,
        Closed(-2.0 * PI),
        Closed(2.0 * PI),
        SPIN,
    ),
    real(
        "plant.objects[].cups[].position[]",
        Dim::Length,
        Closed(-1.0),
        Closed(1.0),
        "a cup on the object, in its frame; the cup must also lie on the table",
    ),
    real(
        "plant.faults[].start",
        Dim::Time,
        Closed(0.0),
        Closed(MAX_DURATION),
        RUN_TIME,
    ),
    real(
        "plant.faults[].end",
        Dim::Time,
        Open(0.0),
        Closed(MAX_DURATION),
        "a time in the run, after `start`",
    ),
    whole(
        "plant.faults[].fault.thruster",
        0.0,
        (fsw::hw::THRUSTER_COUNT - 1) as f64,
        "a jet's index in valve-bit order",
    ),
    whole(
        "plant.faults[].fault.joint",
        0.0,
        (fsw::hw::JOINT_COUNT - 1) as f64,
        "a joint's index: arm 0 shoulder, arm 0 elbow, arm 1 shoulder, arm 1 elbow",
    ),
    whole(
        "plant.faults[].fault.gripper",
        0.0,
        (fsw::hw::GRIPPER_COUNT - 1) as f64,
        "a gripper's index",
    ),
    real(
        "plant.faults[].fault.mass_flow",
        Dim::MassFlow,
        Closed(0.0),
        Closed(10.0),
        "a leak from the tank",
    ),
    real(
        "plant.faults[].fault.efficiency",
        Dim::Ratio,
        Closed(0.0),
        Closed(1.0),
        "a jet giving at most its rated thrust",
    ),
    real(
        "plant.faults[].fault.drop",
        Dim::Voltage,
        Closed(0.0),
        Closed(50.0),
        "the battery's lost voltage",
    ),
];

/// The README's table of `table`'s ranges (Markdown).
pub fn markdown(table: &[FieldRange]) -> String {
    let mut s = String::from("| field | unit | range | why |\n|---|---|---|---|\n");
    for f in table {
        let unit = match f.quantity {
            Quantity::Real(Dim::Ratio) => "1",
            Quantity::Real(d) => d.si(),
            Quantity::Whole => "whole number",
            Quantity::KindUnit => "the kind's",
        };
        let range = f.text_in("");
        s.push_str(&format!(
            "| `{}` | {unit} | {range} | {} |\n",
            f.path, f.why
        ));
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ends_are_open_or_closed_and_nan_is_never_admitted() {
        let r = find(ROBOT, "thrusters[3].thrust").unwrap();
        assert!(!r.admits(0.0));
        assert!(r.admits(100.0));
        assert!(!r.admits(100.000_001));
        assert!(!r.admits(f64::NAN));
        assert!(!r.admits(f64::INFINITY));
        let bits = find(ROBOT, "gas.adc_bits").unwrap();
        assert!(bits.admits(2.0) && bits.admits(16.0));
        assert!(!bits.admits(12.5) && !bits.admits(17.0) && !bits.admits(1.0));
    }

    #[test]
    fn reasons_give_the_value_the_range_and_why() {
        let e = check(ROBOT, "sensors.vision.latency", 1e11).unwrap_err();
        assert_eq!(e.0, "sensors.vision.latency");
        assert_eq!(
            e.1,
            "1e11 s is outside the field's range: must be 0 to 0.25 s (the estimator matches a \
             late packet to its own past, of which it keeps 64 fast cycles (256 ms))"
        );
        let e = check(ROBOT, "base.mass", f64::NAN).unwrap_err();
        assert!(e.1.starts_with("NaN is not a number: must be more than 0, at most 1000 kg"));
        let e = check(ROBOT, "arms[1].elbow.dac_bits", 12.5).unwrap_err();
        assert!(
            e.1.starts_with("12.5 is not a whole number: must be 2 to 16"),
            "{}",
            e.1
        );
        let e = check(SCENARIO_PLANT, "plant.initial.base.theta", 1e300).unwrap_err();
        assert!(e.1.contains("must be ±2π rad"), "{}", e.1);
        let e = check(ROBOT, "gas.full_pressure", 2e9).unwrap_err();
        assert!(e.1.contains("at most 1e9 Pa"), "{}", e.1);
        let e = check(ROBOT, "base.no_such", 1.0).unwrap_err();
        assert!(e.1.contains("no declared range"));
    }

    #[test]
    fn every_path_is_declared_once() {
        for table in [ROBOT, SCENARIO_PLANT] {
            let mut paths: Vec<&str> = table.iter().map(|f| f.path).collect();
            let n = paths.len();
            paths.sort_unstable();
            paths.dedup();
            assert_eq!(paths.len(), n, "a path declared twice");
            for f in table {
                assert!(f.low.value() < f.high.value(), "{}", f.path);
            }
        }
    }

    #[test]
    fn patterns_drop_the_indices() {
        assert_eq!(
            pattern("thrusters[3].position[1]"),
            "thrusters[].position[]"
        );
        assert_eq!(
            pattern("plant.objects[12].cups[0].position[0]"),
            "plant.objects[].cups[].position[]"
        );
    }
}
