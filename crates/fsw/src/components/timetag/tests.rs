use super::*;

#[test]
fn release_state_and_emptiness_read_back() {
    let mut s = TimeSchedule::new();
    assert!(s.enabled() && s.is_empty());
    s.set_enabled(false);
    assert!(!s.enabled());
    s.set_enabled(true);
    assert!(s.enabled());
}
