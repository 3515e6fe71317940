//! JSON Schemas embedded in the MCAP file, one per channel.
//!
//! The `foxglove.*` schemas are the subset of Foxglove's published JSON Schemas for the fields
//! this crate writes, with the same titles, property names, types, enumeration values and
//! `required` lists, so that every message written validates against the published schema too.
//! Foxglove picks its built-in panels by the schema *name*; the schema body serves message-path
//! completion and validation.

use serde_json::{Value, json};

use crate::records::CommandStage;
use crate::telemetry::{FieldKind, TelemetrySpec};

/// MCAP schema encoding of every schema here.
pub const SCHEMA_ENCODING: &str = "jsonschema";
/// MCAP message encoding of every channel here.
pub const MESSAGE_ENCODING: &str = "json";

/// Schema name of `/tf`.
pub const FRAME_TRANSFORMS: &str = "foxglove.FrameTransforms";
/// Schema name of `/scene`.
pub const SCENE_UPDATE: &str = "foxglove.SceneUpdate";
/// Schema name of `/events`.
pub const LOG: &str = "foxglove.Log";
/// Schema name of `/commands`.
pub const COMMAND_RECORD: &str = "freeflyer.CommandRecord";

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

fn duration(description: &str) -> Value {
    json!({
        "type": "object",
        "title": "duration",
        "properties": {
            "sec": { "type": "integer" },
            "nsec": { "type": "integer", "minimum": 0, "maximum": 999_999_999 }
        },
        "description": description
    })
}

fn numbers(title: &str, description: &str, keys: &[&str]) -> Value {
    let properties: serde_json::Map<String, Value> = keys
        .iter()
        .map(|k| ((*k).to_owned(), json!({ "type": "number" })))
        .collect();
    json!({
        "title": title,
        "description": description,
        "type": "object",
        "properties": properties,
        "required": keys
    })
}

fn vector3(description: &str) -> Value {
    numbers("foxglove.Vector3", description, &["x", "y", "z"])
}

fn point3() -> Value {
    numbers("foxglove.Point3", "A point in 3D space", &["x", "y", "z"])
}

fn quaternion(description: &str) -> Value {
    numbers("foxglove.Quaternion", description, &["x", "y", "z", "w"])
}

fn color(description: &str) -> Value {
    numbers("foxglove.Color", description, &["r", "g", "b", "a"])
}

fn pose(description: &str) -> Value {
    json!({
        "title": "foxglove.Pose",
        "description": description,
        "type": "object",
        "properties": {
            "position": vector3("Position"),
            "orientation": quaternion("Orientation")
        },
        "required": ["position", "orientation"]
    })
}

