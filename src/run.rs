//! One scenario run: the simulation, the ground timeline, the measurements the criteria are
//! judged by, and (optionally) the MCAP log.

use std::collections::BTreeMap;

use fsw::cmd::{Command, Response};
use fsw::control::ControlConfig;
use fsw::events::{Event, EventArgs, EventId, Severity};
use fsw::exec::{FAST, HEALTH, MEDIUM, SLOW};
use fsw::hw::{GRIPPER_COUNT, JOINT_COUNT, Pose2};
use fsw::modes::Mode;
use fsw::time::Instant;
use plant::{GripperState, PlantConfig, RobotSpec};

use crate::logging::RunLog;
use crate::scenario::{Action, Criterion, ScenarioError, ScenarioFile, event_name, mode_name};
use crate::sim::{SimError, Simulation};

/// Base ticks between two samples of the measurements (4 ms: the fast rate group's period).
const SAMPLE_EVERY: u64 = 4;

/// How to run a scenario.
#[derive(Clone, Debug, PartialEq)]
pub struct RunOptions {
    /// Seed of the plant's sensor noise.
    pub seed: u64,
    /// Run length (s); the scenario's own if `None`.
    pub duration: Option<f64>,
}

impl Default for RunOptions {
    fn default() -> Self {
        Self {
            seed: PlantConfig::default().seed,
            duration: None,
        }
    }
}

/// Why a run could not start.
#[derive(Debug)]
pub enum RunError {
    /// The scenario file is wrong.
    Scenario(ScenarioError),
    /// The simulation could not be built from the robot and scenario files.
    Sim(SimError),
}

impl core::fmt::Display for RunError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            RunError::Scenario(e) => write!(f, "{e}"),
            RunError::Sim(e) => write!(f, "{e}"),
        }
    }
}

impl std::error::Error for RunError {}

/// The measurements of one sample (every [`SAMPLE_EVERY`] base ticks).
#[derive(Clone, Debug, PartialEq)]
pub struct Sample {
    /// Time (s).
    pub t: f64,
    /// FSW mode.
    pub mode: Mode,
    /// When the FSW entered `mode` (s).
    pub mode_since: f64,
    /// True base pose.
    pub base: Pose2,
    /// Estimated base pose.
    pub estimate: Pose2,
    /// Station point last sent.
    pub station: Pose2,
    /// True system centre of mass (robot and objects held or not: robot only) (m).
    pub com: [f64; 2],
    /// True velocity of the robot's centre of mass (m/s).
    pub com_velocity: [f64; 2],
    /// True tip distance from its desired point per arm (m), when the mode controls the tips.
    pub tip_error: Option<[f64; 2]>,
    /// True system linear momentum (N·s), objects included.
    pub linear: [f64; 2],
    /// True central angular momentum (N·m·s), objects included.
    pub angular: f64,
    /// Gas drawn by the jets so far (kg).
    pub gas_used: f64,
    /// Grippers engaged (plant truth).
    pub engaged: u8,
    /// Grippers in the Missed state (plant truth).
    pub missed: [bool; GRIPPER_COUNT],
    /// Objects: centre-of-mass position (m) and velocity (m/s).
    pub objects: Vec<([f64; 2], [f64; 2])>,
    /// Gripper solenoid bits the flight software writes.
    pub gripper_cmd: u8,
    /// Internal force between the two grasps when both grippers hold (N, compressive
    /// positive), from the plant's pin constraint forces.
    pub squeeze: Option<f64>,
}

/// An event the flight software emitted.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SeenEvent {
    /// Time (s).
    pub t: f64,
    /// Which.
    pub id: EventId,
    /// How serious.
    pub severity: Severity,
    /// Its arguments.
    pub args: EventArgs,
}

/// Whether a criterion held.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Verdict {
    /// Met.
    Pass,
    /// Not met.
    Fail,
    /// Cannot be judged: the run ended before the criterion's window or deadline.
    NotApplicable,
}

/// One criterion's outcome.
#[derive(Clone, Debug, PartialEq)]
pub struct Outcome {
    /// What was judged, e.g. `base position error 5–30 s`.
    pub label: String,
    /// The value measured, in `unit`, if any.
    pub measured: Option<f64>,
    /// The threshold as text, e.g. `≤ 0.005 m`.
    pub threshold: String,
    /// Unit of `measured`.
    pub unit: &'static str,
    /// Verdict.
    pub verdict: Verdict,
    /// A note (why n/a, why no value).
    pub note: String,
}

