//! The plan and the decision as Foxglove scenes: the goal, the path and the frontier
//! (`foxglove.SceneUpdate`), and `closest-rr-seg`'s segments (`foxglove.Grid`), all in the map
//! frame. Each scene is one entity of a fixed id, so that every update replaces the last.

use super::foxglove_json::{
    ArrowPrimitive, Color, CubePrimitive, CylinderPrimitive, Grid, LINE_STRIP, LinePrimitive,
    NUMERIC_TYPE_UINT8, PackedElementField, Point3, Pose, SceneEntity, SceneUpdate, Time, Vector2, Vector3,
    base64_bytes,
};
use crate::geometry::{Pose2, WorldPoint};
use crate::grid::GridGeometry;
use crate::message::{Decision, SegmentLabels, SegmentLabelsError};
use crate::segmentation::segment_colour;

/// How high the flat primitives are drawn above the map (metres), so that they are not hidden in it.
const LIFT_M: f64 = 0.02;
const GOAL_COLOR: Color = Color { r: 0.1, g: 0.8, b: 0.2, a: 1.0 };
const PATH_COLOR: Color = Color { r: 1.0, g: 0.55, b: 0.0, a: 1.0 };
const FRONTIER_COLOR: Color = Color { r: 0.2, g: 0.55, b: 1.0, a: 0.9 };
const UNOBSERVABLE_COLOR: Color = Color { r: 0.9, g: 0.2, b: 0.2, a: 0.35 };
/// The goal's arrow (metres) and the path's width.
const GOAL_ARROW_M: f64 = 0.4;
const PATH_THICKNESS_M: f64 = 0.04;
/// Alpha of a segment's cells, and of the robot's own segment.
const SEGMENT_ALPHA: u8 = 110;
const ROBOT_SEGMENT_ALPHA: u8 = 190;

fn lifted(p: Pose2) -> Pose {
    let mut pose = Pose::planar(p);
    pose.position.z = LIFT_M;
    pose
}

/// The goal: an arrow from the goal cell's centre, facing away from the robot, and a disc under it.
pub(super) fn goal_scene<'a>(stamp: Time, frame_id: &'a str, goal_facing: Pose2) -> SceneUpdate<'a> {
    let mut entity = SceneEntity::new(stamp, frame_id, "goal");
    entity.arrows.push(ArrowPrimitive {
        pose: lifted(goal_facing),
        shaft_length: 0.6 * GOAL_ARROW_M,
        shaft_diameter: 0.05,
        head_length: 0.4 * GOAL_ARROW_M,
        head_diameter: 0.15,
        color: GOAL_COLOR,
    });
    entity.cylinders.push(CylinderPrimitive {
        pose: lifted(Pose2::new(goal_facing.x_m, goal_facing.y_m, 0.0)),
        size: Vector3 { x: 0.25, y: 0.25, z: 0.01 },
        bottom_scale: 1.0,
        top_scale: 1.0,
        color: GOAL_COLOR,
    });
    SceneUpdate { deletions: [], entities: vec![entity] }
}

/// The planned path: a line through the waypoints, the robot first.
pub(super) fn path_scene<'a>(stamp: Time, frame_id: &'a str, waypoints: &[WorldPoint]) -> SceneUpdate<'a> {
    let mut entity = SceneEntity::new(stamp, frame_id, "path");
    entity.lines.push(LinePrimitive {
        line_type: LINE_STRIP,
        pose: Pose::planar(Pose2::default()),
        thickness: PATH_THICKNESS_M,
        scale_invariant: false,
        points: waypoints.iter().map(|w| Point3 { x: w.x_m, y: w.y_m, z: LIFT_M }).collect(),
        color: PATH_COLOR,
        colors: Vec::new(),
        indices: Vec::new(),
    });
    SceneUpdate { deletions: [], entities: vec![entity] }
}

/// The decision's frontier (a box per row run of frontier cells) and its unobservable discs.
pub(super) fn frontier_scene<'a>(
    stamp: Time,
    frame_id: &'a str,
    decision: &Decision,
    g: &GridGeometry,
) -> SceneUpdate<'a> {
    let res = g.resolution_m;
    let mut frontier = SceneEntity::new(stamp, frame_id, "frontier");
    frontier.cubes = decision
        .frontier
        .iter()
        .map(|run| {
            let cells = f64::from(run.cells);
            let x = g.origin.x_m + (f64::from(run.first.x) + 0.5 * cells) * res;
            let y = g.origin.y_m + (f64::from(run.first.y) + 0.5) * res;
            CubePrimitive {
                pose: lifted(Pose2::new(x, y, 0.0)),
                size: Vector3 { x: cells * res, y: res, z: 0.01 },
                color: FRONTIER_COLOR,
            }
        })
        .collect();
    let mut unobservable = SceneEntity::new(stamp, frame_id, "unobservable");
    let diameter_m = 2.0 * decision.unobservable_radius_m.max(0.0) + res;
    unobservable.cylinders = decision
        .unobservable_centres
        .iter()
        .map(|&c| {
            let p = g.center_of(c);
            CylinderPrimitive {
                pose: lifted(Pose2::new(p.x_m, p.y_m, 0.0)),
                size: Vector3 { x: diameter_m, y: diameter_m, z: 0.01 },
                bottom_scale: 1.0,
                top_scale: 1.0,
                color: UNOBSERVABLE_COLOR,
            }
        })
        .collect();
    SceneUpdate { deletions: [], entities: vec![frontier, unobservable] }
}

