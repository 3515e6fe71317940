//! One simulated robot: the rapier plant and the flight software in lockstep at the base tick,
//! the flight software in this process or on the far side of a link ([`crate::link`]).

use fsw::cmd::Command;
use fsw::exec::FlightSoftware;
use fsw::fdir::FdirConfig;
use fsw::gnc::{ArlGnc, GncConfig};
use fsw::hw::{ActuatorFrame, FrameDigest, SensorFrame};
use fsw::node::{BootError, FlightConfig, RunSummary, TickReport, boot};
use fsw::params::ParamId;
use fsw::pus::{SEQ_MODULO, TimeOrigin, encode_tc};
use fsw::thrusters::{Thruster, ThrusterGeometry};
use fsw::time::Instant;
use plant::{Plant, PlantConfig, PlantError, RobotSpec, Scenario};

use crate::config::{ConfigError, arl_params};
use crate::link::{
    FlightComputer, InProcess, LinkError, LinkStats, Placement, SpaceKey, TickOutput, connect,
    spawn,
};

/// Why a simulation could not be built.
#[derive(Debug)]
pub enum SimError {
    /// The plant rejected the robot or scenario.
    Plant(PlantError),
    /// The robot file does not fit the flight model.
    Config(ConfigError),
    /// The flight software would not start from the robot file (its thrusters, its model, a
    /// parameter out of bounds).
    Boot(BootError),
    /// The flight computer on the far side of the link could not be started or reached.
    Link(LinkError),
}

impl core::fmt::Display for SimError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            SimError::Plant(e) => write!(f, "{e}"),
            SimError::Config(e) => write!(f, "{e}"),
            // What came from the robot file says so.
            SimError::Boot(BootError::Geometry(e)) => {
                write!(f, "the robot file's thrusters do not work: {e}")
            }
            SimError::Boot(BootError::Param(id, e)) => write!(
                f,
                "parameter {id} from the robot file was refused: {e} (bounds {} to {} {})",
                id.spec().min,
                id.spec().max,
                id.spec().unit
            ),
            SimError::Boot(e) => write!(f, "{e}"),
            SimError::Link(e) => write!(f, "the flight computer: {e}"),
        }
    }
}

impl std::error::Error for SimError {}

impl From<BootError> for SimError {
    fn from(e: BootError) -> Self {
        SimError::Boot(e)
    }
}

impl From<LinkError> for SimError {
    /// A configuration refused in this process is the flight software's own refusal.
    fn from(e: LinkError) -> Self {
        match e {
            LinkError::Boot(e)
                if !matches!(
                    e,
                    BootError::Remote(..) | BootError::Unreadable(_) | BootError::Busy
                ) =>
            {
                SimError::Boot(e)
            }
            e => SimError::Link(e),
        }
    }
}

/// Starts the flight computer `placement` names, configured with `config`, its space link
/// keyed with `space` (a flight computer someone else started has its own key file).
fn start(
    placement: &Placement,
    config: &FlightConfig,
    space: Option<&SpaceKey>,
) -> Result<Box<dyn FlightComputer>, LinkError> {
    match placement {
        Placement::InProcess => Ok(Box::new(InProcess::start(config, space)?)),
        Placement::Connect(at, key) => connect(at, key, config),
        Placement::Process { link, node } => spawn(*link, node, config, space),
        Placement::Qemu { qemu, firmware } => crate::qemu::start(qemu, firmware, config, space),
    }
}

/// The flight software's thruster jets from the robot file.
fn jets(spec: &RobotSpec) -> [Thruster; 8] {
    core::array::from_fn(|k| {
        let t = spec.thrusters.get(k);
        Thruster {
            position: t.map_or([0.0; 2], |t| t.position),
            direction: t.map_or([1.0, 0.0], |t| t.direction),
            thrust: t.map_or(0.0, |t| t.thrust),
        }
    })
}

