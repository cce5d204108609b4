//! Foxglove's well-known schemas (`foxglove.LaserScan`, `foxglove.PoseInFrame`,
//! `foxglove.PosesInFrame`, `foxglove.FrameTransforms`, `foxglove.Grid`) in their JSON encoding:
//! the messages as serde types and each schema as JSON Schema, which is what a recording or the
//! live view names so that Foxglove's 3D panel shows the channel; and `explore.TrialStatus`, the
//! trial's status with a timestamp, for its plots. Field names and meanings follow Foxglove's
//! published schema reference; times are `{sec, nsec}` and bytes are base64 text, as that encoding
//! has them.

use crate::geometry::Pose2;
use crate::message::{Decision, TrialStatus};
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

/// `foxglove.PosesInFrame`: a path, pose after pose.
#[derive(Debug, Clone, Serialize)]
pub struct PosesInFrame<'a> {
    pub timestamp: Time,
    pub frame_id: &'a str,
    pub poses: Vec<Pose>,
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
/// beside its fields.
#[derive(Debug, Clone, Serialize)]
pub struct StampedDecision<'a> {
    pub timestamp: Time,
    #[serde(flatten)]
    pub decision: &'a Decision,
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

/// One field of a packed grid cell; `type` is the name of Foxglove's `NumericType`.
#[derive(Debug, Clone, Serialize)]
pub struct PackedElementField<'a> {
    pub name: &'a str,
    pub offset: u32,
    #[serde(rename = "type")]
    pub numeric_type: &'a str,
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
    let body = match name {
        "foxglove.LaserScan" => json!({
            "timestamp": time, "frame_id": string, "pose": pose,
            "start_angle": number, "end_angle": number, "ranges": numbers, "intensities": numbers}),
        "foxglove.PoseInFrame" => json!({"timestamp": time, "frame_id": string, "pose": pose}),
        "foxglove.PosesInFrame" => json!({"timestamp": time, "frame_id": string,
            "poses": {"type": "array", "items": pose}}),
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
                    "type": {"type": "string", "enum": ["UNKNOWN", "UINT8", "INT8", "UINT16",
                        "INT16", "UINT32", "INT32", "FLOAT32", "FLOAT64"]}}}},
            "data": {"type": "string", "contentEncoding": "base64"}}),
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
                "dt": {"type": ["object", "null"]}})
        }
        _ => return None,
    };
    Some(json!({"title": name, "type": "object", "properties": body}))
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
            "foxglove.PosesInFrame",
            "foxglove.FrameTransforms",
            "foxglove.Grid",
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
