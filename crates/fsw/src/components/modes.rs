//! Operating modes: a state machine with guarded transitions, commanded or automatic.
//!
//! # Modes
//!
//! | mode | valves | arms |
//! |---|---|---|
//! | Safe | shut | limp (zero torque), grippers retracted |
//! | Idle | shut | hold their joint angles |
//! | StationKeep | base pose held by thrusters | hold or follow joint trajectories |
//! | Slew | base/centre-of-mass trajectory by thrusters | hold |
//! | EndpointTrack | shut (base free-floating) | both tips follow trajectories (augmented Jacobian) |
//! | Capture | intercept the target | reach and grasp |
//! | TwoArmCarry | as needed | closed chain: object trajectory + squeeze |
//! | Release | hold base | open grippers, back away |
//!
//! With one arm disabled (FDIR's dead-motor monitor: that arm limp), every mode goes on with the
//! other arm, in the same degraded way — Capture gives it the cup, an object hangs on its pin —
//! except TwoArmCarry, which needs both: there the executive asks for Safe (rule 1 below), as
//! it does in Capture and EndpointTrack with both arms disabled.
//!
//! # Commanded transitions (from → to: guard)
//!
//! - any → Safe: always allowed (except Safe → Safe).
//! - Safe → Idle: no fault latched.
//! - Idle → StationKeep, Slew: estimator healthy, gas ok.
//! - Idle → EndpointTrack: estimator healthy.
//! - StationKeep → Slew: estimator healthy, gas ok.
//! - StationKeep → EndpointTrack: estimator healthy.
//! - StationKeep → Capture: estimator healthy, gas ok, target tracked, no gripper engaged.
//! - StationKeep, Slew, EndpointTrack → Idle: no gripper engaged (nothing held).
//! - Slew, EndpointTrack → StationKeep: estimator healthy, gas ok.
//! - Capture → StationKeep (abort): no gripper engaged.
//! - Capture → TwoArmCarry: both grippers engaged.
//! - Capture, TwoArmCarry → Release: always.
//! - Release → StationKeep: no gripper engaged, estimator healthy, gas ok.
//! - Release → Idle: no gripper engaged.
//! - every other pair is not reachable; a command to the current mode is refused.
//!
//! # Automatic transitions (checked in this order each slow cycle, and in the fast cycle a
//! gripper's switch changes)
//!
//! 1. Not Safe, and FDIR requests Safe (or the mode is short of arms, above) → Safe.
//! 2. A thrusting or estimator-driven mode (StationKeep, Slew, EndpointTrack, Capture, TwoArmCarry,
//!    Release) with the estimator unhealthy → Safe.
//! 3. StationKeep, Slew or Capture with gas not ok → Idle if nothing is held, else Release.
//! 4. Capture with both grippers engaged → TwoArmCarry (capture complete).
//! 5. Release with no gripper engaged and the back-away done → StationKeep (station point where
//!    the base then is); with gas not ok → Idle without waiting.
//! 6. Slew with the slew complete → StationKeep.

use crate::base::time::Instant;
use crate::dict::cmd::{Command, Reject};
use crate::dict::events::{EventArgs, EventLog};
pub use crate::dict::mode::{Mode, ModeReject, ModeSet};

/// What the guards look at, sampled each cycle by the caller.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Facts {
    /// The estimator's covariance and innovations are within bounds.
    pub estimator_healthy: bool,
    /// Tank pressure above the gas-low threshold.
    pub gas_ok: bool,
    /// Grippers whose switches say "engaged" (0–2).
    pub grippers_engaged: u8,
    /// Vision has a fresh track of the capture target.
    pub target_tracked: bool,
    /// A fault is latched (FDIR); cleared by command.
    pub fault_latched: bool,
    /// FDIR asks for Safe now.
    pub safe_requested: bool,
    /// The slew trajectory has finished.
    pub slew_complete: bool,
    /// The release's back-away from the object has finished.
    pub release_complete: bool,
}

impl Facts {
    /// Everything nominal, nothing held.
    pub const NOMINAL: Facts = Facts {
        estimator_healthy: true,
        gas_ok: true,
        grippers_engaged: 0,
        target_tracked: true,
        fault_latched: false,
        safe_requested: false,
        slew_complete: false,
        release_complete: false,
    };
}

/// Why the mode changed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Cause {
    /// A ground command.
    Commanded,
    /// An automatic rule (the number of the rule in the module documentation).
    Automatic(u8),
}

/// A mode change that happened.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Transition {
    /// Mode before.
    pub from: Mode,
    /// Mode after.
    pub to: Mode,
    /// Why.
    pub cause: Cause,
}

