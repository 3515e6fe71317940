//! Message encoding: the Foxglove well-known topics (`/tf`, `/scene`, `/events`) as the SDK's
//! protobuf types, the project's own channels as JSON in the layout of [`crate::schema`].
//!
//! Every `timestamp` field is the time the logger is given for it: the message's log time, or
//! for a `*_stamped` call the message's own time (a downlinked report's on-board time).

use foxglove::Encode;
use foxglove::schemas::{
    ArrowPrimitive, Color, CubePrimitive, CylinderPrimitive, Duration, KeyValuePair, LinePrimitive,
    Log, Point3, Pose, Quaternion, SceneEntity, SceneEntityDeletion, TextPrimitive, Timestamp,
    Vector3, line_primitive, log, scene_entity_deletion,
};
use serde::Serialize;
use serde::ser::{SerializeMap, Serializer};

use crate::records::{CommandRecord, LogEvent, Severity};
use crate::scene::{FrameTransform, Primitive, Rgba, SceneUpdate};
use crate::telemetry::{FieldKind, TelemetrySpec};

const NANOS_PER_SEC: u64 = 1_000_000_000;

#[derive(Serialize, Clone, Copy)]
struct Time {
    sec: u64,
    nsec: u32,
}

impl Time {
    fn from_ns(t_ns: u64) -> Self {
        Self {
            sec: t_ns / NANOS_PER_SEC,
            // Always < 1e9, so it fits.
            nsec: (t_ns % NANOS_PER_SEC) as u32,
        }
    }
}

/// Foxglove's timestamp of log time `t_ns`; past 2106 (u32 seconds) it saturates.
fn timestamp(t_ns: u64) -> Timestamp {
    let t = Time::from_ns(t_ns);
    u32::try_from(t.sec)
        .ok()
        .and_then(|sec| Timestamp::new_checked(sec, t.nsec))
        .unwrap_or(Timestamp::MAX)
}

fn vector3(x: f64, y: f64, z: f64) -> Option<Vector3> {
    Some(Vector3 { x, y, z })
}

/// Rotation by `theta` (rad) about +z.
fn yaw(theta: f64) -> Option<Quaternion> {
    let half = 0.5 * theta;
    Some(Quaternion {
        x: 0.0,
        y: 0.0,
        z: half.sin(),
        w: half.cos(),
    })
}

fn planar(p: [f64; 2], z: f64, theta: f64) -> Option<Pose> {
    Some(Pose {
        position: vector3(p[0], p[1], z),
        orientation: yaw(theta),
    })
}

fn color(c: Rgba) -> Option<Color> {
    Some(Color {
        r: c.r,
        g: c.g,
        b: c.b,
        a: c.a,
    })
}

/// The SDK's protobuf encoding of `msg`.
fn protobuf<T: Encode>(msg: &T) -> Vec<u8> {
    let mut buf = Vec::with_capacity(msg.encoded_len().unwrap_or(0));
    // Encoding fails only for want of buffer space, which a Vec never lacks.
    if msg.encode(&mut buf).is_err() {
        buf.clear();
    }
    buf
}

/// `foxglove.FrameTransforms` at log time `t_ns`.
pub(crate) fn frame_transforms(t_ns: u64, transforms: &[FrameTransform]) -> Vec<u8> {
    let timestamp = Some(timestamp(t_ns));
    protobuf(&foxglove::schemas::FrameTransforms {
        transforms: transforms
            .iter()
            .map(|tf| foxglove::schemas::FrameTransform {
                timestamp,
                parent_frame_id: tf.parent.to_string(),
                child_frame_id: tf.child.to_string(),
                translation: vector3(tf.x, tf.y, 0.0),
                rotation: yaw(tf.theta),
            })
            .collect(),
    })
}

/// Arrow head length as a fraction of the whole arrow, so that short plumes stay arrows.
const HEAD_FRACTION: f64 = 0.3;

