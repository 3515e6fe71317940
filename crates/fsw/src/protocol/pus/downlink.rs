//! On board: the housekeeping scheduler and the downlink queue, which turns reports into packets.

use super::*;

/// Which structures are generated, and when: counted in slow cycles.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Housekeeping {
    enabled: [bool; HK_COUNT],
    interval: [u16; HK_COUNT],
    countdown: [u16; HK_COUNT],
}

impl Default for Housekeeping {
    fn default() -> Self {
        Self::new()
    }
}

impl Housekeeping {
    /// The structures' defaults.
    pub const fn new() -> Self {
        let mut enabled = [false; HK_COUNT];
        let mut interval = [1; HK_COUNT];
        let mut i = 0;
        while i < HK_COUNT {
            enabled[i] = HK_STRUCTURES[i].enabled;
            interval[i] = HK_STRUCTURES[i].interval;
            i += 1;
        }
        Self {
            enabled,
            interval,
            countdown: [0; HK_COUNT],
        }
    }

    /// Starts or stops generating structure `sid` (ignored if there is none).
    pub fn set_enabled(&mut self, sid: u8, on: bool) {
        if let Some(e) = self.enabled.get_mut(usize::from(sid)) {
            *e = on;
        }
    }

    /// Sets structure `sid`'s interval (slow cycles, at least 1); the next report is one
    /// interval from now.
    pub fn set_interval(&mut self, sid: u8, cycles: u16) {
        let i = usize::from(sid);
        if let (Some(v), Some(c)) = (self.interval.get_mut(i), self.countdown.get_mut(i)) {
            *v = cycles.max(1);
            *c = *v - 1;
        }
    }

    /// Whether structure `sid` is generated.
    pub fn enabled(&self, sid: u8) -> bool {
        self.enabled.get(usize::from(sid)).copied().unwrap_or(false)
    }

    /// Structure `sid`'s interval (slow cycles).
    pub fn interval(&self, sid: u8) -> u16 {
        self.interval.get(usize::from(sid)).copied().unwrap_or(0)
    }

    /// Advances one slow cycle; the structures due now, as a bit mask by structure ID.
    pub fn step(&mut self) -> u32 {
        let mut due = 0;
        for i in 0..HK_COUNT {
            if !self.enabled[i] {
                continue;
            }
            if self.countdown[i] == 0 {
                due |= 1 << i;
                self.countdown[i] = self.interval[i].max(1) - 1;
            } else {
                self.countdown[i] -= 1;
            }
        }
        due
    }
}

/// One report waiting for the downlink.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
struct Pending {
    service: u8,
    subtype: u8,
    /// Destination ID.
    dest: u16,
    time: Instant,
    len: u8,
    data: [u8; TM_DATA_MAX],
}

/// The on-board downlink queue: reports wait as source data and become packets, numbered then,
/// when the link takes them. Verification, events, pings and parameter reports (`HI` of them)
/// go before housekeeping (`LO`). A housekeeping report replaces its structure's report still
/// waiting, in its place in line (a newer one says more, and no structure is starved by the
/// others' rates); a full queue drops the newest of the urgent reports, the oldest housekeeping
/// report; every drop is counted.
#[derive(Clone, Debug)]
pub struct Downlink<const HI: usize, const LO: usize> {
    urgent: heapless::Deque<Pending, HI>,
    hk: heapless::Deque<Pending, LO>,
    seq: u16,
    counters: heapless::Vec<MsgCounter, MSG_COUNTERS>,
    dropped: u32,
    origin: TimeOrigin,
}

/// Message types and destinations whose packets are counted apart (the flight software sends
/// 16 message types; the rest are destinations).
pub const MSG_COUNTERS: usize = 32;

/// The message type counter of one message type to one destination.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
struct MsgCounter {
    service: u8,
    subtype: u8,
    dest: u16,
    /// The next packet's count.
    next: u16,
}

impl<const HI: usize, const LO: usize> Default for Downlink<HI, LO> {
    fn default() -> Self {
        Self::new()
    }
}

impl<const HI: usize, const LO: usize> Downlink<HI, LO> {
    /// Empty; the first packet is number 0.
    pub const fn new() -> Self {
        Self {
            urgent: heapless::Deque::new(),
            hk: heapless::Deque::new(),
            seq: 0,
            counters: heapless::Vec::new(),
            dropped: 0,
            origin: TimeOrigin(0),
        }
    }

    /// Sets where the flight clock sits on the mission's time scale: packets are stamped with
    /// on-board time, the flight instant plus `origin` (set at boot; 0 until then).
    pub fn set_origin(&mut self, origin: TimeOrigin) {
        self.origin = origin;
    }

