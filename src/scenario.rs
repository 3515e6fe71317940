//! Scenario files (`assets/scenarios/*.toml`): what a run starts from, the ground commands it
//! sends and when, and the pass/fail criteria it is judged by.
//!
//! ```toml
//! name = "station-keep"
//! description = "Base held by the thrusters while both tips circle."
//! duration = 30.0            # s
//! epoch = 2026-01-01T00:00:00Z  # the log's time zero (optional; this is the default)
//!
//! [plant.initial]            # plant::Scenario: table, initial, objects, faults
//! base = { x = 0.1, y = -0.2, theta = 0.3 }
//! joint_angles = [-0.2, -1.2, 0.2, 1.2]
//!
//! [[timeline]]               # one ground command per entry, at `at` s
//! at = 0.2
//! set_mode = "idle"
//!
//! [[timeline]]
//! at = 0.5
//! hold_here = true           # station point := the base pose the FSW reports
//!
//! [[criteria]]
//! kind = "base_position_error"
//! from = 5.0                 # s; `to` defaults to the end of the run
//! max = 0.005                # m
//! ```
//!
//! Quantities follow [`plant::units`]: a bare number is SI, `"5 mm"` or `"0.5 deg"` name a unit.
//! A file that does not parse or does not make sense gets a [`ScenarioError`] naming the file,
//! the field (dotted, with array indices) and the reason.
//!
//! # Timeline entries
//!
//! Each entry has `at` and one action: `hold_here = true`, or a command of the flight
//! software's dictionary ([`fsw::cmd::SPECS`]) by its name, with its arguments as the
//! dictionary declares them:
//!
//! | arguments | written as |
//! |---|---|
//! | none | `clear_faults = true` |
//! | one | its value, `set_mode = "idle"`, `set_squeeze = "2 N"` (or a table naming it) |
//! | several | a table naming each, `move_object = { dx = "5 cm", dy = 0, dtheta = "0.1 rad", duration = "6 s" }` |
//!
//! A real number is in the argument's unit, bare or with any unit of its dimension; a mode or a
//! parameter is its name (`set_param = { param = "TipKp", value = 400 }`, the value in the
//! parameter's unit); a gripper index is a whole number, a flag a boolean. Every argument is
//! range-checked at load exactly as the flight software will check it on the link, and the
//! error names the argument's field, its value and the range.
//!
//! # Uploading ahead
//!
//! With `upload = "ahead"` in `[ground_link]` the ground sends the timeline's commands at the
//! start as PUS 11,4 inserts ([`fsw::timetag`]), each released on board at its `at`; a
//! `hold_here` entry, which needs the estimate of its moment, still goes live at its time. At
//! load, every command must come due later than the link's latency plus a slow cycle
//! ([`AHEAD_LEAD`]) and the commands must fit the on-board schedule
//! ([`fsw::timetag::SCHEDULE_CAPACITY`]); the error names the entry's `at` or `ground_link.upload`.

use std::path::{Path, PathBuf};

use fsw::cmd::{ArgError, ArgKind, ArgSpec, ArgValue, Command, CommandSpec, Reject, SPECS};
use fsw::events::EventId;
use fsw::modes::Mode;
use fsw::params::{ParamId, Params, SPECS as SPECS_PARAMS};
use plant::Scenario;
use plant::units;
use serde::{Deserialize, Deserializer};

pub mod ranges;

/// The shipped scenario files, embedded so that the binary runs from any directory:
/// (name, file text). The first is the default.
pub const BUILTIN: &[(&str, &str)] = &[
    (
        "station-keep",
        include_str!("../assets/scenarios/station-keep.toml"),
    ),
    (
        "free-float-track",
        include_str!("../assets/scenarios/free-float-track.toml"),
    ),
    ("slew", include_str!("../assets/scenarios/slew.toml")),
    (
        "grasp-one",
        include_str!("../assets/scenarios/grasp-one.toml"),
    ),
    (
        "grasp-one-of-two",
        include_str!("../assets/scenarios/grasp-one-of-two.toml"),
    ),
    (
        "two-arm-carry",
        include_str!("../assets/scenarios/two-arm-carry.toml"),
    ),
    ("capture", include_str!("../assets/scenarios/capture.toml")),
    (
        "valve-stuck-open",
        include_str!("../assets/scenarios/valve-stuck-open.toml"),
    ),
    (
        "valve-stuck-shut",
        include_str!("../assets/scenarios/valve-stuck-shut.toml"),
    ),
    (
        "vision-dropout",
        include_str!("../assets/scenarios/vision-dropout.toml"),
    ),
    ("gas-out", include_str!("../assets/scenarios/gas-out.toml")),
    (
        "brown-out",
        include_str!("../assets/scenarios/brown-out.toml"),
    ),
    (
        "rvdt-stuck",
        include_str!("../assets/scenarios/rvdt-stuck.toml"),
    ),
    (
        "thruster-weak",
        include_str!("../assets/scenarios/thruster-weak.toml"),
    ),
    (
        "motor-dead",
        include_str!("../assets/scenarios/motor-dead.toml"),
    ),
    (
        "gripper-miss",
        include_str!("../assets/scenarios/gripper-miss.toml"),
    ),
    (
        "link-loss",
        include_str!("../assets/scenarios/link-loss.toml"),
    ),
    (
        "lossy-link",
        include_str!("../assets/scenarios/lossy-link.toml"),
    ),
    (
        "scheduled-timeline",
        include_str!("../assets/scenarios/scheduled-timeline.toml"),
    ),
];

/// The scenario run when none is named.
pub const DEFAULT_SCENARIO: &str = "station-keep";

/// A problem with a scenario file: which file, which field, and why.
#[derive(Clone, Debug, PartialEq)]
pub struct ScenarioError {
    /// The file (or the built-in scenario's name).
    pub file: String,
    /// Dotted path of the offending field, e.g. `timeline[2].set_mode`; empty if not known.
    pub field: String,
    /// What is wrong.
    pub reason: String,
}

impl core::fmt::Display for ScenarioError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        if self.field.is_empty() {
            write!(f, "{}: {}", self.file, self.reason)
        } else {
            write!(f, "{}: field `{}`: {}", self.file, self.field, self.reason)
        }
    }
}

impl std::error::Error for ScenarioError {}

/// Optional overrides of the controller's fixed settings ([`fsw::gnc::GncConfig`]).
#[derive(Clone, Copy, Debug, Default, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ControlOverrides {
    /// Radius of the tip circles (m).
    #[serde(default, deserialize_with = "opt_m")]
    pub circle_radius: Option<f64>,
    /// Period of one revolution of the tip circles (s).
    #[serde(default, deserialize_with = "opt_s")]
    pub circle_period: Option<f64>,
    /// Time over which the circles' angular rate ramps up (s).
    #[serde(default, deserialize_with = "opt_s")]
    pub circle_ramp: Option<f64>,
    /// Duration of the centre-of-mass slew (s).
    #[serde(default, deserialize_with = "opt_s")]
    pub slew_duration: Option<f64>,
}

/// Faults of the link between the plant and the flight software (`[link]`).
#[derive(Clone, Debug, Default, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LinkFaults {
    /// Windows in which the plant's sensor frames are lost on their way to the flight software.
    #[serde(default)]
    pub dropouts: Vec<Dropout>,
}

/// A window of lost sensor frames: from `start` (inclusive) to `end` (exclusive), in s.
#[derive(Clone, Copy, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Dropout {
    /// First base tick without a frame (s).
    #[serde(deserialize_with = "units::s")]
    pub start: f64,
    /// First base tick with frames again (s).
    #[serde(deserialize_with = "units::s")]
    pub end: f64,
}

/// The radio link between the ground station and the robot ([`crate::ground`]). By default a
/// fast, clean link: 1 Mbit/s each way, no latency, no loss, no bit errors.
#[derive(Clone, Copy, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LinkSpec {
    /// Ground-to-robot bandwidth (bit/s).
    pub uplink_bandwidth: f64,
    /// Robot-to-ground bandwidth (bit/s).
    pub downlink_bandwidth: f64,
    /// One-way latency (s).
    #[serde(deserialize_with = "units::s")]
    pub latency: f64,
    /// Probability that an uplinked packet is lost.
    pub uplink_loss: f64,
    /// Probability that a downlinked packet is lost.
    pub downlink_loss: f64,
    /// Probability that any one bit, either way, is flipped.
    pub bit_error_rate: f64,
    /// The ground resends a telecommand not finally verified after this long (s).
    #[serde(deserialize_with = "units::s")]
    pub resend_timeout: f64,
    /// Resends of one telecommand at most.
    pub max_resends: u32,
    /// Seed of the link's random draws (mixed with the run's seed).
    pub seed: u32,
    /// How the timeline's commands go up: each at its time (`"live"`, the default), or all at
    /// the start as PUS 11,4 inserts the flight software releases at their times (`"ahead"`).
    pub upload: Upload,
    /// What the radio carries: bare space packets (`"packets"`, the default), or TC and TM
    /// transfer frames with COP-1 and SDLS (`"frames"`, [`crate::spacelink`]).
    pub space_link: SpaceLinkMode,
}

/// What the radio carries (`ground_link.space_link`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum SpaceLinkMode {
    /// Bare space packets: no frame, no authentication, no COP-1.
    #[default]
    Packets,
    /// Secured TC and TM transfer frames, COP-1 retransmitting.
    Frames,
}

/// How the ground sends the timeline's commands (`ground_link.upload`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Upload {
    /// Each command at its time.
    #[default]
    Live,
    /// Every command at the start, scheduled on board for its time (PUS 11). A `hold_here`
    /// entry, which needs the estimate of its moment, still goes live at its time.
    Ahead,
}

/// In an upload ahead, the earliest a command may be due: the first slow cycle after the inserts
/// arrive is one period (s) after the link's latency.
pub const AHEAD_LEAD: f64 = 0.1;

impl Default for LinkSpec {
    fn default() -> Self {
        Self {
            uplink_bandwidth: 1e6,
            downlink_bandwidth: 1e6,
            latency: 0.0,
            uplink_loss: 0.0,
            downlink_loss: 0.0,
            bit_error_rate: 0.0,
            resend_timeout: 2.0,
            max_resends: 3,
            seed: 1,
            upload: Upload::Live,
            space_link: SpaceLinkMode::Packets,
        }
    }
}

impl LinkSpec {
    /// Each field against its declared range. Errors: (the key, reason).
    pub fn validate(&self) -> Result<(), (String, String)> {
        for (key, v) in [
            ("uplink_bandwidth", self.uplink_bandwidth),
            ("downlink_bandwidth", self.downlink_bandwidth),
            ("latency", self.latency),
            ("uplink_loss", self.uplink_loss),
            ("downlink_loss", self.downlink_loss),
            ("bit_error_rate", self.bit_error_rate),
            ("resend_timeout", self.resend_timeout),
            ("max_resends", f64::from(self.max_resends)),
        ] {
            range(&format!("ground_link.{key}"), v).map_err(|(_, r)| (key.to_string(), r))?;
        }
        Ok(())
    }

