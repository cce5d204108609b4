//! The experiment file: a generated experiment plans exactly one trial per world × strategy ×
//! sweep combination × seed, each with the configuration its coordinates give; a repeated world,
//! label, seed or sweep value is refused naming it; an experiment beyond the trial bound is
//! refused before any trial is planned.

use super::{runner, toml_float};
use explore::experiment::{Experiment, ExperimentError, ExperimentFile, MAX_TRIALS};
use proptest::prelude::*;
use proptest::sample::subsequence;
use std::collections::BTreeSet;
use std::path::Path;

const WORLDS: [&str; 4] = ["cave", "hospital", "avz", "gen:office:3"];
const KINDS: [&str; 5] = ["random", "closest", "closest-rr", "closest-rr-seg", "dt"];

#[derive(Debug, Clone)]
enum Seeds {
    Runs { runs: u64, first_seed: Option<u64> },
    List(Vec<u64>),
}

impl Seeds {
    fn expected(&self) -> Vec<u64> {
        match self {
            Seeds::Runs { runs, first_seed } => {
                let first = first_seed.unwrap_or(1);
                (first..first + runs).collect()
            }
            Seeds::List(list) => list.clone(),
        }
    }
}

#[derive(Debug, Clone)]
struct Case {
    worlds: Vec<&'static str>,
    kinds: Vec<&'static str>,
    seeds: Seeds,
    /// Centimetres of `explorer.d_max_m`, and hundredths of `dt.lambda`: distinct values each.
    d_max_cm: Vec<u32>,
    lambda_pc: Vec<u32>,
}

impl Case {
    fn toml(&self) -> String {
        let quoted = |v: &[&str]| v.iter().map(|s| format!("\"{s}\"")).collect::<Vec<_>>().join(", ");
        let mut text = format!(
            "name = \"generated\"\nworlds = [{}]\nstrategies = [{}]\n",
            quoted(&self.worlds),
            quoted(&self.kinds)
        );
        match &self.seeds {
            Seeds::Runs { runs, first_seed } => {
                text.push_str(&format!("runs = {runs}\n"));
                if let Some(first) = first_seed {
                    text.push_str(&format!("first_seed = {first}\n"));
                }
            }
            Seeds::List(list) => {
                let list: Vec<String> = list.iter().map(u64::to_string).collect();
                text.push_str(&format!("seeds = [{}]\n", list.join(", ")));
            }
        }
        for (key, values) in [("explorer.d_max_m", &self.d_max_cm), ("dt.lambda", &self.lambda_pc)] {
            if !values.is_empty() {
                let values: Vec<String> = values.iter().map(|v| toml_float(f64::from(*v) / 100.0)).collect();
                text.push_str(&format!("[[sweeps]]\nkey = \"{key}\"\nvalues = [{}]\n", values.join(", ")));
            }
        }
        text
    }
}

fn distinct(range: std::ops::Range<u32>, len: std::ops::Range<usize>) -> impl Strategy<Value = Vec<u32>> {
    proptest::collection::btree_set(range, len).prop_map(|s| s.into_iter().collect())
}

fn case() -> impl Strategy<Value = Case> {
    let seeds = prop_oneof![
        (1u64..4, proptest::option::of(0u64..1_000_000))
            .prop_map(|(runs, first_seed)| Seeds::Runs { runs, first_seed }),
        proptest::collection::btree_set(0u64..1000, 1..4)
            .prop_map(|s| Seeds::List(s.into_iter().rev().collect())),
    ];
    (
        subsequence(WORLDS.to_vec(), 1..=2),
        subsequence(KINDS.to_vec(), 1..=3),
        seeds,
        distinct(1..100, 0..3),
        distinct(0..100, 0..3),
    )
        .prop_map(|(worlds, kinds, seeds, d_max_cm, lambda_pc)| Case {
            worlds,
            kinds,
            seeds,
            d_max_cm,
            lambda_pc,
        })
}

/// The plan, or the refusal's message.
fn resolve(text: &str) -> Result<Experiment, String> {
    let file = ExperimentFile::from_toml(text).unwrap_or_else(|e| panic!("{text}: {e}"));
    Experiment::resolve(&file, "sha".into(), Path::new("/nonexistent"))
        .map_err(|e: ExperimentError| e.to_string())
}

