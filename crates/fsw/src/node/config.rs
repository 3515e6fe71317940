//! The boot configuration: everything the flight software is built from, as the config message
//! carries it, and the one way a flight computer starts from it ([`boot`]).

use core::fmt;

use super::MSG_CONFIG;
use super::message::{MessageError, begin, body, done_reading, finish};
use crate::base::hw::wire::{Reader, Writer};
use crate::base::hw::{Calibration, JOINT_COUNT, THRUSTER_COUNT};
use crate::base::time::Instant;
use crate::components::estimator::VisionGains;
use crate::components::fdir::{FdirConfig, MONITOR_COUNT};
use crate::components::thrusters::{GeometryError, Thruster, ThrusterGeometry};
use crate::dict::params::{PARAM_COUNT, ParamError, ParamId};
use crate::exec::gnc::{ArlGnc, GncConfig, GncError, KnownObject, SlewProfile, TipCircle};
use crate::exec::{FlightSoftware, FswConfig, InitError};
use crate::protocol::pus::TimeOrigin;

use dynamics::Vector2;
use dynamics::arl::{ArlParams, ArmParams, LinkParams};
use dynamics::model::Inertial;

/// Everything the flight software is built from, sent to the flight computer at start.
#[derive(Clone, Debug, PartialEq)]
pub struct FlightConfig {
    /// Instant of base tick 0 (plant clock).
    pub epoch: Instant,
    /// Where the flight clock sits on the mission's time scale: the on-board time (ns of TAI
    /// since [`crate::protocol::pus::MISSION_EPOCH`]) of flight-clock instant 0, from the
    /// scenario's epoch.
    pub origin: TimeOrigin,
    /// Time reports (PUS 9,2): one every 2ⁿ slow cycles (n at most
    /// [`crate::dict::capacity::TIME_RATE_MAX`]), or none ([`crate::exec::TIME_REPORTS_OFF`]).
    pub time_reports: u8,
    /// The thruster layout.
    pub jets: [Thruster; THRUSTER_COUNT],
    /// Counts ↔ units.
    pub calibration: Calibration,
    /// FDIR's joint limits and persistence settings.
    pub fdir: FdirConfig,
    /// Parameters set before the first tick, in this order (the robot file's valve timing and
    /// torque limit).
    pub params: heapless::Vec<(ParamId, f64), PARAM_COUNT>,
    /// The robot model and the estimation, guidance and control settings.
    pub control: GncConfig,
}

/// Why the flight software would not start from a configuration.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum BootError {
    /// The thruster layout is invalid.
    Geometry(GeometryError),
    /// The controller rejected the model.
    Control(GncError),
    /// The executive would not start.
    Init(InitError),
    /// A parameter was refused.
    Param(ParamId, ParamError),
    /// The flight computer could not read the configuration.
    Unreadable(MessageError),
    /// The flight computer is serving another run (it serves one peer at a time).
    Busy,
    /// The flight computer refused it for a reason this side cannot decode (code, detail).
    Remote(u8, u16),
}

impl fmt::Display for BootError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            BootError::Geometry(e) => write!(f, "the thrusters do not work: {e}"),
            BootError::Control(e) => write!(f, "the flight model cannot be built: {e}"),
            BootError::Init(e) => write!(f, "the flight software cannot start: {e}"),
            BootError::Param(id, e) => write!(
                f,
                "parameter {id} was refused: {e} (bounds {} to {} {})",
                id.spec().min,
                id.spec().max,
                id.spec().unit
            ),
            BootError::Unreadable(e) => write!(f, "the configuration could not be read: {e}"),
            BootError::Busy => write!(
                f,
                "the flight computer is serving another run (it serves one at a time); try \
                 again when that run has ended"
            ),
            BootError::Remote(code, detail) => {
                let why = match code {
                    1 => "the thrusters do not work",
                    2 => "the flight model cannot be built",
                    3 => "the flight software cannot start",
                    4 => "a parameter was refused",
                    5 => "it could not read the message (a build of another layout?)",
                    6 => "it is serving another run (it serves one at a time)",
                    _ => "a reason this build does not know",
                };
                write!(f, "the flight computer refused its configuration: {why}")?;
                match ParamId::from_u16(*detail) {
                    Some(id) if *code == 4 => write!(f, " ({id})"),
                    _ => Ok(()),
                }
            }
        }
    }
}

impl core::error::Error for BootError {}

impl BootError {
    /// Code and detail for the ready message.
    pub(super) fn code(&self) -> (u8, u16) {
        match *self {
            BootError::Geometry(_) => (1, 0),
            BootError::Control(_) => (2, 0),
            BootError::Init(_) => (3, 0),
            BootError::Param(id, _) => (4, id as u16),
            BootError::Unreadable(_) => (5, 0),
            BootError::Busy => (6, 0),
            BootError::Remote(c, d) => (c, d),
        }
    }
}

/// Builds the flight software from `c`, starting in Safe: the one way every flight computer
/// (in the simulator's process, in `fsw-node`, on the board) starts.
pub fn boot(c: &FlightConfig) -> Result<FlightSoftware<ArlGnc>, BootError> {
    let geometry = ThrusterGeometry::new(c.jets).map_err(BootError::Geometry)?;
    let controller = ArlGnc::new(c.control).map_err(BootError::Control)?;
    let config = FswConfig {
        epoch: c.epoch,
        origin: c.origin,
        time_reports: c.time_reports,
        geometry,
        calibration: c.calibration,
        fdir: c.fdir,
    };
    let mut fsw = FlightSoftware::new(config, controller).map_err(BootError::Init)?;
    for &(id, v) in &c.params {
        fsw.set_param(id, v).map_err(|e| BootError::Param(id, e))?;
    }
    Ok(fsw)
}

