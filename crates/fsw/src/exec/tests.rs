use super::*;
use crate::base::hw::{GRIPPER_COUNT, GripperSwitches, THRUSTER_COUNT};
use crate::base::time::LockstepClock;
use crate::components::housekeeping::Housekeeper;
use crate::components::propulsion::{valve_timing, weights};
use crate::components::thrusters::{PatternTable, ValveModel};
use crate::dict::cmd::HK_INTERVAL_S_PER_COUNT;
use crate::dict::cmd::Opcode;
use crate::dict::events::EventId;
use crate::dict::events::Sequence;
use crate::dict::hk::HK_COUNT;
use crate::protocol::pus::{Report, TM_MAX_LEN, TcBytes, decode_tm, encode_tc as encode};
use crate::protocol::pus::{RequestId, Stage};

/// Everything the downlink holds, read back as the ground reads it.
fn reports(fsw: &mut FlightSoftware<impl Gnc>) -> std::vec::Vec<Report> {
    let mut buf = [0u8; TM_MAX_LEN];
    let mut out = std::vec::Vec::new();
    while let Some(n) = fsw.downlink(&mut buf) {
        let tm =
            decode_tm(&buf[..n], TimeOrigin(0)).expect("the flight software's own packets decode");
        out.push(tm.report);
    }
    out
}

/// The verification failures among `r`, with their stage, in order.
fn failures(r: &[Report]) -> std::vec::Vec<(Stage, Reject)> {
    r.iter()
        .filter_map(|r| match r {
            Report::Verification {
                stage,
                result: Err(reason),
                ..
            } => Some((*stage, *reason)),
            _ => None,
        })
        .collect()
}

fn config() -> FswConfig {
    FswConfig {
        epoch: Instant::EPOCH,
        origin: TimeOrigin(0),
        time_reports: crate::exec::TIME_REPORTS_OFF,
        geometry: ThrusterGeometry::square_pairs(0.25, 1.0).unwrap(),
        calibration: TEST_CALIBRATION,
        fdir: FdirConfig::with_joint_limits([(-2.5, 2.5); JOINT_COUNT]),
    }
}

fn healthy() -> FixedGnc {
    FixedGnc {
        status: EstimatorStatus {
            healthy: true,
            target_tracked: true,
            ..EstimatorStatus::default()
        },
        wrench: Wrench::new(0.3, -0.1, 0.02),
        arms: ArmCommand {
            torque: [0.5, -0.2, 5.0, f64::NAN],
            seat_request: 0,
        },
    }
}

/// Sensors with a full tank and a fresh vision packet every 40 ms.
fn sensors(k: u64) -> SensorFrame {
    let mut s = SensorFrame {
        tank_pressure_adc: 2000,
        battery_voltage_adc: 2400,
        ..SensorFrame::default()
    };
    s.vision.seq = (k / 40) as u32;
    // Sampled at its tick (epoch 0, 1 kHz), as the plant's are.
    s.stamp = Instant::from_nanos(k * 1_000_000);
    s.seq = k as u32;
    s
}

/// Runs ticks until `until` (exclusive), uplinking `cmds` at their ticks; returns the frames
/// of the last 64 ticks.
fn run(
    fsw: &mut FlightSoftware<FixedGnc>,
    clock: &mut LockstepClock,
    from: u64,
    until: u64,
    cmds: &[(u64, TcBytes)],
) -> heapless::Vec<ActuatorFrame, 64> {
    let mut out = heapless::Deque::<ActuatorFrame, 64>::new();
    for k in from..until {
        for (_, c) in cmds.iter().filter(|(t, _)| *t == k) {
            fsw.uplink(c);
        }
        clock.set(fsw.next_release_time());
        let f = fsw.tick(clock, &sensors(k)).unwrap();
        if out.is_full() {
            out.pop_front();
        }
        let _ = out.push_back(f);
    }
    out.iter().copied().collect()
}

/// The accessors read the live state: the housekeeping the ground commanded, and every
/// event queued, each of which came down.
#[test]
fn the_housekeeping_and_event_accessors_read_the_live_state() {
    let (mut fsw, mut clock) = fresh();
    let off = encode(1, &Command::HkDisable { structure: 1 });
    let slower = encode(
        2,
        &Command::HkInterval {
            structure: 0,
            interval: 2.5,
        },
    );
    run(&mut fsw, &mut clock, 0, 1100, &[(10, off), (20, slower)]);
    assert_eq!(fsw.disabled_arms(), 0, "both arms healthy");
    let hk = fsw.housekeeping();
    assert!(!hk.enabled(1) && hk.enabled(0));
    assert_eq!(f64::from(hk.interval(0)) * HK_INTERVAL_S_PER_COUNT, 2.5);
    let events = reports(&mut fsw)
        .iter()
        .filter(|r| matches!(r, Report::Event(_)))
        .count();
    assert!(events >= 2, "{events} events");
    assert_eq!(fsw.events().emitted() as usize, events);
}

/// The fast cycle tells the controller its own period: four base ticks of 1 ms.
#[test]
fn the_controller_is_told_the_fast_cycles_period() {
    struct Recording(FixedGnc, f64, u32);
    impl Gnc for Recording {
        fn fast(&mut self, c: &Cycle<'_>, p: &mut Propulsion, t: &mut Telemetry) -> GncOutput {
            self.1 = c.dt;
            self.0.fast(c, p, t)
        }
        fn guidance(&mut self, _: &Cycle<'_>) {
            self.2 += 1;
        }
    }
    let mut fsw = FlightSoftware::new(config(), Recording(healthy(), 0.0, 0)).unwrap();
    let mut clock = LockstepClock::new(Instant::EPOCH);
    for k in 0..100 {
        clock.set(fsw.next_release_time());
        fsw.tick(&clock, &sensors(k)).unwrap();
    }
    assert_eq!(fsw.gnc().1, 0.004);
    // And guidance runs at 50 Hz: five times in 100 ms.
    assert_eq!(fsw.gnc().2, 5);
}

/// The gas spent is the valve model's flowing time over the valve commands sent (1 ms a
/// tick); the downlink's accessors count what waits and what was dropped.
#[test]
fn gas_is_the_valves_open_time_and_the_downlink_counts_what_waits() {
    let (mut fsw, mut clock) = fresh();
    let (idle, keep) = idle_and_keep();
    // The valve model's own tests hold its delays; here a second one is fed the frames.
    let mut model = ValveModel::new(*fsw.propulsion.valves().timing());
    let (mut open_ms, mut flow_ms, mut checked) = (0u32, 0u32, 0u32);
    let mut cycle: Option<([f64; THRUSTER_COUNT], [f64; THRUSTER_COUNT])> = None;
    for k in 0..4000 {
        match k {
            150 => fsw.uplink(&idle),
            250 => fsw.uplink(&keep),
            _ => true,
        };
        clock.set(fsw.next_release_time());
        let valves = fsw.tick(&clock, &sensors(k)).unwrap().valves;
        open_ms += valves.count_ones();
        let flowing = model.step(valves);
        flow_ms += flowing.count_ones();
        // Each fast cycle's predicted share of its slots that each jet flows is what the
        // valves then do in them.
        if fsw.propulsion.schedule_tick() == k {
            if let Some((predicted, seen)) = cycle
                && k >= 300
            {
                let seen: [f64; THRUSTER_COUNT] = seen;
                assert_eq!(
                    predicted,
                    seen.map(|n| n / SLOTS as f64),
                    "cycle before {k}"
                );
                checked += 1;
            }
            cycle = Some((fsw.propulsion.flow(), [0.0; THRUSTER_COUNT]));
        }
        if let Some((_, seen)) = &mut cycle {
            for (i, n) in seen.iter_mut().enumerate() {
                *n += f64::from(flowing >> i & 1);
            }
        }
    }
    assert!(checked > 900, "{checked} cycles checked");
    assert_eq!(fsw.mode(), Mode::StationKeep);
    let flowed = fsw.gas_used();
    assert!(
        flowed > 1.0 && open_ms > 1000,
        "{flowed} valve-s, {open_ms} ms commanded"
    );
    assert!(
        (flowed - f64::from(flow_ms) * 1e-3).abs() < 1e-12,
        "{flowed} vs {flow_ms} ms"
    );
    let waiting = fsw.downlink_len();
    assert_eq!((reports(&mut fsw).len(), fsw.downlink_len()), (waiting, 0));
    // Four seconds never drained: the full queue dropped reports, and says how many.
    assert!(waiting > 0);
    assert!(fsw.downlink_dropped() > 1, "{}", fsw.downlink_dropped());
}

