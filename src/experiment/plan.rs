//! [`Experiment`]: an [`ExperimentFile`] checked and expanded into its [`PlannedTrial`]s in a stable order
//! (world, strategy, sweep values, seed), each with its merged overrides and resolved trial configuration.

use super::experiment_file::{ExperimentFile, StrategyEntry, SweepEntry};
use super::result_line::SweepSetting;
use crate::config::{ConfigError, TrialConfig, TrialFile};
use crate::strategy::{StrategyKind, UnknownStrategy};
use crate::world::builtin_world_names;
use crate::world::floorplan::parse_gen_spec;
use sha2::{Digest, Sha256};
use std::path::{Path, PathBuf};

/// Default wall-time limit of one trial attempt: 30 min. An in-process hospital trial with `dt`
/// takes about 5 s in a release build, so this leaves a wide margin for slow machines, SLAM and
/// debug builds while still bounding a hung trial.
pub const TRIAL_TIME_LIMIT_DEFAULT_S: f64 = 1800.0;
/// The longest `time_limit_s` accepted: a year. A longer one is a typo, and one beyond what a
/// `Duration` holds (about 5.8e11 years) would not survive the conversion.
pub const TRIAL_TIME_LIMIT_MAX_S: f64 = 365.0 * 24.0 * 3600.0;
/// Default number of attempts of a trial before it is recorded as failed.
pub const MAX_ATTEMPTS_DEFAULT: u32 = 3;
/// The first seed of `runs = N` (seeds `1..=N`, as `explore run` defaults to seed 1).
pub const FIRST_SEED_DEFAULT: u64 = 1;
/// Most trials one experiment may expand to: every trial is planned (and its configuration
/// resolved) up front, so a mistyped `runs = 1e9` is refused instead of exhausting memory. The
/// paper's evaluation is 180 trials; a million at a minute each is two years of one core.
pub const MAX_TRIALS: u64 = 1_000_000;

/// Keys that the experiment sets itself and overrides may not set.
const RESERVED_KEYS: [&str; 3] = ["trial.world", "trial.strategy", "trial.seed"];

#[derive(Debug, thiserror::Error)]
pub enum ExperimentError {
    #[error("cannot read experiment file {path}: {source}")]
    Read { path: PathBuf, source: std::io::Error },
    #[error("experiment file {path}: {source}")]
    Syntax { path: PathBuf, source: toml::de::Error },
    #[error("{what} is empty: list at least one")]
    Empty { what: &'static str },
    #[error(
        "unknown world '{name}': not a built-in world ({known}), a gen:KIND:SEED spec nor an existing \
         .yaml or world.toml file"
    )]
    UnknownWorld { name: String, known: String },
    #[error("{0}")]
    GeneratedWorld(String),
    #[error("world '{0}' is listed twice")]
    DuplicateWorld(String),
    #[error("strategy #{position}: {source}")]
    StrategyEntry { position: usize, source: toml::de::Error },
    #[error("strategy #{position}: expected a strategy name or a table {{ label, kind, config }}")]
    StrategyShape { position: usize },
    #[error("strategy '{label}': {source}")]
    UnknownStrategy { label: String, source: UnknownStrategy },
    #[error("strategy label '{0}' is used twice")]
    DuplicateLabel(String),
    #[error("strategy label '{0}' must be non-empty and use only letters, digits, '-', '_' and '.'")]
    BadLabel(String),
    #[error("{place}: {source}")]
    Overrides { place: String, source: toml::de::Error },
    #[error("{place}: '{key}' is set by the experiment itself (its worlds, strategies and seeds)")]
    ReservedKey { place: String, key: String },
    #[error("seeds: {0}")]
    Seeds(String),
    #[error("sweep over '{key}' has no values")]
    EmptySweep { key: String },
    #[error("sweep key '{key}': {what}")]
    SweepKey { key: String, what: String },
    #[error("trial {key}: {source}")]
    Trial { key: String, source: ConfigError },
    #[error("{key} must be {what}, got {value}")]
    Invalid { key: &'static str, what: &'static str, value: String },
    #[error(
        "the experiment expands to {count} trials ({worlds} worlds x {strategies} strategies x {seeds} \
         seeds x {sweep_combinations} sweep combinations), more than the {MAX_TRIALS} allowed"
    )]
    TooManyTrials { count: u128, worlds: usize, strategies: usize, seeds: usize, sweep_combinations: u128 },
    #[error("trial index {index} is out of range: the experiment has {count} trials (0..{count})")]
    IndexOutOfRange { index: usize, count: usize },
    #[error("record = true records in-process trials; --deploy processes does not record yet")]
    RecordNeedsInProcess,
}

