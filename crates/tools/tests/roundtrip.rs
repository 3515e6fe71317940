//! Writes logs with every channel kind and reads them back with the mcap crate's readers.

mod common;

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

use common::{
    decode_as, read_file, read_messages, scratch_dir, timestamps_ns, validate,
    well_known_timestamps,
};
use foxglove::schemas::{FrameTransforms, SceneUpdate as FoxgloveSceneUpdate, line_primitive};
use serde_json::Value;
use tools::{
    Arrow, CommandRecord, CommandStage, Disk, FrameTransform, Label, LogError, LogEvent, LogStats,
    Logger, LoggerOptions, Polyline, Rectangle, Rgba, RunMetadata, SceneEntity, SceneUpdate,
    Severity, TelemetrySpec, ns_from_secs, schema,
};

const ROBOT_TOML: &[u8] = b"# robot parameters (assumed)\n[base]\nmass = 50.0\n";
const SCENARIO_TOML: &[u8] = b"name = \"station-keep\"\nduration = 3.0\n";

/// How many messages of each topic `write_full_log` logs.
fn expected_counts() -> BTreeMap<&'static str, usize> {
    BTreeMap::from([
        ("/tf", 301),
        ("/scene", 31),
        ("/events", 5),
        ("/commands", 4),
        ("/telemetry/base", 301),
        ("/telemetry/joints", 301),
    ])
}

fn scene_at(k: usize) -> SceneUpdate {
    let thrust = (k % 10) as f64 / 10.0; // N
    let gripper = if k.is_multiple_of(2) {
        Rgba::GREEN
    } else {
        Rgba::RED
    };
    SceneUpdate {
        entities: vec![
            SceneEntity::new("table", "table").with(Rectangle {
                center: [0.0, 0.0],
                theta: 0.0,
                length: 3.658,
                width: 2.743,
                z: -0.02,
                height: 0.02,
                color: Rgba::DARK_GREY,
            }),
            SceneEntity::new("base", "base")
                .with(Disk {
                    center: [0.0, 0.0],
                    radius: 0.25,
                    z: 0.0,
                    height: 0.65,
                    color: Rgba::GREY,
                })
                .with(Arrow {
                    tail: [0.177, 0.177],
                    theta: 0.0,
                    length: 0.3 * thrust,
                    diameter: 0.01,
                    z: 0.1,
                    color: Rgba::ORANGE,
                })
                .with(Label {
                    position: [0.0, 0.0],
                    z: 0.7,
                    text: "STATION_KEEP".to_owned(),
                    font_size: 0.05,
                    color: Rgba::WHITE,
                }),
            SceneEntity::new("arm0.gripper", "arm0.link1")
                .with(Disk {
                    center: [0.3, 0.0],
                    radius: 0.03,
                    z: 0.0,
                    height: 0.05,
                    color: gripper,
                })
                .with_metadata(
                    "state",
                    if k.is_multiple_of(2) {
                        "open"
                    } else {
                        "engaged"
                    },
                ),
            SceneEntity::new("desired.tip0", "world").with(Polyline {
                points: vec![[0.0, 0.0], [0.1, 0.05], [0.2, 0.0]],
                closed: k.is_multiple_of(3),
                z: 0.01,
                thickness: 0.005,
                scale_invariant: false,
                color: Rgba::CYAN.with_alpha(0.8),
            }),
        ],
        deletions: if k == 30 {
            vec!["desired.tip0".into()]
        } else {
            Vec::new()
        },
    }
}

