//! [`ExperimentFile`]: an experiment as written in TOML (worlds, strategies as names or [`StrategyEntry`]
//! tables, seeds, [`SweepEntry`] parameter sweeps, trial-configuration overrides), before it is resolved.

use serde::Deserialize;

/// The raw experiment as written in a TOML file (`config/experiments/*.toml`); unknown keys are
/// errors. [`super::Experiment::resolve`] checks it and expands it into trials.
///
/// ```toml
/// name = "quick"
/// worlds = ["cave"]
/// strategies = ["closest", { label = "dt-100", kind = "dt", config = { dt = { samples = 100 } } }]
/// runs = 2                      # seeds 1..=2 (or `seeds = [3, 5]`; `first_seed` moves the range)
/// time_limit_s = 600.0          # per trial attempt
/// max_attempts = 3
/// record = false                # true: each trial also writes trials/<i>/trial.mcap
/// publish = false               # true: each trial is on Zenoh while it runs (explore monitor)
///
/// [config.trial]                # overrides of config/trial.toml for every trial
/// sim_time_cap_s = 600.0
///
/// [[sweeps]]                    # optional: every trial once per value
/// key = "explorer.d_max_m"
/// values = [0.3, 0.4]
/// ```
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ExperimentFile {
    pub name: String,
    #[serde(default)]
    pub description: String,
    pub worlds: Vec<String>,
    /// Each a strategy name (`"closest"`) or a [`StrategyEntry`] table.
    pub strategies: Vec<toml::Value>,
    pub runs: Option<u64>,
    pub first_seed: Option<u64>,
    pub seeds: Option<Vec<u64>>,
    #[serde(default)]
    pub sweeps: Vec<SweepEntry>,
    /// Overrides of the trial configuration (any section and key of `config/trial.toml`).
    #[serde(default)]
    pub config: toml::Table,
    pub time_limit_s: Option<f64>,
    pub max_attempts: Option<u32>,
    /// Record every trial to `trials/<i>/trial.mcap` (see `explore run --record`).
    pub record: Option<bool>,
    /// Put every trial on the supervisor's Zenoh network while it runs (`explore run --publish`;
    /// a `--deploy processes` trial's nodes join that network), for `explore monitor`.
    pub publish: Option<bool>,
}

/// A strategy with a label and its own configuration overrides, e.g. `dt-100`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StrategyEntry {
    /// Default: the kind's name.
    pub label: Option<String>,
    /// `random`, `closest`, `closest-rr`, `closest-rr-seg` or `dt`.
    pub kind: String,
    /// Overrides of the trial configuration for this strategy (applied over the experiment's).
    #[serde(default)]
    pub config: toml::Table,
}

/// A parameter swept over a list of values: `key` is `section.key` of the trial configuration.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SweepEntry {
    pub key: String,
    pub values: Vec<toml::Value>,
}

impl ExperimentFile {
    pub fn from_toml(text: &str) -> Result<Self, toml::de::Error> {
        toml::from_str(text)
    }
}
