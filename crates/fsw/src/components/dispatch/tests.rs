extern crate std;

use std::vec::Vec;

use super::*;
use crate::base::time::Duration;
use crate::dict::cmd::Command;
use crate::dict::events::Event;
use crate::protocol::pus::{Report, TM_MAX_LEN, decode_tm, encode_insert, encode_tc};

type Out = (Downlink<32, 16>, EventLog<64>);

/// On-board time of flight-clock zero: 2026-01-01T00:00:00Z in TAI since 1970 (37 leap
/// seconds), as a default scenario's; release times travel as on-board time.
const ORIGIN: TimeOrigin = TimeOrigin(1_767_225_637_000_000_000);

fn out() -> Out {
    let mut d = Downlink::new();
    d.set_origin(ORIGIN);
    (d, EventLog::new())
}

/// Every command of the cycle, each completed with `result`.
fn cycle(d: &mut Dispatch, o: &mut Out, now: Instant, result: Result<(), Reject>) -> Vec<Tc> {
    let params = Params::new();
    let mut seen = Vec::new();
    d.begin_cycle();
    loop {
        let mut r = Reports {
            downlink: &mut o.0,
            events: &mut o.1,
        };
        let Some(tc) = d.next(now, Mode::Idle, &params, &mut r) else {
            break;
        };
        d.completed(&tc, result, now, &mut r);
        seen.push(tc);
    }
    seen
}

/// The verification reports waiting, in order: (request, stage, result).
fn reports(o: &mut Out) -> Vec<(RequestId, Stage, Result<(), Reject>)> {
    let mut buf = [0u8; TM_MAX_LEN];
    let mut v = Vec::new();
    while let Some(n) = o.0.pop_packet(&mut buf) {
        if let Report::Verification {
            request,
            stage,
            result,
        } = decode_tm(&buf[..n], ORIGIN).unwrap().report
        {
            v.push((request, stage, result));
        }
    }
    v
}

fn events(o: &mut Out) -> Vec<Event> {
    core::iter::from_fn(|| o.1.pop()).collect()
}

/// A queued command comes out accepted and started; the owner's result closes it, and its
/// event says so. A failed one is reported failed with the owner's reason.
#[test]
fn a_command_is_accepted_started_and_closed_with_its_owners_result() {
    let (mut d, mut o) = (Dispatch::new(ORIGIN), out());
    let noop = encode_tc(1, &Command::NoOp {});
    let clear = encode_tc(2, &Command::ClearFaults {});
    assert!(d.uplink(&noop) && d.uplink(&clear));
    let now = Instant::EPOCH + Duration::from_millis(100);
    let tcs = cycle(&mut d, &mut o, now, Err(Reject::ReleaseDisabled));
    assert_eq!(tcs.len(), 2);
    assert_eq!(tcs[0].command, Command::NoOp {});
    assert_eq!(tcs[1].command, Command::ClearFaults {});
    let r = reports(&mut o);
    let first = RequestId::of(&noop);
    assert_eq!(
        &r[..3],
        &[
            (first, Stage::Accepted, Ok(())),
            (first, Stage::Started, Ok(())),
            (first, Stage::Completed, Err(Reject::ReleaseDisabled)),
        ]
    );
    assert_eq!(r.len(), 6);
    // The counts are of outcomes: both failed at their owner.
    assert_eq!((d.accepted(), d.rejected()), (0, 2));
    // Two failures of the same kind: the second is within the event's throttle, counted not sent.
    assert_eq!(events(&mut o).len(), 1);
    // Nothing left for the next cycle.
    assert!(cycle(&mut d, &mut o, now, Ok(())).is_empty());
}

