//! Fixed-rate scheduler: a base tick divided into rate groups by divisor and offset.
//!
//! # Timing rules
//!
//! - The base tick runs at `base_hz` (1 kHz on the robot). Tick `k` starts at the absolute instant
//!   `t(k) = epoch + ⌊k · 10⁹ / base_hz⌋` ns, computed from integers every time and never by adding
//!   periods, so the error of any tick is below 1 ns and does not grow with `k`: rates never drift,
//!   even when the base period is not a whole number of nanoseconds.
//! - Rate group `g` with divisor `d` and offset `o` (ticks, `0 ≤ o < d`) is released on every tick
//!   with `k mod d = o`; its rate is `base_hz / d`.
//! - The slot of the release at tick `k` ends at the group's next release, `t(k + d)`: work that
//!   ends after that instant is an **overrun**. A release whose tick passed before the scheduler was
//!   polled (because earlier work ran long) is a **cycle slip**: it is counted, not run late; the
//!   scheduler resumes at the current tick, and the deadlines stay on the absolute grid.
//! - The schedule repeats every hyperperiod `H = lcm(d₁, …, dₙ)` ticks.
//!
//! # Driving it
//!
//! In lockstep the simulator sets its clock to [`Scheduler::next_release_time`] and calls
//! [`Scheduler::poll`]; against the wall a runner sleeps until that same absolute instant. Each due
//! group is bracketed by [`Scheduler::begin`] and [`Scheduler::end`] with the clock's readings, which
//! measure its execution time.

use crate::base::time::{Duration, Instant};
use crate::dict::cmd::{Command, Reject};

/// Most rate groups one schedule can hold (the due sets are 32-bit masks).
pub const MAX_GROUPS: usize = 32;

/// Largest hyperperiod accepted (ticks): 1 h at 1 kHz.
pub const MAX_HYPERPERIOD_TICKS: u64 = 3_600_000;

/// Index of a rate group in its schedule (the order it was given in; lower runs first).
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct GroupId(pub u8);

/// One rate group as configured.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct RateGroupSpec {
    /// Name for telemetry and events.
    pub name: &'static str,
    /// Base ticks per release; rate = base rate / divisor.
    pub divisor: u32,
    /// Tick within the period at which the group is released (`0 ≤ offset < divisor`).
    pub offset: u32,
}

impl RateGroupSpec {
    /// A group released every `divisor` ticks at `offset`.
    pub const fn new(name: &'static str, divisor: u32, offset: u32) -> Self {
        Self {
            name,
            divisor,
            offset,
        }
    }
}

/// The robot's schedule on a 1 kHz base: fast 250 Hz (sense–estimate–control–allocate–actuate),
/// medium 50 Hz (guidance), slow 10 Hz (modes, FDIR, housekeeping), health 1 Hz. Offsets stagger the
/// slower groups so they never share a tick with the fast group.
pub const ROBOT_GROUPS: [RateGroupSpec; 4] = [
    RateGroupSpec::new("fast", 4, 0),
    RateGroupSpec::new("medium", 20, 1),
    RateGroupSpec::new("slow", 100, 2),
    RateGroupSpec::new("health", 1000, 3),
];

/// Base tick rate of the robot's schedule (Hz).
pub const ROBOT_BASE_HZ: u32 = 1000;

/// Why a schedule was refused when built.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ScheduleError {
    /// The base rate is zero.
    ZeroBaseRate,
    /// No groups were given.
    NoGroups,
    /// More groups than the scheduler's capacity (or than [`MAX_GROUPS`]).
    TooManyGroups {
        /// Groups given.
        given: usize,
        /// Capacity.
        capacity: usize,
    },
    /// A group's divisor is zero.
    ZeroDivisor {
        /// The group.
        group: GroupId,
    },
    /// A group's offset is not inside its period (`offset ≥ divisor`).
    OffsetOutsidePeriod {
        /// The group.
        group: GroupId,
    },
    /// The hyperperiod (least common multiple of the divisors) exceeds [`MAX_HYPERPERIOD_TICKS`].
    HyperperiodTooLong {
        /// The hyperperiod (ticks), saturated at `u64::MAX`.
        ticks: u64,
    },
}