/// The flight software's thruster layout from the robot file.
pub fn thruster_geometry(spec: &RobotSpec) -> Result<ThrusterGeometry, SimError> {
    ThrusterGeometry::new(jets(spec)).map_err(|e| SimError::Boot(BootError::Geometry(e)))
}

/// Simulated time zero unless a scenario says otherwise: 2026-01-01T00:00:00Z (ns since the
/// Unix epoch).
pub const DEFAULT_EPOCH_NS: u64 = 1_767_225_600_000_000_000;

/// TAI − UTC from each date on (Unix seconds of the UTC midnight it starts at, seconds): every
/// leap second since 1972 (IERS Bulletin C; none announced after 2017-01-01 as of this table).
const TAI_MINUS_UTC: [(u64, u64); 28] = [
    (63_072_000, 10),    // 1972-01-01
    (78_796_800, 11),    // 1972-07-01
    (94_694_400, 12),    // 1973-01-01
    (126_230_400, 13),   // 1974-01-01
    (157_766_400, 14),   // 1975-01-01
    (189_302_400, 15),   // 1976-01-01
    (220_924_800, 16),   // 1977-01-01
    (252_460_800, 17),   // 1978-01-01
    (283_996_800, 18),   // 1979-01-01
    (315_532_800, 19),   // 1980-01-01
    (362_793_600, 20),   // 1981-07-01
    (394_329_600, 21),   // 1982-07-01
    (425_865_600, 22),   // 1983-07-01
    (489_024_000, 23),   // 1985-07-01
    (567_993_600, 24),   // 1988-01-01
    (631_152_000, 25),   // 1990-01-01
    (662_688_000, 26),   // 1991-01-01
    (709_948_800, 27),   // 1992-07-01
    (741_484_800, 28),   // 1993-07-01
    (773_020_800, 29),   // 1994-07-01
    (820_454_400, 30),   // 1996-01-01
    (867_715_200, 31),   // 1997-07-01
    (915_148_800, 32),   // 1999-01-01
    (1_136_073_600, 33), // 2006-01-01
    (1_230_768_000, 34), // 2009-01-01
    (1_341_100_800, 35), // 2012-07-01
    (1_435_708_800, 36), // 2015-07-01
    (1_483_228_800, 37), // 2017-01-01
];

/// TAI − UTC at `unix_s` (s): 0 before 1972, when UTC had no whole leap seconds (Yamcs counts
/// so too).
fn tai_minus_utc(unix_s: u64) -> u64 {
    TAI_MINUS_UTC
        .iter()
        .take_while(|(from, _)| *from <= unix_s)
        .last()
        .map_or(0, |(_, d)| *d)
}

/// Where a run's flight clock sits on the mission's time scale: the on-board time (TAI since
/// 1970-01-01T00:00:00 TAI, [`fsw::pus::MISSION_EPOCH`]) of simulated time zero, the
/// scenario's epoch `epoch_ns` (ns of UTC since the Unix epoch) plus TAI − UTC then.
pub fn time_origin(epoch_ns: u64) -> TimeOrigin {
    let leap = tai_minus_utc(epoch_ns / 1_000_000_000);
    TimeOrigin(epoch_ns.saturating_add(leap * 1_000_000_000))
}

/// The time reports' rate a run's flight software boots with: none, until a ground asks with
/// `time_report_rate` (TC(9,1)). Reports on by default would add packets to every run's
/// downlink, and over a lossy link what the ground loses, resends and so flies follows the
/// packets (the lossy-link scenario's flight changed with them).
pub const TIME_REPORT_EXPONENT: u8 = fsw::exec::TIME_REPORTS_OFF;

