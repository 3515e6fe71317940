//! Writes a synthetic 20 s run with every channel the logger offers, to open in Foxglove with
//! `assets/foxglove/layout.json` before a real simulation exists, and to show how a run maps
//! onto the logger's types.
//!
//! `cargo run -p tools --example demo_log -- [PATH]` (default `demo.mcap`).

use std::f64::consts::{FRAC_PI_2, FRAC_PI_4, TAU};
use std::process::ExitCode;
use std::time::Instant;

use tools::{
    Arrow, CommandRecord, CommandStage, Disk, FrameTransform, Label, LogEvent, Logger,
    LoggerOptions, Overflow, Polyline, Rectangle, Rgba, RunMetadata, SceneEntity, SceneUpdate,
    Severity, ns_from_secs, standard,
};

/// Table size (m), 12 ft × 9 ft.
const TABLE: [f64; 2] = [3.658, 2.743];
/// Base radius (m) and height (m).
const BASE_RADIUS: f64 = 0.25;
const BASE_HEIGHT: f64 = 0.65;
/// Link lengths (m): an assumption for the demo.
const LINKS: [f64; 2] = [0.35, 0.30];
/// Shoulder mounts on the base rim: rays 90° apart.
const SHOULDERS: [f64; 2] = [FRAC_PI_4, -FRAC_PI_4];
/// Thrust of one jet when open (N).
const JET_THRUST: f64 = 1.0;
/// Plume arrow length per newton (m/N).
const PLUME_PER_NEWTON: f64 = 0.25;
const MODES: [&str; 3] = ["SAFE", "STATION_KEEP", "TRACK"];

tools::telemetry_channel! {
    /// `/telemetry/mode` with the demo's modes.
    struct ModeState = ("/telemetry/mode", "freeflyer.Mode") {
        /// FSW mode
        mode: enumeration[&MODES], "";
    }
}

/// The run's state at time `t` (s), made up to look plausible.
struct State {
    base: [f64; 3],
    q: [f64; 4],
    jets: [bool; 8],
    object: [f64; 3],
    gripper_engaged: [bool; 2],
}

fn state_at(t: f64) -> State {
    let w = TAU / 20.0;
    let mut jets = [false; 8];
    jets[(t * 2.0) as usize % 8] = true;
    State {
        base: [
            0.3 * (w * t).sin(),
            0.2 * (2.0 * w * t).sin(),
            0.2 * (w * t).sin(),
        ],
        q: [
            0.6 + 0.4 * (1.3 * t).sin(),
            -1.2 + 0.3 * (1.1 * t).cos(),
            -0.6 - 0.4 * (1.2 * t).sin(),
            1.2 - 0.3 * (0.9 * t).cos(),
        ],
        jets,
        object: [1.0 - 0.02 * t, 0.4, 0.1 * t],
        gripper_engaged: [t > 12.0, t > 14.0],
    }
}

fn transforms(s: &State) -> Vec<FrameTransform> {
    let mut tfs = vec![
        FrameTransform::new("world", "table", 0.0, 0.0, 0.0),
        FrameTransform::new("world", "base", s.base[0], s.base[1], s.base[2]),
        FrameTransform::new("world", "object", s.object[0], s.object[1], s.object[2]),
    ];
    for (arm, mount) in SHOULDERS.iter().enumerate() {
        let (x, y) = (BASE_RADIUS * mount.cos(), BASE_RADIUS * mount.sin());
        tfs.push(FrameTransform::new(
            "base",
            format!("arm{arm}.link0"),
            x,
            y,
            mount + s.q[2 * arm],
        ));
        tfs.push(FrameTransform::new(
            format!("arm{arm}.link0"),
            format!("arm{arm}.link1"),
            LINKS[0],
            0.0,
            s.q[2 * arm + 1],
        ));
    }
    tfs
}

fn link(length: f64, color: Rgba) -> Rectangle {
    Rectangle {
        center: [0.5 * length, 0.0],
        theta: 0.0,
        length,
        width: 0.04,
        z: 0.3,
        height: 0.04,
        color,
    }
}

