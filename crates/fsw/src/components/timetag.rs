//! The time-based schedule (PUS service 11): telecommands uplinked ahead, each released on board
//! at its time.
//!
//! An insert (TC(11,4)) is checked whole before any of its activities goes in: each embedded
//! packet at acceptance ([`crate::protocol::pus`]), then here, when it executes, that every release time is
//! after now, that no activity's request is already scheduled (or twice in the insert), and that
//! the schedule has room for all of them. A refused insert changes nothing.
//!
//! Activities are held in release-time order (equal times in the order inserted) in a fixed
//! array of [`SCHEDULE_CAPACITY`]. The slow cycle that reaches an activity's release time takes
//! it ([`TimeSchedule::pop_due`]) and executes its packet as a live telecommand: the repeat
//! check, the arguments under the live parameters and the mode are checked then, with its own
//! verification reports under its own request ID. At most [`RELEASES_PER_CYCLE`] are released in
//! one slow cycle; the rest go in the next ones, late.
//!
//! Release starts enabled. While it is disabled (TC(11,2)) an activity that comes due is dropped
//! and reported failed ([`crate::dict::cmd::Reject::ReleaseDisabled`]), so nothing runs late when
//! release is enabled again (TC(11,1)).

use crate::base::time::Instant;
use crate::dict::cmd::Reject;
use crate::protocol::pus::{Activities, RequestId, Requests, TC_MAX_LEN, TimeOrigin};

pub use crate::dict::capacity::SCHEDULE_CAPACITY;
/// Activities released in one slow cycle at most: the uplink queue's worth, so that a cycle's
/// verification reports fit the downlink queue.
pub const RELEASES_PER_CYCLE: usize = crate::dict::capacity::UPLINK_QUEUE;

/// One scheduled telecommand.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Scheduled {
    /// When it is released (flight clock).
    pub release: Instant,
    /// Its request ID.
    pub request: RequestId,
    len: u8,
    bytes: [u8; TC_MAX_LEN],
}

impl Scheduled {
    /// Its telecommand packet.
    pub fn packet(&self) -> &[u8] {
        self.bytes
            .get(..usize::from(self.len))
            .unwrap_or(&self.bytes)
    }
}

/// What [`TimeSchedule::pop_due`] gives.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Due {
    /// Execute it now.
    Release(Scheduled),
    /// It came due while release was disabled: dropped.
    Dropped(Scheduled),
}

/// The on-board time-based schedule.
#[derive(Clone, Debug)]
pub struct TimeSchedule {
    entries: heapless::Vec<Scheduled, SCHEDULE_CAPACITY>,
    enabled: bool,
}

impl Default for TimeSchedule {
    fn default() -> Self {
        Self::new()
    }
}

impl TimeSchedule {
    /// Empty, release enabled.
    pub const fn new() -> Self {
        Self {
            entries: heapless::Vec::new(),
            enabled: true,
        }
    }

    /// Inserts every activity of an accepted TC(11,4) executed at `now`, or none; the
    /// activities' release times are on-board time, brought to the flight clock by `origin`.
    pub fn insert(
        &mut self,
        now: Instant,
        origin: TimeOrigin,
        activities: &Activities<'_>,
    ) -> Result<(), Reject> {
        if self.entries.len() + activities.len() > SCHEDULE_CAPACITY {
            return Err(Reject::ScheduleFull);
        }
        for (i, a) in activities.iter().enumerate() {
            if origin.flight(a.release).is_none_or(|t| t <= now) {
                return Err(Reject::ReleasePast {
                    index: i.min(usize::from(u8::MAX)) as u8,
                });
            }
            let again = activities.iter().take(i).any(|b| b.request == a.request);
            if again || self.contains(a.request) {
                return Err(Reject::AlreadyScheduled {
                    seq: a.request.seq(),
                });
            }
        }
        for a in activities.iter() {
            let Some(release) = origin.flight(a.release) else {
                continue; // not reached: checked above
            };
            let mut s = Scheduled {
                release,
                request: a.request,
                len: 0,
                bytes: [0; TC_MAX_LEN],
            };
            let n = a.packet.len().min(TC_MAX_LEN);
            for (to, from) in s.bytes.iter_mut().zip(a.packet) {
                *to = *from;
            }
            s.len = n as u8;
            let at = self
                .entries
                .iter()
                .position(|e| e.release > release)
                .unwrap_or(self.entries.len());
            // Room was checked for all of them above.
            let _ = self.entries.insert(at, s);
        }
        Ok(())
    }

    /// Deletes the activities of every request of a TC(11,5), or none if one is not scheduled.
    pub fn delete(&mut self, requests: &Requests<'_>) -> Result<(), Reject> {
        if let Some(r) = requests.iter().find(|r| !self.contains(*r)) {
            return Err(Reject::NotScheduled { seq: r.seq() });
        }
        self.entries
            .retain(|e| !requests.iter().any(|r| r == e.request));
        Ok(())
    }

    /// Deletes every activity (TC(11,3)).
    pub fn reset(&mut self) {
        self.entries.clear();
    }

    /// Enables (TC(11,1)) or disables (TC(11,2)) release.
    pub fn set_enabled(&mut self, on: bool) {
        self.enabled = on;
    }

    /// Whether activities are released at their times.
    pub const fn enabled(&self) -> bool {
        self.enabled
    }

    /// Activities held.
    pub fn len(&self) -> usize {
        self.entries.len()
    }

    /// Nothing held.
    pub fn is_empty(&self) -> bool {
        self.entries.is_empty()
    }

    /// Whether an activity of `request` is held.
    pub fn contains(&self, request: RequestId) -> bool {
        self.entries.iter().any(|e| e.request == request)
    }

    /// The earliest release time held.
    pub fn next_release(&self) -> Option<Instant> {
        self.entries.first().map(|e| e.release)
    }

    /// Takes the earliest activity if it is due at `now`.
    pub fn pop_due(&mut self, now: Instant) -> Option<Due> {
        if self.entries.first()?.release > now {
            return None;
        }
        let s = self.entries.remove(0);
        Some(if self.enabled {
            Due::Release(s)
        } else {
            Due::Dropped(s)
        })
    }
}

#[cfg(test)]
mod tests;
