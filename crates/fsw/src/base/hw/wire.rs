//! The hardware frames on a wire: fixed-size little-endian encodings of [`SensorFrame`] and
//! [`ActuatorFrame`], each with the plant's time stamp, a sequence number and a CRC-32, so that
//! the flight computer can stand in another process or on another board.
//!
//! # Sensor frame ([`SENSOR_WIRE_LEN`] = 132 bytes)
//!
//! | bytes | field |
//! |---|---|
//! | 0 | kind, [`SENSOR_KIND`] (`S`) |
//! | 1 | layout version, [`WIRE_VERSION`] |
//! | 2..4 | reserved, 0 |
//! | 4..8 | sequence number u32 |
//! | 8..16 | time of sampling (plant clock, ns) u64 |
//! | 16..24 | joint angles, 4 × i16 counts |
//! | 24..32 | joint rates, 4 × i16 counts |
//! | 32 | gripper switches: bit 3g retracted, 3g+1 extended, 3g+2 engaged |
//! | 33 | vision presence: bit 0 base, bit 1 + k object slot k |
//! | 34..36 | tank pressure u16 counts |
//! | 36..38 | battery voltage u16 counts |
//! | 38, 39 | object ids of slots 0 and 1 |
//! | 40..44 | vision packet counter u32 |
//! | 44..48 | reserved, 0 |
//! | 48..56 | vision image time (plant clock, ns) u64 |
//! | 56..80 | base pose x, y (m), θ (rad), 3 × f64 |
//! | 80..104, 104..128 | object slot 0 and 1 poses, 3 × f64 each |
//! | 128..132 | CRC-32 (ISO-HDLC, as Ethernet) of bytes 0..128 |
//!
//! Absent poses and ids are written as zeros.
//!
//! # Actuator frame ([`ACTUATOR_WIRE_LEN`] = 32 bytes)
//!
//! | bytes | field |
//! |---|---|
//! | 0 | kind, [`ACTUATOR_KIND`] (`A`) |
//! | 1 | layout version |
//! | 2..4 | reserved, 0 |
//! | 4..8 | sequence number u32 |
//! | 8..16 | the time stamp of the sensor frame it answers (plant clock, ns) u64 |
//! | 16..24 | motor DAC counts, 4 × i16 |
//! | 24 | valve bits |
//! | 25 | gripper solenoid bits |
//! | 26..28 | reserved, 0 |
//! | 28..32 | CRC-32 of bytes 0..28 |
//!
//! # Validation order
//!
//! length → CRC → kind → version → reserved bytes and bits; the order of sequence numbers is
//! [`SequenceCheck`]'s. Nothing here allocates.

use core::fmt;

use super::{
    ActuatorFrame, GRIPPER_COUNT, GripperSwitches, JOINT_COUNT, MAX_VISION_OBJECTS, ObjectSighting,
    Pose2, SensorFrame, VisionPacket,
};
use crate::base::time::Instant;

/// Layout version of both frames.
pub const WIRE_VERSION: u8 = 1;
/// First byte of an encoded sensor frame.
pub const SENSOR_KIND: u8 = b'S';
/// First byte of an encoded actuator frame.
pub const ACTUATOR_KIND: u8 = b'A';
/// Length of an encoded sensor frame (bytes).
pub const SENSOR_WIRE_LEN: usize = 132;
/// Length of an encoded actuator frame (bytes).
pub const ACTUATOR_WIRE_LEN: usize = 32;

/// CRC-32/ISO-HDLC's polynomial 0x04C11DB7, bit-reflected (the register shifts right).
const CRC32_POLY_REFLECTED: u32 = 0xEDB8_8320;

/// Slice-by-16 tables: `T[0]` is the byte-at-a-time table, `T[k][b]` is `T[0][b]` carried
/// through k more zero bytes. Every frame is sealed and checked each tick, and a byte at a time
/// is a chain of dependent table loads; 16 KiB is small beside the firmware's code.
static CRC32_TABLES: [[u32; 256]; 16] = crc32_tables();

const fn crc32_tables() -> [[u32; 256]; 16] {
    let mut t = [[0u32; 256]; 16];
    let mut i = 0;
    while i < 256 {
        let mut c = i as u32;
        let mut bit = 0;
        while bit < 8 {
            c = if c & 1 != 0 {
                (c >> 1) ^ CRC32_POLY_REFLECTED
            } else {
                c >> 1
            };
            bit += 1;
        }
        t[0][i] = c;
        i += 1;
    }
    let mut k = 1;
    while k < 16 {
        let mut i = 0;
        while i < 256 {
            let prev = t[k - 1][i];
            t[k][i] = (prev >> 8) ^ t[0][(prev & 0xff) as usize];
            i += 1;
        }
        k += 1;
    }
    t
}