fn scene(s: &State, t: f64) -> SceneUpdate {
    let mut table = SceneEntity::new("table", "table").with(Rectangle {
        center: [0.0, 0.0],
        theta: 0.0,
        length: TABLE[0],
        width: TABLE[1],
        z: -0.05,
        height: 0.05,
        color: Rgba::DARK_GREY,
    });
    for (center, length, theta) in [
        ([0.0, 0.5 * TABLE[1]], TABLE[0], 0.0),
        ([0.0, -0.5 * TABLE[1]], TABLE[0], 0.0),
        ([0.5 * TABLE[0], 0.0], TABLE[1], FRAC_PI_2),
        ([-0.5 * TABLE[0], 0.0], TABLE[1], FRAC_PI_2),
    ] {
        table = table.with(Rectangle {
            center,
            theta,
            length,
            width: 0.05,
            z: 0.0,
            height: 0.05,
            color: Rgba::GREY,
        });
    }
    let mode = MODES[mode_index(t)];
    let base = SceneEntity::new("base", "base")
        .with(Disk {
            center: [0.0, 0.0],
            radius: BASE_RADIUS,
            z: 0.0,
            height: BASE_HEIGHT * 0.4,
            color: Rgba::BLUE.with_alpha(0.9),
        })
        .with(Label {
            position: [0.0, 0.0],
            z: 0.4,
            text: mode.to_owned(),
            font_size: 0.08,
            color: Rgba::WHITE,
        });
    // Eight jets: a pair at each corner of the square inscribed in the base circle, pointing
    // 90° apart; the plume points away from the thrust.
    let mut plumes = SceneEntity::new("thrusters", "base");
    for (i, on) in s.jets.iter().enumerate() {
        let corner = FRAC_PI_4 + FRAC_PI_2 * (i / 2) as f64;
        let tail = [BASE_RADIUS * corner.cos(), BASE_RADIUS * corner.sin()];
        let direction = corner + if i % 2 == 0 { FRAC_PI_4 } else { -FRAC_PI_4 };
        let thrust = if *on { JET_THRUST } else { 0.0 };
        plumes = plumes.with(Arrow {
            tail,
            theta: direction,
            length: PLUME_PER_NEWTON * thrust,
            diameter: 0.015,
            z: 0.2,
            color: Rgba::ORANGE,
        });
    }
    let mut entities = vec![table, base, plumes];
    for arm in 0..2 {
        entities.push(
            SceneEntity::new(format!("arm{arm}.link0"), format!("arm{arm}.link0"))
                .with(link(LINKS[0], Rgba::WHITE)),
        );
        let engaged = s.gripper_engaged[arm];
        entities.push(
            SceneEntity::new(format!("arm{arm}.link1"), format!("arm{arm}.link1"))
                .with(link(LINKS[1], Rgba::WHITE))
                .with(Disk {
                    center: [LINKS[1], 0.0],
                    radius: 0.03,
                    z: 0.28,
                    height: 0.08,
                    color: if engaged { Rgba::GREEN } else { Rgba::YELLOW },
                })
                .with_metadata("gripper", if engaged { "engaged" } else { "open" }),
        );
    }
    entities.push(
        SceneEntity::new("object", "object")
            .with(Rectangle {
                center: [0.0, 0.0],
                theta: 0.0,
                length: 0.3,
                width: 0.2,
                z: 0.0,
                height: 0.3,
                color: Rgba::MAGENTA.with_alpha(0.8),
            })
            .with(Disk {
                center: [-0.15, 0.0],
                radius: 0.025,
                z: 0.3,
                height: 0.02,
                color: Rgba::CYAN,
            })
            .with(Disk {
                center: [0.15, 0.0],
                radius: 0.025,
                z: 0.3,
                height: 0.02,
                color: Rgba::CYAN,
            }),
    );
    let circle: Vec<[f64; 2]> = (0..64)
        .map(|k| {
            let a = TAU * k as f64 / 64.0;
            [0.6 + 0.1 * a.cos(), 0.1 * a.sin()]
        })
        .collect();
    entities.push(SceneEntity::new("desired.tip0", "world").with(Polyline {
        points: circle,
        closed: true,
        z: 0.32,
        thickness: 0.005,
        scale_invariant: false,
        color: Rgba::CYAN,
    }));
    SceneUpdate {
        entities,
        deletions: Vec::new(),
    }
}

fn mode_index(t: f64) -> usize {
    if t < 2.0 {
        0
    } else if t < 10.0 {
        1
    } else {
        2
    }
}