/// A strategy of the experiment: its label, kind and configuration overrides.
#[derive(Debug, Clone, PartialEq)]
pub struct StrategySpec {
    pub label: String,
    pub kind: StrategyKind,
    pub overrides: toml::Table,
}

/// One trial of an experiment, with everything needed to run it.
#[derive(Debug, Clone, PartialEq)]
pub struct PlannedTrial {
    /// Position in the experiment's trial list (stable for a given experiment file).
    pub index: usize,
    /// `world/strategy/seedN[/key=value...]`, unique within the experiment.
    pub key: String,
    /// The world as the experiment file names it.
    pub world: String,
    pub strategy: String,
    pub kind: StrategyKind,
    pub seed: u64,
    pub sweep: Vec<SweepSetting>,
    /// The trial's configuration as a `config/trial.toml`-style table (experiment overrides,
    /// strategy overrides, sweep values, world, strategy and seed merged).
    pub trial_file: toml::Table,
    pub config: TrialConfig,
}

/// A parameter sweep, checked.
#[derive(Debug, Clone, PartialEq)]
pub struct Sweep {
    pub key: String,
    pub values: Vec<toml::Value>,
}

/// A checked experiment and its trials in a deterministic order: world, then strategy, then sweep
/// values (the last sweep varying fastest), then seed.
#[derive(Debug, Clone)]
pub struct Experiment {
    pub name: String,
    pub description: String,
    /// SHA-256 (hex) of the experiment file's bytes; every result records it.
    pub sha256: String,
    pub worlds: Vec<String>,
    pub strategies: Vec<StrategySpec>,
    pub seeds: Vec<u64>,
    pub sweeps: Vec<Sweep>,
    pub time_limit_s: f64,
    pub max_attempts: u32,
    /// Each trial also writes [`super::TRIAL_RECORDING_FILE`] (in-process trials only).
    pub record: bool,
    /// Whether each trial is put on the supervisor's Zenoh network while it runs.
    pub publish: bool,
    pub trials: Vec<PlannedTrial>,
}

/// SHA-256 of `bytes` in lower-case hex.
pub fn sha256_hex(bytes: &[u8]) -> String {
    Sha256::digest(bytes).iter().map(|b| format!("{b:02x}")).collect()
}

impl Experiment {
    /// Whether its trials can run as `deploy` says: a recorded experiment's only in-process.
    pub fn check_deploy(&self, deploy: super::TrialDeploy) -> Result<(), ExperimentError> {
        match (self.record, deploy) {
            (true, super::TrialDeploy::Processes) => Err(ExperimentError::RecordNeedsInProcess),
            _ => Ok(()),
        }
    }

    /// Reads and resolves an experiment file. Relative world paths are taken relative to the
    /// file's directory.
    pub fn load(path: &Path) -> Result<Self, ExperimentError> {
        let bytes = std::fs::read(path)
            .map_err(|source| ExperimentError::Read { path: path.to_path_buf(), source })?;
        let text = String::from_utf8_lossy(&bytes);
        let file = ExperimentFile::from_toml(&text)
            .map_err(|source| ExperimentError::Syntax { path: path.to_path_buf(), source })?;
        let base = path.parent().map(Path::to_path_buf).unwrap_or_default();
        let base = std::fs::canonicalize(if base.as_os_str().is_empty() { Path::new(".") } else { &base })
            .unwrap_or(base);
        Self::resolve(&file, sha256_hex(&bytes), &base)
    }

