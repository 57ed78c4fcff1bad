//! JSON Schemas of the Foxglove message types the log writes.
//!
//! Foxglove (and `mcap` readers that decode JSON) pick a panel by the schema
//! *name* (`foxglove.PoseInFrame`, …) and read the message fields by name, so
//! names, field spellings, nesting and enum values follow Foxglove's published
//! schemas (foxglove-sdk, `schemas/jsonschema/`). Byte fields are base64
//! strings marked `contentEncoding: base64`, which is how Foxglove knows to
//! decode them. Each schema lists every field of its type (the messages in
//! [`super::msg`] fill them all); descriptions are left out.

use serde_json::{Map, Value, json};

/// A schema: its registered name and its JSON text.
pub struct SchemaDef {
    pub name: &'static str,
    pub json: Value,
}

fn object(title: &str, props: &[(&str, Value)]) -> Value {
    let mut p = Map::new();
    for (k, v) in props {
        p.insert((*k).to_string(), v.clone());
    }
    let required: Vec<&str> = props.iter().map(|(k, _)| *k).collect();
    json!({"title": title, "type": "object", "properties": p, "required": required})
}

/// `schema` with `keys` taken off its `required` list (fields the published
/// schema added later as optional).
fn optional(mut schema: Value, keys: &[&str]) -> Value {
    if let Some(req) = schema.get_mut("required").and_then(Value::as_array_mut) {
        req.retain(|k| !keys.iter().any(|o| k == *o));
    }
    schema
}

fn number() -> Value {
    json!({"type": "number"})
}

fn uint() -> Value {
    json!({"type": "integer", "minimum": 0})
}

fn string() -> Value {
    json!({"type": "string"})
}

fn boolean() -> Value {
    json!({"type": "boolean"})
}

fn bytes() -> Value {
    json!({"type": "string", "contentEncoding": "base64"})
}

fn array(items: Value) -> Value {
    json!({"type": "array", "items": items})
}

/// An enum as Foxglove writes it: `oneOf` constants with titles.
fn enumeration(title: &str, values: &[(&str, u32)]) -> Value {
    let one_of: Vec<Value> = values
        .iter()
        .map(|(name, v)| json!({"title": name, "const": v}))
        .collect();
    json!({"title": title, "oneOf": one_of})
}

/// `time` and `duration`: `{sec, nsec}` (published without a `required` list).
fn time(title: &str) -> Value {
    let mut t = object(
        title,
        &[
            ("sec", uint()),
            (
                "nsec",
                json!({"type": "integer", "minimum": 0, "maximum": 999_999_999}),
            ),
        ],
    );
    if let Some(o) = t.as_object_mut() {
        o.remove("required");
    }
    t
}

fn xyz(title: &str) -> Value {
    object(title, &[("x", number()), ("y", number()), ("z", number())])
}

fn vector2() -> Value {
    object("foxglove.Vector2", &[("x", number()), ("y", number())])
}

fn point2() -> Value {
    object("foxglove.Point2", &[("x", number()), ("y", number())])
}

fn quaternion() -> Value {
    object(
        "foxglove.Quaternion",
        &[
            ("x", number()),
            ("y", number()),
            ("z", number()),
            ("w", number()),
        ],
    )
}

fn pose() -> Value {
    object(
        "foxglove.Pose",
        &[
            ("position", xyz("foxglove.Vector3")),
            ("orientation", quaternion()),
        ],
    )
}

fn color() -> Value {
    object(
        "foxglove.Color",
        &[
            ("r", number()),
            ("g", number()),
            ("b", number()),
            ("a", number()),
        ],
    )
}

fn key_values() -> Value {
    array(object(
        "foxglove.KeyValuePair",
        &[("key", string()), ("value", string())],
    ))
}

fn packed_fields() -> Value {
    array(object(
        "foxglove.PackedElementField",
        &[
            ("name", string()),
            ("offset", uint()),
            (
                "type",
                enumeration(
                    "foxglove.NumericType",
                    &[
                        ("UNKNOWN", 0),
                        ("UINT8", 1),
                        ("INT8", 2),
                        ("UINT16", 3),
                        ("INT16", 4),
                        ("UINT32", 5),
                        ("INT32", 6),
                        ("FLOAT32", 7),
                        ("FLOAT64", 8),
                    ],
                ),
            ),
        ],
    ))
}

