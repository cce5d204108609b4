//! [`FoxgloveView`]: one tick of an in-process trial as the JSON messages of Foxglove's schemas,
//! topic by topic; what a recording writes and the live view publishes.

use super::foxglove_json::{
    FrameTransform, FrameTransforms, Grid, LaserScan, NUMERIC_TYPE_UINT8, PackedElementField, Pose,
    PoseInFrame, Quaternion, StampedDecision, StampedStatus, Time, Vector2, Vector3, base64_bytes,
};
use super::foxglove_scene;
use crate::geometry::{Pose2, WorldPoint};
use crate::grid::{GridGeometry, ReflectionGrid};
use crate::message::{
    Decision, Goal, Path, Scan, SegmentLabels, SegmentLabelsError, Tick, TrialState, TrialStatus,
};
use crate::runtime::TickMessages;
use crate::trial_keys::TrialKeys;

/// Sim-time period of the `map` topic's grids (and the last tick's).
pub const MAP_PERIOD_S: f64 = 5.0;

/// A topic of the view, under `/explore/<trial>/<robot>/` (all but `/tf`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum ViewTopic {
    /// `scan`: `foxglove.LaserScan` in `base_link`, every tick.
    Scan,
    /// `pose`: the estimate, `foxglove.PoseInFrame` in `map`, every tick.
    Pose,
    /// `truth`: the true pose, `foxglove.PoseInFrame` in `world`, every tick.
    Truth,
    /// `/tf`: `world → map`, `map → base_link`, `world → base_link_true`, every tick.
    Tf,
    /// `map`: `foxglove.Grid` of the reflection grid's observed box, every [`MAP_PERIOD_S`].
    Map,
    /// `status`: `explore.TrialStatus`, every tick.
    Status,
    /// `goal`: `foxglove.SceneUpdate` in `map`, an arrow facing away from the robot, when the
    /// explorer plans a goal.
    Goal,
    /// `path`: `foxglove.SceneUpdate` in `map`, a line from the robot, when the explorer plans a goal.
    Path,
    /// `frontiers`: `foxglove.SceneUpdate` in `map`, the frontier cells the strategy chose among
    /// and the discs marked unobservable, when the explorer plans.
    Frontiers,
    /// `segments`: `foxglove.Grid` of `closest-rr-seg`'s segmentation at a decision, at most
    /// every [`MAP_PERIOD_S`].
    Segments,
    /// `decision`: `explore.Decision`, what the strategy weighed, when the explorer plans.
    Decision,
}

impl ViewTopic {
    /// Every topic, in the order a tick's messages are written.
    pub const ALL: [ViewTopic; 11] = [
        ViewTopic::Scan,
        ViewTopic::Pose,
        ViewTopic::Truth,
        ViewTopic::Tf,
        ViewTopic::Map,
        ViewTopic::Status,
        ViewTopic::Goal,
        ViewTopic::Path,
        ViewTopic::Frontiers,
        ViewTopic::Segments,
        ViewTopic::Decision,
    ];

    /// The name of the topic's schema (see [`super::foxglove_schema`]).
    pub fn schema_name(self) -> &'static str {
        match self {
            ViewTopic::Scan => "foxglove.LaserScan",
            ViewTopic::Pose | ViewTopic::Truth => "foxglove.PoseInFrame",
            ViewTopic::Tf => "foxglove.FrameTransforms",
            ViewTopic::Map | ViewTopic::Segments => "foxglove.Grid",
            ViewTopic::Status => "explore.TrialStatus",
            ViewTopic::Goal | ViewTopic::Path | ViewTopic::Frontiers => "foxglove.SceneUpdate",
            ViewTopic::Decision => "explore.Decision",
        }
    }

    /// The topic's last segment; none for `/tf`, which is not under the trial's prefix.
    fn suffix(self) -> Option<&'static str> {
        match self {
            ViewTopic::Scan => Some("scan"),
            ViewTopic::Pose => Some("pose"),
            ViewTopic::Truth => Some("truth"),
            ViewTopic::Tf => None,
            ViewTopic::Map => Some("map"),
            ViewTopic::Status => Some("status"),
            ViewTopic::Goal => Some("goal"),
            ViewTopic::Path => Some("path"),
            ViewTopic::Frontiers => Some("frontiers"),
            ViewTopic::Segments => Some("segments"),
            ViewTopic::Decision => Some("decision"),
        }
    }
}