impl core::fmt::Display for ScheduleError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match *self {
            ScheduleError::ZeroBaseRate => write!(f, "the base rate is zero"),
            ScheduleError::NoGroups => write!(f, "the schedule has no rate groups"),
            ScheduleError::TooManyGroups { given, capacity } => write!(
                f,
                "{given} rate groups given, but the scheduler holds {capacity}"
            ),
            ScheduleError::ZeroDivisor { group } => {
                write!(f, "rate group {} has a divisor of zero", group.0)
            }
            ScheduleError::OffsetOutsidePeriod { group } => write!(
                f,
                "rate group {}'s offset is not inside its period",
                group.0
            ),
            ScheduleError::HyperperiodTooLong { ticks } => write!(
                f,
                "the hyperperiod of {ticks} ticks exceeds {MAX_HYPERPERIOD_TICKS}"
            ),
        }
    }
}

impl core::error::Error for ScheduleError {}

/// Misuse of the begin/end protocol (never a panic).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum GroupError {
    /// No such group.
    UnknownGroup(GroupId),
    /// `end` without a matching `begin`.
    NotStarted(GroupId),
    /// `begin` for a group that has never been released.
    NeverReleased(GroupId),
}

impl core::fmt::Display for GroupError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match *self {
            GroupError::UnknownGroup(g) => write!(f, "there is no rate group {}", g.0),
            GroupError::NotStarted(g) => {
                write!(f, "rate group {} ended without having begun", g.0)
            }
            GroupError::NeverReleased(g) => {
                write!(f, "rate group {} began before its first release", g.0)
            }
        }
    }
}

impl core::error::Error for GroupError {}

/// A set of rate groups, as a bit mask (bit `i` = group `i`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub struct DueSet(pub u32);

impl DueSet {
    /// The empty set.
    pub const EMPTY: DueSet = DueSet(0);

    /// Whether group `g` is in the set.
    pub const fn contains(self, g: GroupId) -> bool {
        (g.0 as usize) < MAX_GROUPS && self.0 & (1 << g.0) != 0
    }

    /// Whether the set is empty.
    pub const fn is_empty(self) -> bool {
        self.0 == 0
    }

    /// Number of groups in the set.
    pub const fn len(self) -> u32 {
        self.0.count_ones()
    }

    fn insert(&mut self, g: usize) {
        self.0 |= 1 << g;
    }

    /// The groups in the set, lowest index (highest priority) first.
    pub fn iter(self) -> DueIter {
        DueIter(self.0)
    }
}

impl IntoIterator for DueSet {
    type Item = GroupId;
    type IntoIter = DueIter;
    fn into_iter(self) -> DueIter {
        self.iter()
    }
}

/// Iterator over a [`DueSet`].
#[derive(Clone, Copy, Debug)]
pub struct DueIter(u32);

impl Iterator for DueIter {
    type Item = GroupId;
    fn next(&mut self) -> Option<GroupId> {
        if self.0 == 0 {
            return None;
        }
        let i = self.0.trailing_zeros();
        self.0 &= self.0 - 1;
        Some(GroupId(i as u8))
    }
}

/// One base tick handed out by [`Scheduler::poll`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Release {
    /// Tick index since the epoch.
    pub tick: u64,
    /// The tick's absolute start `t(tick)`.
    pub time: Instant,
    /// Groups released on this tick, to be run in index order.
    pub due: DueSet,
    /// Ticks that passed unserved since the previous poll.
    pub skipped_ticks: u64,
    /// Groups that lost at least one release in those ticks (cycle slips).
    pub slipped: DueSet,
}

