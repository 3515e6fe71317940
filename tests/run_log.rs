//! The MCAP a run writes, read back: channels and schemas (the well-known ones Foxglove's own,
//! from its SDK), decodable messages, transforms for every scene entity's frame, a time span
//! covering the run, metadata and attachments, and the same messages from the same seed.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

use foxglove::Encode;
use foxglove::schemas::{FrameTransforms, Log, SceneUpdate, Timestamp};
use freeflyer::logging::{RunLog, TOPIC_HOST_TIMING};
use freeflyer::run::{Run, RunOptions};
use freeflyer::scenario::ScenarioFile;
use plant::RobotSpec;
use serde_json::Value;

/// A scratch file under the target directory, removed on drop.
struct Scratch(PathBuf);

impl Drop for Scratch {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.0);
    }
}

fn scratch(name: &str) -> Scratch {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR"));
    let _ = std::fs::create_dir_all(&dir);
    Scratch(dir.join(format!("{name}-{}.mcap", std::process::id())))
}

/// Flies `scenario` for `duration` s with a log at `path`; returns the simulated end (s).
fn fly_logged(scenario: &str, duration: f64, seed: u64, path: &Path) -> f64 {
    let spec = RobotSpec::from_toml_str(plant::ROBOT_TOML, "robot.toml").unwrap();
    let file = ScenarioFile::builtin(scenario).unwrap().unwrap();
    let log = RunLog::create(path, &file, &spec, plant::ROBOT_TOML, seed, true).unwrap();
    let mut run = Run::new(
        file,
        &spec,
        &RunOptions {
            seed,
            duration: Some(duration),
        },
    )
    .unwrap();
    run.attach_log(log);
    run.run_to_end();
    let report = run.report(false);
    let log = run.take_log().unwrap();
    log.verdict(&report);
    let stats = log.finish().unwrap();
    assert_eq!(stats.dropped, 0);
    report.simulated
}

struct Msg {
    topic: String,
    schema_name: String,
    schema_encoding: String,
    schema: Vec<u8>,
    message_encoding: String,
    log_time: u64,
    data: Vec<u8>,
}

/// The message as the SDK's `T`, once it is checked to validate against Foxglove's official
/// schema: the schema written in the file is the SDK's (name, encoding, descriptor bytes), and
/// the message decodes as `T` and encodes back to its own bytes (nothing the schema lacks).
fn decode<T: Encode + prost::Message + Default>(m: &Msg) -> T {
    let at = format!("{} at {} ns", m.topic, m.log_time);
    let sdk = T::get_schema().expect("the SDK type has a schema");
    assert_eq!(
        (&m.schema_name, &m.schema_encoding, &m.message_encoding),
        (&sdk.name, &sdk.encoding, &T::get_message_encoding()),
        "{at}"
    );
    assert!(
        m.schema == *sdk.data,
        "{at}: schema bytes are not the SDK's"
    );
    let msg = T::decode(m.data.as_slice()).unwrap_or_else(|e| panic!("{at}: {e}"));
    assert!(
        msg.encode_to_vec() == m.data,
        "{at}: bytes beyond the schema"
    );
    msg
}

fn ns(t: &Option<Timestamp>) -> u64 {
    t.expect("timestamp").total_nanos()
}

fn read(path: &Path) -> Vec<Msg> {
    let bytes = std::fs::read(path).unwrap();
    mcap::MessageStream::new(&bytes)
        .unwrap()
        .map(|m| {
            let m = m.unwrap();
            let schema = m
                .channel
                .schema
                .as_ref()
                .expect("every channel has a schema");
            Msg {
                topic: m.channel.topic.clone(),
                schema_name: schema.name.clone(),
                schema_encoding: schema.encoding.clone(),
                schema: schema.data.to_vec(),
                message_encoding: m.channel.message_encoding.clone(),
                log_time: m.log_time,
                data: m.data.to_vec(),
            }
        })
        .collect()
}

fn timestamp_ns(v: &Value) -> u64 {
    v["sec"].as_u64().unwrap() * 1_000_000_000 + v["nsec"].as_u64().unwrap()
}

