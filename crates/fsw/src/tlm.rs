//! Telemetry points: a fixed table of named values with units, sampled into a fixed-size packet.
//!
//! # Packet layout ([`TLM_PACKET_LEN`] bytes, little-endian)
//!
//! | bytes | field |
//! |---|---|
//! | 0..4 | packet counter, u32 |
//! | 4..12 | flight time (ns), u64 |
//! | 12..12+4·N | the N points in [`Point`] order, f32 each |
//! | last 2 | CRC-16/CCITT-FALSE of everything before, big-endian |

use crate::cmd::crc16;
use crate::time::Instant;

macro_rules! points {
    ($( $(#[$m:meta])* $name:ident, $unit:expr; )*) => {
        /// A telemetry point. The discriminant is its index in the packet.
        #[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
        #[repr(u8)]
        pub enum Point {
            $( $(#[$m])* $name, )*
        }

        /// Every point with its name and SI unit, in packet order.
        pub const POINTS: &[(Point, &str, &str)] = &[
            $( (Point::$name, stringify!($name), $unit), )*
        ];
    };
}

points! {
    /// Current mode (its number).
    Mode, "1";
    /// Base tick index.
    Tick, "1";
    /// Fast group: longest execution time (s).
    FastMaxExec, "s";
    /// Fast group: last execution time (s).
    FastLastExec, "s";
    /// Cycle slips, all groups (count).
    Slips, "1";
    /// Overruns, all groups (count).
    Overruns, "1";
    /// Valve pattern of the current slot (bit mask).
    Valves, "1";
    /// Valve-seconds spent since start (s).
    GasUsed, "s";
    /// Commanded base force x (N).
    DemandFx, "N";
    /// Commanded base force y (N).
    DemandFy, "N";
    /// Commanded base torque (N·m).
    DemandTz, "N*m";
    /// Mean wrench the valves make this cycle, x (N).
    ThrustFx, "N";
    /// Mean wrench the valves make this cycle, y (N).
    ThrustFy, "N";
    /// Mean wrench the valves make this cycle, torque (N·m).
    ThrustTz, "N*m";
    /// Joint torque commands (N·m), arm 0 shoulder.
    Torque0, "N*m";
    /// Arm 0 elbow (N·m).
    Torque1, "N*m";
    /// Arm 1 shoulder (N·m).
    Torque2, "N*m";
    /// Arm 1 elbow (N·m).
    Torque3, "N*m";
    /// Tank pressure (Pa).
    TankPressure, "Pa";
    /// Battery voltage (V).
    Battery, "V";
    /// Grippers engaged (count).
    GrippersEngaged, "1";
    /// Commands accepted (count).
    CmdAccepted, "1";
    /// Commands rejected (count).
    CmdRejected, "1";
    /// Events dropped from a full queue (count).
    EventsDropped, "1";
    /// FDIR monitors tripped (bit mask).
    FdirTripped, "1";
}

/// Number of points.
pub const POINT_COUNT: usize = POINTS.len();
/// Length of a telemetry packet (bytes).
pub const TLM_PACKET_LEN: usize = 12 + 4 * POINT_COUNT + 2;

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

/// The current value of every point.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Telemetry {
    values: [f32; POINT_COUNT],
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

    /// Sets a point (in its unit).
    pub fn set(&mut self, p: Point, v: f64) {
        self.values[p as usize] = v as f32;
    }

    /// A point's value.
    pub fn get(&self, p: Point) -> f32 {
        self.values[p as usize]
    }

    /// Packs the points into a packet stamped `now`, and advances the packet counter.
    pub fn encode(&mut self, now: Instant) -> [u8; TLM_PACKET_LEN] {
        let mut b = [0u8; TLM_PACKET_LEN];
        b[0..4].copy_from_slice(&self.counter.to_le_bytes());
        b[4..12].copy_from_slice(&now.as_nanos().to_le_bytes());
        for (i, v) in self.values.iter().enumerate() {
            b[12 + 4 * i..16 + 4 * i].copy_from_slice(&v.to_le_bytes());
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
        for (i, v) in tl.values.iter_mut().enumerate() {
            let mut f = [0u8; 4];
            f.copy_from_slice(&bytes[12 + 4 * i..16 + 4 * i]);
            *v = f32::from_le_bytes(f);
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
    fn table_order_matches_discriminants() {
        for (i, (p, _, _)) in POINTS.iter().enumerate() {
            assert_eq!(*p as usize, i);
        }
    }

    #[test]
    fn packet_round_trip_and_crc() {
        let mut t = Telemetry::new();
        t.set(Point::Mode, 2.0);
        t.set(Point::TankPressure, 6.5e5);
        t.set(Point::FdirTripped, 5.0);
        let b = t.encode(Instant::from_nanos(1_234_000_000));
        let (c, time, back) = Telemetry::decode(&b).unwrap();
        assert_eq!((c, time), (0, Instant::from_nanos(1_234_000_000)));
        assert_eq!(back.get(Point::TankPressure), 6.5e5);
        assert_eq!(back.get(Point::Mode), 2.0);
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
