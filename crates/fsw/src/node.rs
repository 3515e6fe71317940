//! The flight computer's end of the link: the messages it exchanges with the plant's side, its
//! configuration, and the loop a flight computer runs ([`serve`]) — the same code in the
//! `fsw-node` process and in the Cortex-M7 firmware. Nothing here allocates.
//!
//! # Messages
//!
//! Every message is `[kind u8][version u8][length u16][body][session u64][counter u32][tag]`,
//! little-endian; the length counts the whole message and the tag, a MAC keyed with the run's
//! key, covers everything before it ([`auth`]). On a datagram socket one message is one
//! datagram; on a byte stream the header's length frames it. A message that fails any check
//! (length, version, tag, session, counter, kind, layout) is dropped and counted: it never ends
//! a run, never moves the clock or a sequence.
//!
//! | kind | from | body |
//! |---|---|---|
//! | `C` config | plant side | [`FlightConfig`]: the flight clock's origin on the mission's time scale and the time reports' rate, robot model, thrusters, calibration, joint limits, parameters, control settings, the known object |
//! | `R` ready | flight side | 0 when the flight software started, else a [`BootError`] code and a parameter id; the run's session |
//! | `T` tick | plant side | flags (bit 0: a sensor frame follows), telecommand count, downlink grant (the telemetry packets the radio takes in this tick), the plant time of this base tick (ns), the sensor frame (wire form), the telecommands as received (each a u16 length, then its bytes) |
//! | `Y` reply | flight side | flags (bit 0: an actuator frame follows), telemetry packet count, the actuator frame (wire form), the [`TickReport`] (the tick and the groups due in it), the telemetry packets the downlink gave, at most the grant (each a u16 length, then its bytes) |
//! | `Q` stop | plant side | — |
//! | `D` done | flight side | ticks run, the flight side's own digest of the frames, sensor frames refused and lost, the [`Meter`]'s figures, messages dropped |
//!
//! The plant side owns time: the flight clock is set to each tick message's stamp. A tick
//! without a sensor frame (the plant's frame was lost on the way) still advances the clock, so
//! the flight software sees its sensor frame grow stale, as it would on its own oscillator.
//! A stamp is taken only if it follows the last one by at most [`MAX_STAMP_STEP`] per message
//! counted since, and a sensor frame's number only if it follows the last one by at most the
//! ticks since: never a jump.

pub mod auth;
#[cfg(test)]
mod hostile;
pub mod spacelink;

use core::fmt;

pub use auth::{KEY_LEN, KeyError, LinkKey, TRAILER_LEN, Trailer};

use crate::base::hw::wire::{Reader, Writer};
use crate::base::hw::{
    ACTUATOR_WIRE_LEN, Calibration, FrameDigest, JOINT_COUNT, SENSOR_WIRE_LEN, SensorFrame,
    SequenceCheck, THRUSTER_COUNT, WireError,
};
use crate::base::time::{Clock, Instant, LockstepClock};
use crate::components::estimator::VisionGains;
use crate::components::fdir::{FdirConfig, MONITOR_COUNT};
use crate::components::sched::DueSet;
use crate::components::thrusters::{GeometryError, Thruster, ThrusterGeometry};
use crate::dict::params::{PARAM_COUNT, ParamError, ParamId};
use crate::exec::gnc::{ArlGnc, GncConfig, GncError, KnownObject, SlewProfile, TipCircle};
use crate::exec::{FlightSoftware, FswConfig, InitError};
use crate::protocol::frames::{tc::FRAME_MAX as TC_FRAME_MAX, tm::TM_FRAME_LEN};
use crate::protocol::pus::{TM_MAX_LEN, TimeOrigin, UPLINK_MAX_LEN};

use dynamics::Vector2;
use dynamics::arl::{ArlParams, ArmParams, LinkParams};
use dynamics::model::Inertial;

/// Version of the message layouts.
pub const LINK_VERSION: u8 = 6;
/// Kind byte of a config message.
pub const MSG_CONFIG: u8 = b'C';
/// Kind byte of a ready message.
pub const MSG_READY: u8 = b'R';
/// Kind byte of a tick message.
pub const MSG_TICK: u8 = b'T';
/// Kind byte of a reply message.
pub const MSG_REPLY: u8 = b'Y';
/// Kind byte of a stop message.
pub const MSG_STOP: u8 = b'Q';
/// Kind byte of a done message.
pub const MSG_DONE: u8 = b'D';
/// Header bytes before a message's body.
pub const HEADER_LEN: usize = 4;
/// The longest message (bytes): a tick with every telecommand, a reply with every granted
/// telemetry packet.
pub const MAX_MESSAGE: usize = 2048;
/// The most plant time one tick message may move the flight clock past the last one, per
/// message counted since (ns): a stamp further ahead is a jump, and refused.
pub const MAX_STAMP_STEP: u64 = 1_000_000_000;
/// Telecommands one tick message may carry.
pub const MAX_UPLINK: usize = crate::exec::UPLINK_QUEUE;
/// Telemetry packets one reply may carry: the most a tick's grant may ask for.
pub const MAX_DOWNLINK: usize = 4;
/// Length of a [`TickReport`] on the wire (bytes).
pub const REPORT_LEN: usize = 12;

