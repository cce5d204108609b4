//! The supervisor as a user runs it: `explore experiment` with child-process workers, killed and
//! resumed, with crashing and hanging workers. Real binaries, bounded waits.

use crate::common::{by_index, processes_mentioning, results, scratch_dir, wait_bounded};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

const EXE: &str = env!("CARGO_BIN_EXE_explore");

fn spawn(args: &[&str], env: &[(&str, &str)]) -> Child {
    let mut cmd = Command::new(EXE);
    cmd.args(args).stdin(Stdio::null()).stdout(Stdio::piped()).stderr(Stdio::piped());
    for (k, v) in env {
        cmd.env(k, v);
    }
    cmd.spawn().expect("binary starts")
}

fn run_ok(args: &[&str], env: &[(&str, &str)], limit: Duration) -> Output {
    let out = wait_bounded(spawn(args, env), limit);
    assert!(out.status.success(), "explore {args:?} failed: {}", String::from_utf8_lossy(&out.stderr));
    out
}

/// The result lines a running (or killed) supervisor has finished writing: those ended by a
/// newline (the writer appends a line and its newline at once; a line still being written, or cut
/// by a kill, has none).
fn finished_results(dir: &Path) -> Vec<serde_json::Value> {
    let text = std::fs::read_to_string(dir.join("results.jsonl")).unwrap_or_default();
    let complete = text.split_inclusive('\n').filter(|l| l.ends_with('\n'));
    complete.map(|l| serde_json::from_str(l).expect("a finished line is complete JSON")).collect()
}

fn assert_no_processes_left(needle: &str) {
    let start = Instant::now();
    while !processes_mentioning(needle).is_empty() {
        assert!(
            start.elapsed() < Duration::from_secs(10),
            "orphaned trial processes: {:?}",
            processes_mentioning(needle)
        );
        std::thread::sleep(Duration::from_millis(50));
    }
}

fn write_experiment(dir: &Path, name: &str, body: &str) -> PathBuf {
    let path = dir.join(format!("{name}.toml"));
    std::fs::write(&path, format!("name = \"{name}\"\n{body}")).unwrap();
    path
}

