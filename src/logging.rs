//! The run's MCAP log through `tools`: what the ground received, and the plant's truth beside
//! it, never mixed.
//!
//! - The flight software's values come from the downlink alone, as the ground station decoded
//!   them: each housekeeping structure on `/fsw/<structure>` (fields named, typed and unitised by
//!   the point dictionary, stamped with the report's on-board time), `/events` from PUS 5,
//!   `/commands` with each telecommand's PUS 1 verification trail.
//! - The plant's truth, as a laboratory's motion capture and test equipment record it, on
//!   `/truth/...` at 50 Hz; `/truth/tracking` and `/truth/estimate` hold the truth against each
//!   downlinked reference and estimate, at the instant they are of.
//! - `/tf` and `/scene` at 50 Hz for the 3D panel, each `/tf` message with every truth frame of
//!   its instant: `world` (table centre) → `table`, `base`, `arm{a}.link{k}`, `object{i}`;
//!   `/tf/estimate` with `world` → `base_estimate`, the downlinked estimate, and
//!   `/scene/estimate` with its ring, at its report's rate (10 Hz); `/scene/table` (1 Hz) and `/scene/paths` (the desired tip paths, 5 Hz) on
//!   their own topics, so that a viewer's seek, which replays the last message of each topic,
//!   finds the whole scene.
//!
//! Log time is when a message reached its recorder: the scenario's epoch plus the simulated time
//! the ground received a downlinked report (its on-board time stays in its `timestamp`), or the
//! instant the truth was taken. So every channel's log time is monotonic, a log shows a date,
//! and the same seed still gives the same messages, except `/telemetry/host_timing`: the flight
//! software's tick measured on the wall clock of the machine that ran it.

use std::collections::{BTreeMap, VecDeque};
use std::f64::consts::FRAC_PI_2;
use std::net::SocketAddr;
use std::path::Path;
use std::sync::Arc;

use dynamics::{ExternalLoad, Vector2, momentum_rates_about, rotate_by};
use fsw::cmd::Reject;
use fsw::events::{EventArgs, EventId, Severity as FswSeverity};
use fsw::hw::{GRIPPER_COUNT, JOINT_COUNT, THRUSTER_COUNT};
use fsw::modes::Mode;
use fsw::pus::{HK_STRUCTURES, HkStructure, Stage};
use fsw::tlm::Point;
use plant::{GripperState, RobotSpec};
use tools::{
    Arrow, ChannelOf, CommandRecord, CommandStage, Disk, FrameTransform, Label, LogError, LogEvent,
    LogStats, Logger, LoggerOptions, Overflow, Polyline, Rectangle, Rgba, RunMetadata, SceneEntity,
    SceneUpdate, Severity, TelemetryChannel, TelemetrySpec, standard,
};

use crate::record::{Issued, Paired, Report, SeenEvent, TickTiming, Verdict};
use crate::scenario::{ScenarioFile, event_name, mode_name};
use crate::sim::Simulation;
use crate::view::Housekeeping;

/// Base ticks between two `/tf` and `/scene` messages (50 Hz).
pub const SCENE_EVERY: u64 = 20;
/// Base ticks between two truth samples (50 Hz: the README's rate, under the viewer's 60 Hz).
pub const TELEMETRY_EVERY: u64 = 20;
/// Base ticks between two redraws of the desired tip paths on `/scene/paths` (5 Hz).
const PATH_EVERY: u64 = 200;
/// Base ticks between two re-sends of the static table on `/scene/table` (1 Hz), so that a
/// viewer joining a live run late finds it too.
const TABLE_EVERY: u64 = 1000;
/// Radius of the estimate's ring, a fraction of the base's.
const ESTIMATE_RING: f64 = 0.6;
/// Topic of the downlinked estimate's frame, `base_estimate`.
pub const TOPIC_TF_ESTIMATE: &str = "/tf/estimate";
/// Topic of the downlinked estimate's ring.
pub const TOPIC_SCENE_ESTIMATE: &str = "/scene/estimate";
/// Topic of the table and its edges.
pub const TOPIC_SCENE_TABLE: &str = "/scene/table";
/// Topic of the desired tip paths.
pub const TOPIC_SCENE_PATHS: &str = "/scene/paths";
/// Topic of the flight software's heartbeats (`foxglove.Log`), apart from the events an
/// operator reads on `/events`.
pub const TOPIC_HEARTBEAT: &str = "/events/heartbeat";
/// Topic of the latest events before each instant, newest first (`freeflyer.EventHistory`): what
/// a viewer shows after a seek, where `/events` gives only its last message.
pub const TOPIC_EVENT_HISTORY: &str = "/events/history";
/// Events an event history holds.
pub const HISTORY_LEN: usize = 16;
/// Points kept of each tip path (50 s of 10 Hz references).
const PATH_POINTS: usize = 500;
/// Thruster plume length per newton of thrust (m/N).
const PLUME_PER_NEWTON: f64 = 0.15;
/// Topic of the wall-clock measurements (the one topic that differs between identical runs).
pub const TOPIC_HOST_TIMING: &str = "/telemetry/host_timing";
/// Topic of the flight software's round trips and losses, logged in real time only (wall clock).
pub const TOPIC_LINK: &str = "/telemetry/link";
/// Prefix of the housekeeping topics: `/fsw/control`, `/fsw/status`, …
pub const HK_PREFIX: &str = "/fsw/";

