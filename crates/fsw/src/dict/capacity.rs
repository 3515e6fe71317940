//! Capacities that more than one layer sizes its queues by.

/// Uplink packets held between slow cycles.
pub const UPLINK_QUEUE: usize = 8;

/// Activities the time-based schedule (PUS 11) holds.
pub const SCHEDULE_CAPACITY: usize = 32;

/// The largest time report rate exponent (PUS 9): a report every 2¹⁵ slow cycles (55 min at
/// 10 Hz), what the housekeeping's cycle count holds; the `time_report_rate` command's bound.
pub const TIME_RATE_MAX: u8 = 15;
