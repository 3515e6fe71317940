use super::downlink::write_tm;
use super::*;
use crate::dict::cmd::{ArgError, ArgRef, SPECS};
use crate::dict::events::Sequence;
use crate::dict::tlm::Point;

fn p() -> Params {
    Params::new()
}

/// Every command of the dictionary once, with values exact on the link.
fn every_command() -> std::vec::Vec<Command> {
    std::vec![
        Command::NoOp {},
        Command::SetMode {
            mode: Mode::StationKeep
        },
        Command::SetParam {
            param: ParamId::TipKd,
            value: 12.5
        },
        Command::SetStationPoint {
            x: 0.5,
            y: -1.25,
            theta: 1234.0 * crate::dict::cmd::THETA_RAD_PER_COUNT,
        },
        Command::Gripper {
            index: 1,
            extend: true
        },
        Command::SetSqueeze { force: 2.5 },
        Command::ClearFaults {},
        Command::ResetStats {},
        Command::HkEnable { structure: 1 },
        Command::HkDisable { structure: 2 },
        Command::HkInterval {
            structure: 0,
            interval: 0.5
        },
        Command::ReportParam {
            param: ParamId::TorqueLimit
        },
        Command::TimeReportRate { exponent: 4 },
        Command::MoveObject {
            dx: 0.05,
            dy: -0.0123,
            dtheta: 0.1,
            duration: 5.5,
        },
    ]
}

fn home(c: &Command) -> Mode {
    Mode::ALL.into_iter().find(|m| c.allowed_in(*m)).unwrap()
}

/// The CRC PUS prescribes, from the `crc` catalogue rather than the packet library.
fn crc_ccitt_false(b: &[u8]) -> u16 {
    crc::Crc::<u16>::new(&crc::CRC_16_IBM_3740).checksum(b)
}

#[test]
fn telecommand_bytes_are_ccsds_and_pus_c() {
    let b = encode_tc(5, &Command::NoOp {});
    // Packet ID: version 0, TC, secondary header, APID 0x065; unsegmented, count 5; data
    // length = octets after the primary header − 1; PUS-C with acceptance, start and
    // completion requested (1101), service 17,1, the in-process ground's source 1; CRC over
    // all before it.
    assert_eq!(&b[..11], &[0x18, 0x65, 0xC0, 5, 0, 6, 0x2D, 17, 1, 0, 1]);
    assert_eq!(b.len(), TC_MIN_LEN);
    assert_eq!(
        u16::from_be_bytes([b[11], b[12]]),
        crc_ccitt_false(&b[..11])
    );
    // A function carries its opcode before the arguments.
    let g = encode_tc(
        0x3FFF,
        &Command::Gripper {
            index: 1,
            extend: true,
        },
    );
    assert_eq!(&g[2..4], &[0xFF, 0xFF]);
    assert_eq!(&g[7..9], &[8, 1]);
    assert_eq!(&g[11..14], &[Opcode::Gripper as u8, 1, 1]);
    // Counts wrap at 2¹⁴.
    assert_eq!(
        RequestId::of(&encode_tc(SEQ_MODULO + 3, &Command::NoOp {})).seq(),
        3
    );
}

#[test]
fn every_command_round_trips() {
    let all = every_command();
    // Every opcode once.
    assert_eq!(all.len(), SPECS.len());
    for s in SPECS {
        assert_eq!(all.iter().filter(|c| c.opcode() == s.opcode).count(), 1);
    }
    for (i, c) in all.iter().enumerate() {
        let seq = 1000 + i as u16;
        let b = encode_tc(seq, c);
        let t = decode_tc(&b, home(c), &p()).unwrap();
        assert_eq!((t.request.seq(), t.command), (seq, *c), "{c:?}");
        assert_eq!(t.request, RequestId::of(&b));
        assert_eq!(t.request.apid(), FSW_APID);
        let want = tc_type(c.opcode());
        assert_eq!((b[7], b[8]), (want.type_id, want.subtype_id), "{c:?}");
        // Length: headers, the opcode of a function or the count N of services 3 and 20,
        // exactly the arguments, CRC.
        let op = c.opcode();
        let n = TC_MIN_LEN + usize::from(is_function(op) || is_counted(op)) + c.spec().args_len();
        assert_eq!(b.len(), n, "{c:?}");
    }
    // The services the issue names carry what they should.
    assert_eq!(tc_type(Opcode::NoOp), MessageTypeId::new(17, 1));
    assert_eq!(tc_type(Opcode::SetParam), MessageTypeId::new(20, 3));
    assert_eq!(tc_type(Opcode::HkInterval), MessageTypeId::new(3, 31));
    assert_eq!(tc_type(Opcode::MoveObject), MessageTypeId::new(8, 1));
}

#[test]
fn corrupted_and_foreign_telecommands_refused() {
    let good = encode_tc(9, &Command::SetMode { mode: Mode::Idle });
    let reason = |b: &[u8]| decode_tc(b, Mode::Safe, &p()).unwrap_err();
    // Every single-bit flip is refused; outside the length field, by the CRC.
    for byte in 0..good.len() {
        for bit in 0..8 {
            let mut b = good.clone();
            b[byte] ^= 1 << bit;
            let r = reason(&b);
            assert_eq!(r.request, RequestId::NONE, "byte {byte} bit {bit}");
            if !(4..6).contains(&byte) {
                assert_eq!(r.reason, Reject::BadCrc, "byte {byte} bit {bit}");
            } else {
                assert!(matches!(
                    r.reason,
                    Reject::TooShort { .. } | Reject::TooLong { .. }
                ));
            }
        }
    }
    assert_eq!(reason(&good[..12]).reason, Reject::TooShort { len: 12 });
    let mut long = good.clone();
    long.push(0).unwrap();
    assert_eq!(
        reason(&long).reason,
        Reject::TooLong {
            len: good.len() + 1
        }
    );
    // Well formed but not ours: another APID, a telemetry packet, an unknown service, a
    // function that is not one, a service's command sent as a function.
    let other = encode_tc_raw(0x066, 4, MessageTypeId::new(17, 1), &[]);
    let r = reason(&other);
    assert_eq!((r.request.seq(), r.reason), (4, Reject::WrongApid(0x066)));
    let mut tm = [0u8; TM_MAX_LEN];
    let h = super::downlink::TmHeader {
        seq: 4,
        counter: 0,
        dest: 0,
        service: 17,
        subtype: 2,
        time: Instant::EPOCH,
    };
    let n = write_tm(&mut tm, &h, &[]).unwrap();
    // A telemetry packet's secondary header is two octets longer: resize the TC view.
    let r = reason(&tm[..n]);
    assert!(
        matches!(r.reason, Reject::BadHeader | Reject::BadCrc),
        "{r:?}"
    );
    let mut as_tm = good.clone();
    as_tm[0] &= !0x10;
    let crc = crc_ccitt_false(&as_tm[..as_tm.len() - 2]);
    let k = as_tm.len();
    as_tm[k - 2..].copy_from_slice(&crc.to_be_bytes());
    assert_eq!(reason(&as_tm).reason, Reject::BadHeader);
    for (service, subtype) in [(9, 4), (11, 0), (11, 6)] {
        let svc = encode_tc_raw(FSW_APID, 5, MessageTypeId::new(service, subtype), &[]);
        assert_eq!(
            reason(&svc).reason,
            Reject::UnknownService { service, subtype }
        );
    }
    // A scheduling request is not a command: `decode_tc` refuses what `decode_request`
    // takes.
    let enable = encode_schedule(5, 1);
    assert_eq!(
        reason(&enable).reason,
        Reject::UnknownService {
            service: 11,
            subtype: 1
        }
    );
    assert!(decode_request(&enable, Mode::Safe, &p()).is_ok());
    let f = encode_tc_raw(FSW_APID, 6, MessageTypeId::new(8, 1), &[Opcode::NoOp as u8]);
    assert_eq!(reason(&f).reason, Reject::UnknownOpcode(Opcode::NoOp as u8));
    let f = encode_tc_raw(FSW_APID, 6, MessageTypeId::new(8, 1), &[]);
    assert_eq!(reason(&f).reason, Reject::ArgsTooShort { len: 0 });
    // Past the frame: the dictionary's reasons, with the request.
    let r = reason(&encode_tc_raw(
        FSW_APID,
        7,
        MessageTypeId::new(8, 1),
        &[2, 9],
    ));
    assert_eq!(
        (r.request.seq(), r.reason),
        (
            7,
            Reject::BadArgument {
                arg: ArgRef {
                    opcode: Opcode::SetMode,
                    index: 0
                },
                why: ArgError::Unknown
            }
        )
    );
    let sq = encode_tc(8, &Command::SetSqueeze { force: 1.0 });
    assert_eq!(reason(&sq).reason, Reject::NotInMode(Mode::Safe));
}

