//! The messages' codec: every kind's layout on the wire, its encoder and its decoder, and the
//! checks each message passes (length, version, layout) before its tag is opened.

use core::fmt;

use super::auth::TRAILER_LEN;
use super::config::BootError;
use super::{
    FLAG_FRAMES, HEADER_LEN, LINK_VERSION, MAX_DOWNLINK, MAX_UPLINK, MSG_DONE, MSG_READY,
    MSG_REPLY, MSG_STOP, MSG_TICK, TICK_SENSORS,
};
use crate::base::hw::wire::{Reader, Writer};
use crate::base::hw::{ACTUATOR_WIRE_LEN, SENSOR_WIRE_LEN, WireError};
use crate::base::time::Instant;
use crate::components::sched::DueSet;
use crate::protocol::frames::{tc::FRAME_MAX as TC_FRAME_MAX, tm::TM_FRAME_LEN};
use crate::protocol::pus::{TM_MAX_LEN, UPLINK_MAX_LEN};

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
/// [`LinkKey::seal`](super::LinkKey::seal).
pub(super) fn begin(buf: &mut [u8], kind: u8) -> Writer<'_> {
    let mut w = Writer::new(buf, 0);
    w.u8(kind);
    w.u8(LINK_VERSION);
    w.u16(0);
    w
}

/// Writes the length of the message `w` wrote and zeroes its trailer; its length, or `Body` if
/// it did not fit. The message is sent once [`LinkKey::seal`](super::LinkKey::seal) has signed it.
pub(super) fn finish(w: Writer<'_>) -> Result<usize, MessageError> {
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
/// checked by [`LinkKey::open`](super::LinkKey::open)).
pub fn check_message(b: &[u8]) -> Result<u8, MessageError> {
    let (&[kind, version, l0, l1, ..], true) = (b, b.len() >= HEADER_LEN + TRAILER_LEN) else {
        return Err(MessageError::Length {
            declared: 0,
            got: b.len(),
        });
    };
    let declared = usize::from(u16::from_le_bytes([l0, l1]));
    if declared != b.len() {
        return Err(MessageError::Length {
            declared,
            got: b.len(),
        });
    }
    if version != LINK_VERSION {
        return Err(MessageError::Version(version));
    }
    Ok(kind)
}

/// The length a stream reader must read in all, from a message's first [`HEADER_LEN`] bytes.
pub fn declared_length(header: &[u8; HEADER_LEN]) -> usize {
    usize::from(u16::from_le_bytes([header[2], header[3]]))
}

/// The body of a checked message of kind `kind`.
pub(super) fn body(b: &[u8], kind: u8) -> Result<Reader<'_>, MessageError> {
    let k = check_message(b)?;
    if k != kind {
        return Err(MessageError::Unexpected(k));
    }
    // `check_message` checked the length covers the header and the trailer.
    let covered = b.get(..b.len() - TRAILER_LEN).ok_or(MessageError::Body)?;
    Ok(Reader::new(covered, HEADER_LEN))
}

/// A reader that must have read its body exactly.
pub(super) fn done_reading(r: &Reader<'_>, len: usize) -> Result<(), MessageError> {
    if r.overrun() || r.position() != len - TRAILER_LEN {
        return Err(MessageError::Body);
    }
    Ok(())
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
            let p = p.get(..max).unwrap_or(p);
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
    pub(super) fn put(&self, w: &mut Writer<'_>) {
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
    /// The [`Meter`](super::Meter)'s figures.
    pub meter: MeterFigures,
    /// Messages dropped: failing a check (length, version, MAC, session, counter, stamp, kind,
    /// layout), from a run's start to its stop.
    pub dropped: u64,
}

/// Cost figures a [`Meter`](super::Meter) keeps: total and largest over the ticks it measured.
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