/// The guard of the commanded transition `from → to` under `f`: `Ok` if allowed.
pub fn check_transition(from: Mode, to: Mode, f: &Facts) -> Result<(), ModeReject> {
    use Mode::*;
    use ModeReject as R;
    let need = |ok: bool, r: ModeReject| if ok { Ok(()) } else { Err(r) };
    let est = || need(f.estimator_healthy, R::EstimatorUnhealthy);
    let gas = || need(f.gas_ok, R::GasLow);
    let empty = || need(f.grippers_engaged == 0, R::ObjectHeld);
    if from == to {
        return Err(R::AlreadyInMode);
    }
    match (from, to) {
        (_, Safe) => Ok(()),
        (Safe, Idle) => need(!f.fault_latched, R::FaultLatched),
        (Idle, StationKeep) | (Idle, Slew) | (StationKeep, Slew) => est().and_then(|_| gas()),
        (Idle, EndpointTrack) | (StationKeep, EndpointTrack) => est(),
        (StationKeep, Capture) => est()
            .and_then(|_| gas())
            .and_then(|_| need(f.target_tracked, R::TargetNotTracked))
            .and_then(|_| empty()),
        (StationKeep, Idle) | (Slew, Idle) | (EndpointTrack, Idle) => empty(),
        (Slew, StationKeep) | (EndpointTrack, StationKeep) => est().and_then(|_| gas()),
        (Capture, StationKeep) => empty(),
        (Capture, TwoArmCarry) => need(f.grippers_engaged >= 2, R::GrippersNotEngaged),
        (Capture, Release) | (TwoArmCarry, Release) => Ok(()),
        (Release, StationKeep) => empty().and_then(|_| est()).and_then(|_| gas()),
        (Release, Idle) => empty(),
        _ => Err(R::NotReachable),
    }
}

/// The automatic transition due from `m` under `f`, if any, and the number of its rule.
pub fn automatic_transition(m: Mode, f: &Facts) -> Option<(Mode, u8)> {
    use Mode::*;
    if m != Safe && f.safe_requested {
        return Some((Safe, 1));
    }
    if m.needs_estimator() && !f.estimator_healthy {
        return Some((Safe, 2));
    }
    if matches!(m, StationKeep | Slew | Capture) && !f.gas_ok {
        return Some((
            if f.grippers_engaged == 0 {
                Idle
            } else {
                Release
            },
            3,
        ));
    }
    match m {
        Capture if f.grippers_engaged >= 2 => Some((TwoArmCarry, 4)),
        Release if f.grippers_engaged == 0 && !f.gas_ok => Some((Idle, 5)),
        Release if f.grippers_engaged == 0 && f.release_complete => Some((StationKeep, 5)),
        Slew if f.slew_complete => Some((StationKeep, 6)),
        _ => None,
    }
}

/// Keeps the current mode and applies transitions.
#[derive(Clone, Copy, Debug)]
pub struct ModeManager {
    mode: Mode,
    changes: u32,
}

impl Default for ModeManager {
    fn default() -> Self {
        Self::new()
    }
}

impl ModeManager {
    /// Starts in Safe.
    pub const fn new() -> Self {
        Self {
            mode: Mode::Safe,
            changes: 0,
        }
    }

    /// The current mode.
    pub const fn mode(&self) -> Mode {
        self.mode
    }

    /// Mode changes since start.
    pub const fn changes(&self) -> u32 {
        self.changes
    }

    /// Whether a command to go to `to` would be accepted now (no change made).
    pub fn can_command(&self, to: Mode, f: &Facts) -> Result<(), ModeReject> {
        check_transition(self.mode, to, f)
    }

    /// A commanded transition: applied if its guard passes, else refused with the reason.
    pub fn command(&mut self, to: Mode, f: &Facts) -> Result<Transition, ModeReject> {
        check_transition(self.mode, to, f)?;
        Ok(self.go(to, Cause::Commanded))
    }

    /// Handles a command it owns: `set_mode`, whose guard is checked on `f`; a refusal raises
    /// `mode_rejected` and fails the command with its reason. The transition made, if any.
    pub fn handle<const Q: usize>(
        &mut self,
        c: &Command,
        f: &Facts,
        now: Instant,
        events: &mut EventLog<Q>,
    ) -> Result<Option<Transition>, Reject> {
        let Command::SetMode { mode } = *c else {
            return Ok(None);
        };
        match self.command(mode, f) {
            Ok(t) => Ok(Some(t)),
            Err(reason) => {
                events.emit(now, EventArgs::ModeRejected { to: mode, reason });
                Err(Reject::Mode(reason))
            }
        }
    }

    /// Applies the automatic transition due now, if any (at most one per call).
    pub fn step(&mut self, f: &Facts) -> Option<Transition> {
        let (to, rule) = automatic_transition(self.mode, f)?;
        Some(self.go(to, Cause::Automatic(rule)))
    }

    fn go(&mut self, to: Mode, cause: Cause) -> Transition {
        let t = Transition {
            from: self.mode,
            to,
            cause,
        };
        self.mode = to;
        self.changes = self.changes.wrapping_add(1);
        t
    }
}

#[cfg(test)]
mod tests;