tools::telemetry_channel! {
    /// `/telemetry/host_timing`: the flight software's tick on the host's wall clock.
    pub struct HostTiming = (TOPIC_HOST_TIMING, "freeflyer.HostTiming") {
        /// wall time of the last flight-software tick
        fsw_tick: scalar, "s";
        /// longest tick by heaviest group due: fast, medium, slow, health, none
        fsw_tick_max: array[5], "s";
        /// mean flight-software tick
        fsw_tick_mean: scalar, "s";
    }
}

tools::telemetry_channel! {
    /// `/telemetry/link`: the flight software's round trips on the wall clock and what was lost,
    /// in real time only.
    pub struct LinkTiming = (TOPIC_LINK, "freeflyer.LinkTiming") {
        /// round trip of the last tick
        round_trip: scalar, "s";
        /// longest round trip since the previous sample
        round_trip_max: scalar, "s";
        /// ticks answered after their base tick, so far
        late: scalar, "";
        /// ticks not answered by the real-time deadline, so far
        lost: scalar, "";
        /// sensor frames the scenario's link faults dropped, so far
        dropped: scalar, "";
    }
}

tools::telemetry_channel! {
    /// `/truth/estimate`: the true base against each downlinked estimate, at its instant.
    pub struct EstimateError = ("/truth/estimate", "freeflyer.truth.Estimate") {
        /// estimated base position's distance from the true base
        error: scalar, "m";
        /// true minus estimated heading
        angle_error: scalar, "rad";
    }
}

/// The telemetry channel of a housekeeping structure: `/fsw/<name>`, one field per point with
/// the point dictionary's name, unit and description; the mode as an enumeration of the modes'
/// names.
pub fn housekeeping_spec(s: &HkStructure) -> TelemetrySpec {
    let mut spec = TelemetrySpec::new(
        format!("{HK_PREFIX}{}", s.name),
        format!("freeflyer.fsw.{}", s.name),
    );
    for p in s.points {
        let d = p.spec();
        spec = if *p == Point::Mode {
            spec.enumeration(d.name, &Mode::NAMES, d.description)
        } else {
            // The dictionary writes `1` for a count, a code or a mask.
            let unit = if d.unit == "1" { "" } else { d.unit };
            spec.scalar(d.name, unit, d.description)
        };
    }
    spec
}

/// The channels logged as the ground hears the downlink.
struct Channels {
    /// `/tf/estimate` and `/scene/estimate`.
    tf_estimate: tools::WellKnown,
    scene_estimate: tools::WellKnown,
    tracking: ChannelOf<standard::TruthTracking<GRIPPER_COUNT>>,
    estimate: ChannelOf<EstimateError>,
    /// By structure ID.
    housekeeping: Vec<TelemetryChannel>,
    /// `/radio/tm` and `/radio/tc`: the raw packets.
    radio: [TelemetryChannel; 2],
    /// `/events/heartbeat` and `/events/history`.
    heartbeat: tools::WellKnown,
    history: tools::WellKnown,
}

/// Topic of the raw telemetry packets as the ground received them.
pub const TOPIC_RADIO_TM: &str = "/radio/tm";
/// Topic of the raw telecommand packets as the ground sent them.
pub const TOPIC_RADIO_TC: &str = "/radio/tc";
/// Octets a `/radio/*` message holds: the longest packet either way.
pub const RADIO_MAX: usize = fsw::pus::UPLINK_MAX_LEN;

/// A raw packet channel: its on-board time, its length and its octets (zeros past the length),
/// log time the ground's receive or transmit time.
pub fn radio_spec(topic: &str, schema: &str, what: &str) -> TelemetrySpec {
    TelemetrySpec::new(topic, schema)
        .scalar(
            "on_board_time",
            "s",
            "the packet's on-board time: a telemetry packet's CUC stamp; a telecommand's, the flight clock when it was sent",
        )
        .scalar("length", "", "octets of the packet")
        .array("octets", RADIO_MAX, "", what)
}

/// The channels of the truth samples taken each [`TELEMETRY_EVERY`] ticks.
struct TruthChannels {
    base: ChannelOf<standard::TruthBase>,
    joints: ChannelOf<standard::TruthJoints<JOINT_COUNT>>,
    momentum: ChannelOf<standard::TruthMomentum>,
    thrusters: ChannelOf<standard::TruthThrusters<THRUSTER_COUNT>>,
    resources: ChannelOf<standard::TruthResources>,
    host: ChannelOf<HostTiming>,
    /// Real time only: lockstep runs stay the same message for message.
    link: Option<ChannelOf<LinkTiming>>,
}

/// What the 3D view and the truth channels are built from beside each tick's truth, fixed for
/// the run and shared with the log's writer thread.
struct TruthView {
    spec: RobotSpec,
    ch: TruthChannels,
    /// Radius and cup positions of each object (m).
    object_radius: Vec<(f64, Vec<[f64; 2]>)>,
    /// Table extent along x and y (m).
    table: [f64; 2],
    /// The estimate's outline, in its own frame (m).
    estimate_outline: Vec<[f64; 2]>,
    /// `/scene/table` and `/scene/paths`.
    scene_table: tools::WellKnown,
    scene_paths: tools::WellKnown,
}

/// The truth samples of one telemetry tick.
struct TruthSamples {
    base: standard::TruthBase,
    joints: standard::TruthJoints<JOINT_COUNT>,
    momentum: standard::TruthMomentum,
    thrusters: standard::TruthThrusters<THRUSTER_COUNT>,
    resources: standard::TruthResources,
    host: HostTiming,
    link: Option<LinkTiming>,
}

/// The 3D view of one scene tick, beside the truth.
struct SceneFrame {
    mode: Mode,
    /// Whether the tick re-sends the table.
    table: bool,
    /// Desired tip paths, on the ticks that redraw them.
    tip_paths: Option<[Vec<[f64; 2]>; 2]>,
}