    /// Checks `file` and expands it into trials; `sha256` is the hash of the file's bytes and
    /// `base_dir` the directory relative world paths start from.
    pub fn resolve(file: &ExperimentFile, sha256: String, base_dir: &Path) -> Result<Self, ExperimentError> {
        let worlds = resolve_worlds(&file.worlds, base_dir)?;
        let strategies = resolve_strategies(&file.strategies)?;
        let seeds = resolve_seeds(file)?;
        let sweeps = resolve_sweeps(&file.sweeps)?;
        check_overrides("[config]", &file.config)?;
        let time_limit_s = file.time_limit_s.unwrap_or(TRIAL_TIME_LIMIT_DEFAULT_S);
        if !(time_limit_s.is_finite() && time_limit_s > 0.0 && time_limit_s <= TRIAL_TIME_LIMIT_MAX_S) {
            return Err(ExperimentError::Invalid {
                key: "time_limit_s",
                what: "a positive number of seconds, at most a year (31536000)",
                value: time_limit_s.to_string(),
            });
        }
        let max_attempts = file.max_attempts.unwrap_or(MAX_ATTEMPTS_DEFAULT);
        if max_attempts == 0 {
            return Err(ExperimentError::Invalid {
                key: "max_attempts",
                what: "at least 1",
                value: "0".into(),
            });
        }

        let combination_count = sweeps.iter().fold(1u128, |n, s| n.saturating_mul(s.values.len() as u128));
        let count = [worlds.len(), strategies.len(), seeds.len()]
            .iter()
            .fold(combination_count, |n, &k| n.saturating_mul(k as u128));
        if count > u128::from(MAX_TRIALS) {
            return Err(ExperimentError::TooManyTrials {
                count,
                worlds: worlds.len(),
                strategies: strategies.len(),
                seeds: seeds.len(),
                sweep_combinations: combination_count,
            });
        }
        let mut trials = Vec::new();
        let combos = sweep_combinations(&sweeps);
        for (world_name, world_arg) in &worlds {
            for s in &strategies {
                for combo in &combos {
                    for &seed in &seeds {
                        let mut table = file.config.clone();
                        deep_merge(&mut table, &s.overrides);
                        let mut sweep = Vec::new();
                        for (key, value) in combo {
                            set_dotted(&mut table, key, value.clone());
                            sweep.push(SweepSetting { key: key.clone(), value: value_label(value) });
                        }
                        set_dotted(&mut table, "trial.world", toml::Value::String(world_arg.clone()));
                        set_dotted(&mut table, "trial.strategy", toml::Value::String(s.kind.as_str().into()));
                        set_dotted(&mut table, "trial.seed", toml::Value::Integer(seed as i64));
                        let mut key = format!("{world_name}/{}/seed{seed}", s.label);
                        for setting in &sweep {
                            key.push_str(&format!("/{}={}", setting.key, setting.value));
                        }
                        let trial_file = parse_trial_file(&key, &table)?;
                        let config = TrialConfig::resolve(&trial_file)
                            .map_err(|source| ExperimentError::Trial { key: key.clone(), source })?;
                        trials.push(PlannedTrial {
                            index: trials.len(),
                            key,
                            world: world_name.clone(),
                            strategy: s.label.clone(),
                            kind: s.kind,
                            seed,
                            sweep,
                            trial_file: table,
                            config,
                        });
                    }
                }
            }
        }
        Ok(Self {
            name: file.name.clone(),
            description: file.description.clone(),
            sha256,
            worlds: worlds.into_iter().map(|(name, _)| name).collect(),
            strategies,
            seeds,
            sweeps,
            time_limit_s,
            max_attempts,
            record: file.record.unwrap_or(false),
            publish: file.publish.unwrap_or(false),
            trials,
        })
    }

    /// The trial at `index`.
    pub fn trial(&self, index: usize) -> Result<&PlannedTrial, ExperimentError> {
        self.trials.get(index).ok_or(ExperimentError::IndexOutOfRange { index, count: self.trials.len() })
    }
}

/// `(name as written, argument for the trial config)`: built-in names and `gen:KIND:SEED` specs
/// stay, paths become absolute.
fn resolve_worlds(names: &[String], base_dir: &Path) -> Result<Vec<(String, String)>, ExperimentError> {
    if names.is_empty() {
        return Err(ExperimentError::Empty { what: "worlds" });
    }
    let mut out: Vec<(String, String)> = Vec::new();
    for name in names {
        if out.iter().any(|(n, _)| n == name) {
            return Err(ExperimentError::DuplicateWorld(name.clone()));
        }
        let arg = if builtin_world_names().contains(&name.as_str()) {
            name.clone()
        } else if let Some(parsed) = parse_gen_spec(name) {
            // A generated floor plan: not a path; the spec is checked here, the map made per trial.
            parsed.map_err(|e| ExperimentError::GeneratedWorld(e.to_string()))?;
            name.clone()
        } else {
            let path = Path::new(name);
            let path = if path.is_absolute() { path.to_path_buf() } else { base_dir.join(path) };
            let ext = path.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase);
            if !(matches!(ext.as_deref(), Some("yaml" | "yml" | "toml")) && path.is_file()) {
                return Err(ExperimentError::UnknownWorld {
                    name: name.clone(),
                    known: builtin_world_names().join(", "),
                });
            }
            path.to_string_lossy().into_owned()
        };
        out.push((name.clone(), arg));
    }
    Ok(out)
}

