extern crate std;

use std::vec::Vec;

use super::*;
use crate::base::time::Duration;
use crate::dict::cmd::Command;
use crate::dict::events::Event;
use crate::protocol::pus::{Report, TM_MAX_LEN, decode_tm, encode_insert, encode_tc};

type Out = (Downlink<32, 16>, EventLog<64>);

fn out() -> Out {
    (Downlink::new(), EventLog::new())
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
        } = decode_tm(&buf[..n]).unwrap().report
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
    let (mut d, mut o) = (Dispatch::new(), out());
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
    let (mut d, mut o) = (Dispatch::new(), out());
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
    let (mut d, mut o) = (Dispatch::new(), out());
    let at = Instant::EPOCH + Duration::from_millis(500);
    let inner = encode_tc(7, &Command::ResetStats {});
    let insert = encode_insert(8, &[(at, &inner[..])]).unwrap();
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
    let (mut d, mut o) = (Dispatch::new(), out());
    let at = Instant::EPOCH + Duration::from_millis(100);
    let n = RELEASES_PER_CYCLE + 2;
    let inner: Vec<_> = (0..n as u16)
        .map(|s| encode_tc(100 + s, &Command::NoOp {}))
        .collect();
    for (seq, chunk) in inner.chunks(2).enumerate() {
        let acts: Vec<_> = chunk.iter().map(|p| (at, &p[..])).collect();
        assert!(d.uplink(&encode_insert(200 + seq as u16, &acts).unwrap()));
        assert!(cycle(&mut d, &mut o, Instant::EPOCH, Ok(())).is_empty());
    }
    assert_eq!(d.time_schedule().len(), n);
    assert_eq!(cycle(&mut d, &mut o, at, Ok(())).len(), RELEASES_PER_CYCLE);
    assert_eq!(cycle(&mut d, &mut o, at, Ok(())).len(), 2);
}
