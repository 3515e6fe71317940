//! Shared checks for the logger tests: a JSON Schema validator for the keywords the embedded
//! schemas use, a flattener for comparing schemas, and MCAP reading helpers.

#![allow(dead_code)]

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde_json::Value;

/// A fresh scratch directory for one test, removed when dropped.
pub struct Scratch(PathBuf);

impl std::ops::Deref for Scratch {
    type Target = Path;
    fn deref(&self) -> &Path {
        &self.0
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

pub fn scratch_dir(test: &str) -> Scratch {
    let dir = std::env::temp_dir().join(format!("freeflyer-tools-{test}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("create scratch dir");
    Scratch(dir)
}

/// Validates `value` against `schema`, supporting the keywords the embedded schemas use:
/// `type`, `properties`, `required`, `items`, `oneOf` with `const`, `enum`, `minimum`,
/// `maximum`, `minItems`, `maxItems`. Stricter than JSON Schema in one way: an object may not
/// hold a key its schema does not list, so a misspelt field fails.
pub fn validate(value: &Value, schema: &Value, path: &str) -> Result<(), String> {
    if let Some(options) = schema.get("oneOf").and_then(Value::as_array) {
        let matches = options
            .iter()
            .filter(|o| validate(value, o, path).is_ok())
            .count();
        if matches != 1 {
            return Err(format!("{path}: {value} matches {matches} of oneOf"));
        }
    }
    if let Some(c) = schema.get("const")
        && value != c
    {
        return Err(format!("{path}: {value} is not const {c}"));
    }
    if let Some(values) = schema.get("enum").and_then(Value::as_array)
        && !values.contains(value)
    {
        return Err(format!("{path}: {value} not in enum"));
    }
    if let Some(t) = schema.get("type").and_then(Value::as_str) {
        let ok = match t {
            "object" => value.is_object(),
            "array" => value.is_array(),
            "string" => value.is_string(),
            "boolean" => value.is_boolean(),
            "number" => value.is_number(),
            "integer" => value.is_u64() || value.is_i64(),
            other => return Err(format!("{path}: schema type {other} not supported")),
        };
        if !ok {
            return Err(format!("{path}: {value} is not of type {t}"));
        }
    }
    if let Some(n) = value.as_f64() {
        if let Some(min) = schema.get("minimum").and_then(Value::as_f64)
            && n < min
        {
            return Err(format!("{path}: {n} < minimum {min}"));
        }
        if let Some(max) = schema.get("maximum").and_then(Value::as_f64)
            && n > max
        {
            return Err(format!("{path}: {n} > maximum {max}"));
        }
    }
    if let Some(obj) = value.as_object() {
        let properties = schema.get("properties").and_then(Value::as_object);
        if let Some(required) = schema.get("required").and_then(Value::as_array) {
            for key in required.iter().filter_map(Value::as_str) {
                if !obj.contains_key(key) {
                    return Err(format!("{path}: required field {key} missing"));
                }
            }
        }
        if let Some(properties) = properties {
            for (key, v) in obj {
                let Some(sub) = properties.get(key) else {
                    return Err(format!("{path}: field {key} is not in the schema"));
                };
                validate(v, sub, &format!("{path}.{key}"))?;
            }
        }
    }
    if let Some(items) = value.as_array() {
        if let Some(min) = schema.get("minItems").and_then(Value::as_u64)
            && (items.len() as u64) < min
        {
            return Err(format!("{path}: {} items < minItems {min}", items.len()));
        }
        if let Some(max) = schema.get("maxItems").and_then(Value::as_u64)
            && (items.len() as u64) > max
        {
            return Err(format!("{path}: {} items > maxItems {max}", items.len()));
        }
        if let Some(item_schema) = schema.get("items") {
            for (i, item) in items.iter().enumerate() {
                validate(item, item_schema, &format!("{path}[{i}]"))?;
            }
        }
    }
    Ok(())
}

/// One flattened schema field: type (`object`, `number`, ..., or `enum(0,1)`) and whether its
/// parent requires it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FieldLine {
    pub ty: String,
    pub required: bool,
}

/// Flattens a schema into `path → field`, paths as in the fixture (`a.b[].c`).
pub fn flatten_schema(schema: &Value) -> BTreeMap<String, FieldLine> {
    let mut out = BTreeMap::new();
    flatten_into(schema, "", false, &mut out);
    out
}

fn type_of(schema: &Value) -> String {
    if let Some(options) = schema.get("oneOf").and_then(Value::as_array) {
        let consts: Vec<String> = options
            .iter()
            .filter_map(|o| o.get("const"))
            .map(Value::to_string)
            .collect();
        return format!("enum({})", consts.join(","));
    }
    schema
        .get("type")
        .and_then(Value::as_str)
        .unwrap_or("untyped")
        .to_owned()
}

fn flatten_into(schema: &Value, path: &str, required: bool, out: &mut BTreeMap<String, FieldLine>) {
    if !path.is_empty() {
        out.insert(
            path.to_owned(),
            FieldLine {
                ty: type_of(schema),
                required,
            },
        );
    }
    let required_keys: Vec<&str> = schema
        .get("required")
        .and_then(Value::as_array)
        .map(|r| r.iter().filter_map(Value::as_str).collect())
        .unwrap_or_default();
    if let Some(properties) = schema.get("properties").and_then(Value::as_object) {
        for (key, sub) in properties {
            let p = if path.is_empty() {
                key.clone()
            } else {
                format!("{path}.{key}")
            };
            flatten_into(sub, &p, required_keys.contains(&key.as_str()), out);
        }
    }
    if let Some(items) = schema.get("items") {
        flatten_into(items, &format!("{path}[]"), false, out);
    }
}

/// The published field list for `schema_name`, from the fixture.
pub fn published_fields(schema_name: &str) -> BTreeMap<String, FieldLine> {
    let text = include_str!("../fixtures/foxglove_published_fields.tsv");
    text.lines()
        .filter(|l| !l.starts_with('#') && !l.trim().is_empty())
        .filter_map(|l| {
            let cols: Vec<&str> = l.split('\t').collect();
            (cols.len() == 4 && cols[0] == schema_name).then(|| {
                (
                    cols[1].to_owned(),
                    FieldLine {
                        ty: cols[2].to_owned(),
                        required: cols[3] == "required",
                    },
                )
            })
        })
        .collect()
}

/// A message read back from a log.
#[derive(Debug, Clone)]
pub struct ReadMessage {
    pub topic: String,
    pub schema_name: String,
    pub schema_encoding: String,
    pub schema: Value,
    pub message_encoding: String,
    pub log_time: u64,
    pub publish_time: u64,
    pub sequence: u32,
    pub json: Value,
}

/// Reads every message of a complete log, failing on any error.
pub fn read_messages(bytes: &[u8]) -> Vec<ReadMessage> {
    mcap::MessageStream::new(bytes)
        .expect("open message stream")
        .map(|m| to_read_message(m.expect("read message")))
        .collect()
}

pub fn to_read_message(m: mcap::Message<'_>) -> ReadMessage {
    let schema = m
        .channel
        .schema
        .as_ref()
        .expect("every channel has a schema");
    ReadMessage {
        topic: m.channel.topic.clone(),
        schema_name: schema.name.clone(),
        schema_encoding: schema.encoding.clone(),
        schema: serde_json::from_slice(&schema.data).expect("schema is JSON"),
        message_encoding: m.channel.message_encoding.clone(),
        log_time: m.log_time,
        publish_time: m.publish_time,
        sequence: m.sequence,
        json: serde_json::from_slice(&m.data).expect("message is JSON"),
    }
}

/// Every `timestamp` object anywhere in `value`, as ns.
pub fn timestamps_ns(value: &Value) -> Vec<u64> {
    let mut out = Vec::new();
    collect_timestamps(value, &mut out);
    out
}

fn collect_timestamps(value: &Value, out: &mut Vec<u64>) {
    match value {
        Value::Object(obj) => {
            for (k, v) in obj {
                if k == "timestamp" {
                    let sec = v["sec"].as_u64().expect("timestamp.sec");
                    let nsec = v["nsec"].as_u64().expect("timestamp.nsec");
                    out.push(sec * 1_000_000_000 + nsec);
                } else {
                    collect_timestamps(v, out);
                }
            }
        }
        Value::Array(items) => items.iter().for_each(|v| collect_timestamps(v, out)),
        _ => {}
    }
}

pub fn read_file(path: &Path) -> Vec<u8> {
    std::fs::read(path).unwrap_or_else(|e| panic!("read {}: {e}", path.display()))
}