/// An edit of a packet's header, named.
type Edit<B> = (&'static str, fn(&mut B));

/// `b` with its CRC made right again after an edit.
fn resealed(mut b: TcBytes) -> TcBytes {
    let k = b.len();
    let crc = crc_ccitt_false(&b[..k - 2]);
    b[k - 2..].copy_from_slice(&crc.to_be_bytes());
    b
}

/// Each header field that makes a packet not a PUS-C telecommand of ours is refused on its own,
/// with its CRC right (CCSDS 133.0-B-2 §4.1.3: version 0, type 1, secondary header present,
/// unsegmented; ECSS-E-ST-70-41C 7.4.3.1: PUS version 2); an APID past 8 bits is an APID.
#[test]
fn every_header_field_is_checked_on_its_own() {
    let good = encode_tc(9, &Command::NoOp {});
    let reason = |b: &TcBytes| decode_tc(b, Mode::Safe, &p()).map(|_| ()).unwrap_err();
    assert!(decode_tc(&good, Mode::Safe, &p()).is_ok());
    let edits: [Edit<TcBytes>; 7] = [
        ("version 1", |b| b[0] |= 0x20),
        ("version 4", |b| b[0] |= 0x80),
        ("telemetry type", |b| b[0] &= !0x10),
        ("no secondary header", |b| b[0] &= !0x08),
        ("first segment", |b| b[2] = (b[2] & 0x3F) | 0x40),
        ("continuation segment", |b| b[2] &= 0x3F),
        ("PUS version 1", |b| {
            b[PRIMARY_LEN] = (b[PRIMARY_LEN] & 0x0F) | 0x10
        }),
    ];
    for (what, edit) in edits {
        let mut b = good.clone();
        edit(&mut b);
        let r = reason(&resealed(b));
        assert_eq!(r.reason, Reject::BadHeader, "{what}");
        assert_eq!(
            r.request.seq(),
            9,
            "{what}: refused after the CRC, so attributed"
        );
    }
    // The APID's high three bits sit in the version's octet: they are the APID's, not the
    // version's.
    for apid in [0x100, 0x465, 0x7FF] {
        let r = reason(&encode_tc_raw(apid, 3, MessageTypeId::new(17, 1), &[]));
        assert_eq!(r.reason, Reject::WrongApid(apid), "APID {apid:#x}");
    }
}

#[test]
fn a_resent_telecommand_executes_once() {
    let mut d = TcDecoder::new();
    let noop = encode_tc(42, &Command::NoOp {});
    let t = d.decode(&noop, Mode::Safe, &p()).unwrap();
    assert_eq!(Some(t.crc), packet_crc(&noop));
    d.executed(t.request, t.source, t.crc, Ok(()));
    let dup = d.decode(&noop, Mode::Safe, &p()).unwrap_err();
    assert_eq!(
        dup.reason,
        Reject::Duplicate {
            failed: None,
            first: t.crc
        }
    );
    assert_eq!(dup.request, t.request);
    // Another telecommand under the same source and count is refused naming the one that ran.
    let other = encode_tc(42, &Command::SetMode { mode: Mode::Idle });
    assert_ne!(packet_crc(&other), Some(t.crc));
    assert_eq!(
        d.decode(&other, Mode::Safe, &p()).unwrap_err().reason,
        Reject::Duplicate {
            failed: None,
            first: t.crc
        }
    );
    // A repeat is told apart before the mode check: it says how the first one ended.
    let mode = encode_tc(43, &Command::SetMode { mode: Mode::Slew });
    let t = d.decode(&mode, Mode::Safe, &p()).unwrap();
    let refused = Reject::Mode(crate::dict::mode::ModeReject::NotReachable);
    d.executed(t.request, t.source, t.crc, Err(refused));
    assert_eq!(
        d.decode(&mode, Mode::Idle, &p()).unwrap_err().reason,
        Reject::Duplicate {
            failed: Some(refused.code()),
            first: t.crc
        }
    );
    // The window: after SEQ_WINDOW others, 42 is forgotten.
    for s in 100..100 + SEQ_WINDOW as u16 {
        let t = d
            .decode(&encode_tc(s, &Command::NoOp {}), Mode::Safe, &p())
            .unwrap();
        d.executed(t.request, t.source, t.crc, Ok(()));
    }
    assert!(d.decode(&noop, Mode::Safe, &p()).is_ok());
    assert_eq!(d.accepted(), 1 + SEQ_WINDOW as u32);
    // The two repeats of 42, the repeat of 43 and 43's own failure.
    assert_eq!(d.rejected(), 4);
}

fn at(ms: u64) -> Instant {
    Instant::from_nanos(ms * 1_000_000)
}

/// The scheduling request `b` decodes to, in any mode.
fn schedule_tc(b: &[u8]) -> ScheduleTc<'_> {
    for m in Mode::ALL {
        assert!(decode_request(b, m, &p()).is_ok(), "allowed in {m}");
    }
    match decode_request(b, Mode::Safe, &p()).unwrap() {
        Accepted::Schedule { request, tc, .. } => {
            assert_eq!(request, RequestId::of(b));
            tc
        }
        a => panic!("{a:?}"),
    }
}

/// Each 11,x as `spacepackets` reads it back (its header, its data) and as the flight
/// software decodes it.
#[test]
fn every_scheduling_request_round_trips() {
    for (sub, want) in [
        (1, ScheduleTc::Enable),
        (2, ScheduleTc::Disable),
        (3, ScheduleTc::Reset),
    ] {
        let b = encode_schedule(20 + u16::from(sub), sub);
        let r = PusTcReader::new(&b).unwrap();
        assert_eq!(r.message_type_id(), MessageTypeId::new(11, sub));
        assert_eq!(
            (r.apid().value(), r.seq_count().value()),
            (FSW_APID, 20 + u16::from(sub))
        );
        assert!(r.app_data().is_empty());
        assert_eq!(schedule_tc(&b), want);
    }
    let mode = encode_tc(31, &Command::SetMode { mode: Mode::Idle });
    let mv = encode_tc(
        32,
        &Command::MoveObject {
            dx: 0.05,
            dy: -0.0123,
            dtheta: 0.1,
            duration: 5.5,
        },
    );
    let t0 = Instant::from_nanos(1_234_567_891);
    let t1 = Instant::from_nanos(60_000_000_001);
    let b = encode_insert(33, TimeOrigin(0), &[(t0, &mode), (t1, &mv)]).unwrap();
    let r = PusTcReader::new(&b).unwrap();
    assert_eq!(r.message_type_id(), MessageTypeId::new(11, 4));
    // Sub-schedule 1, N = 2, then per activity: P-field, CUC 4+4, the packet.
    let d = r.app_data();
    assert_eq!(d[..2], [SUB_SCHEDULE, 2]);
    assert_eq!(d[2..4], [0xAF, 0x04]);
    assert_eq!(&d[4..12], &cuc(t0));
    assert_eq!(&d[12..12 + mode.len()], &mode[..]);
    let at = 12 + mode.len();
    assert_eq!(d[at..at + 2], OBT_PFIELD);
    assert_eq!(&d[at + 2..at + 10], &cuc(t1));
    assert_eq!(&d[at + 10..], &mv[..]);
    let ScheduleTc::Insert(acts) = schedule_tc(&b) else {
        panic!()
    };
    let got: std::vec::Vec<_> = acts.iter().collect();
    assert_eq!(acts.len(), 2);
    assert_eq!(
        got,
        [
            Activity {
                release: t0,
                request: RequestId::of(&mode),
                packet: &mode
            },
            Activity {
                release: t1,
                request: RequestId::of(&mv),
                packet: &mv
            }
        ]
    );
    let ids = [RequestId::of(&mode), RequestId::of(&mv)];
    let b = encode_delete(34, &ids).unwrap();
    let r = PusTcReader::new(&b).unwrap();
    assert_eq!(r.message_type_id(), MessageTypeId::new(11, 5));
    assert_eq!(r.app_data()[0], 2);
    let ScheduleTc::Delete(reqs) = schedule_tc(&b) else {
        panic!()
    };
    assert_eq!(reqs.iter().collect::<std::vec::Vec<_>>(), ids);
    // The insert's limits: none, more than INSERT_MAX, or more bytes than the uplink takes.
    assert_eq!(encode_insert(1, TimeOrigin(0), &[]), None);
    let noop = encode_tc(35, &Command::NoOp {});
    let many = [(t0, &noop[..]); INSERT_MAX + 1];
    assert_eq!(INSERT_MAX, 5);
    assert_eq!(encode_insert(1, TimeOrigin(0), &many), None);
    assert!(encode_insert(1, TimeOrigin(0), &many[..INSERT_MAX]).is_some());
    // The longest telecommand: a function with a whole argument field (unused bytes zero).
    let mut app = [0u8; 1 + ARGS_LEN];
    app[0] = Opcode::ResetStats as u8;
    let full = encode_tc_raw(FSW_APID, 36, MessageTypeId::new(8, 1), &app);
    assert_eq!(full.len(), TC_MAX_LEN);
    assert!(decode_tc(&full, Mode::Safe, &p()).is_ok());
    let longest = [(t0, &full[..]); 5];
    assert!(
        encode_insert(1, TimeOrigin(0), &longest[..3])
            .is_some_and(|b| b.len() == TC_MIN_LEN + 2 + 3 * activity_len(&full))
    );
    assert_eq!(encode_insert(1, TimeOrigin(0), &longest[..4]), None);
    assert_eq!(encode_delete(1, &[]), None);
}