const _: () = assert!(
    HEADER_LEN + 4 + ACTUATOR_WIRE_LEN + REPORT_LEN + MAX_DOWNLINK * (2 + TM_MAX_LEN) + TRAILER_LEN
        <= MAX_MESSAGE
);
const _: () = assert!(
    HEADER_LEN + 12 + SENSOR_WIRE_LEN + MAX_UPLINK * (2 + TC_FRAME_MAX) + TRAILER_LEN
        <= MAX_MESSAGE
);
const _: () = assert!(TC_FRAME_MAX >= UPLINK_MAX_LEN && TM_FRAME_LEN >= TM_MAX_LEN);
const _: () = assert!(
    HEADER_LEN
        + 4
        + ACTUATOR_WIRE_LEN
        + REPORT_LEN
        + MAX_DOWNLINK * (2 + TM_FRAME_LEN)
        + TRAILER_LEN
        <= MAX_MESSAGE
);
/// Tick flag: a sensor frame follows.
const TICK_SENSORS: u8 = 1;
/// Tick and reply flag: the uplink holds TC transfer frames and the downlink TM transfer
/// frames ([`spacelink`]), not bare packets.
pub const FLAG_FRAMES: u8 = 2;

/// Why a message was refused.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum MessageError {
    /// Shorter than its header and CRC, or not the length its header gives.
    Length {
        /// Length the header gives (0 when there was no header).
        declared: usize,
        /// Bytes received.
        got: usize,
    },
    /// The MAC does not match: another key, or an altered message.
    Auth,
    /// Not this run's session (a message from another run).
    Session(u64),
    /// Not the expected next counter, nor within the window after it (a replay or a jump).
    Counter {
        /// The last counter taken.
        last: u32,
        /// The one received.
        got: u32,
    },
    /// A stamp that does not follow the last one, or jumps past it (ns).
    Stamp {
        /// The last stamp taken.
        last: u64,
        /// The one received.
        got: u64,
    },
    /// A layout version this build does not read.
    Version(u8),
    /// A kind of message not expected here (its kind byte).
    Unexpected(u8),
    /// The body does not have the layout of its kind.
    Body,
    /// A frame inside it was refused.
    Frame(WireError),
}

impl fmt::Display for MessageError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            MessageError::Length { declared, got } => {
                write!(
                    f,
                    "a message of {got} bytes where its header says {declared}"
                )
            }
            MessageError::Auth => write!(
                f,
                "the message's MAC does not match (another key, or an altered message)"
            ),
            MessageError::Session(s) => {
                write!(
                    f,
                    "session {s:016x} is not this run's (a message from another run)"
                )
            }
            MessageError::Counter { last, got } => write!(
                f,
                "counter {got} after {last}: a replay or a jump, not the expected next one"
            ),
            MessageError::Stamp { last, got } => write!(
                f,
                "stamp {got} ns after {last} ns: a step back or a jump, not the next tick"
            ),
            MessageError::Version(v) => write!(
                f,
                "message layout version {v}, this build reads version {LINK_VERSION}"
            ),
            MessageError::Unexpected(k) => {
                write!(f, "a message of kind {:?} not expected here", char::from(k))
            }
            MessageError::Body => write!(f, "the message's body does not have its kind's layout"),
            MessageError::Frame(e) => write!(f, "a frame in the message was refused: {e}"),
        }
    }
}

impl core::error::Error for MessageError {}

/// Starts a message of `kind` in `buf`; [`finish`] writes its length and leaves its trailer for
/// [`LinkKey::seal`].
fn begin(buf: &mut [u8], kind: u8) -> Writer<'_> {
    let mut w = Writer::new(buf, 0);
    w.u8(kind);
    w.u8(LINK_VERSION);
    w.u16(0);
    w
}

/// Writes the length of the message `w` wrote and zeroes its trailer; its length, or `Body` if
/// it did not fit. The message is sent once [`LinkKey::seal`] has signed it.
fn finish(w: Writer<'_>) -> Result<usize, MessageError> {
    let (buf, at, overrun) = w.into_parts();
    let len = at + TRAILER_LEN;
    if overrun || len > buf.len() || len > usize::from(u16::MAX) {
        return Err(MessageError::Body);
    }
    // `len <= buf.len()` was checked; `get_mut` keeps the bounds panics out of the image.
    let (Some(head), true) = (buf.get_mut(2..4), len >= 4) else {
        return Err(MessageError::Body);
    };
    head.copy_from_slice(&(len as u16).to_le_bytes());
    if let Some(trailer) = buf.get_mut(at..len) {
        trailer.fill(0);
    }
    Ok(len)
}

