use super::*;
use proptest::prelude::*;
use proptest::test_runner::{Config, RngAlgorithm, TestRng, TestRunner};

use crate::protocol::pus::{
    FSW_APID, TcBytes, decode_tc, encode_tc, encode_tc_raw, is_counted, is_function, tc_type,
};

/// A telecommand that decoded, as these tests look at it.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Accepted {
    seq: u16,
    command: Command,
}

/// A refused telecommand: its sequence count when it could be told.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Rejection {
    seq: Option<u16>,
    reason: Reject,
}

fn encode(seq: u16, c: &Command) -> TcBytes {
    encode_tc(seq, c)
}

/// The telecommand carrying opcode byte `op` and a whole argument field, as the ground
/// would send it: a function's opcode first; an unknown opcode as a function.
fn encode_raw(op: u8, seq: u16, args: [u8; ARGS_LEN]) -> TcBytes {
    match Opcode::from_u8(op) {
        // Services 3 and 20: the count N (1) first.
        Some(o) if is_counted(o) => {
            let mut app = [0u8; 1 + ARGS_LEN];
            app[0] = 1;
            app[1..].copy_from_slice(&args);
            encode_tc_raw(FSW_APID, seq, tc_type(o), &app)
        }
        Some(o) if !is_function(o) => encode_tc_raw(FSW_APID, seq, tc_type(o), &args),
        _ => {
            let mut app = [0u8; 1 + ARGS_LEN];
            app[0] = op;
            app[1..].copy_from_slice(&args);
            encode_tc_raw(FSW_APID, seq, tc_type(Opcode::Gripper), &app)
        }
    }
}

fn decode(bytes: &[u8], mode: Mode, params: &Params) -> Result<Accepted, Rejection> {
    decode_tc(bytes, mode, params)
        .map(|t| Accepted {
            seq: t.request.seq(),
            command: t.command,
        })
        .map_err(|r| Rejection {
            seq: (r.request != crate::protocol::pus::RequestId::NONE).then_some(r.request.seq()),
            reason: r.reason,
        })
}

fn p() -> Params {
    Params::new()
}

fn reason(bytes: &[u8], mode: Mode) -> Reject {
    decode(bytes, mode, &p()).unwrap_err().reason
}

fn bad(opcode: Opcode, index: u8, why: ArgError) -> Reject {
    Reject::BadArgument {
        arg: ArgRef { opcode, index },
        why,
    }
}

/// A mode each command is allowed in.
fn home(c: &Command) -> Mode {
    Mode::ALL
        .into_iter()
        .find(|m| c.allowed_in(*m))
        .expect("every command is allowed somewhere")
}

/// Every command once, with values that are exact on the link.
fn every_command() -> [Command; 14] {
    [
        Command::NoOp {},
        Command::SetMode {
            mode: Mode::TwoArmCarry,
        },
        Command::SetParam {
            param: ParamId::TipKd,
            value: 12.5,
        },
        Command::SetStationPoint {
            x: 0.5,
            y: -1.25,
            theta: 1234.0 * THETA_RAD_PER_COUNT,
        },
        Command::Gripper {
            index: 1,
            extend: true,
        },
        Command::SetSqueeze { force: 2.5 },
        Command::ClearFaults {},
        Command::ResetStats {},
        Command::HkEnable { structure: 2 },
        Command::HkDisable { structure: 0 },
        Command::HkInterval {
            structure: 1,
            interval: 2.5,
        },
        Command::ReportParam {
            param: ParamId::SqueezeMax,
        },
        Command::TimeReportRate { exponent: 15 },
        Command::MoveObject {
            dx: 500.0 * OBJECT_MOVE_M_PER_COUNT,
            dy: -1234.0 * OBJECT_MOVE_M_PER_COUNT,
            dtheta: 1000.0 * THETA_RAD_PER_COUNT,
            duration: 550.0 * OBJECT_MOVE_S_PER_COUNT,
        },
    ]
}

