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
mod tests {
    use super::*;
    use Mode::*;

    /// The expected outcome of every commanded pair under nominal facts (nothing held), written
    /// out independently of `check_transition`: `Y` allowed, `N` not reachable, `A` already in mode,
    /// `G` refused until both grippers are engaged.
    /// Rows: from; columns: to; order Safe Idle SK Slew ET Capture Carry Release.
    const EXPECTED: [&str; 8] = [
        "AYNNNNNN", // Safe
        "YAYYYNNN", // Idle
        "YYAYYYNN", // StationKeep
        "YYYANNNN", // Slew
        "YYYNANNN", // EndpointTrack
        "YNYNNAGY", // Capture
        "YNNNNNAY", // TwoArmCarry
        "YYYNNNNA", // Release
    ];

    /// Which modes fly on the estimate, written out: all but Safe and Idle.
    #[test]
    fn the_modes_that_need_the_estimator() {
        let table = [
            (Safe, false),
            (Idle, false),
            (StationKeep, true),
            (Slew, true),
            (EndpointTrack, true),
            (Capture, true),
            (TwoArmCarry, true),
            (Release, true),
        ];
        for (m, want) in table {
            assert_eq!(m.needs_estimator(), want, "{m:?}");
        }
    }

    /// Every refusal's downlink code reads back as itself; codes outside 1–8 are none.
    #[test]
    fn refusal_codes_round_trip() {
        use ModeReject::*;
        let all = [
            AlreadyInMode,
            NotReachable,
            FaultLatched,
            EstimatorUnhealthy,
            GasLow,
            TargetNotTracked,
            GrippersNotEngaged,
            ObjectHeld,
        ];
        for (k, r) in all.iter().enumerate() {
            assert_eq!(*r as u8, k as u8 + 1);
            assert_eq!(ModeReject::from_u8(*r as u8), Some(*r));
        }
        assert_eq!(ModeReject::from_u8(0), None);
        assert_eq!(ModeReject::from_u8(9), None);
    }

    /// Asking whether a command would pass gives the command's own answer and changes nothing.
    #[test]
    fn can_command_answers_as_command_would_without_acting() {
        let mut m = ModeManager::new();
        assert_eq!(
            m.can_command(Safe, &Facts::NOMINAL),
            Err(ModeReject::AlreadyInMode)
        );
        assert_eq!(
            m.can_command(StationKeep, &Facts::NOMINAL),
            Err(ModeReject::NotReachable)
        );
        assert_eq!(m.can_command(Idle, &Facts::NOMINAL), Ok(()));
        assert_eq!(m.mode(), Safe, "asking changes nothing");
        assert!(m.command(Idle, &Facts::NOMINAL).is_ok());
        let sick = Facts {
            estimator_healthy: false,
            ..Facts::NOMINAL
        };
        assert_eq!(
            m.can_command(StationKeep, &sick),
            Err(ModeReject::EstimatorUnhealthy)
        );
        assert_eq!(
            m.can_command(StationKeep, &sick),
            m.command(StationKeep, &sick).map(|_| ())
        );
        assert_eq!(m.mode(), Idle);
        assert_eq!(m.changes(), 1);
    }

    #[test]
    fn every_pair_under_nominal_facts() {
        let f = Facts::NOMINAL;
        let mut allowed = 0;
        for (i, from) in Mode::ALL.iter().enumerate() {
            for (j, to) in Mode::ALL.iter().enumerate() {
                let want = match EXPECTED[i].as_bytes()[j] {
                    b'Y' => Ok(()),
                    b'N' => Err(ModeReject::NotReachable),
                    b'A' => Err(ModeReject::AlreadyInMode),
                    b'G' => Err(ModeReject::GrippersNotEngaged),
                    _ => unreachable!(),
                };
                assert_eq!(check_transition(*from, *to, &f), want, "{from:?} -> {to:?}");
                // The manager agrees with the table and moves only when allowed.
                let mut m = ModeManager {
                    mode: *from,
                    changes: 0,
                };
                let r = m.command(*to, &f);
                assert_eq!(r.is_ok(), want.is_ok());
                assert_eq!(m.mode(), if want.is_ok() { *to } else { *from });
                allowed += usize::from(want.is_ok());
            }
        }
        assert_eq!(allowed, 24);
    }