/// The frame ids of a view and the topic of its transforms.
#[derive(Debug, Clone)]
struct Frames {
    world: String,
    map: String,
    base: String,
    base_true: String,
    tf_topic: String,
}

/// Turns the ticks of one trial into the view's messages: JSON in Foxglove's schemas, stamped
/// with sim time (`tick × dt_s`), so the same trial always gives the same bytes.
#[derive(Debug, Clone)]
pub struct FoxgloveView {
    prefix: String,
    dt_s: f64,
    map_every_ticks: Tick,
    frames: Frames,
    /// The first tick at which segments may be sent again ([`Self::segments_due`]).
    segments_from_tick: Tick,
}

impl FoxgloveView {
    /// The view of the trial of `keys`, whose ticks are `dt_s` apart: frames `world`, `map`,
    /// `base_link` and `base_link_true`, transforms on `/tf` (one trial per viewer).
    pub fn new(keys: &TrialKeys, dt_s: f64) -> Self {
        let frames = Frames {
            world: "world".into(),
            map: "map".into(),
            base: "base_link".into(),
            base_true: "base_link_true".into(),
            tf_topic: "/tf".into(),
        };
        Self::with_frames(keys, dt_s, frames)
    }

    /// The view of one trial among several in one viewer (`explore monitor`): every frame id
    /// under the trial's key prefix (`explore/<trial>/<robot>/map`, …) and the transforms on the
    /// trial's own `…/tf` topic, so that trials never share a frame.
    pub fn namespaced(keys: &TrialKeys, dt_s: f64) -> Self {
        let p = keys.prefix();
        let frames = Frames {
            world: format!("{p}/world"),
            map: format!("{p}/map"),
            base: format!("{p}/base_link"),
            base_true: format!("{p}/base_link_true"),
            tf_topic: format!("/{p}/tf"),
        };
        Self::with_frames(keys, dt_s, frames)
    }

    fn with_frames(keys: &TrialKeys, dt_s: f64, frames: Frames) -> Self {
        let map_every_ticks = ((MAP_PERIOD_S / dt_s).round() as Tick).max(1);
        Self { prefix: format!("/{}", keys.prefix()), dt_s, map_every_ticks, frames, segments_from_tick: 0 }
    }

    /// `/explore/<trial>/<robot>`, the prefix of every topic but `/tf`.
    pub fn prefix(&self) -> &str {
        &self.prefix
    }

    /// The topic's name.
    pub fn topic(&self, topic: ViewTopic) -> String {
        match topic.suffix() {
            Some(suffix) => format!("{}/{suffix}", self.prefix),
            None => self.frames.tf_topic.clone(),
        }
    }

    /// A tick's sim time in nanoseconds, every message's timestamp.
    pub fn time_ns(&self, tick: Tick) -> u64 {
        (tick as f64 * self.dt_s * 1e9).round() as u64
    }

    fn stamp(&self, tick: Tick) -> Time {
        Time::from_ns(self.time_ns(tick))
    }

    /// Whether the map is due at `tick`: every [`MAP_PERIOD_S`] of sim time.
    pub fn map_period_due(&self, tick: Tick) -> bool {
        tick.is_multiple_of(self.map_every_ticks)
    }

    /// Whether segments of a decision at `tick` are to be sent: at most once per
    /// [`MAP_PERIOD_S`] of sim time, as the map (a segmentation is as large as the map, and
    /// `closest-rr-seg` decides several times a second). Counts the segments as sent when due.
    pub fn segments_due(&mut self, tick: Tick) -> bool {
        let due = tick >= self.segments_from_tick;
        if due {
            self.segments_from_tick = tick + self.map_every_ticks;
        }
        due
    }