fn top(name: &'static str, props: &[(&str, Value)]) -> SchemaDef {
    SchemaDef {
        name,
        json: object(name, props),
    }
}

pub fn compressed_image() -> SchemaDef {
    top(
        "foxglove.CompressedImage",
        &[
            ("timestamp", time("time")),
            ("frame_id", string()),
            ("data", bytes()),
            ("format", string()),
        ],
    )
}

pub fn pose_in_frame() -> SchemaDef {
    top(
        "foxglove.PoseInFrame",
        &[
            ("timestamp", time("time")),
            ("frame_id", string()),
            ("pose", pose()),
        ],
    )
}

pub fn frame_transform() -> SchemaDef {
    top(
        "foxglove.FrameTransform",
        &[
            ("timestamp", time("time")),
            ("parent_frame_id", string()),
            ("child_frame_id", string()),
            ("translation", xyz("foxglove.Vector3")),
            ("rotation", quaternion()),
        ],
    )
}

pub fn point_cloud() -> SchemaDef {
    top(
        "foxglove.PointCloud",
        &[
            ("timestamp", time("time")),
            ("frame_id", string()),
            ("pose", pose()),
            ("point_stride", uint()),
            ("fields", packed_fields()),
            ("data", bytes()),
        ],
    )
}

pub fn grid() -> SchemaDef {
    top(
        "foxglove.Grid",
        &[
            ("timestamp", time("time")),
            ("frame_id", string()),
            ("pose", pose()),
            ("column_count", uint()),
            ("cell_size", vector2()),
            ("row_stride", uint()),
            ("cell_stride", uint()),
            ("fields", packed_fields()),
            ("data", bytes()),
        ],
    )
}

pub fn scene_update() -> SchemaDef {
    let with_pose = |title: &str, extra: &[(&str, Value)]| {
        let mut props = vec![("pose", pose())];
        props.extend(extra.iter().cloned());
        object(title, &props)
    };
    let entity = object(
        "foxglove.SceneEntity",
        &[
            ("timestamp", time("time")),
            ("frame_id", string()),
            ("id", string()),
            ("lifetime", time("duration")),
            ("frame_locked", boolean()),
            ("metadata", key_values()),
            (
                "arrows",
                array(with_pose(
                    "foxglove.ArrowPrimitive",
                    &[
                        ("shaft_length", number()),
                        ("shaft_diameter", number()),
                        ("head_length", number()),
                        ("head_diameter", number()),
                        ("color", color()),
                    ],
                )),
            ),
            (
                "cubes",
                array(with_pose(
                    "foxglove.CubePrimitive",
                    &[("size", xyz("foxglove.Vector3")), ("color", color())],
                )),
            ),
            (
                "spheres",
                array(with_pose(
                    "foxglove.SpherePrimitive",
                    &[("size", xyz("foxglove.Vector3")), ("color", color())],
                )),
            ),
            (
                "cylinders",
                array(with_pose(
                    "foxglove.CylinderPrimitive",
                    &[
                        ("size", xyz("foxglove.Vector3")),
                        ("bottom_scale", number()),
                        ("top_scale", number()),
                        ("color", color()),
                    ],
                )),
            ),
            (
                "lines",
                array(object(
                    "foxglove.LinePrimitive",
                    &[
                        (
                            "type",
                            enumeration(
                                "foxglove.LineType",
                                &[("LINE_STRIP", 0), ("LINE_LOOP", 1), ("LINE_LIST", 2)],
                            ),
                        ),
                        ("pose", pose()),
                        ("thickness", number()),
                        ("scale_invariant", boolean()),
                        ("points", array(xyz("foxglove.Point3"))),
                        ("color", color()),
                        ("colors", array(color())),
                        ("indices", array(uint())),
                    ],
                )),
            ),
            (
                "triangles",
                array(with_pose(
                    "foxglove.TriangleListPrimitive",
                    &[
                        ("points", array(xyz("foxglove.Point3"))),
                        ("color", color()),
                        ("colors", array(color())),
                        ("indices", array(uint())),
                    ],
                )),
            ),
            (
                "texts",
                array(with_pose(
                    "foxglove.TextPrimitive",
                    &[
                        ("billboard", boolean()),
                        ("font_size", number()),
                        ("scale_invariant", boolean()),
                        ("color", color()),
                        ("text", string()),
                    ],
                )),
            ),
            (
                "models",
                array(with_pose(
                    "foxglove.ModelPrimitive",
                    &[
                        ("scale", xyz("foxglove.Vector3")),
                        ("color", color()),
                        ("override_color", boolean()),
                        ("url", string()),
                        ("media_type", string()),
                        ("data", bytes()),
                    ],
                )),
            ),
        ],
    );
    let deletion = object(
        "foxglove.SceneEntityDeletion",
        &[
            ("timestamp", time("time")),
            (
                "type",
                enumeration(
                    "foxglove.SceneEntityDeletionType",
                    &[("MATCHING_ID", 0), ("ALL", 1)],
                ),
            ),
            ("id", string()),
        ],
    );
    top(
        "foxglove.SceneUpdate",
        &[("deletions", array(deletion)), ("entities", array(entity))],
    )
}

