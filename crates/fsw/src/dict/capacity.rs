//! Capacities that more than one layer sizes its queues by.

/// Uplink packets held between slow cycles.
pub const UPLINK_QUEUE: usize = 8;

/// Activities the time-based schedule (PUS 11) holds.
pub const SCHEDULE_CAPACITY: usize = 32;
