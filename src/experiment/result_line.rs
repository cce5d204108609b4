//! [`TrialResultLine`]: one line of `results.jsonl`, a trial's outcome ([`ResultStatus`], the
//! [`TrialMetrics`] kept from its `summary.json`) with what reproduces it ([`reproduce_command`]).

use super::plan::{Experiment, PlannedTrial};
use crate::message::Termination;
use crate::runtime::{CoverageSample, TrialSummary};
use crate::strategy::StrategyKind;
use serde::{Deserialize, Serialize};

/// The program that produced a result: the crate version.
pub const PROGRAM_VERSION: &str = concat!("explore ", env!("CARGO_PKG_VERSION"));

/// Whether a trial produced a result.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ResultStatus {
    Ok,
    Failed,
}

/// One swept parameter's value in a trial.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct SweepSetting {
    pub key: String,
    pub value: String,
}

/// The window of `summary.json`'s `rpe` that result lines keep, metres (the first of
/// [`crate::evaluation::RPE_WINDOWS_M`]).
pub const REPORTED_RPE_WINDOW_M: f64 = crate::evaluation::RPE_WINDOWS_M[0];

/// The figures of a finished trial that an experiment keeps (from its `summary.json`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrialMetrics {
    pub path_length_m: f64,
    pub coverage: f64,
    /// `coverage` after the trajectory's best rigid alignment (see `summary.json`); `None` in
    /// results written before it was kept.
    #[serde(default)]
    pub coverage_aligned: Option<f64>,
    pub sim_time_s: f64,
    /// Wall time of the trial itself (in-process), without process start-up.
    pub wall_time_s: f64,
    pub ticks: u64,
    pub goals: u32,
    pub plans: u64,
    /// Written as its name (`no_frontier`, `time_cap`, ...).
    pub termination: Termination,
    pub trajectory_sha256: String,
    /// See `summary.json`; `None` in results written before it was kept.
    #[serde(default)]
    pub run_digest: Option<String>,
    pub blocked_moves: u64,
    /// `None` when not finite.
    pub ate_rmse_m: Option<f64>,
    /// `None` when not finite (and in results written before it was kept).
    #[serde(default)]
    pub ate_max_m: Option<f64>,
    /// The ATE after the best rigid alignment (see `summary.json`); `None` when not finite (and
    /// in results written before it was kept).
    #[serde(default)]
    pub ate_aligned_rmse_m: Option<f64>,
    /// The relative pose error over [`REPORTED_RPE_WINDOW_M`] of true path; `None` for a path
    /// shorter than the window.
    #[serde(default)]
    pub rpe_1m_translation_rmse_m: Option<f64>,
    #[serde(default)]
    pub rpe_1m_rotation_rmse_deg: Option<f64>,
    /// See `summary.json`; `None` without observed obstacles.
    #[serde(default)]
    pub map_inconsistent_fraction: Option<f64>,
    /// The heading standard deviation the odometry left in the map before a scan anchored it
    /// (`summary.json`'s `first_registration`); `None` without SLAM (and in results written
    /// before it was kept).
    #[serde(default)]
    pub anchor_heading_sigma_deg: Option<f64>,
    pub registration_failures: u64,
    pub coverage_curve: Vec<CoverageSample>,
}

impl TrialMetrics {
    pub fn of(s: &TrialSummary) -> Self {
        let rpe_1m = s.rpe.iter().find(|r| r.window_m == REPORTED_RPE_WINDOW_M);
        Self {
            path_length_m: s.path_length_m,
            coverage: s.coverage,
            coverage_aligned: Some(s.coverage_aligned).filter(|v| v.is_finite()),
            sim_time_s: s.sim_time_s,
            wall_time_s: s.wall_time_s,
            ticks: s.ticks,
            goals: s.goals,
            plans: s.plans,
            termination: s.termination,
            trajectory_sha256: s.trajectory_sha256.clone(),
            run_digest: Some(s.run_digest.clone()).filter(|d| !d.is_empty()),
            blocked_moves: s.blocked_moves,
            ate_rmse_m: Some(s.ate_rmse_m).filter(|v| v.is_finite()),
            ate_max_m: Some(s.ate_max_m).filter(|v| v.is_finite()),
            ate_aligned_rmse_m: Some(s.ate_aligned_rmse_m).filter(|v| v.is_finite()),
            rpe_1m_translation_rmse_m: rpe_1m.map(|r| r.translation_rmse_m).filter(|v| v.is_finite()),
            rpe_1m_rotation_rmse_deg: rpe_1m.map(|r| r.rotation_rmse_deg).filter(|v| v.is_finite()),
            map_inconsistent_fraction: s.map_inconsistent_fraction.filter(|v| v.is_finite()),
            anchor_heading_sigma_deg: s
                .first_registration
                .map(|f| f.heading_sigma_deg)
                .filter(|v| v.is_finite()),
            registration_failures: s.registration_failures,
            coverage_curve: s.coverage_curve.clone(),
        }
    }
}

