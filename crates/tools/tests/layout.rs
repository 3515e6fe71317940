//! The Foxglove layout in `assets/foxglove/layout.json` is well formed and plots only what the
//! standard channels write.

mod common;

use std::collections::BTreeSet;

use common::{read_file, read_messages, scratch_dir};
use serde_json::Value;
use tools::{Channel, LogEvent, Logger, LoggerOptions, Severity, TelemetrySpec, standard};

tools::telemetry_channel! {
    /// `/telemetry/mode` as the binary declares it, with stand-in mode names.
    struct ModeState = ("/telemetry/mode", "freeflyer.Mode") {
        /// FSW mode
        mode: enumeration[&["SAFE", "HOLD", "TRACK"]], "";
    }
}

const LAYOUT: &str = include_str!("../../../assets/foxglove/layout.json");
const PANEL_TYPES: [&str; 4] = ["3D", "Plot", "StateTransitions", "RosOut"];

fn layout() -> Value {
    serde_json::from_str(LAYOUT).expect("layout.json is JSON")
}

/// Panel ids named by the split tree.
fn tree_ids(node: &Value, out: &mut Vec<String>) {
    match node {
        Value::String(id) => out.push(id.clone()),
        Value::Object(split) => {
            let direction = split["direction"].as_str().expect("split direction");
            assert!(direction == "row" || direction == "column", "{direction}");
            if let Some(p) = split.get("splitPercentage") {
                let p = p.as_f64().expect("splitPercentage is a number");
                assert!(p > 0.0 && p < 100.0, "splitPercentage {p}");
            }
            tree_ids(&split["first"], out);
            tree_ids(&split["second"], out);
        }
        other => panic!("layout node {other} is neither a panel id nor a split"),
    }
}

#[test]
fn layout_tree_and_panels_agree() {
    let layout = layout();
    let configs = layout["configById"].as_object().expect("configById");
    let mut ids = Vec::new();
    tree_ids(&layout["layout"], &mut ids);
    let in_tree: BTreeSet<&str> = ids.iter().map(String::as_str).collect();
    assert_eq!(in_tree.len(), ids.len(), "a panel appears twice");
    let configured: BTreeSet<&str> = configs.keys().map(String::as_str).collect();
    assert_eq!(in_tree, configured);
    for id in &ids {
        let (kind, _) = id.split_once('!').expect("panel id is Type!name");
        assert!(PANEL_TYPES.contains(&kind), "unknown panel type {kind}");
    }
    let three_d = &configs["3D!freeflyer"];
    assert_eq!(three_d["followTf"], "world");
    assert_eq!(three_d["cameraState"]["perspective"], false);
    assert_eq!(three_d["cameraState"]["phi"], 0, "seen from straight above");
    assert_eq!(three_d["topics"]["/scene"]["visible"], true);
    assert_eq!(
        configs["RosOut!events"]["topicToRender"],
        tools::TOPIC_EVENTS
    );
}

/// Every message path a panel plots, as (topic, field path).
fn plotted_paths() -> Vec<(String, String)> {
    let layout = layout();
    let mut out = Vec::new();
    for (id, config) in layout["configById"].as_object().expect("configById") {
        for path in config["paths"].as_array().into_iter().flatten() {
            let value = path["value"].as_str().expect("path value");
            // The topic ends at the first '.' after its last '/'.
            let slash = value.rfind('/').expect("path starts with a topic");
            let dot = slash + value[slash..].find('.').expect("path names a field");
            out.push((value[..dot].to_owned(), value[dot + 1..].to_owned()));
            assert!(id.starts_with("Plot!") || id.starts_with("StateTransitions!"));
        }
    }
    out
}

/// Resolves `a.b[2]` in `value`.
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
fn layout_plots_fields_the_standard_channels_write() {
    let paths = plotted_paths();
    assert!(paths.len() >= 10, "plots: {paths:?}");
    let dir = scratch_dir("layout");
    let file = dir.join("standard.mcap");
    let logger = Logger::create(&file, LoggerOptions::default()).expect("create");
    let specs: [TelemetrySpec; 8] = [
        standard::BaseState::spec(),
        standard::Joints::<4>::spec(),
        standard::Tracking::<2>::spec(),
        standard::Momentum::spec(),
        standard::Thrusters::<8>::spec(),
        standard::Resources::spec(),
        ModeState::spec(),
        standard::RateGroups::spec(),
    ];
    for spec in specs {
        let len = spec.sample_len();
        let channel = logger.register_telemetry(spec).expect("register");
        let values: Vec<f64> = (0..len).map(|i| (i % 3) as f64).collect();
        logger.log_telemetry(1, &channel, &values).expect("sample");
    }
    logger
        .log_event(1, LogEvent::new(Severity::Info, "test", "start"))
        .expect("event");
    logger.finish().expect("finish");
    let messages = read_messages(&read_file(&file));
    for (topic, field) in &paths {
        let message = messages
            .iter()
            .find(|m| &m.topic == topic)
            .unwrap_or_else(|| panic!("layout plots {topic}, which no standard channel writes"));
        let v = resolve(&message.json, field)
            .unwrap_or_else(|| panic!("layout plots {topic}.{field}, which is not written"));
        assert!(v.is_number() || v.is_string(), "{topic}.{field} = {v}");
    }
}