/// `foxglove.SceneUpdate` at log time `t_ns`.
pub(crate) fn scene_update(t_ns: u64, update: &SceneUpdate) -> Vec<u8> {
    let timestamp = Some(timestamp(t_ns));
    let mut entities = Vec::with_capacity(update.entities.len());
    for entity in &update.entities {
        let mut msg = SceneEntity {
            timestamp,
            frame_id: entity.frame_id.to_string(),
            id: entity.id.to_string(),
            // Zero lifetime: shown until replaced by id, so a dropped update leaves the last one.
            lifetime: Some(Duration::default()),
            frame_locked: true,
            metadata: entity
                .metadata
                .iter()
                .map(|(k, v)| KeyValuePair {
                    key: k.to_string(),
                    value: v.clone(),
                })
                .collect(),
            ..SceneEntity::default()
        };
        for primitive in &entity.primitives {
            match primitive {
                Primitive::Disk(d) => msg.cylinders.push(CylinderPrimitive {
                    pose: planar(d.center, d.z + 0.5 * d.height, 0.0),
                    size: vector3(2.0 * d.radius, 2.0 * d.radius, d.height),
                    bottom_scale: 1.0,
                    top_scale: 1.0,
                    color: color(d.color),
                }),
                Primitive::Rectangle(r) => msg.cubes.push(CubePrimitive {
                    pose: planar(r.center, r.z + 0.5 * r.height, r.theta),
                    size: vector3(r.length, r.width, r.height),
                    color: color(r.color),
                }),
                Primitive::Polyline(l) => msg.lines.push(LinePrimitive {
                    r#type: if l.closed {
                        line_primitive::Type::LineLoop
                    } else {
                        line_primitive::Type::LineStrip
                    } as i32,
                    pose: planar([0.0, 0.0], 0.0, 0.0),
                    thickness: l.thickness,
                    scale_invariant: l.scale_invariant,
                    points: l
                        .points
                        .iter()
                        .map(|p| Point3 {
                            x: p[0],
                            y: p[1],
                            z: l.z,
                        })
                        .collect(),
                    color: color(l.color),
                    colors: Vec::new(),
                    indices: Vec::new(),
                }),
                Primitive::Arrow(a) => {
                    let length = a.length.max(0.0);
                    let head_length = HEAD_FRACTION * length;
                    msg.arrows.push(ArrowPrimitive {
                        pose: planar(a.tail, a.z, a.theta),
                        shaft_length: length - head_length,
                        shaft_diameter: a.diameter,
                        head_length,
                        head_diameter: 2.0 * a.diameter,
                        color: color(a.color),
                    });
                }
                Primitive::Label(l) => msg.texts.push(TextPrimitive {
                    pose: planar(l.position, l.z, 0.0),
                    billboard: true,
                    font_size: l.font_size,
                    scale_invariant: false,
                    color: color(l.color),
                    text: l.text.clone(),
                }),
            }
        }
        entities.push(msg);
    }
    protobuf(&foxglove::schemas::SceneUpdate {
        deletions: update
            .deletions
            .iter()
            .map(|id| SceneEntityDeletion {
                timestamp,
                r#type: scene_entity_deletion::Type::MatchingId as i32,
                id: id.to_string(),
            })
            .collect(),
        entities,
    })
}

fn level(severity: Severity) -> log::Level {
    match severity {
        Severity::Debug => log::Level::Debug,
        Severity::Info => log::Level::Info,
        Severity::Warning => log::Level::Warning,
        Severity::Error => log::Level::Error,
        Severity::Fatal => log::Level::Fatal,
    }
}

/// `foxglove.Log` at log time `t_ns`.
pub(crate) fn log(t_ns: u64, event: &LogEvent) -> Vec<u8> {
    protobuf(&Log {
        timestamp: Some(timestamp(t_ns)),
        level: level(event.severity) as i32,
        message: event.message.clone(),
        name: event.source.to_string(),
        file: String::new(),
        line: 0,
    })
}

#[derive(Serialize)]
struct CommandMsg<'a> {
    timestamp: Time,
    sequence: u32,
    command: &'a str,
    arguments: &'a str,
    stage: u8,
    stage_name: &'a str,
    reason: &'a str,
}

/// `freeflyer.CommandRecord` at log time `t_ns`.
pub(crate) fn command(t_ns: u64, record: &CommandRecord) -> Vec<u8> {
    to_json(&CommandMsg {
        timestamp: Time::from_ns(t_ns),
        sequence: record.sequence,
        command: &record.command,
        arguments: &record.arguments,
        stage: record.stage.code(),
        stage_name: record.stage.name(),
        reason: &record.reason,
    })
}

#[derive(Serialize)]
struct EventRow<'a> {
    time: f64,
    level: &'static str,
    source: String,
    message: &'a str,
}