    /// The two channels.
    pub fn channels(&self) -> crate::ground::LinkConfig {
        let one = |bandwidth, loss| crate::ground::ChannelConfig {
            bandwidth,
            latency: self.latency,
            loss,
            bit_error_rate: self.bit_error_rate,
        };
        crate::ground::LinkConfig {
            uplink: one(self.uplink_bandwidth, self.uplink_loss),
            downlink: one(self.downlink_bandwidth, self.downlink_loss),
        }
    }
}

/// What a timeline entry does.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Action {
    /// A ground command as is.
    Command(Command),
    /// Set the station point to the base pose the flight software reports at that moment
    /// (what a ground operator would do: hold here).
    HoldHere,
}

/// A ground action at a time.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TimedAction {
    /// When (s since the start of the run).
    pub at: f64,
    /// What.
    pub action: Action,
}

/// A pass/fail criterion as data: what is measured, over which part of the run, and the bound
/// the measured value is held to. How each kind is judged (its family of evaluation, label,
/// unit and per-sample measure) is declared in one place, `Kind::spec` in the run module.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Criterion {
    /// What is measured, with the kind's own parameters.
    pub kind: Kind,
    /// The part of the run looked at.
    pub window: Window,
    /// What the measured value must stay within, in the kind's unit.
    pub bound: Bound,
}

/// The part of the run a criterion looks at: samples and events at `from` ≤ t ≤ `to` (s), `to`
/// absent meaning the end of the run. A deadline's window opens at its `after` (0 s if the kind
/// has none) and runs to the end, so that a late first time is reported as late; a run total's
/// window is the whole run. A window `until_grasp` closes before the first sample with a gripper
/// engaged, if that comes before `to`: a seated tip is no longer flown to a point.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Window {
    /// Start (s).
    pub from: f64,
    /// End (s); the end of the run if absent.
    pub to: Option<f64>,
    /// Whether the window also closes at the first grasp.
    pub until_grasp: bool,
}

impl Window {
    /// From the start to the end of the run.
    pub const WHOLE_RUN: Window = Window {
        from: 0.0,
        to: None,
        until_grasp: false,
    };

    /// From `from` to `to` (s), `to` absent meaning the end of the run.
    pub const fn span(from: f64, to: Option<f64>) -> Window {
        Window {
            from,
            to,
            until_grasp: false,
        }
    }

    /// Whether time `t` (s) lies in the window, its ends included.
    pub fn contains(&self, t: f64) -> bool {
        t >= self.from && t <= self.to.unwrap_or(f64::INFINITY)
    }
}

/// The bound on a criterion's measured value, in the kind's unit (SI).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Bound {
    /// At most this: a `max`, a deadline's `by`, or 0 for the kinds that tolerate nothing (a
    /// mode left, an event seen, something held).
    AtMost(f64),
    /// At least this: a `min`.
    AtLeast(f64),
}

impl Bound {
    /// The limit itself.
    pub fn limit(self) -> f64 {
        match self {
            Bound::AtMost(v) | Bound::AtLeast(v) => v,
        }
    }

    /// Whether `value` meets the bound (the limit itself does).
    pub fn admits(self, value: f64) -> bool {
        match self {
            Bound::AtMost(max) => value <= max,
            Bound::AtLeast(min) => value >= min,
        }
    }
}

/// What a criterion measures, with the kind's own parameters (`kind = "..."` in the file names
/// the variant in snake case).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Kind {
    /// Distance of the true base from the station point (m).
    BasePositionError,
    /// True base heading error from the station point (rad).
    BaseAttitudeError,
    /// Distance of the system centre of mass (truth) from the station point (m).
    ComError,
    /// Distance between the estimated and the true base position (m).
    EstimateError,
    /// RMS over both arms of the true tip's distance from its desired point (m).
    TipErrorRms,
    /// True tip distance from its desired point, either arm (m).
    TipErrorMax,
    /// Change of the system's linear momentum (truth) from the window's start (N·s).
    LinearMomentumDrift,
    /// Change of the system's central angular momentum (truth) from the window's start (N·m·s).
    AngularMomentumDrift,
    /// The flight software is in `mode` at some time in [`after`, `by`] (s).
    ModeReached {
        /// The mode.
        mode: Mode,
    },
    /// The flight software stays in `mode` over the whole window.
    ModeHeld {
        /// The mode.
        mode: Mode,
    },
    /// The flight software emits `event` at some time in [`after`, `by`] (s).
    EventSeen {
        /// The event, e.g. `thruster_anomaly`.
        event: EventId,
    },
    /// The flight software never emits `event` in the window.
    EventAbsent {
        /// The event.
        event: EventId,
    },
    /// Gas drawn by the jets over the run (plant truth) (kg).
    GasUsed,
    /// At least `count` grippers engaged in cups at some time before `by` (s).
    GrippersEngaged {
        /// How many (1 or 2).
        count: u8,
    },
    /// The plant reports a miss of gripper `gripper` before `by` (s).
    GripperMissed {
        /// Gripper index.
        gripper: usize,
    },
    /// The flight software stops driving gripper `gripper` down (its solenoid bit clears) at
    /// some time in [`after`, `by`] (s): the answer to a miss.
    GripperRetracted {
        /// Gripper index.
        gripper: usize,
    },
    /// Departure of the internal (squeeze) force on a two-arm-held object from `force` (N);
    /// fails where the object is not held by both grippers.
    SqueezeError {
        /// Squeeze expected (N), compressive positive.
        force: f64,
    },
    /// No gripper is engaged anywhere in the window.
    NothingHeld,
    /// Distance between the base's centre and object `object`'s centre of mass (m), held to a
    /// `min`: the robot has backed away from what it let go.
    ObjectClearance {
        /// Object index in `plant.objects`.
        object: usize,
    },
    /// Distance of object `object`'s centre of mass from (x, y) (m).
    ObjectError {
        /// Object index in `plant.objects`.
        object: usize,
        /// Goal x (m).
        x: f64,
        /// Goal y (m).
        y: f64,
    },
    /// Speed of object `object` relative to the robot's centre of mass while a gripper holds it
    /// (m/s); a sample with nothing held fails.
    RelativeSpeed {
        /// Object index.
        object: usize,
    },
    /// Ground commands rejected over the run.
    CommandsRejected,
}

/// The keys that give a criterion's window in its table.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum WindowKeys {
    /// `from` (default 0 s) and `to` (default the end of the run).
    FromTo,
    /// `from` and `to`, and `until_grasp` (default false): the window also closes at the first
    /// grasp. For what is flown only until a gripper seats.
    FromToUntilGrasp,
    /// `after` (default 0 s): where a deadline's search starts.
    After,
    /// None: a deadline counted from the start, or a run total.
    None,
}

/// The key that gives a criterion's bound in its table.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BoundKey {
    /// `max`, required: [`Bound::AtMost`].
    Max,
    /// `min`, required: [`Bound::AtLeast`].
    Min,
    /// `by`, required: the deadline, [`Bound::AtMost`] on the first time.
    By,
    /// None: the kind tolerates nothing, [`Bound::AtMost`] 0.
    Zero,
}

/// The unit of a criterion's measured value and bound (SI), which also says how a bound is
/// written: a quantity with a unit (`"5 mm"`), a bare number, or a count.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Unit {
    /// m.
    Metre,
    /// rad.
    Radian,
    /// m/s.
    MetrePerSecond,
    /// s.
    Second,
    /// kg.
    Kilogram,
    /// N.
    Newton,
    /// N·s, written as a bare number.
    NewtonSecond,
    /// N·m·s, written as a bare number.
    NewtonMetreSecond,
    /// Events counted.
    Events,
    /// Commands counted (no unit shown).
    Commands,
}

impl Unit {
    /// The symbol shown with a measured value.
    pub fn symbol(self) -> &'static str {
        match self {
            Unit::Metre => "m",
            Unit::Radian => "rad",
            Unit::MetrePerSecond => "m/s",
            Unit::Second => "s",
            Unit::Kilogram => "kg",
            Unit::Newton => "N",
            Unit::NewtonSecond => "N·s",
            Unit::NewtonMetreSecond => "N·m·s",
            Unit::Events => "events",
            Unit::Commands => "",
        }
    }

    /// A bound in this unit from the file, in SI.
    fn read(self, value: toml::Value) -> Result<f64, toml::de::Error> {
        match self {
            Unit::Metre => units::m(value),
            Unit::Radian => units::rad(value),
            Unit::MetrePerSecond => units::m_s(value),
            Unit::Second => units::s(value),
            Unit::Kilogram => units::kg(value),
            Unit::Newton => units::n(value),
            Unit::NewtonSecond | Unit::NewtonMetreSecond => f64::deserialize(value),
            Unit::Events | Unit::Commands => u32::deserialize(value).map(f64::from),
        }
    }
}

/// A parsed, checked scenario file.
#[derive(Clone, Debug, PartialEq)]
pub struct ScenarioFile {
    /// Short name, e.g. `station-keep`.
    pub name: String,
    /// What the scenario shows.
    pub description: String,
    /// Run length (s).
    pub duration: f64,
    /// When simulated time zero is, for the log's timestamps (ns since the Unix epoch); the
    /// file's `epoch`, or [`DEFAULT_EPOCH_NS`].
    pub epoch_ns: u64,
    /// What the plant starts from.
    pub plant: Scenario,
    /// Controller settings for this run.
    pub control: ControlOverrides,
    /// Faults of the link to the flight software.
    pub link: LinkFaults,
    /// The radio link between the ground and the robot (`[ground_link]`).
    pub ground_link: LinkSpec,
    /// Ground actions in time order.
    pub timeline: Vec<TimedAction>,
    /// Pass/fail criteria.
    pub criteria: Vec<Criterion>,
    /// Where it came from (file path or `builtin:<name>`), for messages.
    pub source: String,
    /// The file's text, for the log's attachment.
    pub text: String,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawFile {
    name: String,
    description: String,
    #[serde(deserialize_with = "units::s")]
    duration: f64,
    /// A TOML offset date-time, e.g. `2026-01-01T00:00:00Z`.
    #[serde(default)]
    epoch: Option<toml::value::Datetime>,
    #[serde(default)]
    plant: Scenario,
    #[serde(default)]
    control: ControlOverrides,
    #[serde(default)]
    link: LinkFaults,
    #[serde(default)]
    ground_link: LinkSpec,
    /// Timeline entries as tables: `at` and one action key, read against the command
    /// dictionary one by one.
    #[serde(default)]
    timeline: Vec<toml::Table>,
    /// Criteria as tables with a `kind` key, read into [`Criterion`] one by one ([`criterion`])
    /// so that errors name the key inside.
    #[serde(default)]
    criteria: Vec<toml::Table>,
}

fn err(file: &str, field: impl Into<String>, reason: impl Into<String>) -> ScenarioError {
    ScenarioError {
        file: file.to_string(),
        field: field.into(),
        reason: reason.into(),
    }
}

impl ScenarioFile {
    /// Parses and checks scenario TOML; `source` names the file in errors.
    pub fn from_toml_str(text: &str, source: &str) -> Result<Self, ScenarioError> {
        let de = toml::Deserializer::parse(text).map_err(|e| toml_err(text, source, None, &e))?;
        let raw: RawFile = serde_path_to_error::deserialize(de).map_err(|e| {
            let path = e.path().to_string();
            let path = if path == "." { String::new() } else { path };
            toml_err(text, source, Some(&path), e.inner())
        })?;
        let file = Self::check(raw, source, text)?;
        Ok(file)
    }

