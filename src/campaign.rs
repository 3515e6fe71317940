//! Monte Carlo campaigns: one scenario flown many times, each run with its own seed and its own
//! draw of dispersed values, judged by the scenario's criteria and summed up.
//!
//! A campaign file (`assets/campaigns/*.toml`) names a scenario, a number of runs, a master seed
//! and its dispersions. Each dispersion acts on numeric fields of the robot file (`robot.…`) or
//! of the scenario's plant and control tables (`scenario.plant.…`, `scenario.control.…`), by
//! their path as written in the file (`robot.arms[1].upper.mass`; `[]` for every element), and
//! goes `to` the plant (the real robot and world), the flight software's `model` (what it
//! believes: rigid-body model, thruster layout, valve timings, the object it is told of), or
//! `both` with one draw. Dispersing the model alone is model error.
//!
//! ```toml
//! [[dispersions]]
//! to = "model"
//! field = "robot.arms[].upper.mass"     # each arm's its own draw (`shared = true`: one)
//! op = "multiply"                       # multiply | add | set
//! normal = { mean = 1.0, sigma = 0.0167, truncate = 3.0 }   # or uniform = { min, max },
//!                                       # value = 2.0, polar = { min, max } (see below)
//! ```
//!
//! `op` says what the draw does to the field's value: multiply it (the draw is a pure number),
//! add to it, or replace it (the draw in the field's unit: a bare SI number or `"2 cm/s"`).
//! `polar` draws a vector for two fields (`fields = [x, y]`): its length uniform in
//! [min, max], its direction uniform over the circle. Dispersions apply in file order, each to
//! the value the ones before it left.
//!
//! Every drawn value goes through the loaders' own range checks (a draw outside a field's
//! declared range refuses the campaign, naming the run, the dispersion and the field). Runs
//! are drawn as they are flown, so that a million runs start at once in flat memory; a shard's
//! first run is drawn before any flies, so that a campaign whose draws are all refused stops at
//! once.
//!
//! Seeds: run `i` (from 0) has seed [`run_seed`]`(master, i)`, the (i+1)-th output of
//! SplitMix64 started at the master seed; it seeds both the plant's sensor noise and the
//! run's draws (a SplitMix64 stream from the run seed xor [`DRAW_STREAM`]), so a run's seed and
//! the campaign file give back the run alone, whatever the number of runs or shards.

pub mod journal;
pub mod report;
pub mod summary;

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};

use plant::RobotSpec;
use plant::ranges::{self, Quantity};
use plant::units::Dim;
use serde::{Deserialize, Serialize};

use crate::logging::RunLog;
use crate::run::{Run, RunOptions};
use crate::scenario::{BUILTIN, ScenarioFile};
use summary::{RunRow, row_from_report};

/// A problem with a campaign: which file, which field, and why.
#[derive(Clone, Debug, PartialEq)]
pub struct CampaignError {
    /// Whether results or logs could not be written (else the input is at fault): the
    /// program's exit status 3 rather than 2.
    pub write: bool,
    /// The campaign file.
    pub file: String,
    /// Dotted path of the offending field, e.g. `dispersions[2].normal.sigma`; empty if none.
    pub field: String,
    /// What is wrong.
    pub reason: String,
}

impl core::fmt::Display for CampaignError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        if self.field.is_empty() {
            write!(f, "{}: {}", self.file, self.reason)
        } else {
            write!(f, "{}: field `{}`: {}", self.file, self.field, self.reason)
        }
    }
}

impl std::error::Error for CampaignError {}

/// Xored into a run's seed to start its stream of draws, so that the draws are not the plant
/// noise's seed fed to another generator.
pub const DRAW_STREAM: u64 = 0x6469_7370_6572_7365; // "disperse"

pub use crate::splitmix::mix64;
use crate::splitmix::{GAMMA, SplitMix64};

/// The seed of run `index` (from 0): the (index+1)-th output of SplitMix64 started at `master`.
pub fn run_seed(master: u64, index: u64) -> u64 {
    mix64(master.wrapping_add(GAMMA.wrapping_mul(index.wrapping_add(1))))
}

/// A run's stream of draws: SplitMix64, uniform and normal variates.
struct Draws(SplitMix64);

impl Draws {
    fn new(seed: u64) -> Self {
        Draws(SplitMix64(seed ^ DRAW_STREAM))
    }

    fn next_u64(&mut self) -> u64 {
        self.0.next_u64()
    }

    /// Uniform on (0, 1): 53 bits, offset by half a step so neither end is drawn.
    fn unit(&mut self) -> f64 {
        ((self.next_u64() >> 11) as f64 + 0.5) * (1.0 / (1u64 << 53) as f64)
    }

    /// A standard normal variate (Box–Muller, one of the pair).
    fn standard(&mut self) -> f64 {
        let r = (-2.0 * self.unit().ln()).sqrt();
        r * (core::f64::consts::TAU * self.unit()).cos()
    }
}

/// Which copy of the files a dispersion changes.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize)]
#[serde(try_from = "String")]
pub enum Side {
    /// The simulated robot and world.
    Plant,
    /// The flight software's model of them.
    Model,
    /// Both, with the same draw.
    Both,
}

impl TryFrom<String> for Side {
    type Error = String;
    fn try_from(s: String) -> Result<Self, String> {
        match s.as_str() {
            "plant" => Ok(Side::Plant),
            "model" => Ok(Side::Model),
            "both" => Ok(Side::Both),
            other => Err(format!("`{other}`: expected plant, model or both")),
        }
    }
}

impl Side {
    fn name(self) -> &'static str {
        match self {
            Side::Plant => "plant",
            Side::Model => "model",
            Side::Both => "both",
        }
    }
}

/// What a draw does to a field's value.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize)]
#[serde(try_from = "String")]
pub enum Op {
    /// value × draw.
    Multiply,
    /// value + draw.
    Add,
    /// draw.
    Set,
}

impl TryFrom<String> for Op {
    type Error = String;
    fn try_from(s: String) -> Result<Self, String> {
        match s.as_str() {
            "multiply" => Ok(Op::Multiply),
            "add" => Ok(Op::Add),
            "set" => Ok(Op::Set),
            other => Err(format!("`{other}`: expected multiply, add or set")),
        }
    }
}

impl Op {
    fn name(self) -> &'static str {
        match self {
            Op::Multiply => "multiply",
            Op::Add => "add",
            Op::Set => "set",
        }
    }
}

