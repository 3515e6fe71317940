//! What `fsw-sim` is asked to fly, read and built: the robot file (or the built-in one) and the
//! scenario (a shipped name or a path to a file), each read, parsed and checked, then the run
//! built from them. The binary comes in here, and so does the input fuzz test
//! (`tests/fuzz_inputs.rs`), so that what it tries is what a user's files meet.

use std::path::Path;

use plant::RobotSpec;

use crate::link::Placement;
use crate::run::{Run, RunError, RunOptions};
use crate::scenario::ScenarioFile;

/// The name the built-in robot file goes by in messages.
pub const BUILTIN_ROBOT: &str = "assets/robot.toml";

/// A run's inputs as given on the command line.
#[derive(Clone, Debug)]
pub struct Inputs<'a> {
    /// A shipped scenario's name or a path to a scenario file (`--scenario`).
    pub scenario: &'a str,
    /// A robot file instead of the built-in one (`--robot`).
    pub robot: Option<&'a Path>,
    /// Seed and duration.
    pub options: RunOptions,
}

/// The inputs read and the run built from them.
pub struct Loaded {
    /// The run, at its start.
    pub run: Run,
    /// The robot as read.
    pub spec: RobotSpec,
    /// The robot file's text, for the log's attachment.
    pub robot_text: String,
}

impl Inputs<'_> {
    /// Reads the robot file and the scenario and builds the run, the flight software in this
    /// process. Every error names the file, the field as written there (empty when the file as a
    /// whole is at fault: unreadable, too large, not UTF-8, not TOML) and the reason.
    pub fn load(&self) -> Result<Loaded, RunError> {
        self.load_placed(&Placement::InProcess)
    }

    /// As [`Inputs::load`], the flight software where `placement` says; a flight computer that
    /// cannot be started or reached is a [`RunError::Sim`].
    pub fn load_placed(&self, placement: &Placement) -> Result<Loaded, RunError> {
        self.load_keyed(placement, None)
    }

    /// As [`Inputs::load_placed`], the space link (when the scenario flies frames) keyed with
    /// `space` rather than the public test key.
    pub fn load_keyed(
        &self,
        placement: &Placement,
        space: Option<&crate::link::SpaceKey>,
    ) -> Result<Loaded, RunError> {
        self.load_linked(placement, space, None)
    }

    /// As [`Inputs::load_keyed`], the radio carrying `link` (`fsw-sim --space-link`) instead of
    /// the scenario's `ground_link.space_link`, when given.
    pub fn load_linked(
        &self,
        placement: &Placement,
        space: Option<&crate::link::SpaceKey>,
        link: Option<crate::scenario::SpaceLinkMode>,
    ) -> Result<Loaded, RunError> {
        let (robot_text, robot_name) = match self.robot {
            Some(p) => {
                let name = p.display().to_string();
                let text = plant::spec::read_text(p).map_err(|reason| {
                    RunError::Robot(plant::SpecError {
                        file: name.clone(),
                        field: String::new(),
                        reason,
                    })
                })?;
                (text, name)
            }
            None => (plant::ROBOT_TOML.to_string(), BUILTIN_ROBOT.to_string()),
        };
        let spec =
            crate::config::robot_for_flight(&robot_text, &robot_name).map_err(RunError::Robot)?;
        let mut file = ScenarioFile::resolve(self.scenario).map_err(RunError::Scenario)?;
        if let Some(l) = link {
            file.ground_link.space_link = l;
        }
        let run = match space {
            Some(k) => Run::placed_keyed(file, &spec, &self.options, placement, k)?,
            None => Run::placed(file, &spec, &self.options, placement)?,
        };
        Ok(Loaded {
            run,
            spec,
            robot_text,
        })
    }
}