/// CRC-32/ISO-HDLC of `bytes` (the Ethernet and zlib CRC: reflected, initial and final XOR
/// all ones), sixteen bytes a step.
///
/// Written out rather than taken from the `crc` crate (which the tests check it against): every
/// index here is a `u8` into a 256-entry table or a constant into a 16-byte array, so the
/// firmware keeps no bounds check, and so no panic path, in the code that seals every frame.
pub fn crc32(bytes: &[u8]) -> u32 {
    let t = &CRC32_TABLES;
    let mut crc = !0u32;
    let (blocks, tail) = bytes.as_chunks::<16>();
    for b in blocks {
        let x = crc ^ u32::from_le_bytes([b[0], b[1], b[2], b[3]]);
        crc = t[15][(x & 0xff) as usize]
            ^ t[14][((x >> 8) & 0xff) as usize]
            ^ t[13][((x >> 16) & 0xff) as usize]
            ^ t[12][(x >> 24) as usize]
            ^ t[11][usize::from(b[4])]
            ^ t[10][usize::from(b[5])]
            ^ t[9][usize::from(b[6])]
            ^ t[8][usize::from(b[7])]
            ^ t[7][usize::from(b[8])]
            ^ t[6][usize::from(b[9])]
            ^ t[5][usize::from(b[10])]
            ^ t[4][usize::from(b[11])]
            ^ t[3][usize::from(b[12])]
            ^ t[2][usize::from(b[13])]
            ^ t[1][usize::from(b[14])]
            ^ t[0][usize::from(b[15])];
    }
    for &b in tail {
        crc = (crc >> 8) ^ t[0][((crc ^ u32::from(b)) & 0xff) as usize];
    }
    !crc
}

/// Why an encoded frame was refused.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum WireError {
    /// Not the frame's length (bytes).
    Length {
        /// The layout's length.
        expected: usize,
        /// What arrived.
        got: usize,
    },
    /// The CRC carried does not match the bytes.
    Crc {
        /// CRC of the bytes as received.
        computed: u32,
        /// CRC the frame carries.
        carried: u32,
    },
    /// Another kind of frame (its first byte).
    Kind {
        /// The kind expected.
        expected: u8,
        /// The kind found.
        got: u8,
    },
    /// A layout version this build does not read.
    Version(u8),
    /// A reserved byte or bit is set (the byte's offset).
    Reserved(usize),
    /// The sequence number does not follow the last one accepted: repeated, old or out of order.
    Sequence {
        /// The last sequence number accepted.
        last: u32,
        /// The one received.
        got: u32,
    },
}

impl fmt::Display for WireError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            WireError::Length { expected, got } => {
                write!(f, "the frame is {got} bytes, its layout {expected}")
            }
            WireError::Crc { computed, carried } => write!(
                f,
                "the CRC does not match: {computed:#010x} computed, {carried:#010x} carried"
            ),
            WireError::Kind { expected, got } => write!(
                f,
                "a frame of kind {:?} where {:?} was expected",
                char::from(got),
                char::from(expected)
            ),
            WireError::Version(v) => write!(
                f,
                "layout version {v}, this build reads version {WIRE_VERSION}"
            ),
            WireError::Reserved(at) => write!(f, "reserved byte {at} is not zero"),
            WireError::Sequence { last, got } => write!(
                f,
                "sequence number {got} does not follow {last} (repeated, old or out of order)"
            ),
        }
    }
}

impl core::error::Error for WireError {}

/// Little-endian writer over a fixed buffer. Writing past its end writes nothing and is
/// remembered (`overrun`), so that a layout error is a refused message, never a panic.
pub(crate) struct Writer<'a> {
    b: &'a mut [u8],
    at: usize,
    overrun: bool,
}