    /// Reads and parses the file at `path`.
    pub fn from_file(path: &Path) -> Result<Self, ScenarioError> {
        let shown = path.display().to_string();
        let text = plant::spec::read_text(path).map_err(|r| err(&shown, "", r))?;
        Self::from_toml_str(&text, &shown)
    }

    /// A shipped scenario by name.
    pub fn builtin(name: &str) -> Option<Result<Self, ScenarioError>> {
        BUILTIN
            .iter()
            .find(|(n, _)| *n == name)
            .map(|(n, text)| Self::from_toml_str(text, &format!("assets/scenarios/{n}.toml")))
    }

    /// A scenario by shipped name, or by path to a file (anything with a `/` or ending `.toml`).
    pub fn resolve(name_or_path: &str) -> Result<Self, ScenarioError> {
        if let Some(s) = Self::builtin(name_or_path) {
            return s;
        }
        let looks_like_path = name_or_path.contains('/')
            || name_or_path.contains(std::path::MAIN_SEPARATOR)
            || name_or_path.ends_with(".toml");
        let path = PathBuf::from(name_or_path);
        if looks_like_path || path.exists() {
            return Self::from_file(&path);
        }
        let names: Vec<&str> = BUILTIN.iter().map(|(n, _)| *n).collect();
        Err(err(
            name_or_path,
            "",
            format!(
                "no such scenario: expected one of {} or a path to a .toml file",
                names.join(", ")
            ),
        ))
    }

