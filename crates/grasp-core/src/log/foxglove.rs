//! The Foxglove message types the 3D replay needs, as serde structs for JSON encoding, and
//! their JSON Schemas.
//!
//! Field names follow Foxglove's published schemas (`foxglove.FrameTransforms`,
//! `foxglove.SceneUpdate`, `foxglove.RawImage`); Foxglove recognises a channel by its schema
//! name, so the names in [`FRAME_TRANSFORMS`] etc. must stay exactly as they are. The schemas
//! keep only the fields this crate writes; primitive lists that stay empty (arrows, lines,
//! texts, models) are still written so that every reader finds the arrays it expects.

use serde::{Deserialize, Serialize};
use serde_json::{json, Value};

/// Schema name of the body-pose channel.
pub const FRAME_TRANSFORMS: &str = "foxglove.FrameTransforms";
/// Schema name of the scene channel.
pub const SCENE_UPDATE: &str = "foxglove.SceneUpdate";
/// Schema name of the depth-image channel.
pub const RAW_IMAGE: &str = "foxglove.RawImage";

/// A timestamp (`time`): whole seconds and nanoseconds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Time {
    /// Whole seconds.
    pub sec: u32,
    /// Nanoseconds, below 1e9.
    pub nsec: u32,
}

impl Time {
    /// The timestamp of a log time in nanoseconds (below 2^32 s, see
    /// [`sim_time_ns`](super::sim_time_ns)).
    pub fn from_ns(ns: u64) -> Self {
        Time {
            sec: (ns / 1_000_000_000).min(u64::from(u32::MAX)) as u32,
            nsec: (ns % 1_000_000_000) as u32,
        }
    }
}

/// A duration (`duration`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct Duration {
    /// Whole seconds.
    pub sec: i32,
    /// Nanoseconds, below 1e9.
    pub nsec: u32,
}

/// `foxglove.Vector3`, also used for `Point3` (same fields).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Vector3 {
    /// x component.
    pub x: f64,
    /// y component.
    pub y: f64,
    /// z component.
    pub z: f64,
}

/// `foxglove.Quaternion`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Quaternion {
    /// x value.
    pub x: f64,
    /// y value.
    pub y: f64,
    /// z value.
    pub z: f64,
    /// w value.
    pub w: f64,
}

/// `foxglove.Pose`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Pose {
    /// Position.
    pub position: Vector3,
    /// Orientation.
    pub orientation: Quaternion,
}

/// `foxglove.Color`, components 0-1.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Color {
    /// Red.
    pub r: f64,
    /// Green.
    pub g: f64,
    /// Blue.
    pub b: f64,
    /// Alpha (1 opaque).
    pub a: f64,
}

/// `foxglove.FrameTransform`: the pose of `child_frame_id` in `parent_frame_id`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FrameTransform {
    /// Time of the transform.
    pub timestamp: Time,
    /// Parent frame (always `world` here).
    pub parent_frame_id: String,
    /// Child frame (the body name).
    pub child_frame_id: String,
    /// Translation of the child frame in the parent frame.
    pub translation: Vector3,
    /// Rotation of the child frame in the parent frame.
    pub rotation: Quaternion,
}

/// `foxglove.FrameTransforms`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FrameTransforms {
    /// The transforms.
    pub transforms: Vec<FrameTransform>,
}

/// `foxglove.CubePrimitive`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CubePrimitive {
    /// Centre and orientation.
    pub pose: Pose,
    /// Full size along each axis.
    pub size: Vector3,
    /// Colour.
    pub color: Color,
}

/// `foxglove.SpherePrimitive`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SpherePrimitive {
    /// Centre and orientation.
    pub pose: Pose,
    /// Diameters along each axis.
    pub size: Vector3,
    /// Colour.
    pub color: Color,
}

/// `foxglove.CylinderPrimitive` (flat faces perpendicular to z).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CylinderPrimitive {
    /// Centre and orientation.
    pub pose: Pose,
    /// Bounding box: diameters in x and y, height in z.
    pub size: Vector3,
    /// Bottom face diameter over the bounding box's (1 for a cylinder).
    pub bottom_scale: f64,
    /// Top face diameter over the bounding box's (1 for a cylinder).
    pub top_scale: f64,
    /// Colour.
    pub color: Color,
}

/// `foxglove.TriangleListPrimitive`, indexed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TriangleListPrimitive {
    /// Origin of the points.
    pub pose: Pose,
    /// Vertices (`Point3`).
    pub points: Vec<Vector3>,
    /// Solid colour.
    pub color: Color,
    /// Per-vertex colours (empty: use `color`).
    pub colors: Vec<Color>,
    /// Three indices into `points` per triangle.
    pub indices: Vec<u32>,
}