#[test]
fn dictionary_is_consistent() {
    // Opcodes, names and argument names unique; every opcode byte that decodes has a row.
    for (i, a) in SPECS.iter().enumerate() {
        assert_eq!(a.opcode.spec(), *a);
        assert_eq!(Opcode::from_u8(a.opcode as u8), Some(a.opcode));
        assert_eq!(
            CommandSpec::by_name(a.name).map(|s| s.opcode),
            Some(a.opcode)
        );
        assert!(
            !a.description.trim().is_empty(),
            "{} has no description",
            a.name
        );
        assert!(a.args_len() <= ARGS_LEN && a.args.len() <= MAX_ARGS);
        assert!(
            a.name.chars().all(|c| c.is_ascii_lowercase() || c == '_'),
            "{}",
            a.name
        );
        for b in &SPECS[i + 1..] {
            assert_ne!(a.opcode, b.opcode);
            assert_ne!(a.name, b.name);
        }
        for (k, x) in a.args.iter().enumerate() {
            assert!(!x.description.trim().is_empty(), "{}.{}", a.name, x.name);
            assert!(a.args[k + 1..].iter().all(|y| y.name != x.name));
            // A real number has a unit, unless it takes its parameter's.
            if let ArgKind::Real { range, .. } = x.kind {
                assert_eq!(x.unit.is_empty(), range == Range::OfParam, "{}", x.name);
            }
            // A parameter's value needs the parameter before it.
            if let ArgKind::Real {
                range: Range::OfParam,
                ..
            } = x.kind
            {
                assert!(a.args[..k].iter().any(|y| y.kind == ArgKind::Param));
            }
        }
    }
    assert_eq!(SPECS.len(), Opcode::ALL.len());
    let decodable = (0..=u8::MAX).filter_map(Opcode::from_u8).count();
    assert_eq!(decodable, SPECS.len());
    // Each command's field types agree with its kinds: its values fit it, one per argument.
    for c in every_command() {
        let v = c.values();
        assert_eq!(v.len(), c.spec().args.len(), "{c:?}");
        assert_eq!(Command::from_values(c.opcode(), &v), Some(c));
        assert_eq!(
            Command::from_values(c.opcode(), &v[..v.len().saturating_sub(1)]).is_some(),
            v.is_empty()
        );
    }
    assert_eq!(every_command().len(), SPECS.len());
}

#[test]
fn round_trip_every_command() {
    for (i, c) in every_command().iter().enumerate() {
        let m = home(c);
        let seq = i as u16 + 100;
        let a = decode(&encode(seq, c), m, &p()).unwrap();
        assert_eq!((a.seq, a.command), (seq, *c), "{c:?}");
        // The codec alone, without the frame.
        let args = c.encode_args();
        assert_eq!(decode_args(c.opcode() as u8, &args, &p()), Ok(*c));
        assert_eq!(c.check(&p()), Ok(()));
        // The argument field is exactly the arguments, then zeros.
        assert!(args[c.spec().args_len()..].iter().all(|b| *b == 0));
    }
    // A hand-packed field reads as documented (move: i16 10⁻⁴ m, 10⁻⁴ rad, u16 10 ms).
    let mut a = [0u8; ARGS_LEN];
    a[0..2].copy_from_slice(&500i16.to_be_bytes());
    a[2..4].copy_from_slice(&(-20i16).to_be_bytes());
    a[4..6].copy_from_slice(&1000i16.to_be_bytes());
    a[6..8].copy_from_slice(&600u16.to_be_bytes());
    let Ok(Command::MoveObject {
        dx,
        dy,
        dtheta,
        duration,
    }) = decode_args(Opcode::MoveObject as u8, &a, &p())
    else {
        panic!()
    };
    assert_eq!((dx, dy, dtheta, duration), (0.05, -0.002, 0.1, 6.0));
    // A field shorter than the arguments (a framing that carries less) is refused.
    assert_eq!(
        decode_args(Opcode::MoveObject as u8, &a[..7], &p()),
        Err(Reject::ArgsTooShort { len: 7 })
    );
    assert_eq!(
        decode_args(Opcode::NoOp as u8, &[], &p()),
        Ok(Command::NoOp {})
    );
}

/// A value of `kind` at the middle of its range (or its first choice).
fn nominal(kind: ArgKind, param: ParamId) -> ArgValue {
    match kind {
        ArgKind::Real { range, .. } => {
            let (lo, hi) = range.bounds(&p(), Some(param)).unwrap();
            ArgValue::Real(0.5 * (lo + hi))
        }
        ArgKind::Mode => ArgValue::Mode(Mode::Safe),
        ArgKind::Param => ArgValue::Param(param),
        ArgKind::Index { .. } => ArgValue::Index(0),
        ArgKind::Flag => ArgValue::Flag(false),
    }
}