    fn check(raw: RawFile, source: &str, text: &str) -> Result<Self, ScenarioError> {
        check_name(&raw.name).map_err(|r| err(source, "name", r))?;
        range("duration", raw.duration).map_err(|(f, r)| err(source, f, r))?;
        let epoch_ns = match &raw.epoch {
            None => DEFAULT_EPOCH_NS,
            Some(d) => epoch_ns(d).map_err(|r| err(source, "epoch", r))?,
        };
        raw.control
            .validate()
            .map_err(|(f, r)| err(source, format!("control.{f}"), r))?;
        raw.plant
            .validate()
            .map_err(|(f, r)| err(source, format!("plant.{f}"), r))?;
        raw.ground_link
            .validate()
            .map_err(|(f, r)| err(source, format!("ground_link.{f}"), r))?;
        let mut timeline = Vec::with_capacity(raw.timeline.len());
        let mut last = 0.0;
        // The parameters as the flight software will hold them when each entry arrives, so that
        // a range that follows a parameter (the squeeze) is judged as it will be.
        let mut params = Params::new();
        for (i, t) in raw.timeline.iter().enumerate() {
            let field = format!("timeline[{i}]");
            let entry =
                timed(t, &mut params).map_err(|(f, r)| err(source, format!("{field}{f}"), r))?;
            range(&format!("{field}.at"), entry.at).map_err(|(f, r)| err(source, f, r))?;
            if entry.at > raw.duration {
                return Err(err(
                    source,
                    format!("{field}.at"),
                    format!(
                        "{} s is outside the run (0 to {} s)",
                        entry.at, raw.duration
                    ),
                ));
            }
            if entry.at < last {
                return Err(err(
                    source,
                    format!("{field}.at"),
                    format!(
                        "entries must be in time order ({} s after {} s)",
                        entry.at, last
                    ),
                ));
            }
            last = entry.at;
            timeline.push(entry);
        }
        check_upload(&raw.ground_link, &timeline).map_err(|(f, r)| err(source, f, r))?;
        let objects = raw.plant.objects.len();
        let mut criteria = Vec::with_capacity(raw.criteria.len());
        for (i, table) in raw.criteria.into_iter().enumerate() {
            let c =
                criterion(table).map_err(|(f, r)| err(source, format!("criteria[{i}]{f}"), r))?;
            check_criterion(&c, raw.duration, objects)
                .map_err(|(f, r)| err(source, format!("criteria[{i}].{f}"), r))?;
            criteria.push(c);
        }
        for (k, d) in raw.link.dropouts.iter().enumerate() {
            let field = |x: &str| format!("link.dropouts[{k}].{x}");
            for (x, v) in [("start", d.start), ("end", d.end)] {
                range(&format!("link.dropouts[].{x}"), v)
                    .map_err(|(_, r)| err(source, field(x), r))?;
            }
            if d.end <= d.start || d.end > raw.duration {
                return Err(err(
                    source,
                    field("end"),
                    format!(
                        "{} s: must be after `start` ({} s) and at most the run's duration ({} s)",
                        d.end, d.start, raw.duration
                    ),
                ));
            }
        }
        Ok(ScenarioFile {
            name: raw.name,
            description: raw.description,
            duration: raw.duration,
            epoch_ns,
            plant: raw.plant,
            control: raw.control,
            link: raw.link,
            ground_link: raw.ground_link,
            timeline,
            criteria,
            source: source.to_string(),
            text: text.to_string(),
        })
    }
}

/// A timeline uploaded ahead must fit the on-board schedule, and each command must come due
/// after its insert can have arrived. Errors: (field, reason).
fn check_upload(link: &LinkSpec, timeline: &[TimedAction]) -> Result<(), (String, String)> {
    if link.upload != Upload::Ahead {
        return Ok(());
    }
    // To the nanosecond, so that the message reads 0.3 s rather than 0.30000000000000004 s.
    let lead = ((link.latency + AHEAD_LEAD) * 1e9).round() / 1e9;
    let mut scheduled = 0;
    for (i, a) in timeline.iter().enumerate() {
        if let Action::Command(_) = a.action {
            scheduled += 1;
            if a.at <= lead {
                return Err((
                    format!("timeline[{i}].at"),
                    format!(
                        "{} s: with `ground_link.upload = \"ahead\"` a command must come due after \
                         its insert reaches the robot, later than the latency plus a slow cycle \
                         ({lead} s)",
                        a.at
                    ),
                ));
            }
        }
    }
    let cap = fsw::timetag::SCHEDULE_CAPACITY;
    if scheduled > cap {
        return Err((
            "ground_link.upload".into(),
            format!(
                "\"ahead\" schedules the timeline's {scheduled} commands on board, which holds \
                 {cap}: send them live, or fewer"
            ),
        ));
    }
    Ok(())
}

/// The log's time zero unless a scenario says otherwise: 2026-01-01T00:00:00Z (ns since the
/// Unix epoch). Fixed, so that the same seed gives the same log.
pub const DEFAULT_EPOCH_NS: u64 = crate::sim::DEFAULT_EPOCH_NS;

/// A scenario epoch in ns since the Unix epoch: a full offset date-time from 1970 to 2200.
fn epoch_ns(d: &toml::value::Datetime) -> Result<u64, String> {
    let (Some(date), Some(time), Some(offset)) = (d.date, d.time, d.offset) else {
        return Err(format!(
            "{d} is not a full date and time with its offset, e.g. 2026-01-01T00:00:00Z"
        ));
    };
    if !(1970..=2200).contains(&date.year) {
        return Err(format!("{d}: the year must be 1970 to 2200"));
    }
    // Days from 1970-01-01 to the civil date (proleptic Gregorian).
    let (y, m) = if date.month <= 2 {
        (i64::from(date.year) - 1, i64::from(date.month) + 9)
    } else {
        (i64::from(date.year), i64::from(date.month) - 3)
    };
    let era = y.div_euclid(400);
    let yoe = y - era * 400;
    let doy = (153 * m + 2) / 5 + i64::from(date.day) - 1;
    let doe = yoe * 365 + yoe / 4 - yoe / 100 + doy;
    let days = era * 146_097 + doe - 719_468;
    let offset_min = match offset {
        toml::value::Offset::Z => 0,
        toml::value::Offset::Custom { minutes } => i64::from(minutes),
    };
    let secs = days * 86_400
        + i64::from(time.hour) * 3600
        + i64::from(time.minute) * 60
        + i64::from(time.second.unwrap_or(0))
        - offset_min * 60;
    let ns = i128::from(secs) * 1_000_000_000 + i128::from(time.nanosecond.unwrap_or(0));
    u64::try_from(ns).map_err(|_| format!("{d} is before 1970-01-01T00:00:00Z"))
}

/// The longest scenario name: it names the log file.
pub const MAX_NAME_LEN: usize = 64;

/// A scenario's name, which is also the default log file's name (`<name>.mcap`): letters,
/// digits, `-`, `_` and `.`, not starting with `.`, at most [`MAX_NAME_LEN`] characters, so that
/// the log lands in the working directory under that name and nowhere else.
fn check_name(name: &str) -> Result<(), String> {
    if name.is_empty() {
        return Err("must not be empty".into());
    }
    if name.chars().count() > MAX_NAME_LEN {
        return Err(format!(
            "is {} characters long: at most {MAX_NAME_LEN}, since it names the log file",
            name.chars().count()
        ));
    }
    if let Some(c) = name
        .chars()
        .find(|c| !(c.is_ascii_alphanumeric() || matches!(c, '-' | '_' | '.')))
    {
        return Err(format!(
            "{c:?} is not allowed: a name is letters, digits, `-`, `_` and `.`, since it names \
             the log file <name>.mcap in the working directory"
        ));
    }
    if name.starts_with('.') {
        return Err(
            "must not start with `.`: it names the log file <name>.mcap in the working directory"
                .into(),
        );
    }
    Ok(())
}

/// `value` of the scenario field at `path` against its declared range ([`ranges`]). Errors:
/// (path, reason).
fn range(path: &str, value: f64) -> Result<(), (String, String)> {
    ranges::check(path, value)
}

impl ControlOverrides {
    /// Each override against its declared range. Errors: (the key, reason).
    pub fn validate(&self) -> Result<(), (String, String)> {
        for (key, v) in [
            ("circle_radius", self.circle_radius),
            ("circle_period", self.circle_period),
            ("circle_ramp", self.circle_ramp),
            ("slew_duration", self.slew_duration),
        ] {
            if let Some(v) = v {
                range(&format!("control.{key}"), v).map_err(|(_, r)| (key.to_string(), r))?;
            }
        }
        Ok(())
    }
}

/// A key as a path segment: bare when TOML allows it bare, else quoted (`""`, `"a b"`), so that
/// a path never ends in a dot or hides a key.
fn key_segment(k: &str) -> String {
    if !k.is_empty()
        && k.chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-')
    {
        k.to_string()
    } else {
        format!("{k:?}")
    }
}

/// The host-only action: station point := the base pose the flight software reports.
const HOLD_HERE: &str = "hold_here";

/// One timeline entry from its table: `at` and exactly one action, a command of the
/// dictionary by name or `hold_here`. Errors: (path suffix starting with `.`, reason).
fn timed(t: &toml::Table, params: &mut Params) -> Result<TimedAction, (String, String)> {
    let at = match t.get("at") {
        Some(v) => quantity(v, "s").map_err(|r| (".at".to_string(), r))?,
        None => return Err((".at".into(), "missing field `at`".into())),
    };
    let actions: Vec<&String> = t.keys().filter(|k| *k != "at").collect();
    let (key, value) = match actions.as_slice() {
        [k] => (k.as_str(), &t[k.as_str()]),
        [] => {
            return Err((
                "".into(),
                format!("no action: give one of {}", action_names()),
            ));
        }
        many => {
            let keys: Vec<&str> = many.iter().map(|k| k.as_str()).collect();
            return Err((
                "".into(),
                format!("one action per entry, found {}", keys.join(", ")),
            ));
        }
    };
    let here = format!(".{}", key_segment(key));
    let action = if key == HOLD_HERE {
        flag(value).map_err(|r| (here.clone(), r))?;
        Action::HoldHere
    } else {
        let spec = CommandSpec::by_name(key).ok_or_else(|| {
            (
                here.clone(),
                format!("unknown action `{key}`: expected one of {}", action_names()),
            )
        })?;
        let c = command(spec, value).map_err(|(f, r)| (format!("{here}{f}"), r))?;
        c.check(params)
            .map_err(|r| argument_error(&c, value, &here, r, params))?;
        if let Command::SetParam { param, value } = c {
            // Checked against the same bounds just above.
            let _ = params.set(param, value);
        }
        Action::Command(c)
    };
    Ok(TimedAction { at, action })
}

/// Every action a timeline entry may name.
fn action_names() -> String {
    let mut names: Vec<&str> = SPECS.iter().map(|s| s.name).collect();
    names.push(HOLD_HERE);
    names.join(", ")
}

/// `true`, the value of an action without arguments.
fn flag(v: &toml::Value) -> Result<(), String> {
    match v {
        toml::Value::Boolean(true) => Ok(()),
        toml::Value::Boolean(false) => Err("`false` does nothing: leave the entry out".into()),
        _ => Err("takes no arguments: write `true`".into()),
    }
}

/// The command `spec` from its value in the file: `true` without arguments, the value itself
/// for one argument (or a table naming it), else a table of every argument by name. Errors:
/// (path suffix, reason).
fn command(spec: &CommandSpec, v: &toml::Value) -> Result<Command, (String, String)> {
    let mut values = fsw::cmd::ArgValues::new();
    match (spec.args, v) {
        ([], v) => flag(v).map_err(|r| (String::new(), r))?,
        ([a], v) if !v.is_table() => {
            let _ = values.push(argument(a, v, None).map_err(|r| (String::new(), r))?);
        }
        (args, toml::Value::Table(t)) => {
            let names: Vec<&str> = args.iter().map(|a| a.name).collect();
            if let Some(k) = t.keys().find(|k| !names.contains(&k.as_str())) {
                return Err((
                    format!(".{}", key_segment(k)),
                    format!("unknown argument `{k}`: expected {}", names.join(", ")),
                ));
            }
            let mut param = None;
            for a in args {
                let v = t.get(a.name).ok_or_else(|| {
                    (
                        format!(".{}", a.name),
                        format!("missing argument `{}`", a.name),
                    )
                })?;
                let value = argument(a, v, param).map_err(|r| (format!(".{}", a.name), r))?;
                if let ArgValue::Param(p) = value {
                    param = Some(p);
                }
                let _ = values.push(value);
            }
        }
        (args, _) => {
            let names: Vec<String> = args.iter().map(|a| format!("{} = ...", a.name)).collect();
            return Err((
                String::new(),
                format!("takes its arguments as a table: {{ {} }}", names.join(", ")),
            ));
        }
    }
    Command::from_values(spec.opcode, &values)
        .ok_or_else(|| (String::new(), "arguments do not fit the command".into()))
}

/// One argument's value as the file writes it: a real number as a bare SI number or with a
/// unit (`"5 mm"`), a mode or a parameter by name, an index as a whole number, a flag as a
/// boolean. `param` is the command's parameter, whose unit a parameter's value takes.
fn argument(a: &ArgSpec, v: &toml::Value, param: Option<ParamId>) -> Result<ArgValue, String> {
    match a.kind {
        ArgKind::Real { range, .. } => {
            let unit = match range {
                fsw::cmd::Range::OfParam => param.map_or("", |p| p.spec().unit),
                _ => a.unit,
            };
            let x = quantity(v, unit)?;
            // The range applies to the value written, not to the wire's rounding of it (0.05 s
            // would go up as one count of 0.1 s and pass).
            if let fsw::cmd::Range::Fixed { min, max } = range
                && x.is_finite()
                && !(min..=max).contains(&x)
            {
                let sp = if a.unit.is_empty() { "" } else { " " };
                let u = a.unit;
                let shown = if min == -max {
                    format!("±{max}{sp}{u}")
                } else {
                    format!("{min} to {max}{sp}{u}")
                };
                return Err(format!("{x}{sp}{u} is outside the command's range {shown}"));
            }
            Ok(ArgValue::Real(x))
        }
        ArgKind::Mode => {
            let s = v.as_str().ok_or("must be a mode's name")?;
            parse_mode(s).map(ArgValue::Mode)
        }
        ArgKind::Param => {
            let s = v.as_str().ok_or("must be a parameter's name")?;
            ParamId::from_name(s).map(ArgValue::Param).ok_or_else(|| {
                let names: Vec<&str> = SPECS_PARAMS.iter().map(|p| p.name).collect();
                format!(
                    "unknown parameter `{s}`: expected one of {}",
                    names.join(", ")
                )
            })
        }
        ArgKind::Index { count } => match v.as_integer() {
            Some(i) if (0..i64::from(count)).contains(&i) => Ok(ArgValue::Index(i as u8)),
            Some(i) => Err(format!("{i} is outside 0 to {}", count.saturating_sub(1))),
            None => Err("must be a whole number".into()),
        },
        ArgKind::Flag => v
            .as_bool()
            .map(ArgValue::Flag)
            .ok_or_else(|| "must be true or false".into()),
    }
}

/// A quantity in `unit` (SI): a number, or a string `"<number> <unit>"` in any unit of its
/// dimension ([`plant::units`]), or in `unit` itself when the dimension has no name there.
fn quantity(v: &toml::Value, unit: &str) -> Result<f64, String> {
    let dim = dimension(unit);
    match v {
        toml::Value::Float(x) => Ok(*x),
        toml::Value::Integer(i) => Ok(*i as f64),
        toml::Value::String(s) => match dim {
            Some(d) => d.parse(s),
            None => {
                let text = s.trim();
                let number = text.strip_suffix(unit).unwrap_or(text).trim();
                number
                    .parse()
                    .map_err(|_| format!("`{text}` is not a number in {unit}"))
            }
        },
        _ => Err(match dim {
            Some(d) => format!(
                "must be a number in {} or a string \"<number> <unit>\"",
                d.si()
            ),
            None => format!("must be a number in {unit}"),
        }),
    }
}

/// The [`units::Dim`] of a dictionary unit, when the unit files know it.
fn dimension(unit: &str) -> Option<units::Dim> {
    use units::Dim;
    Some(match unit {
        "m" => Dim::Length,
        "s" => Dim::Time,
        "rad" => Dim::Angle,
        "N" => Dim::Force,
        "N*m" => Dim::Torque,
        "Pa" => Dim::Pressure,
        "m/s^2" => Dim::Acceleration,
        "V" => Dim::Voltage,
        _ => return None,
    })
}

/// An argument the flight software would refuse, at its field, with its value and range.
fn argument_error(
    c: &Command,
    v: &toml::Value,
    here: &str,
    r: Reject,
    params: &Params,
) -> (String, String) {
    let Reject::BadArgument { arg, why } = r else {
        return (
            here.to_string(),
            format!("the flight software would reject it: {r}"),
        );
    };
    let Some(spec) = arg.spec() else {
        return (
            here.to_string(),
            format!("the flight software would reject it: {r}"),
        );
    };
    // A lone argument written as the entry's value sits at the entry's key.
    let field = if v.is_table() {
        format!("{here}.{}", spec.name)
    } else {
        here.to_string()
    };
    let value = c.values().get(usize::from(arg.index)).copied();
    let unit = match (spec.kind, c) {
        (
            ArgKind::Real {
                range: fsw::cmd::Range::OfParam,
                ..
            },
            Command::SetParam { param, .. },
        ) => param.spec().unit,
        _ => spec.unit,
    };
    let reason = match (why, value) {
        (ArgError::NotFinite, _) => "must be a finite number".to_string(),
        (ArgError::OutOfRange, Some(v)) => {
            let shown = if unit.is_empty() {
                v.to_string()
            } else {
                format!("{v} {unit}")
            };
            match (spec.kind, c) {
                (
                    ArgKind::Real {
                        range: fsw::cmd::Range::OfParam,
                        ..
                    },
                    Command::SetParam { param, .. },
                ) => format!(
                    "{shown} is outside the bounds of {param}, {} to {} {unit}",
                    param.spec().min,
                    param.spec().max
                ),
                (
                    ArgKind::Real {
                        range: fsw::cmd::Range::UpToParam { max, .. },
                        ..
                    },
                    _,
                ) => format!(
                    "{shown} is outside the command's range {} ({max} is {} {unit} by then)",
                    spec.range_text().map_or(String::new(), |t| t.to_string()),
                    params.get(max)
                ),
                _ => match spec.range_text() {
                    Some(range) => format!("{shown} is outside the command's range {range}"),
                    None => format!("{shown} is outside the command's range"),
                },
            }
        }
        _ => format!("the flight software would reject it: {r}"),
    };
    (field, reason)
}

/// A criterion table's error: (path suffix starting with `.`, reason).
type FieldError = (String, String);

/// Reads a kind's own parameters from its table.
type ReadKind = fn(&mut Fields) -> Result<Kind, FieldError>;

/// The kinds as written (`kind = "..."`), each with the reader of its own parameters. Its
/// window and bound keys and its unit come from the kind's spec ([`Kind::spec`]), so they are
/// read the same way for every kind.
const KINDS: &[(&str, ReadKind)] = &[
    ("base_position_error", |_| Ok(Kind::BasePositionError)),
    ("base_attitude_error", |_| Ok(Kind::BaseAttitudeError)),
    ("com_error", |_| Ok(Kind::ComError)),
    ("estimate_error", |_| Ok(Kind::EstimateError)),
    ("tip_error_rms", |_| Ok(Kind::TipErrorRms)),
    ("tip_error_max", |_| Ok(Kind::TipErrorMax)),
    ("linear_momentum_drift", |_| Ok(Kind::LinearMomentumDrift)),
    ("angular_momentum_drift", |_| Ok(Kind::AngularMomentumDrift)),
    ("mode_reached", |f| {
        Ok(Kind::ModeReached {
            mode: f.required("mode", mode)?,
        })
    }),
    ("mode_held", |f| {
        Ok(Kind::ModeHeld {
            mode: f.required("mode", mode)?,
        })
    }),
    ("event_seen", |f| {
        Ok(Kind::EventSeen {
            event: f.required("event", event_id)?,
        })
    }),
    ("event_absent", |f| {
        Ok(Kind::EventAbsent {
            event: f.required("event", event_id)?,
        })
    }),
    ("gas_used", |_| Ok(Kind::GasUsed)),
    ("grippers_engaged", |f| {
        Ok(Kind::GrippersEngaged {
            count: f.required("count", u8::deserialize)?,
        })
    }),
    ("gripper_missed", |f| {
        Ok(Kind::GripperMissed {
            gripper: f.required("gripper", usize::deserialize)?,
        })
    }),
    ("gripper_retracted", |f| {
        Ok(Kind::GripperRetracted {
            gripper: f.required("gripper", usize::deserialize)?,
        })
    }),
    ("squeeze_error", |f| {
        Ok(Kind::SqueezeError {
            force: f.required("force", units::n)?,
        })
    }),
    ("nothing_held", |_| Ok(Kind::NothingHeld)),
    ("object_clearance", |f| {
        Ok(Kind::ObjectClearance {
            object: f.required("object", usize::deserialize)?,
        })
    }),
    ("object_error", |f| {
        Ok(Kind::ObjectError {
            object: f.required("object", usize::deserialize)?,
            x: f.required("x", units::m)?,
            y: f.required("y", units::m)?,
        })
    }),
    ("relative_speed", |f| {
        Ok(Kind::RelativeSpeed {
            object: f.required("object", usize::deserialize)?,
        })
    }),
    ("commands_rejected", |_| Ok(Kind::CommandsRejected)),
];

/// A criterion's table, read key by key. Each read takes its key out of the table, so that the
/// keys left at the end are the ones the kind does not know, and remembers it, so that the
/// message for such a key lists the kind's keys in the order they are read.
struct Fields {
    table: toml::Table,
    keys: Vec<&'static str>,
}

impl Fields {
    fn optional<T>(
        &mut self,
        key: &'static str,
        read: impl FnOnce(toml::Value) -> Result<T, toml::de::Error>,
    ) -> Result<Option<T>, FieldError> {
        self.keys.push(key);
        self.table
            .remove(key)
            .map(|v| read(v).map_err(|e| (format!(".{key}"), e.message().trim().to_string())))
            .transpose()
    }