/// What [`Scheduler::end`] measured.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Completion {
    /// Execution time of this run (ns).
    pub exec: Duration,
    /// End of the group's slot for this release.
    pub deadline: Instant,
    /// The work ended after its deadline.
    pub overrun: bool,
}

/// Per-group timing statistics.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct GroupStats {
    /// Releases handed out.
    pub releases: u64,
    /// Runs completed (`end` calls).
    pub runs: u64,
    /// Execution time of the last run (ns).
    pub last_exec: Duration,
    /// Longest execution time seen (ns).
    pub max_exec: Duration,
    /// Sum of execution times (ns), for the mean.
    pub total_exec: Duration,
    /// Runs that ended after their deadline.
    pub overruns: u64,
    /// Releases lost because their tick passed unserved.
    pub slips: u64,
}

impl GroupStats {
    /// Mean execution time (ns), zero before the first run.
    pub fn mean_exec(&self) -> Duration {
        self.total_exec
            .checked_div(self.runs)
            .unwrap_or(Duration::ZERO)
    }
}

#[derive(Clone, Copy, Debug)]
struct Group {
    spec: RateGroupSpec,
    stats: GroupStats,
    /// Tick of the latest release.
    last_release: Option<u64>,
    /// Start of the run in progress.
    started: Option<Instant>,
}

/// The rate-group scheduler, for at most `N` groups.
#[derive(Clone, Debug)]
pub struct Scheduler<const N: usize> {
    base_hz: u32,
    epoch: Instant,
    groups: heapless::Vec<Group, N>,
    hyperperiod: u64,
    next_tick: u64,
}

/// Greatest common divisor (Euclid).
const fn gcd(mut a: u64, mut b: u64) -> u64 {
    while b != 0 {
        let t = a % b;
        a = b;
        b = t;
    }
    a
}

/// Number of `r` with `r ≡ off (mod d)` and `0 ≤ r < x`: `⌈(x − off) / d⌉` for `x > off`, else 0.
const fn releases_below(x: u64, d: u64, off: u64) -> u64 {
    // `d` is never zero (`new` refuses it); the test keeps a division panic out of the image.
    if x > off && d != 0 {
        (x - off).div_ceil(d)
    } else {
        0
    }
}

impl<const N: usize> Scheduler<N> {
    /// Builds and validates a schedule whose tick 0 starts at `epoch`.
    ///
    /// Checks: non-zero base rate, 1 ≤ groups ≤ min(`N`, [`MAX_GROUPS`]), every divisor non-zero,
    /// every offset inside its period, hyperperiod = lcm(divisors) ≤ [`MAX_HYPERPERIOD_TICKS`].
    pub fn new(
        base_hz: u32,
        epoch: Instant,
        specs: &[RateGroupSpec],
    ) -> Result<Self, ScheduleError> {
        if base_hz == 0 {
            return Err(ScheduleError::ZeroBaseRate);
        }
        if specs.is_empty() {
            return Err(ScheduleError::NoGroups);
        }
        let capacity = if N < MAX_GROUPS { N } else { MAX_GROUPS };
        if specs.len() > capacity {
            return Err(ScheduleError::TooManyGroups {
                given: specs.len(),
                capacity,
            });
        }
        let mut groups = heapless::Vec::new();
        let mut hyper: u64 = 1;
        for (i, s) in specs.iter().enumerate() {
            let group = GroupId(i as u8);
            if s.divisor == 0 {
                return Err(ScheduleError::ZeroDivisor { group });
            }
            if s.offset >= s.divisor {
                return Err(ScheduleError::OffsetOutsidePeriod { group });
            }
            let d = u64::from(s.divisor);
            hyper = match (hyper / gcd(hyper, d)).checked_mul(d) {
                Some(h) if h <= MAX_HYPERPERIOD_TICKS => h,
                Some(h) => return Err(ScheduleError::HyperperiodTooLong { ticks: h }),
                None => return Err(ScheduleError::HyperperiodTooLong { ticks: u64::MAX }),
            };
            // Capacity was checked above, so this cannot fail; stay panic-free regardless.
            if groups
                .push(Group {
                    spec: *s,
                    stats: GroupStats::default(),
                    last_release: None,
                    started: None,
                })
                .is_err()
            {
                return Err(ScheduleError::TooManyGroups {
                    given: specs.len(),
                    capacity,
                });
            }
        }
        Ok(Self {
            base_hz,
            epoch,
            groups,
            hyperperiod: hyper,
            next_tick: 0,
        })
    }