/// The segments as RGBA cells: a colour per segment (as `explore segment` draws them), the robot's more opaque, alpha 0 outside
/// every segment. Refused when the labels do not fit the map or fill their box.
pub(super) fn segments_grid<'a>(
    stamp: Time,
    frame_id: &'a str,
    segments: &SegmentLabels,
    g: &GridGeometry,
) -> Result<Grid<'a>, SegmentLabelsError> {
    let labels = segments.labels(g.len() as u64)?;
    let mut data = Vec::with_capacity(labels.len() * 4);
    for &label in &labels {
        if label == 0 {
            data.extend_from_slice(&[0, 0, 0, 0]);
        } else {
            let [r, gr, b] = segment_colour(label);
            let a = if label == segments.robot_label { ROBOT_SEGMENT_ALPHA } else { SEGMENT_ALPHA };
            data.extend_from_slice(&[r, gr, b, a]);
        }
    }
    let corner = Pose2::new(
        g.origin.x_m + f64::from(segments.corner.x) * g.resolution_m,
        g.origin.y_m + f64::from(segments.corner.y) * g.resolution_m,
        0.0,
    );
    let field = |name, offset| PackedElementField { name, offset, numeric_type: NUMERIC_TYPE_UINT8 };
    let mut pose = Pose::planar(corner);
    pose.position.z = 0.5 * LIFT_M;
    Ok(Grid {
        timestamp: stamp,
        frame_id,
        pose,
        column_count: segments.width_cells,
        cell_size: Vector2 { x: g.resolution_m, y: g.resolution_m },
        row_stride: segments.width_cells * 4,
        cell_stride: 4,
        fields: vec![field("red", 0), field("green", 1), field("blue", 2), field("alpha", 3)],
        data: base64_bytes(&data),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grid::CellIndex;
    use crate::message::{CellRun, GoalReason};

    fn geometry() -> GridGeometry {
        GridGeometry::new(WorldPoint::new(-1.0, -2.0), 0.1, 20, 10)
    }

    #[test]
    fn frontier_runs_become_boxes_over_their_cells() {
        let decision = Decision {
            tick: 7,
            trigger: GoalReason::NewGoal,
            choice: None,
            robot_in_map: Pose2::default(),
            frontier_cells: 4,
            unobservable_cells: 0,
            frontier: vec![
                CellRun { first: CellIndex::new(2, 3), cells: 3 },
                CellRun { first: CellIndex::new(0, 4), cells: 1 },
            ],
            unobservable_centres: vec![CellIndex::new(5, 5)],
            unobservable_radius_m: 0.25,
            chosen: None,
            candidates: Vec::new(),
            dt: None,
            segments: None,
        };
        let scene = frontier_scene(Time::from_ns(0), "map", &decision, &geometry());
        let cubes = &scene.entities[0].cubes;
        // Cells 2..=4 of row 3: x from -0.8 to -0.5, y from -1.7 to -1.6.
        assert!((cubes[0].pose.position.x - -0.65).abs() < 1e-12 && (cubes[0].size.x - 0.3).abs() < 1e-12);
        assert!((cubes[0].pose.position.y - -1.65).abs() < 1e-12);
        assert!((cubes[1].pose.position.x - -0.95).abs() < 1e-12 && cubes.len() == 2);
        let disc = &scene.entities[1].cylinders[0];
        assert!((disc.size.x - 0.6).abs() < 1e-12 && (disc.pose.position.x - -0.45).abs() < 1e-12);
        let json = serde_json::to_value(&scene).expect("JSON");
        assert_eq!(json["entities"][0]["id"], "frontier");
        assert_eq!(json["entities"][0]["spheres"], serde_json::json!([]));
    }

    #[test]
    fn segments_colour_their_cells_and_leave_the_rest_clear() {
        let labels = [0, 1, 1, 2, 2, 0];
        let s = SegmentLabels::from_labels(CellIndex::new(4, 2), 3, &labels, 2, 2);
        let grid = segments_grid(Time::from_ns(0), "map", &s, &geometry()).expect("fits");
        use base64::Engine;
        let bytes = base64::engine::general_purpose::STANDARD.decode(grid.data).expect("base64");
        assert_eq!((grid.column_count, bytes.len()), (3, 24));
        assert_eq!(bytes[3], 0);
        assert_eq!((bytes[7], bytes[15]), (SEGMENT_ALPHA, ROBOT_SEGMENT_ALPHA));
        assert_ne!(segment_colour(1), segment_colour(2));
        assert!((grid.pose.position.x - -0.6).abs() < 1e-12 && (grid.pose.position.y - -1.8).abs() < 1e-12);
        let huge = SegmentLabels { width_cells: 1000, height_cells: 1000, ..s };
        assert!(segments_grid(Time::from_ns(0), "map", &huge, &geometry()).is_err());
    }
}