fn resolve_strategies(entries: &[toml::Value]) -> Result<Vec<StrategySpec>, ExperimentError> {
    if entries.is_empty() {
        return Err(ExperimentError::Empty { what: "strategies" });
    }
    let mut out: Vec<StrategySpec> = Vec::new();
    for (i, value) in entries.iter().enumerate() {
        let position = i + 1;
        let entry = match value {
            toml::Value::String(s) => {
                StrategyEntry { label: None, kind: s.clone(), config: toml::Table::new() }
            }
            toml::Value::Table(_) => value
                .clone()
                .try_into::<StrategyEntry>()
                .map_err(|source| ExperimentError::StrategyEntry { position, source })?,
            _ => return Err(ExperimentError::StrategyShape { position }),
        };
        let label = entry.label.clone().unwrap_or_else(|| entry.kind.clone());
        let kind = entry
            .kind
            .parse::<StrategyKind>()
            .map_err(|source| ExperimentError::UnknownStrategy { label: label.clone(), source })?;
        if !crate::key_segment::is_key_segment(&label) {
            return Err(ExperimentError::BadLabel(label));
        }
        if out.iter().any(|s| s.label == label) {
            return Err(ExperimentError::DuplicateLabel(label));
        }
        check_overrides(&format!("strategy '{label}' config"), &entry.config)?;
        out.push(StrategySpec { label, kind, overrides: entry.config });
    }
    Ok(out)
}

fn resolve_seeds(file: &ExperimentFile) -> Result<Vec<u64>, ExperimentError> {
    let seeds = match (&file.seeds, file.runs) {
        (Some(_), Some(_)) => {
            return Err(ExperimentError::Seeds("give either `seeds` or `runs`, not both".into()));
        }
        (None, None) => {
            return Err(ExperimentError::Seeds("give `runs = N` (seeds 1..=N) or `seeds = [...]`".into()));
        }
        (Some(list), None) => {
            if file.first_seed.is_some() {
                return Err(ExperimentError::Seeds("`first_seed` goes with `runs`, not with `seeds`".into()));
            }
            list.clone()
        }
        (None, Some(runs)) if runs > MAX_TRIALS => {
            return Err(ExperimentError::Seeds(format!(
                "runs = {runs} is more than the {MAX_TRIALS} trials an experiment may have"
            )));
        }
        (None, Some(runs)) => {
            let first = file.first_seed.unwrap_or(FIRST_SEED_DEFAULT);
            let last = first.checked_add(runs.saturating_sub(1)).ok_or_else(|| {
                ExperimentError::Seeds(format!("first_seed {first} + runs {runs} overflows"))
            })?;
            (first..=last).take(runs as usize).collect()
        }
    };
    if seeds.is_empty() {
        return Err(ExperimentError::Seeds("no seeds: `runs` must be at least 1, `seeds` non-empty".into()));
    }
    if seeds.iter().any(|s| *s > i64::MAX as u64) {
        return Err(ExperimentError::Seeds(format!("seeds must be at most {}", i64::MAX)));
    }
    let mut seen = std::collections::HashSet::with_capacity(seeds.len());
    if let Some(s) = seeds.iter().find(|s| !seen.insert(**s)) {
        return Err(ExperimentError::Seeds(format!("seed {s} is listed twice")));
    }
    Ok(seeds)
}

fn resolve_sweeps(entries: &[SweepEntry]) -> Result<Vec<Sweep>, ExperimentError> {
    let mut out: Vec<Sweep> = Vec::new();
    for e in entries {
        if e.values.is_empty() {
            return Err(ExperimentError::EmptySweep { key: e.key.clone() });
        }
        let parts: Vec<&str> = e.key.split('.').collect();
        if parts.len() != 2 || parts.iter().any(|p| p.is_empty()) {
            return Err(ExperimentError::SweepKey {
                key: e.key.clone(),
                what: "expected 'section.key' of the trial configuration, e.g. 'explorer.d_max_m'".into(),
            });
        }
        if RESERVED_KEYS.contains(&e.key.as_str()) {
            return Err(ExperimentError::SweepKey {
                key: e.key.clone(),
                what: "set it through the experiment's worlds, strategies or seeds".into(),
            });
        }
        if out.iter().any(|s| s.key == e.key) {
            return Err(ExperimentError::SweepKey { key: e.key.clone(), what: "swept twice".into() });
        }
        for (i, v) in e.values.iter().enumerate() {
            if e.values[..i].contains(v) {
                return Err(ExperimentError::SweepKey {
                    key: e.key.clone(),
                    what: format!("value {} is listed twice", value_label(v)),
                });
            }
            let mut t = toml::Table::new();
            set_dotted(&mut t, &e.key, v.clone());
            toml::Value::Table(t).try_into::<TrialFile>().map_err(|source| ExperimentError::Overrides {
                place: format!("sweep over '{}' (value {})", e.key, value_label(v)),
                source,
            })?;
        }
        out.push(Sweep { key: e.key.clone(), values: e.values.clone() });
    }
    Ok(out)
}

