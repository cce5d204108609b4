//! The report's localization table: per world and localization mode (`truth`, `slam`) the
//! trajectory and map quality of the ok runs, their terminations, and what SLAM costs in coverage
//! against the same trial on the true pose.

use super::report::WorldRows;
use super::result_line::{ResultStatus, TrialMetrics, TrialResultLine};
use super::stats::mean;
use crate::message::Termination;
use crate::nodes::LocalizationMode;
use std::collections::BTreeMap;
use std::fmt::Write as _;

/// The localization of a result line, from its resolved configuration (`localization.mode`).
const LOCALIZATION_POINTER: &str = "/localization/mode";

/// How the report names the localization of a result line whose configuration does not say it
/// (or names one this build does not know).
const UNKNOWN_LOCALIZATION: &str = "unknown";

/// One localization mode's runs in one world.
#[derive(Debug, Clone, PartialEq)]
pub struct LocalizationRow {
    /// `None`: the lines' configuration does not say (or names a mode this build does not know).
    pub localization: Option<LocalizationMode>,
    /// Ok runs.
    pub n: usize,
    pub ate_rmse_median_m: Option<f64>,
    pub ate_rmse_max_m: Option<f64>,
    /// Median over runs of the ATE after the best rigid alignment.
    pub ate_aligned_median_m: Option<f64>,
    /// Median over runs of the translation RMSE of the 1 m RPE.
    pub rpe_1m_translation_median_m: Option<f64>,
    pub rpe_1m_rotation_median_deg: Option<f64>,
    pub map_inconsistent_median: Option<f64>,
    pub coverage_mean: Option<f64>,
    /// Mean over runs of the coverage after the best rigid alignment (runs that have it).
    pub coverage_aligned_mean: Option<f64>,
    /// Runs per termination, in the order of their names (`no_frontier`, `time_cap`, ...).
    pub terminations: BTreeMap<Termination, usize>,
    /// Of the pairs (same world, seed and configuration but for the localization) this row's
    /// `slam` run has with a `truth` run: the smallest `coverage(slam) − coverage(truth)` and its
    /// seed, and how many pairs there were. `None` for other rows or without pairs.
    pub worst_coverage_vs_truth: Option<(f64, u64, usize)>,
    /// The largest heading standard deviation a run's odometry left in its map before a scan
    /// anchored it (a start that sees nothing): an error no scan can correct.
    pub anchor_heading_sigma_max_deg: Option<f64>,
}

/// The localization rows of one world, in the order the modes first appear.
#[derive(Debug, Clone, PartialEq)]
pub struct WorldLocalization {
    pub world: String,
    pub rows: Vec<LocalizationRow>,
}

fn localization_of(line: &TrialResultLine) -> Option<LocalizationMode> {
    line.parameters.pointer(LOCALIZATION_POINTER).and_then(|v| v.as_str()).and_then(|s| s.parse().ok())
}

/// The line's configuration without its localization mode: equal for two trials that differ
/// only in localization (whatever their strategy labels).
fn configuration_but_localization(line: &TrialResultLine) -> String {
    let mut p = line.parameters.clone();
    if let Some(l) = p.get_mut("localization").and_then(|l| l.as_object_mut()) {
        l.remove("mode");
    }
    p.to_string()
}

/// The median of the finite values (the mean of the two middle ones for an even count).
fn median(values: impl Iterator<Item = Option<f64>>) -> Option<f64> {
    let mut v: Vec<f64> = values.flatten().filter(|x| x.is_finite()).collect();
    if v.is_empty() {
        return None;
    }
    v.sort_by(f64::total_cmp);
    let n = v.len();
    Some(if n % 2 == 1 { v[n / 2] } else { 0.5 * (v[n / 2 - 1] + v[n / 2]) })
}

/// An ok run and its figures.
type Run<'a> = (&'a TrialResultLine, &'a TrialMetrics);
/// A localization mode and its runs.
type ModeRuns<'a> = (Option<LocalizationMode>, Vec<Run<'a>>);

