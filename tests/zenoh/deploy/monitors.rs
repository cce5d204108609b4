//! Monitors of a deployed trial: `explore watch` started mid-trial, and a client that queries the
//! nodes' stats while the trial runs and after it ends.

use super::*;
use explore::codec::NodeReport;
use std::collections::BTreeMap;

#[test]
fn watch_started_mid_trial_gets_the_map_snapshot_and_live_updates() {
    let out = out_dir("watch");
    let (child, endpoint) = spawn_deployed("cave", "closest-rr", "slam", &out, &["--trial", "watched"]);
    wait_until_tick(&endpoint, "watched", "robot1", 100);
    let watch = Command::new(EXPLORE)
        .args(["watch", "--connect", &endpoint, "--timeout-s", "120", "--every-s", "0.2", "watched"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let w = wait_bounded(watch, Duration::from_secs(150));
    let o = child.wait_bounded(Duration::from_secs(300));
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let stdout = String::from_utf8_lossy(&w.stdout);
    assert!(w.status.success(), "{stdout}\n{}", String::from_utf8_lossy(&w.stderr));
    let snapshot_line = stdout.lines().find(|l| l.contains("map snapshot: tick")).expect(&stdout);
    let tick: u64 = snapshot_line
        .split("map snapshot: tick ")
        .nth(1)
        .unwrap()
        .split(',')
        .next()
        .unwrap()
        .parse()
        .unwrap();
    assert!(tick >= 100, "{snapshot_line}");
    let cells: u64 =
        snapshot_line.split(" updates, ").nth(1).unwrap().split(' ').next().unwrap().parse().unwrap();
    assert!(cells > 1000, "the snapshot has the map seen so far: {snapshot_line}");
    let last = stdout.lines().last().unwrap();
    assert!(last.contains("finished"), "{stdout}");
    let live: u64 = last.split("; ").nth(1).unwrap().split(' ').next().unwrap().parse().unwrap();
    assert!(live > 10, "{last}");
    assert!(stdout.lines().any(|l| l.starts_with("tick ") && l.contains("coverage")), "{stdout}");
}

/// A monitor may query `stats/*` and `stats/<node>` at any time (PROTOCOL.md). Such a query used
/// to count as the launcher's final one: the queried nodes exited right after the final status,
/// the launcher's own query got no reply, and the trial ended with "no final report" and wrote
/// nothing. Now the trial ends as it would unwatched: the same result as in-process, every node's
/// report in `deploy.json`, and the monitor's queries were answered by all four nodes.
#[test]
fn a_monitor_querying_node_stats_during_and_after_the_trial_changes_nothing() {
    let reference = run_in_process("cave", "closest", "truth", "stats-monitor-inproc", &[]);
    let out = out_dir("stats-monitor-proc");
    let (child, endpoint) = spawn_deployed("cave", "closest", "truth", &out, &["--trial", "monitored"]);
    let trial = std::thread::spawn(move || child.wait_bounded(Duration::from_secs(300)));
    let keys = TrialKeys::new("monitored", "robot1").unwrap();
    let answered = runtime().block_on(async {
        let session = client(&endpoint).await;
        let spec = fetch_spec(&session, &keys).await;
        wait_for_tick(&session, &keys, spec.run_id, 20).await;
        let mut answered: BTreeMap<String, u64> = BTreeMap::new();
        // Until the launcher has exited: through the rest of the trial, its end and the
        // launcher's own collection of the reports.
        while !trial.is_finished() {
            for key in [keys.all_stats(), keys.stats("slam")] {
                let replies = session
                    .get(key)
                    .consolidation(zenoh::query::ConsolidationMode::None)
                    .target(zenoh::query::QueryTarget::All)
                    .timeout(Duration::from_millis(500))
                    .await
                    .unwrap();
                while let Ok(Ok(reply)) =
                    tokio::time::timeout(Duration::from_secs(2), replies.recv_async()).await
                {
                    let Ok(sample) = reply.result() else { continue };
                    let bytes = sample.payload().to_bytes();
                    if let Ok((_, r)) =
                        codec::decode::<NodeReport>(&bytes, Some(spec.run_id), codec::Verify::Unchecked)
                    {
                        *answered.entry(r.node).or_default() += 1;
                    }
                }
            }
            tokio::time::sleep(Duration::from_millis(50)).await;
        }
        let _ = session.close().await;
        answered
    });
    let o = trial.join().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_same_result(&reference, &summary(&out), "monitored by stats queries");
    let deploy: Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("deploy.json")).unwrap()).unwrap();
    for node in ["sensor", "drive", "slam", "explorer"] {
        assert!(deploy["nodes"][node].is_object(), "no report from {node}");
        assert!(
            answered.get(node).is_some_and(|n| *n >= 1),
            "the monitor got no report from {node}: {answered:?}"
        );
    }
    assert!(answered["slam"] > answered["sensor"], "stats/slam was answered too: {answered:?}");
}

