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
mod tests {

    /// The slice-by-16 CRC against the `crc` crate's (an independent implementation) over
    /// every length from 0 to 300 (every tail length, 0 to 18 blocks) of seeded bytes.
    #[test]
    fn crc32_equals_the_crc_crate_at_every_length() {
        const REFERENCE: crc::Crc<u32> = crc::Crc::<u32>::new(&crc::CRC_32_ISO_HDLC);
        let mut x = 0x9E37_79B9_7F4A_7C15u64;
        let bytes: [u8; 300] = core::array::from_fn(|_| {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            x as u8
        });
        for n in 0..=bytes.len() {
            assert_eq!(
                crc32(&bytes[..n]),
                REFERENCE.checksum(&bytes[..n]),
                "length {n}"
            );
        }
        assert_eq!(crc32(&[0xff; 64]), REFERENCE.checksum(&[0xff; 64]));
    }
    use super::*;
    use proptest::prelude::*;

    fn f64_bits() -> impl Strategy<Value = f64> {
        any::<u64>().prop_map(f64::from_bits)
    }

    fn pose() -> impl Strategy<Value = Pose2> {
        (f64_bits(), f64_bits(), f64_bits()).prop_map(|(x, y, theta)| Pose2 { x, y, theta })
    }

    fn switches() -> impl Strategy<Value = GripperSwitches> {
        (any::<bool>(), any::<bool>(), any::<bool>()).prop_map(|(retracted, extended, engaged)| {
            GripperSwitches {
                retracted,
                extended,
                engaged,
            }
        })
    }

    fn sighting() -> impl Strategy<Value = Option<ObjectSighting>> {
        proptest::option::of(
            (any::<u8>(), pose()).prop_map(|(id, pose)| ObjectSighting { id, pose }),
        )
    }

    prop_compose! {
        fn sensor_frame()(
            seq in any::<u32>(), stamp in any::<u64>(),
            angle in any::<[i16; 4]>(), rate in any::<[i16; 4]>(),
            g0 in switches(), g1 in switches(),
            tank in any::<u16>(), battery in any::<u16>(),
            vseq in any::<u32>(), vstamp in any::<u64>(),
            base in proptest::option::of(pose()), o0 in sighting(), o1 in sighting(),
        ) -> SensorFrame {
            SensorFrame {
                seq,
                stamp: Instant::from_nanos(stamp),
                joint_angle_adc: angle,
                joint_rate_adc: rate,
                grippers: [g0, g1],
                tank_pressure_adc: tank,
                battery_voltage_adc: battery,
                vision: VisionPacket {
                    seq: vseq,
                    stamp: Instant::from_nanos(vstamp),
                    base,
                    objects: [o0, o1],
                },
            }
        }
    }

    prop_compose! {
        fn actuator_frame()(
            seq in any::<u32>(), dac in any::<[i16; 4]>(), valves in any::<u8>(),
            grippers in 0u8..4,
        ) -> ActuatorFrame {
            ActuatorFrame { seq, motor_dac: dac, valves, gripper_extend: grippers }
        }
    }

    /// Equality that reads f64 by their bits, so that a NaN round trip counts as one.
    fn same_sensor(a: &SensorFrame, b: &SensorFrame) -> bool {
        a.to_wire() == b.to_wire()
            && a.seq == b.seq
            && a.stamp == b.stamp
            && a.grippers == b.grippers
            && a.vision.base.is_some() == b.vision.base.is_some()
            && a.vision.objects.map(|o| o.map(|o| o.id))
                == b.vision.objects.map(|o| o.map(|o| o.id))
    }

    /// Every single-bit flip and every truncation or extension of `bytes` is refused by
    /// `decode`, each with the reason it must give.
    fn assert_corruption_refused<T: fmt::Debug>(
        bytes: &[u8],
        decode: impl Fn(&[u8]) -> Result<T, WireError>,
    ) {
        let mut b = bytes.to_vec();
        for bit in 0..b.len() * 8 {
            b[bit / 8] ^= 1 << (bit % 8);
            let r = decode(&b);
            assert!(
                matches!(r, Err(WireError::Crc { .. })),
                "bit {bit} flipped: {r:?}"
            );
            b[bit / 8] ^= 1 << (bit % 8);
        }
        for len in 0..bytes.len() {
            assert_eq!(
                decode(&bytes[..len]).err(),
                Some(WireError::Length {
                    expected: bytes.len(),
                    got: len
                })
            );
        }
        let mut longer = bytes.to_vec();
        longer.push(0);
        assert!(matches!(decode(&longer), Err(WireError::Length { .. })));
    }