/// The distribution a dispersion draws from (parameters in SI, or pure numbers for
/// [`Op::Multiply`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Distribution {
    /// Normal, redrawn while beyond `truncate` standard deviations from the mean (if given).
    Normal {
        /// Mean.
        mean: f64,
        /// Standard deviation.
        sigma: f64,
        /// Truncation, in standard deviations.
        truncate: Option<f64>,
    },
    /// Uniform on [min, max].
    Uniform {
        /// Lower end.
        min: f64,
        /// Upper end.
        max: f64,
    },
    /// Always this value.
    Value(f64),
    /// A 2-vector of length uniform on [min, max] in a direction uniform over the circle.
    Polar {
        /// Shortest length.
        min: f64,
        /// Longest length.
        max: f64,
    },
}

/// Which file a field lives in.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Root {
    Robot,
    Scenario,
}

/// One step of a field's path: a key, then optionally an array index.
#[derive(Clone, Debug, PartialEq)]
struct Step {
    key: String,
    index: Option<usize>,
}

/// A numeric field a dispersion acts on, its indices resolved.
#[derive(Clone, Debug, PartialEq)]
struct Target {
    root: Root,
    steps: Vec<Step>,
    /// As the campaign writes it: `robot.arms[0].upper.mass`.
    path: String,
    dim: Dim,
}

/// One `[[dispersions]]` entry, checked.
#[derive(Clone, Debug, PartialEq)]
pub struct Dispersion {
    side: Side,
    op: Op,
    distribution: Distribution,
    shared: bool,
    targets: Vec<Target>,
    /// The field as written, `[]` and all: a shared draw's name in the summary.
    written: String,
}

/// The files a campaign reads, by name and text: what a campaign directory keeps so that its
/// runs can be merged and replayed anywhere.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Inputs {
    /// The campaign file's path as given.
    pub campaign_source: String,
    /// Its text.
    pub campaign_text: String,
    /// The scenario's source (`assets/scenarios/capture.toml` for a shipped one).
    pub scenario_source: String,
    /// Its text.
    pub scenario_text: String,
    /// The robot file's source.
    pub robot_source: String,
    /// Its text.
    pub robot_text: String,
}

impl Inputs {
    /// Reads the campaign file at `path` and the scenario and robot files it names (a shipped
    /// scenario by name, other files relative to the campaign file).
    pub fn read(path: &Path) -> Result<Inputs, CampaignError> {
        let shown = path.display().to_string();
        let bad = |field: &str, reason: String| CampaignError {
            write: false,
            file: shown.clone(),
            field: field.into(),
            reason,
        };
        let text = plant::spec::read_text(path).map_err(|r| bad("", r))?;
        let raw = raw_campaign(&text, &shown)?;
        let dir = path.parent().map(Path::to_path_buf).unwrap_or_default();
        let (scenario_source, scenario_text) =
            match BUILTIN.iter().find(|(n, _)| *n == raw.scenario) {
                Some((n, t)) => (format!("assets/scenarios/{n}.toml"), t.to_string()),
                None => {
                    let p = dir.join(&raw.scenario);
                    let t = plant::spec::read_text(&p).map_err(|e| {
                        bad(
                            "scenario",
                            format!(
                                "`{}` is not a shipped scenario, and {}: {e}",
                                raw.scenario,
                                p.display()
                            ),
                        )
                    })?;
                    (p.display().to_string(), t)
                }
            };
        let (robot_source, robot_text) = match &raw.robot {
            None => (
                "assets/robot.toml".to_string(),
                plant::ROBOT_TOML.to_string(),
            ),
            Some(r) => {
                let p = dir.join(r);
                let t = plant::spec::read_text(&p)
                    .map_err(|e| bad("robot", format!("{}: {e}", p.display())))?;
                (p.display().to_string(), t)
            }
        };
        Ok(Inputs {
            campaign_source: shown,
            campaign_text: text,
            scenario_source,
            scenario_text,
            robot_source,
            robot_text,
        })
    }

    /// A fingerprint of every input (FNV-1a, 64 bits, in hex): shards of one campaign carry
    /// the same one.
    pub fn fingerprint(&self) -> String {
        let mut h: u64 = 0xcbf2_9ce4_8422_2325;
        for part in [
            &self.campaign_text,
            &self.scenario_source,
            &self.scenario_text,
            &self.robot_source,
            &self.robot_text,
        ] {
            for b in part.bytes().chain(core::iter::once(0)) {
                h ^= u64::from(b);
                h = h.wrapping_mul(0x0000_0100_0000_01b3);
            }
        }
        format!("{h:016x}")
    }
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawCampaign {
    name: String,
    #[serde(default)]
    description: String,
    scenario: String,
    robot: Option<String>,
    runs: u64,
    seed: u64,
    #[serde(default)]
    dispersions: Vec<RawDispersion>,
}

/// One `[[dispersions]]` table as written; [`dispersion`] checks it against the files. A
/// quantity is a number or a string with its unit (`"5 mm"`), read once the field's dimension
/// is known.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawDispersion {
    to: Side,
    op: Op,
    #[serde(default)]
    shared: bool,
    field: Option<String>,
    fields: Option<Vec<String>>,
    normal: Option<RawNormal>,
    uniform: Option<RawBounds>,
    value: Option<toml::Value>,
    polar: Option<RawBounds>,
}

/// A normal draw's parameters as written.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawNormal {
    mean: Option<toml::Value>,
    sigma: toml::Value,
    truncate: Option<toml::Value>,
}

/// A uniform or polar draw's ends as written.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawBounds {
    min: toml::Value,
    max: toml::Value,
}

/// The most runs a campaign may ask for.
pub const MAX_RUNS: u64 = 1_000_000;

fn raw_campaign(text: &str, source: &str) -> Result<RawCampaign, CampaignError> {
    let raw: RawCampaign = toml::from_str(text).map_err(|e| {
        let sp = plant::spec::toml_error(text, source, &e);
        CampaignError {
            write: false,
            file: source.into(),
            field: sp.field,
            reason: sp.reason,
        }
    })?;
    Ok(raw)
}

/// A checked campaign.
#[derive(Clone, Debug)]
pub struct Campaign {
    /// Its name.
    pub name: String,
    /// What it asks.
    pub description: String,
    /// Runs (the file's, or as overridden).
    pub runs: u64,
    /// The master seed.
    pub seed: u64,
    /// The dispersions, in file order.
    pub dispersions: Vec<Dispersion>,
    /// The files it reads.
    pub inputs: Inputs,
    /// The scenario as written.
    pub scenario: ScenarioFile,
    /// The robot as written.
    pub robot: RobotSpec,
    nominal_robot: toml::Table,
    nominal_scenario: toml::Table,
}