/// Every combination of sweep values, the last sweep varying fastest; one empty combination when
/// there is no sweep.
fn sweep_combinations(sweeps: &[Sweep]) -> Vec<Vec<(String, toml::Value)>> {
    let mut combos: Vec<Vec<(String, toml::Value)>> = vec![Vec::new()];
    for s in sweeps {
        let mut next = Vec::new();
        for c in &combos {
            for v in &s.values {
                let mut c = c.clone();
                c.push((s.key.clone(), v.clone()));
                next.push(c);
            }
        }
        combos = next;
    }
    combos
}

/// Checks that `table` is a valid set of `config/trial.toml` overrides (unknown keys are errors)
/// that leaves world, strategy and seed to the experiment.
fn check_overrides(place: &str, table: &toml::Table) -> Result<(), ExperimentError> {
    toml::Value::Table(table.clone())
        .try_into::<TrialFile>()
        .map_err(|source| ExperimentError::Overrides { place: place.to_string(), source })?;
    for key in RESERVED_KEYS {
        let (section, field) = key.split_once('.').unwrap_or((key, ""));
        if table.get(section).and_then(|s| s.as_table()).is_some_and(|s| s.contains_key(field)) {
            return Err(ExperimentError::ReservedKey { place: place.to_string(), key: key.to_string() });
        }
    }
    Ok(())
}

fn parse_trial_file(key: &str, table: &toml::Table) -> Result<TrialFile, ExperimentError> {
    toml::Value::Table(table.clone())
        .try_into::<TrialFile>()
        .map_err(|source| ExperimentError::Overrides { place: format!("trial {key}"), source })
}

/// Merges `from` into `into`, tables key by key, other values replaced.
fn deep_merge(into: &mut toml::Table, from: &toml::Table) {
    for (k, v) in from {
        match (into.get_mut(k), v) {
            (Some(toml::Value::Table(a)), toml::Value::Table(b)) => deep_merge(a, b),
            _ => {
                into.insert(k.clone(), v.clone());
            }
        }
    }
}

/// Sets `section.key` (or a deeper dotted path) in `table`, creating tables on the way.
fn set_dotted(table: &mut toml::Table, dotted: &str, value: toml::Value) {
    let mut parts: Vec<&str> = dotted.split('.').collect();
    let last = parts.pop().unwrap_or(dotted);
    let mut t = table;
    for p in parts {
        let entry = t.entry(p.to_string()).or_insert_with(|| toml::Value::Table(toml::Table::new()));
        if !entry.is_table() {
            *entry = toml::Value::Table(toml::Table::new());
        }
        t = entry.as_table_mut().expect("just made a table");
    }
    t.insert(last.to_string(), value);
}

