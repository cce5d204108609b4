//! [`Decision`]: one goal decision of the explorer as data, with what the strategy weighed.

use super::{GoalReason, Tick};
use crate::geometry::{Pose2, WorldPoint};
use crate::grid::CellIndex;
use serde::{Deserialize, Serialize};

/// At most this many candidates are kept in a [`Decision`], the best first: enough to see what
/// the runner-up lost by, small enough to publish at every decision (a frontier of a large map
/// has thousands of cells; their number is in `frontier_cells`).
pub const DECISION_CANDIDATES_MAX: usize = 10;

/// A candidate goal and its score terms. A strategy fills the terms it uses; the others are none.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct DecisionCandidate {
    pub cell: CellIndex,
    /// The cell's centre (for `dt`: the candidate pose's position).
    pub point_in_map: WorldPoint,
    /// Length of the planned path from the robot (Dijkstra cost; for `dt` the path to the
    /// candidate's frontier plus the step to the pose: its `L`), metres.
    pub path_cost_m: f64,
    /// `closest-rr-seg`: whether the cell lies in the robot's map segment.
    pub in_robot_segment: Option<bool>,
    /// `dt`: the expected information gain `I` of a scan from the pose, nats.
    pub gain_nats: Option<f64>,
    /// `dt`: the utility `u = I · exp(−λ · L)`.
    pub utility: Option<f64>,
}

/// The decision-theoretic strategy's figures of one decision.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct DtDecisionTerms {
    /// λ of `u = I · exp(−λ · L)`, per metre.
    pub lambda_per_m: f64,
    /// Candidate poses drawn, and the sampling attempts it took.
    pub candidates: u32,
    pub attempts: u32,
    /// Candidates whose scan was simulated (the others could not win by their gain's bound).
    pub scored: u32,
    /// Whether the strategy fell back to the closest frontier (no candidate with a gain).
    pub fell_back_to_closest: bool,
}

/// A row of map cells: `cells` cells from `first` toward +x (ascending flat index).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct CellRun {
    pub first: CellIndex,
    pub cells: u32,
}

impl CellRun {
    /// The runs of `flats` (flat indices on a grid `width_cells` wide, ascending): consecutive
    /// cells of one row join one run.
    pub fn runs_of(flats: &[u32], width_cells: u32) -> Vec<CellRun> {
        let mut runs: Vec<CellRun> = Vec::new();
        let mut last: Option<u32> = None;
        for &flat in flats {
            let (x, y) = (flat % width_cells.max(1), flat / width_cells.max(1));
            match (last, runs.last_mut()) {
                (Some(l), Some(run)) if flat == l + 1 && x != 0 => run.cells += 1,
                _ => runs.push(CellRun { first: CellIndex::new(x as i32, y as i32), cells: 1 }),
            }
            last = Some(flat);
        }
        runs
    }
}

/// A run of equal labels in row-major order.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct LabelRun {
    /// 0: no segment (an obstacle or unknown cell); else the segment's number.
    pub label: u32,
    pub cells: u32,
}

/// Why a [`SegmentLabels`] cannot be expanded into labels.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum SegmentLabelsError {
    #[error("segment labels: a box of {width} x {height} cells exceeds {limit} cells")]
    TooLarge { width: u32, height: u32, limit: u64 },
    #[error("segment labels: the runs hold {runs} cells, the box {cells}")]
    RunsMismatch { runs: u64, cells: u64 },
}

/// `closest-rr-seg`'s segmentation of the known map at a decision (Holz et al. 2010, sec. 2.4):
/// the labels of a box of cells from `corner` (its lowest row and column), `width_cells` ×
/// `height_cells`, row after row from the bottom, run-length coded.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct SegmentLabels {
    pub corner: CellIndex,
    pub width_cells: u32,
    pub height_cells: u32,
    /// The segment of the robot's cell (0: none).
    pub robot_label: u32,
    pub segment_count: u32,
    pub runs: Vec<LabelRun>,
}

impl SegmentLabels {
    /// Codes `labels` (row-major, `width_cells` per row) as runs.
    pub fn from_labels(
        corner: CellIndex,
        width_cells: u32,
        labels: &[u32],
        robot_label: u32,
        segment_count: u32,
    ) -> Self {
        let mut runs: Vec<LabelRun> = Vec::new();
        for &label in labels {
            match runs.last_mut() {
                Some(run) if run.label == label => run.cells += 1,
                _ => runs.push(LabelRun { label, cells: 1 }),
            }
        }
        let height_cells = if width_cells == 0 { 0 } else { (labels.len() / width_cells as usize) as u32 };
        Self { corner, width_cells, height_cells, robot_label, segment_count, runs }
    }