/// One logged tick as the loop took it; the writer thread builds its `/tf`, `/scene` and truth
/// messages ([`tools::Compose`]), so that the loop pays for a copy, not for the messages.
struct TruthFrame {
    view: Arc<TruthView>,
    t_ns: u64,
    truth: plant::Truth,
    scene: Option<SceneFrame>,
    samples: Option<TruthSamples>,
}

impl tools::Compose for TruthFrame {
    fn messages(&self) -> u64 {
        let scene = self.scene.as_ref().map_or(0, |s| {
            2 + u64::from(s.table) + u64::from(s.tip_paths.is_some())
        });
        let samples = self
            .samples
            .as_ref()
            .map_or(0, |s| 6 + u64::from(s.link.is_some()));
        scene + samples
    }

    fn compose(self: Box<Self>, out: &mut tools::Composer<'_>) -> Result<(), LogError> {
        let Self {
            view,
            t_ns,
            truth,
            scene,
            samples,
        } = *self;
        if let Some(mut scene) = scene {
            out.transforms(t_ns, &transforms(&truth))?;
            if scene.table {
                let table = table_entity(view.table[0], view.table[1]);
                out.scene_on(view.scene_table, t_ns, &SceneUpdate::of(vec![table]))?;
            }
            if let Some(tip_paths) = scene.tip_paths.take() {
                let paths = SceneUpdate::of(vec![tip_paths_entity(tip_paths)]);
                out.scene_on(view.scene_paths, t_ns, &paths)?;
            }
            out.scene(t_ns, &view.scene(scene, &truth))?;
        }
        if let Some(s) = samples {
            let ch = &view.ch;
            out.sample(t_ns, &ch.base, &s.base)?;
            out.sample(t_ns, &ch.joints, &s.joints)?;
            out.sample(t_ns, &ch.momentum, &s.momentum)?;
            out.sample(t_ns, &ch.thrusters, &s.thrusters)?;
            out.sample(t_ns, &ch.resources, &s.resources)?;
            out.sample(t_ns, &ch.host, &s.host)?;
            if let (Some(ch), Some(link)) = (&ch.link, &s.link) {
                out.sample(t_ns, ch, link)?;
            }
        }
        Ok(())
    }
}

impl TruthView {
    /// `/scene` of a scene tick.
    fn scene(&self, frame: SceneFrame, truth: &plant::Truth) -> SceneUpdate {
        let spec = &self.spec;
        let mut entities = Vec::new();
        let mode = frame.mode;
        entities.push(
            SceneEntity::new("base", "base")
                .with(Disk {
                    // The base frame's origin is the disk's geometric centre.
                    center: [0.0, 0.0],
                    radius: spec.base.radius,
                    z: 0.0,
                    height: 0.26,
                    color: Rgba::BLUE.with_alpha(0.9),
                })
                // A heading mark: the base frame's +x.
                .with(Rectangle {
                    center: [0.5 * spec.base.radius, 0.0],
                    theta: 0.0,
                    length: spec.base.radius,
                    width: 0.02,
                    z: 0.26,
                    height: 0.01,
                    color: Rgba::WHITE,
                })
                .with(Label {
                    position: [0.0, 0.0],
                    z: 0.45,
                    text: mode_name(mode).to_string(),
                    font_size: 0.08,
                    color: Rgba::WHITE,
                })
                .with_metadata("mode", mode_name(mode)),
        );
        for j in 0..JOINT_COUNT {
            let l = spec.link(j);
            entities.push(
                SceneEntity::new(link_frame(j), link_frame(j)).with(Rectangle {
                    center: [0.5 * l.length, 0.0],
                    theta: 0.0,
                    length: l.length,
                    width: 0.05,
                    z: 0.30 + 0.02 * (j % 2) as f64,
                    height: 0.04,
                    color: if j % 2 == 0 {
                        Rgba::GREY
                    } else {
                        Rgba::new(0.7, 0.7, 0.7, 1.0)
                    },
                }),
            );
        }
        for g in 0..GRIPPER_COUNT {
            let state = truth.grippers[g];
            let (color, name) = match state {
                GripperState::Retracted => (Rgba::DARK_GREY, "retracted"),
                GripperState::Extending { .. } => (Rgba::YELLOW, "extending"),
                GripperState::Engaged { .. } => (Rgba::GREEN, "engaged"),
                GripperState::Missed => (Rgba::RED, "missed"),
                GripperState::Retracting { .. } => (Rgba::ORANGE, "retracting"),
            };
            let fore = spec.link(2 * g + 1);
            entities.push(
                SceneEntity::new(format!("gripper{g}"), link_frame(2 * g + 1))
                    .with(Disk {
                        center: [fore.length, 0.0],
                        radius: 0.03,
                        z: 0.28,
                        height: 0.08,
                        color,
                    })
                    .with_metadata("state", name),
            );
        }
        let mut plumes = SceneEntity::new("thrusters", "base");
        for (k, jet) in spec.thrusters.iter().enumerate() {
            let on = truth.thrusters_firing & (1 << k) != 0;
            // The plume leaves the nozzle opposite to the force on the base.
            let theta = (-jet.direction[1]).atan2(-jet.direction[0]);
            plumes = plumes.with(Arrow {
                tail: jet.position,
                theta,
                length: if on {
                    PLUME_PER_NEWTON * jet.thrust
                } else {
                    0.0
                },
                diameter: 0.02,
                z: 0.1,
                color: Rgba::ORANGE,
            });
        }
        entities.push(plumes.with_metadata("firing", format!("{:08b}", truth.thrusters_firing)));
        for (i, (radius, cups)) in self.object_radius.iter().enumerate() {
            let mut e = SceneEntity::new(format!("object{i}"), format!("object{i}")).with(Disk {
                center: [0.0, 0.0],
                radius: *radius,
                z: 0.0,
                height: 0.2,
                color: Rgba::MAGENTA.with_alpha(0.8),
            });
            for c in cups {
                e = e.with(Disk {
                    center: *c,
                    radius: 0.02,
                    z: 0.2,
                    height: 0.02,
                    color: Rgba::WHITE,
                });
            }
            entities.push(e);
        }
        SceneUpdate {
            entities,
            deletions: Vec::new(),
        }
    }
}

