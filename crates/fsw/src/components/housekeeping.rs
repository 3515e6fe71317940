//! Housekeeping: the slow rate group's last component, and the downlink's owner.
//!
//! It owns the downlink queue ([`Downlink`]: verification, events, pings and parameter reports
//! ahead of housekeeping), the collection schedule of the housekeeping structures
//! ([`Housekeeping`], PUS 3) and the overflow report. In: the telemetry points as the cycle left
//! them, the tick's events. Out: packets for the link ([`Housekeeper::downlink_mut`]).
//!
//! Commands it handles: `noop` (PUS 17,1: answered 17,2), `hk_enable`, `hk_disable`,
//! `hk_interval` (PUS 3,5 / 3,6 / 3,31), `report_param` (PUS 20,1: answered 20,2) and
//! `time_report_rate` (PUS 9,1).
//!
//! Time reports (PUS 9,2, for the ground's time correlation) go out every 2ⁿ slow cycles, n the
//! rate exponent the configuration sets ([`TIME_REPORTS_OFF`]: none) and `time_report_rate`
//! changes; the first in the slow cycle the rate is set, then every 2ⁿ cycles.

use crate::base::time::Instant;
use crate::dict::cmd::{Command, HK_INTERVAL_S_PER_COUNT, Reject};
use crate::dict::events::{EventArgs, EventLog};
use crate::dict::hk::HK_COUNT;
use crate::dict::params::Params;
use crate::dict::tlm::Telemetry;
use crate::protocol::pus::{Downlink, Housekeeping, TimeOrigin};

/// The time report rate exponent that sends no time reports.
pub const TIME_REPORTS_OFF: u8 = u8::MAX;
pub use crate::dict::capacity::TIME_RATE_MAX;

/// Verification, event, ping and parameter reports the downlink queue holds.
pub const DOWNLINK_URGENT: usize = 32;
/// Housekeeping reports the downlink queue holds.
pub const DOWNLINK_HK: usize = 16;

/// The downlink queue of the flight software.
pub type FswDownlink = Downlink<DOWNLINK_URGENT, DOWNLINK_HK>;

/// The downlink queue, the housekeeping schedule and the overflow count last reported.
#[derive(Clone, Debug)]
pub struct Housekeeper {
    downlink: FswDownlink,
    schedule: Housekeeping,
    /// Reports dropped from the full queue as last evented.
    dropped_seen: u32,
    /// Time reports: their rate exponent, or [`TIME_REPORTS_OFF`].
    time_rate: u8,
    /// Slow cycles until the next time report.
    time_countdown: u16,
}

impl Default for Housekeeper {
    fn default() -> Self {
        Self::new(TimeOrigin(0), TIME_REPORTS_OFF)
    }
}

impl Housekeeper {
    /// An empty queue stamping on-board time (the flight clock plus `origin`), every structure
    /// at its default interval, a time report every 2^`time_rate` slow cycles (an exponent
    /// above [`TIME_RATE_MAX`]: none).
    pub fn new(origin: TimeOrigin, time_rate: u8) -> Self {
        let mut downlink = FswDownlink::new();
        downlink.set_origin(origin);
        Self {
            downlink,
            schedule: Housekeeping::new(),
            dropped_seen: 0,
            time_rate: if time_rate <= TIME_RATE_MAX {
                time_rate
            } else {
                TIME_REPORTS_OFF
            },
            time_countdown: 0,
        }
    }

    /// The time report rate exponent, or [`TIME_REPORTS_OFF`].
    pub fn time_rate(&self) -> u8 {
        self.time_rate
    }

    /// The downlink queue.
    pub fn downlink(&self) -> &FswDownlink {
        &self.downlink
    }

    /// The downlink queue, for the link to take packets from and the dispatcher to verify into.
    pub fn downlink_mut(&mut self) -> &mut FswDownlink {
        &mut self.downlink
    }

    /// Starts generating structure `sid` (as `hk_enable` does), for a report whose points
    /// exist only in some configurations (the space link's).
    pub fn enable(&mut self, sid: u8) {
        self.schedule.set_enabled(sid, true);
    }

    /// Which structures are generated, and how often.
    pub fn schedule(&self) -> &Housekeeping {
        &self.schedule
    }

    /// Handles a command it owns (others are not routed here and change nothing); `source` is
    /// the telecommand's source, where an answer goes.
    pub fn handle(
        &mut self,
        c: &Command,
        source: u16,
        now: Instant,
        params: &Params,
    ) -> Result<(), Reject> {
        match *c {
            Command::NoOp {} => {
                self.downlink.alive(now, source);
            }
            Command::HkEnable { structure } => self.schedule.set_enabled(structure, true),
            Command::HkDisable { structure } => self.schedule.set_enabled(structure, false),
            Command::HkInterval {
                structure,
                interval,
            } => {
                // The dictionary holds the interval to 0.1..60 s, so the count fits.
                let cycles = libm::round(interval / HK_INTERVAL_S_PER_COUNT) as u16;
                self.schedule.set_interval(structure, cycles);
            }
            Command::ReportParam { param } => {
                self.downlink
                    .parameter(now, source, param, params.get(param));
            }
            Command::TimeReportRate { exponent } => {
                // The dictionary holds the exponent to 0..=TIME_RATE_MAX; the first report is
                // this cycle's.
                self.time_rate = exponent.min(TIME_RATE_MAX);
                self.time_countdown = 0;
            }
            _ => {}
        }
        Ok(())
    }

    /// One slow cycle: the reports of the structures due, sampled from `tlm`, then a
    /// `downlink_overflow` event if reports were dropped since the last one.
    pub fn report<const Q: usize>(
        &mut self,
        now: Instant,
        tlm: &Telemetry,
        events: &mut EventLog<Q>,
    ) {
        if self.time_rate <= TIME_RATE_MAX {
            if self.time_countdown == 0 {
                self.downlink.time_report(now, self.time_rate);
                // time_rate ≤ 15 (TIME_RATE_MAX): 2ⁿ − 1 slow cycles to the next.
                self.time_countdown = (1u16 << (self.time_rate & 15)).wrapping_sub(1);
            } else {
                self.time_countdown -= 1;
            }
        }
        let due = self.schedule.step();
        for sid in 0..HK_COUNT as u8 {
            if due & (1 << sid) != 0 {
                self.downlink.housekeeping(now, sid, tlm);
            }
        }
        let dropped = self.downlink.dropped();
        if dropped > self.dropped_seen {
            self.dropped_seen = dropped;
            events.emit(now, EventArgs::DownlinkOverflow { dropped });
        }
    }

    /// Queues the tick's events for the link, oldest first, emptying `events`.
    pub fn send_events<const Q: usize>(&mut self, events: &mut EventLog<Q>) {
        while let Some(e) = events.pop() {
            self.downlink.event(&e);
        }
    }
}