/// A start-up error says which part of the configuration is wrong, and keeps its cause.
#[test]
fn start_up_errors_say_what_is_wrong_and_keep_the_cause() {
    use core::error::Error;
    let e = InitError::Schedule(ScheduleError::NoGroups);
    assert!(
        e.to_string()
            .starts_with("the rate-group schedule is invalid: "),
        "{e}"
    );
    assert_eq!(
        e.source().map(std::string::ToString::to_string),
        Some(ScheduleError::NoGroups.to_string())
    );
    let e = InitError::Modulator(ModulatorError::ZeroMinOn);
    assert!(
        e.to_string()
            .starts_with("the valve modulator settings are invalid: "),
        "{e}"
    );
    assert!(e.source().is_some());
    // The controller's: the model's reason, kept as the cause.
    let cause = dynamics::arl::ArlError::NoSuchArm(2);
    let e = gnc::GncError::Model(cause);
    assert_eq!(
        e.to_string(),
        std::format!("the robot parameters do not make a model: {cause}")
    );
    assert_eq!(
        e.source().map(std::string::ToString::to_string),
        Some(cause.to_string())
    );
}

/// A clock that moves on by a microsecond at every reading: each rate group's run, timed
/// from its begin to its end, lasts exactly one.
struct SteppingClock(core::cell::Cell<Instant>);

impl Clock for SteppingClock {
    fn now(&self) -> Instant {
        let t = self.0.get();
        self.0.set(t + crate::base::time::Duration::from_micros(1));
        t
    }
}

/// The health cycle (1 Hz) writes every rate group's longest run into the timing points
/// and sends a heartbeat with the mode; before its first cycle neither is there. Its own
/// run is timed when it ends, so its figure comes a cycle later than the others'.
#[test]
fn the_health_cycle_reports_each_groups_longest_run_and_a_heartbeat() {
    let mut fsw = FlightSoftware::new(config(), healthy()).unwrap();
    let clock = SteppingClock(core::cell::Cell::new(Instant::EPOCH));
    let points = [
        Point::FastMaxExec,
        Point::FastLastExec,
        Point::MediumMaxExec,
        Point::SlowMaxExec,
        Point::HealthMaxExec,
    ];
    let heartbeats = |fsw: &mut FlightSoftware<FixedGnc>| {
        reports(fsw)
            .iter()
            .filter(|r| {
                matches!(r, Report::Event(e)
                    if e.args == EventArgs::Heartbeat { mode: Mode::Safe })
            })
            .count()
    };
    for k in 0..1004 {
        clock.0.set(fsw.next_release_time());
        fsw.tick(&clock, &sensors(k)).unwrap();
        if k == 2 {
            for p in points {
                assert_eq!(fsw.telemetry().get(p), 0.0, "{p:?} before the health cycle");
            }
            assert_eq!(heartbeats(&mut fsw), 0);
        }
        if k == 3 {
            // The first health cycle.
            assert_eq!(fsw.telemetry().get(Point::HealthMaxExec), 0.0);
            assert_ne!(fsw.telemetry().get(Point::SlowMaxExec), 0.0);
            assert_eq!(heartbeats(&mut fsw), 1);
        }
    }
    // Points are kept as f32, the downlink's width.
    for p in points {
        assert_eq!(fsw.telemetry().get(p), f64::from(1e-6_f32), "{p:?}");
    }
    assert_eq!(heartbeats(&mut fsw), 1);
}

/// The modes that cannot go on with the arms left: every mode and arm mask.
#[test]
fn the_modes_short_of_arms() {
    for mode in Mode::ALL {
        assert!(!arms_short(mode, 0), "{mode}");
        for one in [0b01, 0b10] {
            assert_eq!(
                arms_short(mode, one),
                mode == Mode::TwoArmCarry,
                "{mode} {one}"
            );
        }
        let none_left = matches!(
            mode,
            Mode::TwoArmCarry | Mode::Capture | Mode::EndpointTrack
        );
        assert_eq!(arms_short(mode, 0b11), none_left, "{mode}");
    }
}

/// Station keeping is refused as soon as the tank reads below the gas-low pressure, before
/// the gas-low monitor has judged it.
#[test]
fn a_low_tank_refuses_station_keeping_at_once() {
    let (mut fsw, mut clock) = fresh();
    let (idle, keep) = idle_and_keep();
    for k in 0..320 {
        match k {
            150 => fsw.uplink(&idle),
            295 => fsw.uplink(&keep),
            _ => true,
        };
        let mut s = sensors(k);
        if k >= 290 {
            s.tank_pressure_adc = 0;
        }
        clock.set(fsw.next_release_time());
        fsw.tick(&clock, &s).unwrap();
    }
    assert_eq!(fsw.mode(), Mode::Idle);
    assert!(!fsw.fdir.verdict().is_tripped(MonitorId::GasLow));
    // Accepted and started; refused by the mode logic at completion.
    assert_eq!(
        failures(&reports(&mut fsw)),
        [(
            Stage::Completed,
            Reject::Mode(crate::components::modes::ModeReject::GasLow)
        )]
    );
}

/// A gripper's switch changing makes the mode machine look at once, but only then: a gas
/// low that comes later waits for the slow cycle, as every other automatic rule does.
#[test]
fn a_grasp_change_is_heard_in_its_fast_cycle_and_nothing_else_is() {
    let (mut fsw, mut clock) = fresh();
    let (idle, keep) = idle_and_keep();
    let mut changes = std::vec::Vec::new();
    let mut mode_at_seat = None;
    for k in 0..420 {
        match k {
            150 => fsw.uplink(&idle),
            295 => fsw.uplink(&keep),
            _ => true,
        };
        let mut s = sensors(k);
        s.grippers[0].engaged = k >= 320;
        if k >= 330 {
            s.tank_pressure_adc = 0;
        }
        clock.set(fsw.next_release_time());
        fsw.tick(&clock, &s).unwrap();
        if k == 325 {
            mode_at_seat = Some(fsw.mode());
        }
        for r in reports(&mut fsw) {
            if let Report::Event(e) = r
                && let EventArgs::ModeChanged { from, to } = e.args
            {
                changes.push((from, to, e.time));
            }
        }
    }
    // The seat at 320 was looked at (nothing to do with the gas still there) ...
    assert_eq!(mode_at_seat, Some(Mode::StationKeep));
    let at = |ms: u64| Instant::EPOCH + crate::base::time::Duration::from_millis(ms);
    // ... and the tank read low from 330 leaves station keeping at the slow cycle of 402,
    // for Release since a gripper holds something.
    assert_eq!(
        changes,
        [
            (Mode::Safe, Mode::Idle, at(202)),
            (Mode::Idle, Mode::StationKeep, at(302)),
            (Mode::StationKeep, Mode::Release, at(402)),
        ]
    );
}