#[test]
fn the_log_reads_back_complete() {
    let file = scratch("station-keep-log");
    let duration = 2.0;
    let end = fly_logged("station-keep", duration, 7, &file.0);
    let msgs = read(&file.0);
    assert!(!msgs.is_empty());

    // Channels and schemas.
    let topics: BTreeMap<&str, (&str, &str)> = msgs
        .iter()
        .map(|m| {
            (
                m.topic.as_str(),
                (m.schema_name.as_str(), m.schema_encoding.as_str()),
            )
        })
        .collect();
    for (topic, schema) in [
        ("/tf", "foxglove.FrameTransforms"),
        ("/scene", "foxglove.SceneUpdate"),
        ("/events", "foxglove.Log"),
    ] {
        let got = topics
            .get(topic)
            .unwrap_or_else(|| panic!("no messages on {topic}"));
        assert_eq!(*got, (schema, "protobuf"), "{topic}");
    }
    for (topic, schema) in [
        ("/commands", "freeflyer.CommandRecord"),
        ("/telemetry/base", "freeflyer.BaseState"),
        ("/telemetry/joints", "freeflyer.Joints"),
        ("/telemetry/tracking", "freeflyer.Tracking"),
        ("/telemetry/momentum", "freeflyer.Momentum"),
        ("/telemetry/thrusters", "freeflyer.Thrusters"),
        ("/telemetry/resources", "freeflyer.Resources"),
        ("/telemetry/mode", "freeflyer.Mode"),
        ("/telemetry/timing", "freeflyer.RateGroups"),
        (TOPIC_HOST_TIMING, "freeflyer.HostTiming"),
    ] {
        let got = topics
            .get(topic)
            .unwrap_or_else(|| panic!("no messages on {topic}"));
        assert_eq!(got.0, schema, "{topic}");
        assert_eq!(got.1, "jsonschema", "{topic}");
    }

    // Every message decodes; its timestamp is its log time; transforms cover the scene.
    let mut frames: BTreeSet<String> = BTreeSet::from(["world".to_string()]);
    let mut scene_frames: BTreeSet<String> = BTreeSet::new();
    let mut entity_ids: BTreeSet<String> = BTreeSet::new();
    let mut commands = Vec::new();
    let mut events = Vec::new();
    let mut well_known = 0;
    for m in &msgs {
        match m.topic.as_str() {
            "/tf" => {
                for tf in decode::<FrameTransforms>(m).transforms {
                    assert_eq!(ns(&tf.timestamp), m.log_time);
                    assert!(frames.contains(&tf.parent_frame_id), "parent before child");
                    frames.insert(tf.child_frame_id);
                }
                well_known += 1;
            }
            "/scene" => {
                let update = decode::<SceneUpdate>(m);
                for d in &update.deletions {
                    assert_eq!(ns(&d.timestamp), m.log_time);
                }
                for e in update.entities {
                    assert_eq!(ns(&e.timestamp), m.log_time);
                    scene_frames.insert(e.frame_id);
                    entity_ids.insert(e.id);
                }
                well_known += 1;
            }
            "/events" => {
                let event = decode::<Log>(m);
                assert_eq!(ns(&event.timestamp), m.log_time);
                events.push(event.message);
                well_known += 1;
            }
            _ => {
                let v: Value = serde_json::from_slice(&m.data)
                    .unwrap_or_else(|e| panic!("{} at {}: {e}", m.topic, m.log_time));
                assert_eq!(timestamp_ns(&v["timestamp"]), m.log_time, "{}", m.topic);
                if m.topic == "/commands" {
                    commands.push(v);
                }
            }
        }
    }
    // 2 s of /tf and /scene at 50 Hz, and the events: every one of them was checked.
    assert!(well_known > 200, "{well_known} well-known messages");
    for f in &scene_frames {
        assert!(frames.contains(f), "scene frame {f} has no transform");
    }
    for id in [
        "table",
        "base",
        "base_estimate",
        "arm0.link0",
        "arm1.link1",
        "gripper0",
        "gripper1",
        "thrusters",
        "tip_paths",
    ] {
        assert!(entity_ids.contains(id), "no scene entity {id}");
    }
    // Commands: each issued one acknowledged.
    let stage = |s: &str| {
        commands
            .iter()
            .filter(|c| c["stage_name"].as_str() == Some(s))
            .count()
    };
    assert_eq!(stage("ISSUED"), 3, "{commands:?}");
    assert_eq!(stage("ACCEPTED"), 3, "{commands:?}");
    assert!(
        events
            .iter()
            .any(|e| e.contains("mode_changed: from idle to station_keep")),
        "{events:?}"
    );
    assert!(events.iter().any(|e| e.contains("scenario station-keep")));

    // The time span covers the run; the telemetry is at its rate.
    let first = msgs.iter().map(|m| m.log_time).min().unwrap();
    let last = msgs.iter().map(|m| m.log_time).max().unwrap();
    assert!(first <= 1_000_000, "first message at {first} ns");
    assert!(
        last as f64 * 1e-9 >= end - 0.011,
        "last message at {last} ns"
    );
    assert!((end - duration).abs() < 1e-3);
    let base = msgs.iter().filter(|m| m.topic == "/telemetry/base").count();
    assert!((200..=202).contains(&base), "{base} base samples in 2 s");

    // Metadata and attachments.
    let bytes = std::fs::read(&file.0).unwrap();
    let summary = mcap::Summary::read(&bytes).unwrap().expect("summary");
    let names: BTreeSet<String> = summary
        .attachment_indexes
        .iter()
        .map(|a| a.name.clone())
        .collect();
    assert!(
        names.contains("robot.toml") && names.contains("station-keep.toml"),
        "{names:?}"
    );
    let meta: BTreeSet<String> = summary
        .metadata_indexes
        .iter()
        .map(|m| m.name.clone())
        .collect();
    assert!(
        meta.contains("freeflyer.run") && meta.contains("freeflyer.scenario"),
        "{meta:?}"
    );
}

#[test]
fn the_same_seed_gives_the_same_messages() {
    let a = scratch("determinism-a");
    let b = scratch("determinism-b");
    fly_logged("station-keep", 1.5, 3, &a.0);
    fly_logged("station-keep", 1.5, 3, &b.0);
    // The host's wall-clock timing is the one thing allowed to differ.
    let keep = |m: &Msg| m.topic != TOPIC_HOST_TIMING;
    let ma: Vec<Msg> = read(&a.0).into_iter().filter(keep).collect();
    let mb: Vec<Msg> = read(&b.0).into_iter().filter(keep).collect();
    assert_eq!(ma.len(), mb.len());
    for (x, y) in ma.iter().zip(&mb) {
        assert_eq!(x.topic, y.topic);
        assert_eq!(x.log_time, y.log_time);
        assert!(x.data == y.data, "{} at {} ns differs", x.topic, x.log_time);
    }
    // A different seed changes the noise, so the run.
    let c = scratch("determinism-c");
    fly_logged("station-keep", 1.5, 4, &c.0);
    let mc: Vec<Msg> = read(&c.0).into_iter().filter(keep).collect();
    assert!(
        ma.iter().zip(&mc).any(|(x, y)| x.data != y.data),
        "seed had no effect"
    );
}
