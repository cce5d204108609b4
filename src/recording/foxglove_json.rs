//! Foxglove's well-known schemas (`foxglove.LaserScan`, `foxglove.PoseInFrame`,
//! `foxglove.FrameTransforms`, `foxglove.Grid`, `foxglove.SceneUpdate`) in their JSON encoding
//! (enums as their numbers, as Foxglove's JSON Schemas have them):
//! the messages as serde types and each schema as JSON Schema, which is what a recording or the
//! live view names so that Foxglove's 3D panel shows the channel; and `explore.TrialStatus`, the
//! trial's status with a timestamp, for its plots. Field names and meanings follow Foxglove's
//! published schema reference; times are `{sec, nsec}` and bytes are base64 text, as that encoding
//! has them.

use crate::geometry::Pose2;
use crate::message::{Decision, DecisionCandidate, DtDecisionTerms, GoalReason, Tick, TrialStatus};
use base64::Engine;
use serde::Serialize;
use serde_json::{Value, json};

/// A Foxglove timestamp from sim time in nanoseconds.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct Time {
    pub sec: u64,
    pub nsec: u32,
}

impl Time {
    pub fn from_ns(ns: u64) -> Self {
        Self { sec: ns / 1_000_000_000, nsec: (ns % 1_000_000_000) as u32 }
    }
}

#[derive(Debug, Clone, Copy, Serialize)]
pub struct Vector3 {
    pub x: f64,
    pub y: f64,
    pub z: f64,
}

#[derive(Debug, Clone, Copy, Serialize)]
pub struct Quaternion {
    pub x: f64,
    pub y: f64,
    pub z: f64,
    pub w: f64,
}

#[derive(Debug, Clone, Copy, Serialize)]
pub struct Pose {
    pub position: Vector3,
    pub orientation: Quaternion,
}

impl Pose {
    /// A planar pose: a position in the plane and a yaw about +z.
    pub fn planar(p: Pose2) -> Self {
        let (s, c) = (0.5 * p.theta_rad).sin_cos();
        Self {
            position: Vector3 { x: p.x_m, y: p.y_m, z: 0.0 },
            orientation: Quaternion { x: 0.0, y: 0.0, z: s, w: c },
        }
    }
}

/// `foxglove.LaserScan`: ranges at equal angles from `start_angle` to `end_angle`.
#[derive(Debug, Clone, Serialize)]
pub struct LaserScan<'a> {
    pub timestamp: Time,
    pub frame_id: &'a str,
    pub pose: Pose,
    pub start_angle: f64,
    pub end_angle: f64,
    pub ranges: Vec<f64>,
    pub intensities: Vec<f64>,
}

/// `foxglove.PoseInFrame`.
#[derive(Debug, Clone, Serialize)]
pub struct PoseInFrame<'a> {
    pub timestamp: Time,
    pub frame_id: &'a str,
    pub pose: Pose,
}

/// `explore.TrialStatus`: a [`TrialStatus`] as the `status/json` key has it (`state` is
/// `"running"` or `{"finished": "<termination>"}`), with the tick's timestamp beside its fields.
#[derive(Debug, Clone, Serialize)]
pub struct StampedStatus<'a> {
    pub timestamp: Time,
    #[serde(flatten)]
    pub status: &'a TrialStatus,
}

/// `explore.Decision`: a [`Decision`] (PROTOCOL.md, "Decisions") with the tick's timestamp
/// beside its fields, less the cells themselves (the frontier runs, the unobservable discs and
/// the segment labels), which the `frontiers` and `segments` topics draw.
#[derive(Debug, Clone, Serialize)]
pub struct StampedDecision<'a> {
    pub timestamp: Time,
    pub tick: Tick,
    pub trigger: GoalReason,
    pub choice: Option<GoalReason>,
    pub robot_in_map: Pose2,
    pub frontier_cells: u32,
    pub unobservable_cells: u32,
    pub chosen: Option<DecisionCandidate>,
    pub candidates: &'a [DecisionCandidate],
    pub dt: Option<DtDecisionTerms>,
    /// `closest-rr-seg`: the number of segments and the robot's (none for other strategies).
    pub segment_count: Option<u32>,
    pub robot_segment: Option<u32>,
}