/// The kind of a well-formed message, after its length and version are checked (its tag is
/// checked by [`LinkKey::open`]).
pub fn check_message(b: &[u8]) -> Result<u8, MessageError> {
    if b.len() < HEADER_LEN + TRAILER_LEN {
        return Err(MessageError::Length {
            declared: 0,
            got: b.len(),
        });
    }
    let declared = usize::from(u16::from_le_bytes([b[2], b[3]]));
    if declared != b.len() {
        return Err(MessageError::Length {
            declared,
            got: b.len(),
        });
    }
    if b[1] != LINK_VERSION {
        return Err(MessageError::Version(b[1]));
    }
    Ok(b[0])
}

/// The length a stream reader must read in all, from a message's first [`HEADER_LEN`] bytes.
pub fn declared_length(header: &[u8; HEADER_LEN]) -> usize {
    usize::from(u16::from_le_bytes([header[2], header[3]]))
}

/// The body of a checked message of kind `kind`.
fn body(b: &[u8], kind: u8) -> Result<Reader<'_>, MessageError> {
    let k = check_message(b)?;
    if k != kind {
        return Err(MessageError::Unexpected(k));
    }
    Ok(Reader::new(&b[..b.len() - TRAILER_LEN], HEADER_LEN))
}

/// A reader that must have read its body exactly.
fn done_reading(r: &Reader<'_>, len: usize) -> Result<(), MessageError> {
    if r.overrun() || r.position() != len - TRAILER_LEN {
        return Err(MessageError::Body);
    }
    Ok(())
}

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
    fn code(&self) -> (u8, u16) {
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

/// A ready message: `Ok` or the reason the flight software did not start, and the run's
/// session.
pub fn encode_ready(
    result: Result<(), BootError>,
    session: u64,
    buf: &mut [u8],
) -> Result<usize, MessageError> {
    let mut w = begin(buf, MSG_READY);
    let (code, detail) = match result {
        Ok(()) => (0, 0),
        Err(e) => e.code(),
    };
    w.u8(code);
    w.u8(0);
    w.u16(detail);
    w.u64(session);
    finish(w)
}

/// Reads a ready message: whether the flight software started, and the run's session.
pub fn decode_ready(b: &[u8]) -> Result<(Result<(), BootError>, u64), MessageError> {
    let mut r = body(b, MSG_READY)?;
    let code = r.u8();
    let _ = r.u8();
    let detail = r.u16();
    let session = r.u64();
    done_reading(&r, b.len())?;
    let result = match code {
        0 => Ok(()),
        6 => Err(BootError::Busy),
        _ => Err(BootError::Remote(code, detail)),
    };
    Ok((result, session))
}

/// A stop message.
pub fn encode_stop(buf: &mut [u8]) -> Result<usize, MessageError> {
    let w = begin(buf, MSG_STOP);
    finish(w)
}

/// One base tick as the plant side sends it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TickMessage<'a> {
    /// Plant time of this base tick: the flight clock is set to it.
    pub stamp: Instant,
    /// The sensor frame's wire form, unless it was lost on the way.
    pub sensors: Option<&'a [u8]>,
    /// Telecommands received since the last tick, as received (at most [`MAX_UPLINK`], each
    /// at most [`UPLINK_MAX_LEN`] bytes: a longer one is cut there, and refused on board as too
    /// short for its own header's length).
    pub uplink: &'a [&'a [u8]],
    /// Telemetry packets the radio takes in this tick (at most [`MAX_DOWNLINK`]); TM frames
    /// with `frames`.
    pub grant: u8,
    /// The uplink holds TC transfer frames (each at most [`TC_FRAME_MAX`] bytes) for the
    /// flight computer's space link end, and the reply is to carry TM frames.
    pub frames: bool,
}

impl TickMessage<'_> {
    /// The tick message.
    pub fn encode(&self, buf: &mut [u8]) -> Result<usize, MessageError> {
        if self.uplink.len() > MAX_UPLINK || usize::from(self.grant) > MAX_DOWNLINK {
            return Err(MessageError::Body);
        }
        let mut w = begin(buf, MSG_TICK);
        let max = if self.frames {
            TC_FRAME_MAX
        } else {
            UPLINK_MAX_LEN
        };
        w.u8(u8::from(self.sensors.is_some()) | (u8::from(self.frames) * FLAG_FRAMES));
        w.u8(self.uplink.len() as u8);
        w.u16(u16::from(self.grant));
        w.u64(self.stamp.as_nanos());
        if let Some(s) = self.sensors {
            w.put(s);
        }
        for p in self.uplink {
            let p = &p[..p.len().min(max)];
            w.u16(p.len() as u16);
            w.put(p);
        }
        finish(w)
    }
}

