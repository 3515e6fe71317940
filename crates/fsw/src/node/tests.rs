use super::*;
use crate::base::hw::ActuatorFrame;
use crate::base::hw::{FrameDigest, JOINT_COUNT, SensorFrame, THRUSTER_COUNT};
use crate::base::time::Instant;
use crate::components::fdir::FdirConfig;
use crate::components::sched::DueSet;
use crate::components::thrusters::Thruster;
use crate::dict::params::ParamId;
use crate::exec::TEST_CALIBRATION;
use crate::exec::gnc::{GncConfig, KnownObject};
#[cfg(feature = "space-link")]
use crate::protocol::frames::tests::tc_frame;
use crate::protocol::pus::TimeOrigin;
use dynamics::Vector2;
use dynamics::arl::ArlParams;
use dynamics::model::Inertial;

/// Eight 1 N jets on a 0.25 m circle, alternately turning each way (the robot's layout).
pub(super) fn jets() -> [Thruster; THRUSTER_COUNT] {
    let r = 0.25;
    core::array::from_fn(|k| {
        let a = core::f64::consts::FRAC_PI_4 * k as f64;
        let (s, c) = (libm::sin(a), libm::cos(a));
        Thruster {
            position: [r * c, r * s],
            direction: if k % 2 == 0 { [-s, c] } else { [s, -c] },
            thrust: 1.0,
        }
    })
}

fn config() -> FlightConfig {
    let jets = jets();
    let mut params = heapless::Vec::new();
    params.push((ParamId::TorqueLimit, 1.5)).unwrap();
    let mut control = GncConfig::new(ArlParams::representative());
    control.object = Some(KnownObject {
        params: dynamics::ObjectParams {
            inertial: Inertial {
                mass: 2.0,
                com: Vector2::zeros(),
                inertia: 0.1,
            },
            cups: [Vector2::new(-0.2, 0.0), Vector2::new(0.2, 0.0)],
        },
        cups: 2,
    });
    FlightConfig {
        epoch: Instant::from_nanos(5),
        origin: TimeOrigin(1_767_225_637_000_000_000),
        time_reports: 3,
        jets,
        calibration: TEST_CALIBRATION,
        fdir: FdirConfig::with_joint_limits([(-3.0, 3.0); JOINT_COUNT]),
        params,
        control,
    }
}

#[test]
fn a_config_round_trips_and_boots() {
    let c = config();
    let mut buf = [0u8; MAX_MESSAGE];
    let n = c.encode(&mut buf).unwrap();
    let back = FlightConfig::decode(&buf[..n]).unwrap();
    assert_eq!(back, c);
    // A robot that knows no object reads back knowing none.
    let mut bare = config();
    bare.control.object = None;
    let mut b = [0u8; MAX_MESSAGE];
    let m = bare.encode(&mut b).unwrap();
    assert_eq!(FlightConfig::decode(&b[..m]).unwrap(), bare);
    let fsw = boot(&back).unwrap();
    assert_eq!(fsw.params().get(ParamId::TorqueLimit), 1.5);
    let trailer = Trailer {
        session: 1,
        counter: 0,
    };
    key().seal(&mut buf[..n], trailer);
    assert_eq!(key().open(&buf[..n]), Ok(trailer));
    buf[10] ^= 1;
    assert_eq!(key().open(&buf[..n]), Err(MessageError::Auth));
    assert!(matches!(
        FlightConfig::decode(&buf[..n - 1]),
        Err(MessageError::Length { .. })
    ));
}

/// An in-memory link: the plant side's messages queued, the flight side's replies kept.
struct Script {
    inbox: heapless::Deque<heapless::Vec<u8, MAX_MESSAGE>, 8>,
    outbox: heapless::Vec<heapless::Vec<u8, MAX_MESSAGE>, 8>,
}

impl Transport for Script {
    type Error = ();
    fn recv(&mut self, buf: &mut [u8]) -> Result<usize, ()> {
        let m = self.inbox.pop_front().ok_or(())?;
        buf[..m.len()].copy_from_slice(&m);
        Ok(m.len())
    }
    fn send(&mut self, msg: &[u8]) -> Result<(), ()> {
        self.outbox
            .push(heapless::Vec::from_slice(msg).map_err(|_| ())?)
            .map_err(|_| ())
    }
}

fn key() -> LinkKey {
    LinkKey::new(&[7; KEY_LEN])
}

/// The session the plant side proposes in these tests (the node's nonce is 0: the run's).
const SESSION: u64 = 0x5e55_1011;

/// A plant-side message, sealed with the test key, the test session and `counter`.
fn sealed(
    counter: u32,
    f: impl FnOnce(&mut [u8]) -> Result<usize, MessageError>,
) -> heapless::Vec<u8, MAX_MESSAGE> {
    let mut buf = [0u8; MAX_MESSAGE];
    let n = f(&mut buf).unwrap();
    key().seal(
        &mut buf[..n],
        Trailer {
            session: SESSION,
            counter,
        },
    );
    heapless::Vec::from_slice(&buf[..n]).unwrap()
}

/// Hands `msg` to `node` as its transport would, and steps it.
fn step(node: &mut Node, msg: &[u8]) -> Result<Step, MessageError> {
    node.inbox()[..msg.len()].copy_from_slice(msg);
    node.step(msg.len(), &mut NoMeter)
}

fn keyed() -> Box<Node> {
    let mut node = Box::new(Node::new());
    node.set_key(key(), 0);
    node
}