/// One run's draw: its seed, the values drawn and the files both sides fly with.
#[derive(Clone, Debug)]
pub struct Drawn {
    /// Run index (from 0).
    pub run: u64,
    /// Its seed.
    pub seed: u64,
    /// Each dispersed field's value after the draw (SI), as `side:path`, in file order.
    pub values: Vec<(String, f64)>,
    /// The plant's scenario.
    pub plant_scenario: ScenarioFile,
    /// The plant's robot.
    pub plant_robot: RobotSpec,
    /// The plant's robot file text.
    pub plant_robot_text: String,
    /// The flight software's copy of the scenario.
    pub model_scenario: ScenarioFile,
    /// The flight software's robot.
    pub model_robot: RobotSpec,
    /// Its text.
    pub model_robot_text: String,
}

impl Campaign {
    /// Reads and checks the campaign file at `path`.
    pub fn from_file(path: &Path) -> Result<Campaign, CampaignError> {
        Campaign::from_inputs(Inputs::read(path)?)
    }

    /// Checks a campaign from its files' texts.
    pub fn from_inputs(inputs: Inputs) -> Result<Campaign, CampaignError> {
        let file = inputs.campaign_source.clone();
        let bad = |field: String, reason: String| CampaignError {
            write: false,
            file: file.clone(),
            field,
            reason,
        };
        let raw = raw_campaign(&inputs.campaign_text, &file)?;
        if raw.name.is_empty()
            || !raw
                .name
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || matches!(c, '-' | '_'))
        {
            return Err(bad(
                "name".into(),
                format!("`{}`: a name is letters, digits, `-` and `_`", raw.name),
            ));
        }
        if !(1..=MAX_RUNS).contains(&raw.runs) {
            return Err(bad(
                "runs".into(),
                format!(
                    "{} is outside the field's range: must be 1 to {MAX_RUNS}",
                    raw.runs
                ),
            ));
        }
        let scenario = ScenarioFile::from_toml_str(&inputs.scenario_text, &inputs.scenario_source)
            .map_err(|e| bad("scenario".into(), e.to_string()))?;
        let robot = crate::config::robot_for_flight(&inputs.robot_text, &inputs.robot_source)
            .map_err(|e| bad("robot".into(), e.to_string()))?;
        let nominal_robot: toml::Table =
            toml::from_str(&inputs.robot_text).map_err(|e| bad("robot".into(), e.to_string()))?;
        let nominal_scenario: toml::Table = toml::from_str(&inputs.scenario_text)
            .map_err(|e| bad("scenario".into(), e.to_string()))?;
        let mut dispersions = Vec::with_capacity(raw.dispersions.len());
        for (i, t) in raw.dispersions.iter().enumerate() {
            let d = dispersion(t, &nominal_robot, &nominal_scenario)
                .map_err(|(f, r)| bad(format!("dispersions[{i}]{f}"), r))?;
            dispersions.push(d);
        }
        Ok(Campaign {
            name: raw.name,
            description: raw.description,
            runs: raw.runs,
            seed: raw.seed,
            dispersions,
            inputs,
            scenario,
            robot,
            nominal_robot,
            nominal_scenario,
        })
    }

    /// The campaign file's name for messages.
    pub fn source(&self) -> &str {
        &self.inputs.campaign_source
    }

    /// Draws run `run`'s values and builds both sides' files from them; a drawn value the
    /// files' ranges refuse is an error naming the run, the dispersion and the field.
    pub fn draw(&self, run: u64) -> Result<Drawn, CampaignError> {
        let seed = run_seed(self.seed, run);
        let mut rng = Draws::new(seed);
        let mut docs = [
            (self.nominal_robot.clone(), self.nominal_scenario.clone()),
            (self.nominal_robot.clone(), self.nominal_scenario.clone()),
        ];
        let mut touched = [[false; 2]; 2];
        let mut values = Vec::new();
        // Which dispersion set each drawn path, to blame the right one for a refused value.
        let mut setters: Vec<(String, usize)> = Vec::new();
        for (k, d) in self.dispersions.iter().enumerate() {
            let draws: Vec<f64> = match d.distribution {
                Distribution::Polar { min, max } => {
                    let r = min + (max - min) * rng.unit();
                    let a = core::f64::consts::TAU * rng.unit();
                    vec![r * a.cos(), r * a.sin()]
                }
                dist if d.shared => vec![sample(dist, &mut rng); d.targets.len()],
                dist => d.targets.iter().map(|_| sample(dist, &mut rng)).collect(),
            };
            for (t, x) in d.targets.iter().zip(draws) {
                let sides: &[usize] = match d.side {
                    Side::Plant => &[0],
                    Side::Model => &[1],
                    Side::Both => &[0, 1],
                };
                let mut shown = None;
                for &s in sides {
                    let (robot, scenario) = &mut docs[s];
                    let doc = match t.root {
                        Root::Robot => robot,
                        Root::Scenario => scenario,
                    };
                    let slot = lookup(doc, &t.steps).ok_or_else(|| CampaignError {
                        write: false,
                        file: self.source().into(),
                        field: format!("dispersions[{k}]"),
                        reason: format!("{} is not in the file", t.path),
                    })?;
                    let now = number(slot, t.dim).map_err(|r| CampaignError {
                        write: false,
                        file: self.source().into(),
                        field: format!("dispersions[{k}]"),
                        reason: format!("{}: {r}", t.path),
                    })?;
                    let v = match d.op {
                        Op::Multiply => now * x,
                        Op::Add => now + x,
                        Op::Set => x,
                    };
                    *slot = toml::Value::Float(v);
                    touched[s][t.root as usize] = true;
                    shown.get_or_insert(v);
                }
                setters.retain(|(p, _)| *p != t.path);
                setters.push((t.path.clone(), k));
                // A shared draw is one value, recorded once under the field as written.
                if d.shared && !matches!(d.distribution, Distribution::Polar { .. }) {
                    if values.last().is_some_and(|(n, _): &(String, f64)| {
                        *n == format!("{}:{}", d.side.name(), d.written)
                    }) {
                        continue;
                    }
                    values.push((
                        format!("{}:{}", d.side.name(), d.written),
                        shown.unwrap_or(f64::NAN),
                    ));
                } else {
                    values.push((
                        format!("{}:{}", d.side.name(), t.path),
                        shown.unwrap_or(f64::NAN),
                    ));
                }
            }
        }
        let refused = |side: &str, e: String, field: &str, root: &str| {
            let full = format!("{root}.{field}");
            let blame = setters
                .iter()
                .find(|(p, _)| *p == full)
                .map_or_else(String::new, |(_, k)| format!("dispersions[{k}]"));
            CampaignError {
                write: false,
                file: self.source().into(),
                field: blame,
                reason: format!("run {run} (seed {seed}) drew a {side} the files refuse: {e}"),
            }
        };
        let build = |s: usize,
                     side: &str|
         -> Result<(ScenarioFile, RobotSpec, String), CampaignError> {
            let (robot_doc, scenario_doc) = &docs[s];
            let robot_text = if touched[s][Root::Robot as usize] {
                toml::to_string(robot_doc).map_err(|e| refused(side, e.to_string(), "", "robot"))?
            } else {
                self.inputs.robot_text.clone()
            };
            let robot = if touched[s][Root::Robot as usize] {
                crate::config::robot_for_flight(&robot_text, &self.inputs.robot_source)
                    .map_err(|e| refused(side, e.to_string(), &e.field, "robot"))?
            } else {
                self.robot.clone()
            };
            let scenario = if touched[s][Root::Scenario as usize] {
                let text = toml::to_string(scenario_doc)
                    .map_err(|e| refused(side, e.to_string(), "", "scenario"))?;
                ScenarioFile::from_toml_str(&text, &self.inputs.scenario_source)
                    .map_err(|e| refused(side, e.to_string(), &e.field, "scenario"))?
            } else {
                self.scenario.clone()
            };
            // Checks between the files (the base and objects on the table, the stops).
            scenario.plant.validate_for(&robot).map_err(|(f, r)| {
                refused(
                    side,
                    format!("plant.{f}: {r}"),
                    &format!("plant.{f}"),
                    "scenario",
                )
            })?;
            Ok((scenario, robot, robot_text))
        };
        let (plant_scenario, plant_robot, plant_robot_text) = build(0, "plant")?;
        let (model_scenario, model_robot, model_robot_text) = build(1, "model")?;
        Ok(Drawn {
            run,
            seed,
            values,
            plant_scenario,
            plant_robot,
            plant_robot_text,
            model_scenario,
            model_robot,
            model_robot_text,
        })
    }

    /// The run indices of shard `k` of `n` (from 1): every n-th run from run k−1.
    pub fn shard_runs(&self, shard: Shard) -> impl Iterator<Item = u64> {
        (shard.k - 1..self.runs).step_by(shard.n as usize)
    }
}

