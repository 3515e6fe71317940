//! Time as integer nanoseconds: [`Instant`]s on a clock and the [`Duration`]s between them, and
//! the clocks the scheduler runs against.
//!
//! An instant minus an instant is not an operator: the interval may be negative (a vision packet
//! stamped after the cycle that reads it, a clock that was set back), so it is either checked
//! ([`Instant::checked_duration_since`]) or signed ([`Instant::seconds_since`]), never silently
//! zero.

use core::fmt;
use core::ops::{Add, AddAssign, Mul};

/// Nanoseconds per second.
const NS_PER_S: u64 = 1_000_000_000;

/// A point in time: nanoseconds since the clock's epoch.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct Instant(u64);

/// A non-negative length of time in nanoseconds.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct Duration(u64);

impl Instant {
    /// The clock's epoch.
    pub const EPOCH: Instant = Instant(0);

    /// The instant `ns` nanoseconds after the epoch.
    pub const fn from_nanos(ns: u64) -> Self {
        Instant(ns)
    }

    /// The instant `d` after the epoch.
    pub const fn after_epoch(d: Duration) -> Self {
        Instant(d.0)
    }

    /// Nanoseconds since the epoch.
    pub const fn as_nanos(self) -> u64 {
        self.0
    }

    /// Time since the epoch.
    pub const fn since_epoch(self) -> Duration {
        Duration(self.0)
    }

    /// Seconds since the epoch (s).
    pub fn as_secs_f64(self) -> f64 {
        self.0 as f64 * 1e-9
    }

    /// The duration from `earlier` to `self`; `None` if `earlier` is later than `self`.
    pub const fn checked_duration_since(self, earlier: Instant) -> Option<Duration> {
        match self.0.checked_sub(earlier.0) {
            Some(d) => Some(Duration(d)),
            None => None,
        }
    }

    /// Signed seconds from `earlier` to `self` (s): negative when `earlier` is later. Exact to
    /// the nanosecond for intervals under 104 days (2⁵³ ns).
    pub fn seconds_since(self, earlier: Instant) -> f64 {
        if self.0 >= earlier.0 {
            (self.0 - earlier.0) as f64 * 1e-9
        } else {
            -((earlier.0 - self.0) as f64 * 1e-9)
        }
    }

    /// `self + d`, or `None` past the end of the clock (584 years after the epoch).
    pub const fn checked_add(self, d: Duration) -> Option<Instant> {
        match self.0.checked_add(d.0) {
            Some(t) => Some(Instant(t)),
            None => None,
        }
    }

    /// `self − d`, or `None` before the epoch.
    pub const fn checked_sub(self, d: Duration) -> Option<Instant> {
        match self.0.checked_sub(d.0) {
            Some(t) => Some(Instant(t)),
            None => None,
        }
    }
}

impl Duration {
    /// No time.
    pub const ZERO: Duration = Duration(0);
    /// The longest duration there is.
    pub const MAX: Duration = Duration(u64::MAX);

    /// From nanoseconds.
    pub const fn from_nanos(ns: u64) -> Self {
        Duration(ns)
    }

    /// From whole microseconds (saturating).
    pub const fn from_micros(us: u64) -> Self {
        Duration(us.saturating_mul(1_000))
    }

    /// From whole milliseconds (saturating).
    pub const fn from_millis(ms: u64) -> Self {
        Duration(ms.saturating_mul(1_000_000))
    }

    /// From whole seconds (saturating).
    pub const fn from_secs(s: u64) -> Self {
        Duration(s.saturating_mul(NS_PER_S))
    }

    /// From seconds (s), rounded to the nearest nanosecond; `None` if negative, not finite or
    /// beyond [`Duration::MAX`].
    pub fn from_secs_f64(s: f64) -> Option<Self> {
        let ns = s * 1e9;
        // 2⁶⁴ as f64 is exact; anything at or above it does not fit.
        if !(0.0..18_446_744_073_709_551_616.0).contains(&ns) {
            return None;
        }
        Some(Duration(libm::round(ns) as u64))
    }

