//! COP-1 (CCSDS 232.1-B-2): FARM-1, the frame acceptance and reporting mechanism on board, and
//! FOP-1, the frame operation procedure on the ground, with the CLCW (CCSDS 232.0-B-4 §4.2)
//! between them.
//!
//! FARM-1 takes a Type-AD frame only when its N(S) equals V(R), the next one expected, and it
//! has somewhere to put it; a frame ahead of V(R) within the positive window half is discarded
//! with the retransmit flag raised (a frame was lost: FOP-1 goes back to it), one behind it
//! within the negative half is a retransmission already taken, and one outside both is a
//! lockout: nothing more is taken until an Unlock control command. Type-B frames bypass the
//! check and are counted (the FARM-B counter).
//!
//! FOP-1 numbers Type-AD frames with V(S), keeps them until a CLCW's report value N(R) passes
//! them (its sliding window bounds how many are unacknowledged), goes back to the oldest when a
//! CLCW raises the retransmit flag or its timer T1 expires, and gives up (an alert) past its
//! transmission limit or on a lockout.

use heapless::{Deque, Vec};

use super::tc::{ControlCommand, DATA_MAX, FrameType};

/// The command link control word, FARM-1's report in every TM frame's OCF.
///
/// `type (1, 0) | version (2, 00) | status (3) | COP in effect (2, 01) | virtual channel id
/// (6) | spare (2) | no RF available (1) | no bit lock (1) | lockout (1) | wait (1) |
/// retransmit (1) | FARM-B counter (2) | spare (1) | report value V(R) (8)`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Clcw {
    /// Status field (mission-defined, 3 bits).
    pub status: u8,
    /// Virtual channel id reported on (6 bits).
    pub vcid: u8,
    /// No RF available.
    pub no_rf: bool,
    /// No bit lock.
    pub no_bit_lock: bool,
    /// FARM-1 is in lockout.
    pub lockout: bool,
    /// FARM-1 has no room for another frame.
    pub wait: bool,
    /// A frame was lost: FOP-1 must go back.
    pub retransmit: bool,
    /// Type-B frames accepted, modulo 4.
    pub farm_b: u8,
    /// V(R): the N(S) of the next Type-AD frame expected.
    pub report: u8,
}

/// A CLCW field: its lowest bit in the word (bit 0 the least significant) and its width.
type ClcwField = (u32, u32);
const CLCW_TYPE: ClcwField = (31, 1);
const CLCW_VERSION: ClcwField = (29, 2);
const CLCW_STATUS: ClcwField = (26, 3);
const CLCW_COP: ClcwField = (24, 2);
const CLCW_VCID: ClcwField = (18, 6);
const CLCW_NO_RF: ClcwField = (15, 1);
const CLCW_NO_BIT_LOCK: ClcwField = (14, 1);
const CLCW_LOCKOUT: ClcwField = (13, 1);
const CLCW_WAIT: ClcwField = (12, 1);
const CLCW_RETRANSMIT: ClcwField = (11, 1);
const CLCW_FARM_B: ClcwField = (9, 2);
const CLCW_REPORT: ClcwField = (0, 8);
/// COP in effect: COP-1.
const COP_1: u32 = 0b01;

/// `word` with `field` set to `value` (cut to the field's width).
const fn put(word: u32, (at, width): ClcwField, value: u32) -> u32 {
    word | ((value & ((1 << width) - 1)) << at)
}

/// `field` of `word`.
const fn get(word: u32, (at, width): ClcwField) -> u32 {
    (word >> at) & ((1 << width) - 1)
}

impl Clcw {
    /// The four octets.
    pub fn encode(&self) -> [u8; 4] {
        let fields = [
            (CLCW_STATUS, u32::from(self.status)),
            (CLCW_COP, COP_1),
            (CLCW_VCID, u32::from(self.vcid)),
            (CLCW_NO_RF, u32::from(self.no_rf)),
            (CLCW_NO_BIT_LOCK, u32::from(self.no_bit_lock)),
            (CLCW_LOCKOUT, u32::from(self.lockout)),
            (CLCW_WAIT, u32::from(self.wait)),
            (CLCW_RETRANSMIT, u32::from(self.retransmit)),
            (CLCW_FARM_B, u32::from(self.farm_b)),
            (CLCW_REPORT, u32::from(self.report)),
        ];
        let w = fields.iter().fold(0, |w, &(f, v)| put(w, f, v));
        w.to_be_bytes()
    }

