//! `explore report`: per world a table of path lengths (the paper's Tables 1–3) with n, 95 %
//! confidence intervals, Welch's t-test against `closest` and the published numbers beside ours;
//! the figures of [`super::report_figures`]; the run's wall time, throughput, failures and retries.

use super::paper::{PAPER_RUNS, PaperResult, paper_result, paper_table};
use super::report_figures::{WorldFigures, write_world_figures};
use super::report_slam::localization_section;
use super::result_line::{ResultStatus, SweepSetting, TrialResultLine};
use super::results_store::{OpenReport, ResultsError, ResultsStore, read_results};
use super::session_log::{SessionEvent, SessionRecord, read_sessions};
use super::stats::{WelchTest, confidence_interval_95, mean, sample_std, welch_from_summary, welch_t_test};
use crate::message::Termination;
use crate::output::{OutputError, write_atomically};
use crate::strategy::StrategyKind;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

pub const REPORT_FILE: &str = "report.md";
pub const FIGURES_DIR: &str = "figures";
/// The file `explore trial` writes next to a trial's outputs.
pub const TRIAL_RESULT_FILE: &str = "result.json";

#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    #[error(transparent)]
    Results(#[from] ResultsError),
    #[error(transparent)]
    Output(#[from] OutputError),
    #[error("{path}: not a trial result ({message})")]
    TrialResult { path: PathBuf, message: String },
    #[error("{0}: no results (neither results.jsonl nor trials/*/result.json hold any)")]
    NoResults(PathBuf),
}

/// One strategy (and sweep setting) in one world: its runs and their statistics.
#[derive(Debug, Clone)]
pub struct StrategyRow {
    /// The strategy's label, with the sweep settings if any.
    pub label: String,
    pub strategy: String,
    pub kind: StrategyKind,
    pub dt_samples: Option<usize>,
    pub sweep: Vec<SweepSetting>,
    /// Ok runs, by seed.
    pub runs: Vec<TrialResultLine>,
    pub failed: usize,
    pub path_lengths_m: Vec<f64>,
    pub mean_m: Option<f64>,
    pub std_m: Option<f64>,
    pub ci95_m: Option<(f64, f64)>,
    /// Welch's t-test against the `closest` row with the same sweep settings.
    pub welch_vs_closest: Option<WelchTest>,
    pub is_reference: bool,
    pub paper: Option<&'static PaperResult>,
    /// Welch's t-test of the published numbers against the paper's closest frontier.
    pub paper_welch_vs_closest: Option<WelchTest>,
    pub coverage_mean: Option<f64>,
    pub no_frontier_runs: usize,
}

impl StrategyRow {
    /// The run with the median path length (the lower one of the two middle runs for an even
    /// count).
    pub fn median_run(&self) -> Option<&TrialResultLine> {
        let mut runs: Vec<&TrialResultLine> = self.runs.iter().collect();
        runs.sort_by(|a, b| {
            let (pa, pb) =
                (a.summary.as_ref().map(|s| s.path_length_m), b.summary.as_ref().map(|s| s.path_length_m));
            pa.partial_cmp(&pb).unwrap_or(std::cmp::Ordering::Equal).then(a.seed.cmp(&b.seed))
        });
        runs.get(runs.len().saturating_sub(1) / 2).copied()
    }
}

/// The rows of one world, in the experiment's order.
#[derive(Debug, Clone)]
pub struct WorldRows {
    pub world: String,
    pub paper_table: Option<&'static str>,
    pub rows: Vec<StrategyRow>,
}

fn dt_samples(line: &TrialResultLine) -> Option<usize> {
    line.parameters.pointer("/explorer/strategy/dt/samples")?.as_u64().map(|n| n as usize)
}

/// Groups results by world and strategy (in trial-index order) and computes the statistics.
pub fn summarize(results: &[TrialResultLine]) -> Vec<WorldRows> {
    let mut sorted: Vec<&TrialResultLine> = results.iter().collect();
    sorted.sort_by_key(|l| l.index);
    let mut worlds: Vec<WorldRows> = Vec::new();
    for line in sorted {
        let wi = match worlds.iter().position(|w| w.world == line.world) {
            Some(i) => i,
            None => {
                worlds.push(WorldRows {
                    world: line.world.clone(),
                    paper_table: paper_table(&line.world),
                    rows: vec![],
                });
                worlds.len() - 1
            }
        };
        let w = &mut worlds[wi];
        let mut label = line.strategy.clone();
        for s in &line.sweep {
            let _ = write!(label, " {}={}", s.key, s.value);
        }
        let ri = match w.rows.iter().position(|r| r.label == label) {
            Some(i) => i,
            None => {
                let samples = (line.strategy_kind == StrategyKind::DecisionTheoretic)
                    .then(|| dt_samples(line))
                    .flatten();
                w.rows.push(StrategyRow {
                    label,
                    strategy: line.strategy.clone(),
                    kind: line.strategy_kind,
                    dt_samples: samples,
                    sweep: line.sweep.clone(),
                    runs: vec![],
                    failed: 0,
                    path_lengths_m: vec![],
                    mean_m: None,
                    std_m: None,
                    ci95_m: None,
                    welch_vs_closest: None,
                    is_reference: false,
                    paper: paper_result(&line.world, line.strategy_kind, samples),
                    paper_welch_vs_closest: None,
                    coverage_mean: None,
                    no_frontier_runs: 0,
                });
                w.rows.len() - 1
            }
        };
        let row = &mut w.rows[ri];
        match (line.status, &line.summary) {
            (ResultStatus::Ok, Some(_)) => row.runs.push(line.clone()),
            _ => row.failed += 1,
        }
    }
    for w in &mut worlds {
        for row in &mut w.rows {
            row.runs.sort_by_key(|r| r.seed);
            let summaries: Vec<_> = row.runs.iter().filter_map(|r| r.summary.as_ref()).collect();
            row.path_lengths_m = summaries.iter().map(|s| s.path_length_m).collect();
            row.mean_m = mean(&row.path_lengths_m);
            row.std_m = sample_std(&row.path_lengths_m);
            row.ci95_m = confidence_interval_95(&row.path_lengths_m);
            row.coverage_mean = mean(&summaries.iter().map(|s| s.coverage).collect::<Vec<_>>());
            row.no_frontier_runs =
                summaries.iter().filter(|s| s.termination == Termination::NoFrontier).count();
        }
        let reference_of = |rows: &[StrategyRow], sweep: &[SweepSetting]| {
            rows.iter().position(|r| r.kind == StrategyKind::Closest && r.sweep == sweep)
        };
        let paper_closest = paper_result(&w.world, StrategyKind::Closest, None);
        for i in 0..w.rows.len() {
            let Some(ref_i) = reference_of(&w.rows, &w.rows[i].sweep) else { continue };
            if ref_i == i {
                w.rows[i].is_reference = true;
            } else {
                w.rows[i].welch_vs_closest =
                    welch_t_test(&w.rows[i].path_lengths_m, &w.rows[ref_i].path_lengths_m);
            }
        }
        for row in &mut w.rows {
            if let (Some(p), Some(c)) = (row.paper, paper_closest)
                && p.strategy != StrategyKind::Closest
            {
                row.paper_welch_vs_closest =
                    welch_from_summary(p.mean_m, p.std_m, PAPER_RUNS, c.mean_m, c.std_m, PAPER_RUNS);
            }
        }
    }
    worlds
}

/// The run as a whole: trials, failures, retries, wall time and throughput.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RunStats {
    pub trials: usize,
    pub ok: usize,
    pub failed: usize,
    /// Attempts beyond the first, summed over trials.
    pub retries: usize,
    pub sessions: usize,
    /// Sum of the supervisor sessions' wall times (a killed session counts until its last
    /// recorded result).
    pub wall_time_s: Option<f64>,
    /// Results the supervisor recorded per hour of its wall time.
    pub trials_per_hour: Option<f64>,
    /// Results merged from `trials/*/result.json` (run outside the supervisor).
    pub merged: usize,
    pub mean_trial_wall_s: Option<f64>,
    pub mean_peak_rss_mib: Option<f64>,
    pub max_peak_rss_mib: Option<f64>,
    pub workers: Option<usize>,
}