    /// Where the flight clock sits on the mission's time scale.
    pub const fn origin(&self) -> TimeOrigin {
        self.origin
    }

    /// Queues a report of `service`, `subtype` to destination `dest`, stamped `time`; `false`
    /// if something was dropped (this report, or the oldest housekeeping report).
    pub fn push(
        &mut self,
        service: u8,
        subtype: u8,
        dest: u16,
        time: Instant,
        data: &[u8],
    ) -> bool {
        let mut p = Pending {
            service,
            subtype,
            dest,
            time,
            len: 0,
            data: [0; TM_DATA_MAX],
        };
        let n = data.len().min(TM_DATA_MAX);
        p.data[..n].copy_from_slice(&data[..n]);
        p.len = n as u8;
        if service == service::HOUSEKEEPING {
            // A structure has at most one report waiting: a newer one takes its place in
            // line (it says more, and a frequent structure cannot push a rare one out).
            let sid = p.data[0];
            if let Some(q) = self.hk.iter_mut().find(|q| q.data[0] == sid) {
                *q = p;
                self.dropped = self.dropped.saturating_add(1);
                return false;
            }
            let mut ok = true;
            if self.hk.is_full() {
                self.hk.pop_front();
                ok = false;
            }
            let _ = self.hk.push_back(p);
            if !ok {
                self.dropped = self.dropped.saturating_add(1);
            }
            ok
        } else if self.urgent.push_back(p).is_err() {
            self.dropped = self.dropped.saturating_add(1);
            false
        } else {
            true
        }
    }

    /// Takes the next report as a packet into `out` (at least [`TM_MAX_LEN`] bytes); its length,
    /// or `None` if nothing waits (or `out` is too short, the report then kept).
    pub fn pop_packet(&mut self, out: &mut [u8]) -> Option<usize> {
        let p = self.urgent.front().or(self.hk.front())?;
        let mut header = TmHeader {
            seq: self.seq,
            counter: 0,
            dest: p.dest,
            service: p.service,
            subtype: p.subtype,
            time: self.origin.obt(p.time),
        };
        let (data, len) = (p.data, usize::from(p.len));
        if let Some(c) = self.counter(header.service, header.subtype, header.dest) {
            header.counter = c.next;
        }
        let n = write_tm(out, &header, data.get(..len)?)?;
        if let Some(c) = self.counter(header.service, header.subtype, header.dest) {
            c.next = c.next.wrapping_add(1);
        }
        if self.urgent.pop_front().is_none() {
            self.hk.pop_front();
        }
        self.seq = (self.seq + 1) % SEQ_MODULO;
        Some(n)
    }

    /// The message type counter of `service`, `subtype` to `dest`, made at 0 if there is room.
    fn counter(&mut self, service: u8, subtype: u8, dest: u16) -> Option<&mut MsgCounter> {
        let key = |c: &MsgCounter| c.service == service && c.subtype == subtype && c.dest == dest;
        let at = match self.counters.iter().position(key) {
            Some(i) => i,
            None => {
                let c = MsgCounter {
                    service,
                    subtype,
                    dest,
                    next: 0,
                };
                self.counters.push(c).ok()?;
                self.counters.len() - 1
            }
        };
        self.counters.get_mut(at)
    }

    /// Reports waiting.
    pub fn len(&self) -> usize {
        self.urgent.len() + self.hk.len()
    }

    /// Nothing waits.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Reports dropped from a full queue since start.
    pub const fn dropped(&self) -> u32 {
        self.dropped
    }

    /// Queues a verification report to `dest` (the telecommand's source).
    pub fn verification(
        &mut self,
        now: Instant,
        stage: Stage,
        request: RequestId,
        dest: u16,
        result: Result<(), Reject>,
    ) -> bool {
        let mut d = [0u8; 4 + REJECT_LEN];
        d[..4].copy_from_slice(&request.0.to_be_bytes());
        let (ok, failed) = stage.subtypes();
        match result {
            Ok(()) => self.push(service::VERIFICATION, ok, dest, now, &d[..4]),
            Err(r) => {
                d[4..].copy_from_slice(&r.encode());
                self.push(service::VERIFICATION, failed, dest, now, &d)
            }
        }
    }