    /// Whether this tick's map is due: every [`MAP_PERIOD_S`] of sim time and at the last tick.
    pub fn map_due(&self, t: &TickMessages<'_>) -> bool {
        self.map_period_due(t.true_pose.tick) || matches!(t.status.state, TrialState::Finished(_))
    }

    /// The topic's message at this tick, or none when it has nothing to say then: the map
    /// between its periods or before any cell is observed, the goal and the path in the ticks
    /// where the explorer did not plan.
    pub fn message(
        &mut self,
        topic: ViewTopic,
        t: &TickMessages<'_>,
    ) -> Result<Option<Vec<u8>>, serde_json::Error> {
        if topic == ViewTopic::Map && !self.map_due(t) {
            return Ok(None);
        }
        if topic == ViewTopic::Segments {
            let Some(segments) = t.explorer.decision.as_ref().and_then(|d| d.segments.as_ref()) else {
                return Ok(None);
            };
            if !self.segments_due(t.true_pose.tick) {
                return Ok(None);
            }
            return Ok(self.segments(t.true_pose.tick, segments, t.grid.geometry()).ok());
        }
        self.message_now(topic, t)
    }

    /// [`Self::message`] without the map's period: the map whenever a cell is observed (for a
    /// viewer that has just subscribed), and the segments of every decision that has them.
    pub fn message_now(
        &self,
        topic: ViewTopic,
        t: &TickMessages<'_>,
    ) -> Result<Option<Vec<u8>>, serde_json::Error> {
        let tick = t.true_pose.tick;
        let estimate = t.localization.estimate.pose_in_map;
        match topic {
            ViewTopic::Scan => self.scan(tick, t.scan).map(Some),
            ViewTopic::Pose => self.pose(tick, estimate).map(Some),
            ViewTopic::Truth => self.truth(tick, t.true_pose.true_pose_in_world).map(Some),
            ViewTopic::Tf => self.transforms(tick, estimate, t.true_pose.true_pose_in_world).map(Some),
            ViewTopic::Map => self.map(tick, t.grid),
            ViewTopic::Status => self.status(tick, t.status).map(Some),
            ViewTopic::Goal => t.explorer.goal.as_ref().map(|g| self.goal(tick, estimate, g)).transpose(),
            ViewTopic::Path => t.explorer.path.as_ref().map(|p| self.path(tick, p)).transpose(),
            ViewTopic::Frontiers => {
                let geometry = t.grid.geometry();
                t.explorer.decision.as_ref().map(|d| self.frontiers(tick, d, geometry)).transpose()
            }
            ViewTopic::Segments => {
                let segments = t.explorer.decision.as_ref().and_then(|d| d.segments.as_ref());
                Ok(segments.and_then(|s| self.segments(tick, s, t.grid.geometry()).ok()))
            }
            ViewTopic::Decision => t.explorer.decision.as_ref().map(|d| self.decision(tick, d)).transpose(),
        }
    }

    /// The `scan` topic's message: `foxglove.LaserScan` in the robot's frame.
    pub fn scan(&self, tick: Tick, s: &Scan) -> Result<Vec<u8>, serde_json::Error> {
        let ranges = s.ranges_m.iter().map(|r| if r.is_finite() { f64::from(*r) } else { 0.0 }).collect();
        let end_angle = s.angle_min_rad + s.angle_increment_rad * (s.ranges_m.len().max(1) - 1) as f64;
        serde_json::to_vec(&LaserScan {
            timestamp: self.stamp(tick),
            frame_id: &self.frames.base,
            pose: Pose::planar(Pose2::default()),
            start_angle: s.angle_min_rad,
            end_angle,
            ranges,
            intensities: Vec::new(),
        })
    }

    /// The `pose` topic's message: the estimate in the map frame.
    pub fn pose(&self, tick: Tick, pose_in_map: Pose2) -> Result<Vec<u8>, serde_json::Error> {
        let pose = Pose::planar(pose_in_map);
        serde_json::to_vec(&PoseInFrame { timestamp: self.stamp(tick), frame_id: &self.frames.map, pose })
    }

