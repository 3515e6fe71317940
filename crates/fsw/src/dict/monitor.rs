//! The FDIR monitors' ids: what the events and the commands name a monitor by.

/// The monitors, by index in [`Fdir`]'s masks.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
#[repr(u8)]
pub enum MonitorId {
    /// Joint-limit approach.
    JointLimit = 0,
    /// Persistent torque saturation.
    TorqueSaturation = 1,
    /// Estimator divergence.
    EstimatorDivergence = 2,
    /// Vision loss timeout.
    VisionLoss = 3,
    /// Gas low.
    GasLow = 4,
    /// Thruster anomaly.
    ThrusterAnomaly = 5,
    /// Persistent cycle slips.
    CycleSlips = 6,
    /// Battery brown-out.
    BatteryLow = 7,
    /// A joint's RVDT stuck.
    RvdtStuck = 8,
    /// No fresh sensor frame from the I/O link.
    LinkLoss = 9,
    /// A jet giving part of its thrust.
    ThrusterWeak = 10,
    /// A motor giving no torque (a dead amplifier).
    MotorDead = 11,
}

/// Number of monitors.
pub const MONITOR_COUNT: usize = 12;

impl MonitorId {
    /// Every monitor, in index order.
    pub const ALL: [MonitorId; MONITOR_COUNT] = [
        MonitorId::JointLimit,
        MonitorId::TorqueSaturation,
        MonitorId::EstimatorDivergence,
        MonitorId::VisionLoss,
        MonitorId::GasLow,
        MonitorId::ThrusterAnomaly,
        MonitorId::CycleSlips,
        MonitorId::BatteryLow,
        MonitorId::RvdtStuck,
        MonitorId::LinkLoss,
        MonitorId::ThrusterWeak,
        MonitorId::MotorDead,
    ];

    /// The monitor for its index.
    #[allow(
        clippy::indexing_slicing,
        reason = "checked against the table's length just above"
    )]
    pub const fn from_u8(v: u8) -> Option<MonitorId> {
        if (v as usize) < MONITOR_COUNT {
            Some(Self::ALL[v as usize])
        } else {
            None
        }
    }

    /// Its name (`vision_loss`).
    pub const fn name(self) -> &'static str {
        match self {
            MonitorId::JointLimit => "joint_limit",
            MonitorId::TorqueSaturation => "torque_saturation",
            MonitorId::EstimatorDivergence => "estimator_divergence",
            MonitorId::VisionLoss => "vision_loss",
            MonitorId::GasLow => "gas_low",
            MonitorId::ThrusterAnomaly => "thruster_anomaly",
            MonitorId::CycleSlips => "cycle_slips",
            MonitorId::BatteryLow => "battery_low",
            MonitorId::RvdtStuck => "rvdt_stuck",
            MonitorId::LinkLoss => "link_loss",
            MonitorId::ThrusterWeak => "thruster_weak",
            MonitorId::MotorDead => "motor_dead",
        }
    }
}

impl core::fmt::Display for MonitorId {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(self.name())
    }
}