    /// Reads four octets; `None` unless a version-0 CLCW of COP-1.
    pub fn decode(b: [u8; 4]) -> Option<Clcw> {
        let w = u32::from_be_bytes(b);
        if get(w, CLCW_TYPE) != 0 || get(w, CLCW_VERSION) != 0 || get(w, CLCW_COP) != COP_1 {
            return None;
        }
        let bit = |f: ClcwField| get(w, f) == 1;
        Some(Clcw {
            status: get(w, CLCW_STATUS) as u8,
            vcid: get(w, CLCW_VCID) as u8,
            no_rf: bit(CLCW_NO_RF),
            no_bit_lock: bit(CLCW_NO_BIT_LOCK),
            lockout: bit(CLCW_LOCKOUT),
            wait: bit(CLCW_WAIT),
            retransmit: bit(CLCW_RETRANSMIT),
            farm_b: get(w, CLCW_FARM_B) as u8,
            report: get(w, CLCW_REPORT) as u8,
        })
    }
}

/// FARM-1's state.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FarmState {
    /// S1: taking frames.
    Open,
    /// S2: no room for a frame; waits for the buffer to be released.
    Wait,
    /// S3: a frame far outside the window came; takes nothing until an Unlock.
    Lockout,
}

/// What FARM-1 did with a frame.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FarmAction {
    /// Hand the frame's data on: a Type-AD frame in sequence, or a Type-BD frame.
    Accept,
    /// A control command carried out.
    Control,
    /// Discarded, for the reason given.
    Discard(Discard),
}

/// Why FARM-1 discarded a frame.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Discard {
    /// N(S) ahead of V(R) within the positive window: one before it was lost.
    Ahead,
    /// N(S) behind V(R) within the negative window: taken already.
    Behind,
    /// N(S) outside the window: lockout.
    Lockout,
    /// FARM-1 is in lockout.
    Locked,
    /// No room for it (wait).
    NoBuffer,
    /// A Set V(R) while in lockout: only Unlock clears it.
    SetVrInLockout,
}

/// FARM-1 of one virtual channel.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Farm {
    vcid: u8,
    state: FarmState,
    /// V(R).
    vr: u8,
    /// Positive and negative window halves: W / 2 each.
    pw: u8,
    nw: u8,
    retransmit: bool,
    farm_b: u8,
}

/// FARM-1's sliding window width W on board: even, 2 to 254.
pub const FARM_WINDOW: u8 = 64;

impl Farm {
    /// FARM-1 open at V(R) = 0 with window width `window` (W, made even and within 2 to 254).
    pub const fn new(vcid: u8, window: u8) -> Self {
        let w = if window < 2 {
            2
        } else if window > 254 {
            254
        } else {
            window & !1
        };
        Self {
            vcid,
            state: FarmState::Open,
            vr: 0,
            pw: w / 2,
            nw: w / 2,
            retransmit: false,
            farm_b: 0,
        }
    }

    /// Its state.
    pub const fn state(&self) -> FarmState {
        self.state
    }

    /// V(R).
    pub const fn vr(&self) -> u8 {
        self.vr
    }

    /// A Type-AD frame numbered `ns`; `room` whether the data it carries can be taken now.
    pub fn frame_ad(&mut self, ns: u8, room: bool) -> FarmAction {
        if self.state == FarmState::Lockout {
            return FarmAction::Discard(Discard::Locked);
        }
        let ahead = ns.wrapping_sub(self.vr);
        let behind = self.vr.wrapping_sub(ns);
        if ahead == 0 {
            // E1 / E2.
            if room && self.state == FarmState::Open {
                self.vr = self.vr.wrapping_add(1);
                self.retransmit = false;
                FarmAction::Accept
            } else {
                self.retransmit = true;
                self.state = FarmState::Wait;
                FarmAction::Discard(Discard::NoBuffer)
            }
        } else if ahead < self.pw {
            // E3: N(S) within V(R)+1 … V(R)+PW−1.
            if self.state == FarmState::Open {
                self.retransmit = true;
            }
            FarmAction::Discard(Discard::Ahead)
        } else if behind <= self.nw {
            // E4: N(S) within V(R)−NW … V(R)−1.
            FarmAction::Discard(Discard::Behind)
        } else {
            // E5.
            self.state = FarmState::Lockout;
            FarmAction::Discard(Discard::Lockout)
        }
    }