/// Wall-clock cost of the flight software's ticks, measured by the driver.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct TickTiming {
    /// Ticks measured.
    pub ticks: u64,
    /// Total wall time in the flight software (s).
    pub total: f64,
    /// Longest tick (s) by the heaviest group due in it: fast, medium, slow, health; index 4:
    /// ticks with no group due.
    pub max_by_group: [f64; 5],
    /// Last tick time (s) per group, same order.
    pub last_by_group: [f64; 5],
}

/// What a finished (or interrupted) run reports.
#[derive(Clone, Debug, PartialEq)]
pub struct Report {
    /// Scenario name.
    pub scenario: String,
    /// Simulated time reached (s).
    pub simulated: f64,
    /// The run stopped before its end (Ctrl-C).
    pub interrupted: bool,
    /// Each criterion's outcome, in file order.
    pub outcomes: Vec<Outcome>,
    /// RMS tip error over all samples with tips under control (m).
    pub tip_error_rms: Option<f64>,
    /// Largest tip error over those samples (m).
    pub tip_error_max: Option<f64>,
    /// Largest base position error from the station point while the thrusters hold it (m).
    pub base_error_max: Option<f64>,
    /// Largest estimate error of the base position (m).
    pub estimate_error_max: f64,
    /// Gas drawn by the jets (kg).
    pub gas_used: f64,
    /// Largest commanded joint torque magnitude per joint (N·m).
    pub peak_torque_cmd: [f64; JOINT_COUNT],
    /// Largest applied joint torque magnitude per joint (N·m).
    pub peak_torque_applied: [f64; JOINT_COUNT],
    /// Per rate group (fast, medium, slow, health): scheduler's max execution time (s; zero
    /// under the lockstep clock) and slips.
    pub groups: [(&'static str, f64, u64); 4],
    /// Driver-measured tick times.
    pub timing: TickTiming,
    /// Final mode.
    pub final_mode: Mode,
    /// Events seen, with counts.
    pub event_counts: BTreeMap<String, u32>,
    /// Commands accepted and rejected.
    pub commands: (u32, u32),
    /// Downlinked events the event dictionary could not read (0 unless the codec is broken).
    pub undecodable_events: u32,
}

impl Report {
    /// Whether every judged criterion passed (n/a ones do not count).
    pub fn passed(&self) -> bool {
        self.outcomes.iter().all(|o| o.verdict != Verdict::Fail)
    }
}

/// A command the ground has issued, remembered until its response comes down.
#[derive(Clone, Debug)]
pub struct Issued {
    /// Time sent (s).
    pub t: f64,
    /// Name in the command dictionary, e.g. `set_mode`.
    pub name: &'static str,
    /// Arguments as text.
    pub args: String,
}

/// The name and argument text of a command (`move_object`, `dx=0.0500 m dy=...`), from the
/// command dictionary, for the log and the summary.
pub fn describe(cmd: &Command) -> (&'static str, String) {
    (cmd.name(), cmd.args_text().to_string())
}

/// A scenario being flown.
pub struct Run {
    /// The simulation (plant and flight software).
    pub sim: Simulation,
    /// The scenario.
    pub file: ScenarioFile,
    end: Instant,
    next_action: usize,
    station: Pose2,
    tick: u64,
    /// The mode at the last sample and when it was entered (s).
    mode: (Mode, f64),
    /// Measurements, one per sample.
    pub samples: Vec<Sample>,
    /// Events the flight software emitted.
    pub events: Vec<SeenEvent>,
    /// Commands awaiting a response, by sequence number.
    pub pending: BTreeMap<u16, Issued>,
    accepted: u32,
    rejected: u32,
    /// Downlinked events the dictionary could not read (a codec fault; counted, never seen).
    undecodable: u32,
    peak_cmd: [f64; JOINT_COUNT],
    peak_applied: [f64; JOINT_COUNT],
    timing: TickTiming,
    log: Option<RunLog>,
}

/// The controller settings with the scenario's overrides.
pub fn control_config(file: &ScenarioFile, mut c: ControlConfig) -> ControlConfig {
    let o = &file.control;
    if let Some(r) = o.circle_radius {
        c.circle.radius = r;
    }
    if let Some(p) = o.circle_period {
        c.circle.period = p;
    }
    if let Some(r) = o.circle_ramp {
        c.circle.ramp = r;
    }
    if let Some(d) = o.slew_duration {
        c.slew.duration = d;
    }
    // The first object with cups is the one the grippers may close on (one arm on a one-cup
    // object, both on a two-cup one); its frame's origin is its centre of mass.
    c.object = file
        .plant
        .objects
        .iter()
        .find(|obj| !obj.cups.is_empty())
        .map(|obj| {
            let cups = obj.cups.len().min(2);
            fsw::control::KnownObject {
                params: dynamics::ObjectParams {
                    inertial: dynamics::Inertial {
                        mass: obj.mass,
                        com: dynamics::Vector2::zeros(),
                        inertia: obj.inertia,
                    },
                    cups: core::array::from_fn(|k| {
                        let p = obj.cups[k.min(cups - 1)].position;
                        dynamics::Vector2::new(p[0], p[1])
                    }),
                },
                cups,
            }
        });
    c
}

/// Modes in which the controller drives the tips to references it reports (`tip_desired`):
/// the tip errors of the summary and the log are taken in these.
pub fn tips_controlled(mode: Mode) -> bool {
    matches!(
        mode,
        Mode::StationKeep | Mode::EndpointTrack | Mode::Slew | Mode::Capture
    )
}

/// A plant error from the scenario's `plant` table, named as in the file.
fn sim_error(file: &ScenarioFile, e: SimError) -> RunError {
    match e {
        SimError::Plant(p) => RunError::Scenario(ScenarioError {
            file: file.source.clone(),
            field: format!("plant.{}", p.field),
            reason: p.reason,
        }),
        other => RunError::Sim(other),
    }
}

impl Run {
    /// Builds the simulation for `file` on the robot `spec`.
    pub fn new(file: ScenarioFile, spec: &RobotSpec, opts: &RunOptions) -> Result<Self, RunError> {
        let duration = opts.duration.unwrap_or(file.duration);
        if !(duration.is_finite() && duration > 0.0) {
            return Err(RunError::Scenario(ScenarioError {
                file: file.source.clone(),
                field: "duration".into(),
                reason: format!("{duration} s: must be a positive number of seconds"),
            }));
        }
        let config = PlantConfig {
            seed: opts.seed,
            ..PlantConfig::default()
        };
        let sim = Simulation::new(spec, &file.plant, &config, |c| control_config(&file, c))
            .map_err(|e| sim_error(&file, e))?;
        let i = file.plant.initial.base;
        Ok(Self {
            sim,
            end: Instant::from_nanos((duration * 1e9).round() as u64),
            next_action: 0,
            station: Pose2 {
                x: i.x,
                y: i.y,
                theta: i.theta,
            },
            tick: 0,
            mode: (Mode::Safe, 0.0),
            samples: Vec::with_capacity((duration * 1000.0 / SAMPLE_EVERY as f64) as usize + 1),
            events: Vec::new(),
            pending: BTreeMap::new(),
            accepted: 0,
            rejected: 0,
            undecodable: 0,
            peak_cmd: [0.0; JOINT_COUNT],
            peak_applied: [0.0; JOINT_COUNT],
            timing: TickTiming::default(),
            log: None,
            file,
        })
    }

    /// Logs the run to `log` from now on.
    pub fn attach_log(&mut self, log: RunLog) {
        self.log = Some(log);
    }

    /// The log, if any.
    pub fn log(&self) -> Option<&RunLog> {
        self.log.as_ref()
    }

    /// Takes the log out (to finish it).
    pub fn take_log(&mut self) -> Option<RunLog> {
        self.log.take()
    }

    /// The run's end (plant clock).
    pub fn end(&self) -> Instant {
        self.end
    }

    /// Whether the run has reached its end.
    pub fn done(&self) -> bool {
        self.sim.time() >= self.end
    }

    /// The station point last sent.
    pub fn station_point(&self) -> Pose2 {
        self.station
    }

    /// One base tick: due ground actions, the simulation step, the downlink, the measurements.
    pub fn step(&mut self) {
        let now = self.sim.time();
        while let Some(a) = self.file.timeline.get(self.next_action) {
            if Instant::from_nanos((a.at * 1e9).round() as u64) > now {
                break;
            }
            let cmd = match a.action {
                Action::Command(c) => c,
                Action::HoldHere => {
                    Command::set_station_point(self.sim.fsw.controller().telemetry().base)
                }
            };
            self.send(&cmd);
            self.next_action += 1;
        }
        let k = self.sim.fsw.scheduler().next_tick();
        let took = self.sim.step_timed().as_secs_f64();
        self.account(k, took);
        self.tick += 1;
        let t = self.sim.time().as_secs_f64();
        while let Some(e) = self.sim.fsw.events_mut().pop() {
            // Through the downlink's bytes and back with the dictionary, as the ground sees it.
            let e = match Event::decode(&e.encode()) {
                Ok(e) => e,
                Err(_) => {
                    self.undecodable += 1;
                    continue;
                }
            };
            let seen = SeenEvent {
                t: e.time.as_secs_f64(),
                id: e.id(),
                severity: e.severity(),
                args: e.args,
            };
            if let Some(log) = &self.log {
                log.event(&seen);
            }
            self.events.push(seen);
        }
        while let Some(r) = self.sim.fsw.pop_response() {
            match r {
                Response::Ack { .. } => self.accepted += 1,
                Response::Nak(_) => self.rejected += 1,
            }
            let seq = match r {
                Response::Ack { seq, .. } => Some(seq),
                Response::Nak(n) => n.seq,
            };
            let issued = seq.and_then(|s| self.pending.remove(&s));
            if let Some(log) = &self.log {
                log.response(t, &r, issued.as_ref());
            }
        }
        let tlm = *self.sim.fsw.controller().telemetry();
        if self.tick.is_multiple_of(SAMPLE_EVERY) {
            let truth = self.sim.plant.truth();
            for j in 0..JOINT_COUNT {
                self.peak_cmd[j] = self.peak_cmd[j].max(tlm.torque[j].abs());
                self.peak_applied[j] = self.peak_applied[j].max(truth.joint_torques[j].abs());
            }
            let mode = self.sim.fsw.mode();
            if mode != self.mode.0 {
                self.mode = (mode, t);
            }
            let tips_controlled = tips_controlled(mode);
            let robot = self.sim.plant.robot_momentum();
            let sample = Sample {
                t,
                mode,
                mode_since: self.mode.1,
                base: truth.state.base,
                estimate: tlm.base,
                station: self.station,
                com: robot.com,
                com_velocity: robot.com_velocity,
                tip_error: tips_controlled
                    .then(|| core::array::from_fn(|a| dist(truth.tips[a], tlm.tip_desired[a]))),
                linear: truth.momentum.linear,
                angular: truth.momentum.angular,
                gas_used: truth.gas_used_by_thrusters,
                engaged: truth
                    .grippers
                    .iter()
                    .filter(|g| matches!(g, GripperState::Engaged { .. }))
                    .count() as u8,
                missed: core::array::from_fn(|g| truth.grippers[g] == GripperState::Missed),
                objects: truth.objects.iter().map(|o| (o.com, o.velocity)).collect(),
                gripper_cmd: self.sim.actuators().gripper_extend,
                squeeze: squeeze(&truth),
            };
            self.samples.push(sample);
        }
        if let Some(log) = &mut self.log {
            log.tick(self.tick, &self.sim, self.station, &self.timing);
        }
    }

    fn account(&mut self, k: u64, took: f64) {
        let due = self.sim.fsw.scheduler().due_at(k);
        let g = [FAST, MEDIUM, SLOW, HEALTH]
            .iter()
            .rposition(|g| due.contains(*g))
            .unwrap_or(4);
        let tm = &mut self.timing;
        tm.ticks += 1;
        tm.total += took;
        tm.max_by_group[g] = tm.max_by_group[g].max(took);
        tm.last_by_group[g] = took;
    }

    /// Uplinks `cmd` now, remembering it for its response.
    pub fn send(&mut self, cmd: &Command) {
        let t = self.sim.time().as_secs_f64();
        if let Command::SetStationPoint { x, y, theta } = *cmd {
            self.station = Pose2 { x, y, theta };
        }
        let seq = self.sim.command(cmd);
        let (name, args) = describe(cmd);
        let issued = Issued { t, name, args };
        if let Some(log) = &self.log {
            log.issued(t, seq, &issued);
        }
        self.pending.insert(seq, issued);
    }

    /// Runs to the end (no pacing, no interruption).
    pub fn run_to_end(&mut self) {
        while !self.done() {
            self.step();
        }
    }

    /// The report of the run so far.
    pub fn report(&self, interrupted: bool) -> Report {
        let end = self.sim.time().as_secs_f64();
        let outcomes = self
            .file
            .criteria
            .iter()
            .map(|c| evaluate(c, &self.samples, &self.events, end, self.rejected))
            .collect();
        // Summary figures leave out the first second in each mode (the step of a new target)
        // and the estimate before its first vision fix.
        let settled = |s: &&Sample| s.t - s.mode_since >= 1.0;
        let tip: Vec<f64> = self
            .samples
            .iter()
            .filter(settled)
            .filter_map(|s| s.tip_error)
            .flat_map(|e| e.into_iter())
            .collect();
        let tip_error_rms = (!tip.is_empty())
            .then(|| (tip.iter().map(|e| e * e).sum::<f64>() / tip.len() as f64).sqrt());
        let tip_error_max = tip.iter().copied().reduce(f64::max);
        let base_error_max = self
            .samples
            .iter()
            .filter(|s| s.mode == Mode::StationKeep)
            .filter(settled)
            .map(|s| dist([s.base.x, s.base.y], [s.station.x, s.station.y]))
            .reduce(f64::max);
        let estimate_error_max = self
            .samples
            .iter()
            .filter(|s| s.t >= 0.5)
            .map(|s| dist([s.base.x, s.base.y], [s.estimate.x, s.estimate.y]))
            .fold(0.0, f64::max);
        let sched = self.sim.fsw.scheduler();
        let groups = core::array::from_fn(|i| {
            let g = [FAST, MEDIUM, SLOW, HEALTH][i];
            let name = sched.spec(g).map_or("?", |s| s.name);
            let st = sched.stats(g);
            (
                name,
                st.map_or(0.0, |s| s.max_exec.as_secs_f64()),
                st.map_or(0, |s| s.slips),
            )
        });
        let mut event_counts = BTreeMap::new();
        for e in &self.events {
            *event_counts.entry(event_name(e.id)).or_insert(0) += 1;
        }
        Report {
            scenario: self.file.name.clone(),
            simulated: end,
            interrupted,
            outcomes,
            tip_error_rms,
            tip_error_max,
            base_error_max,
            estimate_error_max,
            gas_used: self.samples.last().map_or(0.0, |s| s.gas_used),
            peak_torque_cmd: self.peak_cmd,
            peak_torque_applied: self.peak_applied,
            groups,
            timing: self.timing,
            final_mode: self.sim.fsw.mode(),
            event_counts,
            commands: (self.accepted, self.rejected),
            undecodable_events: self.undecodable,
        }
    }
}

/// The internal force of a two-arm grasp: the pin forces' components along the line between the
/// grasps, pushing the grasps together (N); `None` unless both pins hold.
fn squeeze(truth: &plant::Truth) -> Option<f64> {
    let (f0, f1) = (truth.pin_forces[0]?, truth.pin_forces[1]?);
    let d = [
        truth.tips[1][0] - truth.tips[0][0],
        truth.tips[1][1] - truth.tips[0][1],
    ];
    let n = d[0].hypot(d[1]);
    if n < 1e-9 {
        return None;
    }
    let u = [d[0] / n, d[1] / n];
    // Force on the object at grasp 0 along +u pushes it toward grasp 1, and at grasp 1 along −u.
    Some(0.5 * ((f0[0] * u[0] + f0[1] * u[1]) - (f1[0] * u[0] + f1[1] * u[1])))
}

/// A value for people: lengths in mm, angles in degrees, speeds in mm/s, the rest in SI.
pub fn display(v: Option<f64>, unit: &str) -> String {
    match v {
        None => "-".to_string(),
        Some(x) if x.is_infinite() => "none".to_string(),
        Some(x) => match unit {
            "m" => format!("{:.3} mm", x * 1e3),
            "rad" => format!("{:.3}°", x.to_degrees()),
            "m/s" => format!("{:.2} mm/s", x * 1e3),
            "s" => format!("{x:.3} s"),
            "kg" => format!("{:.2} g", x * 1e3),
            "N" => format!("{x:.3} N"),
            "" | "events" => format!("{x:.0} {unit}").trim_end().to_string(),
            _ => format!("{x:.3e} {unit}"),
        },
    }
}

fn dist(a: [f64; 2], b: [f64; 2]) -> f64 {
    (a[0] - b[0]).hypot(a[1] - b[1])
}

fn wrap(a: f64) -> f64 {
    (a + std::f64::consts::PI).rem_euclid(2.0 * std::f64::consts::PI) - std::f64::consts::PI
}

fn span(from: f64, to: Option<f64>) -> String {
    match to {
        Some(to) => format!("{from}–{to} s"),
        None => format!("{from} s–end"),
    }
}

/// Judges `c` on a run's measurements; `end` is the simulated time reached (s).
pub fn evaluate(
    c: &Criterion,
    samples: &[Sample],
    events: &[SeenEvent],
    end: f64,
    rejected: u32,
) -> Outcome {
    use Criterion::*;
    let window = |from: f64, to: Option<f64>| {
        let to = to.unwrap_or(f64::INFINITY);
        samples.iter().filter(move |s| s.t >= from && s.t <= to)
    };
    // A window the run did not reach cannot be judged; one it cut short is judged on what ran.
    let unreached = |from: f64| from >= end;
    // The worst value over the window against a bound: the largest against `≤ max`
    // (`at_least` false), the smallest against `≥ min` (`at_least` true).
    let worst_of = |label: String,
                    from: f64,
                    to: Option<f64>,
                    bound: f64,
                    at_least: bool,
                    unit: &'static str,
                    f: &dyn Fn(&Sample) -> Option<f64>| {
        let mut worst: Option<f64> = None;
        let mut n = 0usize;
        for s in window(from, to) {
            if let Some(v) = f(s) {
                n += 1;
                worst = Some(worst.map_or(v, |w: f64| if at_least { w.min(v) } else { w.max(v) }));
            }
        }
        let threshold = format!(
            "{} {}",
            if at_least { "≥" } else { "≤" },
            display(Some(bound), unit)
        );
        if unreached(from) {
            return Outcome {
                label,
                measured: None,
                threshold,
                unit,
                verdict: Verdict::NotApplicable,
                note: format!("the run ended at {end:.2} s"),
            };
        }
        match worst {
            Some(w) => Outcome {
                label,
                measured: Some(w),
                threshold,
                unit,
                verdict: if (at_least && w >= bound) || (!at_least && w <= bound) {
                    Verdict::Pass
                } else {
                    Verdict::Fail
                },
                note: format!("{n} samples"),
            },
            None => Outcome {
                label,
                measured: None,
                threshold,
                unit,
                verdict: Verdict::Fail,
                note: "nothing to measure in the window (mode not controlling it)".into(),
            },
        }
    };
    let max_of = |label: String,
                  from: f64,
                  to: Option<f64>,
                  max: f64,
                  unit: &'static str,
                  f: &dyn Fn(&Sample) -> Option<f64>| {
        worst_of(label, from, to, max, false, unit, f)
    };
    let first_time = |label: String, after: f64, by: f64, threshold: String, hit: Option<f64>| {
        let (verdict, note) = match hit {
            Some(t) if t <= by => (Verdict::Pass, String::new()),
            Some(_) => (Verdict::Fail, "too late".into()),
            None if by > end => (
                Verdict::NotApplicable,
                format!("not yet at {end:.2} s, when the run ended"),
            ),
            None => (Verdict::Fail, "never".into()),
        };
        let _ = after;
        Outcome {
            label,
            measured: hit,
            threshold,
            unit: "s",
            verdict,
            note,
        }
    };
    match *c {
        BasePositionError { from, to, max } => max_of(
            format!("base position error {}", span(from, to)),
            from,
            to,
            max,
            "m",
            &|s| Some(dist([s.base.x, s.base.y], [s.station.x, s.station.y])),
        ),
        BaseAttitudeError { from, to, max } => max_of(
            format!("base attitude error {}", span(from, to)),
            from,
            to,
            max,
            "rad",
            &|s| Some(wrap(s.base.theta - s.station.theta).abs()),
        ),
        ComError { from, to, max } => max_of(
            format!("centre-of-mass error {}", span(from, to)),
            from,
            to,
            max,
            "m",
            &|s| Some(dist(s.com, [s.station.x, s.station.y])),
        ),
        EstimateError { from, to, max } => max_of(
            format!("base estimate error {}", span(from, to)),
            from,
            to,
            max,
            "m",
            &|s| Some(dist([s.base.x, s.base.y], [s.estimate.x, s.estimate.y])),
        ),
        TipErrorMax { from, to, max } => max_of(
            format!("tip error, max {}", span(from, to)),
            from,
            to,
            max,
            "m",
            &|s| s.tip_error.map(|e| e[0].max(e[1])),
        ),
        TipErrorRms { from, to, max } => {
            let label = format!("tip error, RMS {}", span(from, to));
            let threshold = format!("≤ {}", display(Some(max), "m"));
            if unreached(from) {
                return Outcome {
                    label,
                    measured: None,
                    threshold,
                    unit: "m",
                    verdict: Verdict::NotApplicable,
                    note: format!("the run ended at {end:.2} s"),
                };
            }
            let (mut sum, mut n, mut skipped) = (0.0, 0usize, 0usize);
            for s in window(from, to) {
                match s.tip_error {
                    Some(e) => {
                        sum += e[0] * e[0] + e[1] * e[1];
                        n += 2;
                    }
                    None => skipped += 1,
                }
            }
            if n == 0 || skipped > 0 {
                return Outcome {
                    label,
                    measured: (n > 0).then(|| (sum / n as f64).sqrt()),
                    threshold,
                    unit: "m",
                    verdict: Verdict::Fail,
                    note: format!("tips not under control in {skipped} samples of the window"),
                };
            }
            let rms = (sum / n as f64).sqrt();
            Outcome {
                label,
                measured: Some(rms),
                threshold,
                unit: "m",
                verdict: if rms <= max {
                    Verdict::Pass
                } else {
                    Verdict::Fail
                },
                note: format!("{} samples", n / 2),
            }
        }
        LinearMomentumDrift { from, to, max } => {
            let start = window(from, to).next().map(|s| s.linear);
            max_of(
                format!("linear momentum drift {}", span(from, to)),
                from,
                to,
                max,
                "N·s",
                &|s| start.map(|l| dist(s.linear, l)),
            )
        }
        AngularMomentumDrift { from, to, max } => {
            let start = window(from, to).next().map(|s| s.angular);
            max_of(
                format!("angular momentum drift {}", span(from, to)),
                from,
                to,
                max,
                "N·m·s",
                &|s| start.map(|h| (s.angular - h).abs()),
            )
        }
        ModeReached { mode, after, by } => first_time(
            format!("mode {} reached after {after} s", mode_name(mode)),
            after,
            by,
            format!("by {by} s"),
            samples
                .iter()
                .find(|s| s.t >= after && s.mode == mode)
                .map(|s| s.t),
        ),
        EventSeen { event, after, by } => first_time(
            format!("event {} after {after} s", event_name(event)),
            after,
            by,
            format!("by {by} s"),
            events
                .iter()
                .find(|e| e.t >= after && e.id == event)
                .map(|e| e.t),
        ),
        ModeHeld { mode, from, to } => {
            let label = format!("mode {} held {}", mode_name(mode), span(from, to));
            let threshold = "0 s out of mode".to_string();
            if unreached(from) {
                return Outcome {
                    label,
                    measured: None,
                    threshold,
                    unit: "s",
                    verdict: Verdict::NotApplicable,
                    note: format!("the run ended at {end:.2} s"),
                };
            }
            let out = window(from, to).filter(|s| s.mode != mode).count();
            let first_out = window(from, to).find(|s| s.mode != mode);
            Outcome {
                label,
                measured: Some(out as f64 * SAMPLE_EVERY as f64 * 1e-3),
                threshold,
                unit: "s",
                verdict: if out == 0 {
                    Verdict::Pass
                } else {
                    Verdict::Fail
                },
                note: first_out.map_or(String::new(), |s| {
                    format!("left for {} at {:.2} s", mode_name(s.mode), s.t)
                }),
            }
        }
        EventAbsent { event, from, to } => {
            let label = format!("no event {} {}", event_name(event), span(from, to));
            let hi = to.unwrap_or(f64::INFINITY);
            let hits: Vec<&SeenEvent> = events
                .iter()
                .filter(|e| e.id == event && e.t >= from && e.t <= hi)
                .collect();
            Outcome {
                label,
                measured: Some(hits.len() as f64),
                threshold: "= 0".into(),
                unit: "events",
                verdict: if unreached(from) {
                    Verdict::NotApplicable
                } else if hits.is_empty() {
                    Verdict::Pass
                } else {
                    Verdict::Fail
                },
                note: hits
                    .first()
                    .map_or(String::new(), |e| format!("first at {:.2} s", e.t)),
            }
        }
        GasUsed { max } => {
            let used = samples.last().map_or(0.0, |s| s.gas_used);
            Outcome {
                label: "gas used by the jets".into(),
                measured: Some(used),
                threshold: format!("≤ {}", display(Some(max), "kg")),
                unit: "kg",
                verdict: if used <= max {
                    Verdict::Pass
                } else {
                    Verdict::Fail
                },
                note: String::new(),
            }
        }
        GrippersEngaged { count, by } => first_time(
            format!("{count} gripper(s) engaged"),
            0.0,
            by,
            format!("by {by} s"),
            samples.iter().find(|s| s.engaged >= count).map(|s| s.t),
        ),
        GripperMissed { gripper, by } => first_time(
            format!("gripper {gripper} miss reported"),
            0.0,
            by,
            format!("by {by} s"),
            samples.iter().find(|s| s.missed[gripper]).map(|s| s.t),
        ),
        GripperRetracted { gripper, after, by } => first_time(
            format!("gripper {gripper} drive released after {after} s"),
            after,
            by,
            format!("by {by} s"),
            samples
                .iter()
                .find(|s| s.t >= after && s.gripper_cmd & (1 << gripper) == 0)
                .map(|s| s.t),
        ),
        SqueezeError {
            force,
            from,
            to,
            max,
        } => max_of(
            format!("squeeze error from {force} N {}", span(from, to)),
            from,
            to,
            max,
            "N",
            &|s| Some(s.squeeze.map_or(f64::INFINITY, |q| (q - force).abs())),
        ),
        NothingHeld { from, to } => {
            let label = format!("nothing held {}", span(from, to));
            let held = window(from, to).filter(|s| s.engaged > 0).count();
            Outcome {
                label,
                measured: Some(held as f64 * SAMPLE_EVERY as f64 * 1e-3),
                threshold: "0 s held".into(),
                unit: "s",
                verdict: if unreached(from) {
                    Verdict::NotApplicable
                } else if held == 0 {
                    Verdict::Pass
                } else {
                    Verdict::Fail
                },
                note: String::new(),
            }
        }
        ObjectError {
            object,
            x,
            y,
            from,
            to,
            max,
        } => max_of(
            format!(
                "object {object} distance from ({x}, {y}) m {}",
                span(from, to)
            ),
            from,
            to,
            max,
            "m",
            &|s| s.objects.get(object).map(|o| dist(o.0, [x, y])),
        ),
        ObjectClearance {
            object,
            from,
            to,
            min,
        } => worst_of(
            format!("base clear of object {object} {}", span(from, to)),
            from,
            to,
            min,
            true,
            "m",
            &|s| {
                s.objects
                    .get(object)
                    .map(|o| dist(o.0, [s.base.x, s.base.y]))
            },
        ),
        RelativeSpeed {
            object,
            from,
            to,
            max,
        } => max_of(
            format!(
                "object {object} held, speed relative to robot {}",
                span(from, to)
            ),
            from,
            to,
            max,
            "m/s",
            // Only a held object counts: a loose one that happens to drift slowly does not.
            &|s| {
                s.objects.get(object).map(|o| {
                    if s.engaged > 0 {
                        dist(o.1, s.com_velocity)
                    } else {
                        f64::INFINITY
                    }
                })
            },
        ),
        CommandsRejected { max } => Outcome {
            label: "commands rejected".into(),
            measured: Some(f64::from(rejected)),
            threshold: format!("≤ {max}"),
            unit: "",
            verdict: if rejected <= max {
                Verdict::Pass
            } else {
                Verdict::Fail
            },
            note: String::new(),
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use fsw::cmd::ObjectMove;

    #[test]
    fn describes_an_object_move_in_link_resolution() {
        let m = Command::move_object(ObjectMove {
            dx: 0.05,
            dy: -0.0123,
            dtheta: 0.1,
            duration: 5.0,
        });
        assert_eq!(
            describe(&m),
            (
                "move_object",
                "dx=0.0500 m dy=-0.0123 m dtheta=0.1000 rad duration=5.00 s".to_string()
            )
        );
        let sp = Command::set_station_point(Pose2 {
            x: 0.7,
            y: 0.123_456_789,
            theta: 0.3,
        });
        assert_eq!(
            describe(&sp),
            (
                "set_station_point",
                "x=0.7 m y=0.12345679 m theta=0.3000 rad".to_string()
            )
        );
    }
}