    /// Base tick rate (Hz).
    pub fn base_hz(&self) -> u32 {
        self.base_hz
    }

    /// Instant of tick 0.
    pub fn epoch(&self) -> Instant {
        self.epoch
    }

    /// Hyperperiod (ticks): lcm of the divisors.
    pub fn hyperperiod(&self) -> u64 {
        self.hyperperiod
    }

    /// Number of groups.
    pub fn len(&self) -> usize {
        self.groups.len()
    }

    /// Whether the schedule has no groups (never, once built).
    pub fn is_empty(&self) -> bool {
        self.groups.is_empty()
    }

    /// The spec of group `g`.
    pub fn spec(&self, g: GroupId) -> Option<&RateGroupSpec> {
        self.groups.get(usize::from(g.0)).map(|x| &x.spec)
    }

    /// The statistics of group `g`.
    pub fn stats(&self, g: GroupId) -> Option<&GroupStats> {
        self.groups.get(usize::from(g.0)).map(|x| &x.stats)
    }

    /// Group `g`'s period (ns, rounded down): divisor / base rate.
    pub fn period(&self, g: GroupId) -> Option<Duration> {
        self.spec(g).map(|s| self.span(u64::from(s.divisor)))
    }

    /// Cycle slips of all groups since start.
    pub fn total_slips(&self) -> u64 {
        self.groups.iter().map(|g| g.stats.slips).sum()
    }

    /// Overruns of all groups since start.
    pub fn total_overruns(&self) -> u64 {
        self.groups.iter().map(|g| g.stats.overruns).sum()
    }

    /// Resets every group's statistics (for a ground command); keeps the schedule's position.
    pub fn reset_stats(&mut self) {
        for g in self.groups.iter_mut() {
            g.stats = GroupStats::default();
        }
    }

    /// Handles a command it owns: `reset_stats`. Others change nothing.
    pub fn handle(&mut self, c: &Command) -> Result<(), Reject> {
        if let Command::ResetStats {} = c {
            self.reset_stats();
        }
        Ok(())
    }

    /// Duration of `ticks` ticks from tick 0 (ns): `⌊ticks · 10⁹ / base_hz⌋`.
    fn span(&self, ticks: u64) -> Duration {
        // The base rate is never zero (`new` refuses it); `checked_div` keeps the panic out.
        let ns = (u128::from(ticks) * 1_000_000_000).checked_div(u128::from(self.base_hz));
        Duration::from_nanos(ns.and_then(|ns| u64::try_from(ns).ok()).unwrap_or(u64::MAX))
    }

    /// Absolute start of tick `k`: `epoch + ⌊k · 10⁹ / base_hz⌋` (ns), exact integer arithmetic.
    pub fn tick_time(&self, k: u64) -> Instant {
        self.epoch + self.span(k)
    }

    /// The tick in progress at `now`: the largest `k` with `t(k) ≤ now` (0 before the epoch).
    pub fn tick_at(&self, now: Instant) -> u64 {
        let Some(d) = now.checked_duration_since(self.epoch) else {
            return 0;
        };
        let d = d.as_nanos();
        let est = u128::from(d) * u128::from(self.base_hz) / 1_000_000_000;
        let mut k = u64::try_from(est).unwrap_or(u64::MAX - 1);
        // `est` is exact or one short because `t` rounds down; settle it.
        while k < u64::MAX - 1 && self.tick_time(k + 1) <= now {
            k += 1;
        }
        k
    }