fn row_of(localization: Option<LocalizationMode>, runs: &[Run<'_>]) -> LocalizationRow {
    let mut terminations = BTreeMap::new();
    for (_, m) in runs {
        *terminations.entry(m.termination).or_insert(0) += 1;
    }
    let coverages: Vec<f64> = runs.iter().map(|(_, m)| m.coverage).collect();
    LocalizationRow {
        localization,
        n: runs.len(),
        ate_rmse_median_m: median(runs.iter().map(|(_, m)| m.ate_rmse_m)),
        ate_rmse_max_m: runs
            .iter()
            .filter_map(|(_, m)| m.ate_rmse_m)
            .filter(|x| x.is_finite())
            .reduce(f64::max),
        ate_aligned_median_m: median(runs.iter().map(|(_, m)| m.ate_aligned_rmse_m)),
        rpe_1m_translation_median_m: median(runs.iter().map(|(_, m)| m.rpe_1m_translation_rmse_m)),
        rpe_1m_rotation_median_deg: median(runs.iter().map(|(_, m)| m.rpe_1m_rotation_rmse_deg)),
        map_inconsistent_median: median(runs.iter().map(|(_, m)| m.map_inconsistent_fraction)),
        coverage_mean: mean(&coverages),
        coverage_aligned_mean: mean(&runs.iter().filter_map(|(_, m)| m.coverage_aligned).collect::<Vec<_>>()),
        terminations,
        worst_coverage_vs_truth: None,
        anchor_heading_sigma_max_deg: runs
            .iter()
            .filter_map(|(_, m)| m.anchor_heading_sigma_deg)
            .filter(|x| x.is_finite())
            .reduce(f64::max),
    }
}

/// Groups the ok results by world (in trial-index order) and localization.
pub fn summarize_localization<'a>(
    results: impl IntoIterator<Item = &'a TrialResultLine>,
) -> Vec<WorldLocalization> {
    let mut sorted: Vec<Run<'a>> = results
        .into_iter()
        .filter(|l| l.status == ResultStatus::Ok)
        .filter_map(|l| l.summary.as_ref().map(|m| (l, m)))
        .collect();
    sorted.sort_by_key(|(l, _)| l.index);
    let mut worlds: Vec<(String, Vec<ModeRuns<'_>>)> = Vec::new();
    for (line, m) in sorted {
        let wi = worlds.iter().position(|(w, _)| *w == line.world).unwrap_or_else(|| {
            worlds.push((line.world.clone(), Vec::new()));
            worlds.len() - 1
        });
        let modes = &mut worlds[wi].1;
        let loc = localization_of(line);
        let mi = modes.iter().position(|(l, _)| *l == loc).unwrap_or_else(|| {
            modes.push((loc, Vec::new()));
            modes.len() - 1
        });
        modes[mi].1.push((line, m));
    }
    worlds
        .into_iter()
        .map(|(world, modes)| {
            let truth: BTreeMap<(u64, String), f64> = modes
                .iter()
                .filter(|(l, _)| *l == Some(LocalizationMode::Truth))
                .flat_map(|(_, runs)| runs.iter())
                .map(|(l, m)| ((l.seed, configuration_but_localization(l)), m.coverage))
                .collect();
            let rows = modes
                .iter()
                .map(|(loc, runs)| {
                    let mut row = row_of(*loc, runs);
                    if *loc == Some(LocalizationMode::Slam) {
                        let diffs: Vec<(f64, u64)> = runs
                            .iter()
                            .filter_map(|(l, m)| {
                                let t = truth.get(&(l.seed, configuration_but_localization(l)))?;
                                Some((m.coverage - t, l.seed))
                            })
                            .collect();
                        row.worst_coverage_vs_truth = diffs
                            .iter()
                            .copied()
                            .min_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)))
                            .map(|(d, seed)| (d, seed, diffs.len()));
                    }
                    row
                })
                .collect();
            WorldLocalization { world, rows }
        })
        .collect()
}

