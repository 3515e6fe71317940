//! The flight software closing the loop on the rapier plant: station keeping against arm
//! reaction, and free-floating endpoint tracking, judged against the plant's ground truth.

use dynamics::wrap_angle as wrap;
use freeflyer::sim::Simulation;
use fsw::cmd::Command;
use fsw::hw::Pose2;
use fsw::modes::Mode;
use fsw::time::{Duration, Instant};
use plant::{PlantConfig, RobotSpec, Scenario};

fn spec() -> RobotSpec {
    RobotSpec::from_toml_str(plant::ROBOT_TOML, "robot.toml").unwrap()
}

/// The robot at rest near the table centre, elbows bent, tips 0.34 m apart.
fn scenario() -> Scenario {
    let mut s = Scenario::default();
    s.initial.base.x = 0.1;
    s.initial.base.y = -0.2;
    s.initial.base.theta = 0.3;
    s.initial.joint_angles = [-0.2, -1.2, 0.2, 1.2];
    s
}

/// The flight software, which these tests fly in this process.
fn fsw(sim: &Simulation) -> &fsw::exec::FlightSoftware<fsw::gnc::ArlGnc> {
    sim.local()
        .expect("the flight software runs in this process")
}

fn settle_to(sim: &mut Simulation, mode: Mode) {
    sim.run_until(Instant::EPOCH + Duration::from_millis(200));
    sim.command(&Command::SetMode { mode: Mode::Idle });
    sim.run_until(Instant::EPOCH + Duration::from_millis(500));
    let start = sim.plant.truth().state.base;
    sim.command(&Command::set_station_point(start));
    sim.command(&Command::SetMode { mode });
    sim.run_until(Instant::EPOCH + Duration::from_millis(800));
    assert_eq!(
        sim.local().expect("in process").mode(),
        mode,
        "mode reached"
    );
}

#[test]
fn station_keeping_holds_the_base_while_the_arms_move() {
    let mut sim = Simulation::new(&spec(), &scenario(), &PlantConfig::default(), |c| c).unwrap();
    settle_to(&mut sim, Mode::StationKeep);
    let goal: Pose2 = sim.plant.truth().state.base;
    let (mut worst_p, mut worst_th, mut worst_est) = (0.0f64, 0.0f64, 0.0f64);
    let t_end = Instant::EPOCH + Duration::from_secs(30);
    let mut n = 0;
    while sim.time() < t_end {
        sim.step();
        n += 1;
        if sim.time() >= Instant::EPOCH + Duration::from_secs(5) && n % 10 == 0 {
            let truth = sim.plant.truth();
            let b = truth.state.base;
            worst_p = worst_p.max((b.x - goal.x).hypot(b.y - goal.y));
            worst_th = worst_th.max(wrap(b.theta - goal.theta).abs());
            let est = fsw(&sim).gnc().telemetry().base;
            worst_est = worst_est.max((est.x - b.x).hypot(est.y - b.y));
        }
    }
    let truth = sim.plant.truth();
    let tlm = fsw(&sim).gnc().telemetry();
    println!(
        "station keeping, 5–30 s: base within {:.2} mm and {:.3}°, estimate within {:.2} mm; \
         gas {:.4} kg; tip error at the end {:.2} mm",
        worst_p * 1e3,
        worst_th.to_degrees(),
        worst_est * 1e3,
        truth.gas_used_by_thrusters,
        {
            let d = tlm.tip_desired.expect("tips flown");
            (truth.tips[0][0] - d[0][0]).hypot(truth.tips[0][1] - d[0][1])
        } * 1e3
    );
    assert_eq!(
        sim.local().expect("in process").mode(),
        Mode::StationKeep,
        "no fault response on the way"
    );
    assert!(worst_p <= 5e-3, "base position error {worst_p} m");
    assert!(
        worst_th.to_degrees() <= 0.5,
        "base attitude error {worst_th} rad"
    );
}

/// Radius of the tip circles (m): 0.1 m across and more.
const RADIUS: f64 = 0.1;

#[test]
fn free_floating_tips_track_circles() {
    let mut sim = Simulation::new(&spec(), &scenario(), &PlantConfig::default(), |mut c| {
        c.circle.radius = RADIUS;
        c
    })
    .unwrap();
    settle_to(&mut sim, Mode::EndpointTrack);
    let (mut sum2, mut count, mut worst) = (0.0, 0usize, 0.0f64);
    let t_end = Instant::EPOCH + Duration::from_secs(25);
    let mut n = 0;
    while sim.time() < t_end {
        sim.step();
        n += 1;
        if sim.time() >= Instant::EPOCH + Duration::from_secs(5) && n % 4 == 0 {
            let truth = sim.plant.truth();
            let tlm = fsw(&sim).gnc().telemetry();
            for a in 0..2 {
                let d = tlm.tip_desired.expect("tips flown");
                let e = (truth.tips[a][0] - d[a][0]).hypot(truth.tips[a][1] - d[a][1]);
                sum2 += e * e;
                count += 1;
                worst = worst.max(e);
            }
        }
    }
    let rms = (sum2 / count as f64).sqrt();
    let gas = sim.plant.truth().gas_used_by_thrusters;
    println!(
        "endpoint tracking of {RADIUS} m circles, 5–25 s: RMS tip error {:.3} mm, worst {:.3} mm, \
         thruster gas {gas} kg",
        rms * 1e3,
        worst * 1e3,
    );
    assert_eq!(
        sim.local().expect("in process").mode(),
        Mode::EndpointTrack,
        "no fault response on the way"
    );
    assert_eq!(gas, 0.0, "the base floats free: no jet fires");
    assert!(rms <= 2e-3, "RMS tip error {rms} m");
}

