//! What a viewer (Foxglove, Lichtblick) relies on in a log, over every shipped scenario's log, a
//! recovered one and a campaign one, read with the `mcap` crate's readers (not the logger):
//!
//! - no chunk without a message and no chunk index at time 0: a viewer starts the file at the
//!   smallest chunk start, and a message-less chunk's index says 0 (1970);
//! - the statistics' start and end are the first and last message's log time;
//! - every channel's log time is monotonic in file order;
//! - every message of a transforms topic holds every frame of that topic (a seek replays the
//!   last message of each topic, so each must be complete), and every scene entity's frame is
//!   one of them;
//! - every topic at or under 50 Hz as the viewer counts it: messages less one over their span;
//! - every topic the shipped layout shows is in the log, and every field it plots is in its
//!   channel's schema.
//! - heartbeats on `/events/heartbeat`, none on `/events`; each `/events/history` message the
//!   latest 16 of `/events` so far, newest first (what a seek shows); the mode panel's field a
//!   named enumeration (the viewer labels each value with its name, one colour per value).
//!
//! Generic over channels: a channel added later is held to the same.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

use foxglove::schemas::{FrameTransforms, Log, SceneUpdate};
use freeflyer::logging::RunLog;
use freeflyer::run::{Run, RunOptions};
use freeflyer::scenario::{BUILTIN, ScenarioFile};
use plant::RobotSpec;
use prost::Message;
use serde_json::Value;

/// The viewer's limit is 60 Hz; the README promises 50.
const MAX_HZ: f64 = 50.0;

struct Dir(PathBuf);

impl Drop for Dir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