/// An insert refused at acceptance names why: the embedded packet's own reason (its CRC,
/// its APID, its arguments, its length), a nested scheduling request, a bad count.
#[test]
fn an_insert_is_refused_for_any_bad_activity() {
    let t = at(5_000);
    let good = encode_tc(40, &Command::NoOp {});
    let reason = |acts: &[(Instant, &[u8])]| {
        let b = encode_insert(50, TimeOrigin(0), acts).unwrap();
        let r = decode_request(&b, Mode::Idle, &p()).unwrap_err();
        assert_eq!(r.request, RequestId::of(&b), "attributed to the insert");
        r.reason
    };
    let mut crc = good.clone();
    crc[7] ^= 0x01;
    assert_eq!(reason(&[(t, &good), (t, &crc)]), Reject::BadCrc);
    let apid = encode_tc_raw(0x066, 41, MessageTypeId::new(17, 1), &[]);
    assert_eq!(reason(&[(t, &apid)]), Reject::WrongApid(0x066));
    let nested = encode_insert(42, TimeOrigin(0), &[(t, &good)]).unwrap();
    assert_eq!(reason(&[(t, &good), (t, &nested)]), Reject::Nested);
    let enable = encode_schedule(43, 1);
    assert_eq!(reason(&[(t, &enable)]), Reject::Nested);
    let squeeze = encode_tc(44, &Command::SetSqueeze { force: 1e3 });
    assert_eq!(
        reason(&[(t, &squeeze)]),
        Reject::BadArgument {
            arg: ArgRef {
                opcode: Opcode::SetSqueeze,
                index: 0
            },
            why: ArgError::OutOfRange
        }
    );
    let unknown = encode_tc_raw(FSW_APID, 45, MessageTypeId::new(8, 1), &[0x7F]);
    assert_eq!(reason(&[(t, &unknown)]), Reject::UnknownOpcode(0x7F));
    // The mode is not checked at insertion: a carry's command is scheduled from Idle.
    let fits_later = encode_tc(46, &Command::SetSqueeze { force: 1.0 });
    assert!(
        decode_request(
            &encode_insert(51, TimeOrigin(0), &[(t, &fits_later)]).unwrap(),
            Mode::Idle,
            &p()
        )
        .is_ok()
    );
    // Framing of the insert itself: a count of 0 or past INSERT_MAX, a truncated activity,
    // bytes after the last one, an embedded packet longer than any telecommand.
    let raw = |app: &[u8]| {
        let b = encode_uplink_raw(FSW_APID, 52, MessageTypeId::new(11, 4), app);
        decode_request(&b, Mode::Idle, &p()).unwrap_err().reason
    };
    let mut app = std::vec![SUB_SCHEDULE, 1u8];
    app.extend_from_slice(&OBT_PFIELD);
    app.extend_from_slice(&cuc(t));
    app.extend_from_slice(&good);
    assert!(
        decode_request(
            &encode_uplink_raw(FSW_APID, 52, MessageTypeId::new(11, 4), &app),
            Mode::Idle,
            &p()
        )
        .is_ok()
    );
    let mut sub = app.clone();
    sub[0] = 2;
    assert_eq!(raw(&sub), Reject::NoSubSchedule(2));
    // A release time of another epoch (CCSDS level 1, TAI 1958), a third P-field octet, more
    // than 4 coarse or fine octets: refused naming the first octet.
    for (p1, p2) in [
        (0x1F, None),
        (0xAF, Some(0x84)),
        (0xAF, Some(0x20)),
        (0xAF, Some(0x08)),
    ] {
        let mut bad = app.clone();
        bad[2] = p1;
        if let Some(p2) = p2 {
            bad[3] = p2;
        } else {
            bad.remove(3);
        }
        assert_eq!(raw(&bad), Reject::BadTimeCode(p1), "{p1:#x} {p2:?}");
    }
    let mut zero = app.clone();
    zero[1] = 0;
    assert_eq!(raw(&zero), Reject::BadCount(0));
    let mut nine = app.clone();
    nine[1] = INSERT_MAX as u8 + 1;
    assert_eq!(raw(&nine), Reject::BadCount(INSERT_MAX as u8 + 1));
    let mut two = app.clone();
    two[1] = 2;
    assert_eq!(
        raw(&two),
        Reject::ArgsTooShort {
            len: app.len() as u8
        }
    );
    assert_eq!(
        raw(&app[..app.len() - 1]),
        Reject::ArgsTooShort {
            len: app.len() as u8 - 1
        }
    );
    let mut tail = app.clone();
    tail.push(0);
    assert_eq!(raw(&tail), Reject::UnusedArgsNonZero);
    let over = encode_uplink_raw(FSW_APID, 47, MessageTypeId::new(8, 1), &[1; 12]);
    assert_eq!(over.len(), TC_MAX_LEN + 1);
    assert_eq!(
        reason(&[(t, &over)]),
        Reject::TooLong {
            len: TC_MAX_LEN + 1
        }
    );
    // 11,1..3 carry nothing; 11,5 exactly its count of request IDs.
    let b = encode_tc_raw(FSW_APID, 53, MessageTypeId::new(11, 2), &[0]);
    assert_eq!(
        decode_request(&b, Mode::Idle, &p()).unwrap_err().reason,
        Reject::UnusedArgsNonZero
    );
    let del = |app: &[u8]| {
        let b = encode_uplink_raw(FSW_APID, 54, MessageTypeId::new(11, 5), app);
        decode_request(&b, Mode::Idle, &p())
            .map(|_| ())
            .map_err(|r| r.reason)
    };
    assert_eq!(del(&[1, 0, 0, 0, 7]), Ok(()));
    assert_eq!(del(&[1, 0, 0, 7]), Err(Reject::ArgsTooShort { len: 4 }));
    assert_eq!(del(&[1, 0, 0, 0, 7, 0]), Err(Reject::UnusedArgsNonZero));
    assert_eq!(del(&[0]), Err(Reject::BadCount(0)));
    assert_eq!(del(&[]), Err(Reject::ArgsTooShort { len: 0 }));
    // The whole schedule at once, and no more.
    let mut all = std::vec![crate::dict::capacity::SCHEDULE_CAPACITY as u8];
    all.extend((1..=crate::dict::capacity::SCHEDULE_CAPACITY as u32).flat_map(u32::to_be_bytes));
    assert_eq!(del(&all), Ok(()));
    all[0] += 1;
    assert_eq!(del(&all), Err(Reject::BadCount(all[0])));
}

/// The ground's encoders keep to the uplink's limit: application data beyond it is cut,
/// the packet still whole; an insert is its header, its count and its activities' bytes,
/// up to exactly the limit; activities that do not fit one packet give no insert.
#[test]
fn the_ground_encoders_keep_to_the_uplink_limit() {
    let long = encode_uplink_raw(FSW_APID, 5, MessageTypeId::new(8, 1), &[7; 400]);
    assert_eq!(long.len(), UPLINK_MAX_LEN);
    let r = PusTcReader::new(&long).unwrap();
    assert_eq!(r.app_data(), &[7; UPLINK_MAX_LEN - TC_MIN_LEN][..]);
    let longest = encode_uplink_raw(
        FSW_APID,
        6,
        MessageTypeId::new(8, 1),
        &[1; TC_MAX_LEN - TC_MIN_LEN],
    );
    assert_eq!(longest.len(), TC_MAX_LEN);
    assert_eq!(activity_len(&longest), 2 + TIMESTAMP_LEN + TC_MAX_LEN);
    let noop = encode_tc(7, &Command::NoOp {});
    assert_eq!(activity_len(&noop), 2 + TIMESTAMP_LEN + noop.len());
    let t = Instant::from_nanos(5_000_000_000);
    let mixed = [(t, &noop[..]), (t, &longest[..])];
    let ins = encode_insert(8, TimeOrigin(0), &mixed).unwrap();
    assert_eq!(
        ins.len(),
        TC_MIN_LEN + 2 + activity_len(&noop) + activity_len(&longest)
    );
    // Four of the longest make 15 + 4 · 34 = 151 octets, more than the uplink takes; three of
    // them and a noop (15 + 3 · 34 + 23 = 140) fit.
    let four = [(t, &longest[..]); 4];
    assert!(four.len() <= INSERT_MAX);
    assert_eq!(encode_insert(10, TimeOrigin(0), &four), None);
    let mut fits = four;
    fits[3].1 = &noop[..];
    assert_eq!(
        encode_insert(10, TimeOrigin(0), &fits).map(|b| b.len()),
        Some(140)
    );
    let mut over = [(t, &longest[..]); 5];
    over[3].1 = &noop[..];
    over[4].1 = &noop[..];
    assert_eq!(
        encode_insert(10, TimeOrigin(0), &over),
        None,
        "one short activity past the limit"
    );
    // A delete names up to the whole schedule, which fills the uplink's packet exactly.
    let ids: std::vec::Vec<RequestId> = (1..=33).map(RequestId).collect();
    let full = &ids[..crate::dict::capacity::SCHEDULE_CAPACITY];
    let del = encode_delete(11, full).unwrap();
    assert_eq!(del.len(), TC_MIN_LEN + 1 + 4 * full.len());
    assert_eq!(del.len(), UPLINK_MAX_LEN);
    assert_eq!(encode_delete(12, &ids), None);
    assert_eq!(encode_delete(13, &[]), None);
    // The uplink's limit itself: a packet of exactly UPLINK_MAX_LEN is read on, one byte
    // more is refused as too long, its header and CRC good as they may be.
    let at_limit = del.clone();
    let read = decode_request(&at_limit, Mode::Idle, &p()).map(|_| ());
    assert_ne!(
        read.map_err(|r| r.reason),
        Err(Reject::TooLong {
            len: UPLINK_MAX_LEN
        })
    );
    let mut buf = [0u8; UPLINK_MAX_LEN + 8];
    let app = [0u8; UPLINK_MAX_LEN - TC_MIN_LEN + 1];
    let n = PusTcCreator::new(
        SpHeader::new_for_unseg_tc(u11::new(FSW_APID), u14::new(15), 0),
        PusTcSecondaryHeader::new_simple(MessageTypeId::new(11, 4)),
        &app,
        CreatorConfig::default(),
    )
    .write_to_slice(&mut buf)
    .unwrap();
    assert_eq!(n, UPLINK_MAX_LEN + 1);
    assert_eq!(
        decode_request(&buf[..n], Mode::Idle, &p())
            .unwrap_err()
            .reason,
        Reject::TooLong { len: n }
    );
    // An insert's activities as accepted: as many as sent, so never none.
    let noop2 = encode_tc(16, &Command::NoOp {});
    let two = encode_insert(17, TimeOrigin(0), &[(t, &noop[..]), (t, &noop2[..])]).unwrap();
    let ScheduleTc::Insert(acts) = schedule_tc(&two) else {
        panic!("not an insert")
    };
    assert_eq!((acts.len(), acts.is_empty()), (2, false));
    let none = Activities {
        count: 0,
        data: &[],
    };
    assert!(none.is_empty());
}