/// A full queue drops the packet, counts it, and refuses it first thing the next cycle; a
/// packet too long for the uplink and one that fails its checks are refused, never delivered.
#[test]
fn overflow_and_bad_packets_are_refused_not_delivered() {
    let (mut d, mut o) = (Dispatch::new(ORIGIN), out());
    let tcs: Vec<_> = (0..UPLINK_QUEUE as u16 + 1)
        .map(|s| encode_tc(s, &Command::NoOp {}))
        .collect();
    for (i, tc) in tcs.iter().enumerate() {
        assert_eq!(d.uplink(tc), i < UPLINK_QUEUE);
    }
    assert_eq!(d.uplink_dropped(), 1);
    let delivered = cycle(&mut d, &mut o, Instant::EPOCH, Ok(()));
    assert_eq!(delivered.len(), UPLINK_QUEUE);
    let r = reports(&mut o);
    let last = RequestId::of(&tcs[UPLINK_QUEUE]);
    assert_eq!(r[0], (last, Stage::Accepted, Err(Reject::UplinkFull)));
    // Too long, and a bad CRC.
    let long = [0u8; UPLINK_MAX_LEN + 1];
    let mut bad = encode_tc(40, &Command::NoOp {});
    let n = bad.len();
    bad[n - 1] ^= 0xFF;
    assert!(d.uplink(&long) && d.uplink(&bad));
    assert!(cycle(&mut d, &mut o, Instant::EPOCH, Ok(())).is_empty());
    let r = reports(&mut o);
    assert_eq!(r.len(), 2);
    assert_eq!(
        r[0],
        (
            RequestId::NONE,
            Stage::Accepted,
            Err(Reject::TooLong {
                len: UPLINK_MAX_LEN + 1
            })
        )
    );
    assert!(r[1].2.is_err());
    assert_eq!(d.rejected(), 3);
}

/// A scheduling request is dispatch's own: it never reaches an owner, and its activity comes
/// out as a command in the cycle that reaches its release time, not before.
#[test]
fn a_scheduled_command_is_released_at_its_time() {
    let (mut d, mut o) = (Dispatch::new(ORIGIN), out());
    let at = Instant::EPOCH + Duration::from_millis(500);
    let inner = encode_tc(7, &Command::ResetStats {});
    let insert = encode_insert(8, ORIGIN, &[(at, &inner[..])]).unwrap();
    assert!(d.uplink(&insert));
    assert!(cycle(&mut d, &mut o, Instant::EPOCH, Ok(())).is_empty());
    assert_eq!(d.time_schedule().len(), 1);
    let r = reports(&mut o);
    assert_eq!(
        r.last(),
        Some(&(RequestId::of(&insert), Stage::Completed, Ok(())))
    );
    let before = Instant::EPOCH + Duration::from_millis(400);
    assert!(cycle(&mut d, &mut o, before, Ok(())).is_empty());
    let released = cycle(&mut d, &mut o, at, Ok(()));
    assert_eq!(released.len(), 1);
    assert_eq!(released[0].command, Command::ResetStats {});
    assert_eq!(released[0].request, RequestId::of(&inner));
    assert_eq!(d.time_schedule().len(), 0);
}

/// At most [`RELEASES_PER_CYCLE`] activities leave the schedule in one cycle; the rest wait.
#[test]
fn releases_per_cycle_are_bounded() {
    let (mut d, mut o) = (Dispatch::new(ORIGIN), out());
    let at = Instant::EPOCH + Duration::from_millis(100);
    let n = RELEASES_PER_CYCLE + 2;
    let inner: Vec<_> = (0..n as u16)
        .map(|s| encode_tc(100 + s, &Command::NoOp {}))
        .collect();
    for (seq, chunk) in inner.chunks(2).enumerate() {
        let acts: Vec<_> = chunk.iter().map(|p| (at, &p[..])).collect();
        assert!(d.uplink(&encode_insert(200 + seq as u16, ORIGIN, &acts).unwrap()));
        assert!(cycle(&mut d, &mut o, Instant::EPOCH, Ok(())).is_empty());
    }
    assert_eq!(d.time_schedule().len(), n);
    assert_eq!(cycle(&mut d, &mut o, at, Ok(())).len(), RELEASES_PER_CYCLE);
    assert_eq!(cycle(&mut d, &mut o, at, Ok(())).len(), 2);
}