fn put_inertial(w: &mut Writer<'_>, i: &Inertial) {
    w.f64(i.mass);
    w.f64(i.com.x);
    w.f64(i.com.y);
    w.f64(i.inertia);
}

fn get_inertial(r: &mut Reader<'_>) -> Inertial {
    Inertial {
        mass: r.f64(),
        com: Vector2::new(r.f64(), r.f64()),
        inertia: r.f64(),
    }
}

fn get_vec(r: &mut Reader<'_>) -> Vector2<f64> {
    Vector2::new(r.f64(), r.f64())
}

impl FlightConfig {
    /// The config message.
    pub fn encode(&self, buf: &mut [u8]) -> Result<usize, MessageError> {
        let mut w = begin(buf, MSG_CONFIG);
        w.u64(self.epoch.as_nanos());
        w.u64(self.origin.0);
        w.u8(self.time_reports);
        for j in &self.jets {
            for v in [
                j.position[0],
                j.position[1],
                j.direction[0],
                j.direction[1],
                j.thrust,
            ] {
                w.f64(v);
            }
        }
        let c = &self.calibration;
        w.f64(c.angle_rad_per_count);
        w.f64(c.rate_rad_s_per_count);
        for m in c.motor_nm_per_count {
            w.f64(m);
        }
        w.f64(c.pressure_pa_per_count);
        w.f64(c.battery_v_per_count);
        for (lo, hi) in self.fdir.joint_limits {
            w.f64(lo);
            w.f64(hi);
        }
        for (p, clear) in self.fdir.persistence {
            w.u16(p);
            w.u16(clear);
        }
        let m = &self.control.model;
        put_inertial(&mut w, &m.base);
        for a in &m.arms {
            w.f64(a.mount.x);
            w.f64(a.mount.y);
            w.f64(a.mount_angle);
            for l in &a.links {
                w.f64(l.length);
                w.f64(l.mass);
                w.f64(l.com);
                w.f64(l.inertia);
            }
        }
        for t in &m.thruster_mounts {
            w.f64(t.x);
            w.f64(t.y);
        }
        let k = &self.control;
        for v in [
            k.circle.radius,
            k.circle.period,
            k.circle.ramp,
            k.slew.duration,
            k.vision.position,
            k.vision.velocity,
            k.vision.heading,
            k.vision.rate,
        ] {
            w.f64(v);
        }
        match &k.object {
            None => {
                w.u8(0);
                for _ in 0..8 {
                    w.f64(0.0);
                }
            }
            Some(o) => {
                w.u8(o.cups.min(u8::MAX as usize) as u8);
                put_inertial(&mut w, &o.params.inertial);
                for c in &o.params.cups {
                    w.f64(c.x);
                    w.f64(c.y);
                }
            }
        }
        w.u8(self.params.len() as u8);
        for &(id, v) in &self.params {
            w.u16(id as u16);
            w.f64(v);
        }
        finish(w)
    }

    /// Reads a config message.
    pub fn decode(b: &[u8]) -> Result<FlightConfig, MessageError> {
        let mut r = body(b, MSG_CONFIG)?;
        let epoch = Instant::from_nanos(r.u64());
        let origin = TimeOrigin(r.u64());
        let time_reports = r.u8();
        let jets = core::array::from_fn(|_| Thruster {
            position: [r.f64(), r.f64()],
            direction: [r.f64(), r.f64()],
            thrust: r.f64(),
        });
        let calibration = Calibration {
            angle_rad_per_count: r.f64(),
            rate_rad_s_per_count: r.f64(),
            motor_nm_per_count: core::array::from_fn(|_| r.f64()),
            pressure_pa_per_count: r.f64(),
            battery_v_per_count: r.f64(),
        };
        let joint_limits: [(f64, f64); JOINT_COUNT] = core::array::from_fn(|_| (r.f64(), r.f64()));
        let persistence: [(u16, u16); MONITOR_COUNT] = core::array::from_fn(|_| (r.u16(), r.u16()));
        let base = get_inertial(&mut r);
        let arms = core::array::from_fn(|_| ArmParams {
            mount: get_vec(&mut r),
            mount_angle: r.f64(),
            links: core::array::from_fn(|_| LinkParams {
                length: r.f64(),
                mass: r.f64(),
                com: r.f64(),
                inertia: r.f64(),
            }),
        });
        let thruster_mounts = core::array::from_fn(|_| get_vec(&mut r));
        let circle = TipCircle {
            radius: r.f64(),
            period: r.f64(),
            ramp: r.f64(),
        };
        let slew = SlewProfile { duration: r.f64() };
        let vision = VisionGains {
            position: r.f64(),
            velocity: r.f64(),
            heading: r.f64(),
            rate: r.f64(),
        };
        let cups = usize::from(r.u8());
        let inertial = get_inertial(&mut r);
        let cup_at: [Vector2<f64>; 2] = core::array::from_fn(|_| get_vec(&mut r));
        let object = (cups > 0).then_some(KnownObject {
            params: dynamics::ObjectParams {
                inertial,
                cups: cup_at,
            },
            cups,
        });
        let n = usize::from(r.u8());
        let mut params = heapless::Vec::new();
        for _ in 0..n {
            let id = ParamId::from_u16(r.u16()).ok_or(MessageError::Body)?;
            params.push((id, r.f64())).map_err(|_| MessageError::Body)?;
        }
        done_reading(&r, b.len())?;
        Ok(FlightConfig {
            epoch,
            origin,
            time_reports,
            jets,
            calibration,
            fdir: FdirConfig {
                joint_limits,
                persistence,
            },
            params,
            control: GncConfig {
                model: ArlParams {
                    base,
                    arms,
                    thruster_mounts,
                },
                circle,
                slew,
                vision,
                object,
            },
        })
    }
}