/// A resent insert is refused as a repeat, like any telecommand.
#[test]
fn a_resent_insert_is_a_repeat() {
    let mut d = TcDecoder::new();
    let noop = encode_tc(60, &Command::NoOp {});
    let ins = encode_insert(61, TimeOrigin(0), &[(at(9_000), &noop)]).unwrap();
    let a = d.decode_request(&ins, Mode::Safe, &p()).unwrap();
    assert_eq!(Some(a.crc()), packet_crc(&ins));
    d.executed(a.request(), a.source(), a.crc(), Ok(()));
    let again = d.decode_request(&ins, Mode::Safe, &p()).unwrap_err();
    assert_eq!(
        (again.request, again.reason),
        (
            RequestId::of(&ins),
            Reject::Duplicate {
                failed: None,
                first: a.crc()
            }
        )
    );
    // `decode`, for commands only, refuses a scheduling request.
    let en = encode_schedule(62, 1);
    assert_eq!(
        d.decode(&en, Mode::Safe, &p()).unwrap_err().reason,
        Reject::UnknownService {
            service: 11,
            subtype: 1
        }
    );
    assert_eq!((d.accepted(), d.rejected()), (1, 2));
}

fn pop<const H: usize, const L: usize>(q: &mut Downlink<H, L>) -> Option<Tm> {
    let mut b = [0u8; TM_MAX_LEN];
    let n = q.pop_packet(&mut b)?;
    Some(decode_tm(&b[..n], TimeOrigin(0)).unwrap())
}

#[test]
fn telemetry_round_trips_in_priority_order() {
    let mut q = Downlink::<4, 2>::new();
    let t = Instant::from_nanos(3_456_789_123);
    let mut tlm = Telemetry::new();
    tlm.set(Point::Mode, 2.0);
    tlm.set(Point::TankPressure, 6.5e5);
    tlm.set(Point::FdirTripped, 5.0);
    tlm.set(Point::TmDropped, 7.0);
    assert!(q.housekeeping(t, 1, &tlm));
    let req = RequestId::of(&encode_tc(77, &Command::NoOp {}));
    let failure = Reject::NotInMode(Mode::Capture);
    assert!(q.verification(t, Stage::Accepted, req, 5, Err(failure)));
    let e = Event {
        time: t,
        args: EventArgs::CommandRejected {
            reason: Reject::BadCrc,
            seq: Sequence(Some(77)),
        },
        suppressed: 3,
    };
    assert!(q.event(&e));
    assert!(q.parameter(t, 5, ParamId::SqueezeMax, 4.25));
    assert!(q.alive(t, 5));
    assert_eq!(q.len(), 5);
    // Urgent reports first, in the order queued; numbered as they leave.
    let v = pop(&mut q).unwrap();
    assert_eq!((v.seq, v.time), (0, t));
    assert_eq!(
        v.report,
        Report::Verification {
            request: req,
            stage: Stage::Accepted,
            result: Err(failure)
        }
    );
    let ev = pop(&mut q).unwrap();
    assert_eq!((ev.seq, ev.report), (1, Report::Event(e)));
    assert_eq!(
        pop(&mut q).unwrap().report,
        Report::Parameter {
            param: ParamId::SqueezeMax,
            value: 4.25
        }
    );
    assert_eq!(pop(&mut q).unwrap().report, Report::Alive);
    let hk = pop(&mut q).unwrap();
    assert_eq!(hk.seq, 4);
    let Report::Housekeeping { sid: 1, values } = hk.report else {
        panic!("{hk:?}")
    };
    let status = &HK_STRUCTURES[1];
    for (v, pt) in values.iter().zip(status.points) {
        assert_eq!(*v, tlm.get(*pt), "{}", pt.spec().name);
    }
    assert!(pop(&mut q).is_none());
    // The event's subtype is its severity's: a warning is 5,2.
    let mut b = [0u8; TM_MAX_LEN];
    q.event(&e);
    let n = q.pop_packet(&mut b).unwrap();
    assert_eq!((b[7], b[8]), (5, 2));
    // Every single-bit flip of a telemetry packet is caught.
    for byte in 0..n {
        let mut c = b;
        c[byte] ^= 0x08;
        assert!(decode_tm(&c[..n], TimeOrigin(0)).is_err(), "byte {byte}");
    }
}

#[test]
fn overflow_is_counted_and_keeps_the_newest_housekeeping() {
    let mut q = Downlink::<4, 2>::new();
    let tlm = Telemetry::new();
    let at = |ms: u64| Instant::from_nanos(ms * 1_000_000);
    for k in 0..6 {
        assert_eq!(q.alive(at(k), 0), k < 4);
    }
    // One structure: each report replaces the one waiting. Three: the queue (2) drops the
    // oldest.
    for k in 0..5 {
        assert_eq!(q.housekeeping(at(100 + k), 0, &tlm), k == 0);
    }
    assert_eq!(q.dropped(), 2 + 4);
    assert!(q.housekeeping(at(110), 1, &tlm));
    assert!(!q.housekeeping(at(111), 2, &tlm));
    assert_eq!(q.dropped(), 2 + 5);
    let times: std::vec::Vec<u64> = core::iter::from_fn(|| pop(&mut q))
        .map(|t| t.time.as_nanos() / 1_000_000)
        .collect();
    // The first four pings, then the two newest structures' reports.
    assert_eq!(times, [0, 1, 2, 3, 110, 111]);
}

#[test]
fn a_thinned_downlink_starves_no_structure() {
    // Every structure due every slow cycle (the status one every other), one packet a cycle
    // taken: every structure still comes down in turn, each time its newest report.
    let mut d: Downlink<4, 8> = Downlink::new();
    let tlm = Telemetry::new();
    let mut seen = [0u32; HK_COUNT];
    let mut out = [0u8; TM_MAX_LEN];
    for cycle in 0..400u64 {
        let now = Instant::from_nanos(cycle * 100_000_000);
        for sid in 0..HK_COUNT as u8 {
            if sid != 1 || cycle % 2 == 0 {
                d.housekeeping(now, sid, &tlm);
            }
        }
        let n = d.pop_packet(&mut out).unwrap();
        let tm = decode_tm(&out[..n], TimeOrigin(0)).unwrap();
        if let Report::Housekeeping { sid, .. } = tm.report {
            seen[usize::from(sid)] += 1;
            // Fresh: replaced while it waited, so at most a cycle old.
            assert!(now.as_nanos() - tm.time.as_nanos() <= 100_000_000, "{tm:?}");
        }
    }
    // A fair share is 400 / HK_COUNT (66 of six); the status structure's skipped cycles move
    // a few to the others.
    for (sid, n) in seen.iter().enumerate() {
        assert!(
            *n >= 400 / (HK_COUNT as u32 + 1),
            "structure {sid} came down {n} times in 400 cycles: {seen:?}"
        );
    }
    assert!(d.dropped() > 1000);
    assert!(d.len() <= HK_COUNT);
}

#[test]
fn housekeeping_intervals_enable_disable_and_retime() {
    let mut hk = Housekeeping::new();
    let mut count = [0u32; HK_COUNT];
    let run = |hk: &mut Housekeeping, cycles: u32, count: &mut [u32; HK_COUNT]| {
        for _ in 0..cycles {
            let due = hk.step();
            for (i, c) in count.iter_mut().enumerate() {
                *c += (due >> i) & 1;
            }
        }
    };
    run(&mut hk, 100, &mut count);
    // 10 s of slow cycles at the defaults: 10 Hz, 5 Hz, 1 Hz, 10 Hz, 10 Hz; the space link's
    // off until a framed tick turns it on, the laboratory link's until its first refusal.
    assert_eq!(count, [100, 50, 10, 100, 100, 0, 0]);
    hk.set_enabled(0, false);
    hk.set_interval(2, 4);
    hk.set_enabled(5, true);
    count = [0; HK_COUNT];
    run(&mut hk, 100, &mut count);
    assert_eq!(count, [0, 50, 25, 100, 100, 10, 0]);
    assert_eq!((hk.enabled(0), hk.interval(2)), (false, 4));
    // Every default at or below 10 Hz, every structure fits a packet.
    for s in HK_STRUCTURES {
        assert!(s.interval >= 1 && s.data_len() <= TM_DATA_MAX, "{}", s.name);
    }
}