    /// A Type-BD frame: always taken (E6).
    pub fn frame_bd(&mut self) -> FarmAction {
        self.farm_b = (self.farm_b + 1) & 0x3;
        FarmAction::Accept
    }

    /// A Type-BC frame's control command (E7, E8).
    pub fn control(&mut self, cmd: ControlCommand) -> FarmAction {
        self.farm_b = (self.farm_b + 1) & 0x3;
        match cmd {
            ControlCommand::Unlock => {
                self.state = FarmState::Open;
                self.retransmit = false;
                FarmAction::Control
            }
            ControlCommand::SetVr(_) if self.state == FarmState::Lockout => {
                FarmAction::Discard(Discard::SetVrInLockout)
            }
            ControlCommand::SetVr(v) => {
                self.state = FarmState::Open;
                self.retransmit = false;
                self.vr = v;
                FarmAction::Control
            }
        }
    }

    /// The buffer has room again (E10): a waiting FARM-1 opens.
    pub fn buffer_released(&mut self) {
        if self.state == FarmState::Wait {
            self.state = FarmState::Open;
        }
    }

    /// Its report.
    pub const fn clcw(&self) -> Clcw {
        Clcw {
            status: 0,
            vcid: self.vcid,
            no_rf: false,
            no_bit_lock: false,
            lockout: matches!(self.state, FarmState::Lockout),
            wait: matches!(self.state, FarmState::Wait),
            retransmit: self.retransmit,
            farm_b: self.farm_b,
            report: self.vr,
        }
    }
}

/// FOP-1's state (CCSDS 232.1-B-2 §5.1.2).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FopState {
    /// S1: sending, nothing to go back to.
    Active,
    /// S2: going back after a retransmit flag or the timer.
    RetransmitWithoutWait,
    /// S3: FARM-1 reports wait; nothing goes out until it clears.
    RetransmitWithWait,
    /// S5: a control command sent to start the service, waiting for the CLCW to show it.
    InitialisingWithBc,
    /// S6: not started, or stopped by an alert.
    Initial,
}

/// Why FOP-1 stopped (an alert, CCSDS 232.1-B-2 §5.1.9).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Alert {
    /// FARM-1 reported lockout.
    Lockout,
    /// The transmission limit was reached (T1 expired too often).
    Limit,
    /// A CLCW's N(R) acknowledged a frame never sent.
    BadReport,
}

/// Why FOP-1 refused a frame to send.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FopError {
    /// The AD service is not active (initial, or initialising).
    NotActive,
    /// The sliding window is full: wait for acknowledgements.
    WindowFull,
    /// Longer than a frame carries.
    TooLong,
}

/// A frame FOP-1 wants sent: its type, N(S) and data.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Transmit<'a> {
    /// Type-AD, or Type-BC for a control command.
    pub kind: FrameType,
    /// N(S).
    pub seq: u8,
    /// The data field.
    pub data: &'a [u8],
    /// Sent before.
    pub retransmission: bool,
}

/// What FOP-1 did so far.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct FopStats {
    /// Type-AD frames sent for the first time.
    pub sent: u32,
    /// Type-AD frames sent again.
    pub retransmitted: u32,
    /// Type-AD frames acknowledged by a CLCW.
    pub acknowledged: u32,
    /// Control commands sent, resends included.
    pub control: u32,
    /// Times T1 expired.
    pub timeouts: u32,
    /// Alerts.
    pub alerts: u32,
}

#[derive(Clone, Debug)]
struct Sent {
    seq: u8,
    data: Vec<u8, DATA_MAX>,
    /// Still to go out (first time or again).
    due: bool,
    /// Gone out at least once.
    once: bool,
}

