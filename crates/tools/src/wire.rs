//! JSON encoding of the input types, in the layout of the schemas in [`crate::schema`].
//!
//! Every `timestamp` field is the message's log time: the caller never supplies one, so they
//! cannot disagree.

use serde::Serialize;
use serde::ser::{SerializeMap, Serializer};

use crate::records::{CommandRecord, LogEvent};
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

#[derive(Serialize)]
struct Duration {
    sec: i64,
    nsec: u32,
}

#[derive(Serialize)]
struct Vec3 {
    x: f64,
    y: f64,
    z: f64,
}

#[derive(Serialize)]
struct Quat {
    x: f64,
    y: f64,
    z: f64,
    w: f64,
}

impl Quat {
    /// Rotation by `theta` (rad) about +z.
    fn yaw(theta: f64) -> Self {
        let half = 0.5 * theta;
        Self {
            x: 0.0,
            y: 0.0,
            z: half.sin(),
            w: half.cos(),
        }
    }
}

#[derive(Serialize)]
struct Pose {
    position: Vec3,
    orientation: Quat,
}

impl Pose {
    fn planar(p: [f64; 2], z: f64, theta: f64) -> Self {
        Self {
            position: Vec3 {
                x: p[0],
                y: p[1],
                z,
            },
            orientation: Quat::yaw(theta),
        }
    }
}

#[derive(Serialize, Clone, Copy)]
struct Color {
    r: f64,
    g: f64,
    b: f64,
    a: f64,
}

impl From<Rgba> for Color {
    fn from(c: Rgba) -> Self {
        Self {
            r: c.r,
            g: c.g,
            b: c.b,
            a: c.a,
        }
    }
}

#[derive(Serialize)]
struct FrameTransformsMsg<'a> {
    transforms: Vec<FrameTransformMsg<'a>>,
}

#[derive(Serialize)]
struct FrameTransformMsg<'a> {
    timestamp: Time,
    parent_frame_id: &'a str,
    child_frame_id: &'a str,
    translation: Vec3,
    rotation: Quat,
}

/// `foxglove.FrameTransforms` at log time `t_ns`.
pub(crate) fn frame_transforms(t_ns: u64, transforms: &[FrameTransform]) -> Vec<u8> {
    let timestamp = Time::from_ns(t_ns);
    let msg = FrameTransformsMsg {
        transforms: transforms
            .iter()
            .map(|tf| FrameTransformMsg {
                timestamp,
                parent_frame_id: &tf.parent,
                child_frame_id: &tf.child,
                translation: Vec3 {
                    x: tf.x,
                    y: tf.y,
                    z: 0.0,
                },
                rotation: Quat::yaw(tf.theta),
            })
            .collect(),
    };
    to_json(&msg)
}

#[derive(Serialize)]
struct SceneUpdateMsg<'a> {
    deletions: Vec<DeletionMsg<'a>>,
    entities: Vec<EntityMsg<'a>>,
}

#[derive(Serialize)]
struct DeletionMsg<'a> {
    timestamp: Time,
    #[serde(rename = "type")]
    kind: u8,
    id: &'a str,
}

#[derive(Serialize)]
struct KeyValue<'a> {
    key: &'a str,
    value: &'a str,
}

#[derive(Serialize)]
struct ArrowMsg {
    pose: Pose,
    shaft_length: f64,
    shaft_diameter: f64,
    head_length: f64,
    head_diameter: f64,
    color: Color,
}

#[derive(Serialize)]
struct CubeMsg {
    pose: Pose,
    size: Vec3,
    color: Color,
}

#[derive(Serialize)]
struct CylinderMsg {
    pose: Pose,
    size: Vec3,
    bottom_scale: f64,
    top_scale: f64,
    color: Color,
}

#[derive(Serialize)]
struct LineMsg {
    #[serde(rename = "type")]
    kind: u8,
    pose: Pose,
    thickness: f64,
    scale_invariant: bool,
    points: Vec<Vec3>,
    color: Color,
    colors: [Color; 0],
    indices: [u32; 0],
}

#[derive(Serialize)]
struct TextMsg<'a> {
    pose: Pose,
    billboard: bool,
    font_size: f64,
    scale_invariant: bool,
    color: Color,
    text: &'a str,
}

#[derive(Serialize)]
struct EntityMsg<'a> {
    timestamp: Time,
    frame_id: &'a str,
    id: &'a str,
    lifetime: Duration,
    frame_locked: bool,
    metadata: Vec<KeyValue<'a>>,
    arrows: Vec<ArrowMsg>,
    cubes: Vec<CubeMsg>,
    spheres: [CubeMsg; 0],
    cylinders: Vec<CylinderMsg>,
    lines: Vec<LineMsg>,
    triangles: [u8; 0],
    texts: Vec<TextMsg<'a>>,
    models: [u8; 0],
}