/// Writes a 3 s log with every channel kind; returns what finishing reported.
fn write_full_log(path: &Path) -> LogStats {
    let logger = Logger::create(path, LoggerOptions::default()).expect("create log");
    logger
        .write_run_metadata(&RunMetadata {
            scenario: "station-keep".to_owned(),
            seed: 42,
            project_version: "0.1.0".to_owned(),
            robot: BTreeMap::from([("base.mass".to_owned(), "50 kg".to_owned())]),
        })
        .expect("metadata");
    logger
        .attach(0, "robot.toml", "application/toml", ROBOT_TOML.to_vec())
        .expect("attach robot");
    logger
        .attach(
            0,
            "station-keep.toml",
            "application/toml",
            SCENARIO_TOML.to_vec(),
        )
        .expect("attach scenario");
    let base = logger
        .register_telemetry(
            TelemetrySpec::new("/telemetry/base", "freeflyer.BaseTelemetry")
                .scalar("x_true", "m", "base x, plant truth")
                .scalar("x_est", "m", "base x, FSW estimate")
                .array("thrust", 8, "N", "thruster forces commanded"),
        )
        .expect("register base");
    let joints = logger
        .register_telemetry(
            TelemetrySpec::new("/telemetry/joints", "freeflyer.JointTelemetry")
                .array("q", 4, "rad", "joint angles")
                .enumeration("mode", &["SAFE", "HOLD", "TRACK"], "FSW mode"),
        )
        .expect("register joints");
    let severities = [
        Severity::Debug,
        Severity::Info,
        Severity::Warning,
        Severity::Error,
        Severity::Fatal,
    ];
    for k in 0..=300usize {
        let t = ns_from_secs(k as f64 * 0.01);
        let theta = k as f64 * 0.001;
        logger
            .log_transforms(
                t,
                vec![
                    FrameTransform::new("world", "table", 0.0, 0.0, 0.0),
                    FrameTransform::new("world", "base", 0.01 * k as f64, 0.0, theta),
                    FrameTransform::new("base", "arm0.link1", 0.25, 0.0, -theta),
                ],
            )
            .expect("tf");
        if k.is_multiple_of(10) {
            logger.log_scene(t, scene_at(k / 10)).expect("scene");
        }
        if k.is_multiple_of(60) && k / 60 < severities.len() {
            let severity = severities[k / 60];
            logger
                .log_event(t, LogEvent::new(severity, "fsw.fdir", format!("event {k}")))
                .expect("event");
        }
        if k.is_multiple_of(70) && k / 70 < CommandStage::ALL.len() {
            let stage = CommandStage::ALL[k / 70];
            logger
                .log_command(
                    t,
                    CommandRecord {
                        sequence: 7,
                        command: "GRASP".into(),
                        arguments: "arm=0".to_owned(),
                        stage,
                        reason: if stage == CommandStage::Rejected {
                            "gripper busy".to_owned()
                        } else {
                            String::new()
                        },
                    },
                )
                .expect("command");
        }
        let mut values = vec![0.01 * k as f64, 0.01 * k as f64 + 1e-4];
        values.extend((0..8).map(|j| if j == k % 8 { 1.0 } else { 0.0 }));
        logger.log_telemetry(t, &base, &values).expect("base");
        logger
            .log_telemetry(t, &joints, &[theta, -theta, 0.5, 0.25, (k % 3) as f64])
            .expect("joints");
    }
    logger.finish().expect("finish")
}

