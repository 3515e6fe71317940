use super::*;
use crate::base::time::{Clock, LockstepClock};

/// A due set holds what was put in it and nothing past the last group.
#[test]
fn a_due_set_holds_its_groups_and_nothing_past_the_last() {
    let mut d = DueSet::EMPTY;
    assert!(d.is_empty());
    assert_eq!(d.len(), 0);
    d.insert(0);
    d.insert(31);
    assert!(!d.is_empty() && d.len() == 2);
    assert!(d.contains(GroupId(0)) && d.contains(GroupId(31)) && !d.contains(GroupId(1)));
    assert!(!DueSet(u32::MAX).contains(GroupId(MAX_GROUPS as u8)));
    assert!(!DueSet(u32::MAX).contains(GroupId(200)));
}

/// The robot's schedule reads back as built: 1 kHz, four groups with periods of 4, 20,
/// 100 and 1000 ms; resetting the statistics zeroes them and keeps the position.
#[test]
fn the_schedule_reads_back_and_its_statistics_reset() {
    let mut s = robot();
    assert_eq!((s.base_hz(), s.len(), s.is_empty()), (1000, 4, false));
    let periods: std::vec::Vec<u64> = (0..4)
        .map(|g| s.period(GroupId(g)).unwrap().as_nanos())
        .collect();
    assert_eq!(periods, [4_000_000, 20_000_000, 100_000_000, 1_000_000_000]);
    assert_eq!(s.period(GroupId(4)), None);
    let mut clock = LockstepClock::new(s.epoch());
    clock.set(s.tick_time(7));
    let r = s.poll(clock.now()).unwrap();
    assert!(r.skipped_ticks > 0);
    assert!(s.stats(GroupId(0)).unwrap().slips > 0);
    let next = s.next_release_time();
    s.reset_stats();
    for g in 0..4 {
        assert_eq!(*s.stats(GroupId(g)).unwrap(), GroupStats::default());
    }
    assert_eq!(s.next_release_time(), next);
}

/// The set-up and protocol errors say what is wrong, naming the group.
#[test]
fn schedule_errors_say_what_is_wrong() {
    let text = |e: &dyn core::fmt::Display| std::format!("{e}");
    let g = GroupId(2);
    assert_eq!(text(&ScheduleError::ZeroBaseRate), "the base rate is zero");
    assert_eq!(
        text(&ScheduleError::NoGroups),
        "the schedule has no rate groups"
    );
    assert_eq!(
        text(&ScheduleError::TooManyGroups {
            given: 5,
            capacity: 4
        }),
        "5 rate groups given, but the scheduler holds 4"
    );
    assert_eq!(
        text(&ScheduleError::ZeroDivisor { group: g }),
        "rate group 2 has a divisor of zero"
    );
    assert_eq!(
        text(&ScheduleError::OffsetOutsidePeriod { group: g }),
        "rate group 2's offset is not inside its period"
    );
    assert!(
        text(&ScheduleError::HyperperiodTooLong { ticks: 7 })
            .starts_with("the hyperperiod of 7 ticks exceeds ")
    );
    assert_eq!(
        text(&GroupError::UnknownGroup(g)),
        "there is no rate group 2"
    );
    assert_eq!(
        text(&GroupError::NotStarted(g)),
        "rate group 2 ended without having begun"
    );
    assert_eq!(
        text(&GroupError::NeverReleased(g)),
        "rate group 2 began before its first release"
    );
}

fn robot() -> Scheduler<4> {
    Scheduler::new(ROBOT_BASE_HZ, Instant::EPOCH, &ROBOT_GROUPS).unwrap()
}

/// Runs `ticks` ticks in lockstep with zero-time work; returns the scheduler.
fn run_lockstep(mut s: Scheduler<4>, ticks: u64) -> Scheduler<4> {
    let mut clock = LockstepClock::new(s.epoch());
    for _ in 0..ticks {
        clock.set(s.next_release_time());
        let r = s.poll(clock.now()).expect("tick due");
        assert_eq!(r.skipped_ticks, 0);
        for g in r.due {
            s.begin(g, clock.now()).unwrap();
            let c = s.end(g, clock.now()).unwrap();
            assert!(!c.overrun);
        }
    }
    s
}