/// Each enabled structure comes down once per interval of slow cycles, a disabled one
/// never; a drained link never tells of an overflow, and one left undrained does, with the
/// count dropped.
#[test]
fn housekeeping_comes_down_per_interval_and_an_overflow_is_told() {
    let (mut fsw, mut clock) = fresh();
    let defaults = Housekeeping::new();
    let mut counts = [0u32; HK_COUNT];
    let mut overflow_events = 0;
    let slow_cycles = 200;
    for k in 0..slow_cycles * 100 {
        clock.set(fsw.next_release_time());
        fsw.tick(&clock, &sensors(k)).unwrap();
        for r in reports(&mut fsw) {
            match r {
                Report::Housekeeping { sid, .. } => counts[usize::from(sid)] += 1,
                Report::Event(e) if e.id() == EventId::DownlinkOverflow => overflow_events += 1,
                _ => {}
            }
        }
    }
    for sid in 0..HK_COUNT as u8 {
        let want = if defaults.enabled(sid) {
            (slow_cycles as u32).div_ceil(u32::from(defaults.interval(sid)))
        } else {
            0
        };
        let got = counts[usize::from(sid)];
        assert!(
            got.abs_diff(want) <= 1,
            "structure {sid}: {got} reports, {want} due"
        );
    }
    assert!(counts.iter().filter(|&&n| n > 0).count() >= 2, "{counts:?}");
    assert_eq!(overflow_events, 0, "a drained link overflowed");
    assert_eq!(fsw.downlink_dropped(), 0);
    // Four seconds undrained.
    for k in slow_cycles * 100..slow_cycles * 100 + 4000 {
        clock.set(fsw.next_release_time());
        fsw.tick(&clock, &sensors(k)).unwrap();
    }
    let dropped = fsw.downlink_dropped();
    let told: std::vec::Vec<u32> = reports(&mut fsw)
        .iter()
        .filter_map(|r| match r {
            Report::Event(e) => match e.args {
                EventArgs::DownlinkOverflow { dropped } => Some(dropped),
                _ => None,
            },
            _ => None,
        })
        .collect();
    assert!(!told.is_empty() && dropped > 0, "{told:?} of {dropped}");
    assert!(
        told.iter().all(|&n| n > 0 && n <= dropped),
        "{told:?} of {dropped}"
    );
}

/// Healthy flight software at the epoch and its clock.
fn fresh() -> (FlightSoftware<FixedGnc>, LockstepClock) {
    let fsw = FlightSoftware::new(config(), healthy()).unwrap();
    (fsw, LockstepClock::new(Instant::EPOCH))
}

/// The two commands that take the flight software from Safe to station keeping.
fn idle_and_keep() -> (TcBytes, TcBytes) {
    let idle = encode(1, &Command::SetMode { mode: Mode::Idle });
    let keep = encode(
        2,
        &Command::SetMode {
            mode: Mode::StationKeep,
        },
    );
    (idle, keep)
}

/// Flight software whose controller's motor fit shows `joint`'s torque not acting (0.9 of
/// its command lost), from the epoch.
fn with_dead_motor(joint: usize) -> (FlightSoftware<FixedGnc>, LockstepClock) {
    let mut sick = healthy();
    sick.status.motor_fit[joint] = MotorFit {
        lost: 0.9,
        drive: 0.2,
    };
    let fsw = FlightSoftware::new(config(), sick).unwrap();
    (fsw, LockstepClock::new(Instant::EPOCH))
}

/// The same for arm 1: joint 2's motor dead disables arm 1 alone.
#[test]
fn a_dead_motor_on_arm_1_disables_arm_1() {
    let (mut fsw, mut clock) = with_dead_motor(2);
    let idle = encode(1, &Command::SetMode { mode: Mode::Idle });
    let frames = run(&mut fsw, &mut clock, 0, 250, &[(150, idle)]);
    assert_eq!(fsw.disabled_arms(), 0b10);
    let dac = frames.last().unwrap().motor_dac;
    assert_eq!((dac[2], dac[3]), (0, 0));
    assert!(dac[0] != 0 && dac[1] != 0, "{dac:?}");
}

/// A motor fit that shows joint 1's torque not acting: after the monitor's three slow
/// samples the motor is evented dead and arm 0 (joints 0 and 1) is sent nothing from then
/// on, in every powered mode, while arm 1 keeps its torques and the mode stays; a ground
/// clear of the faults does not power the arm again.
#[test]
fn a_dead_motor_disables_its_arm_and_the_other_goes_on() {
    let (mut fsw, mut clock) = with_dead_motor(1);
    let (idle, keep) = idle_and_keep();
    // Idle at tick 150 (slow cycle 200), station keeping at 250 (slow cycle 300).
    let frames = run(&mut fsw, &mut clock, 0, 250, &[(150, idle)]);
    assert_eq!(fsw.mode(), Mode::Idle);
    assert_eq!(
        fsw.disabled_arms(),
        0b01,
        "three samples of the fit: 0, 100, 200"
    );
    assert_eq!(frames.last().unwrap().motor_dac, [0, 0, 2000, 0]);
    let dead: std::vec::Vec<_> = reports(&mut fsw)
        .into_iter()
        .filter_map(|r| match r {
            Report::Event(e) if e.id() == EventId::MotorDead => Some(e),
            _ => None,
        })
        .collect();
    assert_eq!(dead.len(), 1);
    assert_eq!(
        dead[0].args,
        EventArgs::MotorDead {
            joint: 1,
            arm: 0,
            lost: 0.9
        }
    );
    // The slow group is released 2 ms into its period.
    assert_eq!(dead[0].time, Instant::from_nanos(202_000_000));
    let clear = encode(3, &Command::ClearFaults {});
    let frames = run(&mut fsw, &mut clock, 250, 500, &[(250, keep), (350, clear)]);
    assert_eq!(fsw.mode(), Mode::StationKeep);
    for f in &frames {
        assert_eq!(f.motor_dac, [0, 0, 2000, 0]);
    }
    assert_eq!(fsw.disabled_arms(), 0b01);
}

/// The events of `id` among `r`, in order.
fn events_of(r: &[Report], id: EventId) -> std::vec::Vec<crate::dict::events::Event> {
    r.iter()
        .filter_map(|r| match r {
            Report::Event(e) if e.id() == id => Some(*e),
            _ => None,
        })
        .collect()
}

/// Releases lost at once are counted once: the slow sample after them sees four new slips and the next ones none, so the cycle-slip monitor (three samples in a row)
/// never trips and the mode stays; the slips telemetry keeps the total.
#[test]
fn a_burst_of_slips_is_counted_once() {
    let (mut fsw, mut clock) = fresh();
    let (idle, keep) = idle_and_keep();
    run(&mut fsw, &mut clock, 0, 400, &[(150, idle), (250, keep)]);
    assert_eq!(fsw.mode(), Mode::StationKeep);
    reports(&mut fsw);
    // Ticks 400 to 404 are never polled, and with them four releases: the fast group's at
    // 400 and 404, the medium group's at 401 and the slow group's at 402.
    clock.set(Instant::from_nanos(405_000_000));
    fsw.tick(&clock, &sensors(405)).unwrap();
    run(&mut fsw, &mut clock, 406, 1000, &[]);
    let r = reports(&mut fsw);
    let slips = events_of(&r, EventId::CycleSlip);
    // The first is evented; the event's rate limit holds back the rest of the burst.
    assert_eq!(slips.len(), 1, "{slips:?}");
    assert!(
        matches!(slips[0].args, EventArgs::CycleSlip { group: 0, lost: 2 }),
        "{:?}",
        slips[0].args
    );
    assert_eq!(events_of(&r, EventId::SlipsPersistent), []);
    assert_eq!(fsw.mode(), Mode::StationKeep);
    assert_eq!(fsw.telemetry().get(Point::Slips), 4.0);
}

/// A plunger the ground drove out that reaches full stroke without seating is a miss: one
/// event naming that gripper, its drive off from the same cycle.
#[test]
fn a_gripper_that_finds_no_cup_is_evented_once_by_its_index() {
    let (mut fsw, mut clock) = fresh();
    let idle = encode(1, &Command::SetMode { mode: Mode::Idle });
    let out = encode(
        2,
        &Command::Gripper {
            index: 1,
            extend: true,
        },
    );
    let frames = run(&mut fsw, &mut clock, 0, 350, &[(150, idle), (250, out)]);
    assert_eq!(frames.last().unwrap().gripper_extend, 0b10);
    reports(&mut fsw);
    for k in 350..450 {
        let mut s = sensors(k);
        s.grippers[0].retracted = true;
        // Full stroke from tick 372, a fast release.
        s.grippers[1].extended = k >= 372;
        clock.set(fsw.next_release_time());
        let f = fsw.tick(&clock, &s).unwrap();
        assert_eq!(f.gripper_extend, if k < 372 { 0b10 } else { 0 }, "tick {k}");
    }
    let missed = events_of(&reports(&mut fsw), EventId::GripperMiss);
    assert_eq!(missed.len(), 1, "{missed:?}");
    assert_eq!(missed[0].args, EventArgs::GripperMiss { gripper: 1 });
    assert_eq!(missed[0].time, Instant::from_nanos(372_000_000));
}