impl<'a> StampedDecision<'a> {
    pub fn new(timestamp: Time, d: &'a Decision) -> Self {
        Self {
            timestamp,
            tick: d.tick,
            trigger: d.trigger,
            choice: d.choice,
            robot_in_map: d.robot_in_map,
            frontier_cells: d.frontier_cells,
            unobservable_cells: d.unobservable_cells,
            chosen: d.chosen,
            candidates: &d.candidates,
            dt: d.dt,
            segment_count: d.segments.as_ref().map(|s| s.segment_count),
            robot_segment: d.segments.as_ref().map(|s| s.robot_label),
        }
    }
}

/// One entry of `foxglove.FrameTransforms`.
#[derive(Debug, Clone, Serialize)]
pub struct FrameTransform<'a> {
    pub timestamp: Time,
    pub parent_frame_id: &'a str,
    pub child_frame_id: &'a str,
    pub translation: Vector3,
    pub rotation: Quaternion,
}

/// `foxglove.FrameTransforms`.
#[derive(Debug, Clone, Serialize)]
pub struct FrameTransforms<'a> {
    pub transforms: Vec<FrameTransform<'a>>,
}

#[derive(Debug, Clone, Copy, Serialize)]
pub struct Vector2 {
    pub x: f64,
    pub y: f64,
}

/// `foxglove.NumericType` `UINT8`: the JSON encoding carries an enum as its number.
pub const NUMERIC_TYPE_UINT8: u8 = 1;

/// One field of a packed grid cell; `type` is the number of Foxglove's `NumericType`.
#[derive(Debug, Clone, Serialize)]
pub struct PackedElementField<'a> {
    pub name: &'a str,
    pub offset: u32,
    #[serde(rename = "type")]
    pub numeric_type: u8,
}

/// `foxglove.Grid`: cells in row-major order from the corner at `pose`.
#[derive(Debug, Clone, Serialize)]
pub struct Grid<'a> {
    pub timestamp: Time,
    pub frame_id: &'a str,
    pub pose: Pose,
    pub column_count: u32,
    pub cell_size: Vector2,
    pub row_stride: u32,
    pub cell_stride: u32,
    pub fields: Vec<PackedElementField<'a>>,
    /// Base64 of the cell bytes.
    pub data: String,
}

/// `foxglove.Color`, each channel in 0..=1.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct Color {
    pub r: f64,
    pub g: f64,
    pub b: f64,
    pub a: f64,
}

/// `foxglove.Point3`.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct Point3 {
    pub x: f64,
    pub y: f64,
    pub z: f64,
}

/// `foxglove.ArrowPrimitive`: the tail at `pose`, pointing along its +x.
#[derive(Debug, Clone, Serialize)]
pub struct ArrowPrimitive {
    pub pose: Pose,
    pub shaft_length: f64,
    pub shaft_diameter: f64,
    pub head_length: f64,
    pub head_diameter: f64,
    pub color: Color,
}

/// `foxglove.CubePrimitive`: a box centred at `pose`.
#[derive(Debug, Clone, Serialize)]
pub struct CubePrimitive {
    pub pose: Pose,
    pub size: Vector3,
    pub color: Color,
}

/// `foxglove.CylinderPrimitive`: centred at `pose`, its axis along +z.
#[derive(Debug, Clone, Serialize)]
pub struct CylinderPrimitive {
    pub pose: Pose,
    pub size: Vector3,
    pub bottom_scale: f64,
    pub top_scale: f64,
    pub color: Color,
}

/// `foxglove.LineType` `LINE_STRIP`: points joined one after the other.
pub const LINE_STRIP: u8 = 0;