/// Computes [`RunStats`] from the results and the supervisor's sessions.
pub fn run_stats(results: &[TrialResultLine], sessions: &[SessionRecord]) -> RunStats {
    let mut s = RunStats { trials: results.len(), ..RunStats::default() };
    for l in results {
        match l.status {
            ResultStatus::Ok => s.ok += 1,
            ResultStatus::Failed => s.failed += 1,
        }
        s.retries += l.attempts.saturating_sub(1) as usize;
        if l.recorded_unix_s.is_none() {
            s.merged += 1;
        }
    }
    let starts: Vec<&SessionRecord> = sessions.iter().filter(|r| r.event == SessionEvent::Start).collect();
    s.sessions = starts.len();
    s.workers = starts.iter().map(|r| r.workers).max();
    let recorded: Vec<f64> = results.iter().filter_map(|l| l.recorded_unix_s).collect();
    let mut wall = 0.0;
    let mut counted = 0usize;
    for (i, start) in starts.iter().enumerate() {
        let next_start = starts.get(i + 1).map_or(f64::INFINITY, |n| n.unix_s);
        let end = sessions
            .iter()
            .find(|r| r.event == SessionEvent::End && r.unix_s >= start.unix_s && r.unix_s <= next_start)
            .map(|r| r.unix_s)
            .or_else(|| {
                recorded.iter().copied().filter(|t| *t >= start.unix_s && *t < next_start).reduce(f64::max)
            });
        counted += recorded.iter().filter(|t| **t >= start.unix_s && **t < next_start).count();
        if let Some(end) = end {
            wall += end - start.unix_s;
        }
    }
    if s.sessions > 0 {
        s.wall_time_s = Some(wall);
        if wall > 0.0 {
            s.trials_per_hour = Some(counted as f64 * 3600.0 / wall);
        }
    }
    let walls: Vec<f64> = results.iter().filter_map(|l| l.summary.as_ref()).map(|m| m.wall_time_s).collect();
    s.mean_trial_wall_s = mean(&walls);
    let rss: Vec<f64> = results.iter().filter_map(|l| l.peak_rss_kib).map(|k| k as f64 / 1024.0).collect();
    s.mean_peak_rss_mib = mean(&rss);
    s.max_peak_rss_mib = rss.iter().copied().reduce(f64::max);
    s
}