#[test]
fn a_node_serves_a_run_and_its_digest_covers_the_frames() {
    let c = config();
    let sensors = SensorFrame {
        seq: 1,
        stamp: Instant::from_nanos(5),
        ..SensorFrame::default()
    };
    let s = sensors.to_wire();
    let later = SensorFrame {
        seq: 2,
        stamp: Instant::from_nanos(1_000_005),
        ..sensors
    }
    .to_wire();
    let packet = crate::protocol::pus::encode_tc(1, &crate::dict::cmd::Command::NoOp {});
    let mut link = Script {
        inbox: heapless::Deque::new(),
        outbox: heapless::Vec::new(),
    };
    let _ = link.inbox.push_back(sealed(0, |b| c.encode(b)));
    for (counter, (stamp, frame)) in (1..).zip([
        (5, Some(&s[..])),
        (1_000_005, Some(&later[..])),
        (2_000_005, None),
    ]) {
        let _ = link.inbox.push_back(sealed(counter, |b| {
            TickMessage {
                stamp: Instant::from_nanos(stamp),
                sensors: frame,
                uplink: &[&packet[..]],
                grant: 4,
                frames: false,
            }
            .encode(b)
        }));
    }
    let _ = link.inbox.push_back(sealed(4, encode_stop));
    let mut node = keyed();
    let summary = node.serve(&mut link, &mut NoMeter).unwrap();
    assert_eq!(summary.ticks, 3);
    assert_eq!(decode_ready(&link.outbox[0]).unwrap(), (Ok(()), SESSION));
    let mut digest = FrameDigest::new();
    let mut ticks = 0;
    let mut trail = heapless::Vec::<_, 8>::new();
    for (i, m) in link.outbox[1..4].iter().enumerate() {
        let reply = decode_reply(m).unwrap();
        assert_eq!(reply.report.tick, i as u64);
        // Tick 0's slow cycle queues more than the grant: it takes the grant, no more.
        let sent = reply.telemetry().count();
        eprintln!("reply {i}: {sent}");
        eprintln!("reply {i}: {sent}");
        assert!(sent <= 4, "{sent} for a grant of 4");
        for p in reply.telemetry() {
            let tm = crate::protocol::pus::decode_tm(p, TimeOrigin(0))
                .expect("the downlink's packets decode");
            if let crate::protocol::pus::Report::Verification { request, stage, .. } = tm.report {
                let _ = trail.push((request.seq(), stage));
            }
        }
        if i < 2 {
            digest.add(if i == 0 { &s } else { &later });
        }
        let a = reply.actuators.expect("a frame every tick");
        let (frame, stamp) = ActuatorFrame::from_wire(a).unwrap();
        assert_eq!(
            frame,
            ActuatorFrame {
                seq: i as u32 + 1,
                ..ActuatorFrame::SAFE
            },
            "Safe"
        );
        assert_eq!(stamp.as_nanos(), 5 + 1_000_000 * i as u64);
        digest.add(a);
        ticks += 1;
    }
    assert_eq!(ticks, 3);
    // The no-op, taken at tick 0's slow cycle, verified over the granted downlink.
    use crate::protocol::pus::Stage::{Accepted, Completed, Started};
    assert_eq!(trail[..], [(1, Accepted), (1, Started), (1, Completed)]);
    assert_eq!(summary.digest, digest.value());
    assert_eq!(RunSummary::decode(&link.outbox[4]).unwrap(), summary);
}

#[test]
fn a_reply_round_trips_its_report() {
    let report = TickReport {
        tick: 9,
        due: DueSet(0b101),
    };
    let mut buf = [0u8; MAX_MESSAGE];
    let mut w = begin(&mut buf, MSG_REPLY);
    w.put(&[0, 0, 0, 0]);
    report.put(&mut w);
    let n = finish(w).unwrap();
    assert_eq!(n, HEADER_LEN + 4 + REPORT_LEN + TRAILER_LEN);
    let back = decode_reply(&buf[..n]).unwrap();
    assert_eq!(back.report, report);
    assert!(back.actuators.is_none() && back.downlink.is_empty() && !back.frames);
    // A stream reader takes the length to read from the header.
    let header: [u8; HEADER_LEN] = buf[..HEADER_LEN].try_into().unwrap();
    assert_eq!(declared_length(&header), n);
    // A buffer of exactly the message's length holds it; one octet less does not.
    let mut exact = vec![0u8; n];
    let mut w = begin(&mut exact, MSG_REPLY);
    w.put(&[0, 0, 0, 0]);
    report.put(&mut w);
    assert_eq!(finish(w), Ok(n));
    let mut short = vec![0u8; n - 1];
    let mut w = begin(&mut short, MSG_REPLY);
    w.put(&[0, 0, 0, 0]);
    report.put(&mut w);
    assert_eq!(finish(w), Err(MessageError::Body));
    // A body longer than its layout, its length right, is refused.
    let mut w = begin(&mut buf, MSG_REPLY);
    w.put(&[0, 0, 0, 0]);
    report.put(&mut w);
    w.u8(0);
    let n = finish(w).unwrap();
    assert!(matches!(decode_reply(&buf[..n]), Err(MessageError::Body)));
}

