use super::*;

#[test]
fn lockstep_clock_moves_only_forward() {
    let mut c = LockstepClock::new(Instant::from_nanos(5_000_000));
    c.advance(Duration::from_micros(250));
    assert_eq!(c.now(), Instant::from_nanos(5_250_000));
    c.set(Instant::from_nanos(1_000_000));
    assert_eq!(c.now(), Instant::from_nanos(5_250_000));
    assert_eq!(Duration::period_of_hz(250), Some(Duration::from_millis(4)));
    assert_eq!(Duration::period_of_hz(0), None);
}

#[test]
fn intervals_are_checked_or_signed_never_silently_zero() {
    let (a, b) = (Instant::from_nanos(3), Instant::from_nanos(5));
    assert_eq!(b.checked_duration_since(a), Some(Duration::from_nanos(2)));
    assert_eq!(a.checked_duration_since(b), None);
    assert_eq!(a.seconds_since(b), -2e-9);
    assert_eq!(b.seconds_since(a), 2e-9);
    assert_eq!(a.checked_sub(Duration::from_nanos(4)), None);
    assert_eq!(
        Instant::from_nanos(u64::MAX - 1).checked_add(Duration::from_nanos(2)),
        None
    );
    assert_eq!(
        Duration::from_nanos(1).checked_sub(Duration::from_nanos(2)),
        None
    );
    // Saturating addition at the end of the clock, not a wrap to the epoch.
    assert_eq!(
        Instant::from_nanos(u64::MAX - 1) + Duration::from_secs(1),
        Instant::from_nanos(u64::MAX)
    );
}

#[test]
fn conversions_and_checked_arithmetic_give_their_values() {
    assert_eq!(Instant::from_nanos(1_500_000_000).as_secs_f64(), 1.5);
    assert_eq!(Duration::from_nanos(2_250_000_000).as_secs_f64(), 2.25);
    let t = Instant::from_nanos(5);
    assert_eq!(
        t.checked_add(Duration::from_nanos(2)),
        Some(Instant::from_nanos(7))
    );
    assert_eq!(
        t.checked_sub(Duration::from_nanos(2)),
        Some(Instant::from_nanos(3))
    );
    assert_eq!(
        Duration::from_nanos(5).checked_sub(Duration::from_nanos(2)),
        Some(Duration::from_nanos(3))
    );
    assert_eq!(Duration::from_millis(4) * 3, Duration::from_millis(12));
    assert_eq!(Duration::MAX * 2, Duration::MAX, "saturating");
}

#[cfg(feature = "std")]
#[test]
fn the_wall_clock_sleeps_until_the_instant() {
    let c = WallClock::new();
    let t = c.now() + Duration::from_millis(20);
    c.sleep_until(t);
    assert!(c.now() >= t, "woke at {} for {t}", c.now());
}

#[test]
fn durations_from_seconds_refuse_what_does_not_fit() {
    assert_eq!(
        Duration::from_secs_f64(0.0333),
        Some(Duration::from_micros(33_300))
    );
    assert_eq!(Duration::from_secs_f64(-1e-9), None);
    assert_eq!(Duration::from_secs_f64(f64::NAN), None);
    assert_eq!(Duration::from_secs_f64(f64::INFINITY), None);
    assert_eq!(Duration::from_secs_f64(1e11), None);
    assert_eq!(
        Duration::from_secs_f64(1.8e10),
        Some(Duration::from_secs(18_000_000_000))
    );
    assert_eq!(Duration::from_secs(u64::MAX), Duration::MAX);
}

#[test]
fn display_is_seconds_to_the_nanosecond() {
    extern crate std;
    use std::string::ToString;
    assert_eq!(
        Instant::from_nanos(1_500_000_001).to_string(),
        "1.500000001 s"
    );
    assert_eq!(Duration::from_millis(4).to_string(), "0.004000000 s");
}