/// Share `k` of `n` of a campaign's runs (1 ≤ k ≤ n).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Shard {
    /// Which (from 1).
    pub k: u64,
    /// Of how many.
    pub n: u64,
}

impl Shard {
    /// The whole campaign.
    pub const ALL: Shard = Shard { k: 1, n: 1 };

    /// `K/N`.
    pub fn parse(text: &str) -> Result<Shard, String> {
        let (k, n) = text
            .split_once('/')
            .ok_or_else(|| format!("`{text}` is not K/N (e.g. 2/8)"))?;
        let k: u64 = k
            .trim()
            .parse()
            .map_err(|_| format!("`{k}` is not a whole number"))?;
        let n: u64 = n
            .trim()
            .parse()
            .map_err(|_| format!("`{n}` is not a whole number"))?;
        if n == 0 || k == 0 || k > n {
            return Err(format!("{k}/{n}: K must be 1 to N, and N at least 1"));
        }
        Ok(Shard { k, n })
    }
}

impl core::fmt::Display for Shard {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(f, "{}/{}", self.k, self.n)
    }
}

fn sample(d: Distribution, rng: &mut Draws) -> f64 {
    match d {
        Distribution::Normal {
            mean,
            sigma,
            truncate,
        } => loop {
            let z = rng.standard();
            // Redrawn beyond the truncation: at 0.5 σ or more (the least accepted), four in
            // ten draws are kept.
            if truncate.is_none_or(|k| z.abs() <= k) {
                break mean + sigma * z;
            }
        },
        Distribution::Uniform { min, max } => min + (max - min) * rng.unit(),
        Distribution::Value(v) => v,
        Distribution::Polar { .. } => f64::NAN,
    }
}

/// The value at `steps` in `doc`, if there.
fn lookup<'a>(doc: &'a mut toml::Table, steps: &[Step]) -> Option<&'a mut toml::Value> {
    let (first, rest) = steps.split_first()?;
    let mut v = doc.get_mut(&first.key)?;
    if let Some(i) = first.index {
        v = v.as_array_mut()?.get_mut(i)?;
    }
    for s in rest {
        v = v.as_table_mut()?.get_mut(&s.key)?;
        if let Some(i) = s.index {
            v = v.as_array_mut()?.get_mut(i)?;
        }
    }
    Some(v)
}

/// A field's value in SI: a number, or a quantity string in its dimension.
fn number(v: &toml::Value, dim: Dim) -> Result<f64, String> {
    match v {
        toml::Value::Float(x) => Ok(*x),
        toml::Value::Integer(i) => Ok(*i as f64),
        toml::Value::String(s) => dim.parse(s),
        other => Err(format!("is {}, not a number", other.type_str())),
    }
}

/// A step of a path as written: a key and, if indexed, `Some(index)` or `Some(None)` for `[]`.
type WrittenStep = (String, Option<Option<usize>>);

/// Parses a path `robot.arms[].upper.mass` into its root and steps.
fn parse_path(path: &str) -> Result<(Root, Vec<WrittenStep>), String> {
    let (root, rest) = path.split_once('.').ok_or_else(|| {
        format!("`{path}` must start with `robot.` or `scenario.` (which file it is in)")
    })?;
    let root = match root {
        "robot" => Root::Robot,
        "scenario" => Root::Scenario,
        _ => {
            return Err(format!(
                "`{path}` must start with `robot.` or `scenario.` (which file it is in)"
            ));
        }
    };
    let mut steps = Vec::new();
    for part in rest.split('.') {
        let (key, index) = match part.split_once('[') {
            None => (part, None),
            Some((k, i)) => {
                let i = i
                    .strip_suffix(']')
                    .ok_or_else(|| format!("`{part}` in `{path}`: an index is `[n]` or `[]`"))?;
                let idx = if i.is_empty() {
                    None
                } else {
                    Some(
                        i.parse::<usize>()
                            .map_err(|_| format!("`{part}` in `{path}`: `{i}` is not an index"))?,
                    )
                };
                (k, Some(idx))
            }
        };
        if key.is_empty() {
            return Err(format!("`{path}` has an empty key"));
        }
        steps.push((key.to_string(), index));
    }
    if root == Root::Scenario && !matches!(steps[0].0.as_str(), "plant" | "control") {
        return Err(format!(
            "`{path}`: a scenario's `plant` and `control` tables may be dispersed, not its \
             `{}` (the criteria, timeline and duration are the same in every run)",
            steps[0].0
        ));
    }
    Ok((root, steps))
}