/// The downlinked estimate's ring and heading tick, in its frame `base_estimate`; `radius` (m).
fn estimate_entity(outline: &[[f64; 2]], radius: f64) -> SceneEntity {
    // Inside the base's outline, two pixels wide at any zoom, so that it never reads as the
    // base itself; a tick along its heading.
    SceneEntity::new("base_estimate", "base_estimate")
        .with(Polyline {
            points: outline.to_vec(),
            closed: true,
            z: 0.27,
            thickness: 2.0,
            scale_invariant: true,
            color: Rgba::CYAN,
        })
        .with(Polyline {
            points: vec![[0.0, 0.0], [radius, 0.0]],
            closed: false,
            z: 0.27,
            thickness: 2.0,
            scale_invariant: true,
            color: Rgba::CYAN,
        })
}

/// The desired tip paths (arm 0 green, arm 1 yellow), two pixels wide at any zoom.
fn tip_paths_entity(tip_paths: [Vec<[f64; 2]>; 2]) -> SceneEntity {
    let mut paths = SceneEntity::new("tip_paths", "world");
    for (a, path) in tip_paths.into_iter().enumerate() {
        if path.len() >= 2 {
            paths = paths.with(Polyline {
                points: path,
                closed: false,
                z: 0.35,
                thickness: 2.0,
                scale_invariant: true,
                color: if a == 0 { Rgba::GREEN } else { Rgba::YELLOW },
            });
        }
    }
    paths
}

/// `/tf` of a scene tick: the table, the base, the links and the objects in `world`.
fn transforms(truth: &plant::Truth) -> Vec<FrameTransform> {
    let mut tf = Vec::with_capacity(2 + truth.links.len() + truth.objects.len());
    tf.push(FrameTransform::new("world", "table", 0.0, 0.0, 0.0));
    tf.push(FrameTransform::new(
        "world",
        "base",
        truth.base.pose.x,
        truth.base.pose.y,
        truth.base.pose.theta,
    ));
    for (j, link) in truth.links.iter().enumerate() {
        tf.push(FrameTransform::new(
            "world",
            link_frame(j),
            link.pose.x,
            link.pose.y,
            link.pose.theta,
        ));
    }
    for (i, o) in truth.objects.iter().enumerate() {
        tf.push(FrameTransform::new(
            "world",
            format!("object{i}"),
            o.pose.x,
            o.pose.y,
            o.pose.theta,
        ));
    }
    tf
}

/// The jets over one truth sample's interval, summed each base tick.
#[derive(Clone, Copy, Debug, Default)]
struct JetSums {
    thrust: [f64; THRUSTER_COUNT],
    /// Base frame.
    force: [f64; 2],
    torque: f64,
    ticks: u32,
}

pub use crate::scenario::DEFAULT_EPOCH_NS;

/// The log of one run.
pub struct RunLog {
    logger: Logger,
    ch: Channels,
    view: Arc<TruthView>,
    error: Option<LogError>,
    /// Momentum from the jets' impulse, integrated every tick.
    from_jets: Option<([f64; 2], f64)>,
    jets: JetSums,
    /// The mode as the downlink last told it.
    mode: Mode,
    tip_paths: [Vec<[f64; 2]>; 2],
    /// Log time of simulated time zero (ns since the Unix epoch).
    epoch_ns: u64,
    /// The latest [`HISTORY_LEN`] events on `/events`, each with its time (s).
    history: VecDeque<(f64, LogEvent)>,
}

impl RunLog {
    /// Creates the log at `path` for `file` on robot `spec` (whose text is `robot_toml`) with
    /// `seed`. `lockstep`: wait for the writer rather than drop (same run, same file).
    pub fn create(
        path: &Path,
        file: &ScenarioFile,
        spec: &RobotSpec,
        robot_toml: &str,
        seed: u64,
        lockstep: bool,
    ) -> Result<Self, LogError> {
        Self::create_live(path, file, spec, robot_toml, seed, lockstep, None)
    }