/// Everything the flight software is built from, from the robot file and the controller
/// settings: what a flight computer is sent at start; `origin` places its clock on the mission's
/// time scale ([`time_origin`]).
pub fn flight_config(
    spec: &RobotSpec,
    control: GncConfig,
    epoch: Instant,
    origin: TimeOrigin,
) -> Result<FlightConfig, SimError> {
    let limits = core::array::from_fn(|j| {
        let js = spec.joint(j);
        (js.lower_limit, js.upper_limit)
    });
    let mut params = heapless::Vec::new();
    if let Some(t) = spec.thrusters.first() {
        for p in [
            (ParamId::ValveOpenDelay, t.open_delay),
            (ParamId::ValveCloseDelay, t.close_delay),
            (ParamId::ValveMinOn, t.min_on_time),
        ] {
            let _ = params.push(p);
        }
    }
    let torque = (0..4)
        .map(|j| spec.joint(j).max_joint_torque())
        .fold(f64::INFINITY, f64::min);
    let _ = params.push((ParamId::TorqueLimit, torque));
    Ok(FlightConfig {
        epoch,
        origin,
        time_reports: TIME_REPORT_EXPONENT,
        jets: jets(spec),
        calibration: spec.calibration(),
        fdir: FdirConfig::with_joint_limits(limits),
        params,
        control,
    })
}

/// Plant and flight software stepping together.
pub struct Simulation {
    /// The hardware stand-in.
    pub plant: Plant,
    flight: Box<dyn FlightComputer>,
    out: TickOutput,
    sensors: SensorFrame,
    frame: ActuatorFrame,
    seq: u16,
    uplink: Vec<Vec<u8>>,
    grant: u8,
    digest: FrameDigest,
    dropouts: Vec<(Instant, Instant)>,
    stats: LinkStats,
    failed: Option<LinkError>,
    origin: TimeOrigin,
}

/// What the flight computer is booted with besides its configuration: its clock's origin on
/// the mission's time scale and, when the space link flies frames, its SDLS key.
#[derive(Clone, Copy, Debug)]
pub struct FlightBoot<'a> {
    /// The space link's key; `None`: bare packets.
    pub space: Option<&'a SpaceKey>,
    /// The flight clock's zero on the mission's time scale.
    pub origin: TimeOrigin,
}

impl Simulation {
    /// Builds both sides from one robot file and scenario, the flight software in this process
    /// with its clock at the default epoch ([`DEFAULT_EPOCH_NS`]); it starts in Safe.
    pub fn new(
        spec: &RobotSpec,
        scenario: &Scenario,
        plant_config: &PlantConfig,
        control: impl FnOnce(GncConfig) -> GncConfig,
    ) -> Result<Self, SimError> {
        let origin = time_origin(DEFAULT_EPOCH_NS);
        Self::placed(
            spec,
            scenario,
            plant_config,
            control,
            &Placement::InProcess,
            origin,
        )
    }

    /// As [`Simulation::new`], the flight software where `placement` says, its clock at
    /// `origin` on the mission's time scale.
    pub fn placed(
        spec: &RobotSpec,
        scenario: &Scenario,
        plant_config: &PlantConfig,
        control: impl FnOnce(GncConfig) -> GncConfig,
        placement: &Placement,
        origin: TimeOrigin,
    ) -> Result<Self, SimError> {
        Self::with_model(
            spec,
            scenario,
            plant_config,
            spec,
            control,
            placement,
            origin,
        )
    }

    /// As [`Simulation::placed`], with the plant built from `spec` and the flight software from
    /// `model_spec`: its rigid-body model, thruster layout, I/O calibration, joint limits, valve
    /// timings and torque limit. The two differ when a campaign disperses the model's error.
    pub fn with_model(
        spec: &RobotSpec,
        scenario: &Scenario,
        plant_config: &PlantConfig,
        model_spec: &RobotSpec,
        control: impl FnOnce(GncConfig) -> GncConfig,
        placement: &Placement,
        origin: TimeOrigin,
    ) -> Result<Self, SimError> {
        Self::with_space_link(
            spec,
            scenario,
            plant_config,
            model_spec,
            control,
            placement,
            FlightBoot {
                space: None,
                origin,
            },
        )
    }