/// FOP-1 of one virtual channel with room for `K` unacknowledged frames.
#[derive(Clone, Debug)]
pub struct Fop<const K: usize> {
    state: FopState,
    /// V(S): the N(S) of the next new frame.
    vs: u8,
    /// NN(R): the oldest N(S) not acknowledged.
    nnr: u8,
    sent: Deque<Sent, K>,
    /// Sliding window width (frames unacknowledged at most, ≤ K and < FARM-1's PW).
    window: usize,
    /// Timer T1 (s).
    t1: f64,
    deadline: Option<f64>,
    /// Transmissions of the oldest frame allowed (the first included).
    limit: u32,
    count: u32,
    /// The control command being initialised with and whether it is due.
    bc: Option<(ControlCommand, bool)>,
    last_alert: Option<Alert>,
    stats: FopStats,
}

impl<const K: usize> Fop<K> {
    /// FOP-1 in its initial state: window `window` frames (at most `K`), timer `t1` (s),
    /// transmission limit `limit` (at least 1).
    pub fn new(window: usize, t1: f64, limit: u32) -> Self {
        Self {
            state: FopState::Initial,
            vs: 0,
            nnr: 0,
            sent: Deque::new(),
            window: window.clamp(1, K),
            t1,
            deadline: None,
            limit: limit.max(1),
            count: 0,
            bc: None,
            last_alert: None,
            stats: FopStats::default(),
        }
    }

    /// Its state.
    pub const fn state(&self) -> FopState {
        self.state
    }

    /// V(S).
    pub const fn vs(&self) -> u8 {
        self.vs
    }

    /// What it did so far.
    pub const fn stats(&self) -> FopStats {
        self.stats
    }

    /// The last alert, if any.
    pub const fn last_alert(&self) -> Option<Alert> {
        self.last_alert
    }

    /// Frames sent and not yet acknowledged.
    pub fn outstanding(&self) -> usize {
        self.sent.len()
    }

    /// Whether another frame may be given now.
    pub fn ready(&self) -> bool {
        matches!(
            self.state,
            FopState::Active | FopState::RetransmitWithoutWait | FopState::RetransmitWithWait
        ) && self.sent.len() < self.window
    }

    /// Starts the AD service without waiting for FARM-1 (directive "initiate AD service
    /// without CLCW check"): V(S) and NN(R) at `vs`.
    pub fn start_at(&mut self, vs: u8) {
        self.purge();
        self.vs = vs;
        self.nnr = vs;
        self.state = FopState::Active;
    }

    /// Starts the AD service with a Set V(R) to `vs`, active once a CLCW reports V(R) = `vs`.
    pub fn start_with_set_vr(&mut self, now: f64, vs: u8) {
        self.purge();
        self.vs = vs;
        self.nnr = vs;
        self.begin_bc(now, ControlCommand::SetVr(vs));
    }

    /// Starts the AD service with an Unlock (the way out of a lockout), active once a CLCW
    /// reports no lockout; V(S) goes on from the CLCW's report.
    pub fn start_with_unlock(&mut self, now: f64) {
        self.purge();
        self.begin_bc(now, ControlCommand::Unlock);
    }

    fn begin_bc(&mut self, now: f64, cmd: ControlCommand) {
        self.bc = Some((cmd, true));
        self.count = 1;
        self.deadline = Some(now + self.t1);
        self.state = FopState::InitialisingWithBc;
    }

    fn purge(&mut self) {
        self.sent.clear();
        self.bc = None;
        self.deadline = None;
        self.count = 0;
    }

    fn alert(&mut self, why: Alert) {
        self.purge();
        self.last_alert = Some(why);
        self.stats.alerts += 1;
        self.state = FopState::Initial;
    }

    /// Queues `data` as the next Type-AD frame (it goes out at the next [`Fop::transmit`]).
    pub fn send(&mut self, now: f64, data: &[u8]) -> Result<u8, FopError> {
        if !matches!(
            self.state,
            FopState::Active | FopState::RetransmitWithoutWait | FopState::RetransmitWithWait
        ) {
            return Err(FopError::NotActive);
        }
        if self.sent.len() >= self.window {
            return Err(FopError::WindowFull);
        }
        let data = Vec::from_slice(data).map_err(|_| FopError::TooLong)?;
        let seq = self.vs;
        let entry = Sent {
            seq,
            data,
            due: true,
            once: false,
        };
        self.sent
            .push_back(entry)
            .map_err(|_| FopError::WindowFull)?;
        self.vs = self.vs.wrapping_add(1);
        if self.deadline.is_none() {
            self.deadline = Some(now + self.t1);
            self.count = 1;
        }
        Ok(seq)
    }