/// A tick message read on the flight side: the stamp, the sensor frame's bytes and the packets.
#[derive(Clone, Copy, Debug)]
pub struct ReceivedTick<'a> {
    /// Plant time of this base tick.
    pub stamp: Instant,
    /// The sensor frame's bytes, unless the plant side had none to send.
    pub sensors: Option<&'a [u8]>,
    /// The telecommands, each a u16 length and its bytes ([`ReceivedTick::telecommands`]).
    pub uplink: &'a [u8],
    /// Telemetry packets (TM frames with `frames`) the reply may carry.
    pub grant: u8,
    /// The uplink holds TC frames, and the reply is to carry TM frames.
    pub frames: bool,
}

/// Packets each written as a little-endian u16 length and their bytes, in order; a length
/// beyond the bytes left ends the walk (a checked message never has one).
fn length_prefixed(mut b: &[u8]) -> impl Iterator<Item = &[u8]> {
    core::iter::from_fn(move || {
        let (head, rest) = b.split_first_chunk::<2>()?;
        let n = usize::from(u16::from_le_bytes(*head));
        let (p, rest) = rest.split_at_checked(n)?;
        b = rest;
        Some(p)
    })
}

/// Reads `n` length-prefixed packets of at most `max` bytes each; their bytes together.
fn read_packets<'a>(r: &mut Reader<'a>, n: usize, max: usize) -> Result<&'a [u8], MessageError> {
    let start = r.position();
    for _ in 0..n {
        let len = usize::from(r.u16());
        if len > max {
            return Err(MessageError::Body);
        }
        let _ = r.slice(len);
    }
    if r.overrun() {
        return Err(MessageError::Body);
    }
    Ok(r.between(start))
}

impl<'a> ReceivedTick<'a> {
    /// The telecommands, in the order received.
    pub fn telecommands(&self) -> impl Iterator<Item = &'a [u8]> + 'a {
        length_prefixed(self.uplink)
    }
}

/// Reads a tick message (the sensor frame inside is checked by its own decoder).
pub fn decode_tick(b: &[u8]) -> Result<ReceivedTick<'_>, MessageError> {
    let mut r = body(b, MSG_TICK)?;
    let flags = r.u8();
    let n = usize::from(r.u8());
    let grant = r.u16();
    let stamp = Instant::from_nanos(r.u64());
    if flags & !(TICK_SENSORS | FLAG_FRAMES) != 0
        || n > MAX_UPLINK
        || usize::from(grant) > MAX_DOWNLINK
    {
        return Err(MessageError::Body);
    }
    let frames = flags & FLAG_FRAMES != 0;
    let sensors = (flags & TICK_SENSORS != 0).then(|| r.slice(SENSOR_WIRE_LEN));
    let max = if frames { TC_FRAME_MAX } else { UPLINK_MAX_LEN };
    let uplink = read_packets(&mut r, n, max)?;
    done_reading(&r, b.len())?;
    Ok(ReceivedTick {
        stamp,
        sensors,
        uplink,
        grant: grant as u8,
        frames,
    })
}

/// What the flight side reports after each base tick besides the actuator frame and the
/// downlink: which tick it was and which rate groups were due in it, all the plant side reads
/// (for its own timing of the flight computer). Everything else of the flight state goes down
/// the radio link, or, in this process, is read through the flight software itself.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct TickReport {
    /// The base tick this was.
    pub tick: u64,
    /// The groups due in it.
    pub due: DueSet,
}

impl TickReport {
    fn put(&self, w: &mut Writer<'_>) {
        w.u64(self.tick);
        w.u32(self.due.0);
    }

    fn get(r: &mut Reader<'_>) -> TickReport {
        TickReport {
            tick: r.u64(),
            due: DueSet(r.u32()),
        }
    }
}

/// The reply to one tick, as the plant side reads it.
#[derive(Clone, Copy, Debug)]
pub struct ReceivedReply<'a> {
    /// The actuator frame's wire form, when the flight software wrote one.
    pub actuators: Option<&'a [u8]>,
    /// The report.
    pub report: TickReport,
    /// The telemetry packets the downlink gave (TM frames with `frames`), each a u16 length
    /// and its bytes ([`ReceivedReply::telemetry`]).
    pub downlink: &'a [u8],
    /// The downlink holds TM transfer frames.
    pub frames: bool,
}

impl<'a> ReceivedReply<'a> {
    /// The telemetry packets, in the order the downlink gave them.
    pub fn telemetry(&self) -> impl Iterator<Item = &'a [u8]> + 'a {
        length_prefixed(self.downlink)
    }
}

/// Reads a reply message.
pub fn decode_reply(b: &[u8]) -> Result<ReceivedReply<'_>, MessageError> {
    let mut r = body(b, MSG_REPLY)?;
    let flags = r.u8();
    let n = usize::from(r.u8());
    let _ = r.u16();
    if flags & !(1 | FLAG_FRAMES) != 0 || n > MAX_DOWNLINK {
        return Err(MessageError::Body);
    }
    let frames = flags & FLAG_FRAMES != 0;
    let actuators = (flags & 1 != 0).then(|| r.slice(ACTUATOR_WIRE_LEN));
    let report = TickReport::get(&mut r);
    let max = if frames { TM_FRAME_LEN } else { TM_MAX_LEN };
    let downlink = read_packets(&mut r, n, max)?;
    done_reading(&r, b.len())?;
    Ok(ReceivedReply {
        actuators,
        report,
        downlink,
        frames,
    })
}