    /// As [`Simulation::with_model`], the flight computer's clock at `flight.origin` and its
    /// space link keyed with `flight.space`: the radio then carries TC and TM transfer frames to
    /// and from it ([`Simulation::uplink`] takes frames, [`Simulation::output`] gives them).
    pub fn with_space_link(
        spec: &RobotSpec,
        scenario: &Scenario,
        plant_config: &PlantConfig,
        model_spec: &RobotSpec,
        control: impl FnOnce(GncConfig) -> GncConfig,
        placement: &Placement,
        flight: FlightBoot<'_>,
    ) -> Result<Self, SimError> {
        let FlightBoot { space, origin } = flight;
        let plant = Plant::new(spec, scenario, plant_config).map_err(SimError::Plant)?;
        let spec = model_spec;
        let model = arl_params(spec).map_err(SimError::Config)?;
        let config = flight_config(spec, control(GncConfig::new(model)), plant.time(), origin)?;
        // A configuration the flight software refuses is reported with its reason before any
        // flight computer is started (in this process, the node's own boot says why).
        if *placement != Placement::InProcess {
            boot(&config)?;
        }
        let sensors = plant.sensor_frame();
        let mut flight = start(placement, &config, space)?;
        flight.set_frames(space.is_some());
        Ok(Self {
            plant,
            flight,
            out: TickOutput::default(),
            sensors,
            frame: ActuatorFrame::SAFE,
            seq: 0,
            uplink: Vec::new(),
            grant: 0,
            digest: FrameDigest::new(),
            dropouts: Vec::new(),
            stats: LinkStats::default(),
            failed: None,
            origin,
        })
    }

    /// Where the flight clock sits on the mission's time scale: what the packets' on-board
    /// times are read back with.
    pub fn time_origin(&self) -> TimeOrigin {
        self.origin
    }

    /// Simulated time (plant clock).
    pub fn time(&self) -> Instant {
        self.plant.time()
    }

    /// The last actuator frame written.
    pub fn actuators(&self) -> &ActuatorFrame {
        &self.frame
    }

    /// The last sensor frame read.
    pub fn sensors(&self) -> &SensorFrame {
        &self.sensors
    }

    /// What the flight side reported after the last tick over the laboratory's link (which
    /// groups were due, for the host's timing; the rest for white-box tests). The ground
    /// station, the criteria and the log never read it: they know what came down the radio link.
    pub fn flight(&self) -> &TickReport {
        &self.out.report
    }

    /// Everything the last tick gave: actuators, report, telemetry packets.
    pub fn output(&self) -> &TickOutput {
        &self.out
    }

    /// The flight software itself, when it runs in this process.
    pub fn local(&self) -> Option<&FlightSoftware<ArlGnc>> {
        self.flight.local()
    }

    /// Where the flight software runs, in words.
    pub fn placement(&self) -> String {
        self.flight.describe()
    }

    /// The process id of the flight computer process this simulation started, if any.
    pub fn flight_pid(&self) -> Option<u32> {
        self.flight.pid()
    }

    /// The digest of every sensor frame delivered and actuator frame received so far.
    pub fn digest(&self) -> u64 {
        self.digest.value()
    }

    /// Round trips and losses so far.
    pub fn link_stats(&self) -> &LinkStats {
        &self.stats
    }

    /// The link's failure, once it failed: the run cannot go on.
    pub fn link_error(&self) -> Option<&LinkError> {
        self.failed.as_ref()
    }

    /// Paces the link by the wall clock: an answer later than `deadline` is lost to its tick.
    pub fn set_deadline(&mut self, deadline: Option<std::time::Duration>) -> Result<(), LinkError> {
        self.flight.set_deadline(deadline)
    }

    /// Late answers thrown away so far (real time over a link).
    pub fn discarded(&self) -> u64 {
        self.flight.discarded()
    }

    /// Messages from the flight computer's side dropped so far: failing their MAC, session,
    /// counter or layout.
    pub fn link_dropped(&self) -> u64 {
        self.flight.dropped()
    }