/// A sweep value as it appears in trial keys and reports: strings bare, others as TOML.
pub(crate) fn value_label(v: &toml::Value) -> String {
    match v {
        toml::Value::String(s) => s.clone(),
        other => other.to_string(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn resolve(text: &str) -> Result<Experiment, ExperimentError> {
        let file = ExperimentFile::from_toml(text)
            .map_err(|source| ExperimentError::Syntax { path: "test.toml".into(), source })?;
        Experiment::resolve(&file, sha256_hex(text.as_bytes()), Path::new("."))
    }

    const BASE: &str = r#"
name = "t"
worlds = ["cave", "hospital"]
strategies = ["closest", { label = "dt-100", kind = "dt", config = { dt = { samples = 100 } } }]
runs = 3
[config.trial]
sim_time_cap_s = 100.0
"#;

    #[test]
    fn a_recorded_experiment_runs_its_trials_in_process_only() {
        use crate::experiment::TrialDeploy;
        let plain = resolve(BASE).unwrap();
        let recorded = resolve(&format!("record = true\n{BASE}")).unwrap();
        assert!(plain.check_deploy(TrialDeploy::Processes).is_ok());
        assert!(recorded.check_deploy(TrialDeploy::InProcess).is_ok());
        let refused = recorded.check_deploy(TrialDeploy::Processes).unwrap_err().to_string();
        assert!(refused.contains("record = true") && refused.contains("--deploy processes"), "{refused}");
    }

    #[test]
    fn expands_worlds_strategies_and_seeds_in_a_stable_order() {
        let e = resolve(BASE).unwrap();
        assert_eq!(e.trials.len(), 2 * 2 * 3);
        let keys: Vec<&str> = e.trials.iter().map(|t| t.key.as_str()).collect();
        assert_eq!(
            &keys[..4],
            &["cave/closest/seed1", "cave/closest/seed2", "cave/closest/seed3", "cave/dt-100/seed1"]
        );
        assert!(e.trials.iter().enumerate().all(|(i, t)| t.index == i));
        let dt = &e.trials[3];
        assert_eq!(dt.config.explorer.strategy.dt.samples, 100);
        assert_eq!(dt.config.sim_time_cap_s, 100.0);
        assert_eq!(dt.config.seed, 1);
        assert_eq!(e.trials[0].config.explorer.strategy.dt.samples, 500);
        assert_eq!(e.trials[11].key, "hospital/dt-100/seed3");
        assert_eq!(e.trials[11].config.world, "hospital");
        assert_eq!(resolve(BASE).unwrap().trials, e.trials, "expansion is deterministic");
    }

    #[test]
    fn generated_worlds_and_auto_starts_pass_through() {
        let text = BASE
            .replace("\"hospital\"]", "\"gen:office:3\"]")
            .replace("sim_time_cap_s = 100.0", "sim_time_cap_s = 100.0\nstart = \"auto\"");
        let e = resolve(&text).unwrap();
        let t = e.trials.iter().find(|t| t.world == "gen:office:3").unwrap();
        assert_eq!(t.config.world, "gen:office:3");
        assert_eq!(t.config.start, Some(crate::world::StartPose::Auto));
        assert!(t.key.starts_with("gen:office:3/closest/seed1"), "{}", t.key);
        let e = resolve(&BASE.replace("hospital", "gen:kitchen:1")).unwrap_err().to_string();
        assert!(e.contains("gen:kitchen:1") && e.contains("office, corridor"), "{e}");
    }

    #[test]
    fn sweeps_multiply_trials() {
        let text = format!("{BASE}\n[[sweeps]]\nkey = \"explorer.d_max_m\"\nvalues = [0.3, 0.4]\n");
        let e = resolve(&text).unwrap();
        assert_eq!(e.trials.len(), 24);
        assert_eq!(e.trials[3].key, "cave/closest/seed1/explorer.d_max_m=0.4");
        assert_eq!(e.trials[3].config.explorer.traversability.clearance_m, 0.4);
    }

    #[test]
    fn bad_input_gives_errors_naming_what_is_wrong() {
        let cases = [
            (BASE.replace("\"hospital\"]", "\"hospital\""), "experiment file"),
            (BASE.replace("hospital", "mars"), "unknown world 'mars'"),
            (BASE.replace("\"closest\",", "\"nearest\","), "unknown strategy 'nearest'"),
            (format!("{BASE}\n[[sweeps]]\nkey = \"explorer.d_max_m\"\nvalues = []\n"), "no values"),
            (format!("{BASE}\n[[sweeps]]\nkey = \"explorer.dmax\"\nvalues = [1.0]\n"), "dmax"),
            (BASE.replace("sim_time_cap_s", "sim_time_cap"), "sim_time_cap"),
            (BASE.replace("runs = 3", "runs = 3\nworkers = 2"), "workers"),
            (BASE.replace("samples = 100", "samplez = 100"), "samplez"),
            (BASE.replace("samples = 100", "samples = 0"), "dt.samples"),
            (BASE.replace("runs = 3", "runs = 0"), "seeds"),
            (BASE.replace("runs = 3", ""), "seeds"),
            (BASE.replace("sim_time_cap_s = 100.0", "seed = 4"), "trial.seed"),
            (BASE.replace("label = \"dt-100\"", "label = \"closest\""), "used twice"),
        ];
        for (text, expected) in cases {
            let e = resolve(&text).expect_err(&text).to_string();
            assert!(e.contains(expected), "error {e:?} should mention {expected:?}");
        }
    }
}