fn fmt_p(w: Option<WelchTest>) -> String {
    match w {
        Some(w) if w.p < 0.001 => "< 0.001".into(),
        Some(w) => format!("{:.3}", w.p),
        None => "–".into(),
    }
}

fn fmt_duration(s: f64) -> String {
    let s = s.max(0.0).round() as u64;
    match s {
        0..=59 => format!("{s} s"),
        60..=3599 => format!("{} min {} s", s / 60, s % 60),
        _ => format!("{} h {} min", s / 3600, (s % 3600) / 60),
    }
}

/// The table of one world (Markdown).
pub fn world_table(w: &WorldRows) -> String {
    let mut out = String::new();
    let paper_col = w.paper_table.map_or("paper".to_string(), |t| format!("paper ({t})"));
    let _ = writeln!(
        out,
        "| strategy | n | path length (m), mean ± std | 95 % CI of the mean (m) | Welch p vs closest | {paper_col} | paper: Welch p vs closest | coverage | failed |"
    );
    let _ = writeln!(out, "|---|---:|---:|---:|---:|---:|---:|---:|---:|");
    for r in &w.rows {
        let ours = match (r.mean_m, r.std_m) {
            (Some(m), Some(s)) => format!("{m:.2} ± {s:.2}"),
            (Some(m), None) => format!("{m:.2}"),
            _ => "–".into(),
        };
        let ci = r.ci95_m.map_or("–".into(), |(lo, hi)| format!("{lo:.2} – {hi:.2}"));
        let p = if r.is_reference { "(reference)".into() } else { fmt_p(r.welch_vs_closest) };
        let paper = r.paper.map_or("–".into(), |p| format!("{:.2} ± {:.2}", p.mean_m, p.std_m));
        let paper_p = match r.paper {
            Some(p) if p.strategy == StrategyKind::Closest => "(reference)".into(),
            Some(_) => fmt_p(r.paper_welch_vs_closest),
            None => "–".into(),
        };
        let cov = r.coverage_mean.map_or("–".into(), |c| format!("{c:.3}"));
        let _ = writeln!(
            out,
            "| {} | {} | {ours} | {ci} | {p} | {paper} | {paper_p} | {cov} | {} |",
            r.label,
            r.path_lengths_m.len(),
            r.failed
        );
    }
    out
}

