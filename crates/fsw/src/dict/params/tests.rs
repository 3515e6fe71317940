use super::*;

#[test]
fn table_is_consistent() {
    for (i, s) in SPECS.iter().enumerate() {
        assert_eq!(s.id as usize, i);
        assert_eq!(ParamId::from_u16(i as u16), Some(s.id));
        assert!(s.min <= s.default && s.default <= s.max, "{}", s.name);
    }
    assert_eq!(ParamId::from_u16(PARAM_COUNT as u16), None);
    assert_eq!(ParamId::ALL.len(), PARAM_COUNT);
    for (i, a) in SPECS.iter().enumerate() {
        assert_eq!(ParamId::from_name(a.name), Some(a.id));
        assert!(
            !a.description.trim().is_empty(),
            "{} has no description",
            a.name
        );
        assert!(!a.unit.is_empty(), "{} has no unit", a.name);
        for b in &SPECS[i + 1..] {
            assert_ne!(a.name, b.name);
        }
    }
    assert_eq!(ParamId::from_name("Kp"), None);
    assert_eq!(
        ParamError::from_u8(ParamError::OutOfBounds as u8),
        Some(ParamError::OutOfBounds)
    );
}

/// Each reason's downlink code reads back as itself, and says what it is.
#[test]
fn param_errors_round_trip_their_codes_and_say_why() {
    for e in [ParamError::NotFinite, ParamError::OutOfBounds] {
        assert_eq!(ParamError::from_u8(e as u8), Some(e));
    }
    assert_eq!(ParamError::from_u8(0), None);
    assert_eq!(ParamError::from_u8(3), None);
    assert_eq!(
        std::format!("{}", ParamError::NotFinite),
        "the value is not a finite number"
    );
    assert_eq!(
        std::format!("{}", ParamError::OutOfBounds),
        "the value is outside the parameter's bounds"
    );
}

/// Every parameter takes its own bounds and refuses the nearest values past them.
#[test]
fn each_parameter_takes_its_bounds_and_nothing_past_them() {
    for &id in ParamId::ALL {
        let s = id.spec();
        assert_eq!(s.accepts(s.min), Ok(()), "{id:?}");
        assert_eq!(s.accepts(s.max), Ok(()), "{id:?}");
        assert_eq!(s.accepts(s.max.next_up()), Err(ParamError::OutOfBounds));
        assert_eq!(s.accepts(s.min.next_down()), Err(ParamError::OutOfBounds));
    }
}

#[test]
fn set_honours_bounds() {
    let mut p = Params::new();
    assert_eq!(p.get(ParamId::TipKp), 100.0);
    assert_eq!(p.set(ParamId::TipKp, 400.0), Ok(()));
    assert_eq!(p.get(ParamId::TipKp), 400.0);
    assert_eq!(p.set(ParamId::TipKp, 2500.1), Err(ParamError::OutOfBounds));
    assert_eq!(p.set(ParamId::TipKp, -1.0), Err(ParamError::OutOfBounds));
    assert_eq!(p.set(ParamId::TipKp, f64::NAN), Err(ParamError::NotFinite));
    assert_eq!(
        p.set(ParamId::TipKp, f64::INFINITY),
        Err(ParamError::NotFinite)
    );
    assert_eq!(p.get(ParamId::TipKp), 400.0);
    assert_eq!(p.set(ParamId::ValveMinOn, 0.001), Ok(()));
}
