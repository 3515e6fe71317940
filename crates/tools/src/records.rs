//! Plain input types for events, commands and the run's metadata.

use std::collections::BTreeMap;

use crate::scene::Name;

/// Severity of an event, as Foxglove's log levels.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Severity {
    Debug,
    Info,
    Warning,
    Error,
    Fatal,
}

impl Severity {
    /// The `foxglove.LogLevel` value (0 is UNKNOWN, unused here).
    pub const fn foxglove_level(self) -> u8 {
        match self {
            Self::Debug => 1,
            Self::Info => 2,
            Self::Warning => 3,
            Self::Error => 4,
            Self::Fatal => 5,
        }
    }
}

/// Something that happened: a mode change, an FDIR detection, a scenario verdict.
#[derive(Debug, Clone, PartialEq)]
pub struct LogEvent {
    pub severity: Severity,
    /// Who says it, e.g. `fsw.fdir`, `plant`, `scenario`.
    pub source: Name,
    pub message: String,
}

impl LogEvent {
    /// An event from `source` at `severity`.
    pub fn new(severity: Severity, source: impl Into<Name>, message: impl Into<String>) -> Self {
        Self {
            severity,
            source: source.into(),
            message: message.into(),
        }
    }
}

/// Where a command is in its life.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum CommandStage {
    /// Sent to the FSW.
    Issued,
    /// Acknowledged and taken up.
    Accepted,
    /// Refused; the record's `reason` says why.
    Rejected,
    /// Carried out to its end.
    Completed,
}

impl CommandStage {
    /// Every stage, in the order of their codes.
    pub const ALL: [Self; 4] = [
        Self::Issued,
        Self::Accepted,
        Self::Rejected,
        Self::Completed,
    ];

    /// The number written in the `stage` field (plottable).
    pub const fn code(self) -> u8 {
        match self {
            Self::Issued => 0,
            Self::Accepted => 1,
            Self::Rejected => 2,
            Self::Completed => 3,
        }
    }

    /// The name written in the `stage_name` field.
    pub const fn name(self) -> &'static str {
        match self {
            Self::Issued => "ISSUED",
            Self::Accepted => "ACCEPTED",
            Self::Rejected => "REJECTED",
            Self::Completed => "COMPLETED",
        }
    }
}

/// One step in a command's life; the issue and its ack or rejection share `sequence`.
#[derive(Debug, Clone, PartialEq)]
pub struct CommandRecord {
    /// The command's sequence number, shared by all its records.
    pub sequence: u32,
    /// Command name, e.g. `GRASP`, `SET_MODE`.
    pub command: Name,
    /// Arguments as text, e.g. `arm=0 target=cup1`.
    pub arguments: String,
    pub stage: CommandStage,
    /// Why it was rejected (empty otherwise).
    pub reason: String,
}

/// What identifies a run: written as the MCAP metadata record named [`RunMetadata::RECORD_NAME`].
#[derive(Debug, Clone, PartialEq, Default)]
pub struct RunMetadata {
    /// Scenario name, e.g. `station-keep`.
    pub scenario: String,
    /// Random seed of the run.
    pub seed: u64,
    /// Version of the project that made the log.
    pub project_version: String,
    /// Robot parameters as `name → value with unit`, e.g. `base.mass → 50 kg`.
    pub robot: BTreeMap<String, String>,
}

impl RunMetadata {
    /// Name of the metadata record.
    pub const RECORD_NAME: &'static str = "freeflyer.run";

    /// Flattened to one string map: `scenario`, `seed`, `project_version`, `robot.<name>`.
    pub fn to_map(&self) -> BTreeMap<String, String> {
        let mut map = BTreeMap::new();
        map.insert("scenario".to_owned(), self.scenario.clone());
        map.insert("seed".to_owned(), self.seed.to_string());
        map.insert("project_version".to_owned(), self.project_version.clone());
        for (k, v) in &self.robot {
            map.insert(format!("robot.{k}"), v.clone());
        }
        map
    }
}