fn fmt_opt(v: Option<f64>, digits: usize) -> String {
    v.map_or("–".into(), |x| format!("{x:.digits$}"))
}

/// The localization table of one world (Markdown).
pub fn localization_table(w: &WorldLocalization) -> String {
    let mut out = String::new();
    let _ = writeln!(
        out,
        "| localization | n | ATE RMSE median (m) | ATE RMSE max (m) | ATE aligned median (m) | RPE 1 m median (m / deg) | map inconsistent median | coverage mean | coverage aligned mean | terminations | coverage slam − truth, worst seed | heading σ before anchoring, max (°) |"
    );
    let _ = writeln!(out, "|---|---:|---:|---:|---:|---:|---:|---:|---:|---|---:|---:|");
    for r in &w.rows {
        let rpe = match (r.rpe_1m_translation_median_m, r.rpe_1m_rotation_median_deg) {
            (Some(t), Some(d)) => format!("{t:.3} / {d:.2}"),
            _ => "–".into(),
        };
        let terminations =
            r.terminations.iter().map(|(k, n)| format!("{k}: {n}")).collect::<Vec<_>>().join(", ");
        let diff = r
            .worst_coverage_vs_truth
            .map_or("–".into(), |(d, seed, pairs)| format!("{d:+.3} (seed {seed}, {pairs} pairs)"));
        let _ = writeln!(
            out,
            "| {} | {} | {} | {} | {} | {rpe} | {} | {} | {} | {terminations} | {diff} | {} |",
            r.localization.map_or(UNKNOWN_LOCALIZATION, LocalizationMode::as_str),
            r.n,
            fmt_opt(r.ate_rmse_median_m, 3),
            fmt_opt(r.ate_rmse_max_m, 3),
            fmt_opt(r.ate_aligned_median_m, 3),
            fmt_opt(r.map_inconsistent_median, 3),
            fmt_opt(r.coverage_mean, 3),
            fmt_opt(r.coverage_aligned_mean, 3),
            fmt_opt(r.anchor_heading_sigma_max_deg, 2),
        );
    }
    out
}