#[test]
fn log_with_every_channel_kind_reads_back() {
    let dir = scratch_dir("every-kind");
    let path = dir.join("run.mcap");
    let stats = write_full_log(&path);
    let bytes = read_file(&path);

    let total: usize = expected_counts().values().sum();
    assert_eq!(stats.messages, total as u64);
    assert_eq!(stats.dropped, 0);
    assert_eq!(stats.time_span_ns, Some((0, 3_000_000_000)));
    // 3 s of data at 1 s per chunk: at least three chunks, so the split policy works.
    assert!(stats.chunks >= 3, "chunks: {}", stats.chunks);

    // The summary is written and indexes the same channels and schemas.
    let summary = mcap::Summary::read(&bytes)
        .expect("summary readable")
        .expect("summary present");
    let channels: BTreeMap<String, (String, String, String)> = summary
        .channels
        .values()
        .map(|c| {
            let s = c.schema.as_ref().expect("schema");
            (
                c.topic.clone(),
                (
                    s.name.clone(),
                    s.encoding.clone(),
                    c.message_encoding.clone(),
                ),
            )
        })
        .collect();
    let want = |name: &str| (name.to_owned(), "jsonschema".to_owned(), "json".to_owned());
    let proto = |name: &str| {
        (
            name.to_owned(),
            "protobuf".to_owned(),
            "protobuf".to_owned(),
        )
    };
    assert_eq!(
        channels,
        BTreeMap::from([
            ("/tf".to_owned(), proto("foxglove.FrameTransforms")),
            ("/scene".to_owned(), proto("foxglove.SceneUpdate")),
            ("/events".to_owned(), proto("foxglove.Log")),
            ("/commands".to_owned(), want("freeflyer.CommandRecord")),
            (
                "/telemetry/base".to_owned(),
                want("freeflyer.BaseTelemetry")
            ),
            (
                "/telemetry/joints".to_owned(),
                want("freeflyer.JointTelemetry")
            ),
        ])
    );
    assert_eq!(summary.chunk_indexes.len() as u64, stats.chunks);

    // Every message decodes, validates against its own embedded schema (the well-known ones:
    // Foxglove's, checked against its SDK), and carries its log time in every timestamp field;
    // log times never go back in file order.
    let messages = read_messages(&bytes);
    let mut counts: BTreeMap<&str, usize> = BTreeMap::new();
    let mut last = 0;
    let mut sequences: BTreeMap<String, u32> = BTreeMap::new();
    for m in &messages {
        let stamps = if m.message_encoding == "protobuf" {
            well_known_timestamps(m)
        } else {
            validate(&m.json, &m.schema, &m.topic).map(|()| timestamps_ns(&m.json))
        }
        .unwrap_or_else(|e| panic!("{} at {}: {e}", m.topic, m.log_time));
        assert!(!stamps.is_empty(), "{} has no timestamp", m.topic);
        assert!(
            stamps.iter().all(|&t| t == m.log_time),
            "{}: {stamps:?} != {}",
            m.topic,
            m.log_time
        );
        assert_eq!(m.publish_time, m.log_time);
        assert!(m.log_time >= last, "log time went back at {}", m.log_time);
        last = m.log_time;
        let seq = sequences.entry(m.topic.clone()).or_insert(0);
        assert_eq!(m.sequence, *seq + 1, "{} sequence", m.topic);
        *seq = m.sequence;
        let topic = expected_counts()
            .keys()
            .find(|t| **t == m.topic)
            .copied()
            .unwrap_or_else(|| panic!("unexpected topic {}", m.topic));
        *counts.entry(topic).or_insert(0) += 1;
    }
    assert_eq!(counts, expected_counts());

    // Metadata: the run record and the logger's own counts.
    let metadata: BTreeMap<String, BTreeMap<String, String>> = summary
        .metadata_indexes
        .iter()
        .map(|idx| {
            let m = mcap::read::metadata(&bytes, idx).expect("metadata record");
            (m.name, m.metadata)
        })
        .collect();
    let run = &metadata[RunMetadata::RECORD_NAME];
    assert_eq!(run["scenario"], "station-keep");
    assert_eq!(run["seed"], "42");
    assert_eq!(run["project_version"], "0.1.0");
    assert_eq!(run["robot.base.mass"], "50 kg");
    let logger = &metadata[tools::LOGGER_METADATA];
    assert_eq!(logger["dropped_messages"], "0");
    assert_eq!(logger["messages"], total.to_string());

    // Attachments, byte for byte.
    let attachments: BTreeMap<String, (String, Vec<u8>)> = summary
        .attachment_indexes
        .iter()
        .map(|idx| {
            let a = mcap::read::attachment(&bytes, idx).expect("attachment");
            (a.name, (a.media_type, a.data.into_owned()))
        })
        .collect();
    assert_eq!(
        attachments,
        BTreeMap::from([
            (
                "robot.toml".to_owned(),
                ("application/toml".to_owned(), ROBOT_TOML.to_vec())
            ),
            (
                "station-keep.toml".to_owned(),
                ("application/toml".to_owned(), SCENARIO_TOML.to_vec())
            ),
        ])
    );
}

#[test]
fn same_input_gives_identical_file() {
    let dir = scratch_dir("deterministic");
    write_full_log(&dir.join("a.mcap"));
    write_full_log(&dir.join("b.mcap"));
    assert!(read_file(&dir.join("a.mcap")) == read_file(&dir.join("b.mcap")));
}