    /// The labels, row-major; refused when the box exceeds `limit_cells` or the runs do not
    /// fill it exactly (a message from elsewhere is not trusted to).
    pub fn labels(&self, limit_cells: u64) -> Result<Vec<u32>, SegmentLabelsError> {
        let cells = u64::from(self.width_cells) * u64::from(self.height_cells);
        if cells > limit_cells {
            return Err(SegmentLabelsError::TooLarge {
                width: self.width_cells,
                height: self.height_cells,
                limit: limit_cells,
            });
        }
        let runs: u64 = self.runs.iter().map(|r| u64::from(r.cells)).sum();
        if runs != cells {
            return Err(SegmentLabelsError::RunsMismatch { runs, cells });
        }
        let mut labels = Vec::with_capacity(cells as usize);
        for run in &self.runs {
            labels.extend(std::iter::repeat_n(run.label, run.cells as usize));
        }
        Ok(labels)
    }
}

/// One goal decision of the explorer: published on `explore/<trial>/<robot>/decision` whenever
/// the explorer plans (Holz et al. 2010, Fig. 3, step 5), including the last plan, which finds no
/// frontier and ends the trial.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Decision {
    pub tick: Tick,
    /// Why a goal was needed: `new_goal`, `recheck` or `replan`.
    pub trigger: GoalReason,
    /// Why this goal (`segment_preference` when the robot's segment won over the closest frontier);
    /// none when no goal was chosen.
    pub choice: Option<GoalReason>,
    pub robot_in_map: Pose2,
    /// Reachable frontier cells the strategy chose among (after the unobservable ones were taken out).
    pub frontier_cells: u32,
    /// Cells marked unobservable so far (goals that stayed frontiers though the robot reached them
    /// or gave up on them, with their neighbourhood).
    pub unobservable_cells: u32,
    /// The reachable frontier cells themselves, as row runs (`frontier_cells` cells in all).
    pub frontier: Vec<CellRun>,
    /// The centres of the discs marked unobservable, in the order they were marked; each disc
    /// holds the cells within `unobservable_radius_m` of its centre.
    pub unobservable_centres: Vec<CellIndex>,
    pub unobservable_radius_m: f64,
    /// The chosen goal; none when no frontier is left.
    pub chosen: Option<DecisionCandidate>,
    /// The best candidates by the strategy's own order, at most [`DECISION_CANDIDATES_MAX`]:
    /// closest, closest-rr and random by path cost (random draws uniformly, whatever the cost);
    /// closest-rr-seg those in the robot's segment first; dt by utility.
    pub candidates: Vec<DecisionCandidate>,
    pub dt: Option<DtDecisionTerms>,
    /// `closest-rr-seg`: the segmentation the choice was made on; none for the other strategies
    /// and when nothing was segmented.
    pub segments: Option<SegmentLabels>,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frontier_cells_join_runs_within_a_row_only() {
        // Width 4: cells 2, 3 | 4 (next row) | 6, 7 | 9.
        let runs = CellRun::runs_of(&[2, 3, 4, 6, 7, 9], 4);
        let got: Vec<(i32, i32, u32)> = runs.iter().map(|r| (r.first.x, r.first.y, r.cells)).collect();
        assert_eq!(got, vec![(2, 0, 2), (0, 1, 1), (2, 1, 2), (1, 2, 1)]);
        assert!(CellRun::runs_of(&[], 4).is_empty());
    }

    #[test]
    fn segment_labels_round_trip_and_bad_runs_are_refused() {
        let labels = [0, 0, 1, 1, 1, 2, 0, 0, 2];
        let s = SegmentLabels::from_labels(CellIndex::new(5, 6), 3, &labels, 1, 2);
        assert_eq!((s.width_cells, s.height_cells, s.runs.len()), (3, 3, 5));
        assert_eq!(s.labels(9).expect("fits"), labels);
        assert!(matches!(s.labels(8), Err(SegmentLabelsError::TooLarge { .. })));
        let mut short = s.clone();
        short.runs.pop();
        assert_eq!(short.labels(100), Err(SegmentLabelsError::RunsMismatch { runs: 8, cells: 9 }));
    }
}