/// `foxglove.KeyValuePair`.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct KeyValuePair {
    /// Key.
    pub key: String,
    /// Value.
    pub value: String,
}

/// `foxglove.SceneEntity`: one body's geometry in its own frame.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SceneEntity {
    /// Time of the entity.
    pub timestamp: Time,
    /// Frame the primitives are given in (the body's frame).
    pub frame_id: String,
    /// Identifier; a later entity with the same id replaces this one.
    pub id: String,
    /// Zero: stays until replaced or deleted.
    pub lifetime: Duration,
    /// True: follows `frame_id` as `/tf` moves it.
    pub frame_locked: bool,
    /// Extra key-value pairs.
    pub metadata: Vec<KeyValuePair>,
    /// Unused, always empty.
    pub arrows: Vec<Value>,
    /// Boxes.
    pub cubes: Vec<CubePrimitive>,
    /// Spheres (and capsule caps).
    pub spheres: Vec<SpherePrimitive>,
    /// Cylinders (and capsule shafts).
    pub cylinders: Vec<CylinderPrimitive>,
    /// Unused, always empty.
    pub lines: Vec<Value>,
    /// Convex hulls.
    pub triangles: Vec<TriangleListPrimitive>,
    /// Unused, always empty.
    pub texts: Vec<Value>,
    /// Unused, always empty.
    pub models: Vec<Value>,
}

/// `foxglove.SceneEntityDeletion`.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct SceneEntityDeletion {
    /// Entities older than this are deleted.
    pub timestamp: Time,
    /// 0: the entity with `id`; 1: all entities on the topic.
    #[serde(rename = "type")]
    pub kind: u8,
    /// The entity to delete.
    pub id: String,
}

/// `foxglove.SceneUpdate`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SceneUpdate {
    /// Entities to remove.
    pub deletions: Vec<SceneEntityDeletion>,
    /// Entities to add or replace.
    pub entities: Vec<SceneEntity>,
}

/// `foxglove.RawImage`, `data` base64 in JSON.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RawImage {
    /// Time of the image.
    pub timestamp: Time,
    /// Camera optical frame (+x right, +y down, +z into the image).
    pub frame_id: String,
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// Pixel encoding (`32FC1`: one little-endian f32 per pixel).
    pub encoding: String,
    /// Bytes per row.
    pub step: u32,
    /// The pixel bytes, base64.
    pub data: String,
}

impl RawImage {
    /// The pixels of a `32FC1` image, row by row; `None` if the encoding, sizes or base64 do
    /// not match.
    pub fn pixels_f32(&self) -> Option<Vec<f32>> {
        if self.encoding != "32FC1" {
            return None;
        }
        let bytes = super::base64::decode(&self.data)?;
        let (w, h, step) = (
            self.width as usize,
            self.height as usize,
            self.step as usize,
        );
        if step < w.checked_mul(4)? || bytes.len() != step.checked_mul(h)? {
            return None;
        }
        let mut out = Vec::with_capacity(w * h);
        for row in bytes.chunks_exact(step.max(1)).take(h) {
            for px in row[..w * 4].chunks_exact(4) {
                out.push(f32::from_le_bytes([px[0], px[1], px[2], px[3]]));
            }
        }
        Some(out)
    }
}

fn number() -> Value {
    json!({ "type": "number" })
}

fn time_schema() -> Value {
    json!({
        "type": "object",
        "title": "time",
        "properties": {
            "sec": { "type": "integer", "minimum": 0 },
            "nsec": { "type": "integer", "minimum": 0, "maximum": 999_999_999 }
        },
        "required": ["sec", "nsec"]
    })
}

fn duration_schema() -> Value {
    json!({
        "type": "object",
        "title": "duration",
        "properties": {
            "sec": { "type": "integer" },
            "nsec": { "type": "integer", "minimum": 0, "maximum": 999_999_999 }
        },
        "required": ["sec", "nsec"]
    })
}

fn vector3_schema(title: &str) -> Value {
    json!({
        "title": title,
        "type": "object",
        "properties": { "x": number(), "y": number(), "z": number() },
        "required": ["x", "y", "z"]
    })
}

fn quaternion_schema() -> Value {
    json!({
        "title": "foxglove.Quaternion",
        "type": "object",
        "properties": { "x": number(), "y": number(), "z": number(), "w": number() },
        "required": ["x", "y", "z", "w"]
    })
}

fn pose_schema() -> Value {
    json!({
        "title": "foxglove.Pose",
        "type": "object",
        "properties": {
            "position": vector3_schema("foxglove.Vector3"),
            "orientation": quaternion_schema()
        },
        "required": ["position", "orientation"]
    })
}

fn color_schema() -> Value {
    json!({
        "title": "foxglove.Color",
        "type": "object",
        "properties": { "r": number(), "g": number(), "b": number(), "a": number() },
        "required": ["r", "g", "b", "a"]
    })
}