/// The target is tracked only while vision is fresh: with the estimator still saying it
/// tracks, a camera silent for longer than the vision timeout (0.5 s) refuses Capture, and
/// the same request with fresh packets is taken.
#[test]
fn capture_needs_a_fresh_vision_packet_as_well_as_a_track() {
    let capture = |seq| {
        encode(
            seq,
            &Command::SetMode {
                mode: Mode::Capture,
            },
        )
    };
    for silent in [false, true] {
        let (mut fsw, mut clock) = fresh();
        let (idle, keep) = idle_and_keep();
        run(&mut fsw, &mut clock, 0, 400, &[(150, idle), (250, keep)]);
        assert_eq!(fsw.mode(), Mode::StationKeep);
        reports(&mut fsw);
        for k in 400..1100 {
            let mut s = sensors(k);
            if silent {
                // The last packet came at tick 400.
                s.vision.seq = sensors(400).vision.seq;
            }
            if k == 1000 {
                fsw.uplink(&capture(3));
            }
            clock.set(fsw.next_release_time());
            fsw.tick(&clock, &s).unwrap();
        }
        let refused = failures(&reports(&mut fsw));
        if silent {
            assert_eq!(fsw.mode(), Mode::StationKeep);
            assert_eq!(
                refused,
                [(
                    Stage::Completed,
                    Reject::Mode(crate::components::modes::ModeReject::TargetNotTracked)
                )]
            );
        } else {
            assert_eq!(fsw.mode(), Mode::Capture);
            assert_eq!(refused, []);
        }
    }
}

/// A jet derated to half is counted at half from the next fast cycle, and the allocation
/// makes up for it: against valves whose jet really gives half (a model of its own, fed the
/// frames), the mean wrench misses the demand before the derating and meets it after.
#[test]
fn a_derated_jet_is_made_up_for_by_the_allocation() {
    let (mut fsw, mut clock) = fresh();
    let (idle, keep) = idle_and_keep();
    run(&mut fsw, &mut clock, 0, 400, &[(150, idle), (250, keep)]);
    assert_eq!(fsw.mode(), Mode::StationKeep);
    let mut valves = ValveModel::new(valve_timing(&Params::new()));
    // Each jet's open ticks over 4 s (the minimum on-time makes a pattern that repeats
    // only over seconds) and the mean wrench of `truth` over them.
    let mut fly = |fsw: &mut FlightSoftware<FixedGnc>, from, truth: &PatternTable| {
        let mut open = [0u32; 8];
        let mut sum = Wrench::ZERO;
        for k in from..from + 4000 {
            clock.set(fsw.next_release_time());
            let f = fsw.tick(&clock, &sensors(k)).unwrap();
            for (j, n) in open.iter_mut().enumerate() {
                *n += u32::from(f.valves >> j & 1);
            }
            sum += truth.wrench(valves.step(f.valves)) * (1.0 / 4000.0);
        }
        (open, sum)
    };
    let w = weights(&Params::new());
    let (open, _) = fly(&mut fsw, 400, &PatternTable::new(&config().geometry, w));
    let jet = (0..8).max_by_key(|&j| open[j]).unwrap();
    assert!(open[jet] > 400 && open[jet] < 2000, "{open:?}");
    let weak = PatternTable::new(&config().geometry.derated(jet, 0.5).unwrap(), w);
    let demand = healthy().wrench;
    let off = |w: Wrench| {
        let e = w - demand;
        e.fx.hypot(e.fy)
    };
    let (_, before) = fly(&mut fsw, 4400, &weak);
    assert!(
        off(before) > 0.04,
        "jet {jet} weak, not derated: {before:?}"
    );
    fsw.propulsion.derate(jet, 0.5, &fsw.io.params);
    let (_, after) = fly(&mut fsw, 8400, &weak);
    assert!(off(after) < 0.01, "jet {jet} weak and derated: {after:?}");
    assert!((after.tz - demand.tz).abs() < 0.003, "{after:?}");
}

/// Sensor frames that stop coming: the actuators off from the first tick the frame is older
/// than the link timeout (20 ms), link loss evented and Safe at the next FDIR sample,
/// latched; with the frames back, the ground clears the fault and the mode can be left.
#[test]
fn a_lost_link_shuts_the_actuators_at_once_and_goes_safe_until_cleared() {
    let (mut fsw, mut clock) = fresh();
    let idle = |seq| encode(seq, &Command::SetMode { mode: Mode::Idle });
    let keep = encode(
        2,
        &Command::SetMode {
            mode: Mode::StationKeep,
        },
    );
    run(&mut fsw, &mut clock, 0, 400, &[(150, idle(1)), (250, keep)]);
    assert_eq!(fsw.mode(), Mode::StationKeep);
    reports(&mut fsw);
    // The last frame to arrive was sampled at tick 399.
    let last = sensors(399);
    for k in 400..600 {
        clock.set(fsw.next_release_time());
        let f = fsw.tick(&clock, &last).unwrap();
        // Tick 419's frame is exactly the timeout old, still fresh; tick 420's is past it.
        if k <= 419 {
            assert_eq!(f.motor_dac, [500, -200, 2000, 0], "tick {k}: still fresh");
        } else {
            assert_eq!((f.valves, f.motor_dac), (0, [0; 4]), "tick {k}: stale");
        }
        // The FDIR sample at tick 502 sees a frame 103 ms old.
        let want = if k < 502 {
            Mode::StationKeep
        } else {
            Mode::Safe
        };
        assert_eq!(fsw.mode(), want, "tick {k}");
    }
    // (The stand-in controller's 5 N·m saturates the torque limit too.)
    let mut link = None;
    for r in reports(&mut fsw) {
        if let Report::Event(e) = r
            && e.id() == EventId::LinkLoss
        {
            assert!(link.replace(e).is_none(), "one link loss event");
        }
    }
    let e = link.expect("link loss evented");
    assert_eq!(e.time, Instant::from_nanos(502_000_000));
    assert!(matches!(e.args, EventArgs::LinkLoss { age } if (age - 0.103).abs() < 1e-6));
    // Frames again from tick 600: the fault stays latched until cleared.
    run(
        &mut fsw,
        &mut clock,
        600,
        850,
        &[
            (610, idle(3)),
            (650, encode(4, &Command::ClearFaults {})),
            (750, idle(5)),
        ],
    );
    // Each telecommand's final verification: 3 refused at completion, 4 and 5 completed.
    let ends: std::vec::Vec<(u16, Result<(), Reject>)> = reports(&mut fsw)
        .iter()
        .filter_map(|r| match r {
            Report::Verification {
                request,
                stage: Stage::Completed,
                result,
            } => Some((request.seq(), *result)),
            _ => None,
        })
        .collect();
    assert_eq!(
        ends,
        [
            (
                3,
                Err(Reject::Mode(
                    crate::components::modes::ModeReject::FaultLatched
                ))
            ),
            (4, Ok(())),
            (5, Ok(()))
        ]
    );
    assert_eq!(fsw.mode(), Mode::Idle);
}