/// Every concrete target of `path` in the nominal files, `[]` expanded.
fn expand(path: &str, robot: &toml::Table, scenario: &toml::Table) -> Result<Vec<Target>, String> {
    let (root, steps) = parse_path(path)?;
    let doc = match root {
        Root::Robot => robot,
        Root::Scenario => scenario,
    };
    let mut found: Vec<(Vec<Step>, &toml::Value)> = Vec::new();
    // Walk the document, forking at each open index.
    let mut frontier: Vec<(Vec<Step>, Option<&toml::Value>)> = vec![(Vec::new(), None)];
    for (key, index) in &steps {
        let mut next = Vec::new();
        for (done, at) in frontier {
            let table = match at {
                None => Some(doc),
                Some(v) => v.as_table(),
            };
            let Some(v) = table.and_then(|t| t.get(key)) else {
                let so_far: Vec<String> = done.iter().map(step_text).collect();
                let at = if so_far.is_empty() {
                    String::from("the file")
                } else {
                    format!("`{}`", so_far.join("."))
                };
                return Err(format!("`{path}`: {at} has no key `{key}`"));
            };
            match index {
                None => {
                    let mut d = done.clone();
                    d.push(Step {
                        key: key.clone(),
                        index: None,
                    });
                    next.push((d, Some(v)));
                }
                Some(i) => {
                    let arr = v
                        .as_array()
                        .ok_or_else(|| format!("`{path}`: `{key}` is not an array"))?;
                    let range = match i {
                        Some(i) if *i < arr.len() => *i..*i + 1,
                        Some(i) => {
                            return Err(format!(
                                "`{path}`: `{key}` has {} entries, no [{i}]",
                                arr.len()
                            ));
                        }
                        None => 0..arr.len(),
                    };
                    for j in range {
                        let mut d = done.clone();
                        d.push(Step {
                            key: key.clone(),
                            index: Some(j),
                        });
                        next.push((d, Some(&arr[j])));
                    }
                }
            }
        }
        frontier = next;
    }
    for (s, v) in frontier {
        if let Some(v) = v {
            found.push((s, v));
        }
    }
    if found.is_empty() {
        return Err(format!("`{path}` matches no field (an empty array)"));
    }
    let rel: String = path.split_once('.').map_or("", |(_, r)| r).to_string();
    let range = match root {
        Root::Robot => ranges::find(ranges::ROBOT, &rel),
        Root::Scenario => crate::scenario::ranges::find(&rel),
    }
    .ok_or_else(|| {
        format!(
            "`{path}` is not a numeric field of the file (no declared range; see docs/ranges.md)"
        )
    })?;
    let dim = match range.quantity {
        Quantity::Real(d) => d,
        _ => {
            return Err(format!(
                "`{path}` is a whole number ({}); only real-valued fields are dispersed",
                range.text()
            ));
        }
    };
    let root_name = match root {
        Root::Robot => "robot",
        Root::Scenario => "scenario",
    };
    found
        .into_iter()
        .map(|(steps, v)| {
            let shown = format!(
                "{root_name}.{}",
                steps.iter().map(step_text).collect::<Vec<_>>().join(".")
            );
            number(v, dim).map_err(|r| format!("`{shown}` {r}"))?;
            Ok(Target {
                root,
                steps,
                path: shown,
                dim,
            })
        })
        .collect()
}

fn step_text(s: &Step) -> String {
    match s.index {
        Some(i) => format!("{}[{i}]", s.key),
        None => s.key.clone(),
    }
}

