//! The Foxglove layout in `assets/foxglove/layout.json` is well formed. (That it plots only
//! what a run writes is checked against a run's log, in the workspace's `tests/run_log.rs`.)

use std::collections::BTreeSet;

use serde_json::Value;

const LAYOUT: &str = include_str!("../../../assets/foxglove/layout.json");
/// The panel types of Foxglove and Lichtblick the layout uses (`Table`: the event history's rows).
const PANEL_TYPES: [&str; 5] = ["3D", "Plot", "StateTransitions", "RosOut", "Table"];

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