#[test]
fn safe_until_commanded_then_thrusts_and_limits_torque() {
    let (mut fsw, mut clock) = fresh();
    let frames = run(&mut fsw, &mut clock, 0, 100, &[]);
    assert_eq!(fsw.mode(), Mode::Safe);
    assert!(
        frames
            .iter()
            .all(|f| f.valves == 0 && f.motor_dac == [0; 4])
    );
    // Idle then StationKeep: commands take effect at the next slow cycle (ticks 202, 302).
    run(
        &mut fsw,
        &mut clock,
        100,
        310,
        &[
            (150, encode(1, &Command::SetMode { mode: Mode::Idle })),
            (
                250,
                encode(
                    2,
                    &Command::SetMode {
                        mode: Mode::StationKeep,
                    },
                ),
            ),
        ],
    );
    assert_eq!(fsw.mode(), Mode::StationKeep);
    // Each telecommand's verification trail, in order: accepted, started, completed.
    let trail: std::vec::Vec<(u16, Stage)> = reports(&mut fsw)
        .iter()
        .filter_map(|r| match r {
            Report::Verification {
                request,
                stage,
                result: Ok(()),
            } => Some((request.seq(), *stage)),
            _ => None,
        })
        .collect();
    use Stage::{Accepted, Completed, Started};
    assert_eq!(
        trail,
        [
            (1, Accepted),
            (1, Started),
            (1, Completed),
            (2, Accepted),
            (2, Started),
            (2, Completed)
        ]
    );
    let frames = run(&mut fsw, &mut clock, 310, 374, &[]);
    // Torques: 0.5 N·m → 500 counts; 5 N·m limited to 2 N·m; NaN → 0.
    assert_eq!(frames[0].motor_dac, [500, -200, 2000, 0]);
    assert!(frames.iter().any(|f| f.valves != 0));
    // Valve patterns change only at base ticks and follow the fast cycle's schedule.
    let t = fsw.thrust();
    assert!(t.is_finite());
    assert!(fsw.gas_used() > 0.0);
}

#[test]
fn commands_rejected_with_reasons_and_faults_go_safe() {
    let (mut fsw, mut clock) = fresh();
    let mut bad_crc = encode(5, &Command::NoOp {});
    bad_crc[3] ^= 0x10;
    run(
        &mut fsw,
        &mut clock,
        0,
        110,
        &[
            (10, encode(3, &Command::SetMode { mode: Mode::Slew })),
            (11, bad_crc),
            (12, encode(4, &Command::SetSqueeze { force: 1.0 })),
        ],
    );
    fsw.uplink(&[0u8; 40]);
    run(&mut fsw, &mut clock, 110, 210, &[]);
    assert_eq!(
        failures(&reports(&mut fsw)),
        [
            // Accepted, then refused by the mode's guard when executed.
            (
                Stage::Completed,
                Reject::Mode(crate::components::modes::ModeReject::NotReachable)
            ),
            (Stage::Accepted, Reject::BadCrc),
            (Stage::Accepted, Reject::NotInMode(Mode::Safe)),
            (Stage::Accepted, Reject::TooLong { len: 40 }),
        ]
    );
    // Estimator goes bad in StationKeep: automatic Safe at the next slow cycle.
    run(
        &mut fsw,
        &mut clock,
        210,
        410,
        &[
            (210, encode(6, &Command::SetMode { mode: Mode::Idle })),
            (
                310,
                encode(
                    7,
                    &Command::SetMode {
                        mode: Mode::StationKeep,
                    },
                ),
            ),
        ],
    );
    assert_eq!(fsw.mode(), Mode::StationKeep);
    fsw.gnc_mut().status.healthy = false;
    let frames = run(&mut fsw, &mut clock, 410, 510, &[]);
    assert_eq!(fsw.mode(), Mode::Safe);
    let last = frames.last().unwrap();
    assert_eq!(
        (last.valves, last.motor_dac, last.gripper_extend),
        (0, [0; 4], 0)
    );
    let saw_change = reports(&mut fsw).iter().any(|r| {
        matches!(r, Report::Event(e) if e.args == EventArgs::ModeChanged {
            from: Mode::StationKeep,
            to: Mode::Safe,
        })
    });
    assert!(saw_change);
}

/// At the actuator frames, every commanded valve pulse lasts at least minimum on-time plus
/// opening delay (20 ticks), across fast-cycle boundaries, and the thrust of valves behaving as
/// the robot description says follows the demand on average.
#[test]
fn frames_honour_min_on_time_and_follow_demand() {
    let mut fsw = FlightSoftware::new(config(), healthy()).unwrap();
    fsw.gnc_mut().wrench = Wrench::new(0.15, -0.05, 0.01);
    let mut clock = LockstepClock::new(Instant::EPOCH);
    run(
        &mut fsw,
        &mut clock,
        0,
        310,
        &[
            (10, encode(1, &Command::SetMode { mode: Mode::Idle })),
            (
                110,
                encode(
                    2,
                    &Command::SetMode {
                        mode: Mode::StationKeep,
                    },
                ),
            ),
        ],
    );
    assert_eq!(fsw.mode(), Mode::StationKeep);
    let table = PatternTable::new(&config().geometry, weights(&Params::new()));
    let mut truth = ValveModel::new(valve_timing(&Params::new()));
    let mut run_len = [0u32; 8];
    let mut shortest = u32::MAX;
    let mut sum = Wrench::ZERO;
    let n = 10_000u64;
    // The thrust predicted at each fast release against what the valves then do.
    let mut predicted = Wrench::ZERO;
    let mut cycle = Wrench::ZERO;
    let mut worst: f64 = 0.0;
    for k in 310..310 + n {
        clock.set(fsw.next_release_time());
        let f = fsw.tick(&clock, &sensors(k)).unwrap();
        let w = table.wrench(truth.step(f.valves));
        sum += w;
        if k % 4 == 0 {
            predicted = fsw.thrust();
            cycle = Wrench::ZERO;
        }
        cycle += w * 0.25;
        // After 1 s the two models have seen the same commands long enough to agree.
        if k % 4 == 3 && k > 1310 {
            let d = cycle - predicted;
            worst = worst.max(d.fx.abs() + d.fy.abs() + d.tz.abs());
        }
        for (i, r) in run_len.iter_mut().enumerate() {
            if f.valves & (1 << i) != 0 {
                *r += 1;
            } else if *r > 0 {
                shortest = shortest.min(*r);
                *r = 0;
            }
        }
    }
    assert!(worst < 1e-12, "predicted thrust off by {worst}");
    // Commanded pulses: at least minimum open (12) + opening delay (8) ticks.
    assert_eq!(fsw.propulsion.modulator().min_on(), 20);
    assert!((20..u32::MAX).contains(&shortest), "{shortest}");
    let mean = sum * (1.0 / n as f64);
    let e = mean - Wrench::new(0.15, -0.05, 0.01);
    assert!(
        e.fx.abs() < 5e-3 && e.fy.abs() < 5e-3 && e.tz.abs() < 1e-3,
        "{mean:?}"
    );
}

/// A stand-in that records every transition and command delivered to it, with the
/// instant of delivery.
struct Recorder {
    inner: FixedGnc,
    transitions: heapless::Vec<(Transition, Instant, Mode), 16>,
    commands: heapless::Vec<(GncCommand, Instant), 16>,
}

impl Gnc for Recorder {
    fn fast(&mut self, c: &Cycle<'_>, p: &mut Propulsion, t: &mut Telemetry) -> GncOutput {
        self.inner.fast(c, p, t)
    }
    fn on_transition(&mut self, t: &Transition, ctx: &Cycle<'_>) {
        let _ = self.transitions.push((*t, ctx.now, ctx.mode));
    }
    fn on_command(&mut self, c: &GncCommand, ctx: &Cycle<'_>) {
        let _ = self.commands.push((*c, ctx.now));
    }
}