    /// Every allowed transition fails with the right reason when one of its guard facts fails.
    #[test]
    fn guards_refuse_with_reason() {
        use ModeReject as R;
        let with = |g: fn(&mut Facts)| {
            let mut f = Facts::NOMINAL;
            g(&mut f);
            f
        };
        let no_est = with(|f| f.estimator_healthy = false);
        let no_gas = with(|f| f.gas_ok = false);
        let no_target = with(|f| f.target_tracked = false);
        let holding = with(|f| f.grippers_engaged = 1);
        let both = with(|f| f.grippers_engaged = 2);
        let fault = with(|f| f.fault_latched = true);
        let cases: &[(Mode, Mode, Facts, Result<(), ModeReject>)] = &[
            (Safe, Idle, fault, Err(R::FaultLatched)),
            (Idle, StationKeep, no_est, Err(R::EstimatorUnhealthy)),
            (Idle, StationKeep, no_gas, Err(R::GasLow)),
            (Idle, Slew, no_est, Err(R::EstimatorUnhealthy)),
            (Idle, Slew, no_gas, Err(R::GasLow)),
            (Idle, EndpointTrack, no_est, Err(R::EstimatorUnhealthy)),
            (Idle, EndpointTrack, no_gas, Ok(())),
            (StationKeep, Slew, no_gas, Err(R::GasLow)),
            (
                StationKeep,
                EndpointTrack,
                no_est,
                Err(R::EstimatorUnhealthy),
            ),
            (StationKeep, Capture, no_est, Err(R::EstimatorUnhealthy)),
            (StationKeep, Capture, no_gas, Err(R::GasLow)),
            (StationKeep, Capture, no_target, Err(R::TargetNotTracked)),
            (StationKeep, Capture, holding, Err(R::ObjectHeld)),
            (StationKeep, Idle, holding, Err(R::ObjectHeld)),
            (Slew, Idle, holding, Err(R::ObjectHeld)),
            (EndpointTrack, Idle, holding, Err(R::ObjectHeld)),
            (Slew, StationKeep, no_est, Err(R::EstimatorUnhealthy)),
            (EndpointTrack, StationKeep, no_gas, Err(R::GasLow)),
            (Capture, StationKeep, holding, Err(R::ObjectHeld)),
            (Capture, TwoArmCarry, holding, Err(R::GrippersNotEngaged)),
            (Capture, TwoArmCarry, both, Ok(())),
            (Capture, Release, no_est, Ok(())),
            (TwoArmCarry, Release, no_gas, Ok(())),
            (Release, StationKeep, holding, Err(R::ObjectHeld)),
            (Release, StationKeep, no_est, Err(R::EstimatorUnhealthy)),
            (Release, StationKeep, no_gas, Err(R::GasLow)),
            (Release, Idle, holding, Err(R::ObjectHeld)),
            (TwoArmCarry, Safe, holding, Ok(())),
        ];
        for (from, to, f, want) in cases {
            assert_eq!(
                check_transition(*from, *to, f),
                *want,
                "{from:?} -> {to:?} {f:?}"
            );
        }
        // Any → Safe passes whatever the facts.
        let worst = Facts {
            estimator_healthy: false,
            gas_ok: false,
            grippers_engaged: 2,
            target_tracked: false,
            fault_latched: true,
            safe_requested: true,
            slew_complete: false,
            release_complete: false,
        };
        for m in Mode::ALL.iter().filter(|m| **m != Safe) {
            assert_eq!(check_transition(*m, Safe, &worst), Ok(()));
        }
    }