/// The ready message carries the flight computer's answer: started, busy (read back as such,
/// so the plant side can say another run holds it), or the code and detail of a refusal.
#[test]
fn a_ready_message_round_trips_each_answer() {
    let mut buf = [0u8; MAX_MESSAGE];
    let param = BootError::Param(
        ParamId::TorqueLimit,
        crate::dict::params::ParamError::OutOfBounds,
    );
    for (sent, back) in [
        (Ok(()), Ok(())),
        (Err(BootError::Busy), Err(BootError::Busy)),
        (
            Err(param),
            Err(BootError::Remote(4, ParamId::TorqueLimit as u16)),
        ),
    ] {
        let n = encode_ready(sent, 0x0123_4567_89AB_CDEF, &mut buf).unwrap();
        assert_eq!(decode_ready(&buf[..n]), Ok((back, 0x0123_4567_89AB_CDEF)));
    }
}

/// Every refusal of a message says something of its own.
#[test]
fn each_message_error_has_its_own_text() {
    let errors = [
        MessageError::Length {
            declared: 10,
            got: 9,
        },
        MessageError::Auth,
        MessageError::Session(7),
        MessageError::Counter { last: 1, got: 9 },
        MessageError::Stamp { last: 1, got: 9 },
        MessageError::Version(1),
        MessageError::Unexpected(9),
        MessageError::Body,
    ];
    let mut texts: Vec<String> = errors.iter().map(|e| e.to_string()).collect();
    assert!(texts.iter().all(|t| t.len() > 10), "{texts:?}");
    texts.sort();
    texts.dedup();
    assert_eq!(texts.len(), errors.len());
}

/// One message at a time, as a transport in memory hands them over: outside a run only a
/// config is answered; in one, ticks and the stop; after the stop the node waits again.
#[test]
fn a_node_steps_one_message_at_a_time() {
    let mut node = keyed();
    let tick = sealed(1, |b| {
        TickMessage {
            stamp: Instant::from_nanos(5),
            sensors: None,
            uplink: &[],
            grant: 0,
            frames: false,
        }
        .encode(b)
    });
    assert_eq!(
        step(&mut node, &tick),
        Ok(Step::Dropped(MessageError::Unexpected(MSG_TICK))),
        "no run yet"
    );
    assert!(matches!(
        step(&mut node, &[1, 2, 3]),
        Ok(Step::Dropped(MessageError::Length { .. }))
    ));
    let Ok(Step::Ready(len, Ok(()))) = step(&mut node, &sealed(0, |b| config().encode(b))) else {
        panic!("the config starts the flight software")
    };
    assert_eq!(decode_ready(node.outbox(len)), Ok((Ok(()), SESSION)));
    assert!(node.flight_software().is_some());
    let Ok(Step::Reply(len)) = step(&mut node, &tick) else {
        panic!("a tick in a run is answered")
    };
    let reply = decode_reply(node.outbox(len)).unwrap();
    assert_eq!(reply.report.tick, 0);
    assert!(!reply.frames, "bare packets answered as such");
    assert!(reply.actuators.is_some(), "a frame every tick");
    assert_eq!(reply.telemetry().count(), 0, "a grant of 0");
    assert!(
        reply
            .report
            .due
            .contains(crate::components::sched::GroupId(0)),
        "the fast group"
    );
    let again = sealed(2, |b| config().encode(b));
    assert_eq!(
        step(&mut node, &again),
        Ok(Step::Dropped(MessageError::Unexpected(MSG_CONFIG))),
        "a second config in a run"
    );
    let Ok(Step::Done(len, summary)) = step(&mut node, &sealed(2, encode_stop)) else {
        panic!("the stop is answered")
    };
    assert_eq!((summary.ticks, summary.dropped), (1, 1));
    assert_eq!(RunSummary::decode(node.outbox(len)), Ok(summary));
    assert!(node.flight_software().is_none(), "the run is over");
    assert_eq!(
        step(&mut node, &tick),
        Ok(Step::Dropped(MessageError::Unexpected(MSG_TICK)))
    );
    // A configuration the flight software refuses is answered, and says why.
    let mut bad = config();
    bad.params[0].1 = f64::NAN;
    let Ok(Step::Ready(len, Err(BootError::Param(ParamId::TorqueLimit, _)))) =
        step(&mut node, &sealed(0, |b| bad.encode(b)))
    else {
        panic!("a refused parameter")
    };
    assert!(matches!(
        decode_ready(node.outbox(len)),
        Ok((Err(BootError::Remote(4, _)), SESSION))
    ));
    assert!(node.flight_software().is_none());
}