impl<'a> Writer<'a> {
    pub(crate) fn new(b: &'a mut [u8], at: usize) -> Self {
        Self {
            b,
            at,
            overrun: false,
        }
    }
    pub(crate) fn put(&mut self, bytes: &[u8]) {
        match self.b.get_mut(self.at..self.at + bytes.len()) {
            Some(dst) => dst.copy_from_slice(bytes),
            None => self.overrun = true,
        }
        self.at += bytes.len();
    }
    pub(crate) fn u8(&mut self, v: u8) {
        self.put(&[v]);
    }
    pub(crate) fn u16(&mut self, v: u16) {
        self.put(&v.to_le_bytes());
    }
    pub(crate) fn u32(&mut self, v: u32) {
        self.put(&v.to_le_bytes());
    }
    pub(crate) fn u64(&mut self, v: u64) {
        self.put(&v.to_le_bytes());
    }
    pub(crate) fn f64(&mut self, v: f64) {
        self.u64(v.to_bits());
    }
    pub(crate) fn i16s(&mut self, v: &[i16; JOINT_COUNT]) {
        for x in v {
            self.put(&x.to_le_bytes());
        }
    }
    pub(crate) fn pose(&mut self, p: Option<Pose2>) {
        let p = p.unwrap_or_default();
        for x in [p.x, p.y, p.theta] {
            self.f64(x);
        }
    }
    /// Bytes written (or that would have been).
    pub(crate) fn position(&self) -> usize {
        self.at
    }
    /// The buffer back, with the bytes written and whether a write fell past its end.
    pub(crate) fn into_parts(self) -> (&'a mut [u8], usize, bool) {
        (self.b, self.at, self.overrun)
    }
}

/// Little-endian reader. Reading past the end gives zeros and is remembered (`overrun`).
pub(crate) struct Reader<'a> {
    b: &'a [u8],
    at: usize,
    overrun: bool,
}

impl<'a> Reader<'a> {
    pub(crate) fn new(b: &'a [u8], at: usize) -> Self {
        Self {
            b,
            at,
            overrun: false,
        }
    }
    pub(crate) fn take<const N: usize>(&mut self) -> [u8; N] {
        let mut out = [0u8; N];
        match self.b.get(self.at..self.at + N) {
            Some(src) => out.copy_from_slice(src),
            None => self.overrun = true,
        }
        self.at += N;
        out
    }
    pub(crate) fn slice(&mut self, n: usize) -> &'a [u8] {
        let s = self.b.get(self.at..self.at + n);
        self.at += n;
        match s {
            Some(s) => s,
            None => {
                self.overrun = true;
                &[]
            }
        }
    }
    pub(crate) fn u8(&mut self) -> u8 {
        self.take::<1>()[0]
    }
    pub(crate) fn u16(&mut self) -> u16 {
        u16::from_le_bytes(self.take())
    }
    pub(crate) fn u32(&mut self) -> u32 {
        u32::from_le_bytes(self.take())
    }
    pub(crate) fn u64(&mut self) -> u64 {
        u64::from_le_bytes(self.take())
    }
    pub(crate) fn f64(&mut self) -> f64 {
        f64::from_bits(self.u64())
    }
    pub(crate) fn i16s(&mut self) -> [i16; JOINT_COUNT] {
        core::array::from_fn(|_| i16::from_le_bytes(self.take()))
    }
    pub(crate) fn pose(&mut self) -> Pose2 {
        Pose2 {
            x: self.f64(),
            y: self.f64(),
            theta: self.f64(),
        }
    }
    pub(crate) fn position(&self) -> usize {
        self.at
    }
    pub(crate) fn overrun(&self) -> bool {
        self.overrun
    }
    /// The bytes read since `start` (empty after an overrun).
    pub(crate) fn between(&self, start: usize) -> &'a [u8] {
        self.b.get(start..self.at).unwrap_or(&[])
    }
}

/// Length, CRC, kind, version and the reserved bytes 2..4, common to both frames.
fn check_envelope(b: &[u8], len: usize, kind: u8) -> Result<(), WireError> {
    if b.len() != len {
        return Err(WireError::Length {
            expected: len,
            got: b.len(),
        });
    }
    let n = len - 4;
    let carried = u32::from_le_bytes([b[n], b[n + 1], b[n + 2], b[n + 3]]);
    let computed = crc32(&b[..n]);
    if computed != carried {
        return Err(WireError::Crc { computed, carried });
    }
    if b[0] != kind {
        return Err(WireError::Kind {
            expected: kind,
            got: b[0],
        });
    }
    if b[1] != WIRE_VERSION {
        return Err(WireError::Version(b[1]));
    }
    if b[2] != 0 || b[3] != 0 {
        return Err(WireError::Reserved(if b[2] != 0 { 2 } else { 3 }));
    }
    Ok(())
}