    /// Hands each frame due to `emit`, oldest first: nothing while FARM-1 reports wait.
    pub fn transmit(&mut self, mut emit: impl FnMut(Transmit<'_>)) {
        if let Some((cmd, due)) = &mut self.bc {
            if *due {
                *due = false;
                let (b, n) = cmd.encode();
                self.stats.control += 1;
                emit(Transmit {
                    kind: FrameType::Bc,
                    seq: 0,
                    data: &b[..n],
                    retransmission: false,
                });
            }
            return;
        }
        if self.state == FopState::RetransmitWithWait {
            return;
        }
        for s in self.sent.iter_mut().filter(|s| s.due) {
            s.due = false;
            if s.once {
                self.stats.retransmitted += 1;
            } else {
                self.stats.sent += 1;
            }
            emit(Transmit {
                kind: FrameType::Ad,
                seq: s.seq,
                data: &s.data,
                retransmission: s.once,
            });
            s.once = true;
        }
    }

    fn go_back(&mut self, now: f64) {
        for s in self.sent.iter_mut() {
            s.due = true;
        }
        self.count += 1;
        self.deadline = Some(now + self.t1);
    }

    /// Reads a CLCW at `now` (the report of FARM-1 of this virtual channel).
    pub fn clcw(&mut self, now: f64, c: &Clcw) {
        match self.state {
            FopState::Initial => {}
            FopState::InitialisingWithBc => {
                let done = match self.bc {
                    Some((ControlCommand::Unlock, _)) => !c.lockout,
                    Some((ControlCommand::SetVr(v), _)) => !c.lockout && c.report == v,
                    None => true,
                };
                if done {
                    if matches!(self.bc, Some((ControlCommand::Unlock, _))) {
                        self.vs = c.report;
                        self.nnr = c.report;
                    }
                    self.bc = None;
                    self.deadline = None;
                    self.count = 0;
                    self.state = FopState::Active;
                }
            }
            FopState::Active | FopState::RetransmitWithoutWait | FopState::RetransmitWithWait => {
                if c.lockout {
                    self.alert(Alert::Lockout);
                    return;
                }
                // N(R) must lie within NN(R) … V(S).
                let acked = c.report.wrapping_sub(self.nnr);
                if usize::from(acked) > self.sent.len() {
                    self.alert(Alert::BadReport);
                    return;
                }
                for _ in 0..acked {
                    self.sent.pop_front();
                    self.stats.acknowledged += 1;
                }
                self.nnr = c.report;
                if acked > 0 {
                    self.count = 1;
                    self.deadline = if self.sent.is_empty() {
                        None
                    } else {
                        Some(now + self.t1)
                    };
                }
                if c.wait {
                    self.state = FopState::RetransmitWithWait;
                } else if c.retransmit {
                    // Go back once per loss seen: the flag stays up in every CLCW until the
                    // missing frame arrives, and the timer covers a lost retransmission.
                    if (acked > 0 || self.state != FopState::RetransmitWithoutWait)
                        && !self.sent.is_empty()
                    {
                        if self.count >= self.limit {
                            self.alert(Alert::Limit);
                            return;
                        }
                        self.go_back(now);
                    }
                    self.state = FopState::RetransmitWithoutWait;
                } else {
                    self.state = FopState::Active;
                }
            }
        }
    }

    /// Checks the timer at `now`: on expiry the frames not acknowledged (or the control
    /// command) go again, or past the transmission limit an alert.
    pub fn tick(&mut self, now: f64) {
        let Some(t) = self.deadline else {
            return;
        };
        if now < t {
            return;
        }
        self.stats.timeouts += 1;
        if self.count >= self.limit {
            self.alert(Alert::Limit);
            return;
        }
        if let Some((_, due)) = &mut self.bc {
            *due = true;
            self.count += 1;
            self.deadline = Some(now + self.t1);
            return;
        }
        if self.state == FopState::RetransmitWithWait {
            // Still waiting: count it, send nothing.
            self.count += 1;
            self.deadline = Some(now + self.t1);
            return;
        }
        self.go_back(now);
        self.state = FopState::RetransmitWithoutWait;
    }
}
