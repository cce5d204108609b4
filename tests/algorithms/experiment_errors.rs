//! Bad input to `explore experiment`, `explore trial` and `explore report`: a one-line error that
//! names what is wrong, exit status 1, nothing written over.

use crate::common::scratch_dir;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// Runs explore with `args` (bounded to two minutes); returns (success, stderr).
fn explore(args: &[&str]) -> (bool, String) {
    let mut child = Command::new(env!("CARGO_BIN_EXE_explore"))
        .args(args)
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let start = Instant::now();
    while child.try_wait().unwrap().is_none() {
        if start.elapsed() > Duration::from_secs(120) {
            let _ = child.kill();
            panic!("explore {args:?} timed out");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    let out = child.wait_with_output().unwrap();
    (out.status.success(), String::from_utf8_lossy(&out.stderr).into_owned())
}

const GOOD: &str = "name = \"e\"\nworlds = [\"cave\"]\nstrategies = [\"closest\"]\nruns = 1\n[config.trial]\nsim_time_cap_s = 5.0\n";

fn rejects(name: &str, text: &str, expected: &[&str]) {
    let dir = scratch_dir("exp-err", name);
    let file = dir.join("e.toml");
    std::fs::write(&file, text).unwrap();
    let out = dir.join("out");
    let (ok, stderr) =
        explore(&["experiment", file.to_str().unwrap(), "--quiet", "--out", out.to_str().unwrap()]);
    assert!(!ok, "{name}: accepted");
    assert!(stderr.starts_with("error:"), "{name}: {stderr}");
    for e in expected {
        assert!(stderr.contains(e), "{name}: {stderr:?} lacks {e:?}");
    }
    assert!(!out.join("results.jsonl").exists(), "{name}: wrote results");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn bad_experiment_files_are_clear_errors() {
    rejects("syntax", &GOOD.replace("[\"closest\"]", "[\"closest\""), &["e.toml", "line"]);
    rejects("world", &GOOD.replace("cave", "mars"), &["unknown world 'mars'", "cave, hospital, avz"]);
    rejects("strategy", &GOOD.replace("closest", "nearest"), &["unknown strategy 'nearest'"]);
    rejects(
        "sweep",
        &format!("{GOOD}[[sweeps]]\nkey = \"explorer.d_max_m\"\nvalues = []\n"),
        &["explorer.d_max_m", "no values"],
    );
    rejects("key", &GOOD.replace("runs = 1", "runs = 1\nworker = 3"), &["worker"]);
    rejects("config key", &GOOD.replace("sim_time_cap_s", "sim_time_capp_s"), &["sim_time_capp_s"]);
    rejects("value", &GOOD.replace("5.0", "-5.0"), &["trial.sim_time_cap_s", "-5"]);
    for (name, limit, shown) in [
        ("zero limit", "0.0", "got 0"),
        ("negative limit", "-1.0", "got -1"),
        ("NaN limit", "nan", "got NaN"),
        // Beyond what a Duration holds: the conversion used to panic.
        ("huge limit", "1e20", "at most a year"),
    ] {
        rejects(
            name,
            &GOOD.replace("runs = 1", &format!("runs = 1\ntime_limit_s = {limit}")),
            &["time_limit_s", shown],
        );
    }
    rejects(
        "attempts",
        &GOOD.replace("runs = 1", "runs = 1\nmax_attempts = 0"),
        &["max_attempts", "at least 1"],
    );
    rejects("twice", &GOOD.replace("runs = 1", "seeds = [3, 4, 3]"), &["seeds:", "seed 3 is listed twice"]);
    rejects(
        "first_seed",
        &GOOD.replace("runs = 1", "seeds = [3]\nfirst_seed = 2"),
        &["`first_seed` goes with `runs`"],
    );
    rejects("both", &GOOD.replace("runs = 1", "runs = 1\nseeds = [3]"), &["either `seeds` or `runs`"]);
    rejects(
        "sweep twice",
        &format!("{GOOD}[[sweeps]]\nkey = \"explorer.d_max_m\"\nvalues = [0.3, 0.4, 0.3]\n"),
        &["sweep key 'explorer.d_max_m'", "value 0.3 is listed twice"],
    );
    let (ok, stderr) = explore(&["experiment", "/nonexistent/e.toml"]);
    assert!(!ok && stderr.contains("/nonexistent/e.toml"), "{stderr}");
}

#[test]
fn resume_with_another_experiments_results_is_an_error() {
    let dir = scratch_dir("exp-err", "other");
    let a = dir.join("a.toml");
    let b = dir.join("b.toml");
    std::fs::write(&a, GOOD).unwrap();
    std::fs::write(&b, GOOD.replace("runs = 1", "runs = 2")).unwrap();
    let out = dir.join("out");
    let o = out.to_str().unwrap();
    let (ok, stderr) = explore(&["experiment", a.to_str().unwrap(), "--quiet", "--out", o]);
    assert!(ok, "{stderr}");
    let before = std::fs::read(out.join("results.jsonl")).unwrap();
    let (ok, stderr) = explore(&["experiment", b.to_str().unwrap(), "--quiet", "--resume", "--out", o]);
    assert!(!ok);
    assert!(stderr.contains("another experiment"), "{stderr}");
    assert_eq!(std::fs::read(out.join("results.jsonl")).unwrap(), before, "results untouched");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn trial_and_report_refuse_bad_arguments() {
    let dir = scratch_dir("exp-err", "trial");
    let file = dir.join("e.toml");
    std::fs::write(&file, GOOD).unwrap();
    let f = file.to_str().unwrap();
    let (ok, stderr) = explore(&["trial", "--experiment", f, "--index", "7"]);
    assert!(!ok && stderr.contains("out of range"), "{stderr}");
    let (ok, stderr) = explore(&["trial", "--experiment", f, "--index", "0", "--expect-sha256", "00"]);
    assert!(!ok && stderr.contains("changed"), "{stderr}");
    let (ok, stderr) = explore(&["experiment", f, "--workers", "0"]);
    assert!(!ok && stderr.contains("--workers"), "{stderr}");
    let (ok, stderr) = explore(&["report", dir.join("empty").to_str().unwrap()]);
    assert!(!ok && stderr.contains("no results"), "{stderr}");
    let _ = std::fs::remove_dir_all(&dir);
}