#[test]
fn validation_rejects_bad_schedules() {
    type S = Scheduler<4>;
    let g = |d, o| RateGroupSpec::new("g", d, o);
    assert_eq!(
        S::new(0, Instant::EPOCH, &ROBOT_GROUPS).err(),
        Some(ScheduleError::ZeroBaseRate)
    );
    assert_eq!(
        S::new(1000, Instant::EPOCH, &[]).err(),
        Some(ScheduleError::NoGroups)
    );
    assert_eq!(
        S::new(1000, Instant::EPOCH, &[g(1, 0); 5]).err(),
        Some(ScheduleError::TooManyGroups {
            given: 5,
            capacity: 4
        })
    );
    assert_eq!(
        S::new(1000, Instant::EPOCH, &[g(4, 0), g(0, 0)]).err(),
        Some(ScheduleError::ZeroDivisor { group: GroupId(1) })
    );
    assert_eq!(
        S::new(1000, Instant::EPOCH, &[g(4, 4)]).err(),
        Some(ScheduleError::OffsetOutsidePeriod { group: GroupId(0) })
    );
    // lcm(1999, 2003) = 4 003 997 ticks > 1 h at 1 kHz.
    assert_eq!(
        S::new(1000, Instant::EPOCH, &[g(1999, 0), g(2003, 0)]).err(),
        Some(ScheduleError::HyperperiodTooLong { ticks: 4_003_997 })
    );
    assert_eq!(
        S::new(1000, Instant::EPOCH, &[g(u32::MAX, 0)]).err(),
        Some(ScheduleError::HyperperiodTooLong {
            ticks: u64::from(u32::MAX)
        })
    );
}

#[test]
fn hyperperiod_is_lcm() {
    assert_eq!(robot().hyperperiod(), 1000);
    let s = Scheduler::<3>::new(
        1000,
        Instant::EPOCH,
        &[
            RateGroupSpec::new("a", 4, 0),
            RateGroupSpec::new("b", 6, 1),
            RateGroupSpec::new("c", 10, 9),
        ],
    )
    .unwrap();
    assert_eq!(s.hyperperiod(), 60);
}

#[test]
fn exact_rates_under_lockstep_clock() {
    // 10 s of robot time.
    let s = run_lockstep(robot(), 10_000);
    let runs: [u64; 4] = core::array::from_fn(|i| s.stats(GroupId(i as u8)).unwrap().runs);
    assert_eq!(runs, [2500, 500, 100, 10]);
    assert_eq!(s.period(GroupId(0)), Some(Duration::from_millis(4)));
    assert_eq!(s.period(GroupId(3)), Some(Duration::from_secs(1)));
    for i in 0..4 {
        let st = s.stats(GroupId(i)).unwrap();
        assert_eq!((st.overruns, st.slips, st.max_exec), (0, 0, Duration::ZERO));
    }
}

#[test]
fn offsets_honoured() {
    let s = robot();
    for k in 0..s.hyperperiod() {
        let due = s.due_at(k);
        for (i, spec) in ROBOT_GROUPS.iter().enumerate() {
            let expect = k % u64::from(spec.divisor) == u64::from(spec.offset);
            assert_eq!(due.contains(GroupId(i as u8)), expect, "tick {k} group {i}");
        }
        // The staggered offsets keep the fast group alone on its ticks.
        if due.contains(GroupId(0)) {
            assert_eq!(due.len(), 1);
        }
    }
    assert_eq!(
        s.due_at(1).iter().collect::<heapless::Vec<_, 4>>(),
        [GroupId(1)]
    );
    assert_eq!(s.due_at(2).0, 0b0100);
    assert_eq!(s.due_at(3).0, 0b1000);
    assert_eq!(s.due_at(7).0, 0);
    assert_eq!(s.due_at(21).0, 0b0010);
    assert_eq!(s.due_at(1003).0, 0b1000);
}

#[test]
fn measures_exec_time_and_counts_injected_overrun() {
    let mut s = robot();
    let mut clock = LockstepClock::new(Instant::EPOCH);
    let fast = GroupId(0);
    // Tick 0: fast group takes 1.5 ms (inside its 4 ms slot).
    let r = s.poll(clock.now()).unwrap();
    assert!(r.due.contains(fast));
    s.begin(fast, clock.now()).unwrap();
    clock.advance(Duration::from_micros(1500));
    let c = s.end(fast, clock.now()).unwrap();
    assert_eq!(c.exec, Duration::from_micros(1500));
    assert!(!c.overrun);
    assert_eq!(s.total_overruns(), 0);
    // Serve ticks up to 4 with no work.
    while s.next_tick() <= 4 {
        clock.set(s.next_release_time());
        let r = s.poll(clock.now()).unwrap();
        if r.tick == 4 {
            // Injected overrun: the fast group runs 6.3 ms, past its deadline t(8) = 8 ms.
            s.begin(fast, clock.now()).unwrap();
            clock.advance(Duration::from_micros(6300));
            let c = s.end(fast, clock.now()).unwrap();
            assert!(c.overrun);
            assert_eq!(c.deadline, Instant::from_nanos(8_000_000));
        }
    }
    // The next poll finds ticks 5..=9 passed: the fast release at tick 8 slipped.
    let r = s.poll(clock.now()).unwrap();
    assert_eq!(r.tick, 10);
    assert_eq!(r.skipped_ticks, 5);
    assert_eq!(r.slipped, DueSet(0b0001));
    let st = s.stats(fast).unwrap();
    assert_eq!(st.overruns, 1);
    assert_eq!(st.slips, 1);
    assert_eq!(st.max_exec, Duration::from_micros(6300));
    assert_eq!(st.last_exec, Duration::from_micros(6300));
    assert_eq!(st.mean_exec(), Duration::from_micros(3900));
    assert_eq!(s.stats(GroupId(1)).unwrap().slips, 0);
    // The totals over the groups are the fast group's alone.
    assert_eq!((s.total_overruns(), s.total_slips()), (1, 1));
    // Deadlines stay on the absolute grid after the slip.
    assert_eq!(s.next_release_time(), Instant::from_nanos(11_000_000));
}