/// The next value past `x` on the link, away from zero in direction `dir` (±1).
fn step(wire: RealWire, x: f64, dir: f64) -> f64 {
    match wire {
        RealWire::F32 => {
            let f = x as f32;
            let up = if dir > 0.0 {
                f.next_up()
            } else {
                f.next_down()
            };
            f64::from(up)
        }
        RealWire::I16 { per_count } | RealWire::U16 { per_count } => x + dir * per_count,
    }
}

/// For every real-valued argument of every command: the range's ends and just inside them
/// are accepted, just outside them and NaN refused, naming that argument.
#[test]
fn every_range_edge_names_its_argument() {
    let param = ParamId::TipKp;
    let mut checked = 0;
    for spec in SPECS {
        for (i, a) in spec.args.iter().enumerate() {
            let ArgKind::Real { wire, range } = a.kind else {
                continue;
            };
            let (lo, hi) = range.bounds(&p(), Some(param)).unwrap();
            let with = |x: f64| {
                let mut v: ArgValues = spec.args.iter().map(|b| nominal(b.kind, param)).collect();
                v[i] = ArgValue::Real(x);
                Command::from_values(spec.opcode, &v).unwrap()
            };
            let name = format!("{}.{}", spec.name, a.name);
            for x in [lo, hi, step(wire, lo, 1.0), step(wire, hi, -1.0)] {
                let c = with(x);
                assert_eq!(c.check(&p()), Ok(()), "{name} = {x}");
                let got = decode_args(spec.opcode as u8, &c.encode_args(), &p()).unwrap();
                let back = got.values()[i];
                let ArgValue::Real(back) = back else { panic!() };
                // The link carries the nearest count, or the f32 held inside the bounds.
                let tolerance = match wire {
                    RealWire::F32 => 1e-6 * x.abs().max(1.0),
                    RealWire::I16 { per_count } | RealWire::U16 { per_count } => 0.5 * per_count,
                };
                assert!((back - x).abs() <= tolerance, "{name}: {x} → {back}");
            }
            for x in [step(wire, lo, -1.0), step(wire, hi, 1.0), -1e9, 1e9] {
                let c = with(x);
                assert_eq!(
                    c.check(&p()),
                    Err(bad(spec.opcode, i as u8, ArgError::OutOfRange)),
                    "{name} = {x}"
                );
            }
            for x in [f64::NAN, f64::INFINITY] {
                assert_eq!(
                    with(x).check(&p()),
                    Err(bad(spec.opcode, i as u8, ArgError::NotFinite)),
                    "{name} = {x}"
                );
            }
            checked += 1;
        }
    }
    // set_param.value, set_station_point.{x,y,theta}, set_squeeze.force, hk_interval.interval,
    // move_object × 4.
    assert_eq!(checked, 10);
}