proptest! {
    #![proptest_config(runner(64))]

    #[test]
    fn an_experiment_plans_one_trial_per_combination(case in case()) {
        let text = case.toml();
        let experiment = resolve(&text).unwrap_or_else(|e| panic!("{text}: {e}"));
        let seeds = case.seeds.expected();
        let d_max: Vec<Option<u32>> =
            if case.d_max_cm.is_empty() { vec![None] } else { case.d_max_cm.iter().copied().map(Some).collect() };
        let lambda: Vec<Option<u32>> =
            if case.lambda_pc.is_empty() { vec![None] } else { case.lambda_pc.iter().copied().map(Some).collect() };
        let count = case.worlds.len() * case.kinds.len() * seeds.len() * d_max.len() * lambda.len();
        prop_assert_eq!(experiment.trials.len(), count);
        prop_assert_eq!(&experiment.seeds, &seeds);
        let mut coordinates = BTreeSet::new();
        let mut keys = BTreeSet::new();
        for (i, trial) in experiment.trials.iter().enumerate() {
            prop_assert_eq!(trial.index, i);
            prop_assert!(keys.insert(trial.key.clone()), "key {} twice", trial.key);
            prop_assert!(case.worlds.contains(&trial.world.as_str()));
            prop_assert!(case.kinds.contains(&trial.strategy.as_str()));
            prop_assert_eq!(trial.kind.as_str(), trial.strategy.as_str());
            prop_assert_eq!(trial.config.strategy, trial.kind);
            prop_assert!(seeds.contains(&trial.seed));
            prop_assert_eq!(trial.config.seed, trial.seed);
            prop_assert_eq!(&trial.config.world, &trial.world);
            // The swept values reach the resolved configuration.
            let clearance_cm = (trial.config.explorer.traversability.clearance_m * 100.0).round() as u32;
            let lambda_pc = (trial.config.explorer.strategy.dt.lambda_per_m * 100.0).round() as u32;
            let d = (!case.d_max_cm.is_empty()).then_some(clearance_cm);
            let l = (!case.lambda_pc.is_empty()).then_some(lambda_pc);
            prop_assert!(d_max.contains(&d) && lambda.contains(&l), "{}: {:?} {:?}", trial.key, d, l);
            prop_assert!(coordinates.insert((trial.world.clone(), trial.strategy.clone(), trial.seed, d, l)));
        }
    }

    #[test]
    fn a_repeated_entry_is_refused_naming_it(case in case(), which in 0usize..4) {
        let mut case = case;
        let named = match which {
            0 => {
                case.worlds.push(case.worlds[0]);
                case.worlds[0].to_string()
            }
            1 => {
                case.kinds.push(case.kinds[0]);
                case.kinds[0].to_string()
            }
            2 => {
                let seeds = case.seeds.expected();
                let mut list = seeds.clone();
                list.push(seeds[seeds.len() / 2]);
                case.seeds = Seeds::List(list);
                format!("seed {}", seeds[seeds.len() / 2])
            }
            _ => {
                if case.d_max_cm.is_empty() {
                    case.d_max_cm.push(30);
                }
                case.d_max_cm.push(case.d_max_cm[0]);
                "explorer.d_max_m".to_string()
            }
        };
        let text = case.toml();
        match resolve(&text) {
            Err(message) => {
                prop_assert!(message.contains(&named) && message.contains("twice"), "{}: {}", text, message);
            }
            Ok(x) => prop_assert!(false, "{}: planned {} trials", text, x.trials.len()),
        }
    }
}

#[test]
fn an_experiment_beyond_the_trial_bound_is_refused_before_planning() {
    let text = |runs: u64, values: usize| {
        let values: Vec<String> = (0..values).map(|i| toml_float(i as f64 / 1000.0)).collect();
        format!(
            "name = \"huge\"\nworlds = [\"cave\", \"avz\"]\nstrategies = [\"closest\"]\nruns = {runs}\n\
             [[sweeps]]\nkey = \"explorer.d_max_m\"\nvalues = [{}]\n",
            values.join(", ")
        )
    };
    // Runs alone beyond the bound, then within it but multiplied past it by worlds and sweeps.
    for (runs, values) in [(MAX_TRIALS + 1, 1), (1_000_000_000_000, 1), (MAX_TRIALS / 2, 2)] {
        let message = resolve(&text(runs, values)).unwrap_err();
        assert!(message.contains(&MAX_TRIALS.to_string()), "runs = {runs}: {message}");
        assert!(message.contains(&format!("{runs}")), "runs = {runs}: {message}");
    }
    assert_eq!(resolve(&text(3, 2)).unwrap().trials.len(), 2 * 3 * 2);
}
