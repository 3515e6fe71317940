//! Telemetry points: the point dictionary and the points' current values.
//!
//! Every point is one entry of the table in `points!` below: its doc comment, name, SI unit
//! and downlink type. The table generates [`Point`] and [`POINTS`] (the dictionary the ground
//! reads: name, unit, type, description). Points travel in the housekeeping structures of
//! the PUS protocol, each most significant octet first in its [`PointType`].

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

    pub(crate) fn put(self, v: f64, out: &mut [u8]) {
        // `as` saturates and takes NaN to 0, which is what a count on the downlink wants.
        let b: [u8; 4] = match self {
            PointType::F32 => (v as f32).to_be_bytes(),
            PointType::U32 => (v as u32).to_be_bytes(),
            PointType::U8 => [v as u8, 0, 0, 0],
        };
        for (o, x) in out.iter_mut().zip(b.iter().take(self.width())) {
            *o = *x;
        }
    }

    pub(crate) fn get(self, b: &[u8]) -> f64 {
        let at = |i: usize| b.get(i).copied().unwrap_or(0);
        let four = [at(0), at(1), at(2), at(3)];
        match self {
            PointType::F32 => f64::from(f32::from_be_bytes(four)),
            PointType::U32 => f64::from(u32::from_be_bytes(four)),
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
        pub const POINTS: &[PointSpec] = &[$( PointSpec {
            point: Point::$name,
            name: $text,
            unit: $unit,
            kind: PointType::$kind,
            description: concat!($($doc),*),
        }, )*];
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
    /// Telemetry reports dropped from a full downlink queue (count).
    TmDropped, "tm_dropped", "1", U32;
    /// Base tick of the fast cycle the estimate and references are from (count).
    FastTick, "fast_tick", "1", U32;
    /// Estimated base position x (m, table frame).
    EstX, "est_x", "m", F32;
    /// Estimated base position y (m, table frame).
    EstY, "est_y", "m", F32;
    /// Estimated base heading (rad).
    EstTheta, "est_theta", "rad", F32;
    /// Estimated base velocity x (m/s).
    EstVx, "est_vx", "m/s", F32;
    /// Estimated base velocity y (m/s).
    EstVy, "est_vy", "m/s", F32;
    /// Estimated base angular rate (rad/s).
    EstOmega, "est_omega", "rad/s", F32;
    /// References flown this cycle (bit mask): 1 the tips, 2 the base, 4 the base's reference is for the system centre of mass, 8 the carried object.
    RefFlags, "ref_flags", "1", U8;
    /// Tip reference, arm 0, x (m, table frame).
    TipRef0X, "tip_ref0_x", "m", F32;
    /// Tip reference, arm 0, y (m, table frame).
    TipRef0Y, "tip_ref0_y", "m", F32;
    /// Tip reference, arm 1, x (m, table frame).
    TipRef1X, "tip_ref1_x", "m", F32;
    /// Tip reference, arm 1, y (m, table frame).
    TipRef1Y, "tip_ref1_y", "m", F32;
    /// Base reference x (m, table frame): the base origin or the centre of mass (`ref_flags`).
    BaseRefX, "base_ref_x", "m", F32;
    /// Base reference y (m, table frame).
    BaseRefY, "base_ref_y", "m", F32;
    /// Base reference heading (rad).
    BaseRefTheta, "base_ref_theta", "rad", F32;
    /// Carried object's reference x (m, table frame).
    ObjectRefX, "object_ref_x", "m", F32;
    /// Carried object's reference y (m, table frame).
    ObjectRefY, "object_ref_y", "m", F32;
    /// Carried object's reference heading (rad).
    ObjectRefTheta, "object_ref_theta", "rad", F32;
    /// Medium group: longest execution time (s).
    MediumMaxExec, "medium_max_exec", "s", F32;
    /// Slow group: longest execution time (s).
    SlowMaxExec, "slow_max_exec", "s", F32;
    /// Health group: longest execution time (s).
    HealthMaxExec, "health_max_exec", "s", F32;
    /// Space link: TC transfer frames received on board (count).
    SlTcFrames, "sl_tc_frames", "1", U32;
    /// Space link: telecommands FARM-1 took from the frames (count).
    SlTcAccepted, "sl_tc_accepted", "1", U32;
    /// Space link: frames refused before SDLS for their length, CRC or header (count).
    SlBadFrame, "sl_bad_frame", "1", U32;
    /// Space link: frames refused by SDLS for their MAC or security parameter index: forged, or damaged past the CRC (count).
    SlBadAuth, "sl_bad_auth", "1", U32;
    /// Space link: frames refused by SDLS as replays or outside the anti-replay window (count).
    SlReplayed, "sl_replayed", "1", U32;
    /// Space link: authentic frames FARM-1 discarded (out of sequence, in lockout) (count).
    SlFarmDiscarded, "sl_farm_discarded", "1", U32;
    /// Space link: FARM-1's entries into lockout (count).
    SlLockouts, "sl_lockouts", "1", U32;
    /// Space link: TM transfer frames sent, idle frames included (count).
    SlTmFrames, "sl_tm_frames", "1", U32;
    /// Laboratory link: messages the flight computer dropped in this run for failing a check (MAC, session, counter, stamp, layout) or arriving out of turn (count).
    LlDropped, "ll_dropped", "1", U32;
    /// Laboratory link: sensor frames refused in this run, unreadable or numbered past the window of lost frames (count).
    LlFramesRefused, "ll_frames_refused", "1", U32;
    /// Laboratory link: configurations from a second peer refused busy while a run was served (count).
    LlBusy, "ll_busy", "1", U32;
}

/// The space link's points, in the order the flight computer's link end reports them
/// (`FlightSoftware::space_link_counts` in the executive).
pub const SPACE_LINK_POINTS: [Point; 8] = [
    Point::SlTcFrames,
    Point::SlTcAccepted,
    Point::SlBadFrame,
    Point::SlBadAuth,
    Point::SlReplayed,
    Point::SlFarmDiscarded,
    Point::SlLockouts,
    Point::SlTmFrames,
];

/// The laboratory link's points, in the order the flight computer's node reports them
/// (`FlightSoftware::lab_link_counts` in the executive).
pub const LAB_LINK_POINTS: [Point; 3] = [Point::LlDropped, Point::LlFramesRefused, Point::LlBusy];

/// Bits of [`Point::RefFlags`].
pub mod ref_flags {
    /// The tips' references are flown.
    pub const TIPS: u8 = 1;
    /// A base reference is flown.
    pub const BASE: u8 = 2;
    /// The base reference is for the system centre of mass (else the base origin).
    pub const BASE_AT_COM: u8 = 4;
    /// The carried object's reference is flown.
    pub const OBJECT: u8 = 8;
}

/// Number of points.
pub const POINT_COUNT: usize = POINTS.len();
impl Point {
    /// Its dictionary entry.
    #[allow(
        clippy::indexing_slicing,
        reason = "indexed by its own discriminant, in bounds by construction"
    )]
    pub const fn spec(self) -> &'static PointSpec {
        // POINTS is in discriminant order (checked by a test).
        &POINTS[self as usize]
    }

    /// The point called `name`.
    pub fn from_name(name: &str) -> Option<Point> {
        POINTS.iter().find(|p| p.name == name).map(|p| p.point)
    }
}

/// The current value of every point (in its unit, as its type will carry it).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Telemetry {
    values: [f64; POINT_COUNT],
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
        }
    }

    /// Sets a point (in its unit), narrowed to its downlink type.
    #[allow(
        clippy::indexing_slicing,
        reason = "indexed by its own discriminant, in bounds by construction"
    )]
    pub fn set(&mut self, p: Point, v: f64) {
        let mut b = [0u8; 4];
        let kind = p.spec().kind;
        kind.put(v, &mut b);
        self.values[p as usize] = kind.get(&b);
    }

    /// A point's value, as the downlink carries it.
    #[allow(
        clippy::indexing_slicing,
        reason = "indexed by its own discriminant, in bounds by construction"
    )]
    pub fn get(&self, p: Point) -> f64 {
        self.values[p as usize]
    }
}

#[cfg(test)]
mod tests;