#[test]
fn quick_toml_end_to_end_with_two_workers_then_report() {
    let dir = scratch_dir("exp", "quick");
    let out = dir.join("out");
    let file = concat!(env!("CARGO_MANIFEST_DIR"), "/config/experiments/quick.toml");
    let o = run_ok(
        &["experiment", file, "--workers", "2", "--quiet", "--out", out.to_str().unwrap()],
        &[],
        Duration::from_secs(600),
    );
    let stderr = String::from_utf8_lossy(&o.stderr);
    let lines = results(&out);
    let m = by_index(&lines);
    assert_eq!(m.len(), 6, "{stderr}");
    assert!(m.values().all(|(s, sha)| s == "ok" && sha.len() == 64), "{m:?}");
    for l in &lines {
        assert_eq!(l["experiment"], "quick");
        assert_eq!(l["experiment_sha256"].as_str().unwrap().len(), 64);
        assert!(l["program_version"].as_str().unwrap().starts_with("explore "));
        // quick.toml's labels are the kinds, but for the table entry labelled dt-100.
        let kind = if l["strategy"] == "dt-100" { "dt" } else { l["strategy"].as_str().unwrap() };
        assert_eq!(l["parameters"]["explorer"]["strategy"]["kind"], kind, "{}", l["strategy"]);
        assert!(l["summary"]["coverage_curve"].as_array().unwrap().len() > 2);
        assert!(l["reproduce"].as_str().unwrap().starts_with("explore run --world cave"));
        assert_eq!(l["attempts"], 1);
    }
    assert!(out.join("trials/0/summary.json").is_file() && out.join("trials/0/map.png").is_file());
    // The printed reproduce command gives the same trajectory.
    let dt = lines.iter().find(|l| l["strategy"] == "dt-100").unwrap();
    let cmd = dt["reproduce"].as_str().unwrap();
    assert!(cmd.contains("--samples 100"), "{cmd}");
    let rerun = dir.join("rerun");
    let args = shlex::split(cmd).expect("a POSIX command line");
    let mut full: Vec<&str> = args.iter().skip(1).map(String::as_str).collect();
    full.extend(["--quiet", "--out", rerun.to_str().unwrap()]);
    run_ok(&full, &[], Duration::from_secs(300));
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(rerun.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["trajectory_sha256"], dt["summary"]["trajectory_sha256"]);
    // And the report.
    run_ok(&["report", out.to_str().unwrap()], &[], Duration::from_secs(120));
    let report = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(report.contains("| closest | 2 |") && report.contains("73.71 ± 1.00"), "{report}");
    for f in ["cave-path-length.svg", "cave-path-length.png", "cave-coverage.png", "cave-trajectories.png"] {
        assert!(out.join("figures").join(f).is_file(), "{f} missing");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

const SMALL: &str = "worlds = [\"cave\"]\nstrategies = [\"closest\", \"random\"]\nruns = 6\n[config.trial]\nsim_time_cap_s = 40.0\n";

#[test]
fn supervisor_killed_then_resumed_gives_the_same_results_as_an_uninterrupted_run() {
    let dir = scratch_dir("exp", "kill");
    let file = write_experiment(&dir, "kill", SMALL);
    let f = file.to_str().unwrap();
    let whole = dir.join("whole");
    run_ok(
        &["experiment", f, "--workers", "2", "--quiet", "--out", whole.to_str().unwrap()],
        &[],
        Duration::from_secs(600),
    );
    let expected = by_index(&results(&whole));
    assert_eq!(expected.len(), 12);

    let cut = dir.join("cut");
    let mut child =
        spawn(&["experiment", f, "--workers", "2", "--quiet", "--out", cut.to_str().unwrap()], &[]);
    let start = Instant::now();
    while finished_results(&cut).len() < 2 {
        assert!(start.elapsed() < Duration::from_secs(300), "no results appeared");
        assert!(child.try_wait().unwrap().is_none(), "finished before it could be killed");
        std::thread::sleep(Duration::from_millis(10));
    }
    // A second supervisor on the same directory is refused while the first runs.
    let o = wait_bounded(
        spawn(&["experiment", f, "--quiet", "--resume", "--out", cut.to_str().unwrap()], &[]),
        Duration::from_secs(60),
    );
    assert!(!o.status.success() && String::from_utf8_lossy(&o.stderr).contains("in use"));
    child.kill().unwrap(); // SIGKILL
    let _ = child.wait();
    // Its workers' trial processes die with it.
    assert_no_processes_left(cut.to_str().unwrap());
    let done_before = by_index(&finished_results(&cut));
    assert!(done_before.len() < 12, "killed too late to test anything");

    // Without --resume the existing results are protected.
    let o = wait_bounded(
        spawn(&["experiment", f, "--quiet", "--out", cut.to_str().unwrap()], &[]),
        Duration::from_secs(60),
    );
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("--resume"));

    let o = run_ok(
        &["experiment", f, "--workers", "2", "--quiet", "--resume", "--out", cut.to_str().unwrap()],
        &[],
        Duration::from_secs(600),
    );
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(stderr.contains(&format!("({} to run)", 12 - done_before.len())), "{stderr}");
    assert_eq!(by_index(&results(&cut)), expected, "trial for trial the same results");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn crashed_hung_and_failing_workers_are_retried_then_recorded() {
    let dir = scratch_dir("exp", "faults");
    // The limit must pass the hung trial only: a healthy 20 s cave trial takes about a second, but
    // up to several on a loaded 2-core machine (tests in parallel), so 20 s leaves it room.
    let body = "worlds = [\"cave\"]\nstrategies = [\"closest\"]\nruns = 4\ntime_limit_s = 20.0\nmax_attempts = 2\n[config.trial]\nsim_time_cap_s = 20.0\n";
    let file = write_experiment(&dir, "faults", body);
    let out = dir.join("out");
    let o = run_ok(
        &["experiment", file.to_str().unwrap(), "--workers", "2", "--quiet", "--out", out.to_str().unwrap()],
        &[("EXPLORE_TRIAL_FAULT", "abort:1,hang:2,fail:3")],
        Duration::from_secs(600),
    );
    let stderr = String::from_utf8_lossy(&o.stderr);
    let lines = results(&out);
    let m = by_index(&lines);
    assert_eq!(m.len(), 4, "every trial once: {stderr}");
    let get = |i: u64| lines.iter().find(|l| l["index"] == i).unwrap();
    assert_eq!((get(0)["status"].as_str(), get(0)["attempts"].as_u64()), (Some("ok"), Some(1)));
    assert_eq!(
        (get(1)["status"].as_str(), get(1)["attempts"].as_u64()),
        (Some("ok"), Some(2)),
        "aborted once, rerun"
    );
    assert_eq!(
        (get(2)["status"].as_str(), get(2)["attempts"].as_u64()),
        (Some("ok"), Some(2)),
        "hung once, killed, rerun"
    );
    assert_eq!((get(3)["status"].as_str(), get(3)["attempts"].as_u64()), (Some("failed"), Some(2)));
    let reason = get(3)["reason"].as_str().unwrap();
    assert!(reason.contains("status 3") && reason.contains("injected failure"), "{reason}");
    assert!(stderr.contains("time limit"), "{stderr}");
    assert!(stderr.contains("signal 6"), "the abort is reported: {stderr}");
    assert_no_processes_left(out.to_str().unwrap());
    // The trial command is self-contained: the aborted trial's result equals a fresh run's.
    let alone = dir.join("alone");
    run_ok(
        &[
            "trial",
            "--experiment",
            file.to_str().unwrap(),
            "--index",
            "1",
            "--quiet",
            "--out",
            alone.to_str().unwrap(),
        ],
        &[],
        Duration::from_secs(300),
    );
    let r: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(alone.join("result.json")).unwrap()).unwrap();
    assert_eq!(r["summary"]["trajectory_sha256"], get(1)["summary"]["trajectory_sha256"]);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn torn_last_line_is_a_warning_and_its_trial_reruns() {
    let dir = scratch_dir("exp", "torn");
    let body =
        "worlds = [\"cave\"]\nstrategies = [\"closest\"]\nruns = 3\n[config.trial]\nsim_time_cap_s = 15.0\n";
    let file = write_experiment(&dir, "torn", body);
    let (f, out) = (file.to_str().unwrap(), dir.join("out"));
    run_ok(
        &["experiment", f, "--workers", "2", "--quiet", "--out", out.to_str().unwrap()],
        &[],
        Duration::from_secs(300),
    );
    let expected = by_index(&results(&out));
    let text = std::fs::read_to_string(out.join("results.jsonl")).unwrap();
    let mut lines: Vec<&str> = text.lines().collect();
    let last = lines.pop().unwrap();
    let torn = format!("{}\n{}", lines.join("\n"), &last[..last.len() / 2]);
    std::fs::write(out.join("results.jsonl"), torn).unwrap();
    let o = run_ok(
        &["experiment", f, "--quiet", "--resume", "--out", out.to_str().unwrap()],
        &[],
        Duration::from_secs(300),
    );
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(stderr.contains("warning") && stderr.contains("torn line"), "{stderr}");
    assert!(stderr.contains("(1 to run)"), "{stderr}");
    assert_eq!(by_index(&results(&out)), expected);
    assert!(out.join("results.jsonl.torn").is_file());

    // A corrupt line in the middle is no torn tail: resuming and reporting refuse it, naming the
    // file and the line, and leave the file as it was.
    let text = std::fs::read_to_string(out.join("results.jsonl")).unwrap();
    let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
    lines[1] = lines[1].replacen("\"index\"", "\"ind\u{1}ex\"", 1);
    let corrupt = lines.join("\n") + "\n";
    std::fs::write(out.join("results.jsonl"), &corrupt).unwrap();
    for args in [
        vec!["experiment", f, "--quiet", "--resume", "--out", out.to_str().unwrap()],
        vec!["report", out.to_str().unwrap()],
    ] {
        let o = wait_bounded(spawn(&args, &[]), Duration::from_secs(120));
        let stderr = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success(), "{args:?} accepted a corrupt middle line");
        assert!(stderr.contains("results.jsonl line 2 is not a result line"), "{args:?}: {stderr}");
        assert_eq!(
            std::fs::read_to_string(out.join("results.jsonl")).unwrap(),
            corrupt,
            "{args:?} changed the file"
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}