/// 100 000 seeded random and corrupted packets, commands and scheduling requests (PUS 11,
/// inserts of one to three commands among them): the decoder never panics, refuses every
/// one it does not accept with a reason whose PUS 1,2 report reads back the same, anything
/// it accepts re-encodes to itself, and the schedule fed the accepted requests keeps its
/// capacity and its order.
#[test]
fn random_and_corrupted_packets_never_panic() {
    let mut state = 0x9E37_79B9_7F4A_7C15u64;
    let mut next = move || {
        // xorshift64*
        state ^= state >> 12;
        state ^= state << 25;
        state ^= state >> 27;
        state.wrapping_mul(0x2545_F491_4F6C_DD1D)
    };
    let all = every_command();
    let mut d = TcDecoder::new();
    let mut q = Downlink::<1, 1>::new();
    let mut sched = crate::components::timetag::TimeSchedule::new();
    let (mut accepted, mut refused, mut inserts) = (0u32, 0u32, 0u32);
    for i in 0..100_000u32 {
        let r = next();
        let seq = i as u16;
        let mut b = heapless::Vec::<u8, { UPLINK_MAX_LEN + 1 }>::new();
        if i % 4 == 0 {
            // Pure noise, 0..40 bytes.
            for _ in 0..(r % 41) {
                let _ = b.push(next() as u8);
            }
        } else {
            if (r >> 24) % 3 == 0 {
                match (r >> 28) % 5 {
                    0..=1 => {
                        let n = 1 + (next() % 3) as usize;
                        let tcs: std::vec::Vec<TcBytes> = (0..n)
                            .map(|k| {
                                let c = &all[(next() % all.len() as u64) as usize];
                                encode_tc(seq.wrapping_add(1 + k as u16), c)
                            })
                            .collect();
                        let acts: std::vec::Vec<(Instant, &[u8])> =
                            tcs.iter().map(|t| (at(next() % 100_000), &t[..])).collect();
                        let _ =
                            b.extend_from_slice(&encode_insert(seq, TimeOrigin(0), &acts).unwrap());
                    }
                    2 => {
                        let ids = [RequestId(next() as u32), RequestId(next() as u32)];
                        let _ = b.extend_from_slice(&encode_delete(seq, &ids).unwrap());
                    }
                    k => {
                        let _ = b.extend_from_slice(&encode_schedule(seq, k as u8 - 2));
                    }
                }
            } else {
                let c = &all[(r % all.len() as u64) as usize];
                let _ = b.extend_from_slice(&encode_tc(seq, c));
            }
            match (r >> 8) % 4 {
                0 => {
                    let n = b.len();
                    b[(next() % n as u64) as usize] ^= 1 << (next() % 8);
                }
                1 => b.truncate((next() % b.len() as u64) as usize),
                2 => {
                    let _ = b.push(next() as u8);
                }
                _ => {
                    // CRC repaired after a flip past the primary header: the content
                    // checks are what refuse it, if anything.
                    let n = b.len();
                    let at = 6 + (next() % (n as u64 - 8)) as usize;
                    b[at] ^= 1 << (next() % 8);
                    let crc = crc_ccitt_false(&b[..n - 2]);
                    b[n - 2..].copy_from_slice(&crc.to_be_bytes());
                }
            }
        }
        let mode = Mode::ALL[(r >> 16) as usize % Mode::ALL.len()];
        match d.decode_request(&b, mode, &p()) {
            Ok(Accepted::Command(t)) => {
                accepted += 1;
                d.executed(t.request, t.source, t.crc, Ok(()));
                let again = decode_tc(&encode_tc(t.request.seq(), &t.command), mode, &p());
                assert_eq!(again.map(|a| a.command), Ok(t.command));
            }
            Ok(Accepted::Schedule {
                request,
                source,
                crc,
                tc,
                ..
            }) => {
                accepted += 1;
                d.executed(request, source, crc, Ok(()));
                let now = at(next() % 100_000);
                match tc {
                    ScheduleTc::Insert(a) => {
                        inserts += 1;
                        let acts: std::vec::Vec<_> =
                            a.iter().map(|x| (x.release, x.packet)).collect();
                        // Equal up to the release times' fraction below a nanosecond.
                        let again = encode_insert(request.seq(), TimeOrigin(0), &acts).unwrap();
                        assert_eq!(again.len(), b.len());
                        let Ok(Accepted::Schedule {
                            tc: ScheduleTc::Insert(back),
                            ..
                        }) = decode_request(&again, mode, &p())
                        else {
                            panic!("{again:?}")
                        };
                        assert!(back.iter().eq(a.iter()));
                        let before = sched.len();
                        match sched.insert(now, TimeOrigin(0), &a) {
                            Ok(()) => assert_eq!(sched.len(), before + a.len()),
                            Err(_) => assert_eq!(sched.len(), before),
                        }
                    }
                    ScheduleTc::Delete(r) => {
                        let _ = sched.delete(&r);
                    }
                    ScheduleTc::Reset => sched.reset(),
                    ScheduleTc::Enable => sched.set_enabled(true),
                    ScheduleTc::Disable => sched.set_enabled(false),
                }
                let mut last = Instant::EPOCH;
                while let Some(
                    crate::components::timetag::Due::Release(s)
                    | crate::components::timetag::Due::Dropped(s),
                ) = sched.pop_due(now)
                {
                    assert!(s.release <= now && s.release >= last);
                    assert!(decode_tc(s.packet(), Mode::Idle, &p()).is_ok_or_mode());
                    last = s.release;
                }
                assert!(sched.next_release().is_none_or(|t| t > now));
                assert!(sched.len() <= crate::dict::capacity::SCHEDULE_CAPACITY);
            }
            Err(e) => {
                refused += 1;
                assert!(!std::format!("{}", e.reason).is_empty());
                q.verification(
                    Instant::EPOCH,
                    Stage::Accepted,
                    e.request,
                    e.source,
                    Err(e.reason),
                );
                let back = pop1(&mut q);
                assert_eq!(
                    back,
                    Report::Verification {
                        request: e.request,
                        stage: Stage::Accepted,
                        result: Err(saturated(e.reason)),
                    }
                );
            }
        }
    }
    assert_eq!(accepted + refused, 100_000);
    // Most are refused; some corrupted arguments still make sense and pass.
    assert!(refused > 85_000, "{refused}");
    assert!(accepted > 0 && inserts > 100, "{accepted} {inserts}");
}

/// Accepted, or refused only for the mode (a scheduled command is checked against the mode
/// when it is released).
trait OkOrMode {
    fn is_ok_or_mode(&self) -> bool;
}

impl OkOrMode for Result<Tc, TcRefusal> {
    fn is_ok_or_mode(&self) -> bool {
        matches!(
            self,
            Ok(_)
                | Err(TcRefusal {
                    reason: Reject::NotInMode(_),
                    ..
                })
        )
    }
}

fn pop1(q: &mut Downlink<1, 1>) -> Report {
    let mut b = [0u8; TM_MAX_LEN];
    let n = q.pop_packet(&mut b).unwrap();
    decode_tm(&b[..n], TimeOrigin(0)).unwrap().report
}

/// A reason as the downlink carries it (lengths saturate at u16).
fn saturated(r: Reject) -> Reject {
    Reject::decode(&r.encode()).unwrap()
}

/// Message type counters count per message type and destination; the sequence count counts
/// every packet.
#[test]
fn message_type_counters_per_type_and_destination() {
    let mut q = Downlink::<64, 2>::new();
    let t = Instant::from_nanos(1_000);
    let req = RequestId::of(&encode_tc(5, &Command::NoOp {}));
    for dest in [1, 2, 1, 1, 2] {
        assert!(q.verification(t, Stage::Accepted, req, dest, Ok(())));
    }
    assert!(q.verification(t, Stage::Started, req, 1, Ok(())));
    assert!(q.alive(t, 1));
    assert!(q.alive(t, 1));
    let got: std::vec::Vec<(u16, u8, u16, u16)> = core::iter::from_fn(|| pop(&mut q))
        .map(|tm| {
            let sub = match tm.report {
                Report::Verification { stage, .. } => stage.subtypes().0,
                _ => 2,
            };
            (tm.seq, sub, tm.dest, tm.counter)
        })
        .collect();
    assert_eq!(
        got,
        [
            (0, 1, 1, 0),
            (1, 1, 2, 0),
            (2, 1, 1, 1),
            (3, 1, 1, 2),
            (4, 1, 2, 1),
            (5, 3, 1, 0),
            (6, 2, 1, 0),
            (7, 2, 1, 1),
        ]
    );
    // Past MSG_COUNTERS pairs a packet carries 0; the counted ones go on.
    let mut q = Downlink::<64, 2>::new();
    for dest in 0..MSG_COUNTERS as u16 + 3 {
        q.alive(t, dest);
        assert_eq!(pop(&mut q).unwrap().counter, 0);
    }
    q.alive(t, MSG_COUNTERS as u16 + 1);
    assert_eq!(pop(&mut q).unwrap().counter, 0);
    q.alive(t, 5);
    assert_eq!(pop(&mut q).unwrap().counter, 1);
}

/// The application data's integers and reals most significant octet first, written out here
/// by hand from the standard library's big-endian forms, not by the codecs.
#[test]
fn application_data_is_most_significant_octet_first() {
    // TC(20,3): N, parameter u16, value f32.
    let b = encode_tc(
        9,
        &Command::SetParam {
            param: ParamId::TipKp,
            value: 90.0,
        },
    );
    let id = (ParamId::TipKp as u16).to_be_bytes();
    let v = 90.0f32.to_be_bytes();
    assert_eq!(&b[11..18], &[1, id[0], id[1], v[0], v[1], v[2], v[3]]);
    // TM(20,2): N, parameter u16, value f64.
    let mut q = Downlink::<4, 2>::new();
    q.parameter(Instant::EPOCH, 1, ParamId::SqueezeMax, 4.25);
    let mut out = [0u8; TM_MAX_LEN];
    let n = q.pop_packet(&mut out).unwrap();
    let d = &out[TM_MIN_LEN - CRC_LEN..n - CRC_LEN];
    let mut want = std::vec![1u8];
    want.extend_from_slice(&(ParamId::SqueezeMax as u16).to_be_bytes());
    want.extend_from_slice(&4.25f64.to_be_bytes());
    assert_eq!(d, &want[..]);
    // A housekeeping report: the structure's first f32 point right after its ID.
    let s = HK_STRUCTURES
        .iter()
        .find(|s| s.points[0].spec().kind == crate::dict::tlm::PointType::F32)
        .unwrap();
    let mut tlm = Telemetry::new();
    tlm.set(s.points[0], 1.5);
    q.housekeeping(Instant::EPOCH, s.sid, &tlm);
    let n = q.pop_packet(&mut out).unwrap();
    let d = &out[TM_MIN_LEN - CRC_LEN..n - CRC_LEN];
    assert_eq!(&d[..5], &[&[s.sid][..], &1.5f32.to_be_bytes()].concat()[..]);
    // An event's suppressed count, the last two octets.
    let e = Event {
        time: Instant::EPOCH,
        args: EventArgs::CommandRejected {
            reason: Reject::BadCrc,
            seq: Sequence(Some(0x1234)),
        },
        suppressed: 0x0102,
    };
    q.event(&e);
    let n = q.pop_packet(&mut out).unwrap();
    let d = &out[TM_MIN_LEN - CRC_LEN..n - CRC_LEN];
    assert_eq!(&d[d.len() - 2..], &[0x01, 0x02]);
    // Its sequence argument after the reject's 4 octets: known, then 0x12 0x34.
    assert_eq!(&d[1 + REJECT_LEN..1 + REJECT_LEN + 3], &[1, 0x12, 0x34]);
}

