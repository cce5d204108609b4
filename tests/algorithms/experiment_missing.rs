//! `explore experiment FILE --missing --out DIR` lists the trials without a valid
//! `trials/<index>/result.json` (what a batch scheduler resubmits): absent, torn, of another
//! trial, of another experiment file, or recording a failure; valid results are left out.

use crate::common::scratch_dir;
use explore::experiment::Experiment;
use serde_json::Value;
use std::path::Path;
use std::process::{Command, Output};

const TEMPLATE: &str =
    concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/experiment_report/trials/9/result.json");

const EXPERIMENT: &str = r#"name = "missing-test"
worlds = ["cave"]
strategies = ["closest", "closest-rr"]
runs = 4
"#;

fn missing(file: &Path, out: &Path) -> Output {
    Command::new(env!("CARGO_BIN_EXE_explore"))
        .arg("experiment")
        .arg(file)
        .arg("--missing")
        .arg("--out")
        .arg(out)
        .output()
        .expect("binary runs")
}

/// A valid result of trial `index` of `experiment`, edited by `edit`, written to its directory.
fn write_result(out: &Path, experiment: &Experiment, index: usize, edit: impl FnOnce(&mut Value)) {
    let mut line: Value = serde_json::from_str(&std::fs::read_to_string(TEMPLATE).unwrap()).unwrap();
    let trial = experiment.trial(index).unwrap();
    line["index"] = index.into();
    line["key"] = trial.key.clone().into();
    line["experiment"] = experiment.name.clone().into();
    line["experiment_sha256"] = experiment.sha256.clone().into();
    edit(&mut line);
    let dir = out.join("trials").join(index.to_string());
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("result.json"), serde_json::to_string_pretty(&line).unwrap()).unwrap();
}

#[test]
fn missing_lists_the_trials_without_a_valid_result() {
    let dir = scratch_dir("missing", "list");
    let file = dir.join("experiment.toml");
    std::fs::write(&file, EXPERIMENT).unwrap();
    let experiment = Experiment::load(&file).unwrap();
    assert_eq!(experiment.trials.len(), 8);
    let out = dir.join("out");
    for index in [0, 2, 3, 4, 5, 6, 7] {
        write_result(&out, &experiment, index, |_| {});
    }
    // 1: never ran (no directory). 2: torn. 3: another trial's result. 4: another experiment's.
    // 5: a recorded failure. 0, 6 and 7 are valid.
    let torn = out.join("trials/2/result.json");
    let text = std::fs::read_to_string(&torn).unwrap();
    std::fs::write(&torn, &text[..text.len() / 2]).unwrap();
    write_result(&out, &experiment, 3, |l| l["index"] = 6.into());
    write_result(&out, &experiment, 4, |l| l["experiment_sha256"] = "ab".repeat(32).into());
    write_result(&out, &experiment, 5, |l| {
        l["status"] = "failed".into();
        l["reason"] = "exceeded the time limit".into();
        l["summary"] = Value::Null;
    });

    let run = missing(&file, &out);
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert!(run.status.success(), "{stderr}");
    assert_eq!(String::from_utf8_lossy(&run.stdout), "1\n2\n3\n4\n5\n", "stderr: {stderr}");
    assert!(stderr.contains("trial 2 (cave/closest/seed3): result.json is not a trial result"), "{stderr}");
    assert!(stderr.contains("trial 3 (cave/closest/seed4): result.json is the result of another trial (6,"));
    assert!(stderr.contains("trial 4 (cave/closest-rr/seed1): result.json is of another experiment file"));
    assert!(stderr.contains("records a failure: exceeded the time limit"), "{stderr}");
    assert!(stderr.contains("5 of 8 trials of missing-test have no valid result"), "{stderr}");

    // Once every trial has a valid result, nothing is missing.
    for index in 1..=5 {
        write_result(&out, &experiment, index, |_| {});
    }
    let run = missing(&file, &out);
    assert!(run.status.success());
    assert_eq!(String::from_utf8_lossy(&run.stdout), "");
    assert!(String::from_utf8_lossy(&run.stderr).contains("0 of 8 trials"));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn missing_refuses_a_directory_that_does_not_exist() {
    let dir = scratch_dir("missing", "nodir");
    let file = dir.join("experiment.toml");
    std::fs::write(&file, EXPERIMENT).unwrap();
    let out = dir.join("no-such-run");
    let run = missing(&file, &out);
    assert_eq!(run.status.code(), Some(1));
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert!(stderr.starts_with("error: "), "{stderr}");
    assert!(stderr.contains(&format!("{}: no such directory", out.display())), "{stderr}");
    assert!(run.stdout.is_empty());
    // --missing and --resume do not go together.
    let both = Command::new(env!("CARGO_BIN_EXE_explore"))
        .arg("experiment")
        .arg(&file)
        .args(["--missing", "--resume"])
        .output()
        .unwrap();
    assert!(!both.status.success());
    assert!(String::from_utf8_lossy(&both.stderr).contains("--resume"));
    let _ = std::fs::remove_dir_all(&dir);
}