/// Checks one `[[dispersions]]` table against the files it acts on. Errors: (the key after
/// the entry, reason).
fn dispersion(
    t: &RawDispersion,
    robot: &toml::Table,
    scenario: &toml::Table,
) -> Result<Dispersion, (String, String)> {
    let (key, paths): (&str, Vec<String>) = match (&t.field, &t.fields) {
        (Some(_), Some(_)) => {
            return Err((
                ".fields".into(),
                "give `field` or `fields`, not both".into(),
            ));
        }
        (Some(f), None) => ("field", vec![f.clone()]),
        (None, Some(fs)) if fs.is_empty() => {
            return Err((".fields".into(), "names no field".into()));
        }
        (None, Some(fs)) => ("fields", fs.clone()),
        (None, None) => return Err((".field".into(), "missing".into())),
    };
    let mut targets: Vec<Target> = Vec::new();
    for (i, p) in paths.iter().enumerate() {
        let at = if key == "field" {
            ".field".to_string()
        } else {
            format!(".fields[{i}]")
        };
        targets.extend(expand(p, robot, scenario).map_err(|r| (at, r))?);
    }
    let op = t.op;
    let dim = targets[0].dim;
    if op != Op::Multiply
        && let Some(other) = targets.iter().find(|x| x.dim != dim)
    {
        return Err((
            format!(".{key}"),
            format!(
                "`{}` is in {} and `{}` in {}: one `{}` draw cannot be both",
                targets[0].path,
                dim.si(),
                other.path,
                other.dim.si(),
                op.name()
            ),
        ));
    }
    // A factor is a pure number; an addend or a value is in the field's unit.
    let param_dim = if op == Op::Multiply { Dim::Ratio } else { dim };
    let given = [
        ("normal", t.normal.is_some()),
        ("uniform", t.uniform.is_some()),
        ("value", t.value.is_some()),
        ("polar", t.polar.is_some()),
    ];
    let names: Vec<&str> = given.iter().filter(|g| g.1).map(|g| g.0).collect();
    match names.as_slice() {
        [_] => {}
        [] => {
            return Err((
                String::new(),
                "needs a distribution: normal, uniform, value or polar".into(),
            ));
        }
        many => {
            return Err((
                format!(".{}", many[1]),
                format!("one distribution per entry, not {}", many.join(" and ")),
            ));
        }
    }
    if t.polar.is_some() && op == Op::Multiply {
        return Err((
            ".op".into(),
            "a polar draw is a vector: op is add or set".into(),
        ));
    }
    let q = |v: &toml::Value, at: &str| -> Result<f64, (String, String)> {
        let x = number(v, param_dim).map_err(|r| (at.to_string(), r))?;
        if x.is_finite() {
            Ok(x)
        } else {
            Err((at.to_string(), format!("{x} is not a finite number")))
        }
    };
    let bounds = |b: &RawBounds, which: &str| -> Result<(f64, f64), (String, String)> {
        let (min, max) = (
            q(&b.min, &format!(".{which}.min"))?,
            q(&b.max, &format!(".{which}.max"))?,
        );
        if min > max {
            return Err((
                format!(".{which}.max"),
                format!("{max} is below min ({min})"),
            ));
        }
        Ok((min, max))
    };
    let distribution = if let Some(n) = &t.normal {
        let mean = match &n.mean {
            Some(v) => q(v, ".normal.mean")?,
            None => match op {
                Op::Multiply => 1.0,
                Op::Add => 0.0,
                Op::Set => {
                    return Err((
                        ".normal.mean".into(),
                        "missing: a value set from a normal draw needs its mean".into(),
                    ));
                }
            },
        };
        let sigma = q(&n.sigma, ".normal.sigma")?;
        if sigma < 0.0 {
            return Err((
                ".normal.sigma".into(),
                format!("{sigma} is negative: a standard deviation is at least 0"),
            ));
        }
        let truncate = match &n.truncate {
            None => None,
            Some(v) => {
                let k = number(v, Dim::Ratio).map_err(|r| (".normal.truncate".into(), r))?;
                if !(0.5..=10.0).contains(&k) {
                    return Err((
                        ".normal.truncate".into(),
                        format!(
                            "{k} is outside the field's range: must be 0.5 to 10 (standard \
                             deviations from the mean; below 0.5 most draws are redrawn)"
                        ),
                    ));
                }
                Some(k)
            }
        };
        Distribution::Normal {
            mean,
            sigma,
            truncate,
        }
    } else if let Some(u) = &t.uniform {
        let (min, max) = bounds(u, "uniform")?;
        Distribution::Uniform { min, max }
    } else if let Some(p) = &t.polar {
        let (min, max) = bounds(p, "polar")?;
        if min < 0.0 {
            return Err((
                ".polar.min".into(),
                format!("{min} is negative: a vector's length is at least 0"),
            ));
        }
        if targets.len() != 2 {
            return Err((
                format!(".{key}"),
                format!(
                    "a polar draw sets two fields (x, y); these name {}",
                    targets.len()
                ),
            ));
        }
        Distribution::Polar { min, max }
    } else {
        // Exactly one distribution is given, checked above.
        let v = t
            .value
            .as_ref()
            .ok_or((String::new(), "no value".to_string()))?;
        Distribution::Value(q(v, ".value")?)
    };
    Ok(Dispersion {
        side: t.to,
        op,
        distribution,
        shared: t.shared,
        targets,
        written: paths.join(","),
    })
}

/// The bytes of the regular file at `path`, refused if larger than `limit` (or not a regular
/// file: a FIFO, a device); the error is the reason.
pub fn read_bounded(path: &Path, limit: u64) -> Result<Vec<u8>, String> {
    let bytes = plant::spec::read_regular(path, limit)?;
    if bytes.len() as u64 > limit {
        return Err(format!(
            "the file is larger than {} MiB: is this the right path?",
            limit >> 20
        ));
    }
    Ok(bytes)
}

/// Which runs keep their MCAP log.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum KeepLogs {
    /// Every run's.
    All,
    /// A failed run's: it is flown again with its log (the same seed gives the same run).
    Failed,
    /// None.
    None,
}

/// The log of run `run` in campaign directory `dir`.
pub fn log_path(dir: &Path, run: u64) -> PathBuf {
    dir.join("logs").join(format!("run-{run:06}.mcap"))
}

/// Flies one drawn run, with its log at `log` if given (the run's seed and drawn values in its
/// metadata record `freeflyer.campaign`, both sides' files as attachments).
pub fn fly(
    campaign: &Campaign,
    drawn: &Drawn,
    log: Option<&Path>,
) -> Result<RunRow, CampaignError> {
    let never = AtomicUsize::new(0);
    fly_until(campaign, drawn, log, &never)?.ok_or_else(|| CampaignError {
        write: false,
        file: campaign.source().into(),
        field: String::new(),
        reason: format!("run {} was abandoned", drawn.run),
    })
}

/// As [`fly`], abandoned as soon as `stop` is not 0 (a signal asked the campaign to stop):
/// `Ok(None)`, and its log, unfinished, removed.
pub fn fly_until(
    campaign: &Campaign,
    drawn: &Drawn,
    log: Option<&Path>,
    stop: &AtomicUsize,
) -> Result<Option<RunRow>, CampaignError> {
    let err = |write: bool, reason: String| CampaignError {
        write,
        file: campaign.source().into(),
        field: String::new(),
        reason: format!("run {} (seed {}): {reason}", drawn.run, drawn.seed),
    };
    let opts = RunOptions {
        seed: drawn.seed,
        duration: None,
    };
    let mut run = Run::with_model(
        drawn.plant_scenario.clone(),
        &drawn.plant_robot,
        (&drawn.model_scenario, &drawn.model_robot),
        &opts,
    )
    .map_err(|e| err(false, e.to_string()))?;
    if let Some(path) = log {
        if let Some(dir) = path.parent() {
            std::fs::create_dir_all(dir)
                .map_err(|e| err(true, format!("cannot create {}: {e}", dir.display())))?;
        }
        let l = RunLog::create(
            path,
            &drawn.plant_scenario,
            &drawn.plant_robot,
            &drawn.plant_robot_text,
            drawn.seed,
            true,
        )
        .map_err(|e| err(true, e.to_string()))?;
        let mut meta = std::collections::BTreeMap::new();
        meta.insert("campaign".to_string(), campaign.name.clone());
        meta.insert("campaign_file".to_string(), campaign.source().to_string());
        meta.insert("run".to_string(), drawn.run.to_string());
        meta.insert("seed".to_string(), drawn.seed.to_string());
        meta.insert("master_seed".to_string(), campaign.seed.to_string());
        for (name, v) in &drawn.values {
            meta.insert(format!("drawn.{name}"), format!("{v:?}"));
        }
        let written = l
            .metadata("freeflyer.campaign", meta)
            .and_then(|_| {
                l.attach(
                    "model-robot.toml",
                    "application/toml",
                    drawn.model_robot_text.clone().into_bytes(),
                )
            })
            .and_then(|_| {
                l.attach(
                    "model-scenario.toml",
                    "application/toml",
                    drawn.model_scenario.text.clone().into_bytes(),
                )
            });
        if let Err(e) = written {
            discard(l);
            return Err(err(true, e.to_string()));
        }
        run.attach_log(l);
    }
    while !run.done() {
        if stop.load(Ordering::Relaxed) != 0 {
            if let Some(l) = run.take_log() {
                discard(l);
            }
            return Ok(None);
        }
        run.step();
    }
    let report = run.report(false);
    if let Some(l) = run.take_log() {
        l.verdict(&report);
        let (path, partial) = (l.path().to_path_buf(), l.partial_path().to_path_buf());
        if let Err(e) = l.finish() {
            // The run is flown again on resume: its half log is of no use.
            let _ = std::fs::remove_file(partial);
            let _ = std::fs::remove_file(path);
            return Err(err(true, e.to_string()));
        }
    }
    Ok(Some(row_from_report(campaign, drawn, &report)))
}