/// One line of `results.jsonl`: a trial's outcome with everything needed to reproduce it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrialResultLine {
    pub index: usize,
    pub key: String,
    pub world: String,
    /// The strategy's label in the experiment (e.g. `dt-100`).
    pub strategy: String,
    /// The strategy's kind, written as its name (e.g. `dt`).
    pub strategy_kind: StrategyKind,
    pub seed: u64,
    #[serde(default)]
    pub sweep: Vec<SweepSetting>,
    pub status: ResultStatus,
    /// Why the trial failed (its last attempt's reason).
    #[serde(default)]
    pub reason: Option<String>,
    /// Attempts made, this one included.
    pub attempts: u32,
    pub experiment: String,
    pub experiment_sha256: String,
    pub program_version: String,
    /// The trial's fully resolved configuration (the `config` of `summary.json`).
    pub parameters: serde_json::Value,
    #[serde(default)]
    pub summary: Option<TrialMetrics>,
    /// Peak resident memory of the process that ran the trial, in KiB (Linux).
    #[serde(default)]
    pub peak_rss_kib: Option<u64>,
    /// Where the trial's files are (`summary.json`, `trajectory.csv`, `map.png`).
    #[serde(default)]
    pub trial_dir: Option<String>,
    /// One command that reruns this trial and gives the same `trajectory_sha256`.
    pub reproduce: String,
    /// When the supervisor recorded the result (Unix seconds; bookkeeping, never fed to a trial).
    #[serde(default)]
    pub recorded_unix_s: Option<f64>,
}

impl TrialResultLine {
    /// A trial's successful result.
    pub fn ok(
        experiment: &Experiment,
        trial: &PlannedTrial,
        summary: &TrialSummary,
        reproduce: String,
    ) -> Self {
        let mut line = Self::base(experiment, trial, reproduce);
        line.summary = Some(TrialMetrics::of(summary));
        line
    }

    /// A trial that failed `attempts` times, the last time for `reason`.
    pub fn failed(experiment: &Experiment, trial: &PlannedTrial, attempts: u32, reason: String) -> Self {
        let mut line = Self::base(experiment, trial, reproduce_command(trial, None));
        line.status = ResultStatus::Failed;
        line.reason = Some(reason);
        line.attempts = attempts;
        line
    }

    fn base(experiment: &Experiment, trial: &PlannedTrial, reproduce: String) -> Self {
        Self {
            index: trial.index,
            key: trial.key.clone(),
            world: trial.world.clone(),
            strategy: trial.strategy.clone(),
            strategy_kind: trial.kind,
            seed: trial.seed,
            sweep: trial.sweep.clone(),
            status: ResultStatus::Ok,
            reason: None,
            attempts: 1,
            experiment: experiment.name.clone(),
            experiment_sha256: experiment.sha256.clone(),
            program_version: PROGRAM_VERSION.to_string(),
            parameters: serde_json::to_value(&trial.config).unwrap_or(serde_json::Value::Null),
            summary: None,
            peak_rss_kib: None,
            trial_dir: None,
            reproduce,
            recorded_unix_s: None,
        }
    }
}

/// Keys of the trial table that `explore run` has flags for.
const FLAG_KEYS: [(&str, &str, &str); 8] = [
    ("trial", "world", "--world"),
    ("trial", "strategy", "--strategy"),
    ("trial", "seed", "--seed"),
    ("trial", "sim_time_cap_s", "--sim-time-cap-s"),
    ("trial", "start", "--start"),
    ("dt", "samples", "--samples"),
    ("dt", "lambda", "--lambda"),
    ("localization", "mode", "--localization"),
];

