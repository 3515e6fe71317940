//! One scenario run: the simulation, the ground timeline, the measurements the criteria are
//! judged by, and (optionally) the MCAP log.

use std::collections::{BTreeMap, VecDeque};

use dynamics::wrap_angle as wrap;

use fsw::cmd::Command;
use fsw::controller::BasePoint;
use fsw::events::EventId;
use fsw::exec::{FAST, HEALTH, MEDIUM, SLOW};
use fsw::gnc::GncConfig;
use fsw::hw::{GRIPPER_COUNT, JOINT_COUNT, Pose2};
use fsw::modes::Mode;
use fsw::node::BootError;
use fsw::params::ParamId;
use fsw::pus::Stage;
use fsw::time::Instant;
use plant::{GripperState, PlantConfig, RobotSpec};

use crate::ground::{Channel, GroundStation, Record, packet_time};
use crate::link::Placement;
use crate::logging::RunLog;
use crate::scenario::{
    Action, Bound, BoundKey, Criterion, Kind, ScenarioError, ScenarioFile, Unit, Upload, Window,
    WindowKeys, event_name, mode_name,
};
use crate::sim::{SimError, Simulation};
use crate::view::Housekeeping;

pub use crate::record::{
    EstimateCheck, Issued, LinkFigures, Outcome, Paired, ReferenceCheck, Report, SeenEvent, Source,
    TickTiming, Verdict, display,
};

/// Base ticks between two samples of the measurements (4 ms: the fast rate group's period).
const SAMPLE_EVERY: u64 = 4;

/// How long a sample waits before it is judged (s of simulated time): the downlink's estimate,
/// references and mode reports of its instant come down well within this, and only this much of
/// the run's samples is held, whatever its duration.
const JUDGE_AFTER: f64 = 30.0;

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
    /// The robot file is wrong, or does not fit the flight software.
    Robot(plant::SpecError),
    /// The simulation could not be built from the robot and scenario files.
    Sim(SimError),
}

impl core::fmt::Display for RunError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            RunError::Scenario(e) => write!(f, "{e}"),
            RunError::Robot(e) => write!(f, "{e}"),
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
    /// FSW mode, as the downlink told it (filled in when the run is judged).
    pub mode: Mode,
    /// When the FSW entered `mode` (s), as the downlink told it.
    pub mode_since: f64,
    /// True base pose.
    pub base: Pose2,
    /// The base estimate of this instant's fast cycle, when its housekeeping report came down.
    pub estimate: Option<Pose2>,
    /// Station point last sent.
    pub station: Pose2,
    /// True system centre of mass (robot and objects held or not: robot only) (m).
    pub com: [f64; 2],
    /// True velocity of the robot's centre of mass (m/s).
    pub com_velocity: [f64; 2],
    /// True tip positions (m).
    pub tips: [[f64; 2]; 2],
    /// When this instant's references came down: each true tip's distance from its desired
    /// point (m), if the tips were flown.
    pub tip_error: Option<Option<[f64; 2]>>,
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
    /// The first object's heading (rad), if there is one.
    pub object_theta: Option<f64>,
    /// Gripper solenoid bits the flight software writes.
    pub gripper_cmd: u8,
    /// Internal force between the two grasps when both grippers hold (N, compressive
    /// positive), from the plant's pin constraint forces.
    pub squeeze: Option<f64>,
}

/// The integrity lines of a run: see [`Report::integrity`].
fn integrity(
    link_error: Option<&str>,
    digest: u64,
    sent: u64,
    remote: Option<&fsw::node::RunSummary>,
    link: &LinkFigures,
    dropped: u64,
    foreign: u32,
) -> Vec<String> {
    let mut out = Vec::new();
    if let Some(e) = link_error {
        out.push(format!("link failure: {e}"));
    }
    if let Some(s) = remote {
        // In real time an answer past its deadline is thrown away here and counted there: the
        // digests then differ by those frames, and the summary says so.
        if s.digest != digest && link.lost == 0 {
            out.push(format!(
                "the two sides' frame digests differ: {digest:016x} here, {:016x} on the flight \
                 computer",
                s.digest
            ));
        }
        if s.ticks != sent {
            out.push(format!(
                "the flight computer ran {} ticks, {sent} were sent",
                s.ticks
            ));
        }
        if s.dropped > 0 {
            out.push(format!(
                "the flight computer dropped {} messages (forged, replayed or altered on the way)",
                s.dropped
            ));
        }
    }
    if dropped > 0 {
        out.push(format!(
            "{dropped} messages from the flight computer's side were dropped (forged, replayed or \
             altered on the way)"
        ));
    }
    if foreign > 0 {
        out.push(format!(
            "{foreign} verification reports of commands this ground never sent (run on board, or \
             refused as repeats of them)"
        ));
    }
    out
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
    /// The ground station at the far end of the scenario's link.
    pub ground: GroundStation,
    /// Ground to robot.
    pub up: Channel,
    /// Robot to ground.
    pub down: Channel,
    /// The scenario.
    pub file: ScenarioFile,
    end: Instant,
    next_action: usize,
    station: Pose2,
    tick: u64,
    /// Housekeeping reports whose instant no sample holds (none unless the sampling and the
    /// fast cycle drift apart).
    unpaired: u32,
    /// The newest samples, not yet judged: they wait [`JUDGE_AFTER`] for the downlink's reports
    /// of their instants.
    unjudged: VecDeque<Sample>,
    /// The criteria and the summary's figures, judged sample by sample as the samples leave
    /// `unjudged`.
    judges: Judges,
    /// Gas drawn by the jets at the newest sample (kg).
    gas_used: f64,
    /// Every judged sample, when kept ([`Run::keep_samples`]).
    kept: Option<Vec<Sample>>,
    /// Events the flight software emitted.
    pub events: Vec<SeenEvent>,
    /// Commands awaiting a response, by sequence number.
    pub pending: BTreeMap<u16, Issued>,
    accepted: u32,
    rejected: u32,
    /// Telemetry packets that came down in the current tick, read back (kept to reuse its
    /// capacity).
    arrived: Vec<Record>,
    peak_applied: [f64; JOINT_COUNT],
    timing: TickTiming,
    log: Option<RunLog>,
    remote: Option<fsw::node::RunSummary>,
    /// An outside ground system's endpoint (`--ground`).
    radio: Option<crate::radio::Radio>,
    /// `tm.bin` and `tc.bin` (`--packets`).
    packets: Option<crate::radio::PacketFiles>,
    /// Whether the scenario's timeline is flown (`--timeline off`: only outside commands).
    timeline: bool,
    /// Telecommands taken from the radio in the current tick (kept to reuse its capacity).
    from_radio: Vec<Vec<u8>>,
    /// The space link's frames, COP-1 and SDLS (`ground_link.space_link = "frames"`).
    space: Option<crate::spacelink::SpaceLink>,
}