    /// [`RunLog::create`], and with `live` also a Foxglove WebSocket server there that serves
    /// every message as it is written ([`RunLog::live_addr`]); the file is the same either way.
    pub fn create_live(
        path: &Path,
        file: &ScenarioFile,
        spec: &RobotSpec,
        robot_toml: &str,
        seed: u64,
        lockstep: bool,
        live: Option<SocketAddr>,
    ) -> Result<Self, LogError> {
        let logger = Logger::create(
            path,
            LoggerOptions {
                overflow: if lockstep {
                    Overflow::Wait
                } else {
                    Overflow::Drop
                },
                live,
                ..LoggerOptions::default()
            },
        )?;
        // Registered in this order, which is the order of the file's channels.
        let base = logger.register_channel()?;
        let joints = logger.register_channel()?;
        let tracking = logger.register_channel()?;
        let estimate = logger.register_channel()?;
        let momentum = logger.register_channel()?;
        let thrusters = logger.register_channel()?;
        let resources = logger.register_channel()?;
        let housekeeping = HK_STRUCTURES
            .iter()
            .map(|s| logger.register_telemetry(housekeeping_spec(s)))
            .collect::<Result<_, _>>()?;
        let host = logger.register_channel()?;
        let link = if lockstep {
            None
        } else {
            Some(logger.register_channel()?)
        };
        let tf_estimate = logger.register_transforms(TOPIC_TF_ESTIMATE)?;
        let scene_estimate = logger.register_scene(TOPIC_SCENE_ESTIMATE)?;
        let scene_table = logger.register_scene(TOPIC_SCENE_TABLE)?;
        let scene_paths = logger.register_scene(TOPIC_SCENE_PATHS)?;
        let heartbeat = logger.register_beacon_log(TOPIC_HEARTBEAT)?;
        let history = logger.register_event_history(TOPIC_EVENT_HISTORY)?;
        let radio = [
            logger.register_telemetry(radio_spec(
                TOPIC_RADIO_TM,
                "freeflyer.radio.Packet",
                "the telemetry packet as received, CCSDS space packet with PUS-C header and CRC",
            ))?,
            logger.register_telemetry(radio_spec(
                TOPIC_RADIO_TC,
                "freeflyer.radio.Packet",
                "the telecommand packet as sent, CCSDS space packet with PUS-C header and CRC",
            ))?,
        ];
        let ch = Channels {
            tf_estimate,
            scene_estimate,
            tracking,
            estimate,
            housekeeping,
            radio,
            heartbeat,
            history,
        };
        let truth_channels = TruthChannels {
            base,
            joints,
            momentum,
            thrusters,
            resources,
            host,
            link,
        };
        let epoch_ns = file.epoch_ns;
        logger.write_run_metadata(&RunMetadata {
            scenario: file.name.clone(),
            seed,
            project_version: env!("CARGO_PKG_VERSION").to_string(),
            robot: robot_metadata(spec),
        })?;
        let mut scenario_meta = BTreeMap::new();
        scenario_meta.insert("name".to_string(), file.name.clone());
        scenario_meta.insert("description".to_string(), file.description.clone());
        scenario_meta.insert("duration_s".to_string(), file.duration.to_string());
        scenario_meta.insert("source".to_string(), file.source.clone());
        scenario_meta.insert("epoch_ns".to_string(), epoch_ns.to_string());
        logger.write_metadata("freeflyer.scenario", scenario_meta)?;
        logger.attach(
            epoch_ns,
            &format!("{}.toml", file.name),
            "application/toml",
            file.text.clone().into_bytes(),
        )?;
        logger.attach(
            epoch_ns,
            "robot.toml",
            "application/toml",
            robot_toml.as_bytes().to_vec(),
        )?;
        let object_radius = file
            .plant
            .objects
            .iter()
            .map(|o| (o.radius, o.cups.iter().map(|c| c.position).collect()))
            .collect();
        let estimate_outline = (0..=32)
            .map(|k| {
                let a = k as f64 * std::f64::consts::TAU / 32.0;
                let r = ESTIMATE_RING * spec.base.radius;
                [r * a.cos(), r * a.sin()]
            })
            .collect();
        let view = Arc::new(TruthView {
            spec: spec.clone(),
            ch: truth_channels,
            object_radius,
            table: [file.plant.table.width, file.plant.table.length],
            estimate_outline,
            scene_table,
            scene_paths,
        });
        Ok(Self {
            logger,
            ch,
            view,
            error: None,
            from_jets: None,
            jets: JetSums::default(),
            mode: Mode::Safe,
            tip_paths: [Vec::new(), Vec::new()],
            epoch_ns,
            history: VecDeque::with_capacity(HISTORY_LEN),
        })
    }

    /// Log time of simulated time `t` (s).
    fn ns(&self, t: f64) -> u64 {
        self.epoch_ns.saturating_add(tools::ns_from_secs(t))
    }

    /// Log time of simulated time zero (ns since the Unix epoch).
    pub fn epoch_ns(&self) -> u64 {
        self.epoch_ns
    }

    /// Writes a metadata record `name` (e.g. a campaign run's seed and drawn values).
    pub fn metadata(&self, name: &str, entries: BTreeMap<String, String>) -> Result<(), LogError> {
        self.logger.write_metadata(name, entries)
    }

    /// Attaches a file's bytes to the log (e.g. the flight model's robot file when it differs
    /// from the plant's).
    pub fn attach(&self, name: &str, media_type: &str, data: Vec<u8>) -> Result<(), LogError> {
        self.logger.attach(self.epoch_ns, name, media_type, data)
    }

    /// The log file, once finished.
    pub fn path(&self) -> &Path {
        self.logger.path()
    }

    /// The file being written until the log is finished.
    pub fn partial_path(&self) -> &Path {
        self.logger.partial_path()
    }

    /// Where the live view listens, if the log has one, once every channel declared so far is
    /// served (a viewer connecting then is advertised them all).
    pub fn live_addr(&self) -> Option<SocketAddr> {
        let addr = self.logger.live_addr()?;
        // A writer that has stopped has its error reported where the run writes.
        let _ = self.logger.settle();
        Some(addr)
    }

    /// Messages dropped because the writer fell behind (only without lockstep).
    pub fn dropped(&self) -> u64 {
        self.logger.dropped()
    }

    fn keep(&mut self, r: Result<(), LogError>) {
        if let Err(e) = r
            && self.error.is_none()
        {
            self.error = Some(e);
        }
    }