    fn required<T>(
        &mut self,
        key: &'static str,
        read: impl FnOnce(toml::Value) -> Result<T, toml::de::Error>,
    ) -> Result<T, FieldError> {
        self.optional(key, read)?
            .ok_or_else(|| (format!(".{key}"), format!("missing field `{key}`")))
    }

    /// Refuses a key the kind did not read.
    fn finish(self) -> Result<(), FieldError> {
        let Some(unknown) = self.table.keys().next() else {
            return Ok(());
        };
        let quoted: Vec<String> = self.keys.iter().map(|k| format!("`{k}`")).collect();
        let expected = match quoted.as_slice() {
            [] => "there are no fields".to_string(),
            [one] => format!("expected {one}"),
            [a, b] => format!("expected {a} or {b}"),
            all => format!("expected one of {}", all.join(", ")),
        };
        Err((
            format!(".{}", key_segment(unknown)),
            format!("unknown field `{unknown}`, {expected}"),
        ))
    }
}

/// One criterion from its table: `kind` names the kind; its parameters, then the window and
/// bound keys its spec gives, are read; any other key is refused.
fn criterion(mut table: toml::Table) -> Result<Criterion, FieldError> {
    let name = match table.remove("kind") {
        Some(toml::Value::String(k)) => k,
        Some(_) => return Err((".kind".into(), "must be a string".into())),
        None => return Err((".kind".into(), "missing field `kind`".into())),
    };
    let Some((_, read_kind)) = KINDS.iter().find(|(n, _)| *n == name) else {
        let names: Vec<&str> = KINDS.iter().map(|(n, _)| *n).collect();
        return Err((
            ".kind".into(),
            format!(
                "unknown kind `{name}`: expected one of {}",
                names.join(", ")
            ),
        ));
    };
    let mut fields = Fields {
        table,
        keys: Vec::new(),
    };
    let kind = read_kind(&mut fields)?;
    let spec = kind.spec();
    let window = match spec.window {
        WindowKeys::FromTo | WindowKeys::FromToUntilGrasp => Window {
            from: fields.optional("from", units::s)?.unwrap_or(0.0),
            to: fields.optional("to", units::s)?,
            until_grasp: spec.window == WindowKeys::FromToUntilGrasp
                && fields
                    .optional("until_grasp", bool::deserialize)?
                    .unwrap_or(false),
        },
        WindowKeys::After => Window::span(fields.optional("after", units::s)?.unwrap_or(0.0), None),
        WindowKeys::None => Window::WHOLE_RUN,
    };
    let limit = |fields: &mut Fields, key| fields.required(key, |v| spec.unit.read(v));
    let bound = match spec.bound {
        BoundKey::Max => Bound::AtMost(limit(&mut fields, "max")?),
        BoundKey::Min => Bound::AtLeast(limit(&mut fields, "min")?),
        BoundKey::By => Bound::AtMost(limit(&mut fields, "by")?),
        BoundKey::Zero => Bound::AtMost(0.0),
    };
    fields.finish()?;
    Ok(Criterion {
        kind,
        window,
        bound,
    })
}

fn check_window(from: f64, to: Option<f64>, duration: f64) -> Result<(), (String, String)> {
    if !(from.is_finite() && from >= 0.0 && from < duration) {
        return Err((
            "from".into(),
            format!("{from} s is outside the run (0 to {duration} s)"),
        ));
    }
    if let Some(to) = to
        && !(to > from && to <= duration)
    {
        return Err((
            "to".into(),
            format!("{to} s must be after `from` ({from} s) and within the run ({duration} s)"),
        ));
    }
    Ok(())
}

/// A criterion's `key` against its declared range. Errors: (key, reason).
fn criterion_range(key: &str, v: f64) -> Result<(), (String, String)> {
    range(&format!("criteria[].{key}"), v).map_err(|(_, r)| (key.to_string(), r))
}

fn check_deadline(after: f64, by: f64, duration: f64) -> Result<(), (String, String)> {
    if !(by.is_finite() && by > 0.0 && by <= duration) {
        return Err((
            "by".into(),
            format!("{by} s is outside the run (0 to {duration} s)"),
        ));
    }
    if !(after.is_finite() && after >= 0.0 && after < by) {
        return Err(("after".into(), format!("{after} s must be before `by`")));
    }
    Ok(())
}

/// The kind's parameters against the robot and the scenario's objects, then the window and the
/// bound against the run. Errors: (field, reason).
fn check_criterion(c: &Criterion, duration: f64, objects: usize) -> Result<(), (String, String)> {
    match c.kind {
        Kind::SqueezeError { force } => criterion_range("force", force)?,
        Kind::ObjectError { x, y, .. } => {
            criterion_range("x", x)?;
            criterion_range("y", y)?;
        }
        _ => {}
    }
    let spec = c.kind.spec();
    match spec.window {
        WindowKeys::FromTo | WindowKeys::FromToUntilGrasp => {
            criterion_range("from", c.window.from)?;
            if let Some(to) = c.window.to {
                criterion_range("to", to)?;
            }
        }
        WindowKeys::After => criterion_range("after", c.window.from)?,
        WindowKeys::None => {}
    }
    match spec.bound {
        BoundKey::Max => criterion_range("max", c.bound.limit())?,
        BoundKey::Min => criterion_range("min", c.bound.limit())?,
        BoundKey::By => criterion_range("by", c.bound.limit())?,
        BoundKey::Zero => {}
    }
    match c.kind {
        Kind::GrippersEngaged { count } => criterion_range("count", f64::from(count))?,
        Kind::GripperMissed { gripper } | Kind::GripperRetracted { gripper } => {
            criterion_range("gripper", gripper as f64)?
        }
        Kind::ObjectClearance { object }
        | Kind::ObjectError { object, .. }
        | Kind::RelativeSpeed { object }
            if object >= objects =>
        {
            return Err((
                "object".into(),
                format!("object {object} does not exist: the scenario has {objects} objects"),
            ));
        }
        _ => {}
    }
    if matches!(
        spec.window,
        WindowKeys::FromTo | WindowKeys::FromToUntilGrasp
    ) {
        check_window(c.window.from, c.window.to, duration)?;
    }
    match spec.bound {
        BoundKey::By => check_deadline(c.window.from, c.bound.limit(), duration),
        _ => Ok(()),
    }
}

/// A TOML error as a [`ScenarioError`]: `path` is the serde path of a value's error, `None` for
/// a syntax error, whose field is the key the error points at.
fn toml_err(text: &str, file: &str, path: Option<&str>, e: &toml::de::Error) -> ScenarioError {
    let mut msg = plant::spec::toml_reason(e.message());
    let mut field = path.unwrap_or_default().to_string();
    if let Some(span) = e.span() {
        msg = format!("{msg} (line {})", plant::spec::line_at(text, span.start));
        // A syntax error (a duplicate key, nesting too deep) has no serde path: take the key
        // the error points at.
        if path.is_none() {
            field = plant::spec::field_at(text, span.start);
        }
    }
    // A missing or unknown key is reported at its table: name the key in the path.
    if let Some(name) = backticked(&msg)
        && (msg.starts_with("missing field") || msg.starts_with("unknown field"))
        && !field.ends_with(name)
    {
        field = if field.is_empty() {
            name.to_string()
        } else {
            format!("{field}.{name}")
        };
    }
    err(file, plant::spec::toml_path(&field), msg)
}

fn backticked(msg: &str) -> Option<&str> {
    let a = msg.find('`')?;
    let b = msg[a + 1..].find('`')?;
    Some(&msg[a + 1..a + 1 + b])
}

/// The scenario-file name of a mode, from the modes' names: `station_keep`, `two_arm_carry`, ...
pub fn mode_name(m: Mode) -> &'static str {
    m.name()
}

/// The scenario-file name of an event, from the event dictionary (`thruster_anomaly`).
pub fn event_name(e: EventId) -> String {
    e.name().to_string()
}

fn parse_mode(s: &str) -> Result<Mode, String> {
    Mode::ALL
        .iter()
        .copied()
        .find(|m| mode_name(*m) == s)
        .ok_or_else(|| {
            let names: Vec<&str> = Mode::ALL.iter().map(|m| mode_name(*m)).collect();
            format!("unknown mode `{s}`: expected one of {}", names.join(", "))
        })
}