    /// The `truth` topic's message: the true pose in the world frame.
    pub fn truth(&self, tick: Tick, true_pose_in_world: Pose2) -> Result<Vec<u8>, serde_json::Error> {
        let pose = Pose::planar(true_pose_in_world);
        serde_json::to_vec(&PoseInFrame { timestamp: self.stamp(tick), frame_id: &self.frames.world, pose })
    }

    /// The transforms: `world → map` (identity), `map → base_link` (the estimate) and
    /// `world → base_link_true` (the true pose).
    pub fn transforms(
        &self,
        tick: Tick,
        estimate: Pose2,
        truth: Pose2,
    ) -> Result<Vec<u8>, serde_json::Error> {
        let stamp = self.stamp(tick);
        let f = &self.frames;
        fn transform<'a>(stamp: Time, parent: &'a str, child: &'a str, p: Pose2) -> FrameTransform<'a> {
            let q = Pose::planar(p);
            FrameTransform {
                timestamp: stamp,
                parent_frame_id: parent,
                child_frame_id: child,
                translation: q.position,
                rotation: q.orientation,
            }
        }
        let identity = FrameTransform {
            timestamp: stamp,
            parent_frame_id: &f.world,
            child_frame_id: &f.map,
            translation: Vector3 { x: 0.0, y: 0.0, z: 0.0 },
            rotation: Quaternion { x: 0.0, y: 0.0, z: 0.0, w: 1.0 },
        };
        serde_json::to_vec(&FrameTransforms {
            transforms: vec![
                identity,
                transform(stamp, &f.map, &f.base, estimate),
                transform(stamp, &f.world, &f.base_true, truth),
            ],
        })
    }

    /// The `map` topic's message, none before any cell is observed.
    pub fn map(&self, tick: Tick, grid: &ReflectionGrid) -> Result<Option<Vec<u8>>, serde_json::Error> {
        grid_message(self.stamp(tick), &self.frames.map, grid).map(|g| serde_json::to_vec(&g)).transpose()
    }

    /// The `status` topic's message.
    pub fn status(&self, tick: Tick, status: &TrialStatus) -> Result<Vec<u8>, serde_json::Error> {
        serde_json::to_vec(&StampedStatus { timestamp: self.stamp(tick), status })
    }

    /// The `goal` topic's message: an arrow at the goal in the map frame, facing away from the
    /// robot at `estimate`.
    pub fn goal(&self, tick: Tick, estimate: Pose2, goal: &Goal) -> Result<Vec<u8>, serde_json::Error> {
        let facing = facing(estimate.position(), goal.goal_in_map);
        serde_json::to_vec(&foxglove_scene::goal_scene(self.stamp(tick), &self.frames.map, facing))
    }

    /// The `path` topic's message: a line through the waypoints in the map frame.
    pub fn path(&self, tick: Tick, p: &Path) -> Result<Vec<u8>, serde_json::Error> {
        serde_json::to_vec(&foxglove_scene::path_scene(
            self.stamp(tick),
            &self.frames.map,
            &p.waypoints_in_map,
        ))
    }

    /// The `frontiers` topic's message: the decision's frontier cells and unobservable discs on
    /// the grid of `geometry`.
    pub fn frontiers(
        &self,
        tick: Tick,
        decision: &Decision,
        geometry: &GridGeometry,
    ) -> Result<Vec<u8>, serde_json::Error> {
        let scene = foxglove_scene::frontier_scene(self.stamp(tick), &self.frames.map, decision, geometry);
        serde_json::to_vec(&scene)
    }

    /// The `segments` topic's message; an error when the labels do not fit the grid of
    /// `geometry` or fill their box.
    pub fn segments(
        &self,
        tick: Tick,
        segments: &SegmentLabels,
        geometry: &GridGeometry,
    ) -> Result<Vec<u8>, SegmentsMessageError> {
        let grid = foxglove_scene::segments_grid(self.stamp(tick), &self.frames.map, segments, geometry)?;
        Ok(serde_json::to_vec(&grid)?)
    }