    proptest! {
        #[test]
        fn sensor_frames_round_trip(f in sensor_frame()) {
            let back = SensorFrame::from_wire(&f.to_wire()).unwrap();
            prop_assert!(same_sensor(&f, &back), "{f:?}\n{back:?}");
        }

        #[test]
        fn finite_sensor_frames_round_trip_exactly(f in sensor_frame()) {
            let finite = |p: &Pose2| p.x.is_finite() && p.y.is_finite() && p.theta.is_finite();
            prop_assume!(f.vision.base.iter().all(finite));
            prop_assume!(f.vision.objects.iter().flatten().all(|o| finite(&o.pose)));
            prop_assert_eq!(SensorFrame::from_wire(&f.to_wire()).unwrap(), f);
        }

        #[test]
        fn actuator_frames_round_trip(f in actuator_frame(), stamp in any::<u64>()) {
            let stamp = Instant::from_nanos(stamp);
            prop_assert_eq!(ActuatorFrame::from_wire(&f.to_wire(stamp)).unwrap(), (f, stamp));
        }

        #[test]
        fn every_bit_flip_and_truncation_of_a_sensor_frame_is_refused(f in sensor_frame()) {
            assert_corruption_refused(&f.to_wire(), SensorFrame::from_wire);
        }

        #[test]
        fn every_bit_flip_and_truncation_of_an_actuator_frame_is_refused(
            f in actuator_frame(), stamp in any::<u64>()
        ) {
            assert_corruption_refused(&f.to_wire(Instant::from_nanos(stamp)), ActuatorFrame::from_wire);
        }
    }

    /// Re-seals `b` after an edit, so that the check after the CRC is the one that speaks.
    fn resealed(mut b: Vec<u8>) -> Vec<u8> {
        seal(&mut b);
        b
    }

    #[test]
    fn a_sealed_frame_of_another_kind_version_or_with_reserved_bits_is_refused() {
        let s = SensorFrame::default().to_wire().to_vec();
        let a = ActuatorFrame::SAFE.to_wire(Instant::EPOCH).to_vec();
        let mut b = a.clone();
        b[0] = SENSOR_KIND;
        assert_eq!(
            ActuatorFrame::from_wire(&resealed(b)).unwrap_err(),
            WireError::Kind {
                expected: ACTUATOR_KIND,
                got: SENSOR_KIND
            }
        );
        let mut b = s.clone();
        b[1] = 2;
        assert_eq!(
            SensorFrame::from_wire(&resealed(b)).unwrap_err(),
            WireError::Version(2)
        );
        for (at, bits) in [(2, 1), (3, 0x80), (32, 0x40), (33, 0x08), (44, 1)] {
            let mut b = s.clone();
            b[at] = bits;
            assert_eq!(
                SensorFrame::from_wire(&resealed(b)).unwrap_err(),
                WireError::Reserved(at),
                "byte {at}"
            );
        }
        for (at, bits) in [(25, 0x04), (26, 1)] {
            let mut b = a.clone();
            b[at] = bits;
            assert_eq!(
                ActuatorFrame::from_wire(&resealed(b)).unwrap_err(),
                WireError::Reserved(at),
                "byte {at}"
            );
        }
    }

    #[test]
    fn sequence_numbers_must_advance_and_gaps_are_counted() {
        let mut c = SequenceCheck::new();
        assert_eq!(c.accept(7), Ok(0));
        assert_eq!(c.accept(8), Ok(0));
        assert_eq!(c.accept(8), Err(WireError::Sequence { last: 8, got: 8 }));
        assert_eq!(c.accept(5), Err(WireError::Sequence { last: 8, got: 5 }));
        assert_eq!(c.accept(12), Ok(3));
        assert_eq!(c.lost(), 3);
        let mut w = SequenceCheck::new();
        assert_eq!(w.accept(u32::MAX), Ok(0));
        assert_eq!(w.accept(1), Ok(1), "wraps");
        assert_eq!(c.last(), Some(12));
    }