    /// An event as it came down (PUS 5), received at simulated time `received` (s); a mode
    /// change moves the scene's mode label.
    pub fn event(&mut self, e: &SeenEvent, received: f64) {
        if let EventArgs::ModeChanged { to, .. } = e.args {
            self.mode = to;
        }
        let severity = match e.severity {
            FswSeverity::Debug => Severity::Debug,
            FswSeverity::Info => Severity::Info,
            FswSeverity::Warning => Severity::Warning,
            FswSeverity::Error => Severity::Error,
            FswSeverity::Critical => Severity::Fatal,
        };
        let event = LogEvent::new(severity, "fsw", format!("{}: {}", event_name(e.id), e.args));
        let (t, stamp) = (self.ns(received), self.ns(e.t));
        if e.id == EventId::Heartbeat {
            let _ = self.logger.log_event_on(self.ch.heartbeat, t, stamp, event);
            return;
        }
        let _ = self.logger.log_event_stamped(t, stamp, event.clone());
        push_history(&mut self.history, e.t, event);
        let _ = self.logger.log_event_history(
            self.ch.history,
            t,
            self.history.iter().rev().cloned().collect(),
        );
    }

    /// A raw packet: telemetry as the ground received it at `t` (s), or a telecommand as it
    /// sent it; `on_board` is its on-board time (s).
    pub fn radio(&mut self, tm: bool, t: f64, on_board: f64, packet: &[u8]) {
        let n = packet.len().min(RADIO_MAX);
        let mut values = Vec::with_capacity(2 + RADIO_MAX);
        values.push(on_board);
        values.push(n as f64);
        values.extend(packet[..n].iter().map(|b| f64::from(*b)));
        values.resize(2 + RADIO_MAX, 0.0);
        let ch = &self.ch.radio[usize::from(!tm)];
        let r = self.logger.log_telemetry(self.ns(t), ch, &values);
        self.keep(r);
    }

    /// A command as the ground sends it.
    pub fn issued(&self, t: f64, seq: u16, c: &Issued) {
        let _ = self.logger.log_command(
            self.ns(t),
            CommandRecord {
                sequence: u32::from(seq),
                command: c.name.into(),
                arguments: c.args.clone(),
                stage: CommandStage::Issued,
                reason: String::new(),
            },
        );
    }

    /// A stage of a command's verification as it comes down (PUS 1): accepted, completed, or
    /// refused with its reason. `own_repeat`: a refusal as a repeat is of this ground's own
    /// resend ([`crate::ground::Tracked::is_repeat_of_own`]), so it tells how the first ended.
    pub fn verification(
        &self,
        t: f64,
        seq: u16,
        stage: Stage,
        result: Result<(), Reject>,
        own_repeat: bool,
        issued: Option<&Issued>,
    ) {
        let (stage, reason) = match (stage, result) {
            (_, Err(Reject::Duplicate { failed: None, .. })) if own_repeat => (
                CommandStage::Completed,
                "completed; learnt from a resend's repeat".into(),
            ),
            (_, Err(r @ Reject::Duplicate { .. })) => (
                CommandStage::Rejected,
                format!(
                    "{r}: its count was taken on board by a telecommand this ground did not send"
                ),
            ),
            (_, Err(r)) => (CommandStage::Rejected, r.to_string()),
            (Stage::Completed, Ok(())) => (CommandStage::Completed, String::new()),
            (_, Ok(())) => (CommandStage::Accepted, String::new()),
        };
        let _ = self.logger.log_command(
            self.ns(t),
            CommandRecord {
                sequence: u32::from(seq),
                command: issued.map_or("UNKNOWN", |i| i.name).into(),
                arguments: issued.map_or(String::new(), |i| i.args.clone()),
                stage,
                reason,
            },
        );
    }

    /// A housekeeping report as it came down, received at simulated time `received` (s), and
    /// what the ground measured of it against the truth of its instant.
    pub fn housekeeping(&mut self, hk: &Housekeeping, paired: Option<&Paired>, received: f64) {
        let rx_ns = self.ns(received);
        if let Some(ch) = self.ch.housekeeping.get(usize::from(hk.structure.sid)) {
            let r = self
                .logger
                .log_telemetry_stamped(rx_ns, self.ns(hk.t), ch, hk.points());
            self.keep(r);
        }
        if let Some(mode) = hk.mode() {
            self.mode = mode;
        }
        let Some(p) = paired else { return };
        let t_ns = self.ns(p.t);
        if let Some(e) = p.estimate {
            let r = self.logger.log_transforms_stamped(
                self.ch.tf_estimate,
                rx_ns,
                t_ns,
                vec![FrameTransform::new(
                    "world",
                    "base_estimate",
                    e.pose.x,
                    e.pose.y,
                    e.pose.theta,
                )],
            );
            self.keep(r);
            // Its ring beside it, so that the scene never draws a frame not yet known.
            let ring = estimate_entity(
                &self.view.estimate_outline,
                ESTIMATE_RING * self.view.spec.base.radius,
            );
            let r = self.logger.log_scene_on(
                self.ch.scene_estimate,
                rx_ns,
                SceneUpdate::of(vec![ring]),
            );
            self.keep(r);
            let sample = EstimateError {
                error: e.error,
                angle_error: e.angle_error,
            };
            let r = self
                .logger
                .log_sample_stamped(rx_ns, t_ns, &self.ch.estimate, &sample);
            self.keep(r);
        }
        if let Some(c) = p.references {
            if let Some(desired) = c.flown.tips {
                for (path, d) in self.tip_paths.iter_mut().zip(desired) {
                    if path.len() == PATH_POINTS {
                        path.remove(0);
                    }
                    path.push(d);
                }
            }
            // What is not flown has nothing to measure: null in the log (NaN here), which a plot
            // leaves out, rather than a zero it would draw.
            let flown = |yes: bool, v: f64| if yes { v } else { f64::NAN };
            let (tips, object, base) = (
                c.flown.tips.is_some(),
                c.flown.object.is_some(),
                c.flown.base.is_some(),
            );
            let tracking = standard::TruthTracking::<GRIPPER_COUNT> {
                tip_error: c.tip_error.map(|e| flown(tips, e)),
                object_error: flown(object, c.object_error.0),
                object_angle_error: flown(object, c.object_error.1),
                base_error: flown(base, c.base_error.0),
                base_angle_error: flown(base, c.base_error.1),
            };
            let r = self
                .logger
                .log_sample_stamped(rx_ns, t_ns, &self.ch.tracking, &tracking);
            self.keep(r);
        }
    }