/// Services 3 and 20 carry the count N first; the flight software takes N = 1 and refuses
/// any other count, and a report of another N does not decode.
#[test]
fn services_3_and_20_carry_the_count_n() {
    for (op, args) in [
        (Opcode::HkEnable, &[1u8][..]),
        (Opcode::HkDisable, &[1][..]),
        (Opcode::HkInterval, &[1, 0, 10][..]),
        (Opcode::ReportParam, &[0, 3][..]),
        (Opcode::SetParam, &[0, 3, 0x3F, 0x80, 0, 0][..]),
    ] {
        assert!(is_counted(op));
        let msg = tc_type(op);
        let with = |n: Option<u8>| {
            let mut app = std::vec::Vec::from_iter(n);
            app.extend_from_slice(args);
            encode_tc_raw(FSW_APID, 11, msg, &app)
        };
        let mode = Mode::Idle;
        let c = decode_tc(&with(Some(1)), mode, &p()).unwrap().command;
        assert_eq!(c.opcode(), op);
        assert_eq!(encode_tc(11, &c), with(Some(1)), "{op:?}");
        for n in [0, 2, 255] {
            assert_eq!(
                decode_tc(&with(Some(n)), mode, &p()).unwrap_err().reason,
                Reject::BadCount(n),
                "{op:?} N = {n}"
            );
        }
        let bare = encode_tc_raw(FSW_APID, 11, msg, &[]);
        assert_eq!(
            decode_tc(&bare, mode, &p()).unwrap_err().reason,
            Reject::ArgsTooShort { len: 0 }
        );
    }
    // TM(20,2) with N = 2 in its place: not the flight software's.
    let mut q = Downlink::<4, 2>::new();
    q.parameter(Instant::EPOCH, 1, ParamId::SqueezeMax, 4.25);
    let mut b = [0u8; TM_MAX_LEN];
    let n = q.pop_packet(&mut b).unwrap();
    b[TM_MIN_LEN - CRC_LEN] = 2;
    let crc = crc_ccitt_false(&b[..n - 2]);
    b[n - 2..n].copy_from_slice(&crc.to_be_bytes());
    assert_eq!(
        decode_tm(&b[..n], TimeOrigin(0)),
        Err(TmError::BadData(20, 2))
    );
}

/// Release times with their P-field: ours (CUC 4+4, `AF 04`) and Yamcs's (`2F`, CUC 4+3) read
/// to the on-board time they name, computed here from the octets by hand.
#[test]
fn release_times_are_read_with_their_p_field() {
    // 2026-01-01T00:00:00Z + 37 s of TAI, + 0.25 s.
    let secs: u32 = 1_767_225_637;
    let want = Instant::from_nanos(u64::from(secs) * 1_000_000_000 + 250_000_000);
    let mut ours = std::vec::Vec::from(OBT_PFIELD);
    ours.extend_from_slice(&cuc(want));
    ours.push(0xEE); // what follows is not read
    assert_eq!(read_cuc_pfield(&ours), Some(Ok((want, 10))));
    let mut yamcs = std::vec![0x2F];
    yamcs.extend_from_slice(&secs.to_be_bytes());
    yamcs.extend_from_slice(&[0x40, 0, 0]); // 0.25 s in 2⁻²⁴ s
    assert_eq!(read_cuc_pfield(&yamcs), Some(Ok((want, 8))));
    // Two coarse octets, no fraction: 0x2400 s.
    assert_eq!(
        read_cuc_pfield(&[0x24, 0x24, 0x00]),
        Some(Ok((Instant::from_nanos(0x2400 * 1_000_000_000), 3)))
    );
    assert_eq!(read_cuc_pfield(&yamcs[..7]), None);
    assert_eq!(read_cuc_pfield(&[0xAF]), None);
    assert_eq!(read_cuc_pfield(&[]), None);
    // Level 1 (1958 TAI) is another epoch.
    assert_eq!(
        read_cuc_pfield(&[0x1F, 0, 0, 0, 0, 0, 0, 0]),
        Some(Err(0x1F))
    );
}

/// Packets carry on-board time, the flight clock plus the origin; the ground reads them back
/// to the flight clock, and refuses a stamp before the origin. A time report carries the same
/// on-board time in its data, after its P-field.
#[test]
fn packets_carry_on_board_time_and_time_reports_correlate_it() {
    let origin = TimeOrigin(1_767_225_637_000_000_000);
    let mut d = Downlink::<4, 4>::new();
    d.set_origin(origin);
    let now = Instant::from_nanos(12_300_000_000);
    assert!(d.time_report(now, 5));
    let mut b = [0u8; TM_MAX_LEN];
    let n = d.pop_packet(&mut b).unwrap();
    let obt = Instant::from_nanos(origin.0 + now.as_nanos());
    // The header's stamp: CUC 4+4 of the on-board time.
    assert_eq!(b[13..21], cuc(obt));
    let tm = decode_tm(&b[..n], origin).unwrap();
    assert_eq!((tm.time, tm.obt), (now, obt));
    assert_eq!(
        tm.report,
        Report::Time {
            rate_exponent: 5,
            obt,
            status: TIME_STATUS_FREE
        }
    );
    assert_eq!(
        b[14 + 7..n - 2],
        [[5, 0xAF, 0x04].as_slice(), &cuc(obt), &[0]].concat()[..]
    );
    // Another run's origin later than this stamp: not this run's packet.
    assert_eq!(
        decode_tm(&b[..n], TimeOrigin(origin.0 + 13_000_000_000)),
        Err(TmError::BeforeOrigin)
    );
}

/// A small deterministic generator for test inputs (64-bit LCG, Knuth's constants).
fn lcg(state: &mut u64) -> u64 {
    *state = state
        .wrapping_mul(6_364_136_223_846_793_005)
        .wrapping_add(1_442_695_040_888_963_407);
    *state >> 11
}

/// Every P-field layout CCSDS 301.0-B-4 §3.2.2 allows (1 to 4 coarse octets and 0 to 3 fine in the
/// first octet, up to 3 more coarse and 7 more fine in the second), read against the standard's
/// own arithmetic done here in 128 bits: seconds = the coarse octets as an integer, the fraction
/// = the fine octets over 256^fine, rounded half up to the nanosecond. A layout past 4 + 4, a time
/// code other than `010`, a reserved bit or a third P-field octet is refused with the first
/// octet.
#[test]
fn every_p_field_layout_reads_as_the_standard_says() {
    let mut seed = 0x5eed_c0c0_u64;
    let mut layouts = 0;
    for p1_lo in 0..=0x0Fu8 {
        for p2 in [None, Some(0u8)].into_iter().chain((0..=0x7Fu8).map(Some)) {
            let p1 = 0x20 | p1_lo | if p2.is_some() { 0x80 } else { 0 };
            let mut coarse = usize::from(p1_lo >> 2) + 1;
            let mut fine = usize::from(p1_lo & 3);
            let mut ok = true;
            if let Some(p2) = p2 {
                coarse += usize::from(p2 >> 5);
                fine += usize::from((p2 >> 2) & 7);
                ok = p2 & 0x03 == 0;
            }
            ok &= coarse <= 4 && fine <= 4;
            let mut b = std::vec![p1];
            b.extend(p2);
            let head = b.len();
            for _ in 0..coarse + fine {
                b.push(lcg(&mut seed) as u8);
            }
            b.push(0xEE); // what follows is not read
            let got = read_cuc_pfield(&b);
            if !ok {
                assert_eq!(got, Some(Err(p1)), "{b:02x?}");
                continue;
            }
            layouts += 1;
            let octets = |s: &[u8]| s.iter().fold(0u128, |a, &o| a * 256 + u128::from(o));
            let secs = octets(&b[head..head + coarse]);
            let frac = octets(&b[head + coarse..head + coarse + fine]);
            let scale = 1u128 << (8 * fine);
            let ns = secs * 1_000_000_000 + (frac * 2_000_000_000 + scale) / (2 * scale);
            let want = (Instant::from_nanos(ns as u64), head + coarse + fine);
            assert_eq!(got, Some(Ok(want)), "{b:02x?}");
            // One octet short of the layout: not there yet.
            assert_eq!(
                read_cuc_pfield(&b[..head + coarse + fine - 1]),
                None,
                "{b:02x?}"
            );
        }
    }
    // 1..4 coarse × 0..4 fine, each reachable in several ways.
    assert!(layouts > 20, "{layouts}");
    // Other time codes (level 1's 1958 epoch `001`, `011`, `100`…) are another epoch.
    for code in [0u8, 1, 3, 4, 5, 6, 7] {
        let p1 = (code << 4) | 0x0F;
        assert_eq!(
            read_cuc_pfield(&[p1, 0, 0, 0, 0, 0, 0, 0, 0]),
            Some(Err(p1))
        );
    }
    // A third P-field octet (the second's extension bit) is nothing this clock has.
    assert_eq!(
        read_cuc_pfield(&[0xAF, 0x84, 0, 0, 0, 0, 0, 0, 0, 0]),
        Some(Err(0xAF))
    );
}