/// The controller settings with the scenario's overrides.
pub fn control_config(file: &ScenarioFile, mut c: GncConfig) -> GncConfig {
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
            fsw::gnc::KnownObject {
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

/// A simulation error blamed on the file it comes from, with the field as written there: the
/// scenario's `plant` table, or the robot file.
fn sim_error(file: &ScenarioFile, spec: &RobotSpec, e: SimError) -> RunError {
    let robot = |field: String, reason: String| {
        RunError::Robot(plant::SpecError {
            file: spec.source.clone(),
            field,
            reason,
        })
    };
    match e {
        SimError::Plant(p) if p.part == plant::Part::Scenario => {
            RunError::Scenario(ScenarioError {
                file: file.source.clone(),
                field: format!("plant.{}", p.field),
                reason: p.reason,
            })
        }
        SimError::Plant(p) if p.part == plant::Part::Robot => robot(p.field, p.reason),
        SimError::Config(c) => robot(c.field, c.reason),
        SimError::Boot(BootError::Geometry(g)) => robot(
            "thrusters".into(),
            format!("the jets as laid out cannot be allocated: {g}"),
        ),
        SimError::Boot(BootError::Control(c)) => {
            robot(String::new(), format!("no flight model: {c}"))
        }
        SimError::Boot(BootError::Param(id, e)) => {
            let field = match id {
                ParamId::ValveOpenDelay => "thrusters[0].open_delay",
                ParamId::ValveCloseDelay => "thrusters[0].close_delay",
                ParamId::ValveMinOn => "thrusters[0].min_on_time",
                _ => "arms",
            };
            let p = id.spec();
            robot(
                field.into(),
                format!(
                    "the flight software's parameter {id} refuses it ({e:?}): its bounds are {} \
                     to {} {}",
                    p.min, p.max, p.unit
                ),
            )
        }
        other => RunError::Sim(other),
    }
}

impl Run {
    /// Builds the simulation for `file` on the robot `spec`, the flight software in this
    /// process.
    pub fn new(file: ScenarioFile, spec: &RobotSpec, opts: &RunOptions) -> Result<Self, RunError> {
        Self::placed(file, spec, opts, &Placement::InProcess)
    }

    /// As [`Run::new`], the flight software where `placement` says.
    pub fn placed(
        file: ScenarioFile,
        spec: &RobotSpec,
        opts: &RunOptions,
        placement: &Placement,
    ) -> Result<Self, RunError> {
        Self::build(
            file,
            spec,
            None,
            opts,
            placement,
            PlantConfig::default(),
            None,
        )
    }

    /// As [`Run::placed`], the space link (when the scenario flies frames) keyed with `space`
    /// at both ends instead of the public [`crate::spacelink::TEST_KEY`].
    pub fn placed_keyed(
        file: ScenarioFile,
        spec: &RobotSpec,
        opts: &RunOptions,
        placement: &Placement,
        space: &crate::link::SpaceKey,
    ) -> Result<Self, RunError> {
        Self::build(
            file,
            spec,
            None,
            opts,
            placement,
            PlantConfig::default(),
            Some(space),
        )
    }

    /// As [`Run::new`], the plant integrated with `integration` (its seed replaced by the
    /// options'): for the speed benchmark, which flies [`PlantConfig::reference`] beside the
    /// default.
    pub fn with_integration(
        file: ScenarioFile,
        spec: &RobotSpec,
        opts: &RunOptions,
        integration: &PlantConfig,
    ) -> Result<Self, RunError> {
        Self::build(
            file,
            spec,
            None,
            opts,
            &Placement::InProcess,
            *integration,
            None,
        )
    }

    /// As [`Run::new`], with the flight software's model from `model` (its robot file and its
    /// copy of the scenario, whose objects it knows) instead of the plant's own files.
    pub fn with_model(
        file: ScenarioFile,
        spec: &RobotSpec,
        model: (&ScenarioFile, &RobotSpec),
        opts: &RunOptions,
    ) -> Result<Self, RunError> {
        Self::build(
            file,
            spec,
            Some(model),
            opts,
            &Placement::InProcess,
            PlantConfig::default(),
            None,
        )
    }

    fn build(
        file: ScenarioFile,
        spec: &RobotSpec,
        model: Option<(&ScenarioFile, &RobotSpec)>,
        opts: &RunOptions,
        placement: &Placement,
        integration: PlantConfig,
        space: Option<&crate::link::SpaceKey>,
    ) -> Result<Self, RunError> {
        let frames = file.ground_link.space_link == crate::scenario::SpaceLinkMode::Frames;
        let space = frames.then(|| {
            space.copied().unwrap_or(crate::link::SpaceKey {
                key: crate::spacelink::TEST_KEY,
                first_arsn: 1,
            })
        });
        let duration = opts.duration.unwrap_or(file.duration);
        crate::scenario::ranges::check("duration", duration).map_err(|(field, reason)| {
            RunError::Scenario(ScenarioError {
                file: file.source.clone(),
                field,
                reason,
            })
        })?;
        // A station point where the base cannot stand would drive it into the table's edge
        // (and trip FDIR falsely); the command's own range is the whole table.
        let (t, r) = (&file.plant.table, spec.base.radius);
        for a in &file.timeline {
            if let Action::Command(Command::SetStationPoint { x, y, .. }) = a.action
                && (x.abs() + r > t.width / 2.0 || y.abs() + r > t.length / 2.0)
            {
                return Err(RunError::Scenario(ScenarioError {
                    file: file.source.clone(),
                    field: "timeline".into(),
                    reason: format!(
                        "set_station_point at {} s: the base (radius {r} m) at ({x}, {y}) m is \
                         not on the {} m × {} m table (|x| ≤ {:.3} m, |y| ≤ {:.3} m)",
                        a.at,
                        t.width,
                        t.length,
                        t.width / 2.0 - r,
                        t.length / 2.0 - r
                    ),
                }));
            }
        }
        let config = PlantConfig {
            seed: opts.seed,
            ..integration
        };
        // The flight clock on the mission's time scale, from the scenario's epoch.
        let origin = crate::sim::time_origin(file.epoch_ns);
        let mut sim = match model {
            None => Simulation::with_space_link(
                spec,
                &file.plant,
                &config,
                spec,
                |c| control_config(&file, c),
                placement,
                crate::sim::FlightBoot {
                    space: space.as_ref(),
                    origin,
                },
            )
            .map_err(|e| sim_error(&file, spec, e))?,
            Some((mfile, mspec)) => Simulation::with_space_link(
                spec,
                &file.plant,
                &config,
                mspec,
                |c| control_config(mfile, c),
                placement,
                crate::sim::FlightBoot {
                    space: space.as_ref(),
                    origin,
                },
            )
            // A plant error is the plant's files'; every other is the model's.
            .map_err(|e| match e {
                SimError::Plant(_) => sim_error(&file, spec, e),
                e => sim_error(mfile, mspec, e),
            })?,
        };
        let at = |t: f64| Instant::from_nanos((t * 1e9).round() as u64);
        sim.set_dropouts(
            file.link
                .dropouts
                .iter()
                .map(|d| (at(d.start), at(d.end)))
                .collect(),
        );
        let i = file.plant.initial.base;
        let link = file.ground_link;
        let channels = link.channels();
        let seed = u64::from(link.seed) ^ opts.seed.rotate_left(17);
        Ok(Self {
            sim,
            ground: GroundStation::new(link.resend_timeout, link.max_resends as usize)
                .with_origin(origin),
            up: Channel::new(channels.uplink, seed),
            down: Channel::new(channels.downlink, seed ^ 0x5EED_D0E5),
            end: Instant::from_nanos((duration * 1e9).round() as u64),
            next_action: 0,
            station: Pose2 {
                x: i.x,
                y: i.y,
                theta: i.theta,
            },
            tick: 0,
            unpaired: 0,
            // The samples of the judging delay and of the second judged at once.
            unjudged: VecDeque::with_capacity(
                ((JUDGE_AFTER + 2.0) * 1000.0 / SAMPLE_EVERY as f64) as usize,
            ),
            judges: Judges::new(&file.criteria),
            gas_used: 0.0,
            kept: None,
            events: Vec::new(),
            pending: BTreeMap::new(),
            accepted: 0,
            rejected: 0,
            arrived: Vec::new(),
            peak_applied: [0.0; JOINT_COUNT],
            timing: TickTiming::default(),
            log: None,
            remote: None,
            radio: None,
            packets: None,
            timeline: true,
            from_radio: Vec::new(),
            space: space.map(|k| crate::spacelink::SpaceLink::new(&k.key, k.first_arsn)),
            file,
        })
    }

    /// The space link, when the scenario flies frames.
    pub fn space_link(&self) -> Option<&crate::spacelink::SpaceLink> {
        self.space.as_ref()
    }

    /// Where telecommand packets go: the space link's frames, or straight onto the uplink.
    fn uplink(&mut self) -> &mut dyn crate::ground::Uplink {
        match &mut self.space {
            Some(s) => s,
            None => &mut self.up,
        }
    }

    /// Opens the radio to an outside ground system from now on: its telecommands go up through
    /// the scenario's link, every telemetry packet the ground receives goes out to it. The
    /// in-process ground station then numbers its own from [`crate::radio::INPROC_SEQ_START`].
    ///
    /// A framed radio ([`crate::radio::Radio::open_framed`]) on a run that flies frames hands
    /// the space link to the outside ground system ([`crate::spacelink::SpaceLink::serve_outside`]):
    /// its TC frames go up as they are, every TM frame goes out to it.
    pub fn attach_radio(&mut self, radio: crate::radio::Radio) {
        self.ground
            .start_sequence_at(crate::radio::INPROC_SEQ_START);
        if radio.is_framed()
            && let Some(s) = &mut self.space
        {
            s.serve_outside();
        }
        self.radio = Some(radio);
    }

    /// The outside ground system's endpoint, if one is open.
    pub fn radio(&self) -> Option<&crate::radio::Radio> {
        self.radio.as_ref()
    }

    /// Writes every packet to `files` from now on.
    pub fn attach_packets(&mut self, files: crate::radio::PacketFiles) {
        self.packets = Some(files);
    }

    /// Takes the packet files out (to finish them).
    pub fn take_packets(&mut self) -> Option<crate::radio::PacketFiles> {
        self.packets.take()
    }

    /// Flies the scenario's timeline (the default) or not: without it the robot is commanded
    /// from outside alone.
    pub fn set_timeline(&mut self, on: bool) {
        self.timeline = on;
    }

    /// Logs the run to `log` from now on.
    pub fn attach_log(&mut self, mut log: RunLog) {
        // Before the first tick, the initial state: the log starts with a whole scene, at its
        // first instant, which is where a viewer opens it.
        if self.tick == 0 {
            log.tick(0, &self.sim, &self.timing);
        }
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

    /// Whether the run has reached its end, or cannot go on (its flight computer's link failed).
    pub fn done(&self) -> bool {
        self.sim.time() >= self.end || self.sim.link_error().is_some()
    }

    /// Ends the run with the flight computer, keeping its own summary for the report.
    pub fn finish(&mut self) -> Result<(), crate::link::LinkError> {
        if let Some(s) = self.sim.finish()? {
            self.remote = Some(s);
        }
        Ok(())
    }

    /// The station point last sent.
    pub fn station_point(&self) -> Pose2 {
        self.station
    }

    /// One base tick: due ground actions, the simulation step, the downlink, the measurements.
    pub fn step(&mut self) {
        let now = self.sim.time();
        let recording = self.radio.is_some() || self.packets.is_some() || self.log.is_some();
        if recording && self.tick == 0 {
            self.up.tap();
            self.down.tap();
            if let Some(s) = &mut self.space {
                s.tap();
            }
        }
        let ahead = self.file.ground_link.upload == Upload::Ahead;
        if ahead && self.tick == 0 && self.timeline {
            self.upload_ahead();
        }
        if !self.timeline {
            self.next_action = self.file.timeline.len();
        }
        self.take_outside_commands();
        while let Some(a) = self.file.timeline.get(self.next_action) {
            if Instant::from_nanos((a.at * 1e9).round() as u64) > now {
                break;
            }
            let cmd = match a.action {
                // Uploaded at the start; its station point counts from its release.
                Action::Command(c) if ahead => {
                    if let Command::SetStationPoint { x, y, theta } = c {
                        self.station = Pose2 { x, y, theta };
                    }
                    self.next_action += 1;
                    continue;
                }
                Action::Command(c) => c,
                // The pose the flight software last reported; none yet, nothing to hold.
                Action::HoldHere => match self.ground.view.latest_estimate() {
                    Some(p) => Command::set_station_point(p),
                    None => {
                        self.next_action += 1;
                        continue;
                    }
                },
            };
            self.send(&cmd);
            self.next_action += 1;
        }
        let mut arrived = std::mem::take(&mut self.arrived);
        arrived.clear();
        let took = match &mut self.space {
            None => exchange(
                &mut self.sim,
                &mut self.ground,
                &mut self.up,
                &mut self.down,
                &mut arrived,
            ),
            Some(space) => exchange_framed(
                &mut self.sim,
                &mut self.ground,
                space,
                (&mut self.up, &mut self.down),
                &mut arrived,
            ),
        }
        .as_secs_f64();
        self.account(took);
        self.tick += 1;
        self.record_packets();
        let t = self.sim.time().as_secs_f64();
        // What the ground station read in the downlink's packets: all the ground knows.
        for record in &arrived {
            match *record {
                Record::Event(e) => {
                    let seen = SeenEvent {
                        t: e.time.as_secs_f64(),
                        id: e.id(),
                        severity: e.severity(),
                        args: e.args,
                    };
                    if let Some(log) = &mut self.log {
                        log.event(&seen, t);
                    }
                    self.events.push(seen);
                }
                Record::Verification {
                    request,
                    stage,
                    result,
                    own_repeat,
                } => {
                    let seq = request.seq();
                    if !self.pending.contains_key(&seq) {
                        // Already closed, or a packet refused before it could be told.
                        if request == fsw::pus::RequestId::NONE {
                            self.rejected += 1;
                        }
                        continue;
                    }
                    let last = stage == Stage::Completed || result.is_err();
                    // A repeat refusal is the first one's end only if it is of this ground's
                    // own resend: the ground station said so (`own_repeat`).
                    match (stage, result) {
                        // A resend refused as a repeat of itself: the first one's end, its
                        // reports lost.
                        (_, Err(fsw::cmd::Reject::Duplicate { failed: None, .. }))
                            if own_repeat =>
                        {
                            self.accepted += 1
                        }
                        // Sent once, or another sender's command ran under its count: counted
                        // by the ground station as a command it never sent.
                        (_, Err(fsw::cmd::Reject::Duplicate { .. })) if !own_repeat => {
                            self.rejected += 1
                        }
                        (Stage::Completed, Ok(())) => self.accepted += 1,
                        (_, Err(_)) => self.rejected += 1,
                        _ => {}
                    }
                    let issued = if last {
                        self.pending.remove(&seq)
                    } else {
                        self.pending.get(&seq).cloned()
                    };
                    if stage != Stage::Started
                        && let Some(log) = &self.log
                    {
                        log.verification(t, seq, stage, result, own_repeat, issued.as_ref());
                    }
                }
                Record::Housekeeping(hk) => {
                    let paired = self.pair(&hk);
                    if let Some(log) = &mut self.log {
                        log.housekeeping(&hk, paired.as_ref(), t);
                    }
                }
            }
        }
        self.arrived = arrived;
        if self.tick.is_multiple_of(SAMPLE_EVERY) {
            let truth = self.sim.plant.truth();
            for j in 0..JOINT_COUNT {
                self.peak_applied[j] = self.peak_applied[j].max(truth.joint_torques[j].abs());
            }
            let robot = self.sim.plant.robot_momentum();
            let sample = Sample {
                t,
                mode: Mode::Safe,
                mode_since: 0.0,
                base: truth.state.base,
                estimate: None,
                station: self.station,
                com: robot.com,
                com_velocity: robot.com_velocity,
                tips: truth.tips,
                tip_error: None,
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
                object_theta: truth.objects.first().map(|o| o.pose.theta),
                gripper_cmd: self.sim.actuators().gripper_extend,
                squeeze: squeeze(&truth),
            };
            self.gas_used = sample.gas_used;
            self.unjudged.push_back(sample);
            // Once a second: a sample judged the downlink's mode timeline of its instant.
            if self
                .unjudged
                .front()
                .is_some_and(|s| s.t < t - JUDGE_AFTER - 1.0)
            {
                self.judge_before(t - JUDGE_AFTER);
            }
        }
        if let Some(log) = &mut self.log {
            log.tick(self.tick, &self.sim, &self.timing);
        }
    }

    /// Puts a housekeeping report's estimate or references beside the truth of the instant
    /// they are of; what it measured there, for the log.
    fn pair(&mut self, hk: &Housekeeping) -> Option<Paired> {
        let (estimate, flown) = (hk.estimate(), hk.references());
        if estimate.is_none() && flown.is_none() {
            return None;
        }
        let Some(at) = hk.fast_cycle_time() else {
            self.unpaired += 1;
            return None;
        };
        let i = self.unjudged.partition_point(|s| s.t < at - 0.5e-6);
        let Some(s) = self
            .unjudged
            .get_mut(i)
            .filter(|s| (s.t - at).abs() < 0.5e-6)
        else {
            self.unpaired += 1;
            return None;
        };
        let mut paired = Paired {
            t: at,
            ..Paired::default()
        };
        if let Some((pose, velocity)) = estimate {
            s.estimate = Some(pose);
            paired.estimate = Some(EstimateCheck {
                pose,
                velocity,
                error: dist(xy(&s.base), xy(&pose)),
                angle_error: wrap(s.base.theta - pose.theta),
            });
        }
        if let Some(flown) = flown {
            let tips = flown
                .tips
                .map(|d| core::array::from_fn(|a| dist(s.tips[a], d[a])));
            s.tip_error = Some(tips);
            let object_error = match (flown.object, s.objects.first(), s.object_theta) {
                (Some(d), Some(&(com, _)), Some(theta)) => {
                    (dist(com, xy(&d)), wrap(theta - d.theta))
                }
                _ => (0.0, 0.0),
            };
            let base_error = match flown.base {
                Some((point, d)) => {
                    let at = match point {
                        BasePoint::Origin => xy(&s.base),
                        BasePoint::CentreOfMass => s.com,
                    };
                    (dist(at, xy(&d)), wrap(s.base.theta - d.theta))
                }
                None => (0.0, 0.0),
            };
            paired.references = Some(ReferenceCheck {
                flown,
                tip_error: tips.unwrap_or_default(),
                object_error,
                base_error,
            });
        }
        Some(paired)
    }

    /// Judges the samples older than `t` (s) with the mode the downlink told of at each.
    fn judge_before(&mut self, t: f64) {
        let timeline = self.ground.view.mode_timeline();
        let specs: Vec<KindSpec> = self.file.criteria.iter().map(|c| c.kind.spec()).collect();
        while self.unjudged.front().is_some_and(|s| s.t < t) {
            let Some(mut s) = self.unjudged.pop_front() else {
                break;
            };
            with_mode(&mut s, &timeline);
            self.judges.take(&self.file.criteria, &specs, &s);
            if let Some(kept) = &mut self.kept {
                kept.push(s);
            }
        }
    }

    /// Keeps every sample once judged, with its mode, for [`Run::kept_samples`]: a check of the
    /// judging as it goes against [`evaluate_for`] over the whole run. Memory grows with the
    /// run then.
    pub fn keep_samples(&mut self) {
        self.kept.get_or_insert_with(Vec::new);
    }

    /// The samples judged so far and those waiting, with the mode the downlink told of at each,
    /// when [`Run::keep_samples`] was called at the start.
    pub fn kept_samples(&self) -> Option<Vec<Sample>> {
        let timeline = self.ground.view.mode_timeline();
        let kept = self.kept.as_ref()?;
        let waiting = self.unjudged.iter().map(|s| {
            let mut s = s.clone();
            with_mode(&mut s, &timeline);
            s
        });
        Some(kept.iter().cloned().chain(waiting).collect())
    }

    fn account(&mut self, took: f64) {
        let due = self.sim.flight().due;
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
        let up: &mut dyn crate::ground::Uplink = match &mut self.space {
            Some(s) => s,
            None => &mut self.up,
        };
        let seq = self.ground.send(t, cmd, up);
        let (name, args) = describe(cmd);
        let issued = Issued { t, name, args };
        if let Some(log) = &self.log {
            log.issued(t, seq, &issued);
        }
        self.pending.insert(seq, issued);
    }

    /// Telecommands from the outside ground system onto the uplink, each remembered by its
    /// sequence count for its verification like the ground station's own.
    fn take_outside_commands(&mut self) {
        let Some(radio) = &mut self.radio else {
            return;
        };
        let mut tcs = std::mem::take(&mut self.from_radio);
        tcs.clear();
        radio.poll_tc(&mut tcs);
        let t = self.sim.time().as_secs_f64();
        let outside = self.space.as_ref().is_some_and(|s| s.is_outside());
        for unit in &tcs {
            let packet;
            let tc = if outside {
                // A TC frame, through the link model as it came; the robot judges it. The
                // record keeps the telecommand in it, when the ground can read it.
                self.up.send(t, unit);
                let read = self.space.as_mut().and_then(|s| s.read_outside_tc(t, unit));
                match read {
                    Some(p) => {
                        packet = p;
                        &packet[..]
                    }
                    None => continue,
                }
            } else {
                self.uplink().send(t, unit);
                &unit[..]
            };
            // A schedule insert's commands are verified on board under their own counts
            // when released: remembered like the insert.
            let inside = crate::radio::activities(tc);
            for (packet, how) in core::iter::once((tc, "from outside"))
                .chain(inside.into_iter().map(|p| (p, "from outside, scheduled")))
            {
                self.ground.track_outside(t, packet);
                let seq = fsw::pus::RequestId::of(packet).seq();
                let (name, args) = crate::radio::describe_tc(packet);
                let issued = Issued {
                    t,
                    name,
                    args: format!("{args} ({how})").trim_start().to_string(),
                };
                if let Some(log) = &self.log {
                    log.issued(t, seq, &issued);
                }
                self.pending.insert(seq, issued);
            }
        }
        self.from_radio = tcs;
    }

    /// The packets of the tick just flown: telemetry as the ground received it out to the
    /// outside ground system, both ways into the log and the packet files.
    fn record_packets(&mut self) {
        let (mut down, mut up) = (self.down.take_tapped(), self.up.take_tapped());
        if let Some(s) = &mut self.space {
            // The frames were tapped above; the record keeps the packets in them.
            (down.received, up.sent) = {
                let t = s.take_tapped();
                (t.received, t.sent)
            };
            // An outside ground flying the link gets the TM frames themselves.
            for f in s.take_outside_frames() {
                if let Some(r) = &mut self.radio {
                    r.send_tm(&f);
                }
            }
        }
        let framed = self.radio.as_ref().is_some_and(|r| r.is_framed());
        for (t, p) in &down.received {
            if let Some(r) = &mut self.radio
                && !framed
            {
                r.send_tm(p);
            }
            if let Some(f) = &mut self.packets {
                f.tm(p);
            }
            if let Some(log) = &mut self.log {
                // On the flight clock, as the run's other times (the packet holds TAI).
                let obt = packet_time(p, self.sim.time_origin());
                log.radio(true, *t, obt, p);
            }
        }
        for (t, p) in &up.sent {
            if let Some(f) = &mut self.packets {
                f.tc(p);
            }
            if let Some(log) = &mut self.log {
                log.radio(false, *t, *t, p);
            }
        }
    }

    /// Uploads the timeline's commands now as PUS 11,4 inserts, each remembered for its
    /// response like a live command; the inserts too, as `schedule_insert`.
    fn upload_ahead(&mut self) {
        let t = self.sim.time().as_secs_f64();
        let list: Vec<(f64, Command)> = self
            .file
            .timeline
            .iter()
            .filter_map(|a| match a.action {
                Action::Command(c) => Some((a.at, c)),
                Action::HoldHere => None,
            })
            .collect();
        let up: &mut dyn crate::ground::Uplink = match &mut self.space {
            Some(s) => s,
            None => &mut self.up,
        };
        let seqs = self.ground.upload(t, &list, up);
        let mut inserts: BTreeMap<u16, usize> = BTreeMap::new();
        for ((seq, insert), (at, cmd)) in seqs.iter().zip(&list) {
            *inserts.entry(*insert).or_default() += 1;
            let (name, args) = describe(cmd);
            let issued = Issued {
                t,
                name,
                args: format!("{args} (scheduled for {at} s)")
                    .trim_start()
                    .to_string(),
            };
            if let Some(log) = &self.log {
                log.issued(t, *seq, &issued);
            }
            self.pending.insert(*seq, issued);
        }
        for (insert, n) in inserts {
            let issued = Issued {
                t,
                name: "schedule_insert",
                args: format!("activities={n}"),
            };
            if let Some(log) = &self.log {
                log.issued(t, insert, &issued);
            }
            self.pending.insert(insert, issued);
        }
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
        // The waiting samples judged on a copy: the run may go on.
        let timeline = self.ground.view.mode_timeline();
        let specs: Vec<KindSpec> = self.file.criteria.iter().map(|c| c.kind.spec()).collect();
        let mut judges = self.judges.clone();
        for s in &self.unjudged {
            let mut s = s.clone();
            with_mode(&mut s, &timeline);
            judges.take(&self.file.criteria, &specs, &s);
        }
        let outcomes = judges.outcomes(
            &self.file.criteria,
            &self.events,
            Totals {
                end,
                nominal: self.file.duration,
                gas_used: self.gas_used,
                rejected: self.rejected,
            },
        );
        let f = &judges.figures;
        let tip_error_rms = (f.tip_n > 0).then(|| (f.tip_sum / f.tip_n as f64).sqrt());
        let (tip_error_max, base_error_max, estimate_error_max) =
            (f.tip_max, f.base_max, f.estimate_max);
        let (max_exec, slips, overruns) = self.ground.view.timing.unwrap_or_default();
        let groups = core::array::from_fn(|i| (fsw::sched::ROBOT_GROUPS[i].name, max_exec[i]));
        let mut event_counts = BTreeMap::new();
        for e in &self.events {
            *event_counts.entry(event_name(e.id)).or_insert(0) += 1;
        }
        let mut report = Report {
            scenario: self.file.name.clone(),
            simulated: end,
            interrupted,
            outcomes,
            tip_error_rms,
            tip_error_max,
            base_error_max,
            estimate_error_max,
            gas_used: self.gas_used,
            peak_torque_cmd: self.ground.view.peak_torque,
            peak_torque_applied: self.peak_applied,
            groups,
            slips,
            overruns,
            housekeeping: self.ground.view.reports,
            unpaired: self.unpaired,
            timing: self.timing,
            final_mode: self.ground.view.final_mode(),
            event_counts,
            commands: (self.accepted, self.rejected),
            unfinished: self.pending.len(),
            unfinished_first: {
                let mut open: Vec<(&u16, &Issued)> = self.pending.iter().collect();
                open.sort_by(|a, b| a.1.t.total_cmp(&b.1.t).then(a.0.cmp(b.0)));
                open.iter()
                    .take(5)
                    .map(|(seq, c)| {
                        format!("seq {seq} {}({}) sent at {:.3} s", c.name, c.args, c.t)
                    })
                    .collect()
            },
            undecodable_events: self.ground.bad_crc + self.ground.undecodable,
            placement: self.sim.placement(),
            digest: self.sim.digest(),
            remote: self.remote,
            link: {
                let l = self.sim.link_stats();
                LinkFigures {
                    p50: l.quantile(0.5).unwrap_or(0.0),
                    p99: l.quantile(0.99).unwrap_or(0.0),
                    max: l.max(),
                    late: l.late,
                    lost: l.lost,
                    discarded: self.sim.discarded(),
                    dropped: l.dropped,
                }
            },
            link_error: self.sim.link_error().map(|e| e.to_string()),
            integrity: Vec::new(),
        };
        report.integrity = integrity(
            report.link_error.as_deref(),
            report.digest,
            self.sim.ticks_sent(),
            report.remote.as_ref(),
            &report.link,
            self.sim.link_dropped(),
            self.ground.foreign,
        );
        report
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

/// A pose's position.
fn xy(p: &Pose2) -> [f64; 2] {
    [p.x, p.y]
}

fn dist(a: [f64; 2], b: [f64; 2]) -> f64 {
    (a[0] - b[0]).hypot(a[1] - b[1])
}

fn span(from: f64, to: Option<f64>) -> String {
    match to {
        Some(to) => format!("{from}–{to} s"),
        None => format!("{from} s–end"),
    }
}

/// A criterion kind's declaration: how its table is written (window and bound keys, unit) and
/// how it is judged (family, label, per-sample measure). Its file name and parameters are read in
/// `scenario`; everything else about a kind is here, in [`Kind::spec`].
pub(crate) struct KindSpec {
    /// The keys of its window.
    pub window: WindowKeys,
    /// The key of its bound.
    pub bound: BoundKey,
    /// Unit of the measured value and of the bound.
    pub unit: Unit,
    /// What it measures, as the summary names it before the window (`base position error`).
    pub label: String,
    /// How it is judged.
    pub family: Family,
}

/// A per-sample value: (the window's first sample, the sample) → the value; `None` where the
/// sample has nothing to measure.
pub(crate) type Measure = Box<dyn Fn(&Sample, &Sample) -> Option<f64>>;

/// A condition on one sample.
pub(crate) type Condition = Box<dyn Fn(&Sample) -> bool>;

/// How a criterion is judged: one evaluation function per family.
pub(crate) enum Family {
    /// The worst per-sample value in the window against the bound: the largest against `≤`,
    /// the smallest against `≥` ([`worst`]).
    Worst(Measure),
    /// The RMS of the per-sample values (one per arm) in the window against the bound; a sample
    /// without values fails the criterion, `missing` says why ([`rms`]).
    Rms {
        values: fn(&Sample) -> Option<Option<[f64; 2]>>,
        missing: &'static str,
    },
    /// The first sample at or after the window's start that meets the condition, against the
    /// deadline ([`first_time`]).
    FirstSample(Condition),
    /// The first time at or after the window's start that the flight software emits the event,
    /// against the deadline ([`first_time`]).
    FirstEvent(EventId),
    /// Time in the window spent in a state not tolerated; `what` names the state in the
    /// threshold, `note` tells of the first sample in it ([`time_in`]).
    TimeIn {
        state: Condition,
        what: &'static str,
        note: fn(&Sample) -> String,
    },
    /// Times the flight software emits the event in the window ([`event_count`]).
    EventCount(EventId),
    /// A total over the run ([`run_total`]). `pro_rata`: the bound is for the scenario's
    /// nominal duration and grows in proportion for a longer run (gas is drawn all along); else
    /// it holds for any length (commands come from a timeline within the nominal duration).
    Total {
        total: fn(&RunTotals) -> f64,
        pro_rata: bool,
    },
}

/// Totals over the whole run.
pub(crate) struct RunTotals {
    /// Gas drawn by the jets (kg).
    pub gas_used: f64,
    /// Ground commands the flight software rejected.
    pub commands_rejected: u32,
}

impl KindSpec {
    /// The worst of `measure` over `from`–`to`, against `max` or `min` as `bound` says.
    fn worst(
        bound: BoundKey,
        unit: Unit,
        label: impl Into<String>,
        measure: impl Fn(&Sample, &Sample) -> Option<f64> + 'static,
    ) -> Self {
        Self {
            window: WindowKeys::FromTo,
            bound,
            unit,
            label: label.into(),
            family: Family::Worst(Box::new(measure)),
        }
    }

    /// The first time `condition` holds, by `by`; searched from `after` if `window` says so.
    fn first_sample(
        window: WindowKeys,
        label: String,
        condition: impl Fn(&Sample) -> bool + 'static,
    ) -> Self {
        Self {
            window,
            bound: BoundKey::By,
            unit: Unit::Second,
            label,
            family: Family::FirstSample(Box::new(condition)),
        }
    }

    /// Over `from`–`to`, tolerating nothing (bound 0).
    fn tolerating_nothing(unit: Unit, label: String, family: Family) -> Self {
        Self {
            window: WindowKeys::FromTo,
            bound: BoundKey::Zero,
            unit,
            label,
            family,
        }
    }

    /// A run total held to `max`, pro rata for a run longer than nominal if `pro_rata`.
    fn total(unit: Unit, label: &str, pro_rata: bool, total: fn(&RunTotals) -> f64) -> Self {
        Self {
            window: WindowKeys::None,
            bound: BoundKey::Max,
            unit,
            label: label.into(),
            family: Family::Total { total, pro_rata },
        }
    }
}

impl Kind {
    /// What the kind is judged from.
    pub fn source(&self) -> Source {
        match self {
            Kind::EstimateError | Kind::TipErrorRms | Kind::TipErrorMax => Source::TruthVsDownlink,
            Kind::ModeReached { .. }
            | Kind::ModeHeld { .. }
            | Kind::EventSeen { .. }
            | Kind::EventAbsent { .. }
            | Kind::CommandsRejected => Source::Downlink,
            _ => Source::Truth,
        }
    }

    /// What the kind measures and how it is judged: the one table of kinds.
    pub(crate) fn spec(&self) -> KindSpec {
        use BoundKey::{Max, Min};
        match *self {
            Kind::BasePositionError => {
                KindSpec::worst(Max, Unit::Metre, "base position error", |_, s| {
                    Some(dist(xy(&s.base), xy(&s.station)))
                })
            }
            Kind::BaseAttitudeError => {
                KindSpec::worst(Max, Unit::Radian, "base attitude error", |_, s| {
                    Some(wrap(s.base.theta - s.station.theta).abs())
                })
            }
            Kind::ComError => KindSpec::worst(Max, Unit::Metre, "centre-of-mass error", |_, s| {
                Some(dist(s.com, xy(&s.station)))
            }),
            Kind::EstimateError => {
                KindSpec::worst(Max, Unit::Metre, "base estimate error", |_, s| {
                    Some(dist(xy(&s.base), xy(&s.estimate?)))
                })
            }
            Kind::TipErrorRms => KindSpec {
                window: WindowKeys::FromToUntilGrasp,
                bound: Max,
                unit: Unit::Metre,
                label: "tip error, RMS".into(),
                family: Family::Rms {
                    values: |s| s.tip_error,
                    missing: "tips not under control",
                },
            },
            Kind::TipErrorMax => KindSpec {
                window: WindowKeys::FromToUntilGrasp,
                ..KindSpec::worst(Max, Unit::Metre, "tip error, max", |_, s| {
                    s.tip_error.flatten().map(|e| e[0].max(e[1]))
                })
            },
            Kind::LinearMomentumDrift => KindSpec::worst(
                Max,
                Unit::NewtonSecond,
                "linear momentum drift",
                |start, s| Some(dist(s.linear, start.linear)),
            ),
            Kind::AngularMomentumDrift => KindSpec::worst(
                Max,
                Unit::NewtonMetreSecond,
                "angular momentum drift",
                |start, s| Some((s.angular - start.angular).abs()),
            ),
            Kind::ModeReached { mode } => KindSpec::first_sample(
                WindowKeys::After,
                format!("mode {} reached", mode_name(mode)),
                move |s| s.mode == mode,
            ),
            Kind::ModeHeld { mode } => KindSpec::tolerating_nothing(
                Unit::Second,
                format!("mode {} held", mode_name(mode)),
                Family::TimeIn {
                    state: Box::new(move |s| s.mode != mode),
                    what: "out of mode",
                    note: |s| format!("left for {} at {:.2} s", mode_name(s.mode), s.t),
                },
            ),
            Kind::EventSeen { event } => KindSpec {
                window: WindowKeys::After,
                bound: BoundKey::By,
                unit: Unit::Second,
                label: format!("event {}", event_name(event)),
                family: Family::FirstEvent(event),
            },
            Kind::EventAbsent { event } => KindSpec::tolerating_nothing(
                Unit::Events,
                format!("no event {}", event_name(event)),
                Family::EventCount(event),
            ),
            Kind::GasUsed => {
                KindSpec::total(Unit::Kilogram, "gas used by the jets", true, |t| t.gas_used)
            }
            Kind::GrippersEngaged { count } => KindSpec::first_sample(
                WindowKeys::None,
                format!("{count} gripper(s) engaged"),
                move |s| s.engaged >= count,
            ),
            Kind::GripperMissed { gripper } => KindSpec::first_sample(
                WindowKeys::None,
                format!("gripper {gripper} miss reported"),
                move |s| s.missed[gripper],
            ),
            Kind::GripperRetracted { gripper } => KindSpec::first_sample(
                WindowKeys::After,
                format!("gripper {gripper} drive released"),
                move |s| s.gripper_cmd & (1 << gripper) == 0,
            ),
            Kind::SqueezeError { force } => KindSpec::worst(
                Max,
                Unit::Newton,
                format!("squeeze error from {force} N"),
                // Not held by both grippers: no squeeze, which no bound admits.
                move |_, s| Some(s.squeeze.map_or(f64::INFINITY, |q| (q - force).abs())),
            ),
            Kind::NothingHeld => KindSpec::tolerating_nothing(
                Unit::Second,
                "nothing held".into(),
                Family::TimeIn {
                    state: Box::new(|s| s.engaged > 0),
                    what: "held",
                    note: |_| String::new(),
                },
            ),
            Kind::ObjectClearance { object } => KindSpec::worst(
                Min,
                Unit::Metre,
                format!("base clear of object {object}"),
                move |_, s| s.objects.get(object).map(|o| dist(o.0, xy(&s.base))),
            ),
            Kind::ObjectError { object, x, y } => KindSpec::worst(
                Max,
                Unit::Metre,
                format!("object {object} distance from ({x}, {y}) m"),
                move |_, s| s.objects.get(object).map(|o| dist(o.0, [x, y])),
            ),
            Kind::RelativeSpeed { object } => KindSpec::worst(
                Max,
                Unit::MetrePerSecond,
                format!("object {object} held, speed relative to robot"),
                // Only a held object counts: a loose one that happens to drift slowly does not.
                move |_, s| {
                    s.objects.get(object).map(|o| {
                        if s.engaged > 0 {
                            dist(o.1, s.com_velocity)
                        } else {
                            f64::INFINITY
                        }
                    })
                },
            ),
            Kind::CommandsRejected => {
                KindSpec::total(Unit::Commands, "commands rejected", false, |t| {
                    f64::from(t.commands_rejected)
                })
            }
        }
    }
}

/// Judges `c` on a run's measurements; `end` is the simulated time reached (s), which is also
/// taken as the scenario's nominal duration.
pub fn evaluate(
    c: &Criterion,
    samples: &[Sample],
    events: &[SeenEvent],
    end: f64,
    rejected: u32,
) -> Outcome {
    evaluate_for(c, samples, events, end, end, rejected)
}

/// Judges `c` on a run's measurements: `end` is the simulated time reached (s), `nominal` the
/// scenario's own duration (s), which a bound on a total over the run is written for.
pub fn evaluate_for(
    c: &Criterion,
    samples: &[Sample],
    events: &[SeenEvent],
    end: f64,
    nominal: f64,
    rejected: u32,
) -> Outcome {
    let spec = c.kind.spec();
    let (window, closed_at) = closed_at_grasp(c.window, samples);
    let judged = Judged {
        label: label_of(c, &spec),
        unit: spec.unit.symbol(),
        window,
        bound: c.bound,
        end,
    };
    let from = c.window.from;
    let outcome = match spec.family {
        Family::Worst(measure) => worst(judged, samples, &*measure),
        Family::Rms { values, missing } => rms(judged, samples, values, missing),
        Family::FirstSample(condition) => {
            let hit = samples.iter().find(|s| s.t >= from && condition(s));
            first_time(judged, hit.map(|s| s.t))
        }
        Family::FirstEvent(id) => first_event(judged, events, id),
        Family::TimeIn { state, what, note } => time_in(judged, samples, &*state, what, note),
        Family::EventCount(id) => event_count(judged, events, id),
        Family::Total { total, pro_rata } => {
            let totals = RunTotals {
                gas_used: samples.last().map_or(0.0, |s| s.gas_used),
                commands_rejected: rejected,
            };
            run_total(judged, total(&totals), pro_rata.then_some(nominal))
        }
    };
    finish(c, outcome, closed_at)
}

/// What `c` is called in the summary: the kind's label and its window.
fn label_of(c: &Criterion, spec: &KindSpec) -> String {
    match spec.window {
        WindowKeys::FromTo => format!("{} {}", spec.label, span(c.window.from, c.window.to)),
        WindowKeys::FromToUntilGrasp if c.window.until_grasp => format!(
            "{} {} until a grasp",
            spec.label,
            span(c.window.from, c.window.to)
        ),
        WindowKeys::FromToUntilGrasp => {
            format!("{} {}", spec.label, span(c.window.from, c.window.to))
        }
        WindowKeys::After => format!("{} after {} s", spec.label, c.window.from),
        WindowKeys::None => spec.label.clone(),
    }
}

/// `outcome` with its source and, for a window a grasp closed at `closed_at` (s), a note of it.
fn finish(c: &Criterion, mut outcome: Outcome, closed_at: Option<f64>) -> Outcome {
    outcome.source = c.kind.source();
    if let Some(t) = closed_at {
        let closed = format!("window closed by a grasp at {t:.3} s");
        outcome.note = if outcome.note.is_empty() {
            closed
        } else {
            format!("{}; {closed}", outcome.note)
        };
    }
    outcome
}

/// `w` as judged: a window `until_grasp` ends at the last sample before the first one with a
/// gripper engaged, if that comes before its `to`; then also the time of that grasp (s).
fn closed_at_grasp(w: Window, samples: &[Sample]) -> (Window, Option<f64>) {
    if !w.until_grasp {
        return (w, None);
    }
    let Some(i) = samples.iter().position(|s| s.engaged > 0) else {
        return (w, None);
    };
    let before = i.checked_sub(1).map_or(f64::NEG_INFINITY, |p| samples[p].t);
    match w.to {
        Some(to) if to <= before => (w, None),
        _ => (
            Window {
                to: Some(before),
                ..w
            },
            Some(samples[i].t),
        ),
    }
}

/// A criterion being judged: what every family needs besides the measurements.
struct Judged {
    label: String,
    unit: &'static str,
    window: Window,
    bound: Bound,
    /// Simulated time reached (s).
    end: f64,
}

impl Judged {
    /// The run ended before the window opened. Such a window cannot be judged; one the run cut
    /// short is judged on what ran.
    fn unreached(&self) -> bool {
        self.window.from >= self.end
    }

    fn outcome(
        self,
        threshold: String,
        measured: Option<f64>,
        verdict: Verdict,
        note: String,
    ) -> Outcome {
        Outcome {
            label: self.label,
            measured,
            threshold,
            unit: self.unit,
            verdict,
            note,
            source: Source::default(),
        }
    }

    fn not_applicable(self, threshold: String) -> Outcome {
        let note = format!("the run ended at {:.2} s", self.end);
        self.outcome(threshold, None, Verdict::NotApplicable, note)
    }

    fn verdict(&self, value: f64) -> Verdict {
        if self.bound.admits(value) {
            Verdict::Pass
        } else {
            Verdict::Fail
        }
    }

    /// The bound for people: `≤ 5.000 mm`, `≥ 940.000 mm`.
    fn bound_text(&self) -> String {
        let sign = match self.bound {
            Bound::AtMost(_) => "≤",
            Bound::AtLeast(_) => "≥",
        };
        format!("{sign} {}", display(Some(self.bound.limit()), self.unit))
    }
}

/// The worst per-sample value in the window against the bound: the largest against `≤`, the
/// smallest against `≥`. A window with nothing to measure in it fails.
fn worst(
    j: Judged,
    samples: &[Sample],
    measure: &dyn Fn(&Sample, &Sample) -> Option<f64>,
) -> Outcome {
    let threshold = j.bound_text();
    if j.unreached() {
        return j.not_applicable(threshold);
    }
    let mut in_window = samples.iter().filter(|s| j.window.contains(s.t)).peekable();
    let (mut found, mut n) = (None::<f64>, 0usize);
    if let Some(&first) = in_window.peek() {
        for s in in_window {
            if let Some(v) = measure(first, s) {
                n += 1;
                found = Some(found.map_or(v, |w| match j.bound {
                    Bound::AtMost(_) => w.max(v),
                    Bound::AtLeast(_) => w.min(v),
                }));
            }
        }
    }
    worst_of(j, threshold, found, n)
}

/// The worst value `found` over `n` samples, judged.
fn worst_of(j: Judged, threshold: String, found: Option<f64>, n: usize) -> Outcome {
    match found {
        Some(w) => {
            let verdict = j.verdict(w);
            j.outcome(threshold, Some(w), verdict, format!("{n} samples"))
        }
        None => j.outcome(
            threshold,
            None,
            Verdict::Fail,
            "nothing to measure in the window (mode not controlling it)".into(),
        ),
    }
}

/// The RMS of every per-arm value of the samples in the window against the bound; a sample
/// without values fails the criterion (the RMS of the others is still reported).
fn rms(
    j: Judged,
    samples: &[Sample],
    values: fn(&Sample) -> Option<Option<[f64; 2]>>,
    missing: &str,
) -> Outcome {
    let threshold = j.bound_text();
    if j.unreached() {
        return j.not_applicable(threshold);
    }
    let (mut sum, mut n, mut skipped) = (0.0, 0usize, 0usize);
    for s in samples.iter().filter(|s| j.window.contains(s.t)) {
        match values(s) {
            // Nothing came down for this instant.
            None => {}
            Some(Some(e)) => {
                sum += e[0] * e[0] + e[1] * e[1];
                n += 2;
            }
            Some(None) => skipped += 1,
        }
    }
    rms_of(j, threshold, (sum, n, skipped), missing)
}

/// The RMS of `n` values whose squares sum to `sum`, `skipped` samples without values, judged.
fn rms_of(
    j: Judged,
    threshold: String,
    (sum, n, skipped): (f64, usize, usize),
    missing: &str,
) -> Outcome {
    if n == 0 && skipped == 0 {
        let note = "nothing to measure in the window".to_string();
        return j.outcome(threshold, None, Verdict::Fail, note);
    }
    if n == 0 || skipped > 0 {
        let partial = (n > 0).then(|| (sum / n as f64).sqrt());
        let note = format!("{missing} in {skipped} samples of the window");
        return j.outcome(threshold, partial, Verdict::Fail, note);
    }
    let rms = (sum / n as f64).sqrt();
    let verdict = j.verdict(rms);
    j.outcome(threshold, Some(rms), verdict, format!("{} samples", n / 2))
}

/// `hit`, the first time (s) at or after the window's start that the condition held, against
/// the deadline: late fails, never fails, and not yet when the run ended before the deadline is
/// n/a.
fn first_time(j: Judged, hit: Option<f64>) -> Outcome {
    let by = j.bound.limit();
    let threshold = format!("by {by} s");
    let (verdict, note) = match hit {
        Some(t) if j.bound.admits(t) => (Verdict::Pass, String::new()),
        Some(_) => (Verdict::Fail, "too late".into()),
        None if by > j.end => (
            Verdict::NotApplicable,
            format!("not yet at {:.2} s, when the run ended", j.end),
        ),
        None => (Verdict::Fail, "never".into()),
    };
    j.outcome(threshold, hit, verdict, note)
}

/// Time the samples in the window spend in `state` (s), against the bound; the note tells of
/// the first sample in it.
fn time_in(
    j: Judged,
    samples: &[Sample],
    state: &dyn Fn(&Sample) -> bool,
    what: &str,
    note: fn(&Sample) -> String,
) -> Outcome {
    let threshold = format!("{} s {what}", j.bound.limit());
    if j.unreached() {
        return j.not_applicable(threshold);
    }
    let mut inside = samples
        .iter()
        .filter(|s| j.window.contains(s.t) && state(s));
    let first = inside.next();
    let count = first.map_or(0, |_| 1 + inside.count());
    time_in_of(j, threshold, count, first.map_or(String::new(), note))
}

/// `count` sample periods in the state, the first of them told of in `note`, judged.
fn time_in_of(j: Judged, threshold: String, count: usize, note: String) -> Outcome {
    let time = count as f64 * SAMPLE_EVERY as f64 * 1e-3;
    let verdict = j.verdict(time);
    j.outcome(threshold, Some(time), verdict, note)
}

/// The first time (s) at or after the window's start that the flight software emits `id`,
/// against the deadline.
fn first_event(j: Judged, events: &[SeenEvent], id: EventId) -> Outcome {
    let from = j.window.from;
    let hit = events.iter().find(|e| e.t >= from && e.id == id);
    first_time(j, hit.map(|e| e.t))
}

/// How many times the flight software emits `id` in the window, against the bound.
fn event_count(j: Judged, events: &[SeenEvent], id: EventId) -> Outcome {
    let threshold = if j.bound == Bound::AtMost(0.0) {
        "= 0".to_string()
    } else {
        j.bound_text()
    };
    if j.unreached() {
        return j.not_applicable(threshold);
    }
    let mut hits = events
        .iter()
        .filter(|e| e.id == id && j.window.contains(e.t));
    let first = hits.next();
    let count = first.map_or(0, |_| 1 + hits.count());
    let verdict = j.verdict(count as f64);
    let note = first.map_or(String::new(), |e| format!("first at {:.2} s", e.t));
    j.outcome(threshold, Some(count as f64), verdict, note)
}

/// A total over the run against the bound. With `nominal` (s), the bound is for a run of that
/// length: a longer run is held to it in proportion; a shorter one to the bound itself, which
/// a total that only grows cannot exceed then unless it would at the nominal length.
fn run_total(mut j: Judged, total: f64, nominal: Option<f64>) -> Outcome {
    let scaled = nominal.filter(|n| *n > 0.0 && j.end > n * (1.0 + 1e-9));
    let per = j.bound_text();
    if let Some(n) = scaled {
        j.bound = match j.bound {
            Bound::AtMost(b) => Bound::AtMost(b * j.end / n),
            Bound::AtLeast(b) => Bound::AtLeast(b * j.end / n),
        };
    }
    let threshold = match scaled {
        Some(n) => format!("{} ({per} per {n} s)", j.bound_text()),
        None => j.bound_text(),
    };
    let verdict = j.verdict(total);
    let note = match (nominal, scaled) {
        (_, Some(n)) => format!(
            "bound scaled from the nominal {n} s to the {:.2} s flown",
            j.end
        ),
        (Some(n), None) if j.end < n * (1.0 - 1e-9) => {
            format!(
                "bound for the nominal {n} s; the run ended at {:.2} s",
                j.end
            )
        }
        _ => String::new(),
    };
    j.outcome(threshold, Some(total), verdict, note)
}

/// One base tick between a ground station and the robot: the telecommands that have arrived go
/// up with the tick, the radio takes a telemetry packet if it is free by the tick's end (one at
/// a time: the next waits for the last to go out at the link's bandwidth), the ground receives
/// what has arrived by then (each packet decoded once, by the station, the downlink's only
/// reader; the [`Record`] of what it told is appended to `arrived` for a driver that logs it)
/// and resends what is overdue. Returns the
/// wall time the flight software's tick took.
pub fn exchange(
    sim: &mut Simulation,
    ground: &mut GroundStation,
    up: &mut Channel,
    down: &mut Channel,
    arrived: &mut Vec<Record>,
) -> std::time::Duration {
    let now = sim.time().as_secs_f64();
    while let Some(tc) = up.receive(now) {
        sim.uplink(&tc);
    }
    sim.grant_downlink(u8::from(down.is_free(now + sim.plant.dt())));
    let took = sim.step_timed();
    let now = sim.time().as_secs_f64();
    for p in &sim.output().downlink {
        down.send(now, p);
    }
    while let Some(bytes) = down.receive(now) {
        arrived.extend(ground.receive(now, &bytes));
    }
    ground.resend_due(now, up);
    took
}

/// [`exchange`] over the space link: the TC frames that have arrived go as received to the
/// flight computer, whose space link end (SDLS, FARM-1) hands their telecommands to dispatch;
/// the radio takes a TM frame from it when the downlink is free by the tick's end; the
/// ground's end reads them (the CLCW to FOP-1) and FOP-1 sends what is due, new or again.
pub fn exchange_framed(
    sim: &mut Simulation,
    ground: &mut GroundStation,
    space: &mut crate::spacelink::SpaceLink,
    (up, down): (&mut Channel, &mut Channel),
    arrived: &mut Vec<Record>,
) -> std::time::Duration {
    let now = sim.time().as_secs_f64();
    space.pump(now, up);
    while let Some(frame) = up.receive(now) {
        sim.uplink(&frame);
    }
    sim.grant_downlink(u8::from(down.is_free(now + sim.plant.dt())));
    let took = sim.step_timed();
    let now = sim.time().as_secs_f64();
    for f in &sim.output().downlink {
        down.send(now, f);
    }
    let mut packets = Vec::new();
    while let Some(frame) = down.receive(now) {
        space.on_ground(now, &frame, &mut packets);
    }
    for p in &packets {
        arrived.extend(ground.receive(now, p));
    }
    ground.resend_due(now, space);
    space.pump(now, up);
    took
}

/// What [`Judges::outcomes`] needs of the run besides the samples and events.
struct Totals {
    /// Simulated time reached (s).
    end: f64,
    /// The scenario's own duration (s).
    nominal: f64,
    /// Gas drawn by the jets at the newest sample (kg).
    gas_used: f64,
    /// Ground commands the flight software rejected.
    rejected: u32,
}

/// One criterion's running figure: what [`evaluate_for`] computes over the whole run, kept as
/// the samples come (each family's running worst, sum of squares, first time or count), so
/// that judging holds no sample.
#[derive(Clone, Debug)]
enum Running {
    /// [`Family::Worst`]: the window's first sample (the measures' start), the worst value so
    /// far, and the samples measured.
    Worst {
        first: Option<Box<Sample>>,
        found: Option<f64>,
        n: usize,
    },
    /// [`Family::Rms`]: the sum of squares, the values in it, the samples without values.
    Rms { sum: f64, n: usize, skipped: usize },
    /// [`Family::FirstSample`]: the time it first held.
    First(Option<f64>),
    /// [`Family::TimeIn`]: samples in the state, and the note on the first of them.
    TimeIn { count: usize, note: Option<String> },
    /// Judged at the end from the events or the run's totals, which are not samples.
    AtEnd,
}

/// The summary's figures over the samples, kept as they come.
#[derive(Clone, Debug, Default)]
struct Figures {
    /// Sum of squared tip errors (m²) and their count, samples settled in their mode.
    tip_sum: f64,
    tip_n: usize,
    /// Largest tip error (m).
    tip_max: Option<f64>,
    /// Largest base error from the station point while station keeping, settled (m).
    base_max: Option<f64>,
    /// Largest estimate error from 0.5 s on (m).
    estimate_max: f64,
}

/// The criteria judged sample by sample, in time order, with the figures of the summary.
#[derive(Clone, Debug)]
struct Judges {
    /// Per criterion, in file order.
    running: Vec<Running>,
    /// The last sample judged before the first one with a gripper engaged, and that one's time
    /// (s): where the windows `until_grasp` close.
    grasp: Option<(f64, f64)>,
    /// The time of the last sample judged (s).
    last: Option<f64>,
    figures: Figures,
}

impl Judges {
    fn new(criteria: &[Criterion]) -> Self {
        let running = criteria
            .iter()
            .map(|c| match c.kind.spec().family {
                Family::Worst(_) => Running::Worst {
                    first: None,
                    found: None,
                    n: 0,
                },
                Family::Rms { .. } => Running::Rms {
                    sum: 0.0,
                    n: 0,
                    skipped: 0,
                },
                Family::FirstSample(_) => Running::First(None),
                Family::TimeIn { .. } => Running::TimeIn {
                    count: 0,
                    note: None,
                },
                Family::FirstEvent(_) | Family::EventCount(_) | Family::Total { .. } => {
                    Running::AtEnd
                }
            })
            .collect();
        Self {
            running,
            grasp: None,
            last: None,
            figures: Figures::default(),
        }
    }

    /// Takes in the next sample, its mode filled in; `specs` are the criteria's, in order.
    fn take(&mut self, criteria: &[Criterion], specs: &[KindSpec], s: &Sample) {
        if s.engaged > 0 && self.grasp.is_none() {
            self.grasp = Some((self.last.unwrap_or(f64::NEG_INFINITY), s.t));
        }
        self.last = Some(s.t);
        for ((c, spec), running) in criteria.iter().zip(specs).zip(&mut self.running) {
            // A window until a grasp holds the samples before the first one engaged.
            let in_window =
                c.window.contains(s.t) && !(c.window.until_grasp && self.grasp.is_some());
            match (&spec.family, running) {
                (Family::Worst(measure), Running::Worst { first, found, n }) if in_window => {
                    let first = first.get_or_insert_with(|| Box::new(s.clone()));
                    if let Some(v) = measure(first, s) {
                        *n += 1;
                        *found = Some(found.map_or(v, |w| match c.bound {
                            Bound::AtMost(_) => w.max(v),
                            Bound::AtLeast(_) => w.min(v),
                        }));
                    }
                }
                (Family::Rms { values, .. }, Running::Rms { sum, n, skipped }) if in_window => {
                    match values(s) {
                        None => {}
                        Some(Some(e)) => {
                            *sum += e[0] * e[0] + e[1] * e[1];
                            *n += 2;
                        }
                        Some(None) => *skipped += 1,
                    }
                }
                (Family::FirstSample(condition), Running::First(hit))
                    if hit.is_none() && s.t >= c.window.from && condition(s) =>
                {
                    *hit = Some(s.t);
                }
                (Family::TimeIn { state, note, .. }, Running::TimeIn { count, note: first })
                    if in_window && state(s) =>
                {
                    first.get_or_insert_with(|| note(s));
                    *count += 1;
                }
                _ => {}
            }
        }
        // The summary leaves out the first second in each mode (the step of a new target) and
        // the estimate before its first vision fix.
        let f = &mut self.figures;
        let settled = s.t - s.mode_since >= 1.0;
        if settled && let Some(Some(e)) = s.tip_error {
            for e in e {
                f.tip_sum += e * e;
                f.tip_n += 1;
                f.tip_max = Some(f.tip_max.map_or(e, |m| m.max(e)));
            }
        }
        if settled && s.mode == Mode::StationKeep {
            let d = dist(xy(&s.base), xy(&s.station));
            f.base_max = Some(f.base_max.map_or(d, |m| m.max(d)));
        }
        if s.t >= 0.5
            && let Some(e) = s.estimate
        {
            f.estimate_max = f.estimate_max.max(dist(xy(&s.base), xy(&e)));
        }
    }

    /// Every criterion's outcome, as [`evaluate_for`] gives it over the samples taken.
    fn outcomes(&self, criteria: &[Criterion], events: &[SeenEvent], t: Totals) -> Vec<Outcome> {
        criteria
            .iter()
            .zip(&self.running)
            .map(|(c, running)| {
                let spec = c.kind.spec();
                let closed_at = match (c.window.until_grasp, self.grasp) {
                    (true, Some((before, at))) => match c.window.to {
                        Some(to) if to <= before => None,
                        _ => Some((before, at)),
                    },
                    _ => None,
                };
                let window = match closed_at {
                    Some((before, _)) => Window {
                        to: Some(before),
                        ..c.window
                    },
                    None => c.window,
                };
                let j = Judged {
                    label: label_of(c, &spec),
                    unit: spec.unit.symbol(),
                    window,
                    bound: c.bound,
                    end: t.end,
                };
                let threshold = j.bound_text();
                let outcome = match (spec.family, running) {
                    (Family::Worst(_), Running::Worst { found, n, .. }) => {
                        if j.unreached() {
                            j.not_applicable(threshold)
                        } else {
                            worst_of(j, threshold, *found, *n)
                        }
                    }
                    (Family::Rms { missing, .. }, Running::Rms { sum, n, skipped }) => {
                        if j.unreached() {
                            j.not_applicable(threshold)
                        } else {
                            rms_of(j, threshold, (*sum, *n, *skipped), missing)
                        }
                    }
                    (Family::FirstSample(_), Running::First(hit)) => first_time(j, *hit),
                    (Family::TimeIn { what, .. }, Running::TimeIn { count, note }) => {
                        let threshold = format!("{} s {what}", j.bound.limit());
                        if j.unreached() {
                            j.not_applicable(threshold)
                        } else {
                            time_in_of(j, threshold, *count, note.clone().unwrap_or_default())
                        }
                    }
                    (Family::FirstEvent(id), _) => first_event(j, events, id),
                    (Family::EventCount(id), _) => event_count(j, events, id),
                    (Family::Total { total, pro_rata }, _) => {
                        let totals = RunTotals {
                            gas_used: t.gas_used,
                            commands_rejected: t.rejected,
                        };
                        run_total(j, total(&totals), pro_rata.then_some(t.nominal))
                    }
                    // A family and a running figure of another: the kinds' table changed under
                    // a run (cannot happen, both come from it), nothing to judge.
                    (_, _) => j.outcome(
                        threshold,
                        None,
                        Verdict::Fail,
                        "internal: the criterion's figure was not kept".into(),
                    ),
                };
                finish(c, outcome, closed_at.map(|(_, at)| at))
            })
            .collect()
    }
}

/// `s` with the mode the downlink told of at its instant, from the mode `timeline` (time from
/// which, mode; in time order, the first from −∞).
fn with_mode(s: &mut Sample, timeline: &[(f64, Mode)]) {
    let k = timeline
        .partition_point(|&(t, _)| t <= s.t)
        .saturating_sub(1);
    if let Some(&(since, mode)) = timeline.get(k) {
        s.mode = mode;
        s.mode_since = since.max(0.0);
    }
}

#[cfg(test)]
mod integrity_tests {
    use super::*;

    /// Each reason a run cannot be trusted gives its own line; an agreeing link gives none.
    #[test]
    fn each_broken_promise_of_the_link_is_its_own_line_and_agreement_is_none() {
        let remote = fsw::node::RunSummary {
            ticks: 100,
            digest: 7,
            ..Default::default()
        };
        let ok = LinkFigures::default();
        assert!(integrity(None, 7, 100, Some(&remote), &ok, 0, 0).is_empty());
        assert!(
            integrity(None, 7, 0, None, &ok, 0, 0).is_empty(),
            "in process"
        );
        let lines = |v: Vec<String>| v.join(" | ");
        let digest = lines(integrity(None, 8, 100, Some(&remote), &ok, 0, 0));
        assert!(digest.contains("digests differ"), "{digest}");
        let lost = LinkFigures { lost: 3, ..ok };
        assert!(
            integrity(None, 8, 100, Some(&remote), &lost, 0, 0).is_empty(),
            "real time: frames of answers past their deadline are the difference"
        );
        let ticks = lines(integrity(None, 7, 130, Some(&remote), &ok, 0, 0));
        assert!(ticks.contains("ran 100 ticks, 130 were sent"), "{ticks}");
        let dropped_there = fsw::node::RunSummary {
            dropped: 4,
            ..remote
        };
        let there = lines(integrity(None, 7, 100, Some(&dropped_there), &ok, 0, 0));
        assert!(there.contains("dropped 4 messages"), "{there}");
        let here = lines(integrity(None, 7, 100, Some(&remote), &ok, 2, 0));
        assert!(
            here.contains("2 messages from the flight computer's side"),
            "{here}"
        );
        let foreign = lines(integrity(None, 7, 100, Some(&remote), &ok, 0, 3));
        assert!(foreign.contains("3 verification reports"), "{foreign}");
        let link = integrity(Some("no valid answer"), 7, 100, None, &ok, 0, 0);
        assert_eq!(link, ["link failure: no valid answer"]);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use fsw::cmd::ObjectMove;
    use fsw::events::{EventArgs, Severity};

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

    /// A sample at `t` s: StationKeep, everything at rest at the origin, nothing held.
    fn at(t: f64) -> Sample {
        Sample {
            t,
            mode: Mode::StationKeep,
            mode_since: 0.0,
            base: Pose2::default(),
            estimate: Some(Pose2::default()),
            station: Pose2::default(),
            com: [0.0; 2],
            com_velocity: [0.0; 2],
            tips: [[0.0; 2]; 2],
            tip_error: Some(Some([0.0; 2])),
            linear: [0.0; 2],
            angular: 0.0,
            gas_used: 0.0,
            engaged: 0,
            missed: [false; GRIPPER_COUNT],
            objects: vec![([1.0, 0.0], [0.0; 2])],
            object_theta: Some(0.0),
            gripper_cmd: 0,
            squeeze: None,
        }
    }

    /// Samples at 0, 1, 2, 3 s, each changed by `f` (given the sample and its index).
    fn run_of(f: impl Fn(&mut Sample, usize)) -> Vec<Sample> {
        (0..4)
            .map(|i| {
                let mut s = at(i as f64);
                f(&mut s, i);
                s
            })
            .collect()
    }

    fn event(t: f64, id: EventId) -> SeenEvent {
        let args = match id {
            EventId::Heartbeat => EventArgs::Heartbeat { mode: Mode::Idle },
            EventId::ThrusterAnomaly => EventArgs::ThrusterAnomaly { accel_error: 0.02 },
            other => panic!("no test arguments for {other:?}"),
        };
        SeenEvent {
            t,
            id,
            severity: Severity::Info,
            args,
        }
    }

    fn judge(kind: Kind, from: f64, to: Option<f64>, bound: Bound, samples: &[Sample]) -> Outcome {
        let c = Criterion {
            kind,
            window: Window::span(from, to),
            bound,
        };
        evaluate(&c, samples, &[], 3.0, 0)
    }

    #[test]
    fn worst_takes_the_largest_in_the_window_ends_included() {
        // Base 0, 1, 2, 3 mm from the station point at 0, 1, 2, 3 s.
        let samples = run_of(|s, i| s.base.x = i as f64 * 1e-3);
        let kind = Kind::BasePositionError;
        let o = judge(kind, 1.0, Some(2.0), Bound::AtMost(2e-3), &samples);
        assert_eq!(o.label, "base position error 1–2 s");
        assert_eq!(o.measured, Some(2e-3));
        assert_eq!(
            (o.verdict, o.threshold.as_str()),
            (Verdict::Pass, "≤ 2.000 mm")
        );
        assert_eq!(o.note, "2 samples");
        let o = judge(kind, 1.0, Some(2.0), Bound::AtMost(1.9e-3), &samples);
        assert_eq!(o.verdict, Verdict::Fail);
        // To the end: the sample at 3 s counts.
        let o = judge(kind, 1.0, None, Bound::AtMost(2e-3), &samples);
        assert_eq!((o.measured, o.verdict), (Some(3e-3), Verdict::Fail));
        assert_eq!(o.label, "base position error 1 s–end");
    }

    #[test]
    fn worst_takes_the_smallest_against_a_minimum() {
        // The object 1.0, 0.9, 0.8, 0.7 m from the base.
        let samples = run_of(|s, i| s.base.x = i as f64 * 0.1);
        let kind = Kind::ObjectClearance { object: 0 };
        let o = judge(kind, 0.0, Some(2.0), Bound::AtLeast(0.8), &samples);
        assert_eq!(o.label, "base clear of object 0 0–2 s");
        assert_eq!(o.threshold, "≥ 800.000 mm");
        assert_eq!((o.measured, o.verdict), (Some(0.8), Verdict::Pass));
        let o = judge(kind, 0.0, None, Bound::AtLeast(0.8), &samples);
        assert_eq!(o.verdict, Verdict::Fail);
    }

    #[test]
    fn worst_measures_drift_from_the_windows_first_sample() {
        // Linear momentum 0, 1, 3, 6 N·s along x.
        let samples = run_of(|s, i| s.linear[0] = (i * (i + 1) / 2) as f64);
        let o = judge(
            Kind::LinearMomentumDrift,
            1.0,
            None,
            Bound::AtMost(5.0),
            &samples,
        );
        assert_eq!((o.measured, o.verdict), (Some(5.0), Verdict::Pass));
        assert_eq!(o.unit, "N·s");
    }

    #[test]
    fn worst_fails_with_nothing_to_measure_and_is_na_past_the_end() {
        let samples = run_of(|s, _| s.tip_error = Some(None));
        let o = judge(Kind::TipErrorMax, 0.0, None, Bound::AtMost(1.0), &samples);
        assert_eq!((o.measured, o.verdict), (None, Verdict::Fail));
        assert!(o.note.contains("nothing to measure"), "{}", o.note);
        // The run ended (3 s) at the window's start.
        let o = judge(
            Kind::BasePositionError,
            3.0,
            None,
            Bound::AtMost(1.0),
            &samples,
        );
        assert_eq!((o.measured, o.verdict), (None, Verdict::NotApplicable));
        assert_eq!(o.note, "the run ended at 3.00 s");
    }

    #[test]
    fn rms_over_both_arms_passes_at_the_bound_and_fails_on_a_sample_without_tips() {
        let samples = run_of(|s, i| {
            s.tip_error = Some((i != 0).then_some([3e-3, 4e-3]));
        });
        let rms = (12.5e-6_f64).sqrt();
        let o = judge(Kind::TipErrorRms, 1.0, None, Bound::AtMost(rms), &samples);
        assert_eq!(o.label, "tip error, RMS 1 s–end");
        assert!((o.measured.unwrap() - rms).abs() < 1e-15, "{o:?}");
        assert_eq!((o.verdict, o.note.as_str()), (Verdict::Pass, "3 samples"));
        let o = judge(
            Kind::TipErrorRms,
            1.0,
            None,
            Bound::AtMost(3.5e-3),
            &samples,
        );
        assert_eq!(o.verdict, Verdict::Fail);
        // The sample at 0 s has no tips under control: in the window, it fails the criterion.
        let o = judge(Kind::TipErrorRms, 0.0, None, Bound::AtMost(1.0), &samples);
        assert_eq!(o.verdict, Verdict::Fail);
        assert!(o.measured.is_some());
        assert_eq!(o.note, "tips not under control in 1 samples of the window");
        let o = judge(Kind::TipErrorRms, 3.5, None, Bound::AtMost(1.0), &samples);
        assert_eq!(o.verdict, Verdict::NotApplicable);
        // Instants for which nothing came down are not judged, neither for nor against.
        let mut sparse = samples.clone();
        sparse[0].tip_error = None;
        let o = judge(Kind::TipErrorRms, 0.0, None, Bound::AtMost(rms), &sparse);
        assert_eq!((o.verdict, o.note.as_str()), (Verdict::Pass, "3 samples"));
        sparse.iter_mut().for_each(|s| s.estimate = None);
        let o = judge(Kind::EstimateError, 0.0, None, Bound::AtMost(1.0), &sparse);
        assert_eq!((o.measured, o.verdict), (None, Verdict::Fail));
    }

    #[test]
    fn a_window_until_grasp_closes_before_the_first_grasp() {
        // Tips flown at 0, 1 and 2 s with 1, 2, 3 mm of error; gripper seated at 2 s, after
        // which the tips are not flown.
        let samples = run_of(|s, i| {
            s.engaged = u8::from(i >= 2);
            s.tip_error = Some((i < 2).then_some([(i + 1) as f64 * 1e-3; 2]));
        });
        let until_grasp = |kind, to| Criterion {
            kind,
            window: Window {
                until_grasp: true,
                ..Window::span(0.0, to)
            },
            bound: Bound::AtMost(1.6e-3),
        };
        // The plain window sees the unflown tips at 2 and 3 s and fails.
        let plain = judge(
            Kind::TipErrorRms,
            0.0,
            None,
            Bound::AtMost(1.6e-3),
            &samples,
        );
        assert_eq!(plain.verdict, Verdict::Fail);
        let o = evaluate(&until_grasp(Kind::TipErrorRms, None), &samples, &[], 3.0, 0);
        assert_eq!(o.label, "tip error, RMS 0 s–end until a grasp");
        let rms = (2.5e-6_f64).sqrt();
        assert!((o.measured.unwrap() - rms).abs() < 1e-15, "{o:?}");
        assert_eq!(o.verdict, Verdict::Pass);
        assert_eq!(o.note, "2 samples; window closed by a grasp at 2.000 s");
        let o = evaluate(&until_grasp(Kind::TipErrorMax, None), &samples, &[], 3.0, 0);
        assert_eq!((o.measured, o.verdict), (Some(2e-3), Verdict::Fail));
        // A `to` before the grasp ends the window first, and no grasp is mentioned.
        let o = evaluate(
            &until_grasp(Kind::TipErrorMax, Some(0.5)),
            &samples,
            &[],
            3.0,
            0,
        );
        assert_eq!((o.measured, o.verdict), (Some(1e-3), Verdict::Pass));
        assert_eq!(o.note, "1 samples");
        // A window that opens after the grasp has nothing to measure.
        let mut late = until_grasp(Kind::TipErrorRms, None);
        late.window.from = 2.5;
        let o = evaluate(&late, &samples, &[], 3.0, 0);
        assert_eq!((o.measured, o.verdict), (None, Verdict::Fail));
        assert!(o.note.starts_with("nothing to measure"), "{}", o.note);
        // Without a grasp the window is the one written, and a sample without tips still fails.
        let ungrasped = run_of(|s, i| s.tip_error = Some((i != 3).then_some([1e-3; 2])));
        let o = evaluate(
            &until_grasp(Kind::TipErrorRms, None),
            &ungrasped,
            &[],
            3.0,
            0,
        );
        assert_eq!(o.verdict, Verdict::Fail);
        assert_eq!(o.note, "tips not under control in 1 samples of the window");
    }

    #[test]
    fn first_time_is_searched_from_after_and_judged_against_the_deadline() {
        // Idle at 1 s, StationKeep at 2 s, Idle again at 3 s.
        let samples = run_of(|s, i| {
            if i % 2 == 1 {
                s.mode = Mode::Idle;
            }
        });
        let idle = Kind::ModeReached { mode: Mode::Idle };
        let o = judge(idle, 0.0, None, Bound::AtMost(1.0), &samples);
        assert_eq!(o.label, "mode idle reached after 0 s");
        assert_eq!((o.threshold.as_str(), o.unit), ("by 1 s", "s"));
        assert_eq!((o.measured, o.verdict), (Some(1.0), Verdict::Pass));
        let o = judge(idle, 1.5, None, Bound::AtMost(2.5), &samples);
        assert_eq!((o.measured, o.verdict), (Some(3.0), Verdict::Fail));
        assert_eq!(o.note, "too late");
        let safe = Kind::ModeReached { mode: Mode::Safe };
        let o = judge(safe, 0.0, None, Bound::AtMost(3.0), &samples);
        assert_eq!((o.measured, o.verdict), (None, Verdict::Fail));
        assert_eq!(o.note, "never");
        // The deadline lies past the end of the run (3 s): not yet, cannot be judged.
        let o = judge(safe, 0.0, None, Bound::AtMost(5.0), &samples);
        assert_eq!(o.verdict, Verdict::NotApplicable);
        assert_eq!(o.note, "not yet at 3.00 s, when the run ended");
        // A kind without `after` says nothing of it in its label.
        let o = judge(
            Kind::GrippersEngaged { count: 1 },
            0.0,
            None,
            Bound::AtMost(3.0),
            &run_of(|s, i| s.engaged = (i >= 2) as u8),
        );
        assert_eq!(o.label, "1 gripper(s) engaged");
        assert_eq!(o.measured, Some(2.0));
    }

    #[test]
    fn first_event_at_or_after_the_windows_start() {
        let events = [
            event(1.0, EventId::Heartbeat),
            event(2.0, EventId::ThrusterAnomaly),
            event(2.5, EventId::Heartbeat),
        ];
        let c = |from, by| Criterion {
            kind: Kind::EventSeen {
                event: EventId::Heartbeat,
            },
            window: Window::span(from, None),
            bound: Bound::AtMost(by),
        };
        let o = evaluate(&c(1.0, 1.0), &[], &events, 3.0, 0);
        assert_eq!(o.label, "event heartbeat after 1 s");
        assert_eq!((o.measured, o.verdict), (Some(1.0), Verdict::Pass));
        let o = evaluate(&c(1.5, 2.4), &[], &events, 3.0, 0);
        assert_eq!((o.measured, o.verdict), (Some(2.5), Verdict::Fail));
    }

    #[test]
    fn time_in_a_state_counts_sample_periods_in_the_window() {
        // Idle at 2 s and 3 s.
        let samples = run_of(|s, i| {
            if i >= 2 {
                s.mode = Mode::Idle;
            }
        });
        let held = Kind::ModeHeld {
            mode: Mode::StationKeep,
        };
        let o = judge(held, 0.0, Some(1.0), Bound::AtMost(0.0), &samples);
        assert_eq!(o.label, "mode station_keep held 0–1 s");
        assert_eq!(o.threshold, "0 s out of mode");
        assert_eq!((o.measured, o.verdict), (Some(0.0), Verdict::Pass));
        // The window's end is included: the sample at 2 s is out of mode.
        let o = judge(held, 0.0, Some(2.0), Bound::AtMost(0.0), &samples);
        let period = SAMPLE_EVERY as f64 * 1e-3;
        assert_eq!((o.measured, o.verdict), (Some(period), Verdict::Fail));
        assert_eq!(o.note, "left for idle at 2.00 s");
        let o = judge(held, 0.0, None, Bound::AtMost(0.0), &samples);
        assert_eq!(o.measured, Some(2.0 * period));
        let o = judge(held, 3.0, None, Bound::AtMost(0.0), &samples);
        assert_eq!((o.measured, o.verdict), (None, Verdict::NotApplicable));

        let holding = run_of(|s, i| s.engaged = (i == 1) as u8);
        let o = judge(Kind::NothingHeld, 1.5, None, Bound::AtMost(0.0), &holding);
        assert_eq!(
            (o.threshold.as_str(), o.verdict),
            ("0 s held", Verdict::Pass)
        );
        let o = judge(Kind::NothingHeld, 1.0, None, Bound::AtMost(0.0), &holding);
        assert_eq!((o.measured, o.verdict), (Some(period), Verdict::Fail));
    }

    #[test]
    fn events_are_counted_in_the_window_ends_included() {
        let events = [
            event(1.0, EventId::ThrusterAnomaly),
            event(1.5, EventId::Heartbeat),
            event(2.0, EventId::ThrusterAnomaly),
        ];
        let c = |from, to| Criterion {
            kind: Kind::EventAbsent {
                event: EventId::ThrusterAnomaly,
            },
            window: Window::span(from, to),
            bound: Bound::AtMost(0.0),
        };
        let o = evaluate(&c(0.0, Some(1.0)), &[], &events, 3.0, 0);
        assert_eq!(o.label, "no event thruster_anomaly 0–1 s");
        assert_eq!((o.threshold.as_str(), o.unit), ("= 0", "events"));
        assert_eq!((o.measured, o.verdict), (Some(1.0), Verdict::Fail));
        assert_eq!(o.note, "first at 1.00 s");
        let o = evaluate(&c(0.0, None), &[], &events, 3.0, 0);
        assert_eq!(o.measured, Some(2.0));
        let o = evaluate(&c(1.1, Some(1.9)), &[], &events, 3.0, 0);
        assert_eq!((o.measured, o.verdict), (Some(0.0), Verdict::Pass));
        let o = evaluate(&c(2.0, None), &[], &events, 2.0, 0);
        assert_eq!((o.measured, o.verdict), (None, Verdict::NotApplicable));
    }

    #[test]
    fn run_totals_pass_at_the_bound() {
        let samples = run_of(|s, i| s.gas_used = i as f64 * 0.01);
        let gas = |max| Criterion {
            kind: Kind::GasUsed,
            window: Window::WHOLE_RUN,
            bound: Bound::AtMost(max),
        };
        let o = evaluate(&gas(0.03), &samples, &[], 3.0, 0);
        assert_eq!(o.label, "gas used by the jets");
        assert_eq!(o.threshold, "≤ 30.00 g");
        assert_eq!((o.measured, o.verdict), (Some(0.03), Verdict::Pass));
        assert_eq!(
            evaluate(&gas(0.029), &samples, &[], 3.0, 0).verdict,
            Verdict::Fail
        );
        // A longer run than nominal: gas is held to its bound pro rata, a count is not.
        let o = evaluate_for(&gas(0.02), &samples, &[], 3.0, 2.0, 0);
        assert_eq!(o.threshold, "≤ 30.00 g (≤ 20.00 g per 2 s)");
        assert_eq!(o.verdict, Verdict::Pass);
        assert!(o.note.contains("scaled from the nominal 2 s"), "{}", o.note);
        assert_eq!(
            evaluate_for(&gas(0.0199), &samples, &[], 3.0, 2.0, 0).verdict,
            Verdict::Fail
        );
        // A shorter one: the nominal bound itself.
        let o = evaluate_for(&gas(0.03), &samples, &[], 3.0, 6.0, 0);
        assert_eq!(
            (o.threshold.as_str(), o.verdict),
            ("≤ 30.00 g", Verdict::Pass)
        );
        assert!(o.note.contains("bound for the nominal 6 s"), "{}", o.note);
        let rejected = |max| Criterion {
            kind: Kind::CommandsRejected,
            window: Window::WHOLE_RUN,
            bound: Bound::AtMost(max),
        };
        let o = evaluate(&rejected(2.0), &samples, &[], 3.0, 2);
        assert_eq!((o.threshold.as_str(), o.unit), ("≤ 2", ""));
        assert_eq!((o.measured, o.verdict), (Some(2.0), Verdict::Pass));
        assert_eq!(
            evaluate(&rejected(1.0), &samples, &[], 3.0, 2).verdict,
            Verdict::Fail
        );
        let o = evaluate_for(&rejected(2.0), &samples, &[], 3.0, 1.0, 2);
        assert_eq!((o.threshold.as_str(), o.verdict), ("≤ 2", Verdict::Pass));
    }

    #[test]
    fn squeeze_and_relative_speed_fail_where_nothing_is_held() {
        let samples = run_of(|s, i| {
            s.squeeze = (i < 3).then_some(2.05);
            s.engaged = if i < 3 { 2 } else { 0 };
            s.objects[0].1 = [0.003, 0.004];
        });
        let squeeze = Kind::SqueezeError { force: 2.0 };
        let o = judge(squeeze, 0.0, Some(2.0), Bound::AtMost(0.1), &samples);
        assert_eq!(o.label, "squeeze error from 2 N 0–2 s");
        assert!((o.measured.unwrap() - 0.05).abs() < 1e-12, "{o:?}");
        assert_eq!(o.verdict, Verdict::Pass);
        let o = judge(squeeze, 0.0, None, Bound::AtMost(0.1), &samples);
        assert_eq!(
            (o.measured, o.verdict),
            (Some(f64::INFINITY), Verdict::Fail)
        );
        let speed = Kind::RelativeSpeed { object: 0 };
        let o = judge(speed, 0.0, Some(2.0), Bound::AtMost(5e-3), &samples);
        assert_eq!((o.measured, o.verdict), (Some(5e-3), Verdict::Pass));
        let o = judge(speed, 0.0, None, Bound::AtMost(5e-3), &samples);
        assert_eq!(o.verdict, Verdict::Fail);
    }

    /// A small generator for the random sample streams (xorshift64*).
    struct Draw(u64);

    impl Draw {
        fn next(&mut self) -> u64 {
            self.0 ^= self.0 >> 12;
            self.0 ^= self.0 << 25;
            self.0 ^= self.0 >> 27;
            self.0.wrapping_mul(0x2545_f491_4f6c_dd1d)
        }
        /// Uniform in [0, 1).
        fn unit(&mut self) -> f64 {
            (self.next() >> 11) as f64 / (1u64 << 53) as f64
        }
        fn range(&mut self, lo: f64, hi: f64) -> f64 {
            lo + (hi - lo) * self.unit()
        }
        fn below(&mut self, n: usize) -> usize {
            (self.next() % n as u64) as usize
        }
        fn chance(&mut self, p: f64) -> bool {
            self.unit() < p
        }
    }

    const MODES: [Mode; 4] = [
        Mode::Safe,
        Mode::StationKeep,
        Mode::Capture,
        Mode::TwoArmCarry,
    ];

    /// A random run of `n` samples 4 ms apart: poses, estimates, tips and references that come
    /// and go, modes that change, grippers that engage from a random sample, objects present or
    /// not, and gas that only grows.
    fn random_stream(d: &mut Draw, n: usize) -> Vec<Sample> {
        let grasp_at = d.below(n + n / 2);
        let (mut mode, mut since, mut gas) = (Mode::Safe, 0.0, 0.0);
        (0..n)
            .map(|i| {
                let t = i as f64 * 0.004;
                if d.chance(0.02) {
                    mode = MODES[d.below(MODES.len())];
                    since = t;
                }
                gas += d.range(0.0, 1e-5);
                let pose = |d: &mut Draw| Pose2 {
                    x: d.range(0.5, 0.6),
                    y: d.range(0.5, 0.6),
                    theta: d.range(-0.2, 0.2),
                };
                let pair = |d: &mut Draw| [d.range(-0.01, 0.01), d.range(-0.01, 0.01)];
                let objects = (0..d.below(3)).map(|_| (pair(d), pair(d))).collect();
                Sample {
                    t,
                    mode,
                    mode_since: since,
                    base: pose(d),
                    estimate: d.chance(0.8).then(|| pose(d)),
                    station: pose(d),
                    com: pair(d),
                    com_velocity: pair(d),
                    tips: [pair(d), pair(d)],
                    tip_error: match d.below(10) {
                        0 => None,
                        1 => Some(None),
                        _ => Some(Some([d.range(0.0, 0.01), d.range(0.0, 0.01)])),
                    },
                    linear: pair(d),
                    angular: d.range(-0.01, 0.01),
                    gas_used: gas,
                    engaged: if i >= grasp_at { d.below(3) as u8 } else { 0 },
                    missed: [d.chance(0.01), d.chance(0.01)],
                    objects,
                    object_theta: d.chance(0.5).then(|| d.range(-1.0, 1.0)),
                    gripper_cmd: d.below(4) as u8,
                    squeeze: d.chance(0.7).then(|| d.range(0.0, 4.0)),
                }
            })
            .collect()
    }

    /// Every kind of criterion, with parameters that the random streams meet at times.
    fn every_kind() -> Vec<Kind> {
        vec![
            Kind::BasePositionError,
            Kind::BaseAttitudeError,
            Kind::ComError,
            Kind::EstimateError,
            Kind::TipErrorRms,
            Kind::TipErrorMax,
            Kind::LinearMomentumDrift,
            Kind::AngularMomentumDrift,
            Kind::ModeReached {
                mode: Mode::Capture,
            },
            Kind::ModeHeld {
                mode: Mode::StationKeep,
            },
            Kind::EventSeen {
                event: EventId::ThrusterAnomaly,
            },
            Kind::EventAbsent {
                event: EventId::Heartbeat,
            },
            Kind::GasUsed,
            Kind::GrippersEngaged { count: 2 },
            Kind::GripperMissed { gripper: 1 },
            Kind::GripperRetracted { gripper: 0 },
            Kind::SqueezeError { force: 2.0 },
            Kind::NothingHeld,
            Kind::ObjectClearance { object: 1 },
            Kind::ObjectError {
                object: 0,
                x: 0.0,
                y: 0.001,
            },
            Kind::RelativeSpeed { object: 0 },
            Kind::CommandsRejected,
        ]
    }

    /// The judging as the samples come ([`Judges`]) gives every criterion kind the outcome of
    /// [`evaluate_for`] over the whole run, to the bit and the letter: over random streams,
    /// windows (open, closed, until a grasp, past the end), bounds either way and events.
    #[test]
    fn judging_as_the_samples_come_equals_judging_the_whole_run() {
        let mut d = Draw(0x9e37_79b9_7f4a_7c15);
        let kinds = every_kind();
        let mut judged = vec![0usize; kinds.len()];
        for round in 0..60 {
            let n = 200 + d.below(800);
            let samples = random_stream(&mut d, n);
            let last = samples.last().map_or(0.0, |s| s.t);
            let events: Vec<SeenEvent> = (0..d.below(12))
                .map(|_| {
                    let id = [EventId::Heartbeat, EventId::ThrusterAnomaly][d.below(2)];
                    event(d.range(0.0, last), id)
                })
                .collect::<Vec<_>>();
            let mut events = events;
            events.sort_by(|a, b| a.t.total_cmp(&b.t));
            // The run ended at its last sample, or was cut (a window past it is n/a).
            let end = if d.chance(0.8) { last } else { last * d.unit() };
            let nominal = if d.chance(0.5) {
                end
            } else {
                d.range(0.5, 2.0) * end
            };
            let rejected = d.below(3) as u32;
            let criteria: Vec<Criterion> = kinds
                .iter()
                .map(|&kind| {
                    let from = d.range(-0.2, last * 1.1);
                    let to = d.chance(0.6).then(|| from + d.range(0.0, last));
                    let until_grasp =
                        matches!(kind, Kind::TipErrorRms | Kind::TipErrorMax) && d.chance(0.5);
                    let limit = match kind.spec().unit {
                        Unit::Metre | Unit::Radian => d.range(0.0, 0.02),
                        Unit::Second => d.range(0.0, last),
                        _ => d.range(0.0, 3.0),
                    };
                    let bound = match kind.spec().bound {
                        BoundKey::Min => Bound::AtLeast(limit),
                        BoundKey::Zero => Bound::AtMost(0.0),
                        _ => Bound::AtMost(limit),
                    };
                    Criterion {
                        kind,
                        window: Window {
                            from,
                            to,
                            until_grasp,
                        },
                        bound,
                    }
                })
                .collect();
            let specs: Vec<KindSpec> = criteria.iter().map(|c| c.kind.spec()).collect();
            let mut judges = Judges::new(&criteria);
            for s in &samples {
                judges.take(&criteria, &specs, s);
            }
            let online = judges.outcomes(
                &criteria,
                &events,
                Totals {
                    end,
                    nominal,
                    gas_used: samples.last().map_or(0.0, |s| s.gas_used),
                    rejected,
                },
            );
            for (k, (c, o)) in criteria.iter().zip(&online).enumerate() {
                let batch = evaluate_for(c, &samples, &events, end, nominal, rejected);
                assert_eq!(o, &batch, "round {round}, {c:?}");
                judged[k] += usize::from(o.verdict != Verdict::NotApplicable);
            }
        }
        // Each kind was judged (not only found n/a) in most rounds.
        assert!(judged.iter().all(|&n| n >= 20), "{judged:?}");
    }

    /// The summary's figures kept as the samples come equal the same figures over the whole
    /// run (the settled tip errors' RMS and largest, the base's largest error while station
    /// keeping, the estimate's largest error).
    #[test]
    fn summary_figures_as_the_samples_come_equal_those_of_the_whole_run() {
        let mut d = Draw(7);
        for _ in 0..40 {
            let n = 1 + d.below(2000);
            let samples = random_stream(&mut d, n);
            let mut judges = Judges::new(&[]);
            for s in &samples {
                judges.take(&[], &[], s);
            }
            let settled = |s: &&Sample| s.t - s.mode_since >= 1.0;
            let tip: Vec<f64> = samples
                .iter()
                .filter(settled)
                .filter_map(|s| s.tip_error.flatten())
                .flat_map(|e| e.into_iter())
                .collect();
            let f = &judges.figures;
            let rms = (!tip.is_empty())
                .then(|| (tip.iter().map(|e| e * e).sum::<f64>() / tip.len() as f64).sqrt());
            assert_eq!(
                (f.tip_n > 0).then(|| (f.tip_sum / f.tip_n as f64).sqrt()),
                rms
            );
            assert_eq!(f.tip_max, tip.iter().copied().reduce(f64::max));
            let base = samples
                .iter()
                .filter(|s| s.mode == Mode::StationKeep)
                .filter(settled)
                .map(|s| dist([s.base.x, s.base.y], [s.station.x, s.station.y]))
                .reduce(f64::max);
            assert_eq!(f.base_max, base);
            let estimate = samples
                .iter()
                .filter(|s| s.t >= 0.5)
                .filter_map(|s| Some(dist(xy(&s.base), xy(&s.estimate?))))
                .fold(0.0, f64::max);
            assert_eq!(f.estimate_max, estimate);
        }
    }

    /// A sample takes the mode of the last timeline entry at or before it, its start clamped
    /// at 0 s.
    #[test]
    fn a_sample_takes_the_mode_told_of_at_its_instant() {
        let timeline = [
            (f64::NEG_INFINITY, Mode::Safe),
            (1.0, Mode::StationKeep),
            (1.0, Mode::Capture),
            (2.5, Mode::Safe),
        ];
        let mode_at = |t: f64| {
            let mut s = at(t);
            with_mode(&mut s, &timeline);
            (s.mode, s.mode_since)
        };
        assert_eq!(mode_at(0.5), (Mode::Safe, 0.0));
        assert_eq!(mode_at(1.0), (Mode::Capture, 1.0));
        assert_eq!(mode_at(2.4), (Mode::Capture, 1.0));
        assert_eq!(mode_at(2.5), (Mode::Safe, 2.5));
    }
}