/// The same edges written out by hand on the wire, apart from the table.
#[test]
fn malformed_arguments_rejected_with_reason() {
    let m = Mode::Idle;
    let raw = |op: Opcode, a: [u8; ARGS_LEN]| encode_raw(op as u8, 1, a);
    let f32_at = |off: usize, v: f32| {
        let mut a = [0u8; ARGS_LEN];
        a[off..off + 4].copy_from_slice(&v.to_be_bytes());
        a
    };
    // Opcodes and unused bytes.
    for op in [0x00, 0x0F, 0x7F, 0xFF] {
        assert_eq!(
            reason(&encode_raw(op, 1, [0; ARGS_LEN]), m),
            Reject::UnknownOpcode(op)
        );
    }
    let mut a = [0u8; ARGS_LEN];
    a[9] = 1;
    assert_eq!(reason(&raw(Opcode::NoOp, a), m), Reject::UnusedArgsNonZero);
    // Codes.
    let mut a = [0u8; ARGS_LEN];
    a[0] = 8;
    assert_eq!(
        reason(&raw(Opcode::SetMode, a), m),
        bad(Opcode::SetMode, 0, ArgError::Unknown)
    );
    let mut a = [0u8; ARGS_LEN];
    a[0..2].copy_from_slice(&999u16.to_be_bytes());
    assert_eq!(
        reason(&raw(Opcode::SetParam, a), m),
        bad(Opcode::SetParam, 0, ArgError::Unknown)
    );
    // A parameter's value against its own bounds (TipKp: 0 to 2500).
    let tip_kp = |v: f32| {
        let mut a = f32_at(2, v);
        a[0..2].copy_from_slice(&(ParamId::TipKp as u16).to_be_bytes());
        raw(Opcode::SetParam, a)
    };
    assert!(decode(&tip_kp(2500.0), m, &p()).is_ok());
    for (v, why) in [
        (2500.001, ArgError::OutOfRange),
        (-0.001, ArgError::OutOfRange),
        (f32::NAN, ArgError::NotFinite),
    ] {
        assert_eq!(reason(&tip_kp(v), m), bad(Opcode::SetParam, 1, why), "{v}");
    }
    // Station point: x and y as f32 within ±2 m, heading i16 within ±31 416 counts.
    let sp = |a| raw(Opcode::SetStationPoint, a);
    assert!(decode(&sp(f32_at(0, 2.0)), m, &p()).is_ok());
    assert_eq!(
        reason(&sp(f32_at(0, 2.000_001)), m),
        bad(Opcode::SetStationPoint, 0, ArgError::OutOfRange)
    );
    assert_eq!(
        reason(&sp(f32_at(4, f32::INFINITY)), m),
        bad(Opcode::SetStationPoint, 1, ArgError::NotFinite)
    );
    for (th, ok) in [
        (31_416i16, true),
        (-31_416, true),
        (-31_417, false),
        (i16::MAX, false),
    ] {
        let mut a = [0u8; ARGS_LEN];
        a[8..10].copy_from_slice(&th.to_be_bytes());
        match ok {
            true => assert!(decode(&sp(a), m, &p()).is_ok(), "{th}"),
            false => assert_eq!(
                reason(&sp(a), m),
                bad(Opcode::SetStationPoint, 2, ArgError::OutOfRange)
            ),
        }
    }
    // Gripper: index below 2, a flag 0 or 1.
    let grip = |i: u8, e: u8| {
        let mut a = [0u8; ARGS_LEN];
        a[0] = i;
        a[1] = e;
        raw(Opcode::Gripper, a)
    };
    assert_eq!(
        reason(&grip(2, 1), m),
        bad(Opcode::Gripper, 0, ArgError::OutOfRange)
    );
    assert_eq!(
        reason(&grip(0, 2), m),
        bad(Opcode::Gripper, 1, ArgError::Unknown)
    );
    // Squeeze: 0 to the live SqueezeMax (5 N at start).
    let carry = Mode::TwoArmCarry;
    let sq = |f: f32| raw(Opcode::SetSqueeze, f32_at(0, f));
    assert!(decode(&sq(5.0), carry, &p()).is_ok());
    for (f, why) in [
        (-0.1, ArgError::OutOfRange),
        (5.01, ArgError::OutOfRange),
        (f32::NAN, ArgError::NotFinite),
    ] {
        assert_eq!(
            reason(&sq(f), carry),
            bad(Opcode::SetSqueeze, 0, why),
            "{f}"
        );
    }
    let mut looser = p();
    looser.set(ParamId::SqueezeMax, 10.0).unwrap();
    assert!(decode(&sq(5.01), carry, &looser).is_ok());
    // Object moves: each field just past its limit, either sign, names its argument.
    let mv = |dx: i16, dy: i16, th: i16, dur: u16| {
        let mut a = [0u8; ARGS_LEN];
        a[0..2].copy_from_slice(&dx.to_be_bytes());
        a[2..4].copy_from_slice(&dy.to_be_bytes());
        a[4..6].copy_from_slice(&th.to_be_bytes());
        a[6..8].copy_from_slice(&dur.to_be_bytes());
        a
    };
    let mvp = |a| raw(Opcode::MoveObject, a);
    assert!(decode(&mvp(mv(1500, -1500, 5000, 6000)), carry, &p()).is_ok());
    assert!(decode(&mvp(mv(-1500, 1500, -5000, 100)), carry, &p()).is_ok());
    for (a, index) in [
        (mv(1501, 0, 0, 500), 0),
        (mv(-1501, 0, 0, 500), 0),
        (mv(i16::MIN, 0, 0, 500), 0),
        (mv(0, 1501, 0, 500), 1),
        (mv(0, -1501, 0, 500), 1),
        (mv(0, 0, 5001, 500), 2),
        (mv(0, 0, -5001, 500), 2),
        (mv(0, 0, 0, 99), 3),
        (mv(0, 0, 0, 0), 3),
        (mv(0, 0, 0, 6001), 3),
        (mv(0, 0, 0, u16::MAX), 3),
    ] {
        assert_eq!(
            reason(&mvp(a), carry),
            bad(Opcode::MoveObject, index, ArgError::OutOfRange),
            "{a:?}"
        );
    }
    for i in 8..ARGS_LEN {
        let mut a = mv(0, 0, 0, 500);
        a[i] = 1;
        assert_eq!(reason(&mvp(a), carry), Reject::UnusedArgsNonZero);
    }
    // Mode.
    assert_eq!(reason(&sq(1.0), Mode::Idle), Reject::NotInMode(Mode::Idle));
    assert_eq!(
        reason(&grip(0, 1), Mode::TwoArmCarry),
        Reject::NotInMode(Mode::TwoArmCarry)
    );
    // Rejections after the frame checks carry the sequence number; before, they cannot.
    assert_eq!(decode(&sq(1.0), Mode::Idle, &p()).unwrap_err().seq, Some(1));
    assert_eq!(decode(&sq(1.0)[..3], m, &p()).unwrap_err().seq, None);
}