/// Writes the CRC-32 of all but the last four bytes into the last four.
pub(crate) fn seal(b: &mut [u8]) {
    if b.len() < 4 {
        return;
    }
    let n = b.len() - 4;
    let crc = crc32(&b[..n]);
    b[n..].copy_from_slice(&crc.to_le_bytes());
}

const SWITCH_BITS: u8 = (1 << (3 * GRIPPER_COUNT)) - 1;
const PRESENCE_BITS: u8 = (1 << (1 + MAX_VISION_OBJECTS)) - 1;

impl SensorFrame {
    /// The frame's wire form (layout in [`crate::base::hw::wire`]).
    pub fn to_wire(&self) -> [u8; SENSOR_WIRE_LEN] {
        let mut b = [0u8; SENSOR_WIRE_LEN];
        let mut w = Writer::new(&mut b, 0);
        w.u8(SENSOR_KIND);
        w.u8(WIRE_VERSION);
        w.u16(0);
        w.u32(self.seq);
        w.u64(self.stamp.as_nanos());
        w.i16s(&self.joint_angle_adc);
        w.i16s(&self.joint_rate_adc);
        let mut switches = 0u8;
        for (g, s) in self.grippers.iter().enumerate() {
            switches |=
                (u8::from(s.retracted) | u8::from(s.extended) << 1 | u8::from(s.engaged) << 2)
                    << (3 * g);
        }
        w.u8(switches);
        let v = &self.vision;
        let mut presence = u8::from(v.base.is_some());
        for (k, o) in v.objects.iter().enumerate() {
            presence |= u8::from(o.is_some()) << (1 + k);
        }
        w.u8(presence);
        w.u16(self.tank_pressure_adc);
        w.u16(self.battery_voltage_adc);
        for o in &v.objects {
            w.u8(o.map_or(0, |o| o.id));
        }
        w.u32(v.seq);
        w.u32(0);
        w.u64(v.stamp.as_nanos());
        w.pose(v.base);
        for o in &v.objects {
            w.pose(o.map(|o| o.pose));
        }
        seal(&mut b);
        b
    }

    /// Reads a sensor frame back from its wire form, or says why it cannot.
    pub fn from_wire(b: &[u8]) -> Result<SensorFrame, WireError> {
        check_envelope(b, SENSOR_WIRE_LEN, SENSOR_KIND)?;
        let mut r = Reader::new(b, 4);
        let seq = r.u32();
        let stamp = Instant::from_nanos(r.u64());
        let joint_angle_adc = r.i16s();
        let joint_rate_adc = r.i16s();
        let switches = r.u8();
        if switches & !SWITCH_BITS != 0 {
            return Err(WireError::Reserved(32));
        }
        let presence = r.u8();
        if presence & !PRESENCE_BITS != 0 {
            return Err(WireError::Reserved(33));
        }
        let tank_pressure_adc = r.u16();
        let battery_voltage_adc = r.u16();
        let ids: [u8; MAX_VISION_OBJECTS] = core::array::from_fn(|_| r.u8());
        let vision_seq = r.u32();
        if r.u32() != 0 {
            return Err(WireError::Reserved(44));
        }
        let vision_stamp = Instant::from_nanos(r.u64());
        let base = r.pose();
        let poses: [Pose2; MAX_VISION_OBJECTS] = core::array::from_fn(|_| r.pose());
        Ok(SensorFrame {
            seq,
            stamp,
            joint_angle_adc,
            joint_rate_adc,
            grippers: core::array::from_fn(|g| {
                let s = switches >> (3 * g);
                GripperSwitches {
                    retracted: s & 1 != 0,
                    extended: s & 2 != 0,
                    engaged: s & 4 != 0,
                }
            }),
            tank_pressure_adc,
            battery_voltage_adc,
            vision: VisionPacket {
                seq: vision_seq,
                stamp: vision_stamp,
                base: (presence & 1 != 0).then_some(base),
                objects: core::array::from_fn(|k| {
                    (presence & (1 << (1 + k)) != 0).then_some(ObjectSighting {
                        id: ids[k],
                        pose: poses[k],
                    })
                }),
            },
        })
    }
}