    /// Called after every base tick `tick` (1-based), and with 0 before the first for the
    /// initial state; logs the truth at the channel rates.
    pub fn tick(&mut self, tick: u64, sim: &Simulation, timing: &TickTiming) {
        let t_ns = self.ns(sim.time().as_secs_f64());
        // Every SCENE_EVERY ticks and never between (50 Hz exactly, as a viewer counts it:
        // messages less one over their span), on the same instants as the downlinked reports.
        let scene = tick.is_multiple_of(SCENE_EVERY);
        let telemetry = tick.is_multiple_of(TELEMETRY_EVERY);
        // The slow topics start with the first scene, so that a log shows them at once.
        let first = tick == 0;
        let dt = sim.plant.dt();
        let vec = |v: [f64; 2]| Vector2::new(v[0], v[1]);
        let load = sim.plant.jet_load();
        let base = sim.plant.base_state();
        // The momentum the jets' impulse alone would give, integrated every tick.
        let jet = ExternalLoad {
            body: 0,
            point: vec(base.com),
            force: vec(load.force),
            torque: load.torque,
        };
        let (l, h) = match self.from_jets {
            Some((mut l, mut h)) => {
                let com = sim.plant.centre_of_mass();
                let (l_dot, h_dot) = momentum_rates_about(&vec(com), &[jet]);
                l[0] += l_dot.x * dt;
                l[1] += l_dot.y * dt;
                h += h_dot * dt;
                (l, h)
            }
            None => {
                let m = sim.plant.momentum();
                (m.linear, m.angular)
            }
        };
        self.from_jets = Some((l, h));
        let body = rotate_by(-base.pose.theta, &vec(load.force));
        let jets = &mut self.jets;
        for (k, sum) in jets.thrust.iter_mut().enumerate() {
            if load.firing & (1 << k) != 0 {
                *sum += self.view.spec.thrusters[k].thrust;
            }
        }
        jets.force[0] += body.x;
        jets.force[1] += body.y;
        jets.torque += load.torque;
        jets.ticks += 1;
        if !(scene || telemetry) {
            return;
        }
        // The whole truth only on the ticks that log it; the writer thread makes the messages.
        let truth = sim.plant.truth();
        let scene = scene.then(|| SceneFrame {
            mode: self.mode,
            table: first || tick.is_multiple_of(TABLE_EVERY),
            tip_paths: (first || tick.is_multiple_of(PATH_EVERY)).then(|| self.tip_paths.clone()),
        });
        let samples = telemetry.then(|| self.samples(&truth, (l, h), sim, timing));
        let frame = TruthFrame {
            view: Arc::clone(&self.view),
            t_ns,
            truth,
            scene,
            samples,
        };
        let r = self.logger.log_composed(Box::new(frame));
        self.keep(r);
    }

    /// The truth samples of a telemetry tick; `from_jets` is the momentum the jets alone give.
    fn samples(
        &mut self,
        truth: &plant::Truth,
        from_jets: ([f64; 2], f64),
        sim: &Simulation,
        timing: &TickTiming,
    ) -> TruthSamples {
        let cal = sim.plant.calibration();
        let sensors = sim.sensors();
        let b = truth.state.base;
        let bv = truth.state.base_velocity;
        let sums = std::mem::take(&mut self.jets);
        let n = f64::from(sums.ticks.max(1));
        let (l, h) = from_jets;
        TruthSamples {
            base: standard::TruthBase {
                x: b.x,
                y: b.y,
                theta: b.theta,
                vx: bv[0],
                vy: bv[1],
                omega: bv[2],
            },
            joints: standard::TruthJoints::<JOINT_COUNT> {
                q: truth.state.q,
                rate: truth.state.qd,
                q_sensed: core::array::from_fn(|j| cal.angle(sensors.joint_angle_adc[j])),
                rate_sensed: core::array::from_fn(|j| cal.rate(sensors.joint_rate_adc[j])),
                torque: truth.joint_torques,
            },
            momentum: standard::TruthMomentum {
                linear_x: truth.momentum.linear[0],
                linear_y: truth.momentum.linear[1],
                angular: truth.momentum.angular,
                linear_x_from_jets: l[0],
                linear_y_from_jets: l[1],
                angular_from_jets: h,
            },
            thrusters: standard::TruthThrusters::<THRUSTER_COUNT> {
                thrust: sums.thrust.map(|f| f / n),
                force_x: sums.force[0] / n,
                force_y: sums.force[1] / n,
                torque: sums.torque / n,
            },
            resources: standard::TruthResources {
                gas_pressure: truth.gas_pressure,
                gas_mass: truth.gas_mass,
                battery_voltage: truth.battery_voltage,
                battery_charge: truth.battery_energy / self.view.spec.battery.capacity,
            },
            host: HostTiming {
                fsw_tick: timing.last_by_group.iter().copied().fold(0.0, f64::max),
                fsw_tick_max: timing.max_by_group,
                fsw_tick_mean: if timing.ticks > 0 {
                    timing.total / timing.ticks as f64
                } else {
                    0.0
                },
            },
            link: self.view.ch.link.as_ref().map(|_| {
                let l = sim.link_stats();
                let recent = || l.recent(TELEMETRY_EVERY as usize);
                LinkTiming {
                    round_trip: recent().last().unwrap_or(0.0),
                    round_trip_max: recent().fold(0.0, f64::max),
                    late: l.late as f64,
                    lost: l.lost as f64,
                    dropped: l.dropped as f64,
                }
            }),
        }
    }

