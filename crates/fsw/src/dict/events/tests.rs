use super::*;
use crate::dict::cmd::ArgError;
use crate::dict::cmd::ArgRef;

/// One of every event, with arguments that use their whole width.
fn every_event() -> [EventArgs; 23] {
    use EventArgs::*;
    [
        CommandAccepted {
            opcode: Opcode::MoveObject,
            seq: 0xBEEF,
        },
        CommandRejected {
            reason: Reject::BadArgument {
                arg: ArgRef {
                    opcode: Opcode::MoveObject,
                    index: 3,
                },
                why: ArgError::OutOfRange,
            },
            seq: Sequence(Some(513)),
        },
        ModeChanged {
            from: Mode::StationKeep,
            to: Mode::Safe,
        },
        ModeRejected {
            to: Mode::Capture,
            reason: ModeReject::TargetNotTracked,
        },
        ParameterSet {
            param: ParamId::GasLowPressure,
            value: 4.5e5,
        },
        Overrun { group: 2 },
        CycleSlip {
            group: 1,
            lost: 70_000,
        },
        JointLimitApproach { joint: 3 },
        TorqueSaturation { joint: 1 },
        EstimatorDivergence { innovation: 0.25 },
        VisionLoss {},
        GasLow { pressure: 4.0e5 },
        ThrusterAnomaly {
            accel_error: 0.0125,
        },
        SlipsPersistent { slips: 7 },
        MonitorCleared {
            monitor: MonitorId::VisionLoss,
        },
        Heartbeat {
            mode: Mode::TwoArmCarry,
        },
        GripperMiss { gripper: 1 },
        BatteryLow { voltage: 19.5 },
        RvdtStuck {
            joint: 1,
            residual: -0.03,
        },
        LinkLoss { age: 0.25 },
        ThrusterWeak {
            thruster: 7,
            efficiency: 0.5,
        },
        DownlinkOverflow { dropped: 12 },
        MotorDead {
            joint: 3,
            arm: 1,
            lost: 0.97,
        },
    ]
}

#[test]
fn dictionary_is_consistent() {
    // Ids run on from 0 in table order.
    let mut want = 0u8..;
    for (n, id) in EventId::ALL.iter().enumerate() {
        assert_eq!(Some(*id as u8), want.next(), "{id:?}");
        assert_eq!(EventId::from_u8(*id as u8), Some(*id));
        let s = id.spec();
        assert_eq!((s.id, SPECS[n].id), (*id, *id));
        assert_eq!(EventId::from_name(s.name), Some(*id));
        assert!(
            s.name.chars().all(|c| c.is_ascii_lowercase() || c == '_'),
            "{}",
            s.name
        );
        assert!(
            !s.description.trim().is_empty(),
            "{} has no description",
            s.name
        );
        assert!(s.args_len() <= EVENT_ARGS_LEN);
        for other in &EventId::ALL[n + 1..] {
            assert_ne!(s.name, other.name());
        }
        // The format text names every argument once and nothing else.
        let mut named = 0;
        let mut rest = s.format;
        while let Some(open) = rest.find('{') {
            let close = rest[open..].find('}').expect("closed placeholder") + open;
            let name = &rest[open + 1..close];
            assert!(
                s.args.iter().any(|a| a.name == name),
                "{}: {{{name}}}",
                s.name
            );
            named += 1;
            rest = &rest[close + 1..];
        }
        assert_eq!(named, s.args.len(), "{}: {}", s.name, s.format);
    }
    assert_eq!(EventId::from_u8(200), None);
    assert_eq!(EventId::from_u8(EventId::ALL.len() as u8), None);
    assert_eq!(EventId::from_name("explosion"), None);
    assert_eq!(every_event().len(), EventId::ALL.len());
    for (e, id) in every_event().iter().zip(EventId::ALL) {
        assert_eq!(e.id(), *id);
    }
}