/// The counts in a tick's and a reply's headers are held to what the messages carry: at
/// most [`MAX_UPLINK`] telecommands and [`MAX_DOWNLINK`] granted packets, only the sensor
/// and frames flags set, each refused alone even when the body would read.
#[test]
fn tick_and_reply_headers_are_held_to_their_limits() {
    let tick = |flags: u8, n: u8, grant: u16| {
        let mut buf = [0u8; MAX_MESSAGE];
        let mut w = begin(&mut buf, MSG_TICK);
        w.u8(flags);
        w.u8(n);
        w.u16(grant);
        w.u64(9);
        for _ in 0..n {
            w.u16(0);
        }
        let len = finish(w).unwrap();
        decode_tick(&buf[..len]).map(|t| (t.telecommands().count(), t.grant))
    };
    let most = MAX_UPLINK as u8;
    let grant = MAX_DOWNLINK as u16;
    assert_eq!(tick(0, most, grant), Ok((MAX_UPLINK, grant as u8)));
    assert_eq!(tick(0, most + 2, grant), Err(MessageError::Body));
    assert_eq!(
        tick(FLAG_FRAMES, most, grant),
        Ok((MAX_UPLINK, grant as u8))
    );
    for flag in [4, 8, 0x80] {
        assert_eq!(tick(flag, most, grant), Err(MessageError::Body), "{flag}");
    }
    assert_eq!(tick(0, most, grant + 1), Err(MessageError::Body));
    let empty: [&[u8]; MAX_UPLINK + 1] = [&[]; MAX_UPLINK + 1];
    let mut buf = [0u8; MAX_MESSAGE];
    let at = |n: usize| TickMessage {
        stamp: Instant::from_nanos(9),
        sensors: None,
        uplink: &empty[..n],
        grant: 0,
        frames: false,
    };
    assert!(at(MAX_UPLINK).encode(&mut buf).is_ok());
    assert_eq!(at(MAX_UPLINK + 1).encode(&mut buf), Err(MessageError::Body));
    // A reply with a flag beyond the actuator frame's and the frames', its count within the
    // limit; the frames flag alone reads.
    for (flag, ok) in [(4u8, false), (0x40, false), (FLAG_FRAMES, true)] {
        let mut w = begin(&mut buf, MSG_REPLY);
        w.u8(flag);
        w.u8(0);
        w.u16(0);
        TickReport::default().put(&mut w);
        let len = finish(w).unwrap();
        let r = decode_reply(&buf[..len]);
        assert_eq!(r.is_ok(), ok, "{flag}");
        assert_eq!(r.map(|r| r.frames).unwrap_or(ok), ok);
    }
}

/// Telecommands of different lengths travel as they were received; a length beyond the
/// message, a packet longer than a telecommand can be, or a grant above the most a reply
/// carries is refused.
#[test]
fn a_tick_carries_telecommands_as_received_and_refuses_bad_lengths() {
    let noop = crate::protocol::pus::encode_tc(1, &crate::dict::cmd::Command::NoOp {});
    let short = [0x18u8, 0x65, 0xC0];
    let mut buf = [0u8; MAX_MESSAGE];
    let tick = TickMessage {
        stamp: Instant::from_nanos(7),
        sensors: None,
        uplink: &[&noop[..], &short[..], &[]],
        grant: 3,
        frames: false,
    };
    let n = tick.encode(&mut buf).unwrap();
    let back = decode_tick(&buf[..n]).unwrap();
    assert_eq!(back.grant, 3);
    assert_eq!(back.stamp, Instant::from_nanos(7));
    let tcs: heapless::Vec<&[u8], 4> = back.telecommands().collect();
    assert_eq!(tcs[..], [&noop[..], &short[..], &[][..]]);
    drop(tcs);
    // The second packet's length claims one byte more than the message holds.
    let at = HEADER_LEN + 12 + 2 + noop.len();
    buf[at] += 1;
    assert_eq!(decode_tick(&buf[..n]).unwrap_err(), MessageError::Body);
    let over = TickMessage {
        grant: MAX_DOWNLINK as u8 + 1,
        ..tick
    };
    assert_eq!(over.encode(&mut buf).unwrap_err(), MessageError::Body);
    // A packet longer than any telecommand goes cut at the longest the uplink carries.
    let long = [0u8; UPLINK_MAX_LEN + 5];
    let n = TickMessage {
        uplink: &[&long[..]],
        ..tick
    }
    .encode(&mut buf)
    .unwrap();
    let back = decode_tick(&buf[..n]).unwrap();
    assert_eq!(
        back.telecommands().next().map(<[u8]>::len),
        Some(UPLINK_MAX_LEN)
    );
}

