//! A flight computer under attack by a peer holding the key or not: every message that fails a
//! check (tag, session, counter, stamp, kind, layout) is dropped and counted, and the run is
//! the unattacked run's to the bit (ticks, digest, actuator frames, every telemetry packet but
//! their counts), with the laboratory link's housekeeping report telling of the attacks.

use super::*;
use crate::base::hw::ActuatorFrame;
use crate::base::hw::{JOINT_COUNT, SensorFrame};
use crate::base::time::Instant;
use crate::components::fdir::FdirConfig;
use crate::exec::TEST_CALIBRATION;
use crate::exec::gnc::GncConfig;
use crate::protocol::pus::TimeOrigin;
use dynamics::arl::ArlParams;

fn config() -> FlightConfig {
    let jets = super::tests::jets();
    FlightConfig {
        epoch: Instant::from_nanos(5),
        origin: TimeOrigin(1_767_225_637_000_000_000),
        time_reports: 3,
        jets,
        calibration: TEST_CALIBRATION,
        fdir: FdirConfig::with_joint_limits([(-3.0, 3.0); JOINT_COUNT]),
        params: heapless::Vec::new(),
        control: GncConfig::new(ArlParams::representative()),
    }
}

const SESSION: u64 = 0xfeed_0001;
const NONCE: u64 = 0x0bad_cafe;

fn key(b: u8) -> LinkKey {
    LinkKey::new(&[b; KEY_LEN])
}

/// A message written by `f`, sealed with `key`, `session` and `counter`.
fn sealed(
    key: &LinkKey,
    session: u64,
    counter: u32,
    f: impl FnOnce(&mut [u8]) -> Result<usize, MessageError>,
) -> std::vec::Vec<u8> {
    let mut buf = [0u8; MAX_MESSAGE];
    let n = f(&mut buf).unwrap();
    key.seal(&mut buf[..n], Trailer { session, counter });
    buf[..n].to_vec()
}

fn tick_at(
    stamp_ns: u64,
    seq: u32,
    uplink: &[&[u8]],
) -> impl FnOnce(&mut [u8]) -> Result<usize, MessageError> {
    let frame = SensorFrame {
        seq,
        stamp: Instant::from_nanos(stamp_ns),
        ..SensorFrame::default()
    }
    .to_wire();
    let uplink: std::vec::Vec<std::vec::Vec<u8>> = uplink.iter().map(|p| p.to_vec()).collect();
    move |b| {
        let refs: std::vec::Vec<&[u8]> = uplink.iter().map(|p| &p[..]).collect();
        TickMessage {
            stamp: Instant::from_nanos(stamp_ns),
            sensors: Some(&frame),
            uplink: &refs,
            grant: 2,
            frames: false,
        }
        .encode(b)
    }
}

fn step(node: &mut Node, msg: &[u8]) -> Step {
    node.inbox()[..msg.len()].copy_from_slice(msg);
    node.step(msg.len(), &mut NoMeter).unwrap()
}

/// Each attack, with what the node must say of it: the message and the check that drops it.
fn attacks(
    session: u64,
    counter: u32,
    stamp: u64,
    seq: u32,
) -> std::vec::Vec<(&'static str, std::vec::Vec<u8>)> {
    let k = key(1);
    let wrong = key(2);
    let safe = crate::protocol::pus::encode_tc(
        1,
        &crate::dict::cmd::Command::SetMode {
            mode: crate::dict::mode::Mode::Safe,
        },
    );
    let next = counter + 1;
    let mut forged_crc = sealed(&k, session, next, tick_at(stamp + 1_000_000, seq + 1, &[]));
    let last = forged_crc.len() - 1;
    forged_crc[last] ^= 0x40;
    std::vec![
        ("garbage", (0..97u8).map(|i| i.wrapping_mul(37)).collect()),
        ("empty", std::vec::Vec::new()),
        ("forged tag (the CRC's place)", forged_crc),
        (
            "forged stop (another key)",
            sealed(&wrong, session, next, encode_stop)
        ),
        (
            "forged telecommand set_mode(safe) (another key)",
            sealed(
                &wrong,
                session,
                next,
                tick_at(stamp + 1_000_000, seq + 1, &[&safe[..]])
            ),
        ),
        (
            "far-future stamp (the key, the next counter)",
            sealed(
                &k,
                session,
                next,
                tick_at(stamp + 1_000_000_000_000_000, seq + 1, &[])
            ),
        ),
        (
            "a stamp back in time (the key, the next counter)",
            sealed(&k, session, next, tick_at(stamp - 1, seq + 1, &[])),
        ),
        (
            "huge counter (the key)",
            sealed(
                &k,
                session,
                1 << 30,
                tick_at(stamp + 1_000_000, seq + 1, &[])
            ),
        ),
        (
            "replayed tick (the key, the last counter)",
            sealed(&k, session, counter, tick_at(stamp, seq, &[])),
        ),
        (
            "a tick of another run's session (the key)",
            sealed(&k, SESSION, next, tick_at(stamp + 1_000_000, seq + 1, &[])),
        ),
        (
            "a second configuration in the run (the key)",
            sealed(&k, session, next, |b| config().encode(b)),
        ),
    ]
}

