//! Telemetry points: the point dictionary, sampled into a fixed-size packet.
//!
//! Every point is one entry of the table in `points!` below: its doc comment, name, SI unit
//! and downlink type. The table generates [`Point`], [`POINTS`] (the dictionary the ground
//! reads: name, unit, type, description, byte offset) and the packet's layout.
//!
//! # Packet layout ([`TLM_PACKET_LEN`] bytes, little-endian)
//!
//! | bytes | field |
//! |---|---|
//! | 0..4 | packet counter, u32 |
//! | 4..12 | flight time (ns), u64 |
//! | 12.. | the points in [`Point`] order, each in its [`PointType`] ([`PointSpec::offset`]) |
//! | last 2 | CRC-16/CCITT-FALSE of everything before, big-endian |

use crate::packet::crc16;
use crate::time::Instant;

/// How a point travels.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum PointType {
    /// A real number, f32.
    F32,
    /// A count, u32 (saturating).
    U32,
    /// A code or a bit mask, u8 (saturating).
    U8,
}

impl PointType {
    /// Bytes it takes.
    pub const fn width(self) -> usize {
        match self {
            PointType::F32 | PointType::U32 => 4,
            PointType::U8 => 1,
        }
    }

    fn put(self, v: f64, out: &mut [u8]) {
        // `as` saturates and takes NaN to 0, which is what a count on the downlink wants.
        let b: [u8; 4] = match self {
            PointType::F32 => (v as f32).to_le_bytes(),
            PointType::U32 => (v as u32).to_le_bytes(),
            PointType::U8 => [v as u8, 0, 0, 0],
        };
        let n = self.width().min(out.len());
        out[..n].copy_from_slice(&b[..n]);
    }

    fn get(self, b: &[u8]) -> f64 {
        let at = |i: usize| b.get(i).copied().unwrap_or(0);
        let four = [at(0), at(1), at(2), at(3)];
        match self {
            PointType::F32 => f64::from(f32::from_le_bytes(four)),
            PointType::U32 => f64::from(u32::from_le_bytes(four)),
            PointType::U8 => f64::from(at(0)),
        }
    }
}

/// One point's entry in the dictionary.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct PointSpec {
    /// The point.
    pub point: Point,
    /// Name, as the ground writes it (`tank_pressure`).
    pub name: &'static str,
    /// SI unit (`1` for a count, a code or a mask).
    pub unit: &'static str,
    /// Downlink type.
    pub kind: PointType,
    /// What it is (the table's doc comment).
    pub description: &'static str,
    /// Byte offset of its value in the packet.
    pub offset: usize,
}

