//! One simulated robot: the rapier plant and the flight software in lockstep at the base tick.

use fsw::cmd::Command;
use fsw::control::{ArlController, ControlConfig, ControlError};
use fsw::exec::{FlightSoftware, FswConfig, InitError};
use fsw::fdir::FdirConfig;
use fsw::hw::{ActuatorFrame, SensorFrame};
use fsw::params::{ParamError, ParamId};
use fsw::pus::{SEQ_MODULO, encode_tc};
use fsw::thrusters::{GeometryError, Thruster, ThrusterGeometry};
use fsw::time::{Instant, LockstepClock};
use plant::{Plant, PlantConfig, PlantError, RobotSpec, Scenario};

use crate::config::{ConfigError, arl_params};

/// Why a simulation could not be built.
#[derive(Debug)]
pub enum SimError {
    /// The plant rejected the robot or scenario.
    Plant(PlantError),
    /// The robot file does not fit the flight model.
    Config(ConfigError),
    /// The thruster layout is invalid.
    Geometry(GeometryError),
    /// The controller rejected the model.
    Control(ControlError),
    /// The flight software would not start.
    Init(InitError),
    /// A parameter from the robot file is out of the flight software's bounds.
    Param(ParamId, ParamError),
}

impl core::fmt::Display for SimError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            SimError::Plant(e) => write!(f, "{e}"),
            SimError::Config(e) => write!(f, "{e}"),
            SimError::Geometry(e) => write!(f, "the robot file's thrusters do not work: {e}"),
            SimError::Control(e) => write!(f, "the flight model cannot be built: {e}"),
            SimError::Init(e) => write!(f, "the flight software cannot start: {e}"),
            SimError::Param(id, e) => write!(
                f,
                "parameter {id} from the robot file was refused: {e} (bounds {} to {} {})",
                id.spec().min,
                id.spec().max,
                id.spec().unit
            ),
        }
    }
}

impl std::error::Error for SimError {}

/// The flight software's thruster layout from the robot file.
pub fn thruster_geometry(spec: &RobotSpec) -> Result<ThrusterGeometry, SimError> {
    let jets: [Thruster; 8] = core::array::from_fn(|k| {
        let t = spec.thrusters.get(k);
        Thruster {
            position: t.map_or([0.0; 2], |t| t.position),
            direction: t.map_or([1.0, 0.0], |t| t.direction),
            thrust: t.map_or(0.0, |t| t.thrust),
        }
    });
    ThrusterGeometry::new(jets).map_err(SimError::Geometry)
}

/// Plant and flight software stepping together.
pub struct Simulation {
    /// The hardware stand-in.
    pub plant: Plant,
    /// The flight software.
    pub fsw: FlightSoftware<ArlController>,
    clock: LockstepClock,
    sensors: SensorFrame,
    frame: ActuatorFrame,
    seq: u16,
}

impl Simulation {
    /// Builds both sides from one robot file and scenario; the flight software starts in Safe.
    pub fn new(
        spec: &RobotSpec,
        scenario: &Scenario,
        plant_config: &PlantConfig,
        control: impl FnOnce(ControlConfig) -> ControlConfig,
    ) -> Result<Self, SimError> {
        let plant = Plant::new(spec, scenario, plant_config).map_err(SimError::Plant)?;
        let model = arl_params(spec).map_err(SimError::Config)?;
        let controller =
            ArlController::new(control(ControlConfig::new(model))).map_err(SimError::Control)?;
        let limits = core::array::from_fn(|j| {
            let js = spec.joint(j);
            (js.lower_limit, js.upper_limit)
        });
        let config = FswConfig {
            epoch: plant.time(),
            geometry: thruster_geometry(spec)?,
            calibration: spec.calibration(),
            fdir: FdirConfig::with_joint_limits(limits),
        };
        let mut fsw = FlightSoftware::new(config, controller).map_err(SimError::Init)?;
        // The flight software has one value of each valve timing; `RobotSpec::validate` refuses
        // a robot whose jets differ, so the first jet's are every jet's.
        if let Some(t) = spec.thrusters.first() {
            for (id, v) in [
                (ParamId::ValveOpenDelay, t.open_delay),
                (ParamId::ValveCloseDelay, t.close_delay),
                (ParamId::ValveMinOn, t.min_on_time),
            ] {
                fsw.set_param(id, v).map_err(|e| SimError::Param(id, e))?;
            }
        }
        let torque = (0..4)
            .map(|j| spec.joint(j).max_joint_torque())
            .fold(f64::INFINITY, f64::min);
        fsw.set_param(ParamId::TorqueLimit, torque)
            .map_err(|e| SimError::Param(ParamId::TorqueLimit, e))?;
        let sensors = plant.sensor_frame();
        Ok(Self {
            clock: LockstepClock::new(plant.time()),
            plant,
            fsw,
            sensors,
            frame: ActuatorFrame::SAFE,
            seq: 0,
        })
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

    /// Uplinks a command as a PUS telecommand; the flight software takes it at its next slow
    /// cycle. Returns the sequence count used (modulo 2¹⁴).
    pub fn command(&mut self, cmd: &Command) -> u16 {
        self.seq = (self.seq + 1) % SEQ_MODULO;
        let packet = encode_tc(self.seq, cmd);
        self.fsw.uplink(&packet);
        self.seq
    }

    /// One base tick: the flight software reads the latest sensor frame and writes actuators,
    /// then the plant advances by its step and samples its sensors.
    pub fn step(&mut self) {
        self.clock.set(self.plant.time());
        if let Some(frame) = self.fsw.tick(&self.clock, &self.sensors) {
            self.frame = frame;
        }
        self.sensors = self.plant.step(&self.frame);
    }

    /// As [`Simulation::step`], and returns the wall time the flight software's tick took: under
    /// the lockstep clock the scheduler's own execution times read zero, so a driver that
    /// wants the flight code's cost measures it here.
    pub fn step_timed(&mut self) -> std::time::Duration {
        self.clock.set(self.plant.time());
        let start = std::time::Instant::now();
        let frame = self.fsw.tick(&self.clock, &self.sensors);
        let took = start.elapsed();
        if let Some(frame) = frame {
            self.frame = frame;
        }
        self.sensors = self.plant.step(&self.frame);
        took
    }

    /// Steps until `t` (plant clock).
    pub fn run_until(&mut self, t: Instant) {
        while self.plant.time() < t {
            self.step();
        }
    }
}