/// Every mode change — commanded or automatic — reaches the controller exactly once, in
/// the cycle it happens, with the new mode in its context; and matches the mode
/// manager's own record (the ModeChanged events). Commands reach it as messages, once each,
/// only when accepted.
#[test]
fn every_transition_and_command_is_delivered_once() {
    let recorder = Recorder {
        inner: healthy(),
        transitions: heapless::Vec::new(),
        commands: heapless::Vec::new(),
    };
    let mut fsw = FlightSoftware::new(config(), recorder).unwrap();
    let mut clock = LockstepClock::new(Instant::EPOCH);
    let mv = ObjectMove {
        dx: 0.05,
        dy: -0.02,
        dtheta: 0.1,
        duration: 5.0,
    };
    // Exact in the packet's f32.
    let point = Pose2 {
        x: 0.125,
        y: 0.25,
        theta: 0.0,
    };
    let mode = |m| Command::SetMode { mode: m };
    let cmds = [
        (10, encode(1, &mode(Mode::Idle))),
        (20, encode(2, &Command::set_station_point(point))),
        (110, encode(3, &mode(Mode::StationKeep))),
        // Refused outside the carry: nothing delivered.
        (150, encode(4, &Command::move_object(mv))),
        (210, encode(5, &mode(Mode::Capture))),
        // Both grippers seat from tick 350: Capture → TwoArmCarry in the fast cycle that
        // reads it, 352 (the slow cycle would have been 402).
        (410, encode(6, &Command::move_object(mv))),
        (420, encode(7, &Command::SetSqueeze { force: 1.5 })),
        (550, encode(8, &mode(Mode::Release))),
    ];
    let mut changes = heapless::Vec::<(Mode, Mode, Instant), 16>::new();
    let mut all = std::vec::Vec::new();
    for k in 0..610u64 {
        for (_, c) in cmds.iter().filter(|(t, _)| *t == k) {
            fsw.uplink(c);
        }
        let mut s = sensors(k);
        if (350..560).contains(&k) {
            for g in &mut s.grippers {
                g.engaged = true;
            }
        }
        clock.set(fsw.next_release_time());
        fsw.tick(&clock, &s).unwrap();
        for r in reports(&mut fsw) {
            if let Report::Event(e) = r
                && let EventArgs::ModeChanged { from, to } = e.args
            {
                let _ = changes.push((from, to, e.time));
            }
            all.push(r);
        }
    }
    // Release with nothing engaged, back-away not reported done: stays in Release.
    let got: heapless::Vec<(Mode, Mode, Instant), 16> = fsw
        .gnc()
        .transitions
        .iter()
        .map(|(t, at, mode)| {
            assert_eq!(*mode, t.to, "context carries the new mode");
            (t.from, t.to, *at)
        })
        .collect();
    assert_eq!(got, changes);
    let at = |ms: u64| Instant::EPOCH + crate::base::time::Duration::from_millis(ms);
    assert_eq!(
        got,
        [
            (Mode::Safe, Mode::Idle, at(102)),
            (Mode::Idle, Mode::StationKeep, at(202)),
            (Mode::StationKeep, Mode::Capture, at(302)),
            (Mode::Capture, Mode::TwoArmCarry, at(352)),
            (Mode::TwoArmCarry, Mode::Release, at(602)),
        ]
    );
    assert_eq!(
        fsw.gnc().commands,
        [
            (GncCommand::SetStationPoint(point), at(102)),
            (GncCommand::MoveObject(mv), at(502)),
            (GncCommand::SetSqueeze(1.5), at(502)),
        ]
    );
    assert_eq!(
        failures(&all),
        [(Stage::Accepted, Reject::NotInMode(Mode::StationKeep))]
    );
}

/// The whole flight state is one fixed-size value; keep it within a small RAM budget.
#[test]
fn state_fits_in_32_kib() {
    let n = core::mem::size_of::<FlightSoftware<FixedGnc>>();
    std::println!("FlightSoftware<FixedGnc>: {n} bytes");
    assert!(n < 32 * 1024, "{n}");
}

#[test]
fn set_param_directly() {
    let mut fsw = FlightSoftware::new(config(), healthy()).unwrap();
    assert_eq!(fsw.set_param(ParamId::ValveOpenDelay, 0.0), Ok(()));
    assert_eq!(fsw.propulsion.modulator().min_on(), 12);
    assert_eq!(
        fsw.set_param(ParamId::ValveOpenDelay, 1.0),
        Err(ParamError::OutOfBounds)
    );
    assert_eq!(fsw.params().get(ParamId::ValveOpenDelay), 0.0);
}

#[test]
fn parameter_changes_rebuild_allocation() {
    let (mut fsw, mut clock) = fresh();
    run(
        &mut fsw,
        &mut clock,
        0,
        110,
        &[
            (
                1,
                encode(
                    1,
                    &Command::SetParam {
                        param: ParamId::ValveMinOn,
                        value: 0.004,
                    },
                ),
            ),
            (
                2,
                encode(
                    2,
                    &Command::SetParam {
                        param: ParamId::AllocGasWeight,
                        value: 3.0,
                    },
                ),
            ),
        ],
    );
    assert!((fsw.params().get(ParamId::ValveMinOn) - 0.004).abs() < 1e-9);
    assert_eq!(fsw.propulsion.modulator().min_on(), 4 + 8);
    assert_eq!(fsw.propulsion.table().weights().gas, 3.0);
}

fn ms(t: u64) -> Instant {
    Instant::from_nanos(t * 1_000_000)
}

/// The verification reports of `request` among `r`, in order.
fn trail(r: &[Report], request: RequestId) -> std::vec::Vec<(Stage, Result<(), Reject>)> {
    r.iter()
        .filter_map(|x| match x {
            Report::Verification {
                request: q,
                stage,
                result,
            } if *q == request => Some((*stage, *result)),
            _ => None,
        })
        .collect()
}

const DONE: [(Stage, Result<(), Reject>); 3] = [
    (Stage::Accepted, Ok(())),
    (Stage::Started, Ok(())),
    (Stage::Completed, Ok(())),
];

fn insert(seq: u16, acts: &[(Instant, &[u8])]) -> crate::protocol::pus::UplinkBytes {
    crate::protocol::pus::encode_insert(seq, TimeOrigin(0), acts).unwrap()
}

fn alive(r: &[Report]) -> usize {
    r.iter().filter(|x| **x == Report::Alive).count()
}

/// A scheduled command takes effect in the slow cycle that reaches its release time, not
/// the one before, with its own verification trail: a mode change due exactly at a slow
/// cycle (1.002 s) and a parameter due 0.1 ms after one (executed at 1.102 s).
#[test]
fn equal_release_times_go_in_the_order_inserted() {
    let (mut fsw, mut clock) = fresh();
    let set = |seq, value| {
        encode(
            seq,
            &Command::SetParam {
                param: ParamId::TipKd,
                value,
            },
        )
    };
    let (first, second) = (set(11, 12.5), set(12, 13.5));
    let ins = insert(10, &[(ms(1_002), &first), (ms(1_002), &second)]);
    fsw.uplink(&ins);
    run(&mut fsw, &mut clock, 0, 1_002, &[]);
    assert_eq!(fsw.time_schedule().len(), 2);
    assert!(!fsw.time_schedule().is_empty());
    run(&mut fsw, &mut clock, 1_002, 1_003, &[]);
    // Both released in the one cycle, the second inserted last: its value stands.
    assert!(fsw.time_schedule().is_empty());
    assert_eq!(fsw.params().get(ParamId::TipKd), 13.5);
}

#[test]
fn a_scheduled_command_is_released_in_the_cycle_that_reaches_its_time() {
    let (mut fsw, mut clock) = fresh();
    let idle = encode(11, &Command::SetMode { mode: Mode::Idle });
    let kd = encode(
        12,
        &Command::SetParam {
            param: ParamId::TipKd,
            value: 12.5,
        },
    );
    let before = fsw.params().get(ParamId::TipKd);
    assert_ne!(before, 12.5);
    let ins = insert(
        10,
        &[
            (Instant::from_nanos(1_002_100_000), &kd),
            (ms(1_002), &idle),
        ],
    );
    fsw.uplink(&ins);
    run(&mut fsw, &mut clock, 0, 1_002, &[]);
    let r = reports(&mut fsw);
    assert_eq!(trail(&r, RequestId::of(&ins)), DONE);
    assert_eq!(fsw.time_schedule().len(), 2);
    // Held in release order, whatever the insert's order.
    assert_eq!(fsw.time_schedule().next_release(), Some(ms(1_002)));
    assert_eq!(fsw.mode(), Mode::Safe, "not before its time");
    assert!(trail(&r, RequestId::of(&idle)).is_empty());
    run(&mut fsw, &mut clock, 1_002, 1_003, &[]);
    assert_eq!(fsw.mode(), Mode::Idle, "in the cycle at its time");
    let r = reports(&mut fsw);
    assert_eq!(trail(&r, RequestId::of(&idle)), DONE);
    run(&mut fsw, &mut clock, 1_003, 1_102, &[]);
    assert_eq!(fsw.params().get(ParamId::TipKd), before);
    run(&mut fsw, &mut clock, 1_102, 1_103, &[]);
    assert_eq!(fsw.params().get(ParamId::TipKd), 12.5);
    assert_eq!(trail(&reports(&mut fsw), RequestId::of(&kd)), DONE);
    assert!(fsw.time_schedule().is_empty());
    // The insert and both commands executed.
    assert_eq!(fsw.telemetry().get(Point::CmdAccepted), 3.0);
}