    #[test]
    fn a_step_of_up_to_half_the_range_is_ahead_and_more_is_behind() {
        let mut ahead = SequenceCheck::new();
        assert_eq!(ahead.accept(0), Ok(0));
        assert_eq!(ahead.accept(u32::MAX / 2), Ok(u32::MAX / 2 - 1));
        let mut behind = SequenceCheck::new();
        assert_eq!(behind.accept(0), Ok(0));
        assert_eq!(
            behind.accept(u32::MAX / 2 + 1),
            Err(WireError::Sequence {
                last: 0,
                got: u32::MAX / 2 + 1
            })
        );
    }

    #[test]
    fn sealing_writes_the_crc_of_all_but_the_last_four_bytes() {
        // CRC-32/ISO-HDLC's published check value: 0xcbf43926 for "123456789".
        let mut frame = *b"123456789\0\0\0\0";
        seal(&mut frame);
        assert_eq!(frame[9..], 0xcbf4_3926u32.to_le_bytes());
        // Four bytes are all CRC, of nothing (0); fewer are left alone.
        let mut four = [1u8, 2, 3, 4];
        seal(&mut four);
        assert_eq!(four, [0; 4]);
        let mut three = [1u8, 2, 3];
        seal(&mut three);
        assert_eq!(three, [1, 2, 3]);
    }

    #[test]
    fn a_read_past_the_end_gives_zeros_and_is_remembered() {
        let b = [1u8, 2, 3];
        let mut r = Reader::new(&b, 0);
        assert_eq!(r.u16(), 0x0201);
        assert!(!r.overrun());
        assert_eq!(r.u16(), 0, "one byte left: zeros");
        assert!(r.overrun());
        // The position still advances, so a check of the length read sees it too.
        assert_eq!(r.position(), 4);
        assert_eq!(r.between(0), &[] as &[u8]);
        let mut s = Reader::new(&b, 1);
        assert_eq!(s.slice(2), &[2, 3]);
        assert!(!s.overrun());
        assert_eq!(s.slice(1), &[] as &[u8]);
        assert!(s.overrun());
    }

    #[test]
    fn the_reasons_read_as_sentences() {
        let e = WireError::Sequence { last: 8, got: 5 };
        assert_eq!(
            e.to_string(),
            "sequence number 5 does not follow 8 (repeated, old or out of order)"
        );
        let e = WireError::Length {
            expected: 132,
            got: 131,
        };
        assert_eq!(e.to_string(), "the frame is 131 bytes, its layout 132");
    }

    #[test]
    fn the_digest_is_fnv1a_of_the_crcs_and_order_matters() {
        let mut d = FrameDigest::new();
        d.add(b"a");
        // FNV-1a 64 of "a", the published test vector.
        assert_eq!(d.value(), 0xaf63_dc4c_8601_ec8c);
        // A frame counts by its CRC, its last four bytes, whatever comes before them: FNV-1a 64
        // of "foob" as a separate implementation of the published algorithm gives it (the same
        // one gives the published 0x85944171f73967e8 for "foobar").
        let (mut frame, mut crc) = (FrameDigest::new(), FrameDigest::new());
        frame.add(b"any frame's bytes, then foob");
        crc.add(b"foob");
        assert_eq!(frame.value(), crc.value());
        assert_eq!(crc.value(), 0xdd12_0e79_0c25_12af);
        let (mut ab, mut ba) = (FrameDigest::new(), FrameDigest::new());
        ab.add(b"x");
        ab.add(b"y");
        ba.add(b"y");
        ba.add(b"x");
        assert_ne!(ab.value(), ba.value());
    }

    #[test]
    fn a_change_to_any_byte_of_a_frame_changes_the_digest() {
        let frame = SensorFrame {
            seq: 7,
            ..SensorFrame::default()
        };
        let wire = frame.to_wire();
        let digest = |w: &[u8]| {
            let mut d = FrameDigest::new();
            d.add(w);
            d.value()
        };
        let original = digest(&wire);
        for i in 0..SENSOR_WIRE_LEN - 4 {
            for flip in [0x01u8, 0x80, 0xff] {
                let mut w = wire;
                w[i] ^= flip;
                seal(&mut w);
                assert_ne!(digest(&w), original, "byte {i} ^ {flip:#04x}");
            }
        }
    }
}