/// Foxglove's `SceneEntityDeletionType.MATCHING_ID`.
const DELETE_MATCHING_ID: u8 = 0;
/// Foxglove's `LineType.LINE_STRIP` and `LINE_LOOP`.
const LINE_STRIP: u8 = 0;
const LINE_LOOP: u8 = 1;
/// Arrow head length as a fraction of the whole arrow, so that short plumes stay arrows.
const HEAD_FRACTION: f64 = 0.3;

/// `foxglove.SceneUpdate` at log time `t_ns`.
pub(crate) fn scene_update(t_ns: u64, update: &SceneUpdate) -> Vec<u8> {
    let timestamp = Time::from_ns(t_ns);
    let mut entities = Vec::with_capacity(update.entities.len());
    for entity in &update.entities {
        let mut msg = EntityMsg {
            timestamp,
            frame_id: &entity.frame_id,
            id: &entity.id,
            // Zero lifetime: shown until replaced by id, so a dropped update leaves the last one.
            lifetime: Duration { sec: 0, nsec: 0 },
            frame_locked: true,
            metadata: entity
                .metadata
                .iter()
                .map(|(k, v)| KeyValue { key: k, value: v })
                .collect(),
            arrows: Vec::new(),
            cubes: Vec::new(),
            spheres: [],
            cylinders: Vec::new(),
            lines: Vec::new(),
            triangles: [],
            texts: Vec::new(),
            models: [],
        };
        for primitive in &entity.primitives {
            match primitive {
                Primitive::Disk(d) => msg.cylinders.push(CylinderMsg {
                    pose: Pose::planar(d.center, d.z + 0.5 * d.height, 0.0),
                    size: Vec3 {
                        x: 2.0 * d.radius,
                        y: 2.0 * d.radius,
                        z: d.height,
                    },
                    bottom_scale: 1.0,
                    top_scale: 1.0,
                    color: d.color.into(),
                }),
                Primitive::Rectangle(r) => msg.cubes.push(CubeMsg {
                    pose: Pose::planar(r.center, r.z + 0.5 * r.height, r.theta),
                    size: Vec3 {
                        x: r.length,
                        y: r.width,
                        z: r.height,
                    },
                    color: r.color.into(),
                }),
                Primitive::Polyline(l) => msg.lines.push(LineMsg {
                    kind: if l.closed { LINE_LOOP } else { LINE_STRIP },
                    pose: Pose::planar([0.0, 0.0], 0.0, 0.0),
                    thickness: l.thickness,
                    scale_invariant: false,
                    points: l
                        .points
                        .iter()
                        .map(|p| Vec3 {
                            x: p[0],
                            y: p[1],
                            z: l.z,
                        })
                        .collect(),
                    color: l.color.into(),
                    colors: [],
                    indices: [],
                }),
                Primitive::Arrow(a) => {
                    let length = a.length.max(0.0);
                    let head_length = HEAD_FRACTION * length;
                    msg.arrows.push(ArrowMsg {
                        pose: Pose::planar(a.tail, a.z, a.theta),
                        shaft_length: length - head_length,
                        shaft_diameter: a.diameter,
                        head_length,
                        head_diameter: 2.0 * a.diameter,
                        color: a.color.into(),
                    });
                }
                Primitive::Label(l) => msg.texts.push(TextMsg {
                    pose: Pose::planar(l.position, l.z, 0.0),
                    billboard: true,
                    font_size: l.font_size,
                    scale_invariant: false,
                    color: l.color.into(),
                    text: &l.text,
                }),
            }
        }
        entities.push(msg);
    }
    let msg = SceneUpdateMsg {
        deletions: update
            .deletions
            .iter()
            .map(|id| DeletionMsg {
                timestamp,
                kind: DELETE_MATCHING_ID,
                id,
            })
            .collect(),
        entities,
    };
    to_json(&msg)
}

#[derive(Serialize)]
struct LogMsg<'a> {
    timestamp: Time,
    level: u8,
    message: &'a str,
    name: &'a str,
    file: &'a str,
    line: u32,
}

/// `foxglove.Log` at log time `t_ns`.
pub(crate) fn log(t_ns: u64, event: &LogEvent) -> Vec<u8> {
    to_json(&LogMsg {
        timestamp: Time::from_ns(t_ns),
        level: event.severity.foxglove_level(),
        message: &event.message,
        name: &event.source,
        file: "",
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