fn mode<'de, D: Deserializer<'de>>(d: D) -> Result<Mode, D::Error> {
    let s = String::deserialize(d)?;
    parse_mode(&s).map_err(serde::de::Error::custom)
}

fn event_id<'de, D: Deserializer<'de>>(d: D) -> Result<EventId, D::Error> {
    let s = String::deserialize(d)?;
    EventId::ALL
        .iter()
        .copied()
        .find(|e| event_name(*e) == s)
        .ok_or_else(|| {
            let names: Vec<String> = EventId::ALL.iter().map(|e| event_name(*e)).collect();
            serde::de::Error::custom(format!(
                "unknown event `{s}`: expected one of {}",
                names.join(", ")
            ))
        })
}

fn opt_s<'de, D: Deserializer<'de>>(d: D) -> Result<Option<f64>, D::Error> {
    units::s(d).map(Some)
}

fn opt_m<'de, D: Deserializer<'de>>(d: D) -> Result<Option<f64>, D::Error> {
    units::m(d).map(Some)
}

#[cfg(test)]
mod tests {
    use super::*;

    const MINIMAL: &str = "name = \"x\"\ndescription = \"d\"\nduration = 2.0\n";

    fn parse(extra: &str) -> Result<ScenarioFile, ScenarioError> {
        ScenarioFile::from_toml_str(&format!("{MINIMAL}{extra}"), "bad.toml")
    }

    #[test]
    fn every_builtin_parses() {
        for (name, _) in BUILTIN {
            let s = ScenarioFile::builtin(name).unwrap().unwrap();
            assert_eq!(&s.name, name);
            assert!(!s.criteria.is_empty(), "{name} has no criteria");
        }
    }

    #[test]
    fn errors_name_file_field_and_reason() {
        let e = parse("[[timeline]]\nat = 1.0\nset_mode = \"warp\"\n").unwrap_err();
        assert_eq!(e.file, "bad.toml");
        assert_eq!(e.field, "timeline[0].set_mode", "{e}");
        assert!(e.reason.contains("unknown mode `warp`"), "{e}");

        let e = parse("[[timeline]]\nat = 5.0\nnoop = true\n").unwrap_err();
        assert_eq!(e.field, "timeline[0].at", "{e}");

        let e = parse("[[timeline]]\nat = 1.0\nnoop = true\nclear_faults = true\n").unwrap_err();
        assert_eq!(e.field, "timeline[0]", "{e}");
        assert!(e.reason.contains("one action per entry"), "{e}");

        let e = parse("[[criteria]]\nkind = \"tip_error_rms\"\nmax = \"3 kg\"\n").unwrap_err();
        assert_eq!(e.field, "criteria[0].max", "{e}");
        assert!(e.reason.contains("not a length"), "{e}");

        let e = parse("[[criteria]]\nkind = \"tip_error_rms\"\n").unwrap_err();
        assert_eq!(e.field, "criteria[0].max", "{e}");

        let e = parse("[[criteria]]\nkind = \"warp_speed\"\nmax = 1\n").unwrap_err();
        assert_eq!(e.field, "criteria[0].kind", "{e}");
        assert!(
            e.reason.contains("unknown kind `warp_speed`") && e.reason.contains("tip_error_rms"),
            "{e}"
        );

        let e = parse("[[criteria]]\nkind = \"event_seen\"\nevent = \"explosion\"\nby = 1\n")
            .unwrap_err();
        assert_eq!(e.field, "criteria[0].event", "{e}");
        assert!(e.reason.contains("thruster_anomaly"), "{e}");

        let e = parse("[[criteria]]\nkind = \"object_error\"\nobject = 0\nx = 0\ny = 0\nmax = 1\n")
            .unwrap_err();
        assert_eq!(e.field, "criteria[0].object", "{e}");

        let e = parse("[plant.initial]\njoint_angles = [0.0, 0.0]\n").unwrap_err();
        assert_eq!(e.field, "plant.initial.joint_angles", "{e}");

        let e = parse("[plant]\nbogus = 1\n").unwrap_err();
        assert_eq!(e.field, "plant.bogus", "{e}");

        let e = parse("[[timeline]]\nat = 1.0\nset_param = { param = \"Kp\", value = 1 }\n")
            .unwrap_err();
        assert_eq!(e.field, "timeline[0].set_param.param", "{e}");
        assert!(e.reason.contains("unknown parameter `Kp`"), "{e}");
        assert!(e.reason.contains("TipKp"), "{e}");

        let e = parse("[[timeline]]\nat = 1.0\nwarp = true\n").unwrap_err();
        assert_eq!(e.field, "timeline[0].warp", "{e}");
        assert!(e.reason.contains("unknown action `warp`"), "{e}");
        assert!(e.reason.contains("set_station_point") && e.reason.contains("hold_here"));

        let e = parse("[[timeline]]\nat = 1.0\nnoop = false\n").unwrap_err();
        assert_eq!(e.field, "timeline[0].noop", "{e}");
        assert!(e.reason.contains("does nothing"), "{e}");

        let e = parse("[[timeline]]\nnoop = true\n").unwrap_err();
        assert_eq!(e.field, "timeline[0].at", "{e}");

        let e =
            parse("[[timeline]]\nat = 1.0\ngripper = { index = 2, extend = true }\n").unwrap_err();
        assert_eq!(e.field, "timeline[0].gripper.index", "{e}");
        assert!(e.reason.contains("0 to 1"), "{e}");

        let e = parse("[[timeline]]\nat = 1.0\ngripper = 1\n").unwrap_err();
        assert_eq!(e.field, "timeline[0].gripper", "{e}");
        assert!(e.reason.contains("index = ..., extend = ..."), "{e}");

        let e = parse("[[timeline]]\nat = 1.0\nset_squeeze = \"6 N\"\n").unwrap_err();
        assert_eq!(e.field, "timeline[0].set_squeeze", "{e}");
        assert!(
            e.reason.contains("6 N is outside") && e.reason.contains("SqueezeMax"),
            "{e}"
        );
        // A SqueezeMax set earlier in the timeline widens the squeeze's range at load.
        let ok = parse(
            "[[timeline]]\nat = 0.5\nset_param = { param = \"SqueezeMax\", value = \"8 N\" }\n\
             [[timeline]]\nat = 1.0\nset_squeeze = { force = \"6 N\" }\n",
        );
        assert!(ok.is_ok(), "{ok:?}");

        let e = parse("[[timeline]]\nat = 1.0\nset_param = { param = \"TipKp\", value = 3000 }\n")
            .unwrap_err();
        assert_eq!(e.field, "timeline[0].set_param.value", "{e}");
        assert!(
            e.reason
                .contains("3000 1/s^2 is outside the bounds of TipKp, 0 to 2500"),
            "{e}"
        );

        let e = ScenarioFile::from_toml_str("name = \"x\"\n", "short.toml").unwrap_err();
        assert_eq!(e.field, "description", "{e}");

        let e = ScenarioFile::from_toml_str("name = [\n", "broken.toml").unwrap_err();
        assert_eq!(e.file, "broken.toml");
        assert!(e.reason.contains("line"), "{e}");
    }