    /// Queues an event report, its subtype from the event's severity.
    pub fn event(&mut self, e: &Event) -> bool {
        let mut d = [0u8; 1 + EVENT_ARGS_LEN + 2];
        d[0] = e.id() as u8;
        d[1..1 + EVENT_ARGS_LEN].copy_from_slice(&e.args.encode());
        d[1 + EVENT_ARGS_LEN..].copy_from_slice(&e.suppressed.to_be_bytes());
        self.push(service::EVENT, event_subtype(e.severity()), 0, e.time, &d)
    }

    /// Queues a housekeeping report of structure `sid` from `tlm`.
    pub fn housekeeping(&mut self, now: Instant, sid: u8, tlm: &Telemetry) -> bool {
        let Some(s) = HK_STRUCTURES.get(usize::from(sid)) else {
            return true;
        };
        let mut d = [0u8; TM_DATA_MAX];
        d[0] = sid;
        let mut at = 1;
        for p in s.points {
            let k = p.spec().kind;
            if let Some(out) = d.get_mut(at..at + k.width()) {
                k.put(tlm.get(*p), out);
            }
            at += k.width();
        }
        self.push(service::HOUSEKEEPING, 25, 0, now, &d[..at.min(TM_DATA_MAX)])
    }

    /// Queues the answer to an are-you-alive to `dest` (the asking telecommand's source).
    pub fn alive(&mut self, now: Instant, dest: u16) -> bool {
        self.push(service::TEST, 2, dest, now, &[])
    }

    /// Queues a parameter value report (TM(20,2): N = 1, the parameter, its value) to `dest`
    /// (the asking telecommand's source).
    pub fn parameter(&mut self, now: Instant, dest: u16, id: ParamId, value: f64) -> bool {
        let mut d = [0u8; PARAM_REPORT_LEN];
        d[0] = 1;
        d[1..3].copy_from_slice(&(id as u16).to_be_bytes());
        d[3..].copy_from_slice(&value.to_be_bytes());
        self.push(service::PARAMETER, 2, dest, now, &d)
    }
}

impl<const HI: usize, const LO: usize> Downlink<HI, LO> {
    /// Queues a CUC time report (TM(9,2)) of flight instant `now`: the rate exponent, the
    /// on-board time with its P-field ([`OBT_PFIELD`], CUC 4+4) and the time reference status
    /// ([`TIME_STATUS_FREE`]). Its packet's own stamp is the same time.
    pub fn time_report(&mut self, now: Instant, rate_exponent: u8) -> bool {
        let mut d = [0u8; TIME_REPORT_LEN];
        d[0] = rate_exponent;
        d[1..3].copy_from_slice(&OBT_PFIELD);
        d[3..3 + TIMESTAMP_LEN].copy_from_slice(&cuc(self.origin.obt(now)));
        d[3 + TIMESTAMP_LEN] = TIME_STATUS_FREE;
        self.push(service::TIME, 2, 0, now, &d)
    }
}

/// Bytes of a TM(9,2)'s source data: rate exponent u8, P-field (2 octets), CUC 4+4, time
/// reference status u8.
pub const TIME_REPORT_LEN: usize = 1 + 2 + TIMESTAMP_LEN + 1;
/// The time reference status a time report carries: 0, the flight clock free-running from the
/// time its configuration set (nothing on board synchronises it).
pub const TIME_STATUS_FREE: u8 = 0;

/// Bytes of a TM(20,2)'s source data: N u8, parameter u16, value f64.
pub const PARAM_REPORT_LEN: usize = 11;

/// The fields of a telemetry packet's headers that vary.
pub(super) struct TmHeader {
    pub(super) seq: u16,
    pub(super) counter: u16,
    pub(super) dest: u16,
    pub(super) service: u8,
    pub(super) subtype: u8,
    /// On-board time.
    pub(super) time: Instant,
}

pub(super) fn write_tm(out: &mut [u8], h: &TmHeader, data: &[u8]) -> Option<usize> {
    // Written into a buffer of the longest packet's size, with the data held to its limit,
    // so that the optimiser proves every index in the encoder (no panic path on board).
    if data.len() > TM_DATA_MAX {
        return None;
    }
    let mut packet = [0u8; TM_MAX_LEN];
    let stamp = cuc(h.time);
    let sp = SpHeader::new_for_unseg_tm(u11::new(FSW_APID), u14::new(h.seq & 0x3FFF), 0);
    let msg = MessageTypeId::new(h.service, h.subtype);
    let sec = PusTmSecondaryHeader::new(msg, h.counter, h.dest, &stamp);
    let n = PusTmCreator::new(sp, sec, data, CreatorConfig::default())
        .write_to_slice(&mut packet)
        .ok()?;
    out.get_mut(..n)?.copy_from_slice(packet.get(..n)?);
    Some(n)
}