fn run(path: &str) -> Result<(), tools::LogError> {
    // A lockstep run: wait rather than drop, so the demo file is the same every time.
    let options = LoggerOptions {
        overflow: Overflow::Wait,
        ..LoggerOptions::default()
    };
    let logger = Logger::create(path, options)?;
    logger.write_run_metadata(&RunMetadata {
        scenario: "demo".to_owned(),
        seed: 0,
        project_version: env!("CARGO_PKG_VERSION").to_owned(),
        robot: [("base.mass", "50 kg"), ("jet.thrust", "1 N")]
            .into_iter()
            .map(|(k, v)| (k.to_owned(), v.to_owned()))
            .collect(),
    })?;
    logger.attach(
        0,
        "demo.toml",
        "application/toml",
        b"name = \"demo\"\n".to_vec(),
    )?;
    let base = logger.register_channel::<standard::TruthBase>()?;
    let joints = logger.register_channel::<standard::TruthJoints<4>>()?;
    let tracking = logger.register_channel::<standard::TruthTracking<2>>()?;
    let momentum = logger.register_channel::<standard::TruthMomentum>()?;
    let thrusters = logger.register_channel::<standard::TruthThrusters<8>>()?;
    let mode = logger.register_channel::<ModeState>()?;

    let started = Instant::now();
    let duration = 20.0; // s
    let steps = 4000; // 200 Hz telemetry
    let mut last_mode = usize::MAX;
    for k in 0..=steps {
        let t = duration * k as f64 / steps as f64;
        let t_ns = ns_from_secs(t);
        let s = state_at(t);
        if k % 4 == 0 {
            // 50 Hz for the 3D view; every /scene message holds the whole scene, so a seek
            // in Foxglove (which shows the latest message) shows everything.
            logger.log_transforms(t_ns, transforms(&s))?;
            logger.log_scene(t_ns, scene(&s, t))?;
        }
        let sample = standard::TruthBase {
            x: s.base[0],
            y: s.base[1],
            theta: s.base[2],
            ..Default::default()
        };
        logger.log_sample(t_ns, &base, &sample)?;
        let sample = standard::TruthJoints::<4> {
            q: s.q,
            q_sensed: s.q.map(|q| q + 0.001),
            torque: s.q.map(|q| (-0.5 * q).clamp(-0.4, 0.4)),
            ..Default::default()
        };
        logger.log_sample(t_ns, &joints, &sample)?;
        let e = 0.01 * (-0.3 * t).exp();
        let sample = standard::TruthTracking::<2> {
            tip_error: [e, 1.5 * e],
            base_error: 0.5 * e,
            ..Default::default()
        };
        logger.log_sample(t_ns, &tracking, &sample)?;
        let h = 0.05 * (t / duration);
        let sample = standard::TruthMomentum {
            angular: h,
            angular_from_jets: h,
            ..Default::default()
        };
        logger.log_sample(t_ns, &momentum, &sample)?;
        let sample = standard::TruthThrusters::<8> {
            thrust: s.jets.map(|on| JET_THRUST * f64::from(u8::from(on))),
            ..Default::default()
        };
        logger.log_sample(t_ns, &thrusters, &sample)?;
        let m = mode_index(t);
        logger.log_sample(t_ns, &mode, &ModeState { mode: m })?;
        if m != last_mode {
            logger.log_event(
                t_ns,
                LogEvent::new(Severity::Info, "fsw.modes", format!("mode {}", MODES[m])),
            )?;
            last_mode = m;
        }
        if k == 2400 {
            for stage in [CommandStage::Issued, CommandStage::Accepted] {
                logger.log_command(
                    t_ns,
                    CommandRecord {
                        sequence: 1,
                        command: "GRASP".into(),
                        arguments: "arm=0 target=object.cup0".to_owned(),
                        stage,
                        reason: String::new(),
                    },
                )?;
            }
            logger.log_event(
                t_ns,
                LogEvent::new(Severity::Warning, "fsw.fdir", "vision dropout 0.2 s"),
            )?;
        }
    }
    let stats = logger.finish()?;
    let wall = started.elapsed().as_secs_f64();
    println!(
        "wrote {}: {} messages, {} chunks, {} dropped, {:.1} simulated s per wall s",
        stats.path.display(),
        stats.messages,
        stats.chunks,
        stats.dropped,
        duration / wall
    );
    Ok(())
}

fn main() -> ExitCode {
    let path = std::env::args()
        .nth(1)
        .unwrap_or_else(|| "demo.mcap".to_owned());
    match run(&path) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("demo_log: {e}");
            ExitCode::FAILURE
        }
    }
}