/// CUC 4+4 of on-board time: the seconds as a 32-bit count (saturating), the fraction in 2⁻³² s
/// rounded down (never more than the instant), and read back to the same nanosecond.
#[test]
fn cuc_stamps_round_down_and_read_back_exact() {
    let mut seed = 7u64;
    for i in 0..2000 {
        let ns = match i {
            0 => 0,
            1 => 999_999_999,
            2 => u64::from(u32::MAX) * 1_000_000_000 + 999_999_999,
            _ => lcg(&mut seed) % (u64::from(u32::MAX) * 1_000_000_000),
        };
        let b = cuc(Instant::from_nanos(ns));
        let secs = u64::from(u32::from_be_bytes([b[0], b[1], b[2], b[3]]));
        let frac = u128::from(u32::from_be_bytes([b[4], b[5], b[6], b[7]]));
        assert_eq!(secs, ns / 1_000_000_000, "{ns}");
        // frac / 2³² ≤ sub-second part < (frac + 1) / 2³², in units of 1 ns · 2³².
        let sub = u128::from(ns % 1_000_000_000) << 32;
        assert!(frac * 1_000_000_000 <= sub, "{ns}");
        assert!(sub < (frac + 1) * 1_000_000_000, "{ns}");
        assert_eq!(from_cuc(&b), Instant::from_nanos(ns), "{ns}");
    }
    // Past 2³² − 1 s the seconds saturate.
    let late = cuc(Instant::from_nanos(u64::from(u32::MAX) * 2_000_000_000));
    assert_eq!(late[..4], u32::MAX.to_be_bytes());
    // A stamp cut short reads its missing octets as zero, never past the slice.
    assert_eq!(from_cuc(&[0, 0, 0, 3]), Instant::from_nanos(3_000_000_000));
    assert_eq!(from_cuc(&[]), Instant::EPOCH);
}

/// A request ID is the packet's first four octets: its sequence count the low 14 bits, its
/// APID the 11 bits under the version, type and secondary-header flag.
#[test]
fn request_ids_name_the_apid_and_sequence_count() {
    for (apid, seq) in [(0x7FF, 0x3FFF), (0x123, 0x2AAA), (0x400, 1), (0, 0x1555)] {
        let b = encode_tc_raw(apid, seq, MessageTypeId::new(17, 1), &[]);
        let r = RequestId::of(&b);
        assert_eq!((r.apid(), r.seq()), (apid, seq));
        assert_eq!(r.0, u32::from_be_bytes([b[0], b[1], b[2], b[3]]));
    }
    assert_eq!(RequestId::of(&[1, 2, 3]), RequestId::NONE);
    assert_eq!(RequestId::of(&[1, 2, 3, 4, 5]), RequestId(0x0102_0304));
}

/// A telecommand's secondary header says who sent it and which success reports it wants; both
/// travel with it whatever its service, and a refusal after the CRC names its sender.
#[test]
fn a_telecommand_names_its_sender_and_the_reports_it_wants() {
    let sender = Sender {
        source: 0xBEEF,
        ack: Ack(0b0101),
    };
    let squeeze = Command::SetSqueeze { force: 1.5 };
    let b = encode_tc_from(sender, 12, &squeeze);
    let t = decode_tc(&b, home(&squeeze), &p()).unwrap();
    assert_eq!(
        (t.source, t.ack, t.request),
        (0xBEEF, sender.ack, RequestId::of(&b))
    );
    let a = decode_request(&b, home(&squeeze), &p()).unwrap();
    assert_eq!(
        (a.request(), a.source(), a.ack()),
        (t.request, 0xBEEF, sender.ack)
    );
    let s = encode_tc_raw_from(sender, FSW_APID, 13, MessageTypeId::new(11, 3), &[]);
    let a = decode_request(&s, Mode::Safe, &p()).unwrap();
    assert!(matches!(
        a,
        Accepted::Schedule {
            tc: ScheduleTc::Reset,
            ..
        }
    ));
    assert_eq!(
        (a.request(), a.source(), a.ack()),
        (RequestId::of(&s), 0xBEEF, sender.ack)
    );
    // Refused after the CRC (not in this mode, another APID): the failure goes to its sender.
    let r = decode_tc(&b, Mode::Safe, &p()).unwrap_err();
    assert_eq!(
        (r.source, r.reason),
        (0xBEEF, Reject::NotInMode(Mode::Safe))
    );
    let other = encode_tc_raw_from(sender, FSW_APID, 14, MessageTypeId::new(17, 1), &[]);
    let mut other = other.clone();
    other[1] = 0x66;
    let r = decode_tc(&resealed(other), Mode::Safe, &p()).unwrap_err();
    assert_eq!((r.source, r.reason), (0xBEEF, Reject::WrongApid(0x066)));
    // A scheduling request's subtype, named when `decode_tc` refuses it.
    let r = decode_tc(&s, Mode::Safe, &p()).unwrap_err();
    assert_eq!(
        (r.source, r.reason),
        (
            0xBEEF,
            Reject::UnknownService {
                service: 11,
                subtype: 3
            }
        )
    );
}

/// The longest packet the uplink carries is taken to its checks, one octet more is too long;
/// a command's application data past its opcode and longest arguments is too long.
#[test]
fn the_uplink_and_command_length_limits_are_exact() {
    // A TC(11,4) of exactly UPLINK_MAX_LEN octets: the frame passes, its (wrong) sub-schedule
    // is what is refused.
    let mut app = std::vec![0u8; UPLINK_MAX_LEN - TC_MIN_LEN];
    app[0] = 2;
    let full = encode_uplink_raw(FSW_APID, 3, MessageTypeId::new(11, 4), &app);
    assert_eq!(full.len(), UPLINK_MAX_LEN);
    let r = decode_request(&full, Mode::Safe, &p()).unwrap_err();
    assert_eq!(
        (r.request, r.reason),
        (RequestId::of(&full), Reject::NoSubSchedule(2))
    );
    // One octet more, its length field and CRC right.
    let mut over = std::vec::Vec::from(&full[..full.len() - 2]);
    over.push(0);
    let len = (over.len() + 2 - PRIMARY_LEN - 1) as u16;
    over[4..6].copy_from_slice(&len.to_be_bytes());
    let crc = crc_ccitt_false(&over);
    over.extend_from_slice(&crc.to_be_bytes());
    let r = decode_request(&over, Mode::Safe, &p()).unwrap_err();
    assert_eq!(
        r.reason,
        Reject::TooLong {
            len: UPLINK_MAX_LEN + 1
        }
    );
    // An are-you-alive with ARGS_LEN + 1 octets of data: a command's longest frame, refused as
    // too long for its arguments after its header was read (so attributed).
    let noop = |n: usize| encode_tc_raw(FSW_APID, 4, MessageTypeId::new(17, 1), &[0xFFu8; 12][..n]);
    let r = decode_tc(&noop(ARGS_LEN + 1), Mode::Safe, &p()).unwrap_err();
    assert_eq!(
        (r.request, r.reason),
        (
            RequestId::of(&noop(ARGS_LEN + 1)),
            Reject::TooLong { len: TC_MAX_LEN }
        )
    );
    // The ground's command encoder cuts longer data to that longest frame.
    let cut = encode_tc_raw(
        FSW_APID,
        4,
        MessageTypeId::new(17, 1),
        &[0xFFu8; ARGS_LEN + 5],
    );
    assert_eq!(cut, noop(ARGS_LEN + 1));
    assert_eq!(cut.len(), TC_MAX_LEN);
    // One more (as the uplink carries it): past the longest command.
    let long = encode_uplink_raw(FSW_APID, 4, MessageTypeId::new(17, 1), &[0u8; ARGS_LEN + 2]);
    let r = decode_tc(&long, Mode::Safe, &p()).unwrap_err();
    assert_eq!(
        r.reason,
        Reject::TooLong {
            len: TC_MAX_LEN + 1
        }
    );
    // ARGS_LEN octets: the frame passes, the are-you-alive's (empty) arguments refuse them.
    let r = decode_tc(&noop(ARGS_LEN), Mode::Safe, &p()).unwrap_err();
    assert_eq!(
        (r.request, r.reason),
        (RequestId::of(&noop(ARGS_LEN)), Reject::UnusedArgsNonZero)
    );
}

/// The repeat check remembers exactly the last SEQ_WINDOW executed telecommands, by source and
/// count; a count of 0 forgets its own source's and no other's; a packet refused before the
/// decoder is counted as refused.
#[test]
fn the_repeat_window_is_full_width_and_per_source() {
    let from = |source: u16, seq: u16| {
        encode_tc_from(
            Sender {
                source,
                ack: Ack::NONE,
            },
            seq,
            &Command::NoOp {},
        )
    };
    let mut d = TcDecoder::new();
    let run = |d: &mut TcDecoder, source: u16, seq: u16| {
        let t = d.decode(&from(source, seq), Mode::Safe, &p())?;
        d.executed(t.request, t.source, t.crc, Ok(()));
        Ok::<(), TcRefusal>(())
    };
    for seq in 1..=SEQ_WINDOW as u16 {
        run(&mut d, 1, seq).unwrap();
    }
    // Every one of them is remembered.
    for seq in 1..=SEQ_WINDOW as u16 {
        let r = d.decode(&from(1, seq), Mode::Safe, &p()).unwrap_err();
        assert!(
            matches!(r.reason, Reject::Duplicate { failed: None, first } if Some(first) == packet_crc(&from(1, seq))),
            "seq {seq}: {r:?}"
        );
    }
    // Another source's same counts are its own.
    run(&mut d, 2, 5).unwrap();
    // That one pushed out the oldest (1, 1) only.
    run(&mut d, 1, 1).unwrap();
    assert!(d.decode(&from(1, 3), Mode::Safe, &p()).is_err());
    // Source 2 starts a session: its counts are forgotten, source 1's are kept.
    run(&mut d, 2, 0).unwrap();
    run(&mut d, 2, 5).unwrap();
    assert_eq!(
        d.decode(&from(1, 7), Mode::Safe, &p()).unwrap_err().reason,
        Reject::Duplicate {
            failed: None,
            first: packet_crc(&from(1, 7)).unwrap()
        }
    );
    let before = d.rejected();
    d.note_rejected();
    assert_eq!(d.rejected(), before + 1);
    assert_eq!(d.accepted(), SEQ_WINDOW as u32 + 4);
}