/// `foxglove.LinePrimitive`.
#[derive(Debug, Clone, Serialize)]
pub struct LinePrimitive {
    #[serde(rename = "type")]
    pub line_type: u8,
    pub pose: Pose,
    pub thickness: f64,
    pub scale_invariant: bool,
    pub points: Vec<Point3>,
    pub color: Color,
    pub colors: Vec<Color>,
    pub indices: Vec<u32>,
}

/// `duration`: `{sec, nsec}`; zero lifetime keeps an entity until it is replaced.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct Duration {
    pub sec: i64,
    pub nsec: u32,
}

/// `foxglove.SceneEntity`: primitives in one frame; an entity replaces the earlier one of the
/// same `id` on its topic. The kinds of primitive it does not use are empty.
#[derive(Debug, Clone, Serialize)]
pub struct SceneEntity<'a> {
    pub timestamp: Time,
    pub frame_id: &'a str,
    pub id: &'a str,
    pub lifetime: Duration,
    pub frame_locked: bool,
    pub metadata: [(); 0],
    pub arrows: Vec<ArrowPrimitive>,
    pub cubes: Vec<CubePrimitive>,
    pub spheres: [(); 0],
    pub cylinders: Vec<CylinderPrimitive>,
    pub lines: Vec<LinePrimitive>,
    pub triangles: [(); 0],
    pub texts: [(); 0],
    pub models: [(); 0],
}

impl<'a> SceneEntity<'a> {
    /// An entity without primitives, kept until replaced.
    pub fn new(timestamp: Time, frame_id: &'a str, id: &'a str) -> Self {
        Self {
            timestamp,
            frame_id,
            id,
            lifetime: Duration { sec: 0, nsec: 0 },
            frame_locked: false,
            metadata: [],
            arrows: Vec::new(),
            cubes: Vec::new(),
            spheres: [],
            cylinders: Vec::new(),
            lines: Vec::new(),
            triangles: [],
            texts: [],
            models: [],
        }
    }
}

/// `foxglove.SceneUpdate`: entities to show (each replacing its id's last); no deletions.
#[derive(Debug, Clone, Serialize)]
pub struct SceneUpdate<'a> {
    pub deletions: [(); 0],
    pub entities: Vec<SceneEntity<'a>>,
}

/// Base64 (standard alphabet, padded), as the JSON encoding carries `bytes`.
pub fn base64_bytes(bytes: &[u8]) -> String {
    base64::engine::general_purpose::STANDARD.encode(bytes)
}