/// The `explore run` command that reruns `trial`: flags for what flags can say; if the trial sets
/// other keys, also `--config` with the trial's `trial.toml` (written next to its results at
/// `trial_toml`). Without `trial_toml` such a trial gets `explore trial`'s command instead.
pub fn reproduce_command(trial: &PlannedTrial, trial_toml: Option<&std::path::Path>) -> String {
    let mut args: Vec<String> = vec!["explore".into(), "run".into()];
    let mut other_keys = false;
    for (section, table) in &trial.trial_file {
        let Some(table) = table.as_table() else {
            other_keys = true;
            continue;
        };
        for key in table.keys() {
            if !FLAG_KEYS.iter().any(|(s, k, _)| s == section && k == key) {
                other_keys = true;
            }
        }
    }
    if other_keys {
        match trial_toml {
            Some(path) => {
                args.push("--config".into());
                args.push(path.to_string_lossy().into_owned());
            }
            None => {
                return format!("explore trial --experiment EXPERIMENT.toml --index {}", trial.index);
            }
        }
    }
    for (section, key, flag) in FLAG_KEYS {
        let Some(v) = trial.trial_file.get(section).and_then(|s| s.get(key)) else { continue };
        let text = match v {
            toml::Value::String(s) => s.clone(),
            toml::Value::Array(a) => a.iter().map(|x| x.to_string()).collect::<Vec<_>>().join(","),
            other => other.to_string(),
        };
        args.push(flag.into());
        args.push(text);
    }
    // Quoted for a POSIX shell where an argument needs it; no shell can pass a NUL byte (a TOML
    // string may hold one), so such a trial gets `explore trial`'s command.
    shlex::try_join(args.iter().map(String::as_str))
        .unwrap_or_else(|_| format!("explore trial --experiment EXPERIMENT.toml --index {}", trial.index))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::experiment::experiment_file::ExperimentFile;

    #[test]
    fn reproduce_commands_split_back_into_their_arguments() {
        let text = "name = \"t\"\nworlds = [\"cave\"]\nstrategies = [\"closest\"]\nruns = 1\n";
        let file = ExperimentFile::from_toml(text).unwrap();
        let experiment = Experiment::resolve(&file, String::new(), std::path::Path::new(".")).unwrap();
        let mut trial = experiment.trials[0].clone();
        let odd = "my maps/it's \"here\".yaml";
        trial.trial_file["trial"]["world"] = toml::Value::String(odd.into());
        let cmd = reproduce_command(&trial, None);
        let args = shlex::split(&cmd).unwrap();
        assert_eq!(&args[..4], ["explore", "run", "--world", odd], "{cmd}");
        assert!(args.contains(&"--seed".to_string()), "{cmd}");
        // No shell passes a NUL byte: the trial's own command instead.
        trial.trial_file["trial"]["world"] = toml::Value::String("a\0b".into());
        assert_eq!(reproduce_command(&trial, None), "explore trial --experiment EXPERIMENT.toml --index 0");
    }

    /// A line of `results.jsonl` as written before the kind and termination were enums.
    const OLD_LINE: &str = include_str!("../../tests/data/experiment_report/results.jsonl");

    #[test]
    fn kinds_and_terminations_are_written_by_name_and_unknown_names_are_refused() {
        for k in StrategyKind::ALL {
            assert_eq!(serde_json::to_value(k).unwrap(), k.as_str());
        }
        for t in Termination::ALL {
            assert_eq!(serde_json::to_value(t).unwrap(), t.as_str());
        }
        let old = OLD_LINE.lines().nth(3).unwrap();
        let line: TrialResultLine = serde_json::from_str(old).unwrap();
        assert_eq!(line.strategy_kind, StrategyKind::ClosestRr);
        assert_eq!(line.summary.as_ref().map(|s| s.termination), Some(Termination::NoFrontier));
        let back = serde_json::to_value(&line).unwrap();
        assert_eq!(
            (&back["strategy_kind"], &back["summary"]["termination"]),
            (&"closest-rr".into(), &"no_frontier".into())
        );

        let unknown_kind =
            old.replace("\"strategy_kind\": \"closest-rr\"", "\"strategy_kind\": \"closest-xx\"");
        let e = serde_json::from_str::<TrialResultLine>(&unknown_kind).unwrap_err().to_string();
        assert!(e.contains("unknown variant `closest-xx`"), "{e}");
        let unknown_termination =
            old.replace("\"termination\": \"no_frontier\"", "\"termination\": \"wedged\"");
        let e = serde_json::from_str::<TrialResultLine>(&unknown_termination).unwrap_err().to_string();
        assert!(e.contains("unknown variant `wedged`"), "{e}");
    }
}