/// Which modes allow which command, written out apart from the table, and the decoder
/// rejecting the rest with the mode.
#[test]
fn commands_allowed_by_mode() {
    // Columns: Safe, Idle, StationKeep, Slew, EndpointTrack, Capture, TwoArmCarry, Release.
    let rows = [
        (Opcode::NoOp, "YYYYYYYY"),
        (Opcode::SetMode, "YYYYYYYY"),
        (Opcode::SetParam, "YYYYYYYY"),
        (Opcode::SetStationPoint, "NYYNNNNN"),
        (Opcode::Gripper, "NYNNNYNY"),
        (Opcode::SetSqueeze, "NNNNNNYN"),
        (Opcode::ClearFaults, "YYNNNNNN"),
        (Opcode::ResetStats, "YYYYYYYY"),
        (Opcode::HkEnable, "YYYYYYYY"),
        (Opcode::HkDisable, "YYYYYYYY"),
        (Opcode::HkInterval, "YYYYYYYY"),
        (Opcode::ReportParam, "YYYYYYYY"),
        (Opcode::TimeReportRate, "YYYYYYYY"),
        (Opcode::MoveObject, "NNNNNNYN"),
    ];
    assert_eq!(rows.len(), SPECS.len());
    for c in every_command() {
        let (_, row) = rows.iter().find(|(op, _)| *op == c.opcode()).unwrap();
        for (m, want) in Mode::ALL.iter().zip(row.chars()) {
            assert_eq!(c.allowed_in(*m), want == 'Y', "{c:?} in {m:?}");
            let r = decode(&encode(1, &c), *m, &p()).map(|a| a.command);
            if want == 'Y' {
                assert!(r.is_ok(), "{c:?} in {m:?}: {r:?}");
            } else {
                assert_eq!(r.unwrap_err().reason, Reject::NotInMode(*m), "{c:?}");
            }
        }
    }
}

/// Counts round to the nearest (saturating), so a limit itself can be sent and a value past
/// it cannot sneak in by rounding.
#[test]
fn object_move_quantization() {
    let sent = |dx, dy, dtheta, duration| {
        let c = Command::MoveObject {
            dx,
            dy,
            dtheta,
            duration,
        };
        decode(&encode(1, &c), Mode::TwoArmCarry, &p()).map(|a| a.command)
    };
    let Ok(Command::MoveObject { dx, duration, .. }) = sent(0.000_05, 0.0, 0.0, 0.995) else {
        panic!()
    };
    // 0.05 mm rounds up to one count; half a count under the shortest duration rounds to it.
    assert_eq!((dx, duration), (1e-4, 1.0));
    let arg = |r: Result<Command, Rejection>| match r {
        Err(Rejection {
            reason: Reject::BadArgument { arg, .. },
            ..
        }) => arg.name(),
        other => panic!("{other:?}"),
    };
    assert_eq!(arg(sent(0.150_06, 0.0, 0.0, 5.0)), "dx");
    assert_eq!(arg(sent(0.0, -1e9, 0.0, 5.0)), "dy");
    assert_eq!(arg(sent(0.0, 0.0, 0.500_06, 5.0)), "dtheta");
    assert_eq!(arg(sent(0.0, 0.0, 0.0, -5.0)), "duration");
    // NaN quantizes to 0 on the link: the ground's check refuses it first.
    let nan = Command::move_object(ObjectMove {
        dx: 0.0,
        dy: 0.0,
        dtheta: 0.0,
        duration: f64::NAN,
    });
    assert_eq!(
        nan.check(&p()),
        Err(bad(Opcode::MoveObject, 3, ArgError::NotFinite))
    );
}