/// A command scheduled from Safe for a mode the robot is not in when it comes due is
/// refused at release by the mode check, under its own request ID, and not executed.
#[test]
fn a_scheduled_command_that_no_longer_fits_the_mode_is_refused_at_release() {
    let (mut fsw, mut clock) = fresh();
    let squeeze = encode(21, &Command::SetSqueeze { force: 1.0 });
    let ins = insert(20, &[(ms(502), &squeeze)]);
    fsw.uplink(&ins);
    run(&mut fsw, &mut clock, 0, 600, &[]);
    let r = reports(&mut fsw);
    assert_eq!(
        trail(&r, RequestId::of(&ins)),
        DONE,
        "accepted at insertion"
    );
    assert_eq!(
        trail(&r, RequestId::of(&squeeze)),
        [(Stage::Accepted, Err(Reject::NotInMode(Mode::Safe)))]
    );
    let rejected: std::vec::Vec<_> = r
        .iter()
        .filter_map(|x| match x {
            Report::Event(e) => Some(e.args),
            _ => None,
        })
        .filter(|a| matches!(a, EventArgs::CommandRejected { .. }))
        .collect();
    assert_eq!(
        rejected,
        [EventArgs::CommandRejected {
            reason: Reject::NotInMode(Mode::Safe),
            seq: Sequence(Some(21)),
        }]
    );
    assert_eq!(fsw.telemetry().get(Point::CmdRejected), 1.0);
    assert!(fsw.time_schedule().is_empty());
}

/// An insert the schedule cannot take fails its completion and changes nothing: a release
/// time not after now, a request already scheduled, no room; an embedded packet that fails
/// its own checks fails the insert's acceptance.
#[test]
fn a_refused_insert_changes_nothing() {
    let (mut fsw, mut clock) = fresh();
    let noops: std::vec::Vec<TcBytes> = (100..140).map(|s| encode(s, &Command::NoOp {})).collect();
    // Executed at the slow cycle of 2 ms: 2 ms itself is not in the future.
    let past = insert(1, &[(ms(5_000), &noops[0]), (ms(2), &noops[1])]);
    let dup_inside = insert(2, &[(ms(5_000), &noops[2]), (ms(6_000), &noops[2])]);
    let first = insert(3, &[(ms(5_000), &noops[3])]);
    let again = insert(4, &[(ms(7_000), &noops[4]), (ms(8_000), &noops[3])]);
    let mut crc = noops[5].clone();
    crc[3] ^= 1;
    let bad = insert(5, &[(ms(5_000), &noops[6]), (ms(5_000), &crc)]);
    for p in [&past, &dup_inside, &first, &again, &bad] {
        fsw.uplink(p);
    }
    run(&mut fsw, &mut clock, 0, 100, &[]);
    let r = reports(&mut fsw);
    let failed = |why| {
        [
            (Stage::Accepted, Ok(())),
            (Stage::Started, Ok(())),
            (Stage::Completed, Err(why)),
        ]
    };
    assert_eq!(
        trail(&r, RequestId::of(&past)),
        failed(Reject::ReleasePast { index: 1 })
    );
    assert_eq!(
        trail(&r, RequestId::of(&dup_inside)),
        failed(Reject::AlreadyScheduled { seq: 102 })
    );
    assert_eq!(trail(&r, RequestId::of(&first)), DONE);
    assert_eq!(
        trail(&r, RequestId::of(&again)),
        failed(Reject::AlreadyScheduled { seq: 103 })
    );
    assert_eq!(
        trail(&r, RequestId::of(&bad)),
        [(Stage::Accepted, Err(Reject::BadCrc))]
    );
    assert_eq!(fsw.time_schedule().len(), 1, "only the good insert went in");
    // Fill it: 31 more in inserts of six (and one), then one that does not fit.
    let (mut seq, mut k, mut t) = (10, 7, 100);
    while fsw.time_schedule().len() < crate::components::timetag::SCHEDULE_CAPACITY {
        let room = crate::components::timetag::SCHEDULE_CAPACITY - fsw.time_schedule().len();
        let n = room.min(crate::protocol::pus::INSERT_MAX);
        let acts: std::vec::Vec<(Instant, &[u8])> = (k..k + n)
            .map(|i| (ms(9_000 + i as u64), &noops[i][..]))
            .collect();
        k += n;
        fsw.uplink(&insert(seq, &acts));
        seq += 1;
        run(&mut fsw, &mut clock, t, t + 100, &[]);
        t += 100;
    }
    let full = insert(seq, &[(ms(9_500), &noops[k])]);
    fsw.uplink(&full);
    run(&mut fsw, &mut clock, t, t + 100, &[]);
    assert_eq!(
        trail(&reports(&mut fsw), RequestId::of(&full)),
        failed(Reject::ScheduleFull)
    );
    assert_eq!(
        fsw.time_schedule().len(),
        crate::components::timetag::SCHEDULE_CAPACITY
    );
}

/// Disabled, an activity that comes due is dropped and reported; enabled again, the next
/// is released; 11,5 deletes by request ID (a request not scheduled is refused) and 11,3
/// deletes everything.
#[test]
fn release_disabled_enabled_deleted_and_reset() {
    let (mut fsw, mut clock) = fresh();
    let n: std::vec::Vec<TcBytes> = (30..34).map(|s| encode(s, &Command::NoOp {})).collect();
    let ins = insert(
        29,
        &[
            (ms(502), &n[0]),
            (ms(702), &n[1]),
            (ms(902), &n[2]),
            (ms(1_102), &n[3]),
        ],
    );
    fsw.uplink(&ins);
    fsw.uplink(&crate::protocol::pus::encode_schedule(40, 2));
    run(&mut fsw, &mut clock, 0, 600, &[]);
    assert!(!fsw.time_schedule().enabled());
    let r = reports(&mut fsw);
    assert_eq!(
        trail(&r, RequestId::of(&n[0])),
        [(Stage::Accepted, Err(Reject::ReleaseDisabled))]
    );
    assert_eq!(alive(&r), 0, "not executed");
    fsw.uplink(&crate::protocol::pus::encode_schedule(41, 1));
    run(&mut fsw, &mut clock, 600, 800, &[]);
    let r = reports(&mut fsw);
    assert_eq!(trail(&r, RequestId::of(&n[1])), DONE);
    assert_eq!(alive(&r), 1);
    let del = crate::protocol::pus::encode_delete(42, &[RequestId::of(&n[2])]).unwrap();
    fsw.uplink(&del);
    let del_again = crate::protocol::pus::encode_delete(43, &[RequestId::of(&n[2])]).unwrap();
    run(&mut fsw, &mut clock, 800, 850, &[]);
    fsw.uplink(&del_again);
    run(&mut fsw, &mut clock, 850, 950, &[]);
    let r = reports(&mut fsw);
    assert_eq!(trail(&r, RequestId::of(&del)), DONE);
    assert_eq!(
        trail(&r, RequestId::of(&del_again)).last(),
        Some(&(Stage::Completed, Err(Reject::NotScheduled { seq: 32 })))
    );
    assert!(
        trail(&r, RequestId::of(&n[2])).is_empty(),
        "deleted, never released"
    );
    assert_eq!(fsw.time_schedule().len(), 1);
    fsw.uplink(&crate::protocol::pus::encode_schedule(44, 3));
    run(&mut fsw, &mut clock, 950, 1_300, &[]);
    let r = reports(&mut fsw);
    assert!(fsw.time_schedule().is_empty());
    assert!(trail(&r, RequestId::of(&n[3])).is_empty());
    assert_eq!(alive(&r), 0);
}

