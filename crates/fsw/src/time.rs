//! Time as integer nanoseconds, and the clocks the scheduler runs against.

use core::ops::{Add, AddAssign, Sub};

/// A duration in integer nanoseconds.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct Nanos(pub u64);

impl Nanos {
    /// Zero duration.
    pub const ZERO: Nanos = Nanos(0);

    /// From whole microseconds.
    pub const fn from_micros(us: u64) -> Self {
        Nanos(us * 1_000)
    }

    /// From whole milliseconds.
    pub const fn from_millis(ms: u64) -> Self {
        Nanos(ms * 1_000_000)
    }

    /// From whole seconds.
    pub const fn from_secs(s: u64) -> Self {
        Nanos(s * 1_000_000_000)
    }

    /// The period of a rate in hertz, rounded down to a nanosecond; `None` for zero.
    pub const fn period_of_hz(hz: u64) -> Option<Self> {
        match 1_000_000_000u64.checked_div(hz) {
            Some(ns) => Some(Nanos(ns)),
            None => None,
        }
    }

    /// Seconds as `f64` (s).
    pub fn as_secs_f64(self) -> f64 {
        self.0 as f64 * 1e-9
    }

    /// Difference that stops at zero instead of wrapping.
    pub const fn saturating_sub(self, rhs: Nanos) -> Nanos {
        Nanos(self.0.saturating_sub(rhs.0))
    }
}

impl Add for Nanos {
    type Output = Nanos;
    fn add(self, rhs: Nanos) -> Nanos {
        Nanos(self.0.saturating_add(rhs.0))
    }
}

impl AddAssign for Nanos {
    fn add_assign(&mut self, rhs: Nanos) {
        *self = *self + rhs;
    }
}

impl Sub for Nanos {
    type Output = Nanos;
    fn sub(self, rhs: Nanos) -> Nanos {
        self.saturating_sub(rhs)
    }
}

/// A monotonic time source. Instants are nanoseconds since the clock's own epoch.
pub trait Clock {
    /// The current instant.
    fn now(&self) -> Nanos;
}

/// A clock that only moves when the simulator advances it: lockstep, deterministic runs.
#[derive(Clone, Copy, Debug, Default)]
pub struct LockstepClock {
    now: Nanos,
}

impl LockstepClock {
    /// A clock standing at `start`.
    pub const fn new(start: Nanos) -> Self {
        Self { now: start }
    }

    /// Move time forward by `dt`.
    pub fn advance(&mut self, dt: Nanos) {
        self.now += dt;
    }

    /// Set the time; it never goes backward.
    pub fn set(&mut self, t: Nanos) {
        if t > self.now {
            self.now = t;
        }
    }
}

impl Clock for LockstepClock {
    fn now(&self) -> Nanos {
        self.now
    }
}

/// The host's monotonic clock, for runs paced by the wall.
#[cfg(feature = "std")]
#[derive(Clone, Copy, Debug)]
pub struct WallClock {
    epoch: std::time::Instant,
}

#[cfg(feature = "std")]
impl WallClock {
    /// A clock whose epoch is now.
    pub fn new() -> Self {
        Self {
            epoch: std::time::Instant::now(),
        }
    }
}

#[cfg(feature = "std")]
impl WallClock {
    /// Sleeps until the absolute instant `t` of this clock (returns at once if it has passed).
    /// Sleeping to absolute instants, rather than for durations, keeps a periodic loop from
    /// drifting by the loop's own execution time.
    pub fn sleep_until(&self, t: Nanos) {
        let now = self.now();
        if t > now {
            std::thread::sleep(std::time::Duration::from_nanos((t - now).0));
        }
    }
}

#[cfg(feature = "std")]
impl Default for WallClock {
    fn default() -> Self {
        Self::new()
    }
}

#[cfg(feature = "std")]
impl Clock for WallClock {
    fn now(&self) -> Nanos {
        Nanos(self.epoch.elapsed().as_nanos() as u64)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lockstep_clock_moves_only_forward() {
        let mut c = LockstepClock::new(Nanos::from_millis(5));
        c.advance(Nanos::from_micros(250));
        assert_eq!(c.now(), Nanos(5_250_000));
        c.set(Nanos::from_millis(1));
        assert_eq!(c.now(), Nanos(5_250_000));
        assert_eq!(Nanos::period_of_hz(250), Some(Nanos(4_000_000)));
        assert_eq!(Nanos::period_of_hz(0), None);
        assert_eq!(Nanos(3) - Nanos(5), Nanos::ZERO);
    }
}