fn dir(name: &str) -> Dir {
    let d = PathBuf::from(env!("CARGO_TARGET_TMPDIR"))
        .join(format!("viewer-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    Dir(d)
}

/// Flies shipped scenario `name` to its end with a log at `path`, verdicts included.
fn fly_logged(name: &str, path: &Path) {
    let spec = RobotSpec::from_toml_str(plant::ROBOT_TOML, "robot.toml").unwrap();
    let file = ScenarioFile::builtin(name).unwrap().unwrap();
    let log = RunLog::create(path, &file, &spec, plant::ROBOT_TOML, 1, true).unwrap();
    let mut run = Run::new(
        file,
        &spec,
        &RunOptions {
            seed: 1,
            duration: None,
        },
    )
    .unwrap();
    run.attach_log(log);
    run.run_to_end();
    let report = run.report(false);
    let log = run.take_log().unwrap();
    log.verdict(&report);
    log.finish().unwrap();
}

/// What the layout shows: topics, and (topic, field) of each plotted path.
fn layout_references() -> (BTreeSet<String>, BTreeSet<(String, String)>) {
    let layout: Value =
        serde_json::from_str(include_str!("../assets/foxglove/layout.json")).unwrap();
    let mut topics = BTreeSet::new();
    let mut fields = BTreeSet::new();
    for config in layout["configById"].as_object().unwrap().values() {
        for path in config["paths"].as_array().into_iter().flatten() {
            let value = path["value"].as_str().unwrap();
            let slash = value.rfind('/').unwrap();
            let dot = slash + value[slash..].find('.').unwrap();
            let field = &value[dot + 1..];
            // `tip_error[0]` is field `tip_error`; a filter `{…}` or a nested path is not used.
            let field = field.split(['[', '.']).next().unwrap();
            topics.insert(value[..dot].to_owned());
            fields.insert((value[..dot].to_owned(), field.to_owned()));
        }
        if let Some(t) = config["topicToRender"].as_str() {
            topics.insert(t.to_owned());
        }
        // A table's rows: `/events/history.events`.
        if let Some(value) = config["topicPath"].as_str() {
            let slash = value.rfind('/').unwrap();
            let dot = slash + value[slash..].find('.').unwrap();
            topics.insert(value[..dot].to_owned());
            fields.insert((value[..dot].to_owned(), value[dot + 1..].to_owned()));
        }
        for (t, shown) in config["topics"].as_object().into_iter().flatten() {
            if shown["visible"] == Value::Bool(true) {
                topics.insert(t.clone());
            }
        }
    }
    (topics, fields)
}

/// The (topic, field) of each state-transitions panel's path.
fn state_transitions() -> Vec<(String, String)> {
    let layout: Value =
        serde_json::from_str(include_str!("../assets/foxglove/layout.json")).unwrap();
    let mut out = Vec::new();
    for (id, config) in layout["configById"].as_object().unwrap() {
        if !id.starts_with("StateTransitions!") {
            continue;
        }
        for path in config["paths"].as_array().into_iter().flatten() {
            let (topic, field) = path["value"].as_str().unwrap().split_once('.').unwrap();
            out.push((topic.to_owned(), field.to_owned()));
        }
    }
    assert!(!out.is_empty(), "the layout has a mode panel");
    out
}

/// Checks the log at `path` for what viewers rely on; `what` names it in failures. Returns the
/// number of messages.
fn check(path: &Path, what: &str) -> usize {
    let bytes = std::fs::read(path).unwrap();
    let summary = mcap::Summary::read(&bytes)
        .unwrap()
        .unwrap_or_else(|| panic!("{what}: no summary"));
    let stats = summary.stats.clone().expect("statistics");

    // Chunks: each holds a message, and its index its messages' first and last log time.
    assert!(!summary.chunk_indexes.is_empty(), "{what}: no chunk");
    for c in &summary.chunk_indexes {
        let times: Vec<u64> = summary
            .stream_chunk(&bytes, c)
            .unwrap()
            .map(|m| m.unwrap().log_time)
            .collect();
        let at = format!("{what}: chunk at byte {}", c.chunk_start_offset);
        assert!(!times.is_empty(), "{at} holds no message");
        assert_ne!(c.message_start_time, 0, "{at} starts at time 0");
        assert_eq!(
            (c.message_start_time, c.message_end_time),
            (*times.iter().min().unwrap(), *times.iter().max().unwrap()),
            "{at}"
        );
    }

    // Messages in file order.
    let mut per_channel: BTreeMap<String, Vec<u64>> = BTreeMap::new();
    let mut frames_of: BTreeMap<String, Vec<BTreeSet<String>>> = BTreeMap::new();
    let mut entity_frames = BTreeSet::new();
    let mut schemas: BTreeMap<String, Value> = BTreeMap::new();
    let (mut first, mut last, mut count) = (u64::MAX, 0, 0usize);
    // `/events` so far, and the histories checked against it.
    let (mut events, mut histories, mut heartbeats) = (Vec::<String>::new(), 0usize, 0usize);
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        let topic = m.channel.topic.clone();
        match topic.as_str() {
            "/events" => {
                let e = Log::decode(&m.data[..]).unwrap();
                assert!(
                    !e.message.starts_with("heartbeat"),
                    "{what}: a heartbeat on /events: {}",
                    e.message
                );
                events.push(e.message);
            }
            "/events/heartbeat" => {
                let e = Log::decode(&m.data[..]).unwrap();
                assert!(e.message.starts_with("heartbeat"), "{what}: {}", e.message);
                heartbeats += 1;
            }
            // What a seek shows: the latest events before it, as `/events` had them.
            "/events/history" => {
                let h: Value = serde_json::from_slice(&m.data).unwrap();
                let rows: Vec<&str> = h["events"]
                    .as_array()
                    .unwrap()
                    .iter()
                    .map(|r| r["message"].as_str().unwrap())
                    .collect();
                // Newest first.
                let latest: Vec<&str> = events[events.len().saturating_sub(16)..]
                    .iter()
                    .rev()
                    .map(String::as_str)
                    .collect();
                assert_eq!(rows, latest, "{what}: /events/history at {} ns", m.log_time);
                // A table prints the number as it is: at most six decimals (µs), not the
                // 12.556000000000001 of a tick count times the period.
                for r in h["events"].as_array().unwrap() {
                    let t = r["time"].to_string();
                    let decimals = t.split_once('.').map_or(0, |(_, d)| d.len());
                    assert!(decimals <= 6, "{what}: /events/history row time {t}");
                }
                histories += 1;
            }
            _ => {}
        }
        first = first.min(m.log_time);
        last = last.max(m.log_time);
        count += 1;
        let times = per_channel.entry(topic.clone()).or_default();
        if let Some(&before) = times.last() {
            assert!(
                m.log_time >= before,
                "{what}: {topic}'s log time goes back from {before} to {} ns",
                m.log_time
            );
        }
        times.push(m.log_time);
        let schema = m.channel.schema.as_ref().expect("schema");
        match schema.name.as_str() {
            "foxglove.FrameTransforms" => {
                let tf = FrameTransforms::decode(&m.data[..]).unwrap();
                let frames = tf
                    .transforms
                    .into_iter()
                    .map(|t| t.child_frame_id)
                    .collect();
                frames_of.entry(topic).or_default().push(frames);
            }
            "foxglove.SceneUpdate" => {
                let update = SceneUpdate::decode(&m.data[..]).unwrap();
                entity_frames.extend(update.entities.into_iter().map(|e| e.frame_id));
            }
            _ if schema.encoding == "jsonschema" => {
                schemas
                    .entry(topic)
                    .or_insert_with(|| serde_json::from_slice(&schema.data).unwrap());
            }
            _ => {}
        }
    }
    assert!(count > 0, "{what}: no message");
    assert_eq!(
        (stats.message_start_time, stats.message_end_time),
        (first, last),
        "{what}: statistics against the first and last message"
    );
    assert_eq!(stats.message_count, count as u64, "{what}: message count");

    // Transforms: every message of a topic holds all of that topic's frames.
    let mut frames = BTreeSet::from(["world".to_owned()]);
    for (topic, messages) in &frames_of {
        let all: BTreeSet<String> = messages.iter().flatten().cloned().collect();
        for (k, m) in messages.iter().enumerate() {
            assert_eq!(
                m,
                &all,
                "{what}: {topic} message {k} lacks {:?}",
                all.difference(m).collect::<Vec<_>>()
            );
        }
        frames.extend(all);
    }
    for f in &entity_frames {
        assert!(
            frames.contains(f),
            "{what}: scene frame {f} has no transform"
        );
    }

    // Rates as the viewer counts them.
    for (topic, times) in &per_channel {
        let (a, b) = (times[0], times[times.len() - 1]);
        if b > a {
            let hz = (times.len() - 1) as f64 / ((b - a) as f64 * 1e-9);
            assert!(hz <= MAX_HZ * (1.0 + 1e-9), "{what}: {topic} at {hz:.3} Hz");
        }
    }

    // The layout's references.
    let (topics, fields) = layout_references();
    for t in &topics {
        assert!(
            per_channel.contains_key(t),
            "{what}: the layout shows {t}, which has no message"
        );
    }
    for (t, f) in &fields {
        let schema = &schemas[t];
        assert!(
            schema["properties"].get(f).is_some(),
            "{what}: the layout plots {t}.{f}, which its schema lacks"
        );
    }
    assert_eq!(histories, events.len(), "{what}: one history per event");
    assert!(heartbeats > 0, "{what}: no heartbeat on /events/heartbeat");
    // The mode panel's values are named constants: the viewer labels each with its name and
    // colours it by its number, one colour per mode.
    for (t, f) in state_transitions() {
        let options = schemas[&t]["properties"][&f]["oneOf"]
            .as_array()
            .unwrap_or_else(|| panic!("{what}: {t}.{f} is not a named enumeration"));
        let consts: Vec<u64> = options
            .iter()
            .map(|o| o["const"].as_u64().unwrap())
            .collect();
        assert_eq!(
            consts,
            (0..options.len() as u64).collect::<Vec<_>>(),
            "{what}: {t}.{f}"
        );
        assert!(
            options
                .iter()
                .all(|o| o["title"].as_str().is_some_and(|n| !n.is_empty())),
            "{what}: {t}.{f} has a value without a name"
        );
    }
    count
}

#[test]
fn every_shipped_scenarios_log_is_what_a_viewer_relies_on() {
    let d = dir("scenarios");
    let mut checked = Vec::new();
    for (name, _) in BUILTIN {
        let path = d.0.join(format!("{name}.mcap"));
        fly_logged(name, &path);
        let n = check(&path, name);
        checked.push((*name, n));
        let _ = std::fs::remove_file(&path);
    }
    assert_eq!(checked.len(), BUILTIN.len());
}

#[test]
fn a_recovered_log_and_a_campaign_log_are_too() {
    let d = dir("recovered");
    // A log cut short two thirds in, as a kill leaves it (no summary), recovered.
    let whole = d.0.join("capture.mcap");
    fly_logged("capture", &whole);
    let bytes = std::fs::read(&whole).unwrap();
    let cut = d.0.join("capture.mcap.1-0.partial");
    std::fs::write(&cut, &bytes[..bytes.len() * 2 / 3]).unwrap();
    let recovered = d.0.join("recovered.mcap");
    let kept = tools::recover(&cut, &recovered).unwrap();
    assert!(kept.cut.is_some(), "the file was cut");
    let n = check(&recovered, "recovered capture");
    assert_eq!(n as u64, kept.messages);
    assert!(n > 1000, "{n} messages recovered");

    // One run of the shipped campaign, its log kept.
    let campaign = freeflyer::campaign::Campaign::from_file(Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/assets/campaigns/capture-robustness.toml"
    )))
    .unwrap();
    let draw = campaign.draw(0).unwrap();
    let log = freeflyer::campaign::log_path(&d.0, 0);
    freeflyer::campaign::fly(&campaign, &draw, Some(&log)).unwrap();
    check(&log, "campaign run 0");
}