/// What the flight side reports when a run stops.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct RunSummary {
    /// Tick messages served.
    pub ticks: u64,
    /// The flight side's digest of the sensor frames it accepted and the actuator frames it
    /// sent, in order.
    pub digest: u64,
    /// Sensor frames refused (CRC, length, sequence).
    pub refused: u64,
    /// Sensor frames the sequence numbers say were lost on the way.
    pub lost: u64,
    /// The [`Meter`]'s figures.
    pub meter: MeterFigures,
    /// Messages dropped: failing a check (length, version, MAC, session, counter, stamp, kind,
    /// layout), from a run's start to its stop.
    pub dropped: u64,
}

/// Cost figures a [`Meter`] keeps: total and largest over the ticks it measured.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct MeterFigures {
    /// Ticks measured (those with the fast group due).
    pub ticks: u64,
    /// Sum over them (the meter's unit: instructions on the emulated board).
    pub total: u64,
    /// Largest.
    pub max: u64,
}

impl RunSummary {
    /// The done message.
    pub fn encode(&self, buf: &mut [u8]) -> Result<usize, MessageError> {
        let mut w = begin(buf, MSG_DONE);
        for v in [
            self.ticks,
            self.digest,
            self.refused,
            self.lost,
            self.meter.ticks,
            self.meter.total,
            self.meter.max,
            self.dropped,
        ] {
            w.u64(v);
        }
        finish(w)
    }

    /// Reads a done message.
    pub fn decode(b: &[u8]) -> Result<RunSummary, MessageError> {
        let mut r = body(b, MSG_DONE)?;
        let s = RunSummary {
            ticks: r.u64(),
            digest: r.u64(),
            refused: r.u64(),
            lost: r.u64(),
            meter: MeterFigures {
                ticks: r.u64(),
                total: r.u64(),
                max: r.u64(),
            },
            dropped: r.u64(),
        };
        done_reading(&r, b.len())?;
        Ok(s)
    }
}

/// One message at a time each way: a datagram socket, a pair of FIFOs, a serial line.
pub trait Transport {
    /// The transport's own failure.
    type Error: fmt::Debug;
    /// Receives one whole message into `buf`; returns its length.
    fn recv(&mut self, buf: &mut [u8]) -> Result<usize, Self::Error>;
    /// Sends one whole message.
    fn send(&mut self, msg: &[u8]) -> Result<(), Self::Error>;
}

/// Measures the flight software's cost per base tick (a cycle counter on a board); the
/// figures come back in the done message.
pub trait Meter {
    /// Called just before the tick.
    fn start(&mut self);
    /// Called just after it, with the groups that were due.
    fn stop(&mut self, due: DueSet);
    /// Figures so far.
    fn figures(&self) -> MeterFigures;
}

/// A meter that measures nothing.
#[derive(Clone, Copy, Debug, Default)]
pub struct NoMeter;

impl Meter for NoMeter {
    fn start(&mut self) {}
    fn stop(&mut self, _: DueSet) {}
    fn figures(&self) -> MeterFigures {
        MeterFigures::default()
    }
}

/// Why [`serve`] ended a run early.
#[derive(Debug)]
pub enum NodeError<E> {
    /// The transport failed.
    Transport(E),
    /// A message could not be read or was not expected.
    Message(MessageError),
    /// The configuration was refused (the ready message said so).
    Boot(BootError),
}

impl<E: fmt::Debug> fmt::Display for NodeError<E> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            NodeError::Transport(e) => write!(f, "the link failed: {e:?}"),
            NodeError::Message(e) => write!(f, "{e}"),
            NodeError::Boot(e) => write!(f, "{e}"),
        }
    }
}

/// What [`Node::step`] did with a message; each length is that of the answer in the
/// [outbox](Node::outbox), to be sent back.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Step {
    /// Dropped unanswered, and counted ([`Node::dropped`]): a message failing a check, or
    /// anything but a config message outside a run. Nothing of the run moved.
    Dropped(MessageError),
    /// A config message, answered with a ready message: whether the flight software started.
    Ready(usize, Result<(), BootError>),
    /// A tick message, answered with a reply.
    Reply(usize),
    /// A stop message, answered with a done message: the run's summary. The run is over.
    Done(usize, RunSummary),
}