/// Every event through its downlink form and back, and its text.
#[test]
fn every_event_encodes_decodes_and_formats() {
    for (k, args) in every_event().into_iter().enumerate() {
        let e = Event {
            time: Instant::from_nanos(1_234_567_890 + k as u64),
            args,
            suppressed: k as u16,
        };
        let b = e.encode();
        assert_eq!(Event::decode(&b), Ok(e), "{args:?}");
        // The dictionary's length is where the arguments end: bytes past it are never
        // read, its last one always is.
        let n = e.id().spec().args_len();
        let a = args.encode();
        let mut past = a;
        past[n..].fill(0xA5);
        assert_eq!(EventArgs::decode(e.id(), &past), Some(args), "{args:?}");
        if n > 0 {
            let mut last = a;
            last[n - 1] ^= 0x01;
            assert_ne!(EventArgs::decode(e.id(), &last), Some(args), "{args:?}");
        }
        assert_eq!((b[0], b[1]), (e.id() as u8, e.severity() as u8));
        let text = std::format!("{args}");
        assert!(!text.contains('{') && !text.contains('}'), "{text}");
        for (bit, i) in [(0x01, 10), (0x80, 17)] {
            let mut bad = b;
            bad[i] ^= bit;
            assert_eq!(Event::decode(&bad), Err(EventDecodeError::BadCrc));
        }
    }
    let text = |a: EventArgs| std::format!("{a}");
    let [accepted, rejected, changed, refused, set, ..] = every_event();
    assert_eq!(text(accepted), "move_object accepted (sequence 48879)");
    assert_eq!(
        text(rejected),
        "command with sequence 513 rejected: argument `duration` of move_object is outside \
         its range (1 to 60 s)"
    );
    assert_eq!(text(changed), "from station_keep to safe");
    assert_eq!(
        text(refused),
        "mode capture refused: the target is not tracked"
    );
    assert_eq!(text(set), "GasLowPressure set to 450000");
    assert_eq!(
        text(EventArgs::CommandRejected {
            reason: Reject::BadCrc,
            seq: Sequence(None)
        }),
        "command with sequence unknown rejected: the packet's CRC does not match"
    );
    // Bytes that name nothing are refused, not guessed at.
    let mut b = Event {
        time: Instant::EPOCH,
        args: changed,
        suppressed: 0,
    }
    .encode();
    b[10] = 9;
    let n = EVENT_LEN - 2;
    let crc = crc16(&b[..n]);
    b[n..].copy_from_slice(&crc.to_be_bytes());
    assert_eq!(
        Event::decode(&b),
        Err(EventDecodeError::BadArguments(EventId::ModeChanged))
    );
    b[1] = Severity::Critical as u8;
    let crc = crc16(&b[..n]);
    b[n..].copy_from_slice(&crc.to_be_bytes());
    assert_eq!(
        Event::decode(&b),
        Err(EventDecodeError::WrongSeverity(EventId::ModeChanged, 4))
    );
    assert_eq!(
        Event::decode(&b[1..]),
        Err(EventDecodeError::Length(EVENT_LEN - 1))
    );
}