pub fn log() -> SchemaDef {
    top(
        "foxglove.Log",
        &[
            ("timestamp", time("time")),
            (
                "level",
                enumeration(
                    "foxglove.LogLevel",
                    &[
                        ("UNKNOWN", 0),
                        ("DEBUG", 1),
                        ("INFO", 2),
                        ("WARNING", 3),
                        ("ERROR", 4),
                        ("FATAL", 5),
                    ],
                ),
            ),
            ("message", string()),
            ("name", string()),
            ("file", string()),
            ("line", uint()),
        ],
    )
}

pub fn image_annotations() -> SchemaDef {
    let mut def = image_annotations_all();
    def.json = optional(def.json, &["timestamp", "metadata"]);
    def
}

fn image_annotations_all() -> SchemaDef {
    let stamped = |title: &str, extra: &[(&str, Value)]| {
        let mut props = vec![("timestamp", time("time"))];
        props.extend(extra.iter().cloned());
        props.push(("metadata", key_values()));
        optional(object(title, &props), &["metadata"])
    };
    top(
        "foxglove.ImageAnnotations",
        &[
            ("timestamp", time("time")),
            (
                "circles",
                array(stamped(
                    "foxglove.CircleAnnotation",
                    &[
                        ("position", point2()),
                        ("diameter", number()),
                        ("thickness", number()),
                        ("fill_color", color()),
                        ("outline_color", color()),
                    ],
                )),
            ),
            (
                "points",
                array(stamped(
                    "foxglove.PointsAnnotation",
                    &[
                        (
                            "type",
                            enumeration(
                                "foxglove.PointsAnnotationType",
                                &[
                                    ("UNKNOWN", 0),
                                    ("POINTS", 1),
                                    ("LINE_LOOP", 2),
                                    ("LINE_STRIP", 3),
                                    ("LINE_LIST", 4),
                                ],
                            ),
                        ),
                        ("points", array(point2())),
                        ("outline_color", color()),
                        ("outline_colors", array(color())),
                        ("fill_color", color()),
                        ("thickness", number()),
                    ],
                )),
            ),
            (
                "texts",
                array(stamped(
                    "foxglove.TextAnnotation",
                    &[
                        ("position", point2()),
                        ("text", string()),
                        ("font_size", number()),
                        ("text_color", color()),
                        ("background_color", color()),
                    ],
                )),
            ),
            ("metadata", key_values()),
        ],
    )
}

/// The detector's per-step numbers (our own type; Foxglove plots any numeric field).
pub fn detector() -> SchemaDef {
    top(
        "slipwatch.Detector",
        &[
            ("timestamp", time("time")),
            ("step", uint()),
            ("score", number()),
            ("threshold", number()),
            ("nis", json!({"type": ["number", "null"]})),
            ("n_eff", number()),
            ("alarm", boolean()),
            ("fault_active", boolean()),
            ("error_m", number()),
        ],
    )
}
