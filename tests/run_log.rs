//! The MCAP a run writes, read back: channels and schemas (the well-known ones Foxglove's own,
//! from its SDK), decodable messages, transforms for every scene entity's frame, a time span
//! covering the run, metadata and attachments, and the same messages from the same seed.

mod common;

use common::Scratch;
use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

use foxglove::Encode;
use foxglove::schemas::{FrameTransforms, Log, SceneUpdate, Timestamp};
use freeflyer::logging::{DEFAULT_EPOCH_NS, RunLog, TOPIC_HOST_TIMING};
use freeflyer::run::{Run, RunOptions};
use freeflyer::scenario::ScenarioFile;
use plant::RobotSpec;
use serde_json::Value;

fn scratch(name: &str) -> Scratch {
    common::scratch("", name)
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
        ("/truth/base", "freeflyer.truth.Base"),
        ("/truth/joints", "freeflyer.truth.Joints"),
        ("/truth/tracking", "freeflyer.truth.Tracking"),
        ("/truth/estimate", "freeflyer.truth.Estimate"),
        ("/truth/momentum", "freeflyer.truth.Momentum"),
        ("/truth/thrusters", "freeflyer.truth.Thrusters"),
        ("/truth/resources", "freeflyer.truth.Resources"),
        ("/fsw/control", "freeflyer.fsw.control"),
        ("/fsw/status", "freeflyer.fsw.status"),
        ("/fsw/timing", "freeflyer.fsw.timing"),
        ("/fsw/estimate", "freeflyer.fsw.estimate"),
        ("/fsw/references", "freeflyer.fsw.references"),
        (TOPIC_HOST_TIMING, "freeflyer.HostTiming"),
    ] {
        let got = topics
            .get(topic)
            .unwrap_or_else(|| panic!("no messages on {topic}"));
        assert_eq!(got.0, schema, "{topic}");
        assert_eq!(got.1, "jsonschema", "{topic}");
    }

    // Every message decodes; its timestamp is its log time, or for what came down the link the
    // on-board time, at most 1 s before its log time (when the ground received it); transforms
    // cover the scene.
    let stamped = |m: &Msg, stamp: u64| {
        let downlinked = m.topic.starts_with("/fsw/")
            || [
                "/tf/estimate",
                "/events",
                "/events/heartbeat",
                "/truth/tracking",
                "/truth/estimate",
            ]
            .contains(&m.topic.as_str());
        if downlinked {
            assert!(
                stamp <= m.log_time && m.log_time - stamp < 1_000_000_000,
                "{} stamped {stamp} ns, received at {} ns",
                m.topic,
                m.log_time
            );
        } else {
            assert_eq!(stamp, m.log_time, "{}", m.topic);
        }
    };
    let mut frames: BTreeSet<String> = BTreeSet::from(["world".to_string()]);
    let mut scene_frames: BTreeSet<String> = BTreeSet::new();
    let mut entity_ids: BTreeSet<String> = BTreeSet::new();
    let mut commands = Vec::new();
    let mut events = Vec::new();
    let mut well_known = 0;
    for m in &msgs {
        match m.topic.as_str() {
            "/tf" | "/tf/estimate" => {
                for tf in decode::<FrameTransforms>(m).transforms {
                    stamped(m, ns(&tf.timestamp));
                    assert!(frames.contains(&tf.parent_frame_id), "parent before child");
                    frames.insert(tf.child_frame_id);
                }
                well_known += 1;
            }
            "/scene" | "/scene/table" | "/scene/paths" | "/scene/estimate" => {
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
            // The heartbeats have their own topic, the same schema.
            "/events" | "/events/heartbeat" => {
                let event = decode::<Log>(m);
                stamped(m, ns(&event.timestamp));
                events.push(event.message);
                well_known += 1;
            }
            _ => {
                let v: Value = serde_json::from_slice(&m.data)
                    .unwrap_or_else(|e| panic!("{} at {}: {e}", m.topic, m.log_time));
                stamped(m, timestamp_ns(&v["timestamp"]));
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

    // The time span covers the run from the scenario epoch; the telemetry is at its rate, every
    // topic at most 60 Hz (the viewer's limit).
    let epoch = DEFAULT_EPOCH_NS;
    let first = msgs.iter().map(|m| m.log_time).min().unwrap();
    let last = msgs.iter().map(|m| m.log_time).max().unwrap();
    // The truth from the initial state, at the epoch itself, every 20 ms from there.
    assert!(first == epoch, "first message at {first} ns");
    assert!(
        (last - epoch) as f64 * 1e-9 >= end - 0.021,
        "last message at {last} ns"
    );
    assert!((end - duration).abs() < 1e-3);
    let count = |topic: &str| msgs.iter().filter(|m| m.topic == topic).count();
    let base = count("/truth/base");
    assert!((100..=101).contains(&base), "{base} base samples in 2 s");
    // Housekeeping at its structures' rates: 10 Hz, 5 Hz, 1 Hz.
    assert!((19..=21).contains(&count("/fsw/estimate")));
    assert!((19..=21).contains(&count("/fsw/references")));
    assert!((9..=11).contains(&count("/fsw/status")));
    assert!((1..=3).contains(&count("/fsw/timing")));
    let mut per_topic: BTreeMap<&str, Vec<u64>> = BTreeMap::new();
    for m in &msgs {
        per_topic.entry(&m.topic).or_default().push(m.log_time);
    }
    for (topic, mut times) in per_topic {
        times.sort_unstable();
        times.dedup();
        if let (Some(a), Some(b)) = (times.first(), times.last())
            && times.len() > 2
        {
            let hz = (times.len() - 1) as f64 / ((b - a) as f64 * 1e-9);
            assert!(hz <= 60.0, "{topic} at {hz:.1} Hz");
        }
    }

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

/// The value of `field` (`a.b[2]`) in a message.
fn resolve<'a>(value: &'a Value, path: &str) -> Option<&'a Value> {
    let mut v = value;
    for part in path.split('.') {
        let (name, index) = match part.split_once('[') {
            Some((n, rest)) => (n, Some(rest.trim_end_matches(']').parse::<usize>().ok()?)),
            None => (part, None),
        };
        v = v.get(name)?;
        if let Some(i) = index {
            v = v.get(i)?;
        }
    }
    Some(v)
}

#[test]
fn the_layout_plots_what_a_run_writes_and_the_downlink_carries_the_flight_values() {
    let file = scratch("layout-log");
    fly_logged("grasp-one", 3.0, 1, &file.0);
    let msgs = read(&file.0);
    let json = |m: &Msg| serde_json::from_slice::<Value>(&m.data).ok();
    // Every path a panel of the shipped layout plots is a number or a name in the log.
    let layout: Value =
        serde_json::from_str(include_str!("../assets/foxglove/layout.json")).unwrap();
    let (mut plotted, mut valued) = (0, 0);
    for (id, config) in layout["configById"].as_object().unwrap() {
        for path in config["paths"].as_array().into_iter().flatten() {
            let value = path["value"].as_str().unwrap();
            let slash = value.rfind('/').unwrap();
            let dot = slash + value[slash..].find('.').unwrap();
            let (topic, field) = (&value[..dot], &value[dot + 1..]);
            let of_topic: Vec<Value> = msgs
                .iter()
                .filter(|m| m.topic == topic)
                .map(|m| json(m).unwrap())
                .collect();
            assert!(
                !of_topic.is_empty(),
                "{id} plots {topic}, which the run does not write"
            );
            // Written in every message: a value, or null where there is nothing to measure
            // (here: no object carried).
            for v in &of_topic {
                let got = resolve(v, field)
                    .unwrap_or_else(|| panic!("{id} plots {topic}.{field}, which is not written"));
                assert!(
                    got.is_number() || got.is_string() || got.is_null(),
                    "{topic}.{field} = {got}"
                );
            }
            if of_topic
                .iter()
                .any(|v| resolve(v, field).is_some_and(|got| got.is_number() || got.is_string()))
            {
                valued += 1;
            }
            plotted += 1;
        }
    }
    assert!(plotted >= 10, "{plotted} paths plotted");
    assert!(
        valued >= plotted - 1,
        "{valued} of {plotted} paths with a value"
    );
    // The downlinked estimate is the flight software's: within millimetres of the true base at
    // the same instant, and not the truth itself (the two topics come from different places).
    let truth: BTreeMap<u64, (f64, f64)> = msgs
        .iter()
        .filter(|m| m.topic == "/truth/base")
        .filter_map(|m| {
            let v = json(m)?;
            Some((m.log_time, (v["x"].as_f64()?, v["y"].as_f64()?)))
        })
        .collect();
    let mut compared = 0;
    for m in msgs.iter().filter(|m| m.topic == "/fsw/estimate") {
        let v = json(m).unwrap();
        let fast = DEFAULT_EPOCH_NS + v["fast_tick"].as_f64().unwrap() as u64 * 1_000_000;
        let Some((x, y)) = truth.get(&fast) else {
            continue;
        };
        let e = (v["est_x"].as_f64().unwrap() - x).hypot(v["est_y"].as_f64().unwrap() - y);
        if fast >= DEFAULT_EPOCH_NS + 500_000_000 {
            assert!(
                e < 3e-3 && e > 0.0,
                "estimate {e} m from the truth at {fast}"
            );
            compared += 1;
        }
    }
    assert!(compared >= 5, "{compared} estimates compared");
}

/// `/truth/tracking` from `scenario` flown for `duration` s: (log time s, the message), with the
/// downlinked references' flags and base reference and the true base at the same instants.
fn tracking(scenario: &str, duration: f64) -> Vec<(f64, Value, Value, Value)> {
    let file = scratch(&format!("tracking-{scenario}"));
    fly_logged(scenario, duration, 1, &file.0);
    let msgs = read(&file.0);
    let json = |m: &Msg| serde_json::from_slice::<Value>(&m.data).unwrap();
    let at = |topic: &str| -> BTreeMap<u64, Value> {
        msgs.iter()
            .filter(|m| m.topic == topic)
            .map(|m| (m.log_time, json(m)))
            .collect()
    };
    let base = at("/truth/base");
    let refs: BTreeMap<u64, Value> = msgs
        .iter()
        .filter(|m| m.topic == "/fsw/references")
        .map(|m| {
            let v = json(m);
            let fast = DEFAULT_EPOCH_NS + v["fast_tick"].as_f64().unwrap() as u64 * 1_000_000;
            (fast, v)
        })
        .collect();
    // Each held at the instant it is of, its timestamp (logged when the reference came down).
    msgs.iter()
        .filter(|m| m.topic == "/truth/tracking")
        .filter_map(|m| {
            let v = json(m);
            let of = timestamp_ns(&v["timestamp"]);
            let r = refs.get(&of)?.clone();
            let b = base.get(&of)?.clone();
            let t = (of - DEFAULT_EPOCH_NS) as f64 * 1e-9;
            Some((t, v, r, b))
        })
        .collect()
}

/// The base's distance from its downlinked reference (m), as if the reference were for the base
/// origin.
fn origin_error(r: &Value, base: &Value) -> f64 {
    let f = |v: &Value, k: &str| v[k].as_f64().unwrap();
    (f(base, "x") - f(r, "base_ref_x")).hypot(f(base, "y") - f(r, "base_ref_y"))
}

fn flags(r: &Value) -> u8 {
    r["ref_flags"].as_f64().unwrap() as u8
}

#[test]
fn the_truth_is_held_against_each_reference_the_flight_software_says_it_flies() {
    use fsw::tlm::ref_flags::{BASE, BASE_AT_COM, OBJECT, TIPS};
    // Station keeping flies the base origin and the tips: the base error is the origin's.
    let held = tracking("station-keep", 3.0);
    let mut n = 0;
    for (t, tr, r, b) in held.iter().filter(|x| x.0 >= 1.0) {
        assert_eq!(flags(r), BASE | TIPS, "station-keep at {t} s");
        let e = tr["base_error"].as_f64().unwrap();
        assert!(e > 0.0 && e < 2e-3, "station-keep at {t} s: base {e} m off");
        assert!((e - origin_error(r, b)).abs() < 1e-9, "at {t} s");
        n += 1;
    }
    assert!(n >= 15, "{n} station-keep instants");
    // A slew flies the system centre of mass: within millimetres of its reference, while the
    // base origin is centimetres from it.
    let slew = tracking("slew", 3.0);
    let mut n = 0;
    for (t, tr, r, b) in slew.iter().filter(|x| x.0 >= 1.0) {
        assert_eq!(flags(r), BASE | BASE_AT_COM | TIPS, "slew at {t} s");
        let e = tr["base_error"].as_f64().unwrap();
        assert!(
            e > 0.0 && e < 2e-3,
            "slew at {t} s: centre of mass {e} m off"
        );
        assert!(
            origin_error(r, b) > 0.02,
            "slew at {t} s: origin on the reference"
        );
        n += 1;
    }
    assert!(n >= 15, "{n} slew instants");
    // Carrying flies the object, not the tips.
    let carry = tracking("two-arm-carry", 4.0);
    let mut n = 0;
    for (t, tr, r, _) in carry.iter().filter(|x| x.0 >= 2.0) {
        assert_eq!(flags(r), BASE | OBJECT, "two-arm-carry at {t} s");
        let e = tr["object_error"].as_f64().unwrap();
        assert!(
            e > 0.0 && e < 5e-3,
            "two-arm-carry at {t} s: object {e} m off"
        );
        // The tips are not flown: nothing to measure, null rather than a zero a plot draws.
        assert_eq!(tr["tip_error"], serde_json::json!([null, null]), "at {t} s");
        n += 1;
    }
    assert!(n >= 15, "{n} carry instants");
}