/// The space link's end on the flight computer: TC frames as the radio received them go
/// through SDLS and FARM-1 to dispatch, the reply carries secured TM frames with the CLCW, and
/// a forged and a replayed frame are refused and counted in the `space_link` housekeeping
/// report the ground reads out of those frames.
#[cfg(feature = "space-link")]
#[test]
fn a_framed_tick_runs_the_space_link_on_board_and_reports_its_refusals() {
    use crate::dict::hk::SPACE_LINK_SID;
    use crate::protocol::frames::onboard::{downlink_sa, uplink_sa};
    use crate::protocol::frames::sdls::SecurityAssociation;
    use crate::protocol::frames::tc::FrameType;
    use crate::protocol::frames::tm;
    use crate::protocol::pus::{Report, decode_tm};

    let sdls = [0x33; 32];
    let mut node = keyed();
    node.set_space_link(&sdls, 1);
    let c = config();
    let cfg = sealed(0, |b| c.encode(b));
    node.inbox()[..cfg.len()].copy_from_slice(&cfg);
    assert!(matches!(
        node.step(cfg.len(), &mut NoMeter),
        Ok(Step::Ready(_, Ok(())))
    ));
    let mut ground = SecurityAssociation::new(&uplink_sa(&sdls), 1, None);
    let mut forger = SecurityAssociation::new(&uplink_sa(&[0x44; 32]), 1, None);
    let mut tm_sa = SecurityAssociation::new(&downlink_sa(&sdls), 1, None);
    let noop = crate::protocol::pus::encode_tc(1, &crate::dict::cmd::Command::NoOp {});
    let set_vr = tc_frame(&mut ground, FrameType::Bc, 0, &[0x82, 0, 0]);
    let ad = tc_frame(&mut ground, FrameType::Ad, 0, &noop);
    let forged = tc_frame(&mut forger, FrameType::Bd, 0, &noop);
    let mut damaged = tc_frame(&mut ground, FrameType::Ad, 1, &noop);
    damaged[9] ^= 0x10;
    let (mut alive, mut hk, mut frames_down) = (0, None, 0);
    for k in 1..=1500u32 {
        let uplink: heapless::Vec<&[u8], 4> = match k {
            1 => heapless::Vec::from_slice(&[&set_vr[..], &ad[..]]).unwrap(),
            // The forged frame, the Set V(R) again bit for bit, a frame with a flipped bit.
            300 => heapless::Vec::from_slice(&[&forged[..], &set_vr[..], &damaged[..]]).unwrap(),
            _ => heapless::Vec::new(),
        };
        let msg = sealed(k, |b| {
            TickMessage {
                stamp: Instant::from_nanos(5 + u64::from(k - 1) * 1_000_000),
                sensors: None,
                uplink: &uplink,
                grant: 1,
                frames: true,
            }
            .encode(b)
        });
        node.inbox()[..msg.len()].copy_from_slice(&msg);
        let Ok(Step::Reply(len)) = node.step(msg.len(), &mut NoMeter) else {
            panic!("tick {k} not answered");
        };
        let reply = decode_reply(node.outbox(len)).unwrap();
        assert!(reply.frames);
        for f in reply.telemetry() {
            assert_eq!(f.len(), tm::TM_FRAME_LEN);
            let mut f: heapless::Vec<u8, { tm::TM_FRAME_LEN }> =
                heapless::Vec::from_slice(f).unwrap();
            let t = tm::read_secured(&mut f, &mut tm_sa).unwrap();
            frames_down += 1;
            assert_eq!(t.clcw.map(|c| c.lockout), Some(false));
            for p in tm::packets(&f[t.data.0..t.data.1]) {
                match decode_tm(p, TimeOrigin(0)).unwrap().report {
                    Report::Alive => alive += 1,
                    Report::Housekeeping { sid, values } if sid == SPACE_LINK_SID => {
                        hk = Some(values)
                    }
                    _ => {}
                }
            }
        }
    }
    assert_eq!(alive, 1, "the noop ran once, from its frame");
    // About 36 housekeeping reports a second at two or three a frame, and idle frames.
    assert!(frames_down > 20, "{frames_down}");
    // In SPACE_LINK_POINTS order: frames in, taken, damaged, forged, replayed, FARM-1
    // discards, lockouts, TM frames.
    let v = hk.expect("a space_link report came down");
    assert_eq!(&v[..7], &[5.0, 1.0, 1.0, 1.0, 1.0, 0.0, 0.0]);
    assert!(v[7] > 10.0 && v[7] <= f64::from(frames_down), "{v:?}");
    let s = node.space_link().unwrap();
    assert_eq!(
        (s.bad_auth, s.replayed, s.bad_frame, s.accepted),
        (1, 1, 1, 1)
    );

    // Frames to a flight computer without the space link's key: dropped, nothing run.
    let mut bare = keyed();
    bare.inbox()[..cfg.len()].copy_from_slice(&cfg);
    assert!(bare.step(cfg.len(), &mut NoMeter).is_ok());
    let msg = sealed(1, |b| {
        TickMessage {
            stamp: Instant::from_nanos(5),
            sensors: None,
            uplink: &[&ad[..]],
            grant: 1,
            frames: true,
        }
        .encode(b)
    });
    bare.inbox()[..msg.len()].copy_from_slice(&msg);
    assert_eq!(
        bare.step(msg.len(), &mut NoMeter),
        Ok(Step::Dropped(MessageError::Body))
    );
    assert_eq!(bare.dropped(), 1);
}

/// A boot refusal the plant side decodes from the ready message says what the flight computer
/// said: each code its own reason (none of them the unknown one), the same words as the
/// flight computer's own message where this side can build that error, and a parameter named
/// only when a parameter was refused.
#[test]
fn a_refused_boot_reads_on_the_plant_side_as_on_the_flight_computer() {
    let unknown = BootError::Remote(99, 0).to_string();
    let reasons: Vec<String> = (1..=6)
        .map(|c| BootError::Remote(c, 0).to_string())
        .collect();
    for (c, r) in (1..).zip(&reasons) {
        assert_ne!(*r, unknown, "code {c}");
        assert!(
            r.starts_with("the flight computer refused its configuration: "),
            "{r}"
        );
    }
    let mut distinct = reasons.clone();
    distinct.sort();
    distinct.dedup();
    assert_eq!(distinct.len(), reasons.len(), "{reasons:?}");
    // The words both sides use, checked on the flight computer's own message where this side
    // can build the error.
    let words = [
        (1, "the thrusters do not work", None),
        (2, "the flight model cannot be built", None),
        (3, "the flight software cannot start", None),
        (
            4,
            "was refused",
            Some(BootError::Param(
                ParamId::TorqueLimit,
                crate::dict::params::ParamError::OutOfBounds,
            )),
        ),
        (5, "read", Some(BootError::Unreadable(MessageError::Auth))),
        (6, "serving another run", Some(BootError::Busy)),
    ];
    for (code, w, own) in words {
        assert!(
            reasons[code - 1].contains(w),
            "{code}: {}",
            reasons[code - 1]
        );
        if let Some(e) = own {
            assert_eq!(usize::from(e.code().0), code, "{e:?}");
            assert!(e.to_string().contains(w), "{e}");
        }
    }
    // Only a refused parameter's detail names the parameter.
    let id = ParamId::TorqueLimit as u16;
    let named = BootError::Remote(4, id).to_string();
    assert!(
        named.ends_with(&format!(" ({})", ParamId::TorqueLimit)),
        "{named}"
    );
    for c in [1, 2, 3, 5, 6] {
        let r = BootError::Remote(c, id).to_string();
        assert!(!r.contains(&ParamId::TorqueLimit.to_string()), "{r}");
    }
    // No parameter has that number: nothing named.
    let r = BootError::Remote(4, u16::MAX).to_string();
    assert!(r.ends_with("a parameter was refused"), "{r}");
}