/// The world's T90/T99 table (Explore-Bench; [`crate::evaluation::coverage_milestones`]): per
/// strategy, the mean over its runs of the sim time and the distance travelled until the coverage
/// first reached 90 % and 99 % of the run's final coverage. Empty without a curve.
pub fn milestone_table(w: &WorldRows) -> String {
    let fractions = crate::evaluation::COVERAGE_MILESTONE_FRACTIONS;
    let per_row: Vec<(&str, Vec<[Option<f64>; 2]>)> = w
        .rows
        .iter()
        .map(|r| {
            let means = fractions
                .iter()
                .map(|&f| {
                    let reached: Vec<(f64, f64)> = r
                        .runs
                        .iter()
                        .filter_map(|l| l.summary.as_ref())
                        .filter_map(|s| {
                            let curve =
                                s.coverage_curve.iter().map(|c| (c.sim_time_s, c.path_length_m, c.coverage));
                            crate::evaluation::coverage_milestone(curve, s.coverage, f)
                        })
                        .map(|m| (m.sim_time_s, m.path_length_m))
                        .collect();
                    let times: Vec<f64> = reached.iter().map(|m| m.0).collect();
                    let paths: Vec<f64> = reached.iter().map(|m| m.1).collect();
                    [mean(&times), mean(&paths)]
                })
                .collect();
            (r.label.as_str(), means)
        })
        .collect();
    if per_row.iter().all(|(_, m)| m.iter().all(|[t, _]| t.is_none())) {
        return String::new();
    }
    let mut out = String::from(
        "Time to coverage (Explore-Bench's T90 and T99: sim time and distance travelled until the coverage first reached 90 % and 99 % of the run's final coverage; means over the runs):\n\n",
    );
    let _ = writeln!(out, "| strategy | T90 (s) | T90 path (m) | T99 (s) | T99 path (m) |");
    let _ = writeln!(out, "|---|---:|---:|---:|---:|");
    let fmt = |v: Option<f64>| v.map_or("–".into(), |v| format!("{v:.1}"));
    for (label, means) in per_row {
        let cells: Vec<String> = means.iter().flat_map(|[t, d]| [fmt(*t), fmt(*d)]).collect();
        let _ = writeln!(out, "| {label} | {} |", cells.join(" | "));
    }
    out
}