#[test]
fn protocol_misuse_is_an_error_not_a_panic() {
    let mut s = robot();
    assert_eq!(
        s.begin(GroupId(9), Instant::EPOCH),
        Err(GroupError::UnknownGroup(GroupId(9)))
    );
    assert_eq!(
        s.begin(GroupId(1), Instant::EPOCH),
        Err(GroupError::NeverReleased(GroupId(1)))
    );
    s.poll(Instant::EPOCH).unwrap();
    assert_eq!(
        s.end(GroupId(0), Instant::EPOCH),
        Err(GroupError::NotStarted(GroupId(0)))
    );
    assert_eq!(s.poll(Instant::from_nanos(999_999)), None);
}

#[test]
fn no_drift_over_a_million_ticks() {
    // 10⁶ ticks of the robot schedule at 1 kHz: exactly 1000 s, exact counts.
    let s = run_lockstep(robot(), 1_000_000);
    assert_eq!(
        s.next_release_time(),
        Instant::from_nanos(1_000_000_000_000)
    );
    assert_eq!(s.stats(GroupId(0)).unwrap().runs, 250_000);
    assert_eq!(s.stats(GroupId(3)).unwrap().runs, 1000);

    // A base period that is not a whole number of nanoseconds (3 kHz: 333 333.3 ns) and a
    // non-zero epoch: tick k still lands within 1 ns of epoch + k/3000 s, for every k.
    let epoch = Instant::from_nanos(123_456_789);
    let mut s = Scheduler::<1>::new(3000, epoch, &[RateGroupSpec::new("x", 3, 2)]).unwrap();
    let mut clock = LockstepClock::new(epoch);
    let mut naive = epoch; // what adding a rounded period each tick would give
    let period = Duration::period_of_hz(3000).unwrap();
    for k in 0..1_000_000u64 {
        clock.set(s.next_release_time());
        let r = s.poll(clock.now()).unwrap();
        assert_eq!(r.tick, k);
        let exact_ns = u128::from(k) * 1_000_000_000 / 3000 + u128::from(epoch.as_nanos());
        assert_eq!(u128::from(r.time.as_nanos()), exact_ns);
        naive += period;
    }
    let t = s.next_release_time();
    assert_eq!(t, epoch + Duration::from_nanos(333_333_333_333));
    // Accumulating the rounded period would have drifted by a third of a millisecond.
    assert_eq!(t.as_nanos() - naive.as_nanos(), 333_333);
    assert_eq!(s.stats(GroupId(0)).unwrap().releases, 333_333);
}

#[test]
fn tick_at_inverts_tick_time() {
    let s = Scheduler::<1>::new(
        3000,
        Instant::from_nanos(7),
        &[RateGroupSpec::new("x", 1, 0)],
    )
    .unwrap();
    for k in [0u64, 1, 2, 3, 999, 1_000_000, 123_456_789] {
        let t = s.tick_time(k);
        assert_eq!(s.tick_at(t), k);
        assert_eq!(s.tick_at(t + Duration::from_nanos(1)), k);
        assert_eq!(
            s.tick_at(Instant::from_nanos(s.tick_time(k + 1).as_nanos() - 1)),
            k
        );
    }
    assert_eq!(s.tick_at(Instant::EPOCH), 0);
    // At the end of time at the fastest base rate the tick saturates one short of the
    // largest, so that the next one is still a number.
    let fast =
        Scheduler::<1>::new(u32::MAX, Instant::EPOCH, &[RateGroupSpec::new("x", 1, 0)]).unwrap();
    assert_eq!(fast.tick_at(Instant::from_nanos(u64::MAX)), u64::MAX - 1);
}

#[cfg(feature = "std")]
#[test]
fn wall_clock_runner_sleeps_to_absolute_deadlines() {
    use crate::base::time::WallClock;
    let clock = WallClock::new();
    let mut s = Scheduler::<4>::new(ROBOT_BASE_HZ, clock.now(), &ROBOT_GROUPS).unwrap();
    let mut served = 0;
    while s.next_tick() < 20 {
        clock.sleep_until(s.next_release_time());
        if let Some(r) = s.poll(clock.now()) {
            served += 1;
            for g in r.due {
                s.begin(g, clock.now()).unwrap();
                s.end(g, clock.now()).unwrap();
            }
        }
    }
    // Whatever the host's jitter, the grid is absolute: 20 ticks end at epoch + 20 ms.
    assert!(served >= 1);
    assert_eq!(
        s.next_release_time(),
        s.epoch() + Duration::from_millis(s.next_tick())
    );
    assert!(clock.now() >= s.epoch() + Duration::from_millis(19));
}
