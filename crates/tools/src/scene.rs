//! Plain input types for the 3D view: frame transforms and scene entities.
//!
//! Everything is planar: positions are in the table plane of the named frame, angles are about
//! +z, and a `z` (m) lifts a primitive above the table so that layers do not fight for the same
//! pixels. Lengths are metres, angles radians.

use std::borrow::Cow;

/// A frame or entity name. `&'static str` for fixed names, `String` for generated ones.
pub type Name = Cow<'static, str>;

/// A planar pose of frame `child` in frame `parent` (Foxglove applies translation, then rotation).
#[derive(Debug, Clone, PartialEq)]
pub struct FrameTransform {
    /// Parent frame id, e.g. `world`.
    pub parent: Name,
    /// Child frame id, e.g. `base`.
    pub child: Name,
    /// Child origin along parent x (m).
    pub x: f64,
    /// Child origin along parent y (m).
    pub y: f64,
    /// Child x axis angle from parent x axis, about +z (rad).
    pub theta: f64,
}

impl FrameTransform {
    /// A transform from `parent` to `child` at (`x`, `y`) (m) rotated by `theta` (rad).
    pub fn new(
        parent: impl Into<Name>,
        child: impl Into<Name>,
        x: f64,
        y: f64,
        theta: f64,
    ) -> Self {
        Self {
            parent: parent.into(),
            child: child.into(),
            x,
            y,
            theta,
        }
    }
}

/// A colour, each channel in 0..=1.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rgba {
    /// Red, 0..=1.
    pub r: f64,
    /// Green, 0..=1.
    pub g: f64,
    /// Blue, 0..=1.
    pub b: f64,
    /// Opacity, 0 (invisible) ..= 1 (opaque).
    pub a: f64,
}

impl Rgba {
    /// A colour from its channels, each 0..=1.
    pub const fn new(r: f64, g: f64, b: f64, a: f64) -> Self {
        Self { r, g, b, a }
    }
    /// The same colour with opacity `a` (0..=1).
    pub const fn with_alpha(self, a: f64) -> Self {
        Self { a, ..self }
    }
    pub const WHITE: Self = Self::new(1.0, 1.0, 1.0, 1.0);
    pub const GREY: Self = Self::new(0.5, 0.5, 0.5, 1.0);
    pub const DARK_GREY: Self = Self::new(0.25, 0.25, 0.25, 1.0);
    pub const RED: Self = Self::new(0.9, 0.15, 0.1, 1.0);
    pub const GREEN: Self = Self::new(0.1, 0.75, 0.2, 1.0);
    pub const BLUE: Self = Self::new(0.15, 0.35, 0.9, 1.0);
    pub const YELLOW: Self = Self::new(0.95, 0.8, 0.1, 1.0);
    pub const ORANGE: Self = Self::new(1.0, 0.55, 0.1, 1.0);
    pub const CYAN: Self = Self::new(0.1, 0.8, 0.9, 1.0);
    pub const MAGENTA: Self = Self::new(0.85, 0.2, 0.8, 1.0);
}

/// A flat cylinder standing on the plane at height `z`: the base, a gripper, a cup, a disk object.
#[derive(Debug, Clone, PartialEq)]
pub struct Disk {
    /// Centre in the entity's frame (m).
    pub center: [f64; 2],
    /// Radius (m).
    pub radius: f64,
    /// Height of the bottom face above the plane (m).
    pub z: f64,
    /// Thickness along +z (m).
    pub height: f64,
    pub color: Rgba,
}

/// A box standing on the plane at height `z`: a link, the table slab, an edge rail, a box object.
#[derive(Debug, Clone, PartialEq)]
pub struct Rectangle {
    /// Centre in the entity's frame (m).
    pub center: [f64; 2],
    /// Rotation of the box's length axis from the frame's x axis, about +z (rad).
    pub theta: f64,
    /// Extent along its own x axis (m).
    pub length: f64,
    /// Extent along its own y axis (m).
    pub width: f64,
    /// Height of the bottom face above the plane (m).
    pub z: f64,
    /// Thickness along +z (m).
    pub height: f64,
    pub color: Rgba,
}