fn array_of(items: Value) -> Value {
    json!({ "type": "array", "items": items })
}

fn frame_transform_schema() -> Value {
    json!({
        "title": "foxglove.FrameTransform",
        "type": "object",
        "properties": {
            "timestamp": time_schema(),
            "parent_frame_id": { "type": "string" },
            "child_frame_id": { "type": "string" },
            "translation": vector3_schema("foxglove.Vector3"),
            "rotation": quaternion_schema()
        },
        "required": ["timestamp", "parent_frame_id", "child_frame_id", "translation", "rotation"]
    })
}

/// JSON Schema of `foxglove.FrameTransforms`.
pub fn frame_transforms_schema() -> Value {
    json!({
        "title": FRAME_TRANSFORMS,
        "description": "An array of FrameTransform messages",
        "type": "object",
        "properties": { "transforms": array_of(frame_transform_schema()) },
        "required": ["transforms"]
    })
}

fn solid_schema(title: &str, extra: &[(&str, Value)]) -> Value {
    let mut properties = serde_json::Map::new();
    properties.insert("pose".into(), pose_schema());
    properties.insert("size".into(), vector3_schema("foxglove.Vector3"));
    for (key, value) in extra {
        properties.insert((*key).into(), value.clone());
    }
    properties.insert("color".into(), color_schema());
    let required: Vec<&String> = properties.keys().collect();
    json!({ "title": title, "type": "object", "properties": properties, "required": required })
}

fn scene_entity_schema() -> Value {
    let triangles = json!({
        "title": "foxglove.TriangleListPrimitive",
        "type": "object",
        "properties": {
            "pose": pose_schema(),
            "points": array_of(vector3_schema("foxglove.Point3")),
            "color": color_schema(),
            "colors": array_of(color_schema()),
            "indices": array_of(json!({ "type": "integer", "minimum": 0 }))
        },
        "required": ["pose", "points", "color", "colors", "indices"]
    });
    let key_value = json!({
        "title": "foxglove.KeyValuePair",
        "type": "object",
        "properties": { "key": { "type": "string" }, "value": { "type": "string" } },
        "required": ["key", "value"]
    });
    let unused = array_of(json!({ "type": "object" }));
    json!({
        "title": "foxglove.SceneEntity",
        "type": "object",
        "properties": {
            "timestamp": time_schema(),
            "frame_id": { "type": "string" },
            "id": { "type": "string" },
            "lifetime": duration_schema(),
            "frame_locked": { "type": "boolean" },
            "metadata": array_of(key_value),
            "arrows": unused,
            "cubes": array_of(solid_schema("foxglove.CubePrimitive", &[])),
            "spheres": array_of(solid_schema("foxglove.SpherePrimitive", &[])),
            "cylinders": array_of(solid_schema(
                "foxglove.CylinderPrimitive",
                &[("bottom_scale", number()), ("top_scale", number())],
            )),
            "lines": unused,
            "triangles": array_of(triangles),
            "texts": unused,
            "models": unused
        },
        "required": [
            "timestamp", "frame_id", "id", "lifetime", "frame_locked", "metadata", "arrows",
            "cubes", "spheres", "cylinders", "lines", "triangles", "texts", "models"
        ]
    })
}

/// JSON Schema of `foxglove.SceneUpdate`.
pub fn scene_update_schema() -> Value {
    let deletion = json!({
        "title": "foxglove.SceneEntityDeletion",
        "type": "object",
        "properties": {
            "timestamp": time_schema(),
            "type": {
                "title": "foxglove.SceneEntityDeletionType",
                "oneOf": [
                    { "title": "MATCHING_ID", "const": 0 },
                    { "title": "ALL", "const": 1 }
                ]
            },
            "id": { "type": "string" }
        },
        "required": ["timestamp", "type", "id"]
    });
    json!({
        "title": SCENE_UPDATE,
        "description": "An update to the entities displayed in a 3D scene",
        "type": "object",
        "properties": {
            "deletions": array_of(deletion),
            "entities": array_of(scene_entity_schema())
        },
        "required": ["deletions", "entities"]
    })
}

/// JSON Schema of `foxglove.RawImage`.
pub fn raw_image_schema() -> Value {
    let uint = json!({ "type": "integer", "minimum": 0 });
    json!({
        "title": RAW_IMAGE,
        "description": "A raw image",
        "type": "object",
        "properties": {
            "timestamp": time_schema(),
            "frame_id": { "type": "string" },
            "width": uint,
            "height": uint,
            "encoding": { "type": "string" },
            "step": uint,
            "data": { "type": "string", "contentEncoding": "base64" }
        },
        "required": ["timestamp", "frame_id", "width", "height", "encoding", "step", "data"]
    })
}