/// The buffers and state of one flight computer: its flight software once configured, the
/// last sensor frame accepted, the message buffers. A board keeps it in a static.
pub struct Node {
    fsw: Option<FlightSoftware<ArlGnc>>,
    clock: LockstepClock,
    sensors: SensorFrame,
    sequence: SequenceCheck,
    digest: FrameDigest,
    ticks: u64,
    refused: u64,
    key: Option<LinkKey>,
    nonce: u64,
    /// The run's session, and the last counter and stamp taken in it.
    session: u64,
    counter: u32,
    stamp: Option<Instant>,
    /// The counter of the tick whose sensor frame was last accepted.
    frame_counter: Option<u32>,
    dropped: u64,
    busy: u64,
    /// The space link's end, once keyed ([`Node::set_space_link`]).
    space: Option<spacelink::SpaceLinkEnd>,
    rx: [u8; MAX_MESSAGE],
    tx: [u8; MAX_MESSAGE],
}

impl Default for Node {
    fn default() -> Self {
        Self::new()
    }
}

impl Node {
    /// A flight computer waiting for its key ([`Node::set_key`]) and its configuration.
    pub const fn new() -> Self {
        Self {
            fsw: None,
            clock: LockstepClock::new(Instant::EPOCH),
            sensors: SensorFrame {
                seq: 0,
                stamp: Instant::EPOCH,
                joint_angle_adc: [0; JOINT_COUNT],
                joint_rate_adc: [0; JOINT_COUNT],
                grippers: [crate::base::hw::GripperSwitches {
                    retracted: false,
                    extended: false,
                    engaged: false,
                }; crate::base::hw::GRIPPER_COUNT],
                tank_pressure_adc: 0,
                battery_voltage_adc: 0,
                vision: crate::base::hw::VisionPacket {
                    seq: 0,
                    stamp: Instant::EPOCH,
                    base: None,
                    objects: [None; crate::base::hw::MAX_VISION_OBJECTS],
                },
            },
            sequence: SequenceCheck::new(),
            digest: FrameDigest::new(),
            ticks: 0,
            refused: 0,
            key: None,
            nonce: 0,
            session: 0,
            counter: 0,
            stamp: None,
            frame_counter: None,
            dropped: 0,
            busy: 0,
            space: None,
            rx: [0; MAX_MESSAGE],
            tx: [0; MAX_MESSAGE],
        }
    }

    /// The run's key, and this flight computer's nonce for the next run's session: a new one
    /// per run where the key serves several (a random number), any where the key is the run's
    /// alone. Without a key every message is dropped.
    pub fn set_key(&mut self, key: LinkKey, nonce: u64) {
        self.key = Some(key);
        self.nonce = nonce;
    }

    /// The space link's key, and the first anti-replay sequence number of its TM frames:
    /// from now on a tick that carries frames goes through the space link's end
    /// ([`spacelink`]). Without it (or in a build without the `space-link` feature) such a
    /// tick is dropped. Whether the end was keyed.
    pub fn set_space_link(&mut self, key: &[u8; spacelink::KEY_LEN], first_arsn: u64) -> bool {
        self.space = spacelink::SpaceLinkEnd::keyed(key, first_arsn);
        self.space.is_some()
    }

    /// What the space link's end did in this run, once keyed.
    pub fn space_link(&self) -> Option<crate::protocol::frames::onboard::OnboardStats> {
        self.space.as_ref().map(spacelink::SpaceLinkEnd::stats)
    }

    /// The nonce for the next run's session (see [`Node::set_key`]).
    pub fn set_nonce(&mut self, nonce: u64) {
        self.nonce = nonce;
    }

    /// The flight software, once configured.
    pub fn flight_software(&self) -> Option<&FlightSoftware<ArlGnc>> {
        self.fsw.as_ref()
    }

    /// Messages dropped since the run started (before one, since the last run started).
    pub fn dropped(&self) -> u64 {
        self.dropped
    }

    /// Configurations from a second peer refused while serving a run ([`Node::refuse`]).
    pub fn busy(&self) -> u64 {
        self.busy
    }

    /// Whether a run is being served.
    pub fn in_run(&self) -> bool {
        self.fsw.is_some()
    }

    /// Gives up the run being served (its peer went silent): the next run starts afresh.
    pub fn abandon(&mut self) {
        self.fsw = None;
        self.session = 0;
    }

    /// The buffer the plant side's next message is received into, for [`Node::step`].
    pub fn inbox(&mut self) -> &mut [u8; MAX_MESSAGE] {
        &mut self.rx
    }

    /// The answer the last [`Node::step`] wrote, `len` bytes (empty for a length past the
    /// buffer, which no step gives).
    pub fn outbox(&self, len: usize) -> &[u8] {
        self.tx.get(..len).unwrap_or(&[])
    }

    /// The length, version and tag of the message in the first `n` bytes of the inbox: its
    /// kind and trailer.
    fn open(&self, n: usize) -> Result<(u8, Trailer), MessageError> {
        let msg = self.rx.get(..n).unwrap_or(&self.rx);
        let kind = check_message(msg)?;
        let key = self.key.as_ref().ok_or(MessageError::Auth)?;
        Ok((kind, key.open(msg)?))
    }