/// A resent insert is refused as a repeat: its activities are inserted and executed once.
#[test]
fn a_resent_insert_executes_once() {
    let (mut fsw, mut clock) = fresh();
    let noop = encode(51, &Command::NoOp {});
    let ins = insert(50, &[(ms(502), &noop)]);
    fsw.uplink(&ins);
    run(&mut fsw, &mut clock, 0, 100, &[]);
    fsw.uplink(&ins);
    run(&mut fsw, &mut clock, 100, 200, &[]);
    assert_eq!(fsw.time_schedule().len(), 1);
    fsw.uplink(&ins);
    run(&mut fsw, &mut clock, 200, 700, &[]);
    let r = reports(&mut fsw);
    let mut want = DONE.to_vec();
    let repeat = Reject::Duplicate {
        failed: None,
        first: crate::protocol::pus::packet_crc(&ins).unwrap(),
    };
    want.push((Stage::Accepted, Err(repeat)));
    want.push((Stage::Accepted, Err(repeat)));
    assert_eq!(trail(&r, RequestId::of(&ins)), want);
    assert_eq!(trail(&r, RequestId::of(&noop)), DONE);
    assert_eq!(alive(&r), 1);
    assert_eq!(fsw.telemetry().get(Point::CmdAccepted), 2.0);
}

/// One command of every opcode.
fn one_of_each() -> std::vec::Vec<Command> {
    let all = std::vec![
        Command::NoOp {},
        Command::SetMode { mode: Mode::Idle },
        Command::SetParam {
            param: ParamId::TorqueLimit,
            value: 1.0,
        },
        Command::SetStationPoint {
            x: 0.1,
            y: 0.2,
            theta: 0.3,
        },
        Command::Gripper {
            index: 1,
            extend: true,
        },
        Command::SetSqueeze { force: 2.0 },
        Command::ClearFaults {},
        Command::ResetStats {},
        Command::HkEnable { structure: 1 },
        Command::HkDisable { structure: 1 },
        Command::HkInterval {
            structure: 1,
            interval: 2.0,
        },
        Command::ReportParam {
            param: ParamId::TorqueLimit,
        },
        Command::TimeReportRate { exponent: 2 },
        Command::MoveObject {
            dx: 0.01,
            dy: 0.0,
            dtheta: 0.0,
            duration: 2.0,
        },
    ];
    let ops: std::vec::Vec<_> = all.iter().map(Command::opcode).collect();
    for op in Opcode::ALL {
        assert!(ops.contains(op), "{op:?} missing");
    }
    all
}

/// The command table and the GNC's messages agree: a command is the GNC's to handle exactly
/// when the table names the GNC its owner, and its message carries the command's arguments.
#[test]
fn the_gnc_gets_exactly_the_commands_the_table_gives_it() {
    for c in one_of_each() {
        let m = GncCommand::of(&c);
        assert_eq!(m.is_some(), c.owner() == Owner::Gnc, "{c:?}");
    }
    assert_eq!(
        GncCommand::of(&Command::SetStationPoint {
            x: 0.1,
            y: 0.2,
            theta: 0.3
        }),
        Some(GncCommand::SetStationPoint(Pose2 {
            x: 0.1,
            y: 0.2,
            theta: 0.3
        }))
    );
    assert_eq!(
        GncCommand::of(&Command::SetSqueeze { force: 2.0 }),
        Some(GncCommand::SetSqueeze(2.0))
    );
}

/// Each owner's handler acts on its own commands only: handed any other command, it changes
/// nothing and succeeds.
#[test]
fn an_owner_handed_another_owners_command_changes_nothing() {
    let now = Instant::EPOCH;
    let params = Params::new();
    let facts = Facts {
        estimator_healthy: true,
        gas_ok: true,
        grippers_engaged: 0,
        target_tracked: true,
        fault_latched: false,
        safe_requested: false,
        slew_complete: false,
        release_complete: false,
    };
    for c in one_of_each() {
        let mut modes = ModeManager::new();
        let mut events = EventLog::<8>::new();
        let t = modes.handle(&c, &facts, now, &mut events);
        if c.owner() == Owner::Modes {
            assert_eq!(t.map(|t| t.map(|t| t.to)), Ok(Some(Mode::Idle)));
        } else {
            assert_eq!(t, Ok(None), "{c:?}");
            assert_eq!(modes.mode(), Mode::Safe);
        }
        // From structure 1 on and off, so that enabling and disabling both show.
        let mut changed = false;
        for on in [true, false] {
            let mut hk = Housekeeper::default();
            let _ = hk.handle(&Command::HkEnable { structure: 1 }, 1, now, &params);
            if !on {
                let _ = hk.handle(&Command::HkDisable { structure: 1 }, 1, now, &params);
            }
            let (before, rate) = (*hk.schedule(), hk.time_rate());
            assert_eq!(hk.handle(&c, 1, now, &params), Ok(()));
            changed |=
                *hk.schedule() != before || !hk.downlink().is_empty() || hk.time_rate() != rate;
        }
        assert_eq!(changed, c.owner() == Owner::Housekeeping, "{c:?}");
        let mut g = GripperManager::new();
        assert_eq!(g.handle(&c), Ok(()));
        let out = g.step(&GripperInputs {
            mode: Mode::Idle,
            switches: [GripperSwitches::default(); GRIPPER_COUNT],
            seat_request: 0,
        });
        assert_eq!(out.extend != 0, c.owner() == Owner::Grippers, "{c:?}");
    }
}

/// Time reports (PUS 9,2) at the configuration's rate, every 2² slow cycles from the first,
/// then at every cycle after a `time_report_rate` of 0 (TC(9,1)), the first in the cycle it
/// executes; each carries its packet's on-board time, the slow cycle's flight time plus the
/// configured origin.
#[test]
fn time_reports_come_at_the_configured_rate_and_the_commanded_one() {
    let origin = TimeOrigin(1_767_225_637_000_000_000);
    let config = FswConfig {
        origin,
        time_reports: 2,
        ..config()
    };
    let mut fsw = FlightSoftware::new(config, healthy()).unwrap();
    let mut clock = LockstepClock::new(Instant::EPOCH);
    let rate = encode(1, &Command::TimeReportRate { exponent: 0 });
    let mut at = std::vec::Vec::new();
    let mut buf = [0u8; TM_MAX_LEN];
    for k in 0..2000u64 {
        let _ = run(&mut fsw, &mut clock, k, k + 1, &[(1250, rate.clone())]);
        while let Some(n) = fsw.downlink(&mut buf) {
            let tm = decode_tm(&buf[..n], origin).unwrap();
            if let Report::Time {
                rate_exponent, obt, ..
            } = tm.report
            {
                assert_eq!(obt, tm.obt);
                assert_eq!(obt.as_nanos(), origin.0 + tm.time.as_nanos());
                at.push((tm.time.as_nanos() / 1_000_000, rate_exponent));
            }
        }
    }
    // Slow cycles every 100 ms from 2 ms (the group's phase): reports at cycles 0, 4, 8, 12,
    // then the command (uplinked at 1250 ms) executes at 1302 ms and every cycle reports.
    let mut want: std::vec::Vec<(u64, u8)> = [2, 402, 802, 1202].map(|t| (t, 2)).into();
    want.extend((1302..2000).step_by(100).map(|t| (t, 0)));
    assert_eq!(at, want);
}

/// The packets a full uplink queue could not take are counted where the host reads them.
#[test]
fn the_uplink_queue_counts_the_packets_it_could_not_take() {
    let (mut fsw, _clock) = fresh();
    let cap = crate::dict::capacity::UPLINK_QUEUE as u16;
    assert_eq!(fsw.uplink_dropped(), 0);
    for seq in 0..cap + 2 {
        assert_eq!(fsw.uplink(&encode(seq + 1, &Command::NoOp {})), seq < cap);
    }
    assert_eq!(fsw.uplink_dropped(), 2);
}