    #[test]
    fn automatic_rules() {
        let f = Facts::NOMINAL;
        for m in Mode::ALL {
            assert_eq!(automatic_transition(m, &f), None, "{m:?} nominal");
            let safe = Facts {
                safe_requested: true,
                ..f
            };
            let want = if m == Safe { None } else { Some((Safe, 1)) };
            assert_eq!(automatic_transition(m, &safe), want);
            let no_est = Facts {
                estimator_healthy: false,
                ..f
            };
            let want = if m.needs_estimator() {
                Some((Safe, 2))
            } else {
                None
            };
            assert_eq!(automatic_transition(m, &no_est), want);
        }
        let no_gas = Facts { gas_ok: false, ..f };
        assert_eq!(automatic_transition(StationKeep, &no_gas), Some((Idle, 3)));
        assert_eq!(automatic_transition(Slew, &no_gas), Some((Idle, 3)));
        let no_gas_holding = Facts {
            grippers_engaged: 1,
            ..no_gas
        };
        assert_eq!(
            automatic_transition(Capture, &no_gas_holding),
            Some((Release, 3))
        );
        assert_eq!(automatic_transition(EndpointTrack, &no_gas), None);
        let both = Facts {
            grippers_engaged: 2,
            ..f
        };
        assert_eq!(automatic_transition(Capture, &both), Some((TwoArmCarry, 4)));
        assert_eq!(automatic_transition(TwoArmCarry, &both), None);
        assert_eq!(automatic_transition(Release, &both), None);
        // Let go, but still backing away: stay; backed away: station keep; no gas: Idle now.
        assert_eq!(automatic_transition(Release, &f), None);
        let backed_off = Facts {
            release_complete: true,
            ..f
        };
        assert_eq!(
            automatic_transition(Release, &backed_off),
            Some((StationKeep, 5))
        );
        let backed_off_holding = Facts {
            grippers_engaged: 1,
            ..backed_off
        };
        assert_eq!(automatic_transition(Release, &backed_off_holding), None);
        assert_eq!(automatic_transition(Release, &no_gas), Some((Idle, 5)));
        let done = Facts {
            slew_complete: true,
            ..f
        };
        assert_eq!(automatic_transition(Slew, &done), Some((StationKeep, 6)));
    }

    #[test]
    fn manager_capture_sequence() {
        let mut m = ModeManager::new();
        let mut f = Facts::NOMINAL;
        assert_eq!(m.mode(), Safe);
        m.command(Idle, &f).unwrap();
        m.command(StationKeep, &f).unwrap();
        m.command(Capture, &f).unwrap();
        assert_eq!(m.step(&f), None);
        f.grippers_engaged = 2;
        let t = m.step(&f).unwrap();
        assert_eq!(
            (t.from, t.to, t.cause),
            (Capture, TwoArmCarry, Cause::Automatic(4))
        );
        assert_eq!(m.command(StationKeep, &f), Err(ModeReject::NotReachable));
        m.command(Release, &f).unwrap();
        f.grippers_engaged = 0;
        // Let go; Release stays until the base has backed away.
        assert_eq!(m.step(&f), None);
        f.release_complete = true;
        assert_eq!(m.step(&f).map(|t| t.to), Some(StationKeep));
        assert_eq!(m.changes(), 6);
        assert_eq!(Mode::from_u8(6), Some(TwoArmCarry));
        assert_eq!(Mode::from_u8(8), None);
    }

    #[test]
    fn names_and_sets() {
        for (i, m) in Mode::ALL.iter().enumerate() {
            assert_eq!(Mode::from_name(m.name()), Some(*m));
            assert!(!Mode::NAMES[..i].contains(&m.name()), "{m:?} named twice");
        }
        assert_eq!(Mode::from_name("warp"), None);
        let s = ModeSet::of(&[Idle, Release]);
        assert!(s.contains(Idle) && s.contains(Release) && !s.contains(Safe));
        assert_eq!(s.iter().count(), 2);
        assert_eq!(ModeSet::ALL.iter().count(), 8);
        for v in 0..=u8::MAX {
            if let Some(r) = ModeReject::from_u8(v) {
                assert_eq!(r as u8, v);
            }
        }
        assert_eq!(ModeReject::from_u8(0), None);
        assert_eq!(ModeReject::from_u8(9), None);
    }
}