impl ActuatorFrame {
    /// The frame's wire form, stamped with the plant time of the sensor frame it answers.
    pub fn to_wire(&self, stamp: Instant) -> [u8; ACTUATOR_WIRE_LEN] {
        let mut b = [0u8; ACTUATOR_WIRE_LEN];
        let mut w = Writer::new(&mut b, 0);
        w.u8(ACTUATOR_KIND);
        w.u8(WIRE_VERSION);
        w.u16(0);
        w.u32(self.seq);
        w.u64(stamp.as_nanos());
        w.i16s(&self.motor_dac);
        w.u8(self.valves);
        w.u8(self.gripper_extend);
        w.u16(0);
        seal(&mut b);
        b
    }

    /// Reads an actuator frame and its stamp back from the wire form, or says why it cannot.
    pub fn from_wire(b: &[u8]) -> Result<(ActuatorFrame, Instant), WireError> {
        check_envelope(b, ACTUATOR_WIRE_LEN, ACTUATOR_KIND)?;
        let mut r = Reader::new(b, 4);
        let seq = r.u32();
        let stamp = Instant::from_nanos(r.u64());
        let motor_dac = r.i16s();
        let valves = r.u8();
        let gripper_extend = r.u8();
        if r.u16() != 0 {
            return Err(WireError::Reserved(26));
        }
        if gripper_extend >> GRIPPER_COUNT != 0 {
            return Err(WireError::Reserved(25));
        }
        Ok((
            ActuatorFrame {
                seq,
                motor_dac,
                valves,
                gripper_extend,
            },
            stamp,
        ))
    }
}

/// The receiving side's check on sequence numbers: each must come after the last one accepted
/// (modulo 2³², within half the range); a gap is frames lost, counted, not refused.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct SequenceCheck {
    last: Option<u32>,
    lost: u64,
}

impl SequenceCheck {
    /// Nothing received yet: any first number is accepted.
    pub const fn new() -> Self {
        Self {
            last: None,
            lost: 0,
        }
    }

    /// Accepts `seq` if it follows the last one accepted; returns how many numbers it skipped.
    pub fn accept(&mut self, seq: u32) -> Result<u32, WireError> {
        let skipped = match self.last {
            None => 0,
            Some(last) => {
                let step = seq.wrapping_sub(last);
                if step == 0 || step > u32::MAX / 2 {
                    return Err(WireError::Sequence { last, got: seq });
                }
                step - 1
            }
        };
        self.last = Some(seq);
        self.lost += u64::from(skipped);
        Ok(skipped)
    }

    /// As [`SequenceCheck::accept`], and only if `seq` is at most `max_step` past the last one
    /// (the frames that can have been sent since): a jump further ahead is refused, and the
    /// check is left as it was.
    pub fn accept_within(&mut self, seq: u32, max_step: u32) -> Result<u32, WireError> {
        if let Some(last) = self.last
            && seq.wrapping_sub(last) > max_step
        {
            return Err(WireError::Sequence { last, got: seq });
        }
        self.accept(seq)
    }

    /// The last number accepted.
    pub const fn last(&self) -> Option<u32> {
        self.last
    }

    /// Numbers skipped so far: frames lost on the way.
    pub const fn lost(&self) -> u64 {
        self.lost
    }
}

/// A 64-bit digest of a run's frames, in the order exchanged: FNV-1a over each sealed frame's
/// CRC-32 (its last four bytes), which stands for the bytes before it. Two runs that exchanged
/// the same frames bit for bit have the same digest; a frame that differs anywhere changes its
/// CRC (always, for a difference within 32 bits) and so the digest, at a twentieth of the cost of
/// hashing every byte again.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct FrameDigest(u64);

impl Default for FrameDigest {
    fn default() -> Self {
        Self::new()
    }
}

impl FrameDigest {
    const OFFSET: u64 = 0xcbf2_9ce4_8422_2325;
    const PRIME: u64 = 0x0000_0100_0000_01b3;

    /// The digest of nothing.
    pub const fn new() -> Self {
        Self(Self::OFFSET)
    }

    /// Adds one sealed frame (all of `frame` if shorter than a CRC).
    pub fn add(&mut self, frame: &[u8]) {
        let crc = &frame[frame.len().saturating_sub(4)..];
        let mut h = self.0;
        for &b in crc {
            h ^= u64::from(b);
            h = h.wrapping_mul(Self::PRIME);
        }
        self.0 = h;
    }

    /// The digest so far.
    pub const fn value(&self) -> u64 {
        self.0
    }
}

#[cfg(test)]
mod tests;