/// The downlink form is the one the encoder's documentation gives the ground: 24 bytes,
/// the suppressed count at 18..20, two zero bytes, then the CRC of bytes 0..22 big-endian;
/// the ids and decode errors read as their names and reasons.
#[test]
fn the_event_layout_and_texts_are_the_documented_ones() {
    let e = Event {
        time: Instant::from_nanos(0x0102_0304_0506_0708),
        args: EventArgs::CycleSlip { group: 2, lost: 7 },
        suppressed: 0x1234,
    };
    let b = e.encode();
    assert_eq!(b.len(), 24);
    assert_eq!(b[..2], [EventId::CycleSlip as u8, Severity::Warning as u8]);
    assert_eq!(b[2..10], 0x0102_0304_0506_0708u64.to_le_bytes());
    assert_eq!(b[10..18], e.args.encode());
    assert_eq!(b[18..22], [0x34, 0x12, 0, 0]);
    // CRC-16/CCITT-FALSE's check value, then this event's.
    assert_eq!(crc16(b"123456789"), 0x29B1);
    assert_eq!(b[22..], crc16(&b[..22]).to_be_bytes());
    assert_eq!(std::format!("{}", EventId::CycleSlip), "cycle_slip");
    let text = |e: EventDecodeError| std::format!("{e}");
    assert_eq!(
        text(EventDecodeError::Length(3)),
        "an event is 24 bytes, this one 3"
    );
    assert_eq!(
        text(EventDecodeError::BadCrc),
        "the event's CRC does not match"
    );
    assert_eq!(text(EventDecodeError::UnknownId(99)), "no event has id 99");
    assert_eq!(
        text(EventDecodeError::WrongSeverity(EventId::Overrun, 4)),
        "event overrun came with severity 4, not its own"
    );
    assert!(text(EventDecodeError::BadArguments(EventId::Overrun)).contains("overrun"));
}

/// The queue's emptiness follows what it holds.
#[test]
fn the_log_is_empty_until_an_event_is_queued_and_after_it_is_taken() {
    let mut log = EventLog::<4>::new();
    assert!(log.is_empty());
    assert_eq!(log.len(), 0);
    log.emit(Instant::EPOCH, EventArgs::Overrun { group: 1 });
    assert!(!log.is_empty() && log.len() == 1);
    assert!(log.pop().is_some());
    assert!(log.is_empty());
}

#[test]
fn throttle_per_id() {
    let mut log = EventLog::<8>::new();
    let t = |ms: u64| Instant::from_nanos(ms * 1_000_000);
    let overrun = |group| EventArgs::Overrun { group };
    assert_eq!(log.emit(t(0), overrun(0)), Emitted::Queued);
    // Within 1 s: suppressed, but another id is unaffected.
    assert_eq!(log.emit(t(10), overrun(0)), Emitted::Throttled);
    assert_eq!(log.emit(t(999), overrun(0)), Emitted::Throttled);
    assert_eq!(log.suppressed(EventId::Overrun), 2);
    assert_eq!(
        log.emit(t(10), EventArgs::CycleSlip { group: 1, lost: 1 }),
        Emitted::Queued
    );
    // After the interval it is queued again carrying the suppressed count.
    assert_eq!(log.emit(t(1000), overrun(3)), Emitted::Queued);
    let evs: heapless::Vec<Event, 8> = core::iter::from_fn(|| log.pop()).collect();
    assert_eq!(evs.len(), 3);
    assert_eq!((evs[2].args, evs[2].suppressed), (overrun(3), 2));
    assert_eq!(evs[2].severity(), Severity::Warning);
    assert_eq!(log.suppressed(EventId::Overrun), 0);
    // Unthrottled ids pass every time.
    for _ in 0..5 {
        let changed = EventArgs::ModeChanged {
            from: Mode::Safe,
            to: Mode::Idle,
        };
        assert_eq!(log.emit(t(2000), changed), Emitted::Queued);
    }
}

#[test]
fn full_queue_drops_oldest() {
    let mut log = EventLog::<3>::new();
    for k in 0..5u8 {
        let r = log.emit(
            Instant::from_nanos(u64::from(k)),
            EventArgs::Heartbeat {
                mode: Mode::ALL[usize::from(k)],
            },
        );
        assert_eq!(
            r,
            if k < 3 {
                Emitted::Queued
            } else {
                Emitted::QueuedDroppedOldest
            }
        );
    }
    assert_eq!(log.len(), 3);
    assert_eq!(log.dropped(), 2);
    assert_eq!(log.emitted(), 5);
    let kept: heapless::Vec<EventArgs, 3> = log.iter().map(|e| e.args).collect();
    let beat = |k: usize| EventArgs::Heartbeat { mode: Mode::ALL[k] };
    assert_eq!(kept, [beat(2), beat(3), beat(4)]);
}
