//! The housekeeping dictionary: the structures of telemetry points reported together (PUS 3).

use crate::dict::tlm::Point;

/// One housekeeping structure: points collected together at one interval.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct HkStructure {
    /// Structure ID.
    pub sid: u8,
    /// Name, as the ground writes it.
    pub name: &'static str,
    /// Its points, in report order.
    pub points: &'static [Point],
    /// Default collection interval (slow cycles of 0.1 s).
    pub interval: u16,
    /// Generated from start.
    pub enabled: bool,
}

impl HkStructure {
    /// Bytes of its report's source data.
    pub const fn data_len(&self) -> usize {
        let (mut n, mut rest) = (1, self.points);
        while let [first, tail @ ..] = rest {
            n += first.spec().kind.width();
            rest = tail;
        }
        n
    }
}

/// The housekeeping structures, by structure ID. Default intervals keep every one at or below
/// 10 Hz.
pub const HK_STRUCTURES: &[HkStructure] = &[
    HkStructure {
        sid: 0,
        name: "control",
        points: &[
            Point::Tick,
            Point::Valves,
            Point::DemandFx,
            Point::DemandFy,
            Point::DemandTz,
            Point::ThrustFx,
            Point::ThrustFy,
            Point::ThrustTz,
            Point::Torque0,
            Point::Torque1,
            Point::Torque2,
            Point::Torque3,
        ],
        interval: 1,
        enabled: true,
    },
    HkStructure {
        sid: 1,
        name: "status",
        points: &[
            Point::Mode,
            Point::GasUsed,
            Point::TankPressure,
            Point::Battery,
            Point::GrippersEngaged,
            Point::CmdAccepted,
            Point::CmdRejected,
            Point::EventsDropped,
            Point::TmDropped,
            Point::FdirTripped,
        ],
        interval: 2,
        enabled: true,
    },
    HkStructure {
        sid: 2,
        name: "timing",
        points: &[
            Point::FastMaxExec,
            Point::FastLastExec,
            Point::MediumMaxExec,
            Point::SlowMaxExec,
            Point::HealthMaxExec,
            Point::Slips,
            Point::Overruns,
        ],
        interval: 10,
        enabled: true,
    },
    HkStructure {
        sid: 3,
        name: "estimate",
        points: &[
            Point::FastTick,
            Point::EstX,
            Point::EstY,
            Point::EstTheta,
            Point::EstVx,
            Point::EstVy,
            Point::EstOmega,
        ],
        interval: 1,
        enabled: true,
    },
    HkStructure {
        sid: 4,
        name: "references",
        points: &[
            Point::FastTick,
            Point::RefFlags,
            Point::TipRef0X,
            Point::TipRef0Y,
            Point::TipRef1X,
            Point::TipRef1Y,
            Point::BaseRefX,
            Point::BaseRefY,
            Point::BaseRefTheta,
            Point::ObjectRefX,
            Point::ObjectRefY,
            Point::ObjectRefTheta,
        ],
        interval: 1,
        enabled: true,
    },
    HkStructure {
        sid: SPACE_LINK_SID,
        name: "space_link",
        points: &crate::dict::tlm::SPACE_LINK_POINTS,
        interval: 10,
        // Off over bare packets: on from the first tick that carries frames.
        enabled: false,
    },
    HkStructure {
        sid: LAB_LINK_SID,
        name: "lab_link",
        points: &crate::dict::tlm::LAB_LINK_POINTS,
        interval: 10,
        // Off while the link is clean, so that a run nobody attacks downlinks what it always
        // did: on from the first message dropped.
        enabled: false,
    },
];
/// The structure of the space link's counts, generated once the link carries frames.
pub const SPACE_LINK_SID: u8 = 5;
/// The structure of the laboratory link's refusals, generated from the first one.
pub const LAB_LINK_SID: u8 = 6;
/// Number of housekeeping structures.
pub const HK_COUNT: usize = HK_STRUCTURES.len();