/// The acknowledgement flags choose the success reports; a failure is reported whatever they
/// say, to the telecommand's source.
#[test]
fn success_reports_only_when_the_flags_ask_failures_always() {
    use crate::protocol::pus::{Ack, Sender, encode_tc_from};
    let from = |source, ack| Sender {
        source,
        ack: Ack(ack),
    };
    let now = Instant::EPOCH + Duration::from_millis(100);
    // (flags, the stages reported of a command that completes).
    for (ack, want) in [
        (0b0000, &[][..]),
        (0b1000, &[Stage::Accepted][..]),
        (0b0100, &[Stage::Started][..]),
        (0b0010, &[][..]),
        (0b0001, &[Stage::Completed][..]),
        (
            0b1101,
            &[Stage::Accepted, Stage::Started, Stage::Completed][..],
        ),
        (
            0b1111,
            &[Stage::Accepted, Stage::Started, Stage::Completed][..],
        ),
    ] {
        let (mut d, mut o) = (Dispatch::new(ORIGIN), out());
        let tc = encode_tc_from(from(7, ack), 3, &Command::NoOp {});
        assert!(d.uplink(&tc));
        let done = cycle(&mut d, &mut o, now, Ok(()));
        assert_eq!((done[0].source, done[0].ack), (7, Ack(ack)));
        let got: Vec<Stage> = reports(&mut o).iter().map(|r| r.1).collect();
        assert_eq!(got, want, "flags {ack:04b}");
        // The same command failing: its completion failure comes down with no flag set.
        let (mut d, mut o) = (Dispatch::new(ORIGIN), out());
        assert!(d.uplink(&tc));
        cycle(&mut d, &mut o, now, Err(Reject::ReleaseDisabled));
        let r = reports(&mut o);
        assert_eq!(
            r.last(),
            Some(&(
                RequestId::of(&tc),
                Stage::Completed,
                Err(Reject::ReleaseDisabled)
            )),
            "flags {ack:04b}"
        );
    }
    // Refused at acceptance (not allowed in Idle) with no flag set: the failure, to source 9.
    let (mut d, mut o) = (Dispatch::new(ORIGIN), out());
    let squeeze = encode_tc_from(from(9, 0), 4, &Command::SetSqueeze { force: 1.0 });
    assert!(d.uplink(&squeeze));
    assert!(cycle(&mut d, &mut o, now, Ok(())).is_empty());
    let mut buf = [0u8; TM_MAX_LEN];
    let n = o.0.pop_packet(&mut buf).unwrap();
    let tm = decode_tm(&buf[..n], ORIGIN).unwrap();
    assert_eq!(tm.dest, 9);
    assert_eq!(
        tm.report,
        Report::Verification {
            request: RequestId::of(&squeeze),
            stage: Stage::Accepted,
            result: Err(Reject::NotInMode(Mode::Idle)),
        }
    );
    assert!(o.0.pop_packet(&mut buf).is_none());
}

/// A restarted ground numbers from 0 again and is not refused; a resend still is; another
/// source's counts do not collide.
#[test]
fn a_restarted_ground_is_not_refused_as_a_repeat() {
    use crate::protocol::pus::{Sender, encode_tc_from};
    let yamcs = Sender {
        source: 2,
        ..Sender::GROUND
    };
    let now = Instant::EPOCH + Duration::from_millis(100);
    let (mut d, mut o) = (Dispatch::new(ORIGIN), out());
    let noop = |s: Sender, seq| encode_tc_from(s, seq, &Command::NoOp {});
    for seq in 0..5 {
        assert!(d.uplink(&noop(yamcs, seq)));
    }
    assert_eq!(cycle(&mut d, &mut o, now, Ok(())).len(), 5);
    // The in-process ground's own counts 1..4 meanwhile.
    for seq in 1..5 {
        assert!(d.uplink(&noop(Sender::GROUND, seq)));
    }
    assert_eq!(cycle(&mut d, &mut o, now, Ok(())).len(), 4);
    // Restarted: 0, 1, 2 again execute; 2 resent is a repeat; so is the other ground's 3.
    for seq in [0, 1, 2, 2] {
        assert!(d.uplink(&noop(yamcs, seq)));
    }
    assert!(d.uplink(&noop(Sender::GROUND, 3)));
    reports(&mut o);
    let done = cycle(&mut d, &mut o, now, Ok(()));
    assert_eq!(done.len(), 3);
    let refused: Vec<_> = reports(&mut o)
        .into_iter()
        .filter(|r| r.2.is_err())
        .collect();
    assert_eq!(
        refused,
        [
            (
                RequestId::of(&noop(yamcs, 2)),
                Stage::Accepted,
                Err(Reject::Duplicate {
                    failed: None,
                    first: crate::protocol::pus::packet_crc(&noop(yamcs, 2)).unwrap(),
                })
            ),
            (
                RequestId::of(&noop(Sender::GROUND, 3)),
                Stage::Accepted,
                Err(Reject::Duplicate {
                    failed: None,
                    first: crate::protocol::pus::packet_crc(&noop(Sender::GROUND, 3)).unwrap(),
                })
            ),
        ]
    );
    // The rule's price: a resent count 0 opens a session again and executes.
    assert!(d.uplink(&noop(yamcs, 0)));
    assert_eq!(cycle(&mut d, &mut o, now, Ok(())).len(), 1);
}