/// Finishes a log that is not wanted (a run abandoned, or one whose log failed) and removes
/// it, so that no half log is left behind.
fn discard(l: RunLog) {
    let (path, partial) = (l.path().to_path_buf(), l.partial_path().to_path_buf());
    let _ = l.finish();
    let _ = std::fs::remove_file(partial);
    let _ = std::fs::remove_file(path);
}

/// A finished run, as a runner reports it.
#[derive(Clone, Debug)]
pub struct Progress<'a> {
    /// The run's row.
    pub row: &'a RunRow,
    /// Runs of this shard finished so far, this one included (and those resumed).
    pub done: usize,
    /// Runs of this shard.
    pub total: usize,
    /// Of those finished, how many failed.
    pub failed: usize,
}

/// How a shard is flown.
#[derive(Clone, Copy, Debug)]
pub struct ShardOptions<'a> {
    /// Runs flown at a time.
    pub jobs: usize,
    /// Which logs are kept.
    pub logs: KeepLogs,
    /// Keep the runs an interrupted flight of this shard finished (its journal) and fly only
    /// the others; without it a journal left by one is refused, so that nothing is lost.
    pub resume: bool,
    /// Not 0 once a signal asked the campaign to stop: runs under way are abandoned, no new one
    /// starts, and the finished ones stay in the journal.
    pub stop: &'a AtomicUsize,
}

/// How [`run_shard_with`] ended.
#[derive(Clone, Debug)]
pub enum ShardEnd {
    /// Every run of the shard flew and its file is written.
    Finished(summary::ShardFile),
    /// Asked to stop: `done` of `total` runs are in the journal, the rest are for `--resume`.
    Stopped {
        /// Runs finished (journaled).
        done: usize,
        /// Runs of the shard.
        total: usize,
    },
}