/// The checks catch what they are for: a log written by a plain `mcap` writer with a
/// message-less chunk, a channel's time going back, and a `/tf` message short of a frame.
#[test]
fn the_checks_fail_on_the_defects_they_look_for() {
    use foxglove::Encode;
    use foxglove::schemas::FrameTransform;
    let d = dir("defects");
    let tf = |frames: &[&str]| FrameTransforms {
        transforms: frames
            .iter()
            .map(|f| FrameTransform {
                parent_frame_id: "world".into(),
                child_frame_id: (*f).into(),
                ..Default::default()
            })
            .collect(),
    };
    /// (name, first chunk empty, times, frames of each message)
    type Case<'a> = (&'a str, bool, [u64; 3], [&'a [&'a str]; 3]);
    let cases: [Case; 4] = [
        ("sound", false, [1, 2, 3], [&["a", "b"]; 3]),
        ("empty-chunk", true, [1, 2, 3], [&["a", "b"]; 3]),
        ("backwards", false, [1, 3, 2], [&["a", "b"]; 3]),
        (
            "incomplete",
            false,
            [1, 2, 3],
            [&["a", "b"], &["a"], &["a", "b"]],
        ),
    ];
    for (name, empty_chunk, times, frames) in cases {
        let path = d.0.join(format!("{name}.mcap"));
        let mut w = mcap::WriteOptions::new()
            .create(std::io::BufWriter::new(
                std::fs::File::create(&path).unwrap(),
            ))
            .unwrap();
        let schema = FrameTransforms::get_schema().unwrap();
        let s = w
            .add_schema(&schema.name, &schema.encoding, &schema.data)
            .unwrap();
        let c = w
            .add_channel(s, "/tf", "protobuf", &BTreeMap::new())
            .unwrap();
        if empty_chunk {
            w.flush().unwrap();
        }
        for (k, (t, f)) in times.iter().zip(frames).enumerate() {
            let header = mcap::records::MessageHeader {
                channel_id: c,
                sequence: k as u32,
                // 1 s apart: 1 Hz.
                log_time: t * 1_000_000_000,
                publish_time: t * 1_000_000_000,
            };
            w.write_to_known_channel(&header, &tf(f).encode_to_vec())
                .unwrap();
        }
        w.finish().unwrap();
        drop(w);
        let what = name.to_owned();
        // The layout's topics are not in these logs: the sound one fails there, the others
        // before it.
        let failure = std::panic::catch_unwind(|| check(&path, &what))
            .expect_err("a log without the layout's topics fails");
        let text = failure
            .downcast_ref::<String>()
            .cloned()
            .unwrap_or_default();
        let expected = match name {
            "sound" => "the layout shows",
            "empty-chunk" => "holds no message",
            "backwards" => "goes back",
            _ => "lacks",
        };
        assert!(text.contains(expected), "{name}: {text}");
    }
}