#[test]
fn vision_tracks_a_drifting_object() {
    let mut s = scenario();
    s.objects.push(plant::ObjectSpec {
        name: "target".into(),
        mass: 3.0,
        inertia: 0.03,
        radius: 0.1,
        pose: plant::PoseSpec {
            x: 1.0,
            y: 0.6,
            theta: 0.2,
        },
        velocity: plant::TwistSpec {
            vx: -0.01,
            vy: -0.005,
            omega: 0.02,
        },
        cups: vec![],
    });
    let mut sim = Simulation::new(&spec(), &s, &PlantConfig::default(), |c| c).unwrap();
    sim.command(&Command::SetMode { mode: Mode::Idle });
    let (mut worst_p, mut worst_v) = (0.0f64, 0.0f64);
    let mut n = 0;
    while sim.time() < Instant::EPOCH + Duration::from_secs(10) {
        sim.step();
        n += 1;
        if sim.time() >= Instant::EPOCH + Duration::from_secs(3) && n % 10 == 0 {
            let truth = sim.plant.object_state(0).unwrap();
            let track = fsw(&sim).gnc().telemetry().objects[0].expect("object tracked");
            let p = track.pose;
            worst_p = worst_p.max((p.x - truth.pose.x).hypot(p.y - truth.pose.y));
            worst_v = worst_v.max(
                (track.velocity[0] - truth.velocity[0])
                    .hypot(track.velocity[1] - truth.velocity[1]),
            );
        }
    }
    println!(
        "object track, 3–10 s: position within {:.2} mm, velocity within {:.2} mm/s of truth",
        worst_p * 1e3,
        worst_v * 1e3
    );
    assert!(worst_p < 3e-3, "object position error {worst_p} m");
    assert!(worst_v < 3e-3, "object velocity error {worst_v} m/s");
}

/// The internal force between the two grasps (N, squeezing positive), from the plant's pin
/// constraint forces: half the difference of the two pins' forces along the grasp line.
fn plant_squeeze(t: &plant::Truth) -> Option<f64> {
    let (f0, f1) = (t.pin_forces[0]?, t.pin_forces[1]?);
    let d = [t.tips[1][0] - t.tips[0][0], t.tips[1][1] - t.tips[0][1]];
    let n = d[0].hypot(d[1]);
    Some(0.5 * ((f0[0] * d[0] + f0[1] * d[1]) - (f1[0] * d[0] + f1[1] * d[1])) / n)
}

#[test]
fn closed_chain_carry_squeezes_as_commanded() {
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/assets/scenarios/two-arm-carry.toml"
    ))
    .unwrap();
    let file =
        freeflyer::scenario::ScenarioFile::from_toml_str(&text, "two-arm-carry.toml").unwrap();
    let mut sim = Simulation::new(&spec(), &file.plant, &PlantConfig::default(), |c| {
        freeflyer::run::control_config(&file, c)
    })
    .unwrap();
    settle_to(&mut sim, Mode::StationKeep);
    // The cups start under the tips: Capture sends both plungers down by itself.
    sim.command(&Command::SetMode {
        mode: Mode::Capture,
    });
    sim.run_until(Instant::EPOCH + Duration::from_secs(4));
    assert_eq!(
        sim.local().expect("in process").mode(),
        Mode::TwoArmCarry,
        "both grippers seated"
    );
    let squeeze = 2.0;
    sim.command(&Command::SetSqueeze { force: squeeze });
    let (mut sum, mut n, mut worst_passive) = (0.0, 0usize, 0.0f64);
    let (mut sum2, mut worst, mut worst_at) = (0.0, 0.0f64, 0.0);
    while sim.time() < Instant::EPOCH + Duration::from_secs(16) {
        sim.step();
        if sim.time() >= Instant::EPOCH + Duration::from_secs(6) {
            let t = sim.plant.truth();
            let s = plant_squeeze(&t).expect("both pins in place");
            sum += s;
            sum2 += (s - squeeze) * (s - squeeze);
            if (s - squeeze).abs() > worst {
                worst = (s - squeeze).abs();
                worst_at = t.time.as_secs_f64();
            }
            n += 1;
            let c = fsw(&sim).gnc().telemetry();
            assert!(c.holding);
            assert!(
                (c.arms.internal_force - squeeze).abs() < 1e-9,
                "commanded split"
            );
            worst_passive = worst_passive.max(c.arms.passive_torque.abs());
        }
    }
    let mean = sum / n as f64;
    let rms = (sum2 / n as f64).sqrt();
    println!(
        "closed-chain carry, 6–16 s: plant pin forces squeeze {mean:.4} N on average for \
         {squeeze} N commanded (RMS error {rms:.4} N, worst {worst:.3} N at {worst_at:.3} s); \
         passive pin torque ≤ {worst_passive:.1e} N·m; grasp offsets {:?} mm",
        sim.plant
            .truth()
            .grasp_offsets
            .map(|o| o.map(|o| [(o[0] * 1e4).round() / 10.0, (o[1] * 1e4).round() / 10.0]))
    );
    assert!(worst_passive < 1e-9);
    assert!(
        (mean - squeeze).abs() < 0.01 * squeeze,
        "mean squeeze {mean} N"
    );
}
