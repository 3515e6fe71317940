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