/// The JSON Schemas of the messages above, by schema name.
pub fn schema(name: &str) -> Option<Value> {
    let number = json!({"type": "number"});
    let time = json!({"type": "object", "title": "time", "properties": {
        "sec": {"type": "integer", "minimum": 0},
        "nsec": {"type": "integer", "minimum": 0, "maximum": 999_999_999}}});
    let vector3 = json!({"type": "object", "title": "foxglove.Vector3",
        "properties": {"x": number, "y": number, "z": number}, "required": ["x", "y", "z"]});
    let quaternion = json!({"type": "object", "title": "foxglove.Quaternion",
        "properties": {"x": number, "y": number, "z": number, "w": number},
        "required": ["x", "y", "z", "w"]});
    let pose = json!({"type": "object", "title": "foxglove.Pose",
        "properties": {"position": vector3, "orientation": quaternion},
        "required": ["position", "orientation"]});
    let string = json!({"type": "string"});
    let numbers = json!({"type": "array", "items": number});
    let transform = json!({"type": "object", "title": "foxglove.FrameTransform", "properties": {
        "timestamp": time, "parent_frame_id": string, "child_frame_id": string,
        "translation": vector3, "rotation": quaternion}});
    let numeric_types: Vec<Value> =
        ["UNKNOWN", "UINT8", "INT8", "UINT16", "INT16", "UINT32", "INT32", "FLOAT32", "FLOAT64"]
            .iter()
            .enumerate()
            .map(|(i, t)| json!({"title": t, "const": i}))
            .collect();
    let body = match name {
        "foxglove.LaserScan" => json!({
            "timestamp": time, "frame_id": string, "pose": pose,
            "start_angle": number, "end_angle": number, "ranges": numbers, "intensities": numbers}),
        "foxglove.PoseInFrame" => json!({"timestamp": time, "frame_id": string, "pose": pose}),
        "foxglove.FrameTransforms" => json!({"transforms": {"type": "array", "items": transform}}),
        "foxglove.Grid" => json!({
            "timestamp": time, "frame_id": string, "pose": pose,
            "column_count": {"type": "integer", "minimum": 0},
            "cell_size": {"type": "object", "title": "foxglove.Vector2",
                "properties": {"x": number, "y": number}},
            "row_stride": {"type": "integer", "minimum": 0},
            "cell_stride": {"type": "integer", "minimum": 0},
            "fields": {"type": "array", "items": {"type": "object",
                "title": "foxglove.PackedElementField", "properties": {
                    "name": string, "offset": {"type": "integer", "minimum": 0},
                    "type": {"title": "foxglove.NumericType", "oneOf": numeric_types}}}},
            "data": {"type": "string", "contentEncoding": "base64"}}),
        "foxglove.SceneUpdate" => scene_update_schema(&time, &pose, &vector3),
        "explore.TrialStatus" => {
            let count = json!({"type": "integer", "minimum": 0});
            let terminations = crate::message::Termination::ALL.map(|t| t.as_str());
            json!({"timestamp": time, "tick": count, "sim_time_s": number, "path_length_m": number,
                "goals": count, "coverage": number, "registration_failures": count,
                "state": {"oneOf": [{"type": "string", "enum": ["running"]},
                    {"type": "object", "properties": {"finished": {"type": "string",
                        "enum": terminations}}}]}})
        }
        "explore.Decision" => {
            let count = json!({"type": "integer", "minimum": 0});
            let reasons = ["NewGoal", "Recheck", "Replan", "SegmentPreference"];
            let candidate = json!({"type": "object", "properties": {
                "cell": {"type": "object"}, "point_in_map": {"type": "object"},
                "path_cost_m": number, "in_robot_segment": {"type": ["boolean", "null"]},
                "gain_nats": {"type": ["number", "null"]}, "utility": {"type": ["number", "null"]}}});
            json!({"timestamp": time, "tick": count, "trigger": {"type": "string", "enum": reasons},
                "choice": {"type": ["string", "null"]}, "robot_in_map": {"type": "object"},
                "frontier_cells": count, "unobservable_cells": count,
                "chosen": {"oneOf": [candidate, {"type": "null"}]},
                "candidates": {"type": "array", "items": candidate},
                "dt": {"type": ["object", "null"]},
                "segment_count": {"type": ["integer", "null"]},
                "robot_segment": {"type": ["integer", "null"]}})
        }
        _ => return None,
    };
    Some(json!({"title": name, "type": "object", "properties": body}))
}