/// The report's localization section of one world: a heading line and the table.
pub fn localization_section(w: &WorldRows) -> String {
    let runs = w.rows.iter().flat_map(|r| r.runs.iter());
    let Some(world) = summarize_localization(runs).into_iter().next() else { return String::new() };
    let mut out = String::from(
        "Localization (ATE without alignment, and after the best rigid alignment as the TUM tools give it; RPE over 1 m of true path, translation RMSE / rotation RMSE; map inconsistent: fraction of the map's obstacle cells off the true obstacles; heading σ before anchoring: the odometry model's heading standard deviation when a scan first anchored the map, an error no scan can correct, large where the start sees nothing):\n\n",
    );
    out.push_str(&localization_table(&world));
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::experiment::result_line::{PROGRAM_VERSION, TrialMetrics};
    use crate::strategy::StrategyKind;
    use Termination::{NoFrontier, Stuck, TimeCap};

    fn ate_rmse_m_of(mode: &str, seed: u64) -> Option<f64> {
        Some(if mode == "slam" { 0.02 * seed as f64 } else { 0.0 })
    }

    fn line(index: usize, seed: u64, mode: &str, coverage: f64, termination: Termination) -> TrialResultLine {
        TrialResultLine {
            index,
            key: format!("cave/{mode}/seed{seed}"),
            world: "cave".into(),
            strategy: format!("closest-{mode}"),
            strategy_kind: StrategyKind::Closest,
            seed,
            sweep: vec![],
            status: ResultStatus::Ok,
            reason: None,
            attempts: 1,
            experiment: "t".into(),
            experiment_sha256: "0".into(),
            program_version: PROGRAM_VERSION.into(),
            parameters: serde_json::json!({"seed": seed, "localization": {"mode": mode, "beam_count": 360}}),
            summary: Some(TrialMetrics {
                path_length_m: 70.0,
                coverage,
                coverage_aligned: Some(coverage + 0.001),
                sim_time_s: 100.0,
                wall_time_s: 1.0,
                ticks: 1001,
                goals: 10,
                plans: 12,
                termination,
                trajectory_sha256: String::new(),
                run_digest: None,
                blocked_moves: 0,
                ate_rmse_m: ate_rmse_m_of(mode, seed),
                ate_max_m: None,
                ate_aligned_rmse_m: ate_rmse_m_of(mode, seed).map(|a| a / 2.0),
                rpe_1m_translation_rmse_m: Some(0.01),
                rpe_1m_rotation_rmse_deg: Some(0.5),
                map_inconsistent_fraction: Some(0.01),
                // A blind start's unrecoverable heading on seed 2 of the SLAM runs only.
                anchor_heading_sigma_deg: (mode == "slam").then_some(if seed == 2 { 0.83 } else { 0.0 }),
                registration_failures: 0,
                coverage_curve: vec![],
            }),
            peak_rss_kib: None,
            trial_dir: None,
            reproduce: String::new(),
            recorded_unix_s: None,
        }
    }

    #[test]
    fn rows_per_localization_with_the_worst_coverage_difference() {
        let results = vec![
            line(0, 1, "truth", 0.99, NoFrontier),
            line(1, 2, "truth", 0.98, NoFrontier),
            line(2, 3, "truth", 0.99, NoFrontier),
            line(3, 1, "slam", 0.97, NoFrontier),
            line(4, 2, "slam", 0.90, TimeCap),
            line(5, 3, "slam", 0.99, Stuck),
        ];
        let w = summarize_localization(&results);
        assert_eq!(w.len(), 1);
        let [truth, slam] = &w[0].rows[..] else { panic!("{w:?}") };
        assert_eq!((truth.localization, truth.n), (Some(LocalizationMode::Truth), 3));
        assert_eq!(truth.worst_coverage_vs_truth, None);
        assert_eq!(slam.ate_rmse_median_m, Some(0.04));
        assert!((slam.ate_rmse_max_m.unwrap() - 0.06).abs() < 1e-12);
        let (d, seed, pairs) = slam.worst_coverage_vs_truth.unwrap();
        assert!((d + 0.08).abs() < 1e-12 && seed == 2 && pairs == 3, "{d} {seed} {pairs}");
        assert_eq!(
            (slam.anchor_heading_sigma_max_deg, truth.anchor_heading_sigma_max_deg),
            (Some(0.83), None)
        );
        let table = localization_table(&w[0]);
        assert!(
            table.contains("| slam | 3 | 0.040 | 0.060 | 0.020 | 0.010 / 0.50 | 0.010 | 0.953 | 0.954 |"),
            "{table}"
        );
        assert!(table.contains("no_frontier: 1, stuck: 1, time_cap: 1"), "{table}");
        assert!(table.contains("-0.080 (seed 2, 3 pairs) | 0.83 |"), "{table}");
        assert!(table.contains("| truth | 3 | 0.000 |"), "{table}");
    }

    #[test]
    fn one_localization_gives_one_row_and_missing_figures_dashes() {
        let mut l = line(0, 1, "slam", 0.9, NoFrontier);
        l.parameters = serde_json::json!({});
        l.summary.as_mut().unwrap().rpe_1m_translation_rmse_m = None;
        let w = summarize_localization(&[l, line(1, 1, "slam", 0.95, NoFrontier)]);
        assert_eq!(w[0].rows.len(), 2, "{w:?}");
        assert_eq!(w[0].rows[0].localization, None);
        let table = localization_table(&w[0]);
        assert!(table.contains("| unknown | 1 | 0.020 | 0.020 | 0.010 | – |"), "{table}");
        let w = summarize_localization(&[line(0, 1, "truth", 0.9, NoFrontier)]);
        assert_eq!(w[0].rows.len(), 1);
        assert_eq!(median([Some(1.0), None, Some(f64::NAN), Some(3.0)].into_iter()), Some(2.0));
        assert_eq!(median(std::iter::empty()), None);
    }
}
