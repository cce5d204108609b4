//! `explore experiment FILE --deploy processes`: every trial as the four node processes over
//! Zenoh, two trials at once (each with its own embedded router and keys), with the results of
//! the in-process experiment bit for bit.

use crate::common::{EXPLORE, by_index, processes_mentioning, results, scratch_dir, wait_bounded};
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::Duration;

/// Four trials (two strategies × two seeds, one of them SLAM), short enough for CI.
const EXPERIMENT: &str = "name = \"deployed\"\nworlds = [\"cave\"]\nstrategies = [\"closest\", \"random\"]\nruns = 2\ntime_limit_s = 240.0\nmax_attempts = 1\n[config.trial]\nsim_time_cap_s = 30.0\n";

fn run_experiment(file: &Path, out: &Path, deploy: &str) {
    let child = Command::new(EXPLORE)
        .args(["experiment", &file.to_string_lossy(), "--workers", "2", "--quiet", "--deploy", deploy])
        .arg("--out")
        .arg(out)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("explore starts");
    let o = wait_bounded(child, Duration::from_secs(600));
    assert!(o.status.success(), "--deploy {deploy} failed:\n{}", String::from_utf8_lossy(&o.stderr));
}

#[test]
fn an_experiment_deployed_as_processes_gives_the_in_process_results() {
    let dir = scratch_dir("exp-deploy", "four");
    let file = dir.join("deployed.toml");
    std::fs::write(&file, EXPERIMENT).expect("the experiment file is written");
    let (in_process, deployed) = (dir.join("in-process"), dir.join("processes"));
    run_experiment(&file, &in_process, "in-process");
    run_experiment(&file, &deployed, "processes");

    let (a, b) = (by_index(&results(&in_process)), by_index(&results(&deployed)));
    assert_eq!(a.len(), 4, "four trials in-process: {a:?}");
    assert_eq!(a, b, "the same status and trajectory sha per trial");
    let digests = |dir: &Path| -> Vec<(u64, String)> {
        results(dir)
            .iter()
            .map(|l| {
                let digest = l["summary"]["run_digest"].as_str().unwrap_or("").to_string();
                (l["index"].as_u64().unwrap_or(u64::MAX), digest)
            })
            .collect::<std::collections::BTreeMap<_, _>>()
            .into_iter()
            .collect()
    };
    assert_eq!(digests(&in_process), digests(&deployed), "the same run digest per trial");
    assert!(digests(&deployed).iter().all(|(_, d)| d.len() == 64), "{:?}", digests(&deployed));
    for (index, (status, sha)) in &b {
        assert_eq!(status, "ok", "trial {index}");
        assert_eq!(sha.len(), 64, "trial {index} has a trajectory sha");
        let report = deployed.join("trials").join(index.to_string()).join("deploy.json");
        let report: serde_json::Value = serde_json::from_str(
            &std::fs::read_to_string(&report).expect("each deployed trial has deploy.json"),
        )
        .expect("deploy.json is JSON");
        let nodes = report["nodes"].as_object().map(|n| n.len());
        assert_eq!(nodes, Some(4), "trial {index}: a report from each of the four nodes");
        assert!(
            !in_process.join("trials").join(index.to_string()).join("deploy.json").exists(),
            "an in-process trial has no deploy.json"
        );
    }
    // Every node process is gone with its trial.
    assert!(
        processes_mentioning("deployed-").is_empty(),
        "node processes left: {:?}",
        processes_mentioning("deployed-")
    );
}