    /// Tick messages sent to the flight computer so far.
    pub fn ticks_sent(&self) -> u64 {
        self.flight.sent()
    }

    /// Sensor frames are lost on the way to the flight software in each `[from, to)` window
    /// (plant clock).
    pub fn set_dropouts(&mut self, windows: Vec<(Instant, Instant)>) {
        self.dropouts = windows;
    }

    /// Uplinks a command as a PUS telecommand of this simulation's own sequence counts (a
    /// driver without a ground station); the flight software takes it at its next slow cycle.
    /// Returns the sequence count used (modulo 2¹⁴).
    pub fn command(&mut self, cmd: &Command) -> u16 {
        self.seq = (self.seq + 1) % SEQ_MODULO;
        self.uplink(&encode_tc(self.seq, cmd));
        self.seq
    }

    /// Hands a telecommand, as the radio received it, to the flight computer with the next
    /// tick (more than a tick carries go with the ticks after).
    pub fn uplink(&mut self, tc: &[u8]) {
        self.uplink.push(tc.to_vec());
    }

    /// The radio takes up to `packets` telemetry packets from the flight computer in each tick
    /// from the next on (0 by default: the downlink queue holds, then overflows); they are in
    /// [`Simulation::output`] after the tick.
    pub fn grant_downlink(&mut self, packets: u8) {
        self.grant = packets.min(fsw::node::MAX_DOWNLINK as u8);
    }

    /// One base tick: the flight software reads the latest sensor frame and writes actuators,
    /// then the plant advances by its step and samples its sensors.
    pub fn step(&mut self) {
        self.step_timed();
    }

    /// As [`Simulation::step`], and returns the wall time the flight software's tick took (its
    /// round trip over a link): under the lockstep clock the scheduler's own execution times
    /// read zero, so a driver that wants the flight code's cost measures it here.
    pub fn step_timed(&mut self) -> std::time::Duration {
        let now = self.plant.time();
        let lost = self.dropouts.iter().any(|(a, b)| *a <= now && now < *b);
        let wire = self.sensors.to_wire();
        let sensors = if lost {
            self.stats.dropped += 1;
            None
        } else {
            self.digest.add(&wire);
            Some((&self.sensors, &wire))
        };
        let took = if self.failed.is_none() {
            let start = std::time::Instant::now();
            let r = self
                .flight
                .tick(now, sensors, &self.uplink, self.grant, &mut self.out);
            let took = start.elapsed();
            match r {
                Ok(false) => {
                    // No answer in time: the actuators hold their last frame. The commands went
                    // with the tick.
                    let sent = self.uplink.len().min(fsw::node::MAX_UPLINK);
                    self.uplink.drain(..sent);
                    self.stats.lost += 1;
                    self.out.downlink.clear();
                }
                Ok(true) => {
                    let sent = self.uplink.len().min(fsw::node::MAX_UPLINK);
                    self.uplink.drain(..sent);
                    if let Some((frame, wire)) = &self.out.actuators {
                        self.digest.add(wire);
                        self.frame = *frame;
                    }
                }
                Err(e) => {
                    // Without a flight computer the plant's drivers fall back to everything off.
                    self.failed = Some(e);
                    self.frame = ActuatorFrame::SAFE;
                    self.out.downlink.clear();
                }
            }
            took
        } else {
            std::time::Duration::ZERO
        };
        let t = took.as_secs_f64();
        self.stats.record(t);
        if t > self.plant.dt() {
            self.stats.late += 1;
        }
        self.sensors = self.plant.step(&self.frame);
        took
    }

    /// Ends the run with the flight computer: its own summary when it keeps one (a link).
    pub fn finish(&mut self) -> Result<Option<RunSummary>, LinkError> {
        if self.failed.is_some() {
            return Ok(None);
        }
        self.flight.finish()
    }

    /// Steps until `t` (plant clock).
    pub fn run_until(&mut self, t: Instant) {
        while self.plant.time() < t {
            self.step();
        }
    }
}
