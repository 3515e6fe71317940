//! What a run records and reports: the downlink paired with the truth, the events and
//! commands seen, each criterion's outcome, and the run's report. The run fills them in; the
//! log and the summary read them (the `fsw-sim` binary), so that the log does not import the
//! run it records.

use std::collections::BTreeMap;

use fsw::events::{EventArgs, EventId, Severity};
use fsw::hw::{JOINT_COUNT, Pose2};
use fsw::modes::Mode;

use crate::view::Flown;

/// What one estimate or references report measured against the truth of its instant.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Paired {
    /// The instant (s).
    pub t: f64,
    /// From an estimate report.
    pub estimate: Option<EstimateCheck>,
    /// From a references report.
    pub references: Option<ReferenceCheck>,
}

/// A downlinked estimate against the truth.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct EstimateCheck {
    /// The estimated base pose.
    pub pose: Pose2,
    /// Its velocity [vx, vy (m/s), ω (rad/s)].
    pub velocity: [f64; 3],
    /// Its position's distance from the true base (m).
    pub error: f64,
    /// True minus estimated heading (rad).
    pub angle_error: f64,
}

/// Downlinked references against the truth: each error zero where the reference was not flown.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ReferenceCheck {
    /// The references.
    pub flown: Flown,
    /// Each true tip's distance from its reference (m).
    pub tip_error: [f64; 2],
    /// The carried object's distance from its reference (m) and heading error (rad).
    pub object_error: (f64, f64),
    /// The base's (or the centre of mass's) distance from its reference (m), heading error
    /// (rad).
    pub base_error: (f64, f64),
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
    /// What it was judged from.
    pub source: Source,
}

/// What a criterion is judged from: the plant's truth, the downlink, or the one against the
/// other.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Source {
    /// The plant's truth (and the ground's own commands).
    #[default]
    Truth,
    /// What came down the link.
    Downlink,
    /// The truth against downlinked values at their instants.
    TruthVsDownlink,
}

impl Source {
    /// As the summary writes it.
    pub fn name(self) -> &'static str {
        match self {
            Source::Truth => "truth",
            Source::Downlink => "downlink",
            Source::TruthVsDownlink => "truth/downlink",
        }
    }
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
    /// Largest commanded joint torque magnitude per joint in housekeeping (N·m).
    pub peak_torque_cmd: [f64; JOINT_COUNT],
    /// Largest applied joint torque magnitude per joint (N·m).
    pub peak_torque_applied: [f64; JOINT_COUNT],
    /// Per rate group (fast, medium, slow, health): the scheduler's longest execution time (s;
    /// zero under the lockstep clock), from the last `timing` housekeeping report.
    pub groups: [(&'static str, f64); 4],
    /// Cycle slips and overruns, all groups, from the same report.
    pub slips: u64,
    /// Overruns, all groups.
    pub overruns: u64,
    /// Housekeeping reports received, per structure ID.
    pub housekeeping: [u32; fsw::pus::HK_COUNT],
    /// Estimate or references reports whose instant no sample held.
    pub unpaired: u32,
    /// Driver-measured tick times.
    pub timing: TickTiming,
    /// Final mode.
    pub final_mode: Mode,
    /// Events seen, with counts.
    pub event_counts: BTreeMap<String, u32>,
    /// Commands accepted and rejected.
    pub commands: (u32, u32),
    /// Commands sent that neither completed nor failed by the end (no final PUS 1 report came
    /// down: lost on the way, or dropped on board uncounted), oldest first: how many.
    pub unfinished: usize,
    /// The first few of them, as `seq N name(args) sent at T s`.
    pub unfinished_first: Vec<String>,
    /// Downlinked events the event dictionary could not read and command responses that did
    /// not decode (0 unless a codec is broken).
    pub undecodable_events: u32,
    /// Where the flight software ran, in words.
    pub placement: String,
    /// The digest of every sensor frame delivered and actuator frame received.
    pub digest: u64,
    /// The flight computer's own summary, when it ran on the far side of a link.
    pub remote: Option<fsw::node::RunSummary>,
    /// Round trips of the flight software's ticks (s): median, 99th percentile, largest; ticks
    /// whose answer took longer than the base tick; sensor frames lost by the scenario's link
    /// faults.
    pub link: LinkFigures,
    /// Why the link to the flight computer failed, if it did.
    pub link_error: Option<String>,
    /// What says the run cannot be trusted, each in a line of its own: a link failure, the two
    /// sides' digests or tick counts apart, messages dropped on the link, commands run on board
    /// that this ground never sent. Any fails the run, whatever its criteria say.
    pub integrity: Vec<String>,
}

/// Round-trip and loss figures of the flight software's ticks.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct LinkFigures {
    /// Median round trip (s).
    pub p50: f64,
    /// 99th-percentile round trip (s).
    pub p99: f64,
    /// Largest round trip (s).
    pub max: f64,
    /// Ticks answered later than the base tick.
    pub late: u64,
    /// Ticks not answered by the real-time deadline (the actuators held their last frame).
    pub lost: u64,
    /// Late answers thrown away when they came.
    pub discarded: u64,
    /// Sensor frames lost on the way (the scenario's link faults).
    pub dropped: u64,
}

impl Report {
    /// Whether every judged criterion passed (n/a ones do not count) and nothing says the run
    /// cannot be trusted ([`Report::integrity`]).
    pub fn passed(&self) -> bool {
        self.integrity.is_empty() && self.outcomes.iter().all(|o| o.verdict != Verdict::Fail)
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
