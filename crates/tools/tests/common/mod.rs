//! Shared checks for the logger tests: a JSON Schema validator for the keywords the embedded
//! schemas use, a check of the well-known channels against Foxglove's SDK, and MCAP reading
//! helpers.

#![allow(dead_code)]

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

/// A message read back from a log.
#[derive(Debug, Clone)]
pub struct ReadMessage {
    pub topic: String,
    pub schema_name: String,
    pub schema_encoding: String,
    /// The JSON Schema, parsed (`Null` for a protobuf channel).
    pub schema: Value,
    pub schema_data: Vec<u8>,
    pub message_encoding: String,
    pub log_time: u64,
    pub publish_time: u64,
    pub sequence: u32,
    /// The message, parsed (`Null` for a protobuf channel).
    pub json: Value,
    pub data: Vec<u8>,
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
    let json = m.channel.message_encoding == "json";
    ReadMessage {
        topic: m.channel.topic.clone(),
        schema_name: schema.name.clone(),
        schema_encoding: schema.encoding.clone(),
        schema: if schema.encoding == "jsonschema" {
            serde_json::from_slice(&schema.data).expect("schema is JSON")
        } else {
            Value::Null
        },
        schema_data: schema.data.to_vec(),
        message_encoding: m.channel.message_encoding.clone(),
        log_time: m.log_time,
        publish_time: m.publish_time,
        sequence: m.sequence,
        json: if json {
            serde_json::from_slice(&m.data).expect("message is JSON")
        } else {
            Value::Null
        },
        data: m.data.to_vec(),
    }
}

/// The message as Foxglove's SDK type `T`, checked against the SDK: the channel's schema
/// (name, encoding, descriptor bytes) and message encoding are `T`'s, and the message decodes
/// as `T` and encodes back to the same bytes, so it holds nothing the schema does not declare.
pub fn decode_as<T>(m: &ReadMessage) -> Result<T, String>
where
    T: foxglove::Encode + prost::Message + Default,
{
    let sdk = T::get_schema().ok_or("the SDK type has no schema")?;
    if (m.schema_name.as_str(), m.schema_encoding.as_str()) != (&sdk.name, &sdk.encoding) {
        return Err(format!(
            "{}: schema {} ({}), the SDK's is {} ({})",
            m.topic, m.schema_name, m.schema_encoding, sdk.name, sdk.encoding
        ));
    }
    if m.schema_data != *sdk.data {
        return Err(format!("{}: schema bytes are not the SDK's", m.topic));
    }
    if m.message_encoding != T::get_message_encoding() {
        return Err(format!(
            "{}: message encoding {}",
            m.topic, m.message_encoding
        ));
    }
    let msg = T::decode(m.data.as_slice()).map_err(|e| format!("{}: {e}", m.topic))?;
    if msg.encode_to_vec() != m.data {
        return Err(format!(
            "{}: bytes the schema does not account for",
            m.topic
        ));
    }
    Ok(msg)
}

/// Checks a message of a well-known channel ([`decode_as`] the type its schema names) and
/// returns every timestamp in it, as ns.
pub fn well_known_timestamps(m: &ReadMessage) -> Result<Vec<u64>, String> {
    use foxglove::schemas::{FrameTransforms, Log, SceneUpdate};
    let ns = |t: &Option<foxglove::schemas::Timestamp>| t.map_or(u64::MAX, |t| t.total_nanos());
    Ok(match m.schema_name.as_str() {
        "foxglove.FrameTransforms" => decode_as::<FrameTransforms>(m)?
            .transforms
            .iter()
            .map(|t| ns(&t.timestamp))
            .collect(),
        "foxglove.SceneUpdate" => {
            let u = decode_as::<SceneUpdate>(m)?;
            let entities = u.entities.iter().map(|e| ns(&e.timestamp));
            entities
                .chain(u.deletions.iter().map(|d| ns(&d.timestamp)))
                .collect()
        }
        "foxglove.Log" => vec![ns(&decode_as::<Log>(m)?.timestamp)],
        other => return Err(format!("{}: {other} is not a well-known schema", m.topic)),
    })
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
