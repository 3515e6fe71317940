//! The operating modes' ids, sets of modes and the reasons a transition is refused: what the
//! commands, events and packets name; the state machine is the modes component.

/// An operating mode. The discriminant is its number on the link.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
#[repr(u8)]
pub enum Mode {
    /// Valves shut, arms limp.
    Safe = 0,
    /// Valves shut, arms holding.
    Idle = 1,
    /// Base pose held by the thrusters.
    StationKeep = 2,
    /// Large base or centre-of-mass slew.
    Slew = 3,
    /// Free-floating base; both tips track trajectories.
    EndpointTrack = 4,
    /// Intercept and grasp a drifting target.
    Capture = 5,
    /// Closed-chain carry of a grasped object.
    TwoArmCarry = 6,
    /// Let go of the object.
    Release = 7,
}

impl Mode {
    /// Every mode, in discriminant order.
    pub const ALL: [Mode; 8] = [
        Mode::Safe,
        Mode::Idle,
        Mode::StationKeep,
        Mode::Slew,
        Mode::EndpointTrack,
        Mode::Capture,
        Mode::TwoArmCarry,
        Mode::Release,
    ];

    /// The mode for its link number.
    #[allow(
        clippy::indexing_slicing,
        reason = "checked against the table's length just above"
    )]
    pub const fn from_u8(v: u8) -> Option<Mode> {
        if (v as usize) < Self::ALL.len() {
            Some(Self::ALL[v as usize])
        } else {
            None
        }
    }

    /// Whether the thrusters may fire in this mode.
    pub const fn thrusters_enabled(self) -> bool {
        matches!(
            self,
            Mode::StationKeep | Mode::Slew | Mode::Capture | Mode::TwoArmCarry | Mode::Release
        )
    }

    /// Whether the arm motors are powered in this mode (everything but Safe).
    pub const fn arms_powered(self) -> bool {
        !matches!(self, Mode::Safe)
    }

    /// Whether the mode needs a healthy estimator.
    pub const fn needs_estimator(self) -> bool {
        !matches!(self, Mode::Safe | Mode::Idle)
    }

    /// Every mode's name, in discriminant order: what the ground writes (`station_keep`).
    pub const NAMES: [&'static str; 8] = [
        "safe",
        "idle",
        "station_keep",
        "slew",
        "endpoint_track",
        "capture",
        "two_arm_carry",
        "release",
    ];

    /// Its name (`two_arm_carry`).
    #[allow(
        clippy::indexing_slicing,
        reason = "indexed by its own discriminant, in bounds by construction"
    )]
    pub const fn name(self) -> &'static str {
        Self::NAMES[self as usize]
    }

    /// The mode called `name`.
    pub fn from_name(name: &str) -> Option<Mode> {
        Self::ALL.iter().copied().find(|m| m.name() == name)
    }
}

impl core::fmt::Display for Mode {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(self.name())
    }
}

/// A set of modes (one bit per mode number): where a command is allowed.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct ModeSet(u8);

impl ModeSet {
    /// Every mode.
    pub const ALL: ModeSet = ModeSet(u8::MAX);

    /// The set of `modes`.
    pub const fn of(modes: &[Mode]) -> ModeSet {
        let (mut bits, mut rest) = (0u8, modes);
        while let [first, tail @ ..] = rest {
            bits |= 1 << *first as u8;
            rest = tail;
        }
        ModeSet(bits)
    }

    /// Whether `m` is in the set.
    pub const fn contains(self, m: Mode) -> bool {
        self.0 & (1 << m as u8) != 0
    }

    /// The modes in the set, in discriminant order.
    pub fn iter(self) -> impl Iterator<Item = Mode> {
        Mode::ALL.into_iter().filter(move |m| self.contains(*m))
    }
}

/// Why a transition was refused.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[repr(u8)]
pub enum ModeReject {
    /// Already in the requested mode.
    AlreadyInMode = 1,
    /// No transition between these two modes exists.
    NotReachable = 2,
    /// A fault is latched: clear it first.
    FaultLatched = 3,
    /// The estimator is not healthy.
    EstimatorUnhealthy = 4,
    /// Gas is low.
    GasLow = 5,
    /// The target is not tracked.
    TargetNotTracked = 6,
    /// Both grippers must be engaged.
    GrippersNotEngaged = 7,
    /// An object is still held: release it first.
    ObjectHeld = 8,
}

impl ModeReject {
    /// The reason for its downlink code.
    pub const fn from_u8(v: u8) -> Option<ModeReject> {
        use ModeReject::*;
        Some(match v {
            1 => AlreadyInMode,
            2 => NotReachable,
            3 => FaultLatched,
            4 => EstimatorUnhealthy,
            5 => GasLow,
            6 => TargetNotTracked,
            7 => GrippersNotEngaged,
            8 => ObjectHeld,
            _ => return None,
        })
    }
}

impl core::fmt::Display for ModeReject {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(match self {
            ModeReject::AlreadyInMode => "the robot is already in that mode",
            ModeReject::NotReachable => "no transition leads from the current mode to that one",
            ModeReject::FaultLatched => "a fault is latched: clear it first",
            ModeReject::EstimatorUnhealthy => "the estimator is not healthy",
            ModeReject::GasLow => "gas is low",
            ModeReject::TargetNotTracked => "the target is not tracked",
            ModeReject::GrippersNotEngaged => "both grippers must be engaged",
            ModeReject::ObjectHeld => "an object is still held: release it first",
        })
    }
}

impl core::error::Error for ModeReject {}