/// While a run is served, a configuration from a second peer is answered busy and the run goes
/// on; anything else from elsewhere is dropped and counted. Outside a run nothing is answered
/// busy. Once the run is abandoned a configuration starts a new one, in the session the node's
/// nonce makes.
#[test]
fn a_second_peer_is_refused_busy_and_an_abandoned_run_starts_afresh() {
    let mut node = keyed();
    let refuse = |node: &mut Node, msg: &[u8]| {
        node.inbox()[..msg.len()].copy_from_slice(msg);
        node.refuse(msg.len())
    };
    let cfg = sealed(0, |b| config().encode(b));
    assert!(!node.in_run());
    assert_eq!(refuse(&mut node, &cfg), None, "no run to be busy with");
    assert_eq!((node.busy(), node.dropped()), (0, 1));
    let Ok(Step::Ready(_, Ok(()))) = step(&mut node, &cfg) else {
        panic!("the config starts the flight software")
    };
    assert!(node.in_run());
    let dropped = node.dropped();
    let Some(len) = refuse(&mut node, &cfg) else {
        panic!("a second peer's configuration is answered")
    };
    assert_eq!(
        decode_ready(node.outbox(len)),
        Ok((Err(BootError::Busy), 0))
    );
    assert_eq!(
        key().open(node.outbox(len)).map(|t| t.session),
        Ok(SESSION),
        "sealed for the peer that asked"
    );
    assert_eq!((node.busy(), node.dropped()), (1, dropped));
    assert_eq!(refuse(&mut node, &[1, 2, 3]), None);
    assert_eq!((node.busy(), node.dropped()), (1, dropped + 1));
    assert!(node.in_run(), "the run is untouched");
    node.abandon();
    assert!(!node.in_run());
    node.set_nonce(0x55);
    let Ok(Step::Ready(len, Ok(()))) = step(&mut node, &cfg) else {
        panic!("an abandoned run's flight computer starts again")
    };
    assert_eq!(
        decode_ready(node.outbox(len)).map(|(_, s)| s),
        Ok(SESSION ^ 0x55)
    );
}

/// A tick's stamp must move on: the first may equal the epoch, each later one must pass the
/// last, by at most [`MAX_STAMP_STEP`] for each counted message since it. A refused stamp
/// moves nothing, so the counter may be taken again.
#[test]
fn a_tick_stamp_moves_forward_by_no_more_than_its_counted_steps() {
    let mut node = keyed();
    let epoch = config().epoch.as_nanos();
    assert!(matches!(
        step(&mut node, &sealed(0, |b| config().encode(b))),
        Ok(Step::Ready(_, Ok(())))
    ));
    let tick = |counter: u32, stamp: u64| {
        sealed(counter, |b| {
            TickMessage {
                stamp: Instant::from_nanos(stamp),
                sensors: None,
                uplink: &[],
                grant: 0,
                frames: false,
            }
            .encode(b)
        })
    };
    let stamp = |last, got| Ok(Step::Dropped(MessageError::Stamp { last, got }));
    assert_eq!(
        step(&mut node, &tick(1, epoch - 1)),
        stamp(epoch, epoch - 1),
        "before the epoch"
    );
    assert!(
        matches!(step(&mut node, &tick(1, epoch)), Ok(Step::Reply(_))),
        "the epoch itself is the first tick's stamp"
    );
    assert_eq!(
        step(&mut node, &tick(2, epoch)),
        stamp(epoch, epoch),
        "the same stamp twice"
    );
    let one = epoch + MAX_STAMP_STEP;
    assert!(
        matches!(step(&mut node, &tick(2, one)), Ok(Step::Reply(_))),
        "a whole step for one message"
    );
    assert_eq!(
        step(&mut node, &tick(4, one + 2 * MAX_STAMP_STEP + 1)),
        stamp(one, one + 2 * MAX_STAMP_STEP + 1),
        "past two steps for two messages"
    );
    assert!(
        matches!(
            step(&mut node, &tick(4, one + 2 * MAX_STAMP_STEP)),
            Ok(Step::Reply(_))
        ),
        "two steps for two messages"
    );
    let Ok(Step::Done(_, summary)) = step(&mut node, &sealed(5, encode_stop)) else {
        panic!("the stop is answered")
    };
    assert_eq!((summary.ticks, summary.dropped), (3, 3));
}

/// Why a served run ended reads as the link, the message or the boot refusal.
#[test]
fn a_node_error_names_what_ended_the_run() {
    let texts = [
        NodeError::<&str>::Transport("reset").to_string(),
        NodeError::<&str>::Message(MessageError::Auth).to_string(),
        NodeError::<&str>::Boot(BootError::Busy).to_string(),
    ];
    assert!(
        texts[0].contains("link failed") && texts[0].contains("reset"),
        "{texts:?}"
    );
    assert_eq!(texts[1], MessageError::Auth.to_string());
    assert_eq!(texts[2], BootError::Busy.to_string());
}