    fn seal(&mut self, len: usize, trailer: Trailer) {
        if let (Some(key), Some(msg)) = (self.key.as_ref(), self.tx.get_mut(..len)) {
            key.seal(msg, trailer);
        }
    }

    /// A message in the first `n` bytes of the inbox from someone other than the run's peer,
    /// while a run is served: a configuration that carries this key's tag is answered with a
    /// ready message saying the flight computer is busy (its length in the outbox); anything
    /// else is dropped and counted. The run is untouched.
    pub fn refuse(&mut self, n: usize) -> Option<usize> {
        match self.open(n) {
            Ok((MSG_CONFIG, t)) if self.in_run() => {
                let len = encode_ready(Err(BootError::Busy), 0, &mut self.tx).ok()?;
                self.seal(
                    len,
                    Trailer {
                        session: t.session,
                        counter: 0,
                    },
                );
                self.busy += 1;
                Some(len)
            }
            _ => {
                self.dropped += 1;
                None
            }
        }
    }

    /// Takes the plant side's message in the first `n` bytes of the [inbox](Node::inbox) and
    /// writes the answer, if it has one, to the [outbox](Node::outbox): one step of the loop
    /// every flight computer runs, whatever carries its messages. Before a run (and after its
    /// stop), anything but a config message is dropped; in a run, a tick message is answered
    /// with a reply and a stop message with a done message, each only if it carries this run's
    /// tag, session and the next counter. Allocates nothing; `Err` only if an answer could not
    /// be written.
    pub fn step(&mut self, n: usize, meter: &mut impl Meter) -> Result<Step, MessageError> {
        let n = n.min(MAX_MESSAGE);
        match self.take(n, meter) {
            Ok(Ok(step)) => Ok(step),
            Ok(Err(dropped)) => {
                self.dropped += 1;
                Ok(Step::Dropped(dropped))
            }
            Err(e) => Err(e),
        }
    }

    /// [`Node::step`]: the inner `Err` is a message dropped, the outer an answer not written.
    fn take(
        &mut self,
        n: usize,
        meter: &mut impl Meter,
    ) -> Result<Result<Step, MessageError>, MessageError> {
        let (kind, t) = match self.open(n) {
            Ok(k) => k,
            Err(e) => return Ok(Err(e)),
        };
        if self.fsw.is_none() {
            if kind != MSG_CONFIG {
                return Ok(Err(MessageError::Unexpected(kind)));
            }
            let msg = self.rx.get(..n).unwrap_or(&self.rx);
            let config = match FlightConfig::decode(msg) {
                Ok(c) => c,
                Err(e) => return Ok(Err(e)),
            };
            self.clock = LockstepClock::new(config.epoch);
            let started = boot(&config);
            let result = started.as_ref().map(|_| ()).map_err(|e| *e);
            let session = t.session ^ self.nonce;
            let len = encode_ready(result, session, &mut self.tx)?;
            self.seal(len, t);
            if let Ok(fsw) = started {
                self.fsw = Some(fsw);
                self.sequence = SequenceCheck::new();
                self.digest = FrameDigest::new();
                self.ticks = 0;
                self.refused = 0;
                self.dropped = 0;
                self.session = session;
                self.counter = 0;
                self.stamp = None;
                self.frame_counter = None;
                if let Some(s) = &mut self.space {
                    s.restart();
                }
            }
            return Ok(Ok(Step::Ready(len, result)));
        }
        if t.session != self.session {
            return Ok(Err(MessageError::Session(t.session)));
        }
        if !auth::next_in_window(self.counter, t.counter) {
            return Ok(Err(MessageError::Counter {
                last: self.counter,
                got: t.counter,
            }));
        }
        match kind {
            MSG_TICK => match self.tick(n, t.counter, meter) {
                Ok(len) => {
                    self.counter = t.counter;
                    self.seal(len, t);
                    Ok(Ok(Step::Reply(len)))
                }
                Err(e) => Ok(Err(e)),
            },
            MSG_STOP => {
                let summary = RunSummary {
                    ticks: self.ticks,
                    digest: self.digest.value(),
                    refused: self.refused,
                    lost: self.sequence.lost(),
                    meter: meter.figures(),
                    dropped: self.dropped,
                };
                let len = summary.encode(&mut self.tx)?;
                self.seal(len, t);
                self.fsw = None;
                self.session = 0;
                Ok(Ok(Step::Done(len, summary)))
            }
            k => Ok(Err(MessageError::Unexpected(k))),
        }
    }