#[test]
fn parameter_bounds_are_sendable() {
    let min_on = |v: f64| {
        encode(
            1,
            &Command::SetParam {
                param: ParamId::ValveMinOn,
                value: v,
            },
        )
    };
    // 0.05 is not exact in f32 (it rounds up) but is the bound: accepted, held at 0.05.
    assert!(f64::from(0.05f32) > 0.05);
    let a = decode(&min_on(0.05), Mode::Safe, &p()).unwrap();
    assert_eq!(
        a.command,
        Command::SetParam {
            param: ParamId::ValveMinOn,
            value: 0.05
        }
    );
    assert_eq!(
        reason(&min_on(0.0501), Mode::Safe),
        bad(Opcode::SetParam, 1, ArgError::OutOfRange)
    );
}

#[test]
fn text_names_arguments_units_and_ranges() {
    let t = |c: &Command| std::format!("{}", c.args_text());
    assert_eq!(
        t(&Command::move_object(ObjectMove {
            dx: 0.05,
            dy: -0.0123,
            dtheta: 0.1,
            duration: 5.0,
        })),
        "dx=0.0500 m dy=-0.0123 m dtheta=0.1000 rad duration=5.00 s"
    );
    assert_eq!(
        t(&Command::SetParam {
            param: ParamId::GasLowPressure,
            value: 4e5
        }),
        "param=GasLowPressure value=400000 Pa"
    );
    assert_eq!(
        t(&Command::Gripper {
            index: 1,
            extend: false
        }),
        "index=1 extend=false"
    );
    assert_eq!(t(&Command::SetMode { mode: Mode::Slew }), "mode=slew");
    assert_eq!(t(&Command::NoOp {}), "");
    let r = |c: Command| std::format!("{}", c.check(&p()).unwrap_err());
    assert_eq!(
        r(Command::SetSqueeze { force: 6.0 }),
        "argument `force` of set_squeeze is outside its range (0 N to the value of \
         parameter SqueezeMax)"
    );
    assert_eq!(
        r(Command::move_object(ObjectMove {
            dx: 1.0,
            dy: 0.0,
            dtheta: 0.0,
            duration: 5.0
        })),
        "argument `dx` of move_object is outside its range (±0.15 m)"
    );
    assert_eq!(
        r(Command::move_object(ObjectMove {
            dx: 0.0,
            dy: 0.0,
            dtheta: 0.0,
            duration: 0.5
        })),
        "argument `duration` of move_object is outside its range (1 to 60 s)"
    );
}

#[test]
fn rejections_encode_and_read_as_sentences() {
    let all = [
        Reject::TooShort { len: 3 },
        Reject::TooLong { len: 70_000 },
        Reject::BadCrc,
        Reject::BadHeader,
        Reject::UnknownOpcode(0x7F),
        bad(Opcode::MoveObject, 3, ArgError::OutOfRange),
        Reject::UnusedArgsNonZero,
        Reject::Param(ParamError::OutOfBounds),
        Reject::NotInMode(Mode::Capture),
        Reject::Mode(ModeReject::GasLow),
        Reject::Duplicate {
            failed: None,
            first: 0,
        },
        Reject::Duplicate {
            failed: Some(11),
            first: 0xBEEF,
        },
        Reject::Duplicate {
            failed: None,
            first: 0xFFFF,
        },
        Reject::ArgsTooShort { len: 2 },
        Reject::WrongApid(0x7FF),
        Reject::UnknownService {
            service: 9,
            subtype: 4,
        },
        Reject::ScheduleFull,
        Reject::ReleasePast { index: 3 },
        Reject::Nested,
        Reject::NotScheduled { seq: 0x3FFF },
        Reject::BadCount(9),
        Reject::AlreadyScheduled { seq: 77 },
        Reject::ReleaseDisabled,
        Reject::UplinkFull,
        Reject::NoSubSchedule(2),
        Reject::BadTimeCode(0x1F),
    ];
    for r in all {
        let back = Reject::decode(&r.encode()).unwrap();
        match r {
            // Lengths saturate at u16.
            Reject::TooLong { .. } => assert_eq!(back, Reject::TooLong { len: 65_535 }),
            _ => assert_eq!(back, r),
        }
        assert_eq!(r.encode()[0], r.code());
        let s = std::format!("{r}");
        assert!(
            !s.is_empty() && !s.contains("::") && !s.contains('{'),
            "{s}"
        );
    }
    assert_eq!(Reject::decode(&[8, 0, 0, 0]), None);
    assert_eq!(Reject::decode(&[6, Opcode::NoOp as u8, 0, 3]), None);
    assert_eq!(
        std::format!("{}", Reject::NotInMode(Mode::Idle)),
        "the command is not allowed in mode idle"
    );
}

