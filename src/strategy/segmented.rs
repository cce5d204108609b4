use super::{ExplorationView, GoalChoice, Strategy, StrategyKind, closest_of};
use crate::grid::ReflectionGrid;
use crate::message::GoalReason;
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
}

impl SegmentedClosestFrontier {
    pub fn new(params: SegmentationParams) -> Self {
        Self { params, free: Vec::new() }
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
        let overall = closest_of(view, view.frontiers.iter().copied())?;
        let p_free = view.traversability.p_free();
        let Some((seg, x0, y0)) = segment_known_space(view.grid, p_free, &self.params, &mut self.free) else {
            return Some(GoalChoice { flat: overall, reason });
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
        if robot_label == 0 {
            return Some(GoalChoice { flat: overall, reason });
        }
        let in_segment = view.frontiers.iter().copied().filter(|&f| label_of(f as usize) == robot_label);
        match closest_of(view, in_segment) {
            Some(flat) if flat != overall => Some(GoalChoice { flat, reason: GoalReason::SegmentPreference }),
            Some(flat) => Some(GoalChoice { flat, reason }),
            None => Some(GoalChoice { flat: overall, reason }),
        }
    }

    fn keep_goal(&mut self, grid: &ReflectionGrid, goal_flat: usize) -> bool {
        grid.has_unknown_neighbour(goal_flat)
    }
}
