//! The same flight software paced by the host's wall clock: a runner sleeps to each absolute
//! release instant. Reports the measured execution times; asserts only what jitter cannot break.

use fsw::exec::{
    ArmCommand, EstimatorStatus, FAST, FixedGnc, FlightSoftware, FswConfig, HEALTH, MEDIUM, SLOW,
    TEST_CALIBRATION,
};
use fsw::fdir::FdirConfig;
use fsw::hw::{JOINT_COUNT, SensorFrame};
use fsw::thrusters::{ThrusterGeometry, Wrench};
use fsw::time::{Clock, Duration, WallClock};

#[test]
fn runs_against_the_wall_clock() {
    let clock = WallClock::new();
    let config = FswConfig {
        epoch: clock.now() + Duration::from_millis(1),
        origin: fsw::pus::TimeOrigin(0),
        time_reports: fsw::exec::TIME_REPORTS_OFF,
        geometry: ThrusterGeometry::square_pairs(0.25, 1.0).unwrap(),
        calibration: TEST_CALIBRATION,
        fdir: FdirConfig::with_joint_limits([(-2.5, 2.5); JOINT_COUNT]),
    };
    let controller = FixedGnc {
        status: EstimatorStatus {
            healthy: true,
            ..EstimatorStatus::default()
        },
        wrench: Wrench::new(0.2, 0.1, -0.01),
        arms: ArmCommand::default(),
    };
    let mut fsw = FlightSoftware::new(config, controller).unwrap();
    let sensors = SensorFrame {
        tank_pressure_adc: 2000,
        ..SensorFrame::default()
    };
    let ticks = 300; // 0.3 s
    let mut served = 0u64;
    while fsw.scheduler().next_tick() < ticks {
        clock.sleep_until(fsw.next_release_time());
        if fsw.tick(&clock, &sensors).is_some() {
            served += 1;
        }
    }
    let s = fsw.scheduler();
    let mut slips = 0;
    for g in [FAST, MEDIUM, SLOW, HEALTH] {
        let st = s.stats(g).unwrap();
        slips += st.slips;
        println!(
            "{:>6}: runs {:>3}, mean exec {:>7} ns, max exec {:>8} ns, overruns {}, slips {}",
            s.spec(g).unwrap().name,
            st.runs,
            st.mean_exec().as_nanos(),
            st.max_exec.as_nanos(),
            st.overruns,
            st.slips
        );
    }
    // Every tick is either served or counted as a slip (host jitter may cause a few).
    assert!(served >= 1);
    assert!(s.next_tick() >= ticks);
    assert!(s.stats(FAST).unwrap().runs + slips >= 75);
    // The grid is absolute whatever the jitter: the next release is on it, however many ticks
    // a late wake-up skipped at the end (a loaded host can overshoot the last sleep).
    assert_eq!(
        s.next_release_time(),
        s.epoch() + Duration::from_millis(s.next_tick())
    );
}