    /// The kind's name in a file. Exhaustive, so that a new kind cannot be left out of the test
    /// below.
    fn file_name(k: Kind) -> &'static str {
        match k {
            Kind::BasePositionError => "base_position_error",
            Kind::BaseAttitudeError => "base_attitude_error",
            Kind::ComError => "com_error",
            Kind::EstimateError => "estimate_error",
            Kind::TipErrorRms => "tip_error_rms",
            Kind::TipErrorMax => "tip_error_max",
            Kind::LinearMomentumDrift => "linear_momentum_drift",
            Kind::AngularMomentumDrift => "angular_momentum_drift",
            Kind::ModeReached { .. } => "mode_reached",
            Kind::ModeHeld { .. } => "mode_held",
            Kind::EventSeen { .. } => "event_seen",
            Kind::EventAbsent { .. } => "event_absent",
            Kind::GasUsed => "gas_used",
            Kind::GrippersEngaged { .. } => "grippers_engaged",
            Kind::GripperMissed { .. } => "gripper_missed",
            Kind::GripperRetracted { .. } => "gripper_retracted",
            Kind::SqueezeError { .. } => "squeeze_error",
            Kind::NothingHeld => "nothing_held",
            Kind::ObjectClearance { .. } => "object_clearance",
            Kind::ObjectError { .. } => "object_error",
            Kind::RelativeSpeed { .. } => "relative_speed",
            Kind::CommandsRejected => "commands_rejected",
        }
    }

    /// One criterion table (with one object in the plant) parsed, or its error.
    fn one(table: &str) -> Result<Criterion, ScenarioError> {
        parse(&format!(
            "[[plant.objects]]\nname = \"bar\"\nmass = 1.0\ninertia = 0.01\nradius = 0.05\n\
             [[criteria]]\n{table}\n"
        ))
        .map(|s| s.criteria[0])
    }

    #[test]
    fn each_kind_reads_its_parameters_window_and_bound() {
        let cases: &[(&str, Criterion)] = &[
            (
                "kind = \"base_position_error\"\nfrom = 0.5\nto = \"1500 ms\"\nmax = \"5 mm\"",
                Criterion {
                    kind: Kind::BasePositionError,
                    window: Window::span(0.5, Some(1.5)),
                    bound: Bound::AtMost(0.005),
                },
            ),
            (
                "kind = \"base_attitude_error\"\nmax = \"0.5 deg\"",
                Criterion {
                    kind: Kind::BaseAttitudeError,
                    window: Window::WHOLE_RUN,
                    bound: Bound::AtMost(0.5_f64.to_radians()),
                },
            ),
            (
                "kind = \"angular_momentum_drift\"\nfrom = 1\nmax = 1e-4",
                Criterion {
                    kind: Kind::AngularMomentumDrift,
                    window: Window::span(1.0, None),
                    bound: Bound::AtMost(1e-4),
                },
            ),
            (
                // A deadline: the window opens at `after`, the bound is `by`.
                "kind = \"mode_reached\"\nmode = \"slew\"\nafter = 0.5\nby = 1.0",
                Criterion {
                    kind: Kind::ModeReached { mode: Mode::Slew },
                    window: Window::span(0.5, None),
                    bound: Bound::AtMost(1.0),
                },
            ),
            (
                "kind = \"grippers_engaged\"\ncount = 2\nby = 1.5",
                Criterion {
                    kind: Kind::GrippersEngaged { count: 2 },
                    window: Window::WHOLE_RUN,
                    bound: Bound::AtMost(1.5),
                },
            ),
            (
                // Nothing tolerated: the bound is 0.
                "kind = \"event_absent\"\nevent = \"thruster_anomaly\"\nto = 1",
                Criterion {
                    kind: Kind::EventAbsent {
                        event: EventId::ThrusterAnomaly,
                    },
                    window: Window::span(0.0, Some(1.0)),
                    bound: Bound::AtMost(0.0),
                },
            ),
            (
                "kind = \"object_clearance\"\nobject = 0\nmin = \"94 cm\"",
                Criterion {
                    kind: Kind::ObjectClearance { object: 0 },
                    window: Window::WHOLE_RUN,
                    bound: Bound::AtLeast(0.94),
                },
            ),
            (
                "kind = \"object_error\"\nobject = 0\nx = \"90 cm\"\ny = -0.1\nmax = \"5 mm\"",
                Criterion {
                    kind: Kind::ObjectError {
                        object: 0,
                        x: 0.9,
                        y: -0.1,
                    },
                    window: Window::WHOLE_RUN,
                    bound: Bound::AtMost(0.005),
                },
            ),
            (
                "kind = \"squeeze_error\"\nforce = \"2000 mN\"\nmax = \"0.25 N\"",
                Criterion {
                    kind: Kind::SqueezeError { force: 2.0 },
                    window: Window::WHOLE_RUN,
                    bound: Bound::AtMost(0.25),
                },
            ),
            (
                "kind = \"gas_used\"\nmax = \"50 g\"",
                Criterion {
                    kind: Kind::GasUsed,
                    window: Window::WHOLE_RUN,
                    bound: Bound::AtMost(0.05),
                },
            ),
            (
                "kind = \"commands_rejected\"\nmax = 3",
                Criterion {
                    kind: Kind::CommandsRejected,
                    window: Window::WHOLE_RUN,
                    bound: Bound::AtMost(3.0),
                },
            ),
        ];
        for (table, want) in cases {
            let got = one(table).unwrap_or_else(|e| panic!("{table}: {e}"));
            assert_eq!(got.kind, want.kind, "{table}");
            assert_eq!(got.window, want.window, "{table}");
            match (got.bound, want.bound) {
                (Bound::AtMost(a), Bound::AtMost(b)) | (Bound::AtLeast(a), Bound::AtLeast(b)) => {
                    assert!((a - b).abs() <= 1e-12 * b.abs(), "{table}: {a} vs {b}")
                }
                (g, w) => panic!("{table}: bound {g:?}, expected {w:?}"),
            }
        }
    }

    #[test]
    fn every_kind_is_named_once_and_reads_back_as_itself() {
        let mut names: Vec<&str> = KINDS.iter().map(|(n, _)| *n).collect();
        for (name, read) in KINDS {
            // Every parameter present and valid, so that the kind's own reader succeeds.
            let mut table: toml::Table = toml::from_str(
                "mode = \"idle\"\nevent = \"heartbeat\"\ncount = 1\ngripper = 0\n\
                 force = 2.0\nobject = 0\nx = 0.0\ny = 0.0\n",
            )
            .unwrap();
            table.insert("kind".into(), toml::Value::String((*name).into()));
            let mut fields = Fields {
                table,
                keys: Vec::new(),
            };
            let kind = read(&mut fields).unwrap();
            assert_eq!(file_name(kind), *name);
        }
        names.sort_unstable();
        let before = names.len();
        names.dedup();
        assert_eq!(names.len(), before, "a kind named twice");
    }

    #[test]
    fn criterion_errors_name_the_key_and_say_what_it_takes() {
        let e = one("kind = \"tip_error_rms\"\nmax = 1\nbogus = 2").unwrap_err();
        assert_eq!(e.field, "criteria[0].bogus", "{e}");
        assert_eq!(
            e.reason,
            "unknown field `bogus`, expected one of `from`, `to`, `until_grasp`, `max`"
        );
        let c = one("kind = \"tip_error_max\"\nto = 1\nuntil_grasp = true\nmax = 1").unwrap();
        assert_eq!(
            c.window,
            Window {
                until_grasp: true,
                ..Window::span(0.0, Some(1.0))
            }
        );
        let e = one("kind = \"tip_error_rms\"\nuntil_grasp = 1\nmax = 1").unwrap_err();
        assert_eq!(e.field, "criteria[0].until_grasp", "{e}");
        assert!(e.reason.contains("bool"), "{e}");
        // Only what is flown until a grasp takes the key.
        let e = one("kind = \"base_position_error\"\nuntil_grasp = true\nmax = 1").unwrap_err();
        assert_eq!(e.field, "criteria[0].until_grasp", "{e}");
        // A key of another kind: a mode is held with no bound, a total has no window.
        let e = one("kind = \"mode_held\"\nmode = \"idle\"\nmax = 1").unwrap_err();
        assert_eq!(e.field, "criteria[0].max", "{e}");
        assert_eq!(
            e.reason,
            "unknown field `max`, expected one of `mode`, `from`, `to`"
        );
        let e = one("kind = \"gas_used\"\nmax = 1\nfrom = 1").unwrap_err();
        assert_eq!(
            (e.field.as_str(), e.reason.as_str()),
            ("criteria[0].from", "unknown field `from`, expected `max`")
        );
        let e = one("kind = \"nothing_held\"\nafter = 1").unwrap_err();
        assert_eq!(e.reason, "unknown field `after`, expected `from` or `to`");

        let e = one("kind = \"mode_reached\"\nmode = \"idle\"").unwrap_err();
        assert_eq!(
            (e.field.as_str(), e.reason.as_str()),
            ("criteria[0].by", "missing field `by`")
        );
        let e = one("kind = \"object_error\"\nobject = 0\ny = 0\nmax = 1").unwrap_err();
        assert_eq!(
            (e.field.as_str(), e.reason.as_str()),
            ("criteria[0].x", "missing field `x`")
        );
        let e = one("kind = \"gas_used\"\nmax = \"5 parsecs\"").unwrap_err();
        assert_eq!(e.field, "criteria[0].max", "{e}");
        assert!(e.reason.contains("unit `parsecs` is not a mass"), "{e}");
        let e = one("kind = \"relative_speed\"\nobject = 0\nmax = \"5 mm\"").unwrap_err();
        assert!(e.reason.contains("not a speed"), "{e}");
        let e = one("kind = \"commands_rejected\"\nmax = 0.5").unwrap_err();
        assert_eq!(e.field, "criteria[0].max", "{e}");
        assert!(e.reason.contains("expected u32"), "{e}");
        let e = one("kind = \"linear_momentum_drift\"\nmax = \"1 N·s\"").unwrap_err();
        assert!(e.reason.contains("expected f64"), "{e}");
        let e = one("kind = \"kind\"").unwrap_err();
        assert_eq!(e.field, "criteria[0].kind", "{e}");
        let e = one("kind = 3\nmax = 1").unwrap_err();
        assert_eq!(
            (e.field.as_str(), e.reason.as_str()),
            ("criteria[0].kind", "must be a string")
        );
    }

    #[test]
    fn criteria_are_checked_against_the_run_and_the_robot() {
        let check = |table: &str| {
            let e = one(table).unwrap_err();
            (e.field, e.reason)
        };
        let (field, reason) = check("kind = \"tip_error_rms\"\nfrom = 1.5\nto = 1\nmax = 1");
        assert_eq!(field, "criteria[0].to");
        assert!(reason.contains("must be after `from` (1.5 s)"), "{reason}");
        let (field, _) = check("kind = \"base_position_error\"\nfrom = 2\nmax = 1");
        assert_eq!(field, "criteria[0].from");
        let (field, reason) = check("kind = \"base_position_error\"\nmax = -1");
        assert_eq!(field, "criteria[0].max");
        assert!(reason.contains("must be 0 to 1e6"), "{reason}");
        let (field, _) = check("kind = \"object_clearance\"\nobject = 0\nmin = nan");
        assert_eq!(field, "criteria[0].min");
        let (field, _) = check("kind = \"event_seen\"\nevent = \"gas_low\"\nby = 3");
        assert_eq!(field, "criteria[0].by");
        let (field, reason) = check("kind = \"gripper_retracted\"\ngripper = 0\nafter = 1\nby = 1");
        assert_eq!(field, "criteria[0].after");
        assert!(reason.contains("before `by`"), "{reason}");
        let (field, _) = check("kind = \"gripper_missed\"\ngripper = 2\nby = 1");
        assert_eq!(field, "criteria[0].gripper");
        let (field, _) = check("kind = \"grippers_engaged\"\ncount = 3\nby = 1");
        assert_eq!(field, "criteria[0].count");
        let (field, reason) = check("kind = \"relative_speed\"\nobject = 1\nmax = 1");
        assert_eq!(field, "criteria[0].object");
        assert!(reason.contains("the scenario has 1 objects"), "{reason}");
    }

    #[test]
    fn move_object_parses_with_units_and_is_range_checked() {
        let s = parse(
            "[[timeline]]\nat = 1.0\nmove_object = { dx = \"5 cm\", dy = \"0 m\", \
             dtheta = \"0.1 rad\", duration = \"6 s\" }\n",
        )
        .unwrap();
        assert_eq!(
            s.timeline,
            [TimedAction {
                at: 1.0,
                action: Action::Command(Command::MoveObject {
                    dx: 0.05,
                    dy: 0.0,
                    dtheta: 0.1,
                    duration: 6.0,
                }),
            }]
        );
        // The limits themselves, in other units, pass.
        let ok = "[[timeline]]\nat = 1.0\nmove_object = { dx = \"-150 mm\", dy = 0, \
                  dtheta = \"-500 mrad\", duration = \"1 min\" }\n";
        assert!(parse(ok).is_ok(), "{:?}", parse(ok));

        let bad = |value: &str| {
            parse(&format!(
                "[[timeline]]\nat = 0.5\nnoop = true\n\
                 [[timeline]]\nat = 1.0\nmove_object = {{ {value} }}\n"
            ))
            .unwrap_err()
        };
        // A value the wire would round into the range is refused as written.
        let e = parse(
            "[[timeline]]\nat = 1.0\nhk_interval = { structure = 1, interval = \"50 ms\" }\n",
        )
        .unwrap_err();
        assert_eq!(e.field, "timeline[0].hk_interval.interval", "{e}");
        assert_eq!(
            e.reason, "0.05 s is outside the command's range 0.1 to 60 s",
            "{e}"
        );
        let ok = "[[timeline]]\nat = 1.0\nhk_interval = { structure = 1, interval = \"100 ms\" }\n";
        assert!(parse(ok).is_ok(), "{:?}", parse(ok));
        let e = bad("dx = \"1 m\", dy = 0, dtheta = 0, duration = \"5 s\"");
        assert_eq!(e.field, "timeline[1].move_object.dx", "{e}");
        assert_eq!(e.file, "bad.toml");
        assert_eq!(
            e.reason, "1 m is outside the command's range ±0.15 m",
            "{e}"
        );
        let e = bad("dx = 0, dy = -0.2, dtheta = 0, duration = 5");
        assert_eq!(e.field, "timeline[1].move_object.dy", "{e}");
        assert!(e.reason.contains("-0.2 m"), "{e}");
        let e = bad("dx = 0, dy = 0, dtheta = \"90 deg\", duration = 5");
        assert_eq!(e.field, "timeline[1].move_object.dtheta", "{e}");
        assert!(e.reason.contains("±0.5 rad"), "{e}");
        let e = bad("dx = 0.01, dy = 0, dtheta = 0, duration = \"0 s\"");
        assert_eq!(e.field, "timeline[1].move_object.duration", "{e}");
        assert!(
            e.reason.contains("0 s is outside") && e.reason.contains("1 to 60 s"),
            "{e}"
        );
        let e = bad("dx = nan, dy = 0, dtheta = 0, duration = 5");
        assert_eq!(e.field, "timeline[1].move_object.dx", "{e}");
        assert!(e.reason.contains("finite"), "{e}");
        let e = bad("dx = \"3 kg\", dy = 0, dtheta = 0, duration = 5");
        assert_eq!(e.field, "timeline[1].move_object.dx", "{e}");
        assert!(e.reason.contains("not a length"), "{e}");
        let e = bad("dx = 0.01, dy = 0, dtheta = 0");
        assert_eq!(e.field, "timeline[1].move_object.duration", "{e}");
        assert!(e.reason.contains("missing argument `duration`"), "{e}");
        let e = bad("dz = 0.01, duration = 5");
        assert_eq!(e.field, "timeline[1].move_object.dz", "{e}");
        assert!(
            e.reason.contains("expected dx, dy, dtheta, duration"),
            "{e}"
        );

        let e = parse("[[timeline]]\nat = 1.0\n").unwrap_err();
        assert!(e.reason.contains("move_object"), "{e}");
    }

    /// Every command of the dictionary, written as a scenario writes it, parses to the command.
    #[test]
    fn timeline_with_every_command_kind() {
        let s = parse(
            "[[timeline]]\nat = 0.1\nnoop = true\n\
             [[timeline]]\nat = 0.2\nset_mode = \"idle\"\n\
             [[timeline]]\nat = 0.3\nset_param = { param = \"GasLowPressure\", value = \"4 bar\" }\n\
             [[timeline]]\nat = 0.4\nset_station_point = { x = \"70 cm\", y = 0.5, theta = \"-10 deg\" }\n\
             [[timeline]]\nat = 0.5\ngripper = { index = 1, extend = true }\n\
             [[timeline]]\nat = 0.6\nset_squeeze = \"2000 mN\"\n\
             [[timeline]]\nat = 0.7\nclear_faults = true\n\
             [[timeline]]\nat = 0.8\nreset_stats = true\n\
             [[timeline]]\nat = 0.81\nhk_enable = 2\n\
             [[timeline]]\nat = 0.82\nhk_disable = { structure = 0 }\n\
             [[timeline]]\nat = 0.83\nhk_interval = { structure = 1, interval = \"500 ms\" }\n\
             [[timeline]]\nat = 0.84\nreport_param = \"TorqueLimit\"\n\
             [[timeline]]\nat = 0.85\ntime_report_rate = 3\n\
             [[timeline]]\nat = 0.9\nmove_object = { dx = \"5 cm\", dy = \"-3 cm\", dtheta = \"0.1 rad\", duration = \"6 s\" }\n\
             [[timeline]]\nat = 1.0\nhold_here = true\n\
             [[timeline]]\nat = 1.1\nset_mode = { mode = \"station_keep\" }\n",
        )
        .unwrap();
        let got: Vec<Action> = s.timeline.iter().map(|t| t.action).collect();
        let want = [
            Action::Command(Command::NoOp {}),
            Action::Command(Command::SetMode { mode: Mode::Idle }),
            Action::Command(Command::SetParam {
                param: ParamId::GasLowPressure,
                value: 4e5,
            }),
            Action::Command(Command::SetStationPoint {
                x: 0.7,
                y: 0.5,
                theta: -10f64.to_radians(),
            }),
            Action::Command(Command::Gripper {
                index: 1,
                extend: true,
            }),
            Action::Command(Command::SetSqueeze { force: 2.0 }),
            Action::Command(Command::ClearFaults {}),
            Action::Command(Command::ResetStats {}),
            Action::Command(Command::HkEnable { structure: 2 }),
            Action::Command(Command::HkDisable { structure: 0 }),
            Action::Command(Command::HkInterval {
                structure: 1,
                interval: 0.5,
            }),
            Action::Command(Command::ReportParam {
                param: ParamId::TorqueLimit,
            }),
            Action::Command(Command::TimeReportRate { exponent: 3 }),
            Action::Command(Command::MoveObject {
                dx: 0.05,
                dy: -0.03,
                dtheta: 0.1,
                duration: 6.0,
            }),
            Action::HoldHere,
            Action::Command(Command::SetMode {
                mode: Mode::StationKeep,
            }),
        ];
        assert_eq!(got.len(), want.len());
        for (g, w) in got.iter().zip(&want) {
            match (g, w) {
                (Action::Command(g), Action::Command(w)) => {
                    assert_eq!(g.opcode(), w.opcode());
                    for (a, b) in g.values().iter().zip(w.values().iter()) {
                        match (a, b) {
                            (ArgValue::Real(a), ArgValue::Real(b)) => {
                                assert!((a - b).abs() < 1e-12, "{g:?} vs {w:?}")
                            }
                            _ => assert_eq!(a, b),
                        }
                    }
                }
                _ => assert_eq!(g, w),
            }
        }
        // Every command of the dictionary is in that timeline.
        for spec in SPECS {
            assert!(
                got.iter()
                    .any(|a| matches!(a, Action::Command(c) if c.opcode() == spec.opcode)),
                "{}",
                spec.name
            );
        }
    }

    #[test]
    fn a_name_is_refused_unless_it_makes_a_log_file_in_the_working_directory() {
        let named = |name: &str| {
            ScenarioFile::from_toml_str(
                &format!("name = {name:?}\ndescription = \"d\"\nduration = 2.0\n"),
                "n.toml",
            )
        };
        for bad in ["../escape", "a/b", "a\0b", ".hidden", "", "two words"] {
            let e = named(bad).unwrap_err();
            assert_eq!(e.field, "name", "{bad:?}: {e}");
        }
        let e = named(&"x".repeat(5000)).unwrap_err();
        assert!(e.reason.contains("5000 characters long"), "{e}");
        for good in ["station-keep", "run_2.v1", "A9"] {
            assert!(named(good).is_ok(), "{good}");
        }
    }

    #[test]
    fn control_overrides_are_range_checked_at_load() {
        for (line, field) in [
            ("circle_radius = nan", "control.circle_radius"),
            ("circle_period = 0", "control.circle_period"),
            ("slew_duration = nan", "control.slew_duration"),
            ("slew_duration = 0", "control.slew_duration"),
            ("slew_duration = -15", "control.slew_duration"),
            ("circle_ramp = 1e300", "control.circle_ramp"),
        ] {
            let e = parse(&format!("[control]\n{line}\n")).unwrap_err();
            assert_eq!(e.field, field, "{line}: {e}");
            assert!(e.reason.contains("must be"), "{line}: {e}");
        }
        assert!(parse("[control]\nslew_duration = \"15 s\"\ncircle_radius = \"5 cm\"\n").is_ok());
    }

    #[test]
    fn a_duration_past_the_longest_run_is_refused() {
        let e = ScenarioFile::from_toml_str(
            "name = \"x\"\ndescription = \"d\"\nduration = 1e12\n",
            "long.toml",
        )
        .unwrap_err();
        assert_eq!(e.field, "duration", "{e}");
        assert!(e.reason.contains("at most 3600 s"), "{e}");
    }

    #[test]
    fn syntax_errors_name_the_key_they_point_at() {
        let e = parse("[control]\nslew_duration = 10\nslew_duration = 12\n").unwrap_err();
        assert_eq!(e.field, "control.slew_duration", "{e}");
        assert!(
            e.reason.contains("duplicate key") && e.reason.contains("once"),
            "{e}"
        );
        let deep = format!("[control]\nx = {}1{}\n", "[".repeat(300), "]".repeat(300));
        let e = parse(&deep).unwrap_err();
        assert_eq!(e.field, "control.x", "{e}");
        assert!(
            e.reason.contains("deeper than the TOML reader's limit"),
            "{e}"
        );
    }

    #[test]
    fn odd_keys_are_quoted_in_paths_never_left_as_a_trailing_dot() {
        let e = parse("[[criteria]]\nkind = \"gas_used\"\nmax = 1\n\"\" = 2\n").unwrap_err();
        assert_eq!(e.field, "criteria[0].\"\"", "{e}");
        let e = parse("[[timeline]]\nat = 1\n\"a b\" = true\n").unwrap_err();
        assert_eq!(e.field, "timeline[0].\"a b\"", "{e}");
    }

    #[test]
    fn plant_fields_are_named_under_plant() {
        let e = parse("[plant.initial]\nbase = { x = nan }\n").unwrap_err();
        assert_eq!(e.field, "plant.initial.base.x", "{e}");
        let e = parse("[plant.initial]\nbase_velocity = { vx = 1e300 }\n").unwrap_err();
        assert_eq!(e.field, "plant.initial.base_velocity.vx", "{e}");
        let e = parse("[plant.initial]\njoint_angles = [-0.2, -1.2, 0.2, 1.2, 99]\n").unwrap_err();
        assert_eq!(e.field, "plant.initial.joint_angles", "{e}");
        let e = parse("[plant.table]\nwidth = 1e300\n").unwrap_err();
        assert_eq!(e.field, "plant.table.width", "{e}");
    }

    #[test]
    fn unknown_scenario_lists_the_shipped_ones() {
        let e = ScenarioFile::resolve("no-such").unwrap_err();
        assert!(e.reason.contains("station-keep"), "{e}");
        let e = ScenarioFile::resolve("missing/dir/x.toml").unwrap_err();
        assert!(e.reason.contains("cannot read"), "{e}");
    }

    #[test]
    fn epoch_is_a_full_offset_date_time() {
        assert_eq!(parse("").unwrap().epoch_ns, DEFAULT_EPOCH_NS);
        let at = |text: &str| parse(text).map(|f| f.epoch_ns);
        // Python's datetime agrees: 2026-01-01 is 1767225600 s, 2000-03-01T11:30Z 951910200 s,
        // 2024-02-29T23:59:59Z 1709251199 s.
        assert_eq!(
            at("epoch = 2026-01-01T00:00:00Z\n").unwrap(),
            DEFAULT_EPOCH_NS
        );
        assert_eq!(
            at("epoch = 2000-03-01T12:30:00+01:00\n").unwrap(),
            951_910_200_000_000_000
        );
        assert_eq!(
            at("epoch = 2024-02-29T23:59:59.25Z\n").unwrap(),
            1_709_251_199_250_000_000
        );
        for bad in [
            "epoch = 2026-01-01\n",
            "epoch = 2026-01-01T00:00:00\n",
            "epoch = 1969-12-31T23:00:00Z\n",
            "epoch = 2300-01-01T00:00:00Z\n",
        ] {
            let e = at(bad).unwrap_err();
            assert_eq!(
                (e.file.as_str(), e.field.as_str()),
                ("bad.toml", "epoch"),
                "{bad}"
            );
        }
        assert!(at("epoch = \"yesterday\"\n").is_err());
    }
}