    /// Serves one run on `link`: waits for a config message (anything else is dropped and
    /// waited past), starts the flight software from it, answers every tick message with a
    /// reply, and returns its summary after the stop message, which it answers with a done
    /// message: [`Node::step`] for each message received. A message that fails a check is
    /// dropped and counted, never the end of the run. Allocates nothing.
    pub fn serve<T: Transport>(
        &mut self,
        link: &mut T,
        meter: &mut impl Meter,
    ) -> Result<RunSummary, NodeError<T::Error>> {
        self.fsw = None;
        loop {
            let n = link.recv(&mut self.rx).map_err(NodeError::Transport)?;
            let (len, end) = match self.step(n, meter).map_err(NodeError::Message)? {
                Step::Dropped(_) => continue,
                Step::Ready(len, Ok(())) | Step::Reply(len) => (len, None),
                Step::Ready(len, Err(e)) => (len, Some(Err(NodeError::Boot(e)))),
                Step::Done(len, summary) => (len, Some(Ok(summary))),
            };
            link.send(encoded(&self.tx, len)?)
                .map_err(NodeError::Transport)?;
            if let Some(end) = end {
                return end;
            }
        }
    }

    /// Runs the tick message in `rx[..n]`, numbered `counter`; the reply's length in `tx`
    /// (its trailer left to seal). Refused before anything of the run moves: a layout that is
    /// not a tick's, a stamp that is not the next one's.
    fn tick(
        &mut self,
        n: usize,
        counter: u32,
        meter: &mut impl Meter,
    ) -> Result<usize, MessageError> {
        let Some(fsw) = self.fsw.as_mut() else {
            return Err(MessageError::Unexpected(MSG_TICK));
        };
        let t = decode_tick(&self.rx[..n])?;
        if t.frames && self.space.is_none() {
            // Frames without the space link's key: nothing on board can read them.
            return Err(MessageError::Body);
        }
        // Counted messages since the last tick: each may move the clock by a bounded step.
        let steps = u64::from(counter.saturating_sub(self.counter));
        let (last, fresh) = match self.stamp {
            None => (self.clock.now(), t.stamp >= self.clock.now()),
            Some(last) => (last, t.stamp > last),
        };
        let step = t.stamp.as_nanos().saturating_sub(last.as_nanos());
        if !fresh || step > steps.saturating_mul(MAX_STAMP_STEP) {
            return Err(MessageError::Stamp {
                last: last.as_nanos(),
                got: t.stamp.as_nanos(),
            });
        }
        self.stamp = Some(t.stamp);
        match (&mut self.space, t.frames) {
            (Some(space), true) => space.receive(t.telecommands(), fsw),
            _ => {
                for p in t.telecommands() {
                    fsw.uplink(p);
                }
            }
        }
        if let Some(bytes) = t.sensors {
            // A frame's number may move on by one per tick message counted since the last
            // frame taken, no more. A refused frame is as good as lost: the flight software
            // keeps the last one and sees it age.
            let within = self
                .frame_counter
                .map_or(u32::MAX, |c| counter.saturating_sub(c));
            match SensorFrame::from_wire(bytes)
                .and_then(|f| self.sequence.accept_within(f.seq, within).map(|_| f))
            {
                Ok(f) => {
                    self.sensors = f;
                    self.digest.add(bytes);
                    self.frame_counter = Some(counter);
                }
                Err(_) => self.refused += 1,
            }
        }
        self.clock.set(t.stamp);
        let k = fsw.scheduler().next_tick();
        let due = fsw.scheduler().due_at(k);
        meter.start();
        let frame = fsw.tick(&self.clock, &self.sensors);
        meter.stop(due);
        self.ticks += 1;
        let report = TickReport { tick: k, due };
        let mut w = begin(&mut self.tx, MSG_REPLY);
        w.u8(u8::from(frame.is_some()) | (u8::from(t.frames) * FLAG_FRAMES));
        let count_at = w.position();
        w.u8(0);
        w.u16(0);
        if let Some(f) = frame {
            let bytes = f.to_wire(t.stamp);
            self.digest.add(&bytes);
            w.put(&bytes);
        }
        report.put(&mut w);
        let mut sent = 0u8;
        let mut packet = [0u8; TM_MAX_LEN];
        match (&mut self.space, t.frames) {
            (Some(space), true) => sent = space.send(fsw, t.stamp.as_nanos(), t.grant, &mut w),
            _ => {
                while sent < t.grant {
                    let Some(p) = fsw.downlink(&mut packet).and_then(|n| packet.get(..n)) else {
                        break;
                    };
                    w.u16(p.len() as u16);
                    w.put(p);
                    sent += 1;
                }
            }
        }
        let len = finish(w)?;
        // `finish` checked `len` against the buffer; `get_mut` keeps the panics out.
        let Some(count) = self.tx.get_mut(count_at) else {
            return Err(MessageError::Body);
        };
        *count = sent;
        Ok(len)
    }
}

/// The first `len` bytes of `tx`, an encoder's output; an encoder never reports more than it
/// had room for, and a length past the buffer is refused rather than sliced.
fn encoded<E>(tx: &[u8], len: usize) -> Result<&[u8], NodeError<E>> {
    tx.get(..len)
        .ok_or(NodeError::Message(MessageError::Length {
            declared: len,
            got: tx.len(),
        }))
}

#[cfg(test)]
mod tests;