macro_rules! points {
    ($( $(#[doc = $doc:literal])* $name:ident, $text:literal, $unit:literal, $kind:ident; )*) => {
        /// A telemetry point. The discriminant is its index in the packet.
        #[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
        #[repr(u8)]
        pub enum Point {
            $( $(#[doc = $doc])* $name, )*
        }

        /// The point dictionary, in packet order.
        pub const POINTS: &[PointSpec] = &{
            let mut specs = [$( PointSpec {
                point: Point::$name,
                name: $text,
                unit: $unit,
                kind: PointType::$kind,
                description: concat!($($doc),*),
                offset: 0,
            }, )*];
            let mut at = 12;
            let mut i = 0;
            while i < specs.len() {
                specs[i].offset = at;
                at += specs[i].kind.width();
                i += 1;
            }
            specs
        };
    };
}

points! {
    /// Current mode (its number).
    Mode, "mode", "1", U8;
    /// Base tick index.
    Tick, "tick", "1", U32;
    /// Fast group: longest execution time (s).
    FastMaxExec, "fast_max_exec", "s", F32;
    /// Fast group: last execution time (s).
    FastLastExec, "fast_last_exec", "s", F32;
    /// Cycle slips, all groups (count).
    Slips, "slips", "1", U32;
    /// Overruns, all groups (count).
    Overruns, "overruns", "1", U32;
    /// Valve pattern of the current slot (bit mask).
    Valves, "valves", "1", U8;
    /// Valve-seconds spent since start (s).
    GasUsed, "gas_used", "s", F32;
    /// Commanded base force x (N).
    DemandFx, "demand_fx", "N", F32;
    /// Commanded base force y (N).
    DemandFy, "demand_fy", "N", F32;
    /// Commanded base torque (N·m).
    DemandTz, "demand_tz", "N*m", F32;
    /// Mean wrench the valves make this cycle, x (N).
    ThrustFx, "thrust_fx", "N", F32;
    /// Mean wrench the valves make this cycle, y (N).
    ThrustFy, "thrust_fy", "N", F32;
    /// Mean wrench the valves make this cycle, torque (N·m).
    ThrustTz, "thrust_tz", "N*m", F32;
    /// Joint torque command, arm 0 shoulder (N·m).
    Torque0, "torque0", "N*m", F32;
    /// Joint torque command, arm 0 elbow (N·m).
    Torque1, "torque1", "N*m", F32;
    /// Joint torque command, arm 1 shoulder (N·m).
    Torque2, "torque2", "N*m", F32;
    /// Joint torque command, arm 1 elbow (N·m).
    Torque3, "torque3", "N*m", F32;
    /// Tank pressure (Pa).
    TankPressure, "tank_pressure", "Pa", F32;
    /// Battery voltage (V).
    Battery, "battery", "V", F32;
    /// Grippers engaged (count).
    GrippersEngaged, "grippers_engaged", "1", U8;
    /// Commands accepted (count).
    CmdAccepted, "cmd_accepted", "1", U32;
    /// Commands rejected (count).
    CmdRejected, "cmd_rejected", "1", U32;
    /// Events dropped from a full queue (count).
    EventsDropped, "events_dropped", "1", U32;
    /// FDIR monitors tripped (bit mask).
    FdirTripped, "fdir_tripped", "1", U32;
}

/// Number of points.
pub const POINT_COUNT: usize = POINTS.len();
/// Length of a telemetry packet (bytes).
pub const TLM_PACKET_LEN: usize = {
    let last = &POINTS[POINT_COUNT - 1];
    last.offset + last.kind.width() + 2
};

impl Point {
    /// Its dictionary entry.
    pub const fn spec(self) -> &'static PointSpec {
        // POINTS is in discriminant order (checked by a test).
        &POINTS[self as usize]
    }

    /// The point called `name`.
    pub fn from_name(name: &str) -> Option<Point> {
        POINTS.iter().find(|p| p.name == name).map(|p| p.point)
    }
}

/// Why a telemetry packet could not be read (ground side).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TlmError {
    /// Wrong length.
    Length(usize),
    /// CRC mismatch.
    BadCrc,
}

impl core::fmt::Display for TlmError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            TlmError::Length(n) => write!(
                f,
                "a telemetry packet is {TLM_PACKET_LEN} bytes, this one {n}"
            ),
            TlmError::BadCrc => write!(f, "the telemetry packet's CRC does not match"),
        }
    }
}

impl core::error::Error for TlmError {}

/// The current value of every point (in its unit, as its type will carry it).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Telemetry {
    values: [f64; POINT_COUNT],
    counter: u32,
}

impl Default for Telemetry {
    fn default() -> Self {
        Self::new()
    }
}

impl Telemetry {
    /// All points zero.
    pub const fn new() -> Self {
        Self {
            values: [0.0; POINT_COUNT],
            counter: 0,
        }
    }

    /// Sets a point (in its unit), narrowed to its downlink type.
    pub fn set(&mut self, p: Point, v: f64) {
        let mut b = [0u8; 4];
        let kind = p.spec().kind;
        kind.put(v, &mut b);
        self.values[p as usize] = kind.get(&b);
    }

    /// A point's value, as the downlink carries it.
    pub fn get(&self, p: Point) -> f64 {
        self.values[p as usize]
    }