/// The properties of `foxglove.SceneUpdate`, with the primitives its entities use here.
fn scene_update_schema(time: &Value, pose: &Value, vector3: &Value) -> Value {
    let number = json!({"type": "number"});
    let empty = json!({"type": "array"});
    let color = json!({"type": "object", "title": "foxglove.Color",
        "properties": {"r": number, "g": number, "b": number, "a": number}});
    let point3 = json!({"type": "object", "title": "foxglove.Point3",
        "properties": {"x": number, "y": number, "z": number}});
    let array = |title: &str, properties: Value| json!({"type": "array", "items": {"type": "object", "title": title, "properties": properties}});
    let arrows = array(
        "foxglove.ArrowPrimitive",
        json!({"pose": pose, "shaft_length": number,
        "shaft_diameter": number, "head_length": number, "head_diameter": number, "color": color}),
    );
    let cubes = array("foxglove.CubePrimitive", json!({"pose": pose, "size": vector3, "color": color}));
    let cylinders = array(
        "foxglove.CylinderPrimitive",
        json!({"pose": pose, "size": vector3,
        "bottom_scale": number, "top_scale": number, "color": color}),
    );
    let line_types: Vec<Value> = ["LINE_STRIP", "LINE_LOOP", "LINE_LIST"]
        .iter()
        .enumerate()
        .map(|(i, t)| json!({"title": t, "const": i}))
        .collect();
    let lines = array(
        "foxglove.LinePrimitive",
        json!({
        "type": {"title": "foxglove.LineType", "oneOf": line_types}, "pose": pose, "thickness": number,
        "scale_invariant": {"type": "boolean"}, "points": {"type": "array", "items": point3},
        "color": color, "colors": {"type": "array", "items": color},
        "indices": {"type": "array", "items": {"type": "integer", "minimum": 0}}}),
    );
    let duration = json!({"type": "object", "title": "duration", "properties": {
        "sec": {"type": "integer"}, "nsec": {"type": "integer", "minimum": 0, "maximum": 999_999_999}}});
    let entity = json!({"type": "object", "title": "foxglove.SceneEntity", "properties": {
        "timestamp": time, "frame_id": {"type": "string"}, "id": {"type": "string"},
        "lifetime": duration, "frame_locked": {"type": "boolean"}, "metadata": empty,
        "arrows": arrows, "cubes": cubes, "spheres": empty, "cylinders": cylinders, "lines": lines,
        "triangles": empty, "texts": empty, "models": empty}});
    let deletion = json!({"type": "object", "title": "foxglove.SceneEntityDeletion", "properties": {
        "timestamp": time, "type": {"title": "foxglove.SceneEntityDeletionType",
            "oneOf": [{"title": "MATCHING_ID", "const": 0}, {"title": "ALL", "const": 1}]},
        "id": {"type": "string"}}});
    json!({"deletions": {"type": "array", "items": deletion},
        "entities": {"type": "array", "items": entity}})
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn planar_pose_is_a_yaw_quaternion() {
        let p = Pose::planar(Pose2::new(1.0, 2.0, std::f64::consts::FRAC_PI_2));
        let q = p.orientation;
        assert!((q.z - 0.5f64.sqrt()).abs() < 1e-12 && (q.w - 0.5f64.sqrt()).abs() < 1e-12);
        assert_eq!((p.position.x, p.position.y, p.position.z), (1.0, 2.0, 0.0));
    }

    #[test]
    fn times_split_into_seconds_and_nanoseconds() {
        let t = Time::from_ns(123_450_000_007);
        assert_eq!((t.sec, t.nsec), (123, 450_000_007));
    }

    #[test]
    fn every_schema_names_itself_and_unknown_names_have_none() {
        for name in [
            "foxglove.LaserScan",
            "foxglove.PoseInFrame",
            "foxglove.FrameTransforms",
            "foxglove.Grid",
            "foxglove.SceneUpdate",
            "explore.TrialStatus",
            "explore.Decision",
        ] {
            let s = schema(name).expect(name);
            assert_eq!(s["title"], name);
        }
        assert!(schema("foxglove.Nope").is_none());
        let finished = TrialStatus {
            tick: 3,
            sim_time_s: 0.3,
            path_length_m: 0.1,
            goals: 1,
            coverage: 0.5,
            registration_failures: 0,
            state: crate::message::TrialState::Finished(crate::message::Termination::TimeCap),
        };
        let v =
            serde_json::to_value(StampedStatus { timestamp: Time::from_ns(300_000_000), status: &finished })
                .expect("JSON");
        assert_eq!((v["tick"].as_u64(), v["timestamp"]["nsec"].as_u64()), (Some(3), Some(300_000_000)));
        let states = &schema("explore.TrialStatus").expect("status")["properties"]["state"]["oneOf"];
        assert!(
            states[1]["properties"]["finished"]["enum"]
                .as_array()
                .expect("enum")
                .contains(&v["state"]["finished"])
        );
        assert_eq!(base64_bytes(&[0, 1, 2, 255]), "AAEC/w==");
    }
}