/// 20 000 cases from a fixed seed, nothing persisted: the same cases every run.
fn seeded_runner(seed: u8) -> TestRunner {
    TestRunner::new_with_rng(
        Config {
            cases: 20_000,
            failure_persistence: None,
            ..Config::default()
        },
        TestRng::from_seed(RngAlgorithm::ChaCha, &[seed; 32]),
    )
}

/// Random bytes of every length 0..=40, fixed seed: the decoder never panics, anything shorter
/// than a telecommand is a length rejection, and anything it accepts re-encodes to the same
/// command.
#[test]
fn random_bytes_never_panic() {
    let mut runner = seeded_runner(7);
    let params = p();
    runner
        .run(
            &(proptest::collection::vec(any::<u8>(), 0..=40), 0u8..8),
            |(bytes, mode)| {
                let mode = Mode::from_u8(mode).unwrap();
                match decode(&bytes, mode, &params) {
                    Ok(a) => {
                        let again = decode(&encode(a.seq, &a.command), mode, &params);
                        prop_assert_eq!(again, Ok(a));
                    }
                    Err(r) => {
                        if bytes.len() < crate::protocol::pus::TC_MIN_LEN {
                            prop_assert_eq!(r.reason, Reject::TooShort { len: bytes.len() });
                        }
                    }
                }
                Ok(())
            },
        )
        .unwrap();
    // Random argument fields of every opcode exercise the codec; accepted ones re-encode.
    let mut runner = seeded_runner(11);
    runner
        .run(
            &(0u8..16, any::<u16>(), any::<[u8; ARGS_LEN]>(), 0u8..8),
            |(op, seq, args, mode)| {
                let mode = Mode::from_u8(mode).unwrap();
                match decode(&encode_raw(op, seq, args), mode, &params) {
                    Ok(a) => {
                        let again = decode(&encode(a.seq, &a.command), mode, &params);
                        prop_assert_eq!(again, Ok(a));
                        prop_assert_eq!(decode_args(op, &args, &params), Ok(a.command));
                    }
                    Err(r) => {
                        prop_assert_eq!(r.seq, Some(seq % crate::protocol::pus::SEQ_MODULO));
                        let frame_error = matches!(
                            r.reason,
                            Reject::TooShort { .. } | Reject::TooLong { .. } | Reject::BadCrc
                        );
                        prop_assert!(!frame_error, "frame error on a well-framed packet");
                        let s = std::format!("{}", r.reason);
                        prop_assert!(!s.is_empty());
                    }
                }
                Ok(())
            },
        )
        .unwrap();
    // Object moves around their limits: accepted exactly when every field is in range (else
    // the first field out of range is named), and an accepted one re-encodes to its bytes.
    let mut runner = seeded_runner(13);
    runner
        .run(
            &(
                -1600i16..=1600,
                -1600i16..=1600,
                -5100i16..=5100,
                50u16..=6100,
                0u8..8,
            ),
            |(dx, dy, th, dur, mode)| {
                let mode = Mode::from_u8(mode).unwrap();
                let mut a = [0u8; ARGS_LEN];
                a[0..2].copy_from_slice(&dx.to_be_bytes());
                a[2..4].copy_from_slice(&dy.to_be_bytes());
                a[4..6].copy_from_slice(&th.to_be_bytes());
                a[6..8].copy_from_slice(&dur.to_be_bytes());
                let b = encode_raw(Opcode::MoveObject as u8, 9, a);
                let first_bad = [
                    dx.abs() > 1500,
                    dy.abs() > 1500,
                    th.abs() > 5000,
                    !(100..=6000).contains(&dur),
                ]
                .into_iter()
                .position(|bad| bad);
                let want = match first_bad {
                    Some(i) => Err(bad(Opcode::MoveObject, i as u8, ArgError::OutOfRange)),
                    None if mode != Mode::TwoArmCarry => Err(Reject::NotInMode(mode)),
                    None => Ok(()),
                };
                let got = decode(&b, mode, &params);
                prop_assert_eq!(got.map(|_| ()).map_err(|r| r.reason), want);
                if let Ok(acc) = got {
                    let again = decode(&encode(acc.seq, &acc.command), mode, &params);
                    prop_assert_eq!(again, Ok(acc));
                }
                Ok(())
            },
        )
        .unwrap();
}