/// The whole report (Markdown). `figures` holds each world's figure files (relative to
/// `figures/`), in the order of `worlds`.
pub fn render_report(
    name: &str,
    sha256: &str,
    worlds: &[WorldRows],
    stats: &RunStats,
    figures: &[WorldFigures],
    failures: &[&TrialResultLine],
) -> String {
    let mut out = String::new();
    let _ = writeln!(out, "# Experiment `{name}`\n");
    let _ = writeln!(
        out,
        "Experiment file sha256 `{sha256}`. Path lengths are of the true trajectory; the paper's numbers are Holz, Basilico, Amigoni and Behnke (2010), Tables 1–3 ({PAPER_RUNS} runs each). Welch's t-test is two-sided, against the closest-frontier row of the same world (for the paper: from its published means and standard deviations with n = {PAPER_RUNS}).\n"
    );
    let _ = writeln!(out, "## Run\n");
    let _ = writeln!(
        out,
        "| trials | ok | failed | retries | sessions | workers | wall time | trials per hour | mean trial time | peak memory per trial |"
    );
    let _ = writeln!(out, "|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|");
    let rss = match (stats.mean_peak_rss_mib, stats.max_peak_rss_mib) {
        (Some(m), Some(x)) => format!("{m:.0} MiB mean, {x:.0} MiB max"),
        _ => "–".into(),
    };
    let _ = writeln!(
        out,
        "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {rss} |\n",
        stats.trials,
        stats.ok,
        stats.failed,
        stats.retries,
        stats.sessions,
        stats.workers.map_or("–".into(), |w| w.to_string()),
        stats.wall_time_s.map_or("–".into(), fmt_duration),
        stats.trials_per_hour.map_or("–".into(), |t| format!("{t:.0}")),
        stats.mean_trial_wall_s.map_or("–".into(), |t| format!("{t:.2} s")),
    );
    if stats.merged > 0 {
        let _ = writeln!(
            out,
            "{} results were merged from `trials/*/result.json` (run outside the supervisor); the wall time and throughput count only the supervisor's.\n",
            stats.merged
        );
    }
    for (w, f) in worlds.iter().zip(figures) {
        let _ = writeln!(out, "## {}\n", w.world);
        out.push_str(&world_table(w));
        out.push('\n');
        let milestones = milestone_table(w);
        if !milestones.is_empty() {
            out.push_str(&milestones);
            out.push('\n');
        }
        let localization = localization_section(w);
        if !localization.is_empty() {
            out.push_str(&localization);
            out.push('\n');
        }
        if let Some([svg, _]) = &f.path_length {
            let _ = writeln!(out, "![{} path length]({FIGURES_DIR}/{svg})\n", w.world);
        }
        if let Some([svg, _]) = &f.coverage {
            let _ = writeln!(out, "![{} coverage]({FIGURES_DIR}/{svg})\n", w.world);
        }
        if let Some([_, png]) = &f.trajectories {
            let _ = writeln!(out, "![{} trajectories]({FIGURES_DIR}/{png})\n", w.world);
        }
        let medians: Vec<(&StrategyRow, &TrialResultLine)> =
            w.rows.iter().filter_map(|r| r.median_run().map(|m| (r, m))).collect();
        if !medians.is_empty() {
            let _ = writeln!(out, "Median runs:\n");
            let _ = writeln!(
                out,
                "| strategy | seed | path length (m) | coverage | termination | trajectory sha256 | final map | reproduce |"
            );
            let _ = writeln!(out, "|---|---:|---:|---:|---|---|---|---|");
            for (r, m) in medians {
                let s = m.summary.as_ref();
                let map = f
                    .median_maps
                    .iter()
                    .find(|(l, _)| *l == r.label)
                    .map_or("–".into(), |(_, file)| format!("[map]({FIGURES_DIR}/{file})"));
                let _ = writeln!(
                    out,
                    "| {} | {} | {:.2} | {:.3} | {} | `{}` | {map} | `{}` |",
                    r.label,
                    m.seed,
                    s.map_or(f64::NAN, |s| s.path_length_m),
                    s.map_or(f64::NAN, |s| s.coverage),
                    s.map_or("–", |s| s.termination.as_str()),
                    s.map_or("", |s| &s.trajectory_sha256[..s.trajectory_sha256.len().min(16)]),
                    m.reproduce
                );
            }
            out.push('\n');
        }
    }
    if !failures.is_empty() {
        let _ = writeln!(out, "## Failed trials\n");
        let _ = writeln!(out, "| trial | key | attempts | reason | reproduce |");
        let _ = writeln!(out, "|---:|---|---:|---|---|");
        for l in failures {
            let _ = writeln!(
                out,
                "| {} | {} | {} | {} | `{}` |",
                l.index,
                l.key,
                l.attempts,
                l.reason.as_deref().unwrap_or("").replace('|', "/").replace('\n', " "),
                l.reproduce
            );
        }
        out.push('\n');
    }
    out
}