    /// Index of the next tick to be released.
    pub fn next_tick(&self) -> u64 {
        self.next_tick
    }

    /// Absolute instant of the next release: what a lockstep driver sets its clock to, and what a
    /// wall-clock runner sleeps until.
    pub fn next_release_time(&self) -> Instant {
        self.tick_time(self.next_tick)
    }

    /// Groups released on tick `k` (`k mod divisor = offset`).
    pub fn due_at(&self, k: u64) -> DueSet {
        let mut due = DueSet::EMPTY;
        for (i, g) in self.groups.iter().enumerate() {
            // `checked_rem`: a divisor is never zero (`new` refuses it), and no division panic
            // is left in the image.
            if k.checked_rem(u64::from(g.spec.divisor)) == Some(u64::from(g.spec.offset)) {
                due.insert(i);
            }
        }
        due
    }

    /// Releases the current tick if its start has come: `None` while `now < t(next)`.
    ///
    /// When more than one tick has passed since the last release, the ticks in between are skipped
    /// and every release they held is counted as a slip of its group; the tick in progress at `now`
    /// is released.
    pub fn poll(&mut self, now: Instant) -> Option<Release> {
        if now < self.next_release_time() {
            return None;
        }
        let k = self.tick_at(now);
        let skipped = k - self.next_tick;
        let mut slipped = DueSet::EMPTY;
        if skipped > 0 {
            for (i, g) in self.groups.iter_mut().enumerate() {
                let d = u64::from(g.spec.divisor);
                let o = u64::from(g.spec.offset);
                let lost = releases_below(k, d, o) - releases_below(self.next_tick, d, o);
                if lost > 0 {
                    g.stats.slips += lost;
                    slipped.insert(i);
                }
            }
        }
        let due = self.due_at(k);
        for g in due {
            if let Some(x) = self.groups.get_mut(usize::from(g.0)) {
                x.last_release = Some(k);
                x.stats.releases += 1;
            }
        }
        self.next_tick = k + 1;
        Some(Release {
            tick: k,
            time: self.tick_time(k),
            due,
            skipped_ticks: skipped,
            slipped,
        })
    }

    /// Marks the start of group `g`'s work at clock reading `now`.
    pub fn begin(&mut self, g: GroupId, now: Instant) -> Result<(), GroupError> {
        let x = self
            .groups
            .get_mut(usize::from(g.0))
            .ok_or(GroupError::UnknownGroup(g))?;
        if x.last_release.is_none() {
            return Err(GroupError::NeverReleased(g));
        }
        x.started = Some(now);
        Ok(())
    }

    /// Marks the end of group `g`'s work at clock reading `now`: records the execution time and
    /// its maximum, and flags an overrun when `now` is past the slot's end `t(release + divisor)`.
    pub fn end(&mut self, g: GroupId, now: Instant) -> Result<Completion, GroupError> {
        let i = usize::from(g.0);
        let (start, release, divisor) = {
            let x = self.groups.get(i).ok_or(GroupError::UnknownGroup(g))?;
            let start = x.started.ok_or(GroupError::NotStarted(g))?;
            let release = x.last_release.ok_or(GroupError::NeverReleased(g))?;
            (start, release, u64::from(x.spec.divisor))
        };
        let deadline = self.tick_time(release.saturating_add(divisor));
        // A clock read before the start (a wall clock set back) counts as no time, not as a wrap.
        let exec = now.checked_duration_since(start).unwrap_or(Duration::ZERO);
        let overrun = now > deadline;
        let x = self.groups.get_mut(i).ok_or(GroupError::UnknownGroup(g))?;
        x.started = None;
        let s = &mut x.stats;
        s.runs += 1;
        s.last_exec = exec;
        s.total_exec += exec;
        if exec > s.max_exec {
            s.max_exec = exec;
        }
        if overrun {
            s.overruns += 1;
        }
        Ok(Completion {
            exec,
            deadline,
            overrun,
        })
    }
}

#[cfg(test)]
mod tests;
