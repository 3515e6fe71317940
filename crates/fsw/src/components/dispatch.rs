//! Dispatch: the telecommands' way from the uplink to the component that owns each, as the slow
//! rate group's first component.
//!
//! It owns the uplink queue, the telecommand checks and the repeat check ([`TcDecoder`]), the
//! time-based schedule and its releases (PUS 11, [`TimeSchedule`]) and the verification reports
//! (PUS 1) with their events. Each slow cycle the executive pulls the commands
//! ([`Dispatch::next`]) and routes each to its owner, whose handler's result closes its
//! verification ([`Dispatch::completed`]). Scheduling requests are dispatch's own and never leave
//! it.
//!
//! Order within a cycle: the refusals of packets dropped from the full queue, then the queued
//! packets in arrival order, then up to [`RELEASES_PER_CYCLE`] activities of the schedule that
//! came due. A command is decoded against the mode its predecessors left.
//!
//! Reports go to the telecommand's source. A failure is always reported; a success only when
//! the telecommand's acknowledgement flags ask for it ([`Ack`]).

use crate::base::time::Instant;
use crate::components::timetag::{Due, RELEASES_PER_CYCLE, TimeSchedule};
use crate::dict::capacity::UPLINK_QUEUE;
use crate::dict::cmd::Reject;
use crate::dict::events::{EventArgs, EventLog, Sequence};
use crate::dict::mode::Mode;
use crate::dict::params::Params;
use crate::protocol::pus::{
    Accepted, Ack, Downlink, RequestId, ScheduleTc, Stage, Tc, TcDecoder, TcRefusal, TimeOrigin,
    UPLINK_MAX_LEN,
};

/// Refusals of telecommands dropped from the full uplink queue held for the next slow cycle.
pub const UPLINK_OVERFLOW: usize = 64;

#[derive(Clone, Copy, Debug)]
struct UplinkPacket {
    bytes: [u8; UPLINK_MAX_LEN],
    /// Length as received (may exceed `UPLINK_MAX_LEN`; then only the length matters).
    len: usize,
}

impl UplinkPacket {
    fn of(bytes: &[u8]) -> Self {
        let mut p = UplinkPacket {
            bytes: [0; UPLINK_MAX_LEN],
            len: bytes.len(),
        };
        let n = bytes.len().min(UPLINK_MAX_LEN);
        if let (Some(to), Some(from)) = (p.bytes.get_mut(..n), bytes.get(..n)) {
            to.copy_from_slice(from);
        }
        p
    }
}

/// The reports and events a telecommand's verification writes to.
pub struct Reports<'a, const E: usize, const HI: usize, const LO: usize> {
    /// The downlink queue (PUS 1 reports).
    pub downlink: &'a mut Downlink<HI, LO>,
    /// The event log (`command_accepted`, `command_rejected`).
    pub events: &'a mut EventLog<E>,
}

/// The uplink's telecommands, checked, scheduled and verified.
#[derive(Clone, Debug)]
pub struct Dispatch {
    decoder: TcDecoder,
    uplink: heapless::Deque<UplinkPacket, UPLINK_QUEUE>,
    /// Telecommands dropped from the full uplink queue, to be refused at the next slow cycle:
    /// each one's request ID and source.
    overflowed: heapless::Deque<(RequestId, u16), UPLINK_OVERFLOW>,
    uplink_dropped: u32,
    timetag: TimeSchedule,
    /// Activities taken from the schedule this cycle.
    released: usize,
    /// Where the flight clock sits on the mission's time scale (release times are on-board
    /// time).
    origin: TimeOrigin,
}

impl Dispatch {
    /// An empty queue and schedule; release times are read as on-board time, the flight clock
    /// plus `origin`.
    pub fn new(origin: TimeOrigin) -> Self {
        Self {
            decoder: TcDecoder::new(),
            uplink: heapless::Deque::new(),
            overflowed: heapless::Deque::new(),
            uplink_dropped: 0,
            timetag: TimeSchedule::new(),
            released: 0,
            origin,
        }
    }

    /// Queues one uplinked packet for the next slow cycle; `false` if the queue is full: then
    /// the packet is dropped, counted, and refused at the next slow cycle (past
    /// [`UPLINK_OVERFLOW`] refusals waiting, it is only counted).
    pub fn uplink(&mut self, bytes: &[u8]) -> bool {
        if self.uplink.push_back(UplinkPacket::of(bytes)).is_err() {
            self.uplink_dropped = self.uplink_dropped.saturating_add(1);
            let _ = self
                .overflowed
                .push_back((RequestId::of(bytes), source_of(bytes)));
            return false;
        }
        true
    }

    /// Uplinked packets dropped from the full queue since start.
    pub fn uplink_dropped(&self) -> u32 {
        self.uplink_dropped
    }

    /// Telecommands accepted since start.
    pub fn accepted(&self) -> u32 {
        self.decoder.accepted()
    }

    /// Telecommands refused since start.
    pub fn rejected(&self) -> u32 {
        self.decoder.rejected()
    }

    /// The time-based schedule.
    pub fn time_schedule(&self) -> &TimeSchedule {
        &self.timetag
    }

    /// Starts a slow cycle's dispatch: the schedule may release again.
    pub fn begin_cycle(&mut self) {
        self.released = 0;
    }