#[derive(Serialize)]
struct EventHistoryMsg<'a> {
    timestamp: Time,
    events: Vec<EventRow<'a>>,
}

/// `freeflyer.EventHistory` at log time `t_ns`.
pub(crate) fn event_history(t_ns: u64, events: &[(f64, LogEvent)]) -> Vec<u8> {
    to_json(&EventHistoryMsg {
        timestamp: Time::from_ns(t_ns),
        events: events
            .iter()
            .map(|(time, e)| EventRow {
                time: to_microsecond(*time),
                level: match e.severity {
                    Severity::Debug => "debug",
                    Severity::Info => "info",
                    Severity::Warning => "warning",
                    Severity::Error => "error",
                    Severity::Fatal => "fatal",
                },
                source: e.source.to_string(),
                message: &e.message,
            })
            .collect(),
    })
}

/// `t` (s) rounded to the microsecond: a table shows 12.556 for an event at tick 12 556, not the
/// 12.556000000000001 that the tick times the period leaves (the on-board clock counts in µs at
/// best).
fn to_microsecond(t: f64) -> f64 {
    (t * 1e6).round() / 1e6
}

/// A telemetry sample: `values` laid out as `spec.fields` (length checked by the caller).
struct TelemetryMsg<'a> {
    t_ns: u64,
    spec: &'a TelemetrySpec,
    values: &'a [f64],
}

impl Serialize for TelemetryMsg<'_> {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        let mut map = serializer.serialize_map(None)?;
        map.serialize_entry("timestamp", &Time::from_ns(self.t_ns))?;
        let mut rest = self.values;
        for field in &self.spec.fields {
            let (head, tail) = rest.split_at(field.width().min(rest.len()));
            rest = tail;
            match &field.kind {
                FieldKind::Scalar => map.serialize_entry(&field.name, &head.first())?,
                FieldKind::Array(_) => map.serialize_entry(&field.name, head)?,
                FieldKind::Enumeration(names) => {
                    let v = head.first().copied().unwrap_or(f64::NAN);
                    // Out-of-range or fractional codes are written as null: visible, not wrong.
                    let index = (v >= 0.0 && v.fract() == 0.0 && (v as usize) < names.len())
                        .then_some(v as usize);
                    map.serialize_entry(&field.name, &index)?;
                    map.serialize_entry(
                        &format!("{}_name", field.name),
                        &index.map(|i| names[i].as_str()),
                    )?;
                }
            }
        }
        map.end()
    }
}

/// A telemetry sample for `spec` at log time `t_ns`. Non-finite numbers become `null`.
pub(crate) fn telemetry(t_ns: u64, spec: &TelemetrySpec, values: &[f64]) -> Vec<u8> {
    to_json(&TelemetryMsg { t_ns, spec, values })
}

fn to_json<T: Serialize>(msg: &T) -> Vec<u8> {
    // Serializing these plain structs into a Vec cannot fail: no maps with non-string keys, no
    // I/O. Non-finite floats are written as null by serde_json.
    serde_json::to_vec(msg).unwrap_or_default()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn severities_are_foxglove_levels() {
        for s in [
            Severity::Debug,
            Severity::Info,
            Severity::Warning,
            Severity::Error,
            Severity::Fatal,
        ] {
            assert_eq!(level(s) as i32, i32::from(s.foxglove_level()), "{s:?}");
        }
    }

    #[test]
    fn timestamps_split_log_time_and_saturate() {
        let t = timestamp(3_000_000_007);
        assert_eq!((t.sec(), t.nsec()), (3, 7));
        assert_eq!(timestamp(u64::MAX), Timestamp::MAX);
    }

    #[test]
    fn history_rows_show_their_time_to_the_microsecond() {
        let t = 12_556.0 * 0.001;
        assert_ne!(t.to_string(), "12.556", "the product itself is not 12.556");
        let event = LogEvent::new(Severity::Info, "fsw", "mode_changed");
        let json: serde_json::Value =
            serde_json::from_slice(&event_history(0, &[(t, event)])).unwrap();
        assert_eq!(json["events"][0]["time"].to_string(), "12.556");
        assert_eq!(to_microsecond(1.000_000_4), 1.0);
        assert_eq!(to_microsecond(1.000_000_6), 1.000_001);
    }
}