/// Flies shard `shard` of `campaign` with `jobs` runs at a time, keeping logs as `logs` says
/// under `dir`, and writes the shard's file there; `progress` hears of each finished run.
pub fn run_shard(
    campaign: &Campaign,
    dir: &Path,
    shard: Shard,
    jobs: usize,
    logs: KeepLogs,
    progress: impl Fn(Progress<'_>) + Sync,
) -> Result<summary::ShardFile, CampaignError> {
    let never = AtomicUsize::new(0);
    let opts = ShardOptions {
        jobs,
        logs,
        resume: false,
        stop: &never,
    };
    match run_shard_with(campaign, dir, shard, &opts, progress)? {
        ShardEnd::Finished(f) => Ok(f),
        ShardEnd::Stopped { done, total } => Err(CampaignError {
            write: false,
            file: campaign.source().into(),
            field: String::new(),
            reason: format!("stopped after {done} of {total} runs"),
        }),
    }
}

/// Flies shard `shard` of `campaign` as `opts` says. Runs are drawn as they are flown (run i's
/// draw depends on i alone), so memory does not grow with the number of runs and the first
/// run starts at once; a draw the files refuse stops the campaign when its run comes. Each
/// finished run's row is synced to the shard's journal ([`journal`]) before the next is
/// counted, so a stop, a crash or a write failure loses no finished run.
pub fn run_shard_with(
    campaign: &Campaign,
    dir: &Path,
    shard: Shard,
    opts: &ShardOptions<'_>,
    progress: impl Fn(Progress<'_>) + Sync,
) -> Result<ShardEnd, CampaignError> {
    let started = std::time::Instant::now();
    if shard.n > campaign.runs {
        return Err(CampaignError {
            write: false,
            file: campaign.source().into(),
            field: String::new(),
            reason: format!(
                "shard {shard}: a campaign of {} runs is split into at most {} shards",
                campaign.runs, campaign.runs
            ),
        });
    }
    let total = campaign.shard_runs(shard).count();
    if let Some(first) = campaign.shard_runs(shard).next() {
        campaign.draw(first)?;
    }
    let fingerprint = campaign.inputs.fingerprint();
    summary::write_inputs(dir, &campaign.inputs)?;
    let jpath = journal::journal_path(dir, shard);
    let spath = summary::shard_path(dir, shard);
    let heads = summary::heads(campaign);
    // Held for the whole flight of the shard: a second process given the same shard and
    // directory (the same command twice, a task requeued while its first attempt still runs)
    // is refused before it reads or writes anything (the OS releases the lock if killed).
    let _flying = lock_shard(&jpath, shard)?;
    let mut rows: Vec<RunRow> = Vec::new();
    let mut appending = false;
    if opts.resume {
        if let Some(f) = summary::read_shard(&spath)?
            && f.fingerprint == fingerprint
            && f.shard == shard
            && f.runs == campaign.runs
        {
            rows = f.rows;
        }
        if rows.is_empty()
            && let Some(r) = journal::read(&jpath, &fingerprint, shard)?
        {
            rows = r;
            appending = true;
        }
        rows.sort_by_key(|r| r.run);
        for (i, r) in rows.iter().enumerate() {
            summary::check_row(campaign, &heads, shard, r).map_err(|reason| CampaignError {
                write: false,
                file: jpath.display().to_string(),
                field: String::new(),
                reason: format!("cannot resume: {reason}"),
            })?;
            if i > 0 && rows[i - 1].run == r.run {
                return Err(CampaignError {
                    write: false,
                    file: jpath.display().to_string(),
                    field: String::new(),
                    reason: format!("cannot resume: run {} is given twice", r.run),
                });
            }
        }
    } else if std::fs::symlink_metadata(&jpath).is_ok() {
        return Err(CampaignError {
            write: false,
            file: jpath.display().to_string(),
            field: String::new(),
            reason: "holds the finished runs of an interrupted flight of this shard: give \
                     --resume to fly only the others, or another --out"
                .into(),
        });
    }
    let done: Vec<u64> = rows.iter().map(|r| r.run).collect();
    let mut journal = if appending {
        journal::Journal::append(&jpath)?
    } else {
        journal::Journal::create(&jpath, &fingerprint, shard)?
    };
    if !appending {
        // Rows taken from a finished shard file go into the new journal too.
        for r in &rows {
            journal.push(r)?;
        }
    }
    let todo = total - done.len();
    let next = AtomicUsize::new(0);
    let halt = AtomicUsize::new(0);
    let jobs = opts.jobs.clamp(1, todo.max(1));
    let logs = opts.logs;
    let (tx, rx) = std::sync::mpsc::channel::<Result<Option<RunRow>, CampaignError>>();
    let mut first_error = None;
    let mut failed = rows.iter().filter(|r| !r.passed).count();
    std::thread::scope(|scope| {
        for _ in 0..jobs {
            let tx = tx.clone();
            let (next, done, halt, stop) = (&next, &done, &halt, opts.stop);
            scope.spawn(move || {
                loop {
                    // A stop asked by a signal, or by the runner after an error.
                    if stop.load(Ordering::Relaxed) != 0 || halt.load(Ordering::Relaxed) != 0 {
                        break;
                    }
                    let i = next.fetch_add(1, Ordering::Relaxed);
                    if i >= total {
                        break;
                    }
                    let run = (shard.k - 1) + i as u64 * shard.n;
                    if done.binary_search(&run).is_ok() {
                        continue;
                    }
                    let row = campaign
                        .draw(run)
                        .and_then(|d| fly_shard_run(campaign, dir, &d, logs, stop));
                    if tx.send(row).is_err() {
                        break;
                    }
                }
            });
        }
        drop(tx);
        for r in rx {
            match r {
                Ok(Some(row)) => {
                    if first_error.is_some() {
                        // Still journaled: a finished run is kept for the resume.
                        let _ = journal.push(&row);
                        continue;
                    }
                    if let Err(e) = journal.push(&row) {
                        halt.store(1, Ordering::Relaxed);
                        first_error = Some(e);
                        continue;
                    }
                    failed += usize::from(!row.passed);
                    rows.push(row);
                    if let Some(row) = rows.last() {
                        progress(Progress {
                            row,
                            done: rows.len(),
                            total,
                            failed,
                        });
                    }
                }
                Ok(None) => {}
                Err(e) => {
                    // Stop handing out runs; those under way finish.
                    halt.store(1, Ordering::Relaxed);
                    first_error.get_or_insert(e);
                }
            }
        }
    });
    if let Some(e) = first_error {
        return Err(e);
    }
    if rows.len() < total {
        return Ok(ShardEnd::Stopped {
            done: rows.len(),
            total,
        });
    }
    rows.sort_by_key(|r| r.run);
    let file = summary::ShardFile {
        shard,
        fingerprint,
        runs: campaign.runs,
        criteria: heads,
        wall_s: started.elapsed().as_secs_f64(),
        jobs,
        rows,
    };
    let json = serde_json::to_vec_pretty(&file).map_err(|e| CampaignError {
        write: true,
        file: spath.display().to_string(),
        field: String::new(),
        reason: format!("cannot encode: {e}"),
    })?;
    summary::write_atomic(&spath, &json)?;
    drop(journal);
    std::fs::remove_file(&jpath).map_err(|e| CampaignError {
        write: true,
        file: jpath.display().to_string(),
        field: String::new(),
        reason: format!("cannot remove the journal of a finished shard: {e}"),
    })?;
    Ok(ShardEnd::Finished(file))
}

/// Takes the lock that says shard `shard` is being flown into the directory of `journal`.
fn lock_shard(journal: &Path, shard: Shard) -> Result<std::fs::File, CampaignError> {
    let path = journal.with_extension("lock");
    let err = |reason: String, write: bool| CampaignError {
        write,
        file: path.display().to_string(),
        field: String::new(),
        reason,
    };
    if let Some(d) = path.parent() {
        std::fs::create_dir_all(d)
            .map_err(|e| err(format!("cannot create the directory: {e}"), true))?;
    }
    let file = std::fs::OpenOptions::new()
        .create(true)
        .truncate(false)
        .write(true)
        .open(&path)
        .map_err(|e| err(format!("cannot create: {e}"), true))?;
    match file.try_lock() {
        Ok(()) => Ok(file),
        Err(std::fs::TryLockError::WouldBlock) => Err(err(
            format!(
                "shard {shard} is being flown into this directory by another process: wait \
                 for it to end (then --resume if it was stopped), or give another --out"
            ),
            false,
        )),
        Err(std::fs::TryLockError::Error(e)) => Err(err(format!("cannot lock: {e}"), true)),
    }
}

/// One run of a shard, flown again with its log if it failed and failed runs keep theirs.
fn fly_shard_run(
    campaign: &Campaign,
    dir: &Path,
    d: &Drawn,
    logs: KeepLogs,
    stop: &AtomicUsize,
) -> Result<Option<RunRow>, CampaignError> {
    let path = log_path(dir, d.run);
    let row = fly_until(campaign, d, (logs == KeepLogs::All).then_some(&*path), stop)?;
    // A failed run flies again with its log: the same seed and draw give the same run, and
    // the second flight's row must equal the first's.
    match row {
        Some(r) if logs == KeepLogs::Failed && !r.passed => {
            match fly_until(campaign, d, Some(&path), stop)? {
                None => Ok(None),
                Some(again) if again == r => Ok(Some(again)),
                Some(_) => Err(CampaignError {
                    write: false,
                    file: campaign.source().into(),
                    field: String::new(),
                    reason: format!(
                        "run {} flown again with its log gave other results: the simulation \
                         is not deterministic",
                        d.run
                    ),
                }),
            }
        }
        other => Ok(other),
    }
}
