//! The command dictionary: each command's opcode, name, PUS service and subtype, owner, the
//! modes it may run in, and its arguments.

use super::*;

commands! {
    /// Does nothing; checks the link.
    NoOp = 0x01, "noop", pus: (17, 1), owner: Housekeeping, modes: ModeSet::ALL, {};
    /// Requests a mode; the transition's guard is checked when it is executed.
    SetMode = 0x02, "set_mode", pus: (8, 1), owner: Modes, modes: ModeSet::ALL, {
        /// The mode to go to.
        mode: Mode = ArgKind::Mode, "";
    };
    /// Sets a parameter, within its bounds.
    SetParam = 0x03, "set_param", pus: (20, 3), owner: Parameters, modes: ModeSet::ALL, {
        /// The parameter.
        param: ParamId = ArgKind::Param, "";
        /// The new value, in the parameter's unit.
        value: f64 = ArgKind::f32(Range::OfParam), "";
    };
    /// Sets the station-keeping point (table frame).
    SetStationPoint = 0x04, "set_station_point", pus: (8, 1), owner: Gnc, modes: ModeSet::of(&[Mode::Idle, Mode::StationKeep]), {
        /// x from the table's centre.
        x: f64 = ArgKind::f32(Range::symmetric(STATION_LIMIT_M)), "m";
        /// y from the table's centre.
        y: f64 = ArgKind::f32(Range::symmetric(STATION_LIMIT_M)), "m";
        /// Heading.
        theta: f64 = ArgKind::i16(THETA_RAD_PER_COUNT, Range::symmetric(core::f64::consts::PI)), "rad";
    };
    /// Extends or retracts a gripper's plunger. Not in Safe (the grippers stay retracted), not
    /// while carrying (go through Release).
    Gripper = 0x05, "gripper", pus: (8, 1), owner: Grippers, modes: ModeSet::of(&[Mode::Idle, Mode::Capture, Mode::Release]), {
        /// The gripper (its arm's index).
        index: u8 = ArgKind::Index { count: GRIPPER_COUNT as u8 }, "";
        /// Extend (`true`) or retract the plunger.
        extend: bool = ArgKind::Flag, "";
    };
    /// Sets the squeeze on the object carried in TwoArmCarry.
    SetSqueeze = 0x06, "set_squeeze", pus: (8, 1), owner: Gnc, modes: ModeSet::of(&[Mode::TwoArmCarry]), {
        /// Internal force between the grasps, compressive positive.
        force: f64 = ArgKind::f32(Range::UpToParam { min: 0.0, max: ParamId::SqueezeMax }), "N";
    };
    /// Clears latched faults.
    ClearFaults = 0x07, "clear_faults", pus: (8, 1), owner: Fdir, modes: ModeSet::of(&[Mode::Safe, Mode::Idle]), {};
    /// Resets the scheduler's statistics.
    ResetStats = 0x08, "reset_stats", pus: (8, 1), owner: Scheduler, modes: ModeSet::ALL, {};
    /// Starts generating a housekeeping structure (PUS 3,5).
    HkEnable = 0x0A, "hk_enable", pus: (3, 5), owner: Housekeeping, modes: ModeSet::ALL, {
        /// The housekeeping structure, by its number.
        structure: u8 = ArgKind::Index { count: crate::dict::hk::HK_COUNT as u8 }, "";
    };
    /// Stops generating a housekeeping structure (PUS 3,6).
    HkDisable = 0x0B, "hk_disable", pus: (3, 6), owner: Housekeeping, modes: ModeSet::ALL, {
        /// The housekeeping structure, by its number.
        structure: u8 = ArgKind::Index { count: crate::dict::hk::HK_COUNT as u8 }, "";
    };
    /// Sets a housekeeping structure's collection interval (PUS 3,31), in whole slow cycles.
    HkInterval = 0x0C, "hk_interval", pus: (3, 31), owner: Housekeeping, modes: ModeSet::ALL, {
        /// The housekeeping structure, by its number.
        structure: u8 = ArgKind::Index { count: crate::dict::hk::HK_COUNT as u8 }, "";
        /// Time between two reports.
        interval: f64 = ArgKind::u16(HK_INTERVAL_S_PER_COUNT, Range::Fixed { min: 0.1, max: 60.0 }), "s";
    };
    /// Reports a parameter's value (PUS 20,1; the answer is a 20,2).
    ReportParam = 0x0D, "report_param", pus: (20, 1), owner: Housekeeping, modes: ModeSet::ALL, {
        /// The parameter.
        param: ParamId = ArgKind::Param, "";
    };
    /// Sets the time reports' rate (PUS 9,1): a CUC time report (9,2) every 2ⁿ slow cycles,
    /// the first in the cycle it executes.
    TimeReportRate = 0x0E, "time_report_rate", pus: (9, 1), owner: Housekeeping, modes: ModeSet::ALL, {
        /// The rate exponent n (0 to 15).
        exponent: u8 = ArgKind::Index { count: crate::dict::capacity::TIME_RATE_MAX + 1 }, "";
    };
    /// Moves the object held in TwoArmCarry by (dx, dy, dθ) from where it is now, in the base
    /// frame, on a minimum-jerk path.
    MoveObject = 0x09, "move_object", pus: (8, 1), owner: Gnc, modes: ModeSet::of(&[Mode::TwoArmCarry]), {
        /// Along the base's x axis.
        dx: f64 = ArgKind::i16(OBJECT_MOVE_M_PER_COUNT, Range::symmetric(OBJECT_MOVE_MAX_M)), "m";
        /// Along the base's y axis.
        dy: f64 = ArgKind::i16(OBJECT_MOVE_M_PER_COUNT, Range::symmetric(OBJECT_MOVE_MAX_M)), "m";
        /// Rotation of the object.
        dtheta: f64 = ArgKind::i16(THETA_RAD_PER_COUNT, Range::symmetric(OBJECT_MOVE_MAX_RAD)), "rad";
        /// Time the path takes.
        duration: f64 = ArgKind::u16(
            OBJECT_MOVE_S_PER_COUNT,
            Range::Fixed { min: OBJECT_MOVE_MIN_S, max: OBJECT_MOVE_MAX_S },
        ), "s";
    };
}