#[test]
fn every_attack_is_dropped_and_counted_and_the_run_is_the_unattacked_one() {
    let k = key(1);
    let mut runs = [Box::new(Node::new()), Box::new(Node::new())];
    let mut replies: [std::vec::Vec<std::vec::Vec<u8>>; 2] = [std::vec![], std::vec![]];
    let mut summaries = [None, None];
    let mut dropped = 0u64;
    let mut names = std::vec::Vec::new();
    for (attacked, node) in runs.iter_mut().enumerate() {
        node.set_key(k.clone(), NONCE);
        let Step::Ready(len, Ok(())) = step(node, &sealed(&k, SESSION, 0, |b| config().encode(b)))
        else {
            panic!("starts")
        };
        let (_, session) = decode_ready(node.outbox(len)).unwrap();
        assert_eq!(
            session,
            SESSION ^ NONCE,
            "the node's nonce is in the session"
        );
        let mut counter = 0;
        for i in 0..40u32 {
            let stamp = 5 + 1_000_000 * u64::from(i);
            if attacked == 1 && i > 0 {
                for (name, m) in attacks(session, counter, stamp - 1_000_000, i) {
                    match step(node, &m) {
                        Step::Dropped(_) => dropped += 1,
                        other => panic!("{name}: {other:?}"),
                    }
                    if i == 1 {
                        names.push(name);
                    }
                }
            }
            counter += 1;
            let Step::Reply(len) = step(
                node,
                &sealed(&k, session, counter, tick_at(stamp, i + 1, &[])),
            ) else {
                panic!("tick {i} answered")
            };
            let reply = node.outbox(len).to_vec();
            assert_eq!(
                k.open(&reply).map(|t| t.counter),
                Ok(counter),
                "the reply names the tick"
            );
            replies[attacked].push(reply);
        }
        let Step::Done(_, s) = step(node, &sealed(&k, session, counter + 1, encode_stop)) else {
            panic!("stops")
        };
        summaries[attacked] = Some(s);
    }
    let (plain, attacked) = (summaries[0].unwrap(), summaries[1].unwrap());
    // The same answers but for the laboratory link's housekeeping, which reports the attacks.
    let (plain_says, attacked_says) = (says(&replies[0]), says(&replies[1]));
    assert_eq!(plain_says.0, attacked_says.0, "the same answers");
    assert!(
        plain_says.1.is_empty(),
        "a clean link sends no lab_link report"
    );
    let reported = attacked_says.1.last().copied();
    assert!(
        reported.is_some_and(|r| r[0] > 0.0 && r[0] <= dropped as f64 && r[1] == 0.0),
        "the attacks in housekeeping: {:?}",
        attacked_says.1
    );
    assert_eq!(
        (attacked.ticks, attacked.digest),
        (plain.ticks, plain.digest)
    );
    assert_eq!((plain.dropped, attacked.dropped), (0, dropped));
    assert_eq!(dropped, 39 * names.len() as u64);
    assert_eq!(
        attacked.refused, 0,
        "no sensor frame refused: none got that far"
    );
    let a = decode_reply(&replies[1][39]).unwrap();
    let (frame, _) = ActuatorFrame::from_wire(a.actuators.unwrap()).unwrap();
    assert_eq!(frame.valves, ActuatorFrame::SAFE.valves);
}

/// What a run's replies say, less what only an attacked run says: each reply's actuator frame
/// and report, and its telemetry packets less their counts (the sequence count and message type
/// counter move on by the packets sent before); and apart, the laboratory link's housekeeping
/// values (`ll_dropped`, `ll_frames_refused`, `ll_busy`) in each of its reports.
#[allow(clippy::type_complexity)]
fn says(
    replies: &[std::vec::Vec<u8>],
) -> (
    std::vec::Vec<(
        std::vec::Vec<u8>,
        TickReport,
        std::vec::Vec<crate::protocol::pus::Tm>,
    )>,
    std::vec::Vec<[f64; 3]>,
) {
    use crate::protocol::pus::{Report, decode_tm};
    let mut lab = std::vec::Vec::new();
    let answers = replies
        .iter()
        .map(|r| {
            let reply = decode_reply(r).unwrap();
            let mut packets = std::vec::Vec::new();
            for p in reply.telemetry() {
                let mut tm = decode_tm(p, TimeOrigin(0)).unwrap();
                if let Report::Housekeeping { sid, values } = tm.report
                    && sid == crate::dict::hk::LAB_LINK_SID
                {
                    lab.push([values[0], values[1], values[2]]);
                    continue;
                }
                (tm.seq, tm.counter) = (0, 0);
                packets.push(tm);
            }
            (reply.actuators.unwrap().to_vec(), reply.report, packets)
        })
        .collect();
    (answers, lab)
}

/// With the key and the next counter, a sensor frame numbered far ahead of the ticks since the
/// last one is refused (the flight software keeps the last frame): a jump is never taken.
#[test]
fn a_sensor_frame_number_jump_is_refused_even_under_the_key() {
    let k = key(1);
    let mut node = Box::new(Node::new());
    node.set_key(k.clone(), 0);
    let _ = step(&mut node, &sealed(&k, SESSION, 0, |b| config().encode(b)));
    assert!(matches!(
        step(&mut node, &sealed(&k, SESSION, 1, tick_at(5, 1, &[]))),
        Step::Reply(_)
    ));
    assert!(matches!(
        step(
            &mut node,
            &sealed(&k, SESSION, 2, tick_at(1_000_005, 1 << 30, &[]))
        ),
        Step::Reply(_)
    ));
    // Three ticks on, a frame three numbers on is taken: frames lost on the way are allowed.
    assert!(matches!(
        step(
            &mut node,
            &sealed(&k, SESSION, 5, tick_at(4_000_005, 4, &[]))
        ),
        Step::Reply(_)
    ));
    let Step::Done(_, s) = step(&mut node, &sealed(&k, SESSION, 6, encode_stop)) else {
        panic!()
    };
    assert_eq!((s.ticks, s.refused, s.lost), (3, 1, 2));
}