/// A telemetry packet written with `write_tm` around `data` (any length the headers carry).
fn tm_packet(service: u8, subtype: u8, data: &[u8]) -> std::vec::Vec<u8> {
    let h = super::downlink::TmHeader {
        seq: 21,
        counter: 0x1234,
        dest: 0xABCD,
        service,
        subtype,
        time: Instant::from_nanos(5_000_000_000),
    };
    let mut b = [0u8; TM_MAX_LEN];
    let n = write_tm(&mut b, &h, data).unwrap();
    std::vec::Vec::from(&b[..n])
}

/// `b` with its CRC made right again after an edit.
fn resealed_tm(mut b: std::vec::Vec<u8>) -> std::vec::Vec<u8> {
    let k = b.len();
    let crc = crc_ccitt_false(&b[..k - 2]);
    b[k - 2..].copy_from_slice(&crc.to_be_bytes());
    b
}

/// A command-rejected event with its suppressed count, and the packet the downlink makes of it.
fn rejection_event(suppressed: u16) -> (Event, std::vec::Vec<u8>) {
    let mut q = Downlink::<2, 2>::new();
    let e = Event {
        time: Instant::from_nanos(5_000_000_000),
        args: EventArgs::CommandRejected {
            reason: Reject::BadCrc,
            seq: Sequence(Some(5)),
        },
        suppressed,
    };
    assert!(q.event(&e));
    let mut b = [0u8; TM_MAX_LEN];
    let n = q.pop_packet(&mut b).unwrap();
    (e, std::vec::Vec::from(&b[..n]))
}

/// The ground refuses telemetry that is not the flight software's, field by field with its CRC
/// right: each header field (CCSDS 133.0-B-2 §4.1.3, PUS-C), the APID (its high bits too), the
/// length, and each report's data that is not the length or form its service lays down.
#[test]
fn the_ground_checks_every_telemetry_field() {
    let o = TimeOrigin(0);
    let alive = tm_packet(17, 2, &[]);
    let tm = decode_tm(&alive, o).unwrap();
    assert_eq!(
        (tm.seq, tm.counter, tm.dest, tm.report),
        (21, 0x1234, 0xABCD, Report::Alive)
    );
    let edits: [Edit<std::vec::Vec<u8>>; 5] = [
        ("version 1", |b| b[0] |= 0x20),
        ("telecommand type", |b| b[0] |= 0x10),
        ("no secondary header", |b| b[0] &= !0x08),
        ("first segment", |b| b[2] = (b[2] & 0x3F) | 0x40),
        ("PUS version 1", |b| {
            b[PRIMARY_LEN] = (b[PRIMARY_LEN] & 0x0F) | 0x10
        }),
    ];
    for (what, edit) in edits {
        let mut b = alive.clone();
        edit(&mut b);
        assert_eq!(
            decode_tm(&resealed_tm(b), o),
            Err(TmError::BadHeader),
            "{what}"
        );
    }
    for apid in [0x066u16, 0x165, 0x7FF] {
        let mut b = alive.clone();
        b[0] = (b[0] & 0xF8) | (apid >> 8) as u8;
        b[1] = apid as u8;
        assert_eq!(decode_tm(&resealed_tm(b), o), Err(TmError::WrongApid(apid)));
    }
    // Length: shorter than any packet, or not what the header declares.
    assert_eq!(
        decode_tm(&alive[..TM_MIN_LEN - 1], o),
        Err(TmError::Length(TM_MIN_LEN - 1))
    );
    let mut long = alive.clone();
    long.push(0);
    assert_eq!(decode_tm(&long, o), Err(TmError::Length(TM_MIN_LEN + 1)));
    // Reports whose data are not their service's.
    let req = 0x1865_C005u32.to_be_bytes();
    let reject = Reject::BadCrc.encode();
    let failure = [&req[..], &reject[..]].concat();
    let (e, packet) = rejection_event(0);
    let event = &packet[TM_MIN_LEN - CRC_LEN..packet.len() - CRC_LEN];
    assert_eq!(event.len(), 1 + EVENT_ARGS_LEN + 2);
    let sub = event_subtype(e.args.id().severity());
    assert!(decode_tm(&tm_packet(5, sub, event), o).is_ok());
    let mut time = std::vec![3, 0xAF, 0x04];
    time.extend_from_slice(&cuc(Instant::from_nanos(7)));
    time.push(0);
    assert!(decode_tm(&tm_packet(9, 2, &time), o).is_ok());
    let mut yamcs_p = time.clone();
    yamcs_p[1] = 0x2F;
    let bad: [(u8, u8, &[u8]); 14] = [
        (1, 1, &req[..3]),
        (1, 1, &failure[..5]),
        (1, 7, &failure),
        (1, 2, &req),
        (1, 8, &failure[..failure.len() - 1]),
        (5, 1 + sub % 4, event),
        (5, sub, &event[..event.len() - 1]),
        (17, 2, &[0]),
        (20, 2, &[1, 0, 1, 0, 0, 0, 0, 0, 0, 0]),
        (9, 2, &yamcs_p),
        (9, 2, &time[..time.len() - 1]),
        (9, 2, &[time.as_slice(), &[0]].concat()),
        (3, 25, &[HK_COUNT as u8]),
        (3, 25, &[0]),
    ];
    for (s, st, d) in bad {
        assert_eq!(
            decode_tm(&tm_packet(s, st, d), o),
            Err(TmError::BadData(s, st)),
            "{s},{st} {d:02x?}"
        );
    }
    for (s, st) in [
        (1, 5),
        (1, 9),
        (3, 26),
        (5, 5),
        (9, 1),
        (17, 1),
        (20, 3),
        (11, 1),
    ] {
        assert_eq!(
            decode_tm(&tm_packet(s, st, &[]), o),
            Err(TmError::UnknownService(s, st))
        );
    }
}

/// What `spacepackets` refuses before the ground's own checks keeps its meaning: a damaged
/// packet of the right length is a bad CRC, a PUS version it has no name for a bad header; an
/// event's suppressed count is read from its last two octets; every error says what it is.
#[test]
fn the_ground_names_a_bad_crc_an_unknown_pus_version_and_an_events_suppressed_count() {
    let o = TimeOrigin(0);
    let alive = tm_packet(17, 2, &[]);
    for at in [0, PRIMARY_LEN + 1, alive.len() - 3, alive.len() - 1] {
        let mut b = alive.clone();
        b[at] ^= 0x04;
        assert_eq!(decode_tm(&b, o), Err(TmError::BadCrc), "octet {at}");
    }
    for version in [0u8, 3, 7, 15] {
        let mut b = alive.clone();
        b[PRIMARY_LEN] = (b[PRIMARY_LEN] & 0x0F) | (version << 4);
        assert_eq!(
            decode_tm(&resealed_tm(b), o),
            Err(TmError::BadHeader),
            "PUS version {version}"
        );
    }
    let (e, packet) = rejection_event(0x0102);
    match decode_tm(&packet, o).map(|tm| tm.report) {
        Ok(Report::Event(got)) => assert_eq!(got, e),
        other => panic!("{other:?}"),
    }
    let errors = [
        (TmError::Length(9), "9 bytes"),
        (TmError::BadCrc, "CRC"),
        (TmError::BadHeader, "PUS-C"),
        (TmError::WrongApid(0x66), "APID 102"),
        (TmError::UnknownService(3, 26), "service 3,26"),
        (TmError::BadData(5, 1), "5,1 report"),
        (TmError::BeforeOrigin, "before the run's flight clock"),
    ];
    for (e, says) in errors {
        let text = std::format!("{e}");
        assert!(text.contains(says), "{e:?}: {text}");
    }
}

/// Telemetry packets are numbered as they leave, modulo 2¹⁴ (CCSDS 133.0-B-2 §4.1.3.4.2.2):
/// after 16 383 comes 0. A buffer too short for the next packet leaves it waiting.
#[test]
fn telemetry_counts_wrap_at_2_14_and_a_short_buffer_keeps_the_report() {
    let mut q = Downlink::<2, 2>::new();
    let t = Instant::from_nanos(1_000);
    let mut b = [0u8; TM_MAX_LEN];
    for i in 0..u32::from(SEQ_MODULO) + 2 {
        assert!(q.alive(t, 1));
        let n = q.pop_packet(&mut b).unwrap();
        let tm = decode_tm(&b[..n], TimeOrigin(0)).unwrap();
        assert_eq!(u32::from(tm.seq), i % u32::from(SEQ_MODULO));
    }
    assert!(q.alive(t, 1));
    let mut short = [0u8; TM_MIN_LEN - 1];
    assert_eq!(q.pop_packet(&mut short), None);
    assert_eq!(q.len(), 1);
    let n = q.pop_packet(&mut b).unwrap();
    assert_eq!(decode_tm(&b[..n], TimeOrigin(0)).unwrap().seq, 2);
    assert!(q.is_empty());
    assert_eq!(q.pop_packet(&mut b), None);
}