    /// The next command of this cycle for its owner to execute, accepted and started (its
    /// reports written), in the order of the module documentation; refusals and scheduling
    /// requests on the way are handled here. `None` when the cycle has no more.
    pub fn next<const E: usize, const HI: usize, const LO: usize>(
        &mut self,
        now: Instant,
        mode: Mode,
        params: &Params,
        out: &mut Reports<'_, E, HI, LO>,
    ) -> Option<Tc> {
        while let Some((request, source)) = self.overflowed.pop_front() {
            self.decoder.note_rejected();
            refused(out, now, request, source, Reject::UplinkFull);
        }
        loop {
            let p = match self.uplink.pop_front() {
                Some(p) => p,
                None if self.released < RELEASES_PER_CYCLE => {
                    self.released += 1;
                    match self.timetag.pop_due(now) {
                        Some(Due::Release(s)) => UplinkPacket::of(s.packet()),
                        Some(Due::Dropped(s)) => {
                            self.decoder.note_rejected();
                            let source = source_of(s.packet());
                            refused(out, now, s.request, source, Reject::ReleaseDisabled);
                            continue;
                        }
                        None => {
                            self.released = RELEASES_PER_CYCLE;
                            return None;
                        }
                    }
                }
                None => return None,
            };
            if let Some(tc) = self.accept(&p, now, mode, params, out) {
                return Some(tc);
            }
        }
    }

    /// Decodes and checks one packet: a command comes back accepted and started; a refusal
    /// and a scheduling request are done with here.
    fn accept<const E: usize, const HI: usize, const LO: usize>(
        &mut self,
        p: &UplinkPacket,
        now: Instant,
        mode: Mode,
        params: &Params,
        out: &mut Reports<'_, E, HI, LO>,
    ) -> Option<Tc> {
        let decoded = match p.bytes.get(..p.len) {
            Some(bytes) => self.decoder.decode_request(bytes, mode, params),
            None => {
                self.decoder.note_rejected();
                Err(TcRefusal {
                    request: RequestId::NONE,
                    source: 0,
                    reason: Reject::TooLong { len: p.len },
                })
            }
        };
        let tc = match decoded {
            Ok(tc) => tc,
            Err(r) => {
                refused(out, now, r.request, r.source, r.reason);
                return None;
            }
        };
        let (request, source, ack, crc) = (tc.request(), tc.source(), tc.ack(), tc.crc());
        for stage in [Stage::Accepted, Stage::Started] {
            if ack.wants(stage) {
                out.downlink
                    .verification(now, stage, request, source, Ok(()));
            }
        }
        match tc {
            Accepted::Command(tc) => Some(tc),
            Accepted::Schedule { tc, .. } => {
                let result = self.schedule(&tc, now);
                self.close(out, now, (request, source, ack, crc), None, result);
                None
            }
        }
    }

    /// Executes a scheduling request (PUS 11).
    fn schedule(&mut self, tc: &ScheduleTc<'_>, now: Instant) -> Result<(), Reject> {
        match tc {
            ScheduleTc::Enable => self.timetag.set_enabled(true),
            ScheduleTc::Disable => self.timetag.set_enabled(false),
            ScheduleTc::Reset => self.timetag.reset(),
            ScheduleTc::Insert(a) => self.timetag.insert(now, self.origin, a)?,
            ScheduleTc::Delete(r) => self.timetag.delete(r)?,
        }
        Ok(())
    }

    /// Closes the verification of `tc` with its owner's `result`: the repeat check's memory,
    /// the completion report and the event.
    pub fn completed<const E: usize, const HI: usize, const LO: usize>(
        &mut self,
        tc: &Tc,
        result: Result<(), Reject>,
        now: Instant,
        out: &mut Reports<'_, E, HI, LO>,
    ) {
        self.close(
            out,
            now,
            (tc.request, tc.source, tc.ack, tc.crc),
            Some(tc),
            result,
        );
    }

    fn close<const E: usize, const HI: usize, const LO: usize>(
        &mut self,
        out: &mut Reports<'_, E, HI, LO>,
        now: Instant,
        (request, source, ack, crc): (RequestId, u16, Ack, u16),
        command: Option<&Tc>,
        result: Result<(), Reject>,
    ) {
        self.decoder.executed(request, source, crc, result);
        if result.is_err() || ack.wants(Stage::Completed) {
            out.downlink
                .verification(now, Stage::Completed, request, source, result);
        }
        match (result, command) {
            (Ok(()), Some(tc)) => {
                out.events.emit(
                    now,
                    EventArgs::CommandAccepted {
                        opcode: tc.command.opcode(),
                        seq: request.seq(),
                    },
                );
            }
            // A scheduling request has no opcode: its verification reports say it.
            (Ok(()), None) => {}
            (Err(reason), _) => {
                out.events.emit(
                    now,
                    EventArgs::CommandRejected {
                        reason,
                        seq: seq_of(request),
                    },
                );
            }
        }
    }
}

/// An acceptance failure: its report and event.
fn refused<const E: usize, const HI: usize, const LO: usize>(
    out: &mut Reports<'_, E, HI, LO>,
    now: Instant,
    request: RequestId,
    source: u16,
    reason: Reject,
) {
    out.downlink
        .verification(now, Stage::Accepted, request, source, Err(reason));
    out.events.emit(
        now,
        EventArgs::CommandRejected {
            reason,
            seq: seq_of(request),
        },
    );
}

/// The source ID of the telecommand starting with `bytes` (0 if too short to say): where the
/// failure report of a packet refused unread goes.
fn source_of(bytes: &[u8]) -> u16 {
    match bytes.get(9..11) {
        Some(&[a, b]) => u16::from_be_bytes([a, b]),
        _ => 0,
    }
}

/// A request's sequence count for an event, unless it is no telecommand.
fn seq_of(r: RequestId) -> Sequence {
    Sequence((r != RequestId::NONE).then_some(r.seq()))
}

#[cfg(test)]
mod tests;