/// Appends to `store` the results of `explore trial` runs found in `dir/trials/*/result.json`
/// that it does not hold yet; returns how many.
pub fn merge_trial_results(dir: &Path, store: &mut ResultsStore) -> Result<usize, ReportError> {
    let trials = super::RunDir::new(dir).trials();
    let Ok(entries) = std::fs::read_dir(&trials) else { return Ok(0) };
    let mut paths: Vec<PathBuf> = entries
        .filter_map(|e| e.ok())
        .map(|e| e.path().join(TRIAL_RESULT_FILE))
        .filter(|p| p.is_file())
        .collect();
    paths.sort();
    let mut lines = Vec::new();
    for path in paths {
        let text = std::fs::read_to_string(&path)
            .map_err(|e| ReportError::TrialResult { path: path.clone(), message: e.to_string() })?;
        let line: TrialResultLine = serde_json::from_str(&text)
            .map_err(|e| ReportError::TrialResult { path: path.clone(), message: e.to_string() })?;
        lines.push(line);
    }
    lines.sort_by_key(|l| l.index);
    let expected = store.results().values().next().map(|l| l.experiment_sha256.clone());
    let mut merged = 0;
    for mut line in lines {
        if store.contains(line.index) {
            continue;
        }
        if let Some(e) = expected.as_ref().filter(|e| **e != line.experiment_sha256) {
            return Err(ReportError::TrialResult {
                path: trials.join(line.index.to_string()).join(TRIAL_RESULT_FILE),
                message: format!(
                    "a result of another experiment (sha256 {}) than results.jsonl's ({e})",
                    line.experiment_sha256
                ),
            });
        }
        line.recorded_unix_s = None;
        if store.append(line)? {
            merged += 1;
        }
    }
    Ok(merged)
}

/// What [`write_report`] did.
#[derive(Debug, Clone, PartialEq)]
pub struct ReportOutput {
    pub report: PathBuf,
    pub figures: Vec<PathBuf>,
    pub merged: usize,
    pub open: OpenReport,
}

/// Merges trial outputs into `dir/results.jsonl`, then writes `dir/report.md` and
/// `dir/figures/`.
pub fn write_report(dir: &Path) -> Result<ReportOutput, ReportError> {
    let (results, merged, open) = match ResultsStore::open(dir, None, true) {
        Ok((mut store, open)) => {
            let merged = merge_trial_results(dir, &mut store)?;
            (store.results().values().cloned().collect::<Vec<_>>(), merged, open)
        }
        // A supervisor is still running here: report what it has so far, merge nothing.
        Err(ResultsError::Locked { .. }) => (read_results(dir)?, 0, OpenReport::default()),
        Err(e) => return Err(e.into()),
    };
    let Some(first) = results.first() else { return Err(ReportError::NoResults(dir.to_path_buf())) };
    let (name, sha) = (first.experiment.clone(), first.experiment_sha256.clone());
    let worlds = summarize(&results);
    let stats = run_stats(&results, &read_sessions(dir));
    let figures_dir = super::RunDir::new(dir).figures();
    let mut figures = Vec::new();
    let mut files = Vec::new();
    for w in &worlds {
        let f = write_world_figures(w, dir, &figures_dir)?;
        for name in f.path_length.iter().chain(&f.coverage).chain(&f.trajectories).flatten() {
            files.push(figures_dir.join(name));
        }
        files.extend(f.median_maps.iter().map(|(_, n)| figures_dir.join(n)));
        figures.push(f);
    }
    let failures: Vec<&TrialResultLine> =
        results.iter().filter(|l| l.status == ResultStatus::Failed).collect();
    let text = render_report(&name, &sha, &worlds, &stats, &figures, &failures);
    let report = write_atomically(dir, REPORT_FILE, text.as_bytes())?;
    Ok(ReportOutput { report, figures: files, merged, open })
}