#[test]
fn well_known_channels_carry_the_sdk_schemas() {
    let dir = scratch_dir("sdk-schemas");
    let path = dir.join("sdk.mcap");
    write_full_log(&path);
    let summary = mcap::Summary::read(&read_file(&path))
        .expect("summary")
        .expect("present");
    let by_topic = |topic: &str| {
        let c = summary
            .channels
            .values()
            .find(|c| c.topic == topic)
            .unwrap_or_else(|| panic!("no {topic}"));
        let s = c.schema.as_ref().expect("schema");
        (s.name.clone(), s.encoding.clone(), s.data.to_vec())
    };
    for (topic, sdk) in [
        ("/tf", schema::frame_transforms()),
        ("/scene", schema::scene_update()),
        ("/events", schema::log()),
    ] {
        assert_eq!(
            by_topic(topic),
            (sdk.name, sdk.encoding, sdk.data),
            "{topic}"
        );
    }
    // The drift that moved to the SDK: SceneUpdate's full descriptor names every primitive.
    let scene = schema::scene_update();
    for name in ["TriangleListPrimitive", "ModelPrimitive", "TextPrimitive"] {
        let found = scene.data.windows(name.len()).any(|w| w == name.as_bytes());
        assert!(found, "{name} missing from the SceneUpdate descriptor");
    }
}

#[test]
fn the_sdk_check_catches_a_foreign_message() {
    // The check in the other tests must be able to fail: wrong bytes, a wrong schema, or
    // bytes the schema does not declare.
    let dir = scratch_dir("sdk-check");
    let path = dir.join("check.mcap");
    write_full_log(&path);
    let msgs = read_messages(&read_file(&path));
    let tf = msgs
        .iter()
        .find(|m| m.topic == "/tf")
        .expect("a /tf message");
    decode_as::<FrameTransforms>(tf).expect("a good one passes");
    assert!(decode_as::<FoxgloveSceneUpdate>(tf).is_err(), "wrong type");
    let mut garbage = tf.clone();
    garbage.data = vec![0xff; 7];
    assert!(decode_as::<FrameTransforms>(&garbage).is_err(), "garbage");
    let mut extra = tf.clone();
    // Field 15, varint 1: not in FrameTransforms.
    extra.data.extend_from_slice(&[0x78, 0x01]);
    assert!(
        decode_as::<FrameTransforms>(&extra).is_err(),
        "unknown field"
    );
    let mut schema = tf.clone();
    schema.schema_data.push(0);
    assert!(
        decode_as::<FrameTransforms>(&schema).is_err(),
        "schema bytes"
    );
}

fn raw_on(path: &Path, topic: &str) -> Vec<common::ReadMessage> {
    read_messages(&read_file(path))
        .into_iter()
        .filter(|m| m.topic == topic)
        .collect()
}

fn messages_on(path: &Path, topic: &str) -> Vec<Value> {
    raw_on(path, topic).into_iter().map(|m| m.json).collect()
}

#[test]
fn transforms_carry_the_planar_pose() {
    let dir = scratch_dir("tf");
    let path = dir.join("tf.mcap");
    let logger = Logger::create(&path, LoggerOptions::default()).expect("create");
    let theta = 1.0_f64;
    logger
        .log_transforms(
            1_500_000_000,
            vec![FrameTransform::new("world", "base", 1.25, -0.5, theta)],
        )
        .expect("tf");
    logger.finish().expect("finish");
    let msgs = raw_on(&path, "/tf");
    let tfs = decode_as::<FrameTransforms>(&msgs[0]).expect("FrameTransforms");
    let tf = &tfs.transforms[0];
    assert_eq!(tf.parent_frame_id, "world");
    assert_eq!(tf.child_frame_id, "base");
    let stamp = tf.timestamp.expect("timestamp");
    assert_eq!((stamp.sec(), stamp.nsec()), (1, 500_000_000));
    let p = tf.translation.expect("translation");
    assert_eq!((p.x, p.y, p.z), (1.25, -0.5, 0.0));
    let q = tf.rotation.expect("rotation");
    assert!((q.z - (theta / 2.0).sin()).abs() < 1e-15);
    assert!((q.w - (theta / 2.0).cos()).abs() < 1e-15);
    assert_eq!(q.x, 0.0);
}