/// The flag's two values and nothing else: retract (0) is a value, not an unknown one.
#[test]
fn gripper_flag_decodes_both_values_and_refuses_others() {
    let op = Opcode::Gripper as u8;
    assert_eq!(
        decode_args(op, &[1, 0], &p()),
        Ok(Command::Gripper {
            index: 1,
            extend: false
        })
    );
    assert_eq!(
        decode_args(op, &[0, 1], &p()),
        Ok(Command::Gripper {
            index: 0,
            extend: true
        })
    );
    assert_eq!(
        decode_args(op, &[0, 2], &p()),
        Err(bad(Opcode::Gripper, 1, ArgError::Unknown))
    );
}

/// An index's range is written from its count: two grippers are 0 and 1.
#[test]
fn index_range_text_is_zero_to_count_minus_one() {
    assert_eq!(GRIPPER_COUNT, 2);
    let index = &Opcode::Gripper.spec().args[0];
    assert_eq!(index.name, "index");
    assert_eq!(
        index.range_text().map(|t| t.to_string()).as_deref(),
        Some("0 to 1")
    );
    // The flag is not a range.
    assert!(Opcode::Gripper.spec().args[1].range_text().is_none());
}

/// A command's name is its table entry's, written out.
#[test]
fn command_names_written_out() {
    assert_eq!(Command::NoOp {}.name(), "noop");
    assert_eq!(
        Command::Gripper {
            index: 0,
            extend: true
        }
        .name(),
        "gripper"
    );
    assert_eq!(
        Command::move_object(ObjectMove {
            dx: 0.0,
            dy: 0.0,
            dtheta: 0.0,
            duration: 1.0
        })
        .name(),
        "move_object"
    );
}

/// Decimal places sampled on both sides of the 0.999 threshold and at the cap of nine.
#[test]
fn decimals_at_its_threshold_and_cap() {
    assert_eq!(decimals(1.0), 0);
    assert_eq!(decimals(0.999), 0);
    assert_eq!(decimals(0.9989), 1);
    assert_eq!(decimals(0.01), 2);
    assert_eq!(decimals(1e-9), 9);
    // Finer than a nanounit still shows nine places, never ten.
    assert_eq!(decimals(1e-12), 9);
    assert_eq!(decimals(0.0), 9);
}

/// Every downlink code of an argument error, written out, and the codes around them.
#[test]
fn arg_error_codes_written_out() {
    assert_eq!(ArgError::from_u8(0), None);
    assert_eq!(ArgError::from_u8(1), Some(ArgError::Unknown));
    assert_eq!(ArgError::from_u8(2), Some(ArgError::NotFinite));
    assert_eq!(ArgError::from_u8(3), Some(ArgError::OutOfRange));
    assert_eq!(ArgError::from_u8(4), None);
}

/// The command table's PUS column: the standard's services and subtypes for the commands that
/// have one (test 17,1; housekeeping 3,5 / 3,6 / 3,31; parameters 20,1 / 20,3), a function
/// (8,1) for the rest; no two non-function commands share a type, so the uplink's type alone
/// names the command.
#[test]
fn each_command_has_its_pus_type_in_the_table() {
    let standard = [
        (Opcode::NoOp, (17, 1)),
        (Opcode::HkEnable, (3, 5)),
        (Opcode::HkDisable, (3, 6)),
        (Opcode::HkInterval, (3, 31)),
        (Opcode::ReportParam, (20, 1)),
        (Opcode::TimeReportRate, (9, 1)),
        (Opcode::SetParam, (20, 3)),
    ];
    for op in Opcode::ALL {
        let want = standard
            .iter()
            .find(|(o, _)| o == op)
            .map_or((8, 1), |(_, t)| *t);
        assert_eq!(op.spec().pus, want, "{op:?}");
        let t = tc_type(*op);
        assert_eq!((t.type_id, t.subtype_id), want, "{op:?}");
        assert_eq!(is_function(*op), want == (8, 1), "{op:?}");
    }
    for a in Opcode::ALL {
        for b in Opcode::ALL {
            if a != b && !is_function(*a) {
                assert_ne!(a.spec().pus, b.spec().pus, "{a:?} and {b:?}");
            }
        }
    }
}
