use super::*;

#[test]
fn dictionary_is_consistent() {
    for (i, s) in POINTS.iter().enumerate() {
        assert_eq!(s.point as usize, i);
        assert_eq!(s.point.spec(), s);
        assert_eq!(Point::from_name(s.name), Some(s.point));
        assert!(
            !s.unit.is_empty() && !s.description.trim().is_empty(),
            "{}",
            s.name
        );
        assert!(
            POINTS[i + 1..].iter().all(|o| o.name != s.name),
            "{}",
            s.name
        );
    }
}

#[test]
fn values_take_their_downlink_type() {
    let mut t = Telemetry::new();
    t.set(Point::TankPressure, 6.5e5);
    t.set(Point::Tick, 123_456_789.0);
    t.set(Point::Slips, -3.0);
    t.set(Point::Valves, 300.0);
    t.set(Point::DemandFx, 0.1);
    // Counts travel exactly (an f32 would round this tick), saturate, and reals are f32.
    assert_eq!(t.get(Point::Tick), 123_456_789.0);
    assert_eq!(t.get(Point::Slips), 0.0);
    assert_eq!(t.get(Point::Valves), 255.0);
    assert_eq!(t.get(Point::TankPressure), 6.5e5);
    assert_eq!(t.get(Point::DemandFx), f64::from(0.1f32));
}