#[test]
fn scene_primitives_become_foxglove_primitives() {
    let dir = scratch_dir("scene");
    let path = dir.join("scene.mcap");
    let logger = Logger::create(&path, LoggerOptions::default()).expect("create");
    logger.log_scene(0, scene_at(1)).expect("scene");
    logger.log_scene(1, scene_at(30)).expect("scene");
    logger.finish().expect("finish");
    let msgs: Vec<FoxgloveSceneUpdate> = raw_on(&path, "/scene")
        .iter()
        .map(|m| decode_as(m).expect("SceneUpdate"))
        .collect();
    let entities = &msgs[0].entities;
    let ids: Vec<&str> = entities.iter().map(|e| e.id.as_str()).collect();
    assert_eq!(ids, ["table", "base", "arm0.gripper", "desired.tip0"]);

    let table = &entities[0].cubes[0];
    let size = table.size.expect("size");
    assert_eq!((size.x, size.y), (3.658, 2.743));
    let z =
        |pose: &Option<foxglove::schemas::Pose>| pose.and_then(|p| p.position).expect("position").z;
    assert!((z(&table.pose) + 0.01).abs() < 1e-12);

    let base = &entities[1];
    assert_eq!(base.frame_id, "base");
    assert!(base.frame_locked);
    let disk = &base.cylinders[0];
    let size = disk.size.expect("size");
    assert_eq!((size.x, size.z), (0.5, 0.65));
    assert_eq!(z(&disk.pose), 0.325);
    let plume = &base.arrows[0];
    let length = plume.shaft_length + plume.head_length;
    assert!((length - 0.3 * 0.1).abs() < 1e-12, "plume length {length}");
    assert_eq!(base.texts[0].text, "STATION_KEEP");

    let gripper = &entities[2];
    assert_eq!(gripper.cylinders[0].color.expect("color").r, Rgba::RED.r);
    assert_eq!(gripper.metadata[0].key, "state");
    assert_eq!(gripper.metadata[0].value, "engaged");

    let path_line = &entities[3].lines[0];
    assert_eq!(
        path_line.r#type,
        line_primitive::Type::LineStrip as i32,
        "open polyline"
    );
    assert_eq!(path_line.points.len(), 3);
    assert_eq!(path_line.points[1].z, 0.01);

    let later = &msgs[1];
    assert_eq!(
        later.entities[3].lines[0].r#type,
        line_primitive::Type::LineLoop as i32,
        "closed polyline"
    );
    assert_eq!(later.deletions[0].id, "desired.tip0");
    assert_eq!(later.deletions[0].r#type, 0, "MATCHING_ID");
}

tools::telemetry_channel! {
    /// A channel with every field kind, a const size among them.
    struct Probe<const N: usize> = ("/telemetry/probe", "freeflyer.Probe") {
        /// an array
        pair: array[N], "m";
        /// a scalar
        speed: scalar, "m/s";
        /// an enumeration
        mode: enumeration[&["SAFE", "HOLD", "TRACK"]], "";
    }
}

/// A typed sample's fields, filled by name, land under their names with their declarations.
#[test]
fn typed_samples_land_in_their_fields() {
    let dir = scratch_dir("typed");
    let path = dir.join("typed.mcap");
    let logger = Logger::create(&path, LoggerOptions::default()).expect("create");
    let channel = logger.register_channel::<Probe<2>>().expect("register");
    assert_eq!(channel.untyped().sample_len(), 4);
    let sample = Probe::<2> {
        mode: 2,
        speed: -0.5,
        pair: [3.0, 4.0],
    };
    logger.log_sample(10, &channel, &sample).expect("sample");
    logger
        .log_sample(20, &channel, &Probe::default())
        .expect("sample");
    logger.finish().expect("finish");
    let msgs = messages_on(&path, "/telemetry/probe");
    assert_eq!(msgs.len(), 2);
    assert_eq!(msgs[0]["pair"], serde_json::json!([3.0, 4.0]));
    assert_eq!(msgs[0]["speed"], -0.5);
    assert_eq!(
        (msgs[0]["mode"].clone(), msgs[0]["mode_name"].clone()),
        (2.into(), "TRACK".into())
    );
    assert_eq!(msgs[1]["pair"], serde_json::json!([0.0, 0.0]));
    let schema = read_messages(&read_file(&path))
        .into_iter()
        .find(|m| m.topic == "/telemetry/probe")
        .expect("message")
        .schema;
    assert_eq!(schema["title"], "freeflyer.Probe");
    assert_eq!(
        schema["properties"]["speed"]["description"],
        "a scalar [m/s]"
    );
}

#[test]
fn telemetry_values_land_in_named_fields() {
    let dir = scratch_dir("telemetry");
    let path = dir.join("telemetry.mcap");
    let logger = Logger::create(&path, LoggerOptions::default()).expect("create");
    let channel = logger
        .register_telemetry(
            TelemetrySpec::new("/telemetry/momentum", "freeflyer.Momentum")
                .array("linear", 2, "kg·m/s", "linear momentum")
                .scalar("angular", "kg·m²/s", "central angular momentum")
                .enumeration("mode", &["SAFE", "HOLD"], "FSW mode"),
        )
        .expect("register");
    assert_eq!(channel.sample_len(), 4);
    logger
        .log_telemetry(10, &channel, &[1.5, -2.0, 0.25, 1.0])
        .expect("sample");
    logger
        .log_telemetry(20, &channel, &[f64::NAN, 0.0, f64::INFINITY, 7.0])
        .expect("sample");
    logger.finish().expect("finish");
    let msgs = messages_on(&path, "/telemetry/momentum");
    assert_eq!(msgs.len(), 2);
    assert_eq!(msgs[0]["linear"], serde_json::json!([1.5, -2.0]));
    assert_eq!(msgs[0]["angular"], 0.25);
    assert_eq!(msgs[0]["mode"], 1);
    assert_eq!(msgs[0]["mode_name"], "HOLD");
    // Non-finite numbers and unknown codes are written as null: a gap, not a wrong value.
    assert_eq!(msgs[1]["linear"][0], Value::Null);
    assert_eq!(msgs[1]["angular"], Value::Null);
    assert_eq!(msgs[1]["mode"], Value::Null);
    assert_eq!(msgs[1]["mode_name"], Value::Null);

    let schema = read_messages(&read_file(&path))
        .into_iter()
        .find(|m| m.topic == "/telemetry/momentum")
        .expect("message")
        .schema;
    assert_eq!(schema["title"], "freeflyer.Momentum");
    assert_eq!(
        schema["properties"]["angular"]["description"],
        "central angular momentum [kg·m²/s]"
    );
    assert_eq!(schema["properties"]["linear"]["maxItems"], 2);
    validate(&msgs[0], &schema, "sample").expect("valid sample");
}

#[test]
fn validator_rejects_what_the_schema_forbids() {
    // The schema checks in the other tests must be able to fail.
    let schema = schema::command_record();
    let good = serde_json::json!({
        "timestamp": {"sec": 1, "nsec": 2}, "sequence": 3, "command": "NOOP",
        "arguments": "", "stage": 1, "stage_name": "ACCEPTED", "reason": ""
    });
    validate(&good, &schema, "command").expect("good command");
    let mut bad_stage = good.clone();
    bad_stage["stage"] = Value::from(9);
    assert!(validate(&bad_stage, &schema, "command").is_err());
    let mut missing = good.clone();
    missing.as_object_mut().unwrap().remove("reason");
    assert!(validate(&missing, &schema, "command").is_err());
    let mut extra = good.clone();
    extra["severity"] = Value::from(2);
    assert!(validate(&extra, &schema, "command").is_err());
    let mut bad_nsec = good;
    bad_nsec["timestamp"]["nsec"] = Value::from(1_000_000_000u64);
    assert!(validate(&bad_nsec, &schema, "command").is_err());
}

#[test]
fn misuse_is_refused_with_a_reason() {
    let dir = scratch_dir("misuse");
    let path = dir.join("misuse.mcap");
    let logger = Logger::create(&path, LoggerOptions::default()).expect("create");
    let channel = logger
        .register_telemetry(TelemetrySpec::new("/telemetry/a", "A").scalar("x", "m", "x"))
        .expect("register");
    assert!(matches!(
        logger.log_telemetry(0, &channel, &[1.0, 2.0]),
        Err(LogError::SampleLength {
            expected: 1,
            got: 2,
            ..
        })
    ));
    assert!(matches!(
        logger.register_telemetry(TelemetrySpec::new("/telemetry/a", "A2")),
        Err(LogError::DuplicateTopic(_))
    ));
    assert!(matches!(
        logger.register_telemetry(TelemetrySpec::new("/tf", "B")),
        Err(LogError::DuplicateTopic(_))
    ));
    assert!(matches!(
        logger.register_telemetry(
            TelemetrySpec::new("/telemetry/b", "B")
                .scalar("x", "", "")
                .scalar("x", "", "")
        ),
        Err(LogError::Spec { .. })
    ));
    assert!(matches!(
        logger.register_telemetry(TelemetrySpec::new("/telemetry/c", "C").scalar("a.b", "", "")),
        Err(LogError::Spec { .. })
    ));
    let missing = dir.join("no-such-robot.toml");
    let err = logger
        .attach_file(0, &missing, "application/toml")
        .expect_err("missing file");
    assert!(err.to_string().contains("no-such-robot.toml"), "{err}");

    let first = logger.finish().expect("finish");
    // Idempotent: the second call reports the same, and logging afterwards is refused.
    assert_eq!(logger.finish().expect("finish again"), first);
    assert!(matches!(
        logger.log_event(0, LogEvent::new(Severity::Info, "x", "late")),
        Err(LogError::Finished)
    ));
}

#[test]
fn create_errors_name_the_path() {
    let dir = scratch_dir("create-error");
    let path = dir.join("missing-dir").join("run.mcap");
    let err = Logger::create(&path, LoggerOptions::default()).expect_err("no such directory");
    assert!(matches!(err, LogError::Create { .. }));
    assert!(err.to_string().contains("missing-dir"), "{err}");
}

#[cfg(unix)]
#[test]
fn a_target_that_is_not_a_regular_file_is_refused() {
    use std::os::unix::fs::FileTypeExt;
    // The finished log is renamed onto its target: a device or a pipe must never be replaced.
    let dir = scratch_dir("special-target");
    let fifo = dir.join("pipe");
    let made = std::process::Command::new("mkfifo")
        .arg(&fifo)
        .status()
        .expect("mkfifo");
    assert!(made.success());
    let err = Logger::create(&fifo, LoggerOptions::default()).expect_err("a pipe");
    assert!(matches!(err, LogError::Create { .. }), "{err:?}");
    assert!(err.to_string().contains("not a regular file"), "{err}");
    let kind = std::fs::metadata(&fifo).expect("pipe").file_type();
    assert!(kind.is_fifo(), "the pipe is untouched");
    let err = Logger::create(&*dir, LoggerOptions::default()).expect_err("a directory");
    assert!(err.to_string().contains("not a regular file"), "{err}");
    let left = std::fs::read_dir(&*dir).expect("dir").count();
    assert_eq!(left, 1, "no partial file made");
}

#[test]
fn dropping_the_logger_finishes_the_file() {
    let dir = scratch_dir("drop");
    let path = dir.join("drop.mcap");
    {
        let logger = Logger::create(&path, LoggerOptions::default()).expect("create");
        logger
            .log_event(
                5,
                LogEvent::new(Severity::Error, "scenario", "criterion failed"),
            )
            .expect("event");
        // Dropped here, as on an early return or an unwind.
    }
    let bytes = read_file(&path);
    let summary = mcap::Summary::read(&bytes)
        .expect("summary")
        .expect("present");
    assert_eq!(summary.stats.expect("stats").message_count, 1);
    let set: BTreeSet<String> = read_messages(&bytes).into_iter().map(|m| m.topic).collect();
    assert_eq!(set, BTreeSet::from(["/events".to_owned()]));
}