/// The node's refusals in a run reach housekeeping: their structure stays off while the link
/// is clean and comes on with the first refusal, each kind in its own point.
#[test]
fn the_lab_links_refusals_reach_housekeeping_from_the_first() {
    use crate::dict::hk::LAB_LINK_SID;
    use crate::dict::tlm::Point;
    let mut node = keyed();
    let epoch = config().epoch.as_nanos();
    let cfg = sealed(0, |b| config().encode(b));
    assert!(matches!(step(&mut node, &cfg), Ok(Step::Ready(_, Ok(())))));
    let tick = |counter: u32, seq: u32| {
        let frame = SensorFrame {
            seq,
            stamp: Instant::from_nanos(epoch),
            ..SensorFrame::default()
        }
        .to_wire();
        sealed(counter, |b| {
            TickMessage {
                stamp: Instant::from_nanos(epoch + u64::from(counter) * 1_000_000),
                sensors: Some(&frame[..]),
                uplink: &[],
                grant: 0,
                frames: false,
            }
            .encode(b)
        })
    };
    let counts = |node: &Node| {
        let fsw = node.flight_software().unwrap();
        (
            [Point::LlDropped, Point::LlFramesRefused, Point::LlBusy]
                .map(|p| fsw.telemetry().get(p)),
            fsw.housekeeping().enabled(LAB_LINK_SID),
        )
    };
    assert!(matches!(step(&mut node, &tick(1, 1)), Ok(Step::Reply(_))));
    assert_eq!(counts(&node), ([0.0; 3], false), "a clean link");
    // A forged tick (its MAC broken), a frame numbered past the window, a second peer.
    let mut forged = tick(2, 2);
    let last = forged.len() - 1;
    forged[last] ^= 1;
    assert_eq!(
        step(&mut node, &forged),
        Ok(Step::Dropped(MessageError::Auth))
    );
    assert!(matches!(
        step(&mut node, &tick(2, 1000)),
        Ok(Step::Reply(_))
    ));
    assert_eq!(counts(&node), ([1.0, 1.0, 0.0], true), "on from the first");
    node.inbox()[..cfg.len()].copy_from_slice(&cfg);
    assert!(node.refuse(cfg.len()).is_some());
    assert!(matches!(step(&mut node, &tick(3, 3)), Ok(Step::Reply(_))));
    assert_eq!(counts(&node), ([1.0, 1.0, 1.0], true));
    // A new run counts afresh, and starts with the structure off.
    node.abandon();
    assert!(matches!(step(&mut node, &cfg), Ok(Step::Ready(_, Ok(())))));
    assert!(matches!(step(&mut node, &tick(1, 1)), Ok(Step::Reply(_))));
    assert_eq!(counts(&node), ([0.0; 3], false));
}

/// A space link key file: 64 hexadecimal digits, then, after white space, at most 16 more for
/// the downlink's first anti-replay sequence number; anything else is refused with where.
#[test]
fn a_space_key_file_is_the_key_and_an_optional_first_sequence_number() {
    use super::auth::KeyError;
    use super::spacelink::{KEY_LEN, parse_space_key};
    let key: [u8; KEY_LEN] = core::array::from_fn(|i| (i * 37 + 5) as u8);
    let hex: std::string::String = key.iter().map(|b| std::format!("{b:02x}")).collect();
    let parse = |text: &str| parse_space_key(text.as_bytes());
    assert_eq!(parse(&hex), Ok((key, None)));
    assert_eq!(parse(&std::format!("{hex}\n")), Ok((key, None)));
    assert_eq!(
        parse(&std::format!("{hex}\n \t00aE9f\n")),
        Ok((key, Some(0xAE9F)))
    );
    assert_eq!(
        parse(&std::format!("{hex} ffffffffffffffff")),
        Ok((key, Some(u64::MAX))),
        "16 digits, the most"
    );
    assert_eq!(
        parse(&std::format!("{hex} 1ffffffffffffffff")),
        Err(KeyError::Length(2 * KEY_LEN + 17)),
        "17 digits"
    );
    assert_eq!(
        parse(&std::format!("{hex} 12g4")),
        Err(KeyError::Digit(2 * KEY_LEN + 1 + 2))
    );
    assert_eq!(
        parse(&std::format!("{hex} 1 2")),
        Err(KeyError::Length(2 * KEY_LEN + 17)),
        "a third word"
    );
    assert_eq!(parse(""), Err(KeyError::Length(0)));
    assert_eq!(parse(&hex[..62]), Err(KeyError::Length(62)));
}

/// Whether the ground's association reads the TM frame after the length in `reply`.
#[cfg(feature = "space-link")]
fn ground_reads(reply: &[u8], sa: &mut crate::protocol::frames::sdls::SecurityAssociation) -> bool {
    use crate::protocol::frames::tm;
    let mut f: heapless::Vec<u8, { tm::TM_FRAME_LEN }> =
        heapless::Vec::from_slice(&reply[2..2 + tm::TM_FRAME_LEN]).unwrap();
    tm::read_secured(&mut f, sa).is_ok()
}

