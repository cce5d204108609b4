//! [`SegmentedClosestFrontier`]: the strategy `closest-rr-seg` (Holz et al. 2010, sec. 2.4), the closest
//! frontier with repetitive re-checking, preferring those in the robot's map segment; [`segment_known_space`]
//! segments the map's known-free space.

use super::{ExplorationView, GoalChoice, Strategy, StrategyKind, closest_candidates, closest_of};
use crate::grid::{CellIndex, ReflectionGrid};
use crate::message::{DECISION_CANDIDATES_MAX, Decision, DecisionCandidate, GoalReason, SegmentLabels};
use crate::segmentation::{Segmentation, SegmentationParams, segment};
use rand_chacha::ChaCha8Rng;

/// Closest frontier with repetitive re-checking and map segmentation (Holz et al. 2010,
/// sec. 2.4): the map built so far is segmented into rooms; if some frontier cells lie in the
/// robot's segment, the closest of those is chosen, else the closest of all.
///
/// The free space segmented is the map's known-free cells (observed, p ≤ p_free) inside the box of
/// observed cells; unknown and occupied cells are walls for the Voronoi diagram.
pub struct SegmentedClosestFrontier {
    params: SegmentationParams,
    free: Vec<bool>,
    /// The last decision's frontier cells in the robot's segment (ascending flat index); none
    /// when the robot's cell had no segment.
    in_segment: Option<Vec<u32>>,
    /// The last decision's segmentation, as a decision carries it.
    segments: Option<SegmentLabels>,
}

impl SegmentedClosestFrontier {
    pub fn new(params: SegmentationParams) -> Self {
        Self { params, free: Vec::new(), in_segment: None, segments: None }
    }
}

/// The segmentation of `grid`'s known-free space, computed over the box of observed cells, with
/// labels returned for that box: `(segmentation, x0, y0)`.
pub fn segment_known_space(
    grid: &ReflectionGrid,
    p_free: f32,
    params: &SegmentationParams,
    free: &mut Vec<bool>,
) -> Option<(Segmentation, usize, usize)> {
    let (x0, y0, x1, y1) = grid.observed_bounds()?;
    let g = grid.geometry();
    let width = g.width as usize;
    let (w, h) = (x1 + 1 - x0, y1 + 1 - y0);
    free.clear();
    for y in y0..=y1 {
        free.extend((x0..=x1).map(|x| {
            let c = grid.get(y * width + x);
            !c.is_unknown() && c.probability() <= p_free
        }));
    }
    Some((segment(free, w, h, g.resolution_m, params), x0, y0))
}

impl Strategy for SegmentedClosestFrontier {
    fn kind(&self) -> StrategyKind {
        StrategyKind::ClosestRrSeg
    }

    fn select_goal(
        &mut self,
        view: &ExplorationView<'_>,
        reason: GoalReason,
        _rng: &mut ChaCha8Rng,
    ) -> Option<GoalChoice> {
        self.in_segment = None;
        self.segments = None;
        let overall = closest_of(view, view.frontiers.iter().copied())?;
        let p_free = view.traversability.p_free();
        let Some((seg, x0, y0)) = segment_known_space(view.grid, p_free, &self.params, &mut self.free) else {
            return Some(GoalChoice::frontier(overall, reason));
        };
        let width = view.grid.geometry().width as usize;
        let label_of = |flat: usize| -> u32 {
            let (x, y) = (flat % width, flat / width);
            if x < x0 || y < y0 || x - x0 >= seg.width || y - y0 >= seg.height {
                return 0;
            }
            seg.labels[(y - y0) * seg.width + (x - x0)]
        };
        let robot_label = label_of(view.robot_flat);
        let corner = CellIndex::new(x0 as i32, y0 as i32);
        self.segments = Some(SegmentLabels::from_labels(
            corner,
            seg.width as u32,
            &seg.labels,
            robot_label,
            seg.segment_count,
        ));
        if robot_label == 0 {
            return Some(GoalChoice::frontier(overall, reason));
        }
        let in_segment: Vec<u32> =
            view.frontiers.iter().copied().filter(|&f| label_of(f as usize) == robot_label).collect();
        let closest_in_segment = closest_of(view, in_segment.iter().copied());
        self.in_segment = Some(in_segment);
        match closest_in_segment {
            Some(flat) if flat != overall => Some(GoalChoice::frontier(flat, GoalReason::SegmentPreference)),
            Some(flat) => Some(GoalChoice::frontier(flat, reason)),
            None => Some(GoalChoice::frontier(overall, reason)),
        }
    }

    /// The closest frontier cells in the robot's segment first, then the closest of the others
    /// (half the places are kept for those, so that the frontier a preference passed over shows).
    fn describe(&self, view: &ExplorationView<'_>, decision: &mut Decision) {
        let k = DECISION_CANDIDATES_MAX;
        decision.segments = self.segments.clone();
        let Some(inside) = &self.in_segment else {
            decision.candidates = closest_candidates(view, view.frontiers.iter().copied(), k);
            return;
        };
        let outside = view.frontiers.iter().copied().filter(|f| inside.binary_search(f).is_err());
        let mut first = closest_candidates(view, inside.iter().copied(), k);
        let mut rest = closest_candidates(view, outside, k);
        first.truncate(k - rest.len().min(k / 2));
        rest.truncate(k - first.len());
        for c in &mut first {
            c.in_robot_segment = Some(true);
        }
        first.extend(rest.into_iter().map(|c| DecisionCandidate { in_robot_segment: Some(false), ..c }));
        decision.candidates = first;
    }

    fn keep_goal(&mut self, grid: &ReflectionGrid, goal_flat: usize) -> bool {
        grid.has_unknown_neighbour(goal_flat)
    }
}