    /// The period of a rate in hertz, rounded down to a nanosecond; `None` for zero.
    pub const fn period_of_hz(hz: u64) -> Option<Self> {
        match NS_PER_S.checked_div(hz) {
            Some(ns) => Some(Duration(ns)),
            None => None,
        }
    }

    /// Nanoseconds.
    pub const fn as_nanos(self) -> u64 {
        self.0
    }

    /// Seconds as `f64` (s).
    pub fn as_secs_f64(self) -> f64 {
        self.0 as f64 * 1e-9
    }

    /// `self − rhs`, or `None` if `rhs` is longer.
    pub const fn checked_sub(self, rhs: Duration) -> Option<Duration> {
        match self.0.checked_sub(rhs.0) {
            Some(d) => Some(Duration(d)),
            None => None,
        }
    }

    /// `self / n` rounded down; `None` for `n = 0`.
    pub const fn checked_div(self, n: u64) -> Option<Duration> {
        match self.0.checked_div(n) {
            Some(d) => Some(Duration(d)),
            None => None,
        }
    }
}

/// Adding a duration saturates at the end of the clock, 584 years after its epoch: no run
/// reaches it, and a flight loop must not panic if a corrupt input asks for it.
impl Add<Duration> for Instant {
    type Output = Instant;
    fn add(self, rhs: Duration) -> Instant {
        Instant(self.0.saturating_add(rhs.0))
    }
}

impl AddAssign<Duration> for Instant {
    fn add_assign(&mut self, rhs: Duration) {
        *self = *self + rhs;
    }
}

/// Saturating, as for instants.
impl Add for Duration {
    type Output = Duration;
    fn add(self, rhs: Duration) -> Duration {
        Duration(self.0.saturating_add(rhs.0))
    }
}

impl AddAssign for Duration {
    fn add_assign(&mut self, rhs: Duration) {
        *self = *self + rhs;
    }
}

/// Saturating multiple.
impl Mul<u64> for Duration {
    type Output = Duration;
    fn mul(self, rhs: u64) -> Duration {
        Duration(self.0.saturating_mul(rhs))
    }
}

impl fmt::Display for Instant {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}.{:09} s", self.0 / NS_PER_S, self.0 % NS_PER_S)
    }
}

impl fmt::Display for Duration {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}.{:09} s", self.0 / NS_PER_S, self.0 % NS_PER_S)
    }
}

/// A monotonic time source.
pub trait Clock {
    /// The current instant.
    fn now(&self) -> Instant;
}

/// A clock that only moves when the simulator advances it: lockstep, deterministic runs.
#[derive(Clone, Copy, Debug, Default)]
pub struct LockstepClock {
    now: Instant,
}

impl LockstepClock {
    /// A clock standing at `start`.
    pub const fn new(start: Instant) -> Self {
        Self { now: start }
    }

    /// Move time forward by `dt`.
    pub fn advance(&mut self, dt: Duration) {
        self.now += dt;
    }

    /// Set the time; it never goes backward.
    pub fn set(&mut self, t: Instant) {
        if t > self.now {
            self.now = t;
        }
    }
}

impl Clock for LockstepClock {
    fn now(&self) -> Instant {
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

    /// Sleeps until the absolute instant `t` of this clock (returns at once if it has passed).
    /// Sleeping to absolute instants, rather than for durations, keeps a periodic loop from
    /// drifting by the loop's own execution time.
    pub fn sleep_until(&self, t: Instant) {
        if let Some(d) = t.checked_duration_since(self.now()) {
            std::thread::sleep(std::time::Duration::from_nanos(d.as_nanos()));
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
    fn now(&self) -> Instant {
        Instant(u64::try_from(self.epoch.elapsed().as_nanos()).unwrap_or(u64::MAX))
    }
}

#[cfg(test)]
mod tests;
