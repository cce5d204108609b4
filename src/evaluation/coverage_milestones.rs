//! Explore-Bench's efficiency metrics (Xu et al., "Explore-Bench: Data Sets, Metrics and
//! Evaluations for Frontier-based and Deep-reinforcement-learning-based Autonomous Exploration",
//! ICRA 2022): the sim time and the distance travelled until the coverage first reached 90 % and
//! 99 % of its final value (T90, T99). The final tenth of an exploration is often a long tail of
//! small frontiers; T90 says how fast a strategy gets the bulk of the map.

use serde::{Deserialize, Serialize};

/// The fractions of the final coverage reported: T90 and T99.
pub const COVERAGE_MILESTONE_FRACTIONS: [f64; 2] = [0.9, 0.99];

/// When a trial's coverage first reached `fraction` of its final value.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CoverageMilestone {
    pub fraction: f64,
    pub sim_time_s: f64,
    pub path_length_m: f64,
}

/// The milestone of `fraction` of `final_coverage` on a coverage curve of `(sim_time_s,
/// path_length_m, coverage)` samples in time order, linearly interpolated between the two
/// samples around it (the curve is sampled every few seconds). `None` for a final coverage that
/// is not positive or a curve that never reaches the target.
pub fn coverage_milestone(
    curve: impl IntoIterator<Item = (f64, f64, f64)>,
    final_coverage: f64,
    fraction: f64,
) -> Option<CoverageMilestone> {
    if !(final_coverage > 0.0 && final_coverage.is_finite()) {
        return None;
    }
    let target = fraction * final_coverage;
    let mut before: Option<(f64, f64, f64)> = None;
    for (t, d, c) in curve {
        if c >= target {
            let (sim_time_s, path_length_m) = match before {
                Some((t0, d0, c0)) if c > c0 => {
                    let k = (target - c0) / (c - c0);
                    (t0 + k * (t - t0), d0 + k * (d - d0))
                }
                _ => (t, d),
            };
            return Some(CoverageMilestone { fraction, sim_time_s, path_length_m });
        }
        before = Some((t, d, c));
    }
    None
}

/// [`coverage_milestone`] for each of [`COVERAGE_MILESTONE_FRACTIONS`] that the curve reaches.
pub fn coverage_milestones(curve: &[(f64, f64, f64)], final_coverage: f64) -> Vec<CoverageMilestone> {
    COVERAGE_MILESTONE_FRACTIONS
        .iter()
        .filter_map(|&f| coverage_milestone(curve.iter().copied(), final_coverage, f))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn milestones_are_interpolated_between_samples() {
        // Coverage 0, 0.5, 0.8, 1.0 at 0, 10, 20, 30 s and 0, 4, 8, 12 m: 90 % of 1.0 lies half
        // way between 20 s (0.8) and 30 s (1.0); 99 % at 95 % of that step.
        let curve = [(0.0, 0.0, 0.0), (10.0, 4.0, 0.5), (20.0, 8.0, 0.8), (30.0, 12.0, 1.0)];
        let m = coverage_milestones(&curve, 1.0);
        assert_eq!(m.len(), 2);
        assert!((m[0].sim_time_s - 25.0).abs() < 1e-9 && (m[0].path_length_m - 10.0).abs() < 1e-9, "{m:?}");
        assert!((m[1].sim_time_s - 29.5).abs() < 1e-9 && (m[1].path_length_m - 11.8).abs() < 1e-9, "{m:?}");
        assert_eq!(m[1].fraction, 0.99);
    }

    #[test]
    fn a_first_sample_already_past_the_target_is_the_milestone() {
        let m = coverage_milestone([(0.0, 0.0, 0.95), (5.0, 1.0, 1.0)], 1.0, 0.9).expect("reached at once");
        assert_eq!((m.sim_time_s, m.path_length_m), (0.0, 0.0));
    }

    #[test]
    fn nothing_covered_or_never_reached_gives_none() {
        assert!(coverage_milestones(&[(0.0, 0.0, 0.0)], 0.0).is_empty());
        assert!(coverage_milestones(&[(0.0, 0.0, 0.1)], f64::NAN).is_empty());
        // A final coverage above anything the curve saw (a curve cut short).
        assert!(coverage_milestone([(0.0, 0.0, 0.1), (5.0, 1.0, 0.5)], 1.0, 0.9).is_none());
    }
}
