//! The schema of every channel, as written in the MCAP file and served live.
//!
//! `/tf`, `/scene` and `/events` carry Foxglove's well-known schemas as its SDK defines them
//! (protobuf descriptors, protobuf messages: [`well_known`]), so they cannot drift from what
//! Foxglove expects. The project's own channels (`/commands`, telemetry) are JSON with a JSON
//! Schema built here.

use foxglove::Encode;
use serde_json::{Value, json};

use crate::records::CommandStage;
use crate::telemetry::{FieldKind, TelemetrySpec};

/// MCAP schema encoding of the project's own (JSON) channels.
pub const SCHEMA_ENCODING: &str = "jsonschema";
/// MCAP message encoding of the project's own channels.
pub const MESSAGE_ENCODING: &str = "json";

/// Schema name of `/tf`.
pub const FRAME_TRANSFORMS: &str = "foxglove.FrameTransforms";
/// Schema name of `/scene`.
pub const SCENE_UPDATE: &str = "foxglove.SceneUpdate";
/// Schema name of `/events`.
pub const LOG: &str = "foxglove.Log";
/// Schema name of `/commands`.
pub const COMMAND_RECORD: &str = "freeflyer.CommandRecord";
/// Schema name of an event history ([`event_history`]).
pub const EVENT_HISTORY: &str = "freeflyer.EventHistory";

/// A channel's schema (name, encoding, bytes) and message encoding.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ChannelSchema {
    pub name: String,
    pub encoding: String,
    pub data: Vec<u8>,
    pub message_encoding: String,
}

impl ChannelSchema {
    /// A JSON channel with JSON Schema `body` titled `name`.
    pub fn json(name: &str, body: &Value) -> Self {
        Self {
            name: name.to_owned(),
            encoding: SCHEMA_ENCODING.to_owned(),
            // A `Value` always serializes.
            data: serde_json::to_vec(body).unwrap_or_default(),
            message_encoding: MESSAGE_ENCODING.to_owned(),
        }
    }
}

/// The schema Foxglove's SDK gives its type `T` (e.g. `foxglove::schemas::SceneUpdate`).
pub fn well_known<T: Encode>() -> ChannelSchema {
    let (name, encoding, data) = match T::get_schema() {
        Some(s) => (s.name, s.encoding, s.data.into_owned()),
        // Every `foxglove::schemas` type has one; a schemaless type would be an empty schema.
        None => (String::new(), String::new(), Vec::new()),
    };
    ChannelSchema {
        name,
        encoding,
        data,
        message_encoding: T::get_message_encoding(),
    }
}

/// Schema of `/tf`.
pub fn frame_transforms() -> ChannelSchema {
    well_known::<foxglove::schemas::FrameTransforms>()
}

/// Schema of `/scene`.
pub fn scene_update() -> ChannelSchema {
    well_known::<foxglove::schemas::SceneUpdate>()
}

/// Schema of `/events`.
pub fn log() -> ChannelSchema {
    well_known::<foxglove::schemas::Log>()
}

fn time(description: &str) -> Value {
    json!({
        "type": "object",
        "title": "time",
        "properties": {
            "sec": { "type": "integer", "minimum": 0 },
            "nsec": { "type": "integer", "minimum": 0, "maximum": 999_999_999 }
        },
        "description": description
    })
}

fn one_of(title: &str, description: &str, values: &[(&str, u8)]) -> Value {
    let options: Vec<Value> = values
        .iter()
        .map(|(name, v)| json!({ "title": name, "const": v }))
        .collect();
    json!({ "title": title, "description": description, "oneOf": options })
}

fn object(title: &str, description: &str, properties: Value, required: &[&str]) -> Value {
    json!({
        "title": title,
        "description": description,
        "type": "object",
        "properties": properties,
        "required": required
    })
}

/// Schema of `/commands`: one step (issue, ack, rejection, completion) of one command.
pub fn command_record() -> Value {
    let stages: Vec<(&str, u8)> = CommandStage::ALL
        .iter()
        .map(|s| (s.name(), s.code()))
        .collect();
    object(
        COMMAND_RECORD,
        "One step in the life of a command sent to the flight software",
        json!({
            "timestamp": time("Time of this step"),
            "sequence": { "type": "integer", "minimum": 0, "description": "Sequence number shared by all steps of one command" },
            "command": { "type": "string", "description": "Command name" },
            "arguments": { "type": "string", "description": "Arguments as text" },
            "stage": one_of("freeflyer.CommandStage", "Stage as a number", &stages),
            "stage_name": { "type": "string", "enum": stages.iter().map(|(n, _)| *n).collect::<Vec<_>>() },
            "reason": { "type": "string", "description": "Why it was rejected; empty otherwise" }
        }),
        &[
            "timestamp",
            "sequence",
            "command",
            "arguments",
            "stage",
            "stage_name",
            "reason",
        ],
    )
}

/// Schema of an event history: the latest events, newest first, one row each (a viewer's table
/// shows them as rows).
pub fn event_history() -> Value {
    object(
        EVENT_HISTORY,
        "The latest events before this instant, newest first",
        json!({
            "timestamp": time("Log time of the latest event"),
            "events": {
                "type": "array",
                "description": "The events, newest first",
                "items": object(
                    "freeflyer.EventRow",
                    "One event",
                    json!({
                        "time": { "type": "number", "description": "Time from the log's start [s]" },
                        "level": { "type": "string", "enum": ["debug", "info", "warning", "error", "fatal"] },
                        "source": { "type": "string", "description": "Who says it" },
                        "message": { "type": "string", "description": "What it says" }
                    }),
                    &["time", "level", "source", "message"],
                )
            }
        }),
        &["timestamp", "events"],
    )
}

/// Schema of a telemetry channel declared by `spec` (assumed valid).
pub fn telemetry(spec: &TelemetrySpec) -> Value {
    let mut properties = serde_json::Map::new();
    let mut required = vec![Value::from("timestamp")];
    properties.insert("timestamp".to_owned(), time("Log time of the sample"));
    for field in &spec.fields {
        let description = if field.unit.is_empty() {
            field.description.clone()
        } else {
            format!("{} [{}]", field.description, field.unit)
        };
        let value = match &field.kind {
            FieldKind::Scalar => json!({ "type": "number", "description": description }),
            FieldKind::Array(n) => json!({
                "type": "array",
                "items": { "type": "number" },
                "minItems": n,
                "maxItems": n,
                "description": description
            }),
            FieldKind::Enumeration(names) => {
                let name_key = format!("{}_name", field.name);
                properties.insert(
                    name_key.clone(),
                    json!({ "type": "string", "enum": names, "description": description }),
                );
                required.push(Value::from(name_key));
                // Each value a named constant: viewers label the number with its name (the
                // State Transitions panel writes `station_keep (2)`) and colour it by the
                // number, one colour per value.
                let options: Vec<Value> = names
                    .iter()
                    .enumerate()
                    .map(|(i, name)| json!({ "title": name, "const": i }))
                    .collect();
                json!({ "type": "integer", "description": description, "oneOf": options })
            }
        };
        properties.insert(field.name.clone(), value);
        required.push(Value::from(field.name.clone()));
    }
    json!({
        "title": spec.schema_name,
        "type": "object",
        "properties": properties,
        "required": required
    })
}