    /// Packs the points into a packet stamped `now`, and advances the packet counter.
    pub fn encode(&mut self, now: Instant) -> [u8; TLM_PACKET_LEN] {
        let mut b = [0u8; TLM_PACKET_LEN];
        b[0..4].copy_from_slice(&self.counter.to_le_bytes());
        b[4..12].copy_from_slice(&now.as_nanos().to_le_bytes());
        for (spec, v) in POINTS.iter().zip(self.values) {
            if let Some(out) = b.get_mut(spec.offset..spec.offset + spec.kind.width()) {
                spec.kind.put(v, out);
            }
        }
        let n = TLM_PACKET_LEN - 2;
        let crc = crc16(&b[..n]);
        b[n..].copy_from_slice(&crc.to_be_bytes());
        self.counter = self.counter.wrapping_add(1);
        b
    }

    /// Ground side: reads a packet back into (counter, time, points).
    pub fn decode(bytes: &[u8]) -> Result<(u32, Instant, Telemetry), TlmError> {
        if bytes.len() != TLM_PACKET_LEN {
            return Err(TlmError::Length(bytes.len()));
        }
        let n = TLM_PACKET_LEN - 2;
        if crc16(&bytes[..n]) != u16::from_be_bytes([bytes[n], bytes[n + 1]]) {
            return Err(TlmError::BadCrc);
        }
        let mut c = [0u8; 4];
        c.copy_from_slice(&bytes[0..4]);
        let mut t = [0u8; 8];
        t.copy_from_slice(&bytes[4..12]);
        let mut tl = Telemetry::new();
        for (spec, v) in POINTS.iter().zip(tl.values.iter_mut()) {
            *v = spec
                .kind
                .get(&bytes[spec.offset..spec.offset + spec.kind.width()]);
        }
        let counter = u32::from_le_bytes(c);
        tl.counter = counter;
        Ok((counter, Instant::from_nanos(u64::from_le_bytes(t)), tl))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dictionary_is_consistent() {
        let mut at = 12;
        for (i, s) in POINTS.iter().enumerate() {
            assert_eq!(s.point as usize, i);
            assert_eq!(s.point.spec(), s);
            assert_eq!(Point::from_name(s.name), Some(s.point));
            assert_eq!(s.offset, at, "{}", s.name);
            at += s.kind.width();
            assert!(
                !s.unit.is_empty() && !s.description.trim().is_empty(),
                "{}",
                s.name
            );
            assert!(
                POINTS[i + 1..].iter().all(|o| o.name != s.name),
                "{}",
                s.name
            );
        }
        assert_eq!(TLM_PACKET_LEN, at + 2);
    }

    #[test]
    fn packet_round_trip_and_crc() {
        let mut t = Telemetry::new();
        t.set(Point::Mode, 2.0);
        t.set(Point::TankPressure, 6.5e5);
        t.set(Point::FdirTripped, 5.0);
        t.set(Point::Tick, 123_456_789.0);
        t.set(Point::Slips, -3.0);
        let b = t.encode(Instant::from_nanos(1_234_000_000));
        let (c, time, back) = Telemetry::decode(&b).unwrap();
        assert_eq!((c, time), (0, Instant::from_nanos(1_234_000_000)));
        assert_eq!(back.get(Point::TankPressure), 6.5e5);
        assert_eq!(back.get(Point::Mode), 2.0);
        // Counts travel exactly (an f32 would round this tick), and saturate.
        assert_eq!(back.get(Point::Tick), 123_456_789.0);
        assert_eq!(back.get(Point::Slips), 0.0);
        assert_eq!(back.get(Point::FdirTripped), 5.0);
        let mut big = Telemetry::new();
        big.set(Point::Valves, 300.0);
        assert_eq!(big.get(Point::Valves), 255.0);
        assert_eq!(t.encode(Instant::EPOCH)[0], 1);
        let mut bad = b;
        bad[20] ^= 4;
        assert_eq!(Telemetry::decode(&bad), Err(TlmError::BadCrc));
        assert_eq!(
            Telemetry::decode(&b[1..]),
            Err(TlmError::Length(TLM_PACKET_LEN - 1))
        );
    }
}