/// A line through points at height `z`: a desired trajectory, a tip path, an outline.
#[derive(Debug, Clone, PartialEq)]
pub struct Polyline {
    /// Vertices in the entity's frame (m).
    pub points: Vec<[f64; 2]>,
    /// Join the last point back to the first.
    pub closed: bool,
    /// Height above the plane (m).
    pub z: f64,
    /// Line width: m, or pixels when `scale_invariant` (the same width at any zoom).
    pub thickness: f64,
    pub scale_invariant: bool,
    pub color: Rgba,
}

/// An arrow at height `z`: a thruster plume (length sized by thrust), a force, a velocity.
#[derive(Debug, Clone, PartialEq)]
pub struct Arrow {
    /// Tail point in the entity's frame (m).
    pub tail: [f64; 2],
    /// Direction of the arrow from the frame's x axis, about +z (rad).
    pub theta: f64,
    /// Overall length, tail to tip (m); zero draws nothing.
    pub length: f64,
    /// Shaft diameter (m); the head is twice as wide.
    pub diameter: f64,
    /// Height above the plane (m).
    pub z: f64,
    pub color: Rgba,
}

/// A text label at height `z` that always faces the camera.
#[derive(Debug, Clone, PartialEq)]
pub struct Label {
    /// Anchor in the entity's frame (m).
    pub position: [f64; 2],
    /// Height above the plane (m).
    pub z: f64,
    pub text: String,
    /// Letter height (m).
    pub font_size: f64,
    pub color: Rgba,
}

/// One drawable piece of a scene entity.
#[derive(Debug, Clone, PartialEq)]
pub enum Primitive {
    Disk(Disk),
    Rectangle(Rectangle),
    Polyline(Polyline),
    Arrow(Arrow),
    Label(Label),
}

impl From<Disk> for Primitive {
    fn from(p: Disk) -> Self {
        Self::Disk(p)
    }
}
impl From<Rectangle> for Primitive {
    fn from(p: Rectangle) -> Self {
        Self::Rectangle(p)
    }
}
impl From<Polyline> for Primitive {
    fn from(p: Polyline) -> Self {
        Self::Polyline(p)
    }
}
impl From<Arrow> for Primitive {
    fn from(p: Arrow) -> Self {
        Self::Arrow(p)
    }
}
impl From<Label> for Primitive {
    fn from(p: Label) -> Self {
        Self::Label(p)
    }
}

/// A named thing in the scene, drawn in `frame_id` and following that frame as it moves.
///
/// Foxglove replaces an entity by `id` on each update, so keep ids stable across a run (e.g.
/// `base`, `arm0.link1`, `thruster3`) and re-send the entity to change it.
#[derive(Debug, Clone, PartialEq)]
pub struct SceneEntity {
    /// Stable identifier, unique on the topic.
    pub id: Name,
    /// Frame the primitives are drawn in; a transform on `/tf` must reach it from `world`.
    pub frame_id: Name,
    pub primitives: Vec<Primitive>,
    /// Key/value pairs shown when the entity is selected (e.g. gripper state).
    pub metadata: Vec<(Name, String)>,
}

impl SceneEntity {
    /// An empty entity `id` drawn in `frame_id`.
    pub fn new(id: impl Into<Name>, frame_id: impl Into<Name>) -> Self {
        Self {
            id: id.into(),
            frame_id: frame_id.into(),
            primitives: Vec::new(),
            metadata: Vec::new(),
        }
    }

    /// This entity with one more primitive.
    #[must_use]
    pub fn with(mut self, primitive: impl Into<Primitive>) -> Self {
        self.primitives.push(primitive.into());
        self
    }

    /// This entity with one more metadata pair.
    #[must_use]
    pub fn with_metadata(mut self, key: impl Into<Name>, value: impl Into<String>) -> Self {
        self.metadata.push((key.into(), value.into()));
        self
    }
}

/// Entities to add or replace and entity ids to remove, all at one log time.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct SceneUpdate {
    pub entities: Vec<SceneEntity>,
    /// Ids of entities to remove (e.g. a released object's grasp marker).
    pub deletions: Vec<Name>,
}

impl SceneUpdate {
    /// An update of `entities`, deleting none.
    pub fn of(entities: Vec<SceneEntity>) -> Self {
        Self {
            entities,
            deletions: Vec::new(),
        }
    }
}