fn array_of(items: Value, description: &str) -> Value {
    json!({ "type": "array", "items": items, "description": description })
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

/// Schema of `foxglove.FrameTransforms`.
pub fn frame_transforms() -> Value {
    let transform = object(
        "foxglove.FrameTransform",
        "A transform between two reference frames",
        json!({
            "timestamp": time("Timestamp of transform"),
            "parent_frame_id": { "type": "string", "description": "Name of the parent frame" },
            "child_frame_id": { "type": "string", "description": "Name of the child frame" },
            "translation": vector3("Position of the child frame's origin in the parent frame"),
            "rotation": quaternion("Orientation of the child frame in the parent frame")
        }),
        &[
            "timestamp",
            "parent_frame_id",
            "child_frame_id",
            "translation",
            "rotation",
        ],
    );
    let mut schema = object(
        FRAME_TRANSFORMS,
        "An array of FrameTransform messages",
        json!({ "transforms": array_of(transform, "Array of transforms") }),
        &["transforms"],
    );
    schema["$comment"] = json!("Subset of Foxglove's published schema for the fields written");
    schema
}

/// Schema of `foxglove.SceneUpdate`.
pub fn scene_update() -> Value {
    let deletion = object(
        "foxglove.SceneEntityDeletion",
        "Command to remove previously published entities",
        json!({
            "timestamp": time("Only matching entities earlier than this are deleted"),
            "type": one_of(
                "foxglove.SceneEntityDeletionType",
                "Type of deletion action to perform",
                &[("MATCHING_ID", 0), ("ALL", 1)]
            ),
            "id": { "type": "string", "description": "Identifier which must match if type is MATCHING_ID" }
        }),
        &["timestamp", "type", "id"],
    );
    let key_value = object(
        "foxglove.KeyValuePair",
        "A key with its associated value",
        json!({ "key": { "type": "string" }, "value": { "type": "string" } }),
        &["key", "value"],
    );
    let arrow = object(
        "foxglove.ArrowPrimitive",
        "A primitive representing an arrow",
        json!({
            "pose": pose("Position of the tail; identity points along +x"),
            "shaft_length": { "type": "number" },
            "shaft_diameter": { "type": "number" },
            "head_length": { "type": "number" },
            "head_diameter": { "type": "number" },
            "color": color("Color of the arrow")
        }),
        &[
            "pose",
            "shaft_length",
            "shaft_diameter",
            "head_length",
            "head_diameter",
            "color",
        ],
    );
    let sized = |title: &str, description: &str| {
        object(
            title,
            description,
            json!({
                "pose": pose("Centre and orientation"),
                "size": vector3("Size along each axis"),
                "color": color("Color")
            }),
            &["pose", "size", "color"],
        )
    };
    let cylinder = object(
        "foxglove.CylinderPrimitive",
        "A primitive representing a cylinder, elliptic cylinder, or truncated cone",
        json!({
            "pose": pose("Centre; the flat faces are perpendicular to z"),
            "size": vector3("Size of the cylinder's bounding box"),
            "bottom_scale": { "type": "number" },
            "top_scale": { "type": "number" },
            "color": color("Color of the cylinder")
        }),
        &["pose", "size", "bottom_scale", "top_scale", "color"],
    );
    let line = object(
        "foxglove.LinePrimitive",
        "A primitive representing a series of points connected by lines",
        json!({
            "type": one_of(
                "foxglove.LineType",
                "Drawing primitive to use for lines",
                &[("LINE_STRIP", 0), ("LINE_LOOP", 1), ("LINE_LIST", 2)]
            ),
            "pose": pose("Origin of lines relative to reference frame"),
            "thickness": { "type": "number" },
            "scale_invariant": { "type": "boolean" },
            "points": array_of(point3(), "Points along the line"),
            "color": color("Solid color for the whole line"),
            "colors": array_of(color("A color in RGBA format"), "Per-point colors"),
            "indices": array_of(json!({ "type": "integer", "minimum": 0 }), "Indices into points")
        }),
        &[
            "type",
            "pose",
            "thickness",
            "scale_invariant",
            "points",
            "color",
            "colors",
            "indices",
        ],
    );
    let text = object(
        "foxglove.TextPrimitive",
        "A primitive representing a text label",
        json!({
            "pose": pose("Centre of the text box"),
            "billboard": { "type": "boolean" },
            "font_size": { "type": "number" },
            "scale_invariant": { "type": "boolean" },
            "color": color("Color of the text"),
            "text": { "type": "string" }
        }),
        &[
            "pose",
            "billboard",
            "font_size",
            "scale_invariant",
            "color",
            "text",
        ],
    );
    // Triangle lists and models are never written; their arrays are always empty.
    let unused = |title: &str| {
        json!({
            "type": "array",
            "maxItems": 0,
            "items": { "title": title, "type": "object", "properties": {} }
        })
    };
    let entity = object(
        "foxglove.SceneEntity",
        "A visual element in a 3D scene",
        json!({
            "timestamp": time("Timestamp of the entity"),
            "frame_id": { "type": "string", "description": "Frame of reference" },
            "id": { "type": "string", "description": "Replaces any prior entity with this id" },
            "lifetime": duration("Zero: visible until replaced or deleted"),
            "frame_locked": { "type": "boolean", "description": "Follow frame_id as it moves" },
            "metadata": array_of(key_value, "User metadata"),
            "arrows": array_of(arrow, "Arrow primitives"),
            "cubes": array_of(sized("foxglove.CubePrimitive", "A cube or rectangular prism"), "Cube primitives"),
            "spheres": array_of(sized("foxglove.SpherePrimitive", "A sphere or ellipsoid"), "Sphere primitives"),
            "cylinders": array_of(cylinder, "Cylinder primitives"),
            "lines": array_of(line, "Line primitives"),
            "triangles": unused("foxglove.TriangleListPrimitive"),
            "texts": array_of(text, "Text primitives"),
            "models": unused("foxglove.ModelPrimitive")
        }),
        &[
            "timestamp",
            "frame_id",
            "id",
            "lifetime",
            "frame_locked",
            "metadata",
            "arrows",
            "cubes",
            "spheres",
            "cylinders",
            "lines",
            "triangles",
            "texts",
            "models",
        ],
    );
    let mut schema = object(
        SCENE_UPDATE,
        "An update to the entities displayed in a 3D scene",
        json!({
            "deletions": array_of(deletion, "Scene entities to delete"),
            "entities": array_of(entity, "Scene entities to add or replace")
        }),
        &["deletions", "entities"],
    );
    schema["$comment"] = json!("Subset of Foxglove's published schema for the fields written");
    schema
}

/// Schema of `foxglove.Log`.
pub fn log() -> Value {
    let mut schema = object(
        LOG,
        "A log message",
        json!({
            "timestamp": time("Timestamp of log message"),
            "level": one_of(
                "foxglove.LogLevel",
                "Log level",
                &[("UNKNOWN", 0), ("DEBUG", 1), ("INFO", 2), ("WARNING", 3), ("ERROR", 4), ("FATAL", 5)]
            ),
            "message": { "type": "string", "description": "Log message" },
            "name": { "type": "string", "description": "Process or node name" },
            "file": { "type": "string", "description": "Filename" },
            "line": { "type": "integer", "minimum": 0, "description": "Line number in the file" }
        }),
        &["timestamp", "level", "message", "name", "file", "line"],
    );
    schema["$comment"] = json!("Subset of Foxglove's published schema for the fields written");
    schema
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
                json!({
                    "type": "integer",
                    "minimum": 0,
                    "maximum": names.len() - 1,
                    "description": description
                })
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