/// The space link's end alone, under a booted flight software: it counts a run's frames into
/// their points and switches their report on at the run's first tick; it takes at most
/// [`PACKETS_PER_TICK`](crate::protocol::frames::onboard::PACKETS_PER_TICK) packets a tick and
/// writes at most the frames the radio grants, one; a new run counts from zero again while its
/// TM frames' sequence numbers go on from the last run's.
#[cfg(feature = "space-link")]
#[test]
fn the_space_link_end_counts_each_run_and_sends_what_the_radio_takes() {
    use super::spacelink::{MAX_TM_FRAMES, SpaceLinkEnd};
    use crate::base::hw::wire::Writer;
    use crate::base::time::{Clock, LockstepClock};
    use crate::dict::hk::SPACE_LINK_SID;
    use crate::dict::tlm::SPACE_LINK_POINTS;
    use crate::exec::FlightSoftware;
    use crate::exec::gnc::ArlGnc;
    use crate::protocol::frames::onboard::{
        OnboardStats, PACKETS_PER_TICK, downlink_sa, uplink_sa,
    };
    use crate::protocol::frames::sdls::SecurityAssociation;
    use crate::protocol::frames::tc::FrameType;
    use crate::protocol::frames::tm;

    let sdls = [0x5a; 32];
    let mut end = SpaceLinkEnd::keyed(&sdls, 0).unwrap();
    let mut fsw = boot(&config()).unwrap();
    assert_eq!(end.stats(), OnboardStats::default());
    assert!(!fsw.housekeeping().enabled(SPACE_LINK_SID));
    let mut ground = SecurityAssociation::new(&uplink_sa(&sdls), 1, None);
    let mut tm_sa = SecurityAssociation::new(&downlink_sa(&sdls), 1, None);
    let noop = crate::protocol::pus::encode_tc(1, &crate::dict::cmd::Command::NoOp {});
    let set_vr = tc_frame(&mut ground, FrameType::Bc, 0, &[0x82, 0, 0]);
    let ad = tc_frame(&mut ground, FrameType::Ad, 0, &noop);
    // A Set V(R), a noop, the noop again (an SDLS replay), a frame with no header.
    end.receive(
        [&set_vr[..], &ad[..], &ad[..], &[0u8; 3][..]].into_iter(),
        &mut fsw,
    );
    let s = end.stats();
    assert_eq!(
        (s.tc_frames, s.control, s.accepted, s.replayed, s.bad_frame),
        (4, 1, 1, 1, 1)
    );
    let points = |fsw: &FlightSoftware<ArlGnc>| SPACE_LINK_POINTS.map(|p| fsw.telemetry().get(p));
    assert_eq!(points(&fsw), [4.0, 1.0, 1.0, 0.0, 1.0, 0.0, 0.0, 0.0]);
    assert!(
        fsw.housekeeping().enabled(SPACE_LINK_SID),
        "on from the first tick"
    );

    // Ticks whose packets nobody takes: the downlink queue fills.
    let mut clock = LockstepClock::new(Instant::from_nanos(5));
    let quiet = SensorFrame::default();
    for _ in 0..600 {
        clock.advance(crate::base::time::Duration::from_millis(1));
        fsw.tick(&clock, &quiet);
    }
    let queued = fsw.downlink_len();
    assert!(queued > 2 * usize::from(PACKETS_PER_TICK), "{queued}");
    let now = clock.now().as_nanos();
    let mut reply = [0u8; 4 * tm::TM_FRAME_LEN];
    // No frame granted: packets go into the frames being filled, none is written.
    let mut w = Writer::new(&mut reply, 0);
    assert_eq!(end.send(&mut fsw, now, 0, &mut w), 0);
    assert_eq!(w.position(), 0);
    let taken = queued - fsw.downlink_len();
    assert!(
        (1..=usize::from(PACKETS_PER_TICK)).contains(&taken),
        "{taken} of {queued}"
    );
    // Granted more than one: one frame, its length first, that the ground reads.
    let mut frames_read = 0;
    for grant in [3, 1, u8::MAX] {
        let before = fsw.downlink_len();
        let mut w = Writer::new(&mut reply, 0);
        assert_eq!(end.send(&mut fsw, now, grant, &mut w), MAX_TM_FRAMES);
        assert_eq!(w.position(), 2 + tm::TM_FRAME_LEN);
        assert!(before - fsw.downlink_len() <= usize::from(PACKETS_PER_TICK));
        assert_eq!(
            usize::from(u16::from_le_bytes([reply[0], reply[1]])),
            tm::TM_FRAME_LEN
        );
        assert!(ground_reads(&reply, &mut tm_sa));
        frames_read += 1;
    }
    // Each call took at most its share: the queue is not yet empty.
    assert!(fsw.downlink_len() > 0);
    assert_eq!(end.stats().tm_frames, frames_read);

    // A new run: nothing counted yet, its first tick's counts from zero; its frames numbered
    // on from the last run's, so the ground's association reads them as the next ones.
    end.restart();
    assert_eq!(end.stats(), OnboardStats::default());
    end.receive(core::iter::empty(), &mut fsw);
    assert_eq!(points(&fsw), [0.0; 8]);
    let mut w = Writer::new(&mut reply, 0);
    assert_eq!(end.send(&mut fsw, now, 1, &mut w), 1);
    assert!(ground_reads(&reply, &mut tm_sa));
    // A run keyed afresh numbers its frames from 1 again: the ground refuses them as replays.
    let mut fresh = SpaceLinkEnd::keyed(&sdls, 1).unwrap();
    let mut w = Writer::new(&mut reply, 0);
    assert_eq!(fresh.send(&mut fsw, now, 1, &mut w), 1);
    assert!(!ground_reads(&reply, &mut tm_sa));
}