    /// The run's verdict as an event at the end.
    pub fn verdict(&self, report: &Report) {
        let t = self.ns(report.simulated);
        // The history goes on with the verdicts; the run's own is not changed (it ends here).
        let mut history = self.history.clone();
        let mut log = |event: LogEvent| {
            let _ = self.logger.log_event(t, event.clone());
            push_history(&mut history, report.simulated, event);
            let _ = self.logger.log_event_history(
                self.ch.history,
                t,
                history.iter().rev().cloned().collect(),
            );
        };
        for o in &report.outcomes {
            let sev = match o.verdict {
                Verdict::Pass => Severity::Info,
                Verdict::Fail => Severity::Error,
                Verdict::NotApplicable => Severity::Warning,
            };
            // In the criterion's own units, as the terminal summary prints it.
            let measured = crate::record::display(o.measured, o.unit);
            log(LogEvent::new(
                sev,
                "scenario",
                format!(
                    "{}: {}: {measured} ({})",
                    match o.verdict {
                        Verdict::Pass => "passed",
                        Verdict::Fail => "failed",
                        Verdict::NotApplicable => "not judged",
                    },
                    o.label,
                    o.threshold
                ),
            ));
        }
        for line in &report.integrity {
            log(LogEvent::new(
                Severity::Error,
                "scenario",
                format!("failed: the run cannot be trusted: {line}"),
            ));
        }
        log(LogEvent::new(
            if report.passed() {
                Severity::Info
            } else {
                Severity::Error
            },
            "scenario",
            format!(
                "scenario {} {}",
                report.scenario,
                if report.outcomes.is_empty() {
                    "has no criteria: not judged"
                } else if report.passed() {
                    "passed"
                } else {
                    "failed"
                }
            ),
        ));
    }

    /// Finishes the file; returns what it holds, or the first error met while logging.
    pub fn finish(self) -> Result<LogStats, LogError> {
        let stats = self.logger.finish();
        match self.error {
            Some(e) => Err(e),
            None => stats,
        }
    }
}

/// Frame (and entity) name of link `j` in joint order.
pub fn link_frame(j: usize) -> String {
    format!("arm{}.link{}", j / 2, j % 2)
}

/// The table slab and its edge rails; `w` × `l` (m) along x × y.
fn table_entity(w: f64, l: f64) -> SceneEntity {
    let mut e = SceneEntity::new("table", "table").with(Rectangle {
        center: [0.0, 0.0],
        theta: 0.0,
        length: w,
        width: l,
        z: -0.05,
        height: 0.05,
        color: Rgba::DARK_GREY,
    });
    for (center, length, theta) in [
        ([0.0, 0.5 * l], w, 0.0),
        ([0.0, -0.5 * l], w, 0.0),
        ([0.5 * w, 0.0], l, FRAC_PI_2),
        ([-0.5 * w, 0.0], l, FRAC_PI_2),
    ] {
        e = e.with(Rectangle {
            center,
            theta,
            length,
            width: 0.05,
            z: 0.0,
            height: 0.08,
            color: Rgba::GREY,
        });
    }
    e
}

fn robot_metadata(spec: &RobotSpec) -> BTreeMap<String, String> {
    let mut m = BTreeMap::new();
    m.insert("base.mass".into(), format!("{} kg", spec.base.mass));
    m.insert(
        "base.inertia".into(),
        format!("{} kg·m²", spec.base.inertia),
    );
    m.insert("base.radius".into(), format!("{} m", spec.base.radius));
    m.insert("total_mass".into(), format!("{} kg", spec.total_mass()));
    for j in 0..JOINT_COUNT {
        let l = spec.link(j);
        let n = link_frame(j);
        m.insert(format!("{n}.length"), format!("{} m", l.length));
        m.insert(format!("{n}.mass"), format!("{} kg", l.mass));
        m.insert(format!("{n}.inertia"), format!("{} kg·m²", l.inertia));
        m.insert(
            format!("{n}.max_joint_torque"),
            format!("{} N·m", spec.joint(j).max_joint_torque()),
        );
    }
    for (k, t) in spec.thrusters.iter().enumerate() {
        m.insert(format!("thruster{k}.thrust"), format!("{} N", t.thrust));
    }
    m.insert("gas.mass".into(), format!("{} kg", spec.gas.mass));
    m
}

/// `event` at `t` (s) as the newest of the history, the oldest dropped past [`HISTORY_LEN`].
fn push_history(history: &mut VecDeque<(f64, LogEvent)>, t: f64, event: LogEvent) {
    if history.len() == HISTORY_LEN {
        history.pop_front();
    }
    history.push_back((t, event));
}