    /// The `decision` topic's message.
    pub fn decision(&self, tick: Tick, decision: &Decision) -> Result<Vec<u8>, serde_json::Error> {
        serde_json::to_vec(&StampedDecision::new(self.stamp(tick), decision))
    }
}

/// Why a `segments` message could not be made.
#[derive(Debug, thiserror::Error)]
pub enum SegmentsMessageError {
    #[error(transparent)]
    Labels(#[from] SegmentLabelsError),
    #[error(transparent)]
    Json(#[from] serde_json::Error),
}

/// A pose at `to`, facing away from `from` (heading 0 when they coincide).
fn facing(from: WorldPoint, to: WorldPoint) -> Pose2 {
    let (dx, dy) = (to.x_m - from.x_m, to.y_m - from.y_m);
    let theta = if dx == 0.0 && dy == 0.0 { 0.0 } else { dy.atan2(dx) };
    Pose2::new(to.x_m, to.y_m, theta)
}

/// The grid's observed box as RGBA: grey `255 (1 − p)` for an observed cell, alpha 0 for an
/// unknown one; none before any cell is observed.
fn grid_message<'a>(stamp: Time, frame_id: &'a str, grid: &ReflectionGrid) -> Option<Grid<'a>> {
    let (x0, y0, x1, y1) = grid.observed_bounds()?;
    let g = *grid.geometry();
    let (columns, rows) = (x1 - x0 + 1, y1 - y0 + 1);
    let mut data = Vec::with_capacity(columns * rows * 4);
    for y in y0..=y1 {
        for x in x0..=x1 {
            let flat = y * g.width as usize + x;
            if grid.is_unknown(flat) {
                data.extend_from_slice(&[0, 0, 0, 0]);
            } else {
                let grey = (255.0 * (1.0 - grid.probability(flat))).round().clamp(0.0, 255.0) as u8;
                data.extend_from_slice(&[grey, grey, grey, 255]);
            }
        }
    }
    let corner =
        Pose2::new(g.origin.x_m + x0 as f64 * g.resolution_m, g.origin.y_m + y0 as f64 * g.resolution_m, 0.0);
    let field = |name, offset| PackedElementField { name, offset, numeric_type: NUMERIC_TYPE_UINT8 };
    Some(Grid {
        timestamp: stamp,
        frame_id,
        pose: Pose::planar(corner),
        column_count: columns as u32,
        cell_size: Vector2 { x: g.resolution_m, y: g.resolution_m },
        row_stride: (columns * 4) as u32,
        cell_stride: 4,
        fields: vec![field("red", 0), field("green", 1), field("blue", 2), field("alpha", 3)],
        data: base64_bytes(&data),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn topics_sit_under_the_trial_s_prefix_but_tf() {
        let keys = TrialKeys::new("t1", "robot1").expect("keys");
        let view = FoxgloveView::new(&keys, 0.1);
        assert_eq!(view.topic(ViewTopic::Scan), "/explore/t1/robot1/scan");
        assert_eq!(view.topic(ViewTopic::Status), "/explore/t1/robot1/status");
        assert_eq!(view.topic(ViewTopic::Tf), "/tf");
        assert_eq!(view.prefix(), "/explore/t1/robot1");
        assert_eq!(view.time_ns(15), 1_500_000_000);
        for topic in ViewTopic::ALL {
            assert!(super::super::foxglove_schema(topic.schema_name()).is_some(), "{topic:?}");
        }
    }

    #[test]
    fn a_goal_faces_away_from_the_robot() {
        let p = facing(WorldPoint { x_m: 1.0, y_m: 1.0 }, WorldPoint { x_m: 1.0, y_m: 3.0 });
        assert!((p.theta_rad - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
        assert_eq!((p.x_m, p.y_m), (1.0, 3.0));
        let same = WorldPoint { x_m: 2.0, y_m: 2.0 };
        assert_eq!(facing(same, same).theta_rad, 0.0);
    }
}