/// A monitor that subscribes to the chain's keys (`explore watch` follows `status`, `pose`,
/// `goal` and `map/update`) and then stops reading (SIGSTOP) must not hold the trial back or
/// change it: 2,500 ticks of the hospital send it about 5 MB it never reads. Zenoh holds the chain
/// for at most its `wait_before_close` (5 s) and then closes the stopped session; the trial ends
/// with the in-process result.
#[test]
fn a_stopped_watch_neither_stalls_nor_changes_the_trial() {
    let cap: &[&str] = &["--sim-time-cap-s", "250"];
    let reference = run_in_process("hospital", "closest", "truth", "stopped-watch-inproc", cap);
    let out = out_dir("stopped-watch-proc");
    let extra = [cap, &["--trial", "stopped-watch"]].concat();
    let (child, endpoint) = spawn_deployed("hospital", "closest", "truth", &out, &extra);
    wait_until_stepping(&endpoint, "stopped-watch", "robot1");
    let mut watch = Command::new(EXPLORE)
        .args(["watch", "--connect", &endpoint, "--timeout-s", "600", "--every-s", "0.2", "stopped-watch"])
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let _cleanup = super::KillOnDrop(watch.id());
    // The watch subscribes before it queries the map snapshot: once it prints the snapshot, it
    // is subscribed. Then it stops reading.
    let stdout = watch.stdout.take().unwrap();
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        use std::io::BufRead;
        for line in std::io::BufReader::new(stdout).lines().map_while(Result::ok) {
            if line.contains("map snapshot") {
                let _ = tx.send(());
            }
        }
    });
    rx.recv_timeout(Duration::from_secs(60)).expect("the watch took the map snapshot");
    super::signal(watch.id(), rustix::process::Signal::STOP);
    let o = child.wait_bounded(Duration::from_secs(300));
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_same_result(&reference, &summary(&out), "with a stopped watch");
    let _ = watch.kill();
    let _ = watch.wait();
}

/// `explore watch --trial-key-file` checks what it shows: with the trial's key it follows the
/// trial and rejects nothing; with another key it rejects everything and says that the key is
/// not the trial's, instead of an unexplained end.
#[test]
fn watch_with_the_trial_key_checks_and_with_another_key_says_so() {
    let out = out_dir("watch-key");
    let (key_path, _) = key_file("watch-key");
    let (other_path, _) = key_file("watch-other-key");
    let key = key_path.to_str().unwrap();
    let (child, endpoint) =
        spawn_deployed("cave", "closest", "truth", &out, &["--trial", "keyed", "--trial-key-file", key]);
    let watch = |key: &Path| {
        Command::new(EXPLORE)
            .args(["watch", "--connect", &endpoint, "--timeout-s", "120", "--every-s", "5", "keyed"])
            .arg("--trial-key-file")
            .arg(key)
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap()
    };
    let (right, wrong) = (watch(&key_path), watch(&other_path));
    let (r, w) =
        (wait_bounded(right, Duration::from_secs(150)), wait_bounded(wrong, Duration::from_secs(150)));
    let o = child.wait_bounded(Duration::from_secs(150));
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let r_out = String::from_utf8_lossy(&r.stdout);
    assert!(r.status.success(), "{r_out}\n{}", String::from_utf8_lossy(&r.stderr));
    assert!(r_out.contains("finished") && r_out.contains(" 0 payloads rejected"), "{r_out}");
    let w_err = String::from_utf8_lossy(&w.stderr);
    assert!(!w.status.success(), "{}", String::from_utf8_lossy(&w.stdout));
    assert!(w_err.contains("not this trial's key"), "{w_err}");
}
