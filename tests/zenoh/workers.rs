//! Remote workers over Zenoh on loopback: `explore experiment --workers 0 --listen ...` with
//! `explore worker --connect ...` processes. Real binaries, explicit endpoints, bounded waits;
//! every child is killed when a test fails.
#![cfg(feature = "zenoh")]

use crate::common::{by_index, loopback_endpoint_in, processes_mentioning, results, scratch_dir};
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

const EXE: &str = env!("CARGO_BIN_EXE_explore");
const LIMIT: Duration = Duration::from_secs(300);

/// Four short trials.
const TINY: &str = "worlds = [\"cave\"]\nstrategies = [\"closest\", \"random\"]\nruns = 2\ntime_limit_s = 120.0\nmax_attempts = 3\n[config.trial]\nsim_time_cap_s = 20.0\n";

fn write_experiment(dir: &Path, name: &str) -> PathBuf {
    write_experiment_text(dir, name, TINY)
}

fn write_experiment_text(dir: &Path, name: &str, body: &str) -> PathBuf {
    let path = dir.join(format!("{name}.toml"));
    std::fs::write(&path, format!("name = \"{name}\"\n{body}")).unwrap();
    path
}

/// A loopback port nobody listens on (for the unreachable-supervisor case only: every listener
/// of these tests takes a port the system picks and reports it).
fn unused_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port()
}

/// A child process whose stderr lines arrive on a channel (and are kept); killed on drop.
pub(crate) struct Proc {
    name: String,
    pub(crate) child: Child,
    lines: mpsc::Receiver<String>,
    seen: Vec<String>,
}

impl Proc {
    pub(crate) fn spawn(name: &str, args: &[&str], env: &[(&str, &str)]) -> Self {
        Self::spawn_command(name, Command::new(EXE), args, env)
    }

    /// `program` (`explore`, or `ip netns exec NS explore`) with `args`, then as [`Self::spawn`].
    pub(crate) fn spawn_command(name: &str, mut cmd: Command, args: &[&str], env: &[(&str, &str)]) -> Self {
        cmd.args(args).stdin(Stdio::null()).stdout(Stdio::null()).stderr(Stdio::piped());
        for (k, v) in env {
            cmd.env(k, v);
        }
        let mut child = cmd.spawn().expect("binary starts");
        let stderr = child.stderr.take().unwrap();
        let (tx, lines) = mpsc::channel();
        std::thread::spawn(move || {
            for line in BufReader::new(stderr).lines() {
                let Ok(line) = line else { break };
                if tx.send(line).is_err() {
                    break;
                }
            }
        });
        Self { name: name.to_string(), child, lines, seen: Vec::new() }
    }

    pub(crate) fn name(&self) -> &str {
        &self.name
    }

    fn drain(&mut self) {
        while let Ok(l) = self.lines.try_recv() {
            self.seen.push(l);
        }
    }

    pub(crate) fn log(&mut self) -> String {
        self.drain();
        self.seen.join("\n")
    }

    fn fail(&mut self, what: &str) -> ! {
        let log = self.log();
        panic!("{} {what}:\n{log}", self.name)
    }

    /// Waits for a stderr line containing `needle`.
    pub(crate) fn wait_line(&mut self, needle: &str, limit: Duration) -> String {
        let start = Instant::now();
        loop {
            if let Some(l) = self.seen.iter().find(|l| l.contains(needle)) {
                return l.clone();
            }
            match self.lines.recv_timeout(Duration::from_millis(50)) {
                Ok(l) => self.seen.push(l),
                Err(mpsc::RecvTimeoutError::Timeout) => {}
                Err(mpsc::RecvTimeoutError::Disconnected) => {
                    self.fail(&format!("ended without printing {needle:?}"))
                }
            }
            if start.elapsed() >= limit {
                self.fail(&format!("printed no {needle:?} within {limit:?}"));
            }
        }
    }

    /// Waits for the process to exit (at most `limit`); its exit status's success.
    pub(crate) fn wait(&mut self, limit: Duration) -> bool {
        let start = Instant::now();
        loop {
            if let Some(status) = self.child.try_wait().unwrap() {
                // Let the reader thread deliver the last lines.
                std::thread::sleep(Duration::from_millis(50));
                self.drain();
                return status.success();
            }
            if start.elapsed() >= limit {
                self.fail(&format!("did not exit within {limit:?}"));
            }
            std::thread::sleep(Duration::from_millis(20));
        }
    }

    pub(crate) fn kill(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

impl Drop for Proc {
    fn drop(&mut self) {
        self.kill();
    }
}

/// A supervisor listening on a loopback port the system picks; with the endpoint it reports.
fn supervisor(file: &Path, out: &Path, workers: &str) -> (Proc, String) {
    let listen = "tcp/127.0.0.1:0";
    let args =
        ["experiment", file.to_str().unwrap(), "--workers", workers, "--quiet", "--listen", listen, "--out"];
    let mut args: Vec<&str> = args.to_vec();
    args.push(out.to_str().unwrap());
    let mut p = Proc::spawn("supervisor", &args, &[]);
    let line = p.wait_line("serving remote workers", Duration::from_secs(60));
    (p, loopback_endpoint_in(&line))
}

fn worker(name: &str, endpoint: &str, out: &Path, env: &[(&str, &str)]) -> Proc {
    worker_with(name, endpoint, out, &[], env)
}

/// [`worker`] with `extra` flags.
fn worker_with(name: &str, endpoint: &str, out: &Path, extra: &[&str], env: &[(&str, &str)]) -> Proc {
    let mut args =
        vec!["worker", "--connect", endpoint, "--slots", "1", "--id", name, "--patience-s", "30", "--out"];
    args.push(out.to_str().unwrap());
    args.extend_from_slice(extra);
    Proc::spawn(name, &args, env)
}

#[test]
fn two_workers_over_loopback_give_the_results_of_a_local_run() {
    let dir = scratch_dir("remote", "two");
    let file = write_experiment(&dir, "two");
    let local = dir.join("local");
    let mut p = Proc::spawn(
        "local supervisor",
        &[
            "experiment",
            file.to_str().unwrap(),
            "--workers",
            "2",
            "--quiet",
            "--out",
            local.to_str().unwrap(),
        ],
        &[],
    );
    assert!(p.wait(LIMIT), "{}", p.log());
    let expected = by_index(&results(&local));
    assert_eq!(expected.len(), 4);

    let out = dir.join("remote");
    let (mut sup, endpoint) = supervisor(&file, &out, "0");
    let mut w1 = worker("w1", &endpoint, &dir.join("w1"), &[]);
    let mut w2 = worker("w2", &endpoint, &dir.join("w2"), &[]);
    assert!(sup.wait(LIMIT), "supervisor failed:\n{}", sup.log());
    assert!(w1.wait(Duration::from_secs(30)), "w1:\n{}", w1.log());
    assert!(w2.wait(Duration::from_secs(30)), "w2:\n{}", w2.log());
    let (l1, l2) = (w1.log(), w2.log());
    assert!(l1.contains("the experiment is done") && l2.contains("the experiment is done"), "{l1}\n{l2}");
    let lines = results(&out);
    assert_eq!(by_index(&lines), expected, "trial for trial the results of the local run");
    for l in &lines {
        assert_eq!(l["attempts"], 1);
        let i = l["index"].as_u64().unwrap();
        assert_eq!(l["trial_dir"].as_str(), Some(format!("trials/{i}").as_str()));
        assert!(out.join(format!("trials/{i}/summary.json")).is_file(), "the trial's files came back");
        let reproduce = l["reproduce"].as_str().unwrap();
        assert!(reproduce.starts_with("explore run") && !reproduce.contains("/w1/"), "{reproduce}");
    }
    let ran = |log: &str| log.matches("result accepted").count();
    assert_eq!(ran(&l1) + ran(&l2), 4, "{l1}\n{l2}");
    assert!(sup.log().contains("2 joined"), "{}", sup.log());
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_killed_worker_s_trial_is_run_again_elsewhere_and_recorded_once() {
    let dir = scratch_dir("remote", "kill");
    let file = write_experiment(&dir, "kill");
    let out = dir.join("out");
    let (mut sup, endpoint) = supervisor(&file, &out, "0");
    // Trial 1 hangs on its first attempt, on whichever worker gets it.
    let fault = [("EXPLORE_TRIAL_FAULT", "hang:1")];
    let (d1, d2) = (dir.join("w1"), dir.join("w2"));
    let mut workers = [worker("w1", &endpoint, &d1, &fault), worker("w2", &endpoint, &d2, &fault)];
    let start = Instant::now();
    let victim = loop {
        if let Some(i) = workers.iter_mut().position(|w| {
            w.drain();
            w.seen.iter().any(|l| l.contains("trial 1 (") && l.contains("attempt 1"))
        }) {
            break i;
        }
        assert!(start.elapsed() < LIMIT, "nobody got trial 1:\n{}", sup.log());
        std::thread::sleep(Duration::from_millis(50));
    };
    // The trial process is up (and hanging) under the victim's directory, beside the worker
    // itself (whose --out names it too): kill only then.
    let victim_dir = if victim == 0 { &d1 } else { &d2 };
    let needle = victim_dir.to_str().unwrap().to_string();
    let start = Instant::now();
    while processes_mentioning(&needle).len() < 2 {
        assert!(start.elapsed() < LIMIT, "the victim's trial process never started");
        std::thread::sleep(Duration::from_millis(20));
    }
    workers[victim].kill(); // SIGKILL: its liveliness token goes with its connection
    let survivor = &mut workers[1 - victim];
    assert!(sup.wait(LIMIT), "supervisor failed:\n{}", sup.log());
    assert!(survivor.wait(Duration::from_secs(30)), "{}", survivor.log());
    let log = sup.log();
    assert!(log.contains("was lost"), "the retry names the lost worker: {log}");
    let lines = results(&out);
    let m = by_index(&lines);
    assert_eq!(m.len(), 4, "every trial once: {log}");
    assert!(m.values().all(|(s, _)| s == "ok"), "{m:?}");
    let one = lines.iter().find(|l| l["index"] == 1).unwrap();
    assert_eq!(one["attempts"], 2, "run again after the worker was lost");
    // The killed worker's hanging trial process died with it.
    let start = Instant::now();
    while !processes_mentioning(&needle).is_empty() {
        assert!(start.elapsed() < Duration::from_secs(10), "trial processes outlived their worker");
        std::thread::sleep(Duration::from_millis(50));
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_remote_trial_past_its_time_limit_is_killed_and_run_again() {
    let dir = scratch_dir("remote", "limit");
    // Past the hung trial's limit only: the healthy ones take a second or two, several when loaded.
    let body = TINY.replace("time_limit_s = 120.0", "time_limit_s = 20.0");
    let file = write_experiment_text(&dir, "limit", &body);
    let out = dir.join("out");
    let (mut sup, endpoint) = supervisor(&file, &out, "0");
    let mut w = worker("w1", &endpoint, &dir.join("w1"), &[("EXPLORE_TRIAL_FAULT", "hang:2")]);
    assert!(sup.wait(LIMIT), "supervisor failed:\n{}", sup.log());
    assert!(w.wait(Duration::from_secs(30)), "{}", w.log());
    let log = sup.log();
    assert!(log.contains("on worker w1") && log.contains("time limit"), "{log}");
    let lines = results(&out);
    assert_eq!(by_index(&lines).len(), 4, "{log}");
    let two = lines.iter().find(|l| l["index"] == 2).unwrap();
    assert_eq!((two["status"].as_str(), two["attempts"].as_u64()), (Some("ok"), Some(2)));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_result_for_a_trial_the_worker_was_not_given_is_rejected() {
    use explore::experiment_remote::{
        RemoteKeys, ReportedOutcome, ResultReply, ResultReport, discover, send_result,
    };
    use explore::transport::{SessionOptions, open_session};
    let dir = scratch_dir("remote", "foreign");
    let file = write_experiment(&dir, "foreign");
    let out = dir.join("out");
    let (mut sup, endpoint) = supervisor(&file, &out, "0");
    let runtime = tokio::runtime::Builder::new_multi_thread().worker_threads(2).enable_all().build().unwrap();
    let reply = runtime.block_on(async {
        let options = SessionOptions { connect: vec![endpoint.clone()], ..SessionOptions::default() };
        let session = tokio::time::timeout(Duration::from_secs(20), open_session(&options))
            .await
            .expect("bounded")
            .expect("session");
        let offer = discover(&session, None, Duration::from_secs(20)).await.expect("the experiment on offer");
        let keys = RemoteKeys::new(&offer.sha256);
        let report = ResultReport {
            lease_id: 9999,
            worker: "intruder".into(),
            index: 0,
            attempt: 1,
            outcome: ReportedOutcome::Finished { result_json: "{}".into() },
            files: vec![],
        };
        let reply = send_result(&session, &keys, &report, Duration::from_secs(10)).await;
        let garbage =
            session.get(keys.result()).payload(b"garbage".to_vec()).timeout(Duration::from_secs(10));
        let replies = garbage.await.unwrap();
        while tokio::time::timeout(Duration::from_secs(10), replies.recv_async())
            .await
            .is_ok_and(|r| r.is_ok())
        {}
        let _ = tokio::time::timeout(Duration::from_secs(5), session.close()).await;
        reply
    });
    match reply {
        Ok(Some(ResultReply::Rejected { reason })) => assert!(reason.contains("not under way"), "{reason}"),
        other => panic!("expected a rejection, got {other:?}"),
    }
    // The experiment still runs to its end, every trial once.
    let mut w = worker("w1", &endpoint, &dir.join("w1"), &[]);
    assert!(sup.wait(LIMIT), "supervisor failed:\n{}", sup.log());
    assert!(w.wait(Duration::from_secs(30)), "{}", w.log());
    let log = sup.log();
    assert!(log.contains("2 results rejected"), "{log}");
    assert!(log.contains("rejected a result"), "and logged: {log}");
    assert_eq!(by_index(&results(&out)).len(), 4);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn bad_endpoints_are_clear_errors_at_start_up() {
    let dir = scratch_dir("remote", "bad");
    let file = write_experiment(&dir, "bad");
    let f = file.to_str().unwrap();
    let o = dir.join("o");
    let o = o.to_str().unwrap();
    let port = unused_port();
    let unreachable = format!("tcp/127.0.0.1:{port}");
    let cases: [(&[&str], &str); 4] = [
        (&["worker", "--connect", &unreachable, "--patience-s", "1"], "no supervisor"),
        (&["worker", "--connect", "nonsense", "--patience-s", "1"], "invalid Zenoh configuration"),
        (&["worker", "--slots", "1"], "--connect"),
        (&["experiment", f, "--workers", "0", "--listen", "nonsense", "--out", o], "invalid"),
    ];
    for (args, needle) in cases {
        let mut p = Proc::spawn("bad", args, &[]);
        assert!(!p.wait(Duration::from_secs(60)), "explore {args:?} succeeded");
        let log = p.log();
        assert!(log.contains(needle) && !log.contains("panicked"), "explore {args:?}: {log}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// A supervisor of remote workers only, with a 1 s link lease; with the endpoint it reports.
fn quick_lease_supervisor(file: &Path, out: &Path) -> (Proc, String) {
    let args = ["experiment", file.to_str().unwrap(), "--workers", "0", "--quiet", "--link-lease-s", "1"];
    let mut args: Vec<&str> = args.to_vec();
    args.extend(["--listen", "tcp/127.0.0.1:0", "--out", out.to_str().unwrap()]);
    let mut sup = Proc::spawn("supervisor", &args, &[]);
    let endpoint = loopback_endpoint_in(&sup.wait_line("serving remote workers", Duration::from_secs(60)));
    (sup, endpoint)
}

/// A one-slot worker `w1` with a 1 s link lease and `patience_s`, its files in `dir`.
fn quick_lease_worker(endpoint: &str, dir: &Path, patience_s: &str, env: &[(&str, &str)]) -> Proc {
    let args = ["worker", "--connect", endpoint, "--slots", "1", "--id", "w1", "--patience-s", patience_s];
    let mut args: Vec<&str> = args.to_vec();
    args.extend(["--link-lease-s", "1", "--out", dir.to_str().unwrap()]);
    Proc::spawn("w1", &args, env)
}

/// Waits until `w` was leased trial 0 and its trial process runs (under `dir`).
fn wait_for_trial_0(w: &mut Proc, dir: &Path) {
    w.wait_line("trial 0 (", LIMIT);
    let needle = dir.to_str().unwrap().to_string();
    let start = Instant::now();
    while processes_mentioning(&needle).len() < 2 {
        assert!(start.elapsed() < LIMIT, "the trial process never started");
        std::thread::sleep(Duration::from_millis(20));
    }
}

fn signal(pid: u32, sig: &str) {
    let ok = Command::new("kill").args([sig, &pid.to_string()]).status().unwrap().success();
    assert!(ok, "kill {sig} {pid}");
}

/// A worker frozen (SIGSTOP) past a 1 s link lease is lost: the supervisor gives its trial up.
/// Thawed, it reconnects, delivers the trial's result late (with growing pauses until the
/// supervisor answers), and since nobody else was given that trial meanwhile, the result is
/// taken: every trial once, none run twice, and the worker goes on to the next trials.
#[test]
fn a_frozen_worker_s_late_result_is_taken_when_nobody_else_was_given_its_trial() {
    let dir = scratch_dir("remote", "frozen");
    let file = write_experiment(&dir, "frozen");
    let out = dir.join("out");
    let (mut sup, endpoint) = quick_lease_supervisor(&file, &out);
    let wdir = dir.join("w1");
    // Trial 0's first attempt waits a while, so that it is running when the worker freezes.
    let mut w = quick_lease_worker(&endpoint, &wdir, "60", &[("EXPLORE_TRIAL_FAULT", "slow:0")]);
    wait_for_trial_0(&mut w, &wdir);
    signal(w.child.id(), "-STOP");
    sup.wait_line("was lost", Duration::from_secs(30));
    signal(w.child.id(), "-CONT");
    assert!(sup.wait(LIMIT), "supervisor failed:\n{}", sup.log());
    assert!(w.wait(Duration::from_secs(60)), "w1:\n{}", w.log());
    let log = sup.log();
    assert!(log.contains("1 late results taken") && log.contains("1 lost"), "{log}");
    let lines = results(&out);
    let m = by_index(&lines);
    assert_eq!(m.len(), 4, "every trial once: {log}");
    assert!(m.values().all(|(s, _)| s == "ok"), "{m:?}");
    assert!(w.log().contains("trial 0 ok; result accepted"), "{}", w.log());
    assert_eq!(w.log().matches("trial 0 (").count(), 1, "trial 0 ran once: {}", w.log());
    let _ = std::fs::remove_dir_all(&dir);
}

/// A result the supervisor could not take (it was frozen while the trial ran) stays on the
/// worker's disk; the worker gives up, and a worker started again with the same `--out` and
/// `--id` offers it first: the supervisor, which has handed the trial to nobody since, takes it.
#[test]
fn a_result_kept_on_disk_is_offered_again_by_a_restarted_worker() {
    let dir = scratch_dir("remote", "kept");
    let file = write_experiment(&dir, "kept");
    let out = dir.join("out");
    let (mut sup, endpoint) = quick_lease_supervisor(&file, &out);
    let wdir = dir.join("w1");
    let mut first = quick_lease_worker(&endpoint, &wdir, "4", &[("EXPLORE_TRIAL_FAULT", "slow:0")]);
    wait_for_trial_0(&mut first, &wdir);
    signal(sup.child.id(), "-STOP");
    let kept = first.wait_line("kept in", Duration::from_secs(90));
    assert!(
        !first.wait(Duration::from_secs(60)),
        "the worker gives up on a silent supervisor: {}",
        first.log()
    );
    assert!(kept.contains("pending/lease-"), "{kept}");
    signal(sup.child.id(), "-CONT");
    let mut again = quick_lease_worker(&endpoint, &wdir, "30", &[]);
    assert!(sup.wait(LIMIT), "supervisor failed:\n{}", sup.log());
    assert!(again.wait(Duration::from_secs(60)), "{}", again.log());
    assert!(
        again.log().contains("trial 0: the result kept in") && again.log().contains("was accepted"),
        "{}",
        again.log()
    );
    let log = sup.log();
    assert!(log.contains("1 late results taken"), "{log}");
    let m = by_index(&results(&out));
    assert_eq!(m.len(), 4, "every trial once: {log}");
    assert!(m.values().all(|(s, _)| s == "ok"), "{m:?}");
    // Answered, the kept result is gone.
    let kept_path =
        std::path::PathBuf::from(kept.split("kept in ").nth(1).unwrap().split(' ').next().unwrap());
    assert!(!kept_path.exists(), "{} is still there", kept_path.display());
    let _ = std::fs::remove_dir_all(&dir);
}

/// The experiment of the first test through the secured router of `deploy/zenoh/` (mutual TLS
/// over QUIC, passwords, access control): the supervisor and two workers are clients with their
/// roles' certificates, and the results are the local run's, trial for trial.
#[test]
fn a_remote_experiment_through_the_secured_router_gives_the_results_of_a_local_run() {
    use crate::deploy::secured::{TestRouter, client_config_at, make_certs};
    let Some(certs) = make_certs("workers") else { return };
    let router = TestRouter::open(&certs);
    let dir = scratch_dir("remote", "secured");
    let file = write_experiment(&dir, "secured");
    let local = dir.join("local");
    let file_arg = file.to_str().unwrap();
    let mut p = Proc::spawn(
        "local supervisor",
        &["experiment", file_arg, "--workers", "2", "--quiet", "--out", local.to_str().unwrap()],
        &[],
    );
    assert!(p.wait(LIMIT), "{}", p.log());
    let expected = by_index(&results(&local));
    assert_eq!(expected.len(), 4);

    let out = dir.join("remote");
    let sup_cfg = client_config_at(&certs, "supervisor", &router.endpoint);
    let mut sup = Proc::spawn(
        "supervisor",
        &[
            "experiment",
            file_arg,
            "--workers",
            "0",
            "--quiet",
            "--zenoh-config",
            sup_cfg.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ],
        &[],
    );
    sup.wait_line("serving remote workers", Duration::from_secs(60));
    let worker_cfg = certs.join("worker.json5");
    let config = ["--zenoh-config", worker_cfg.to_str().unwrap()];
    let spawn_worker = |name: &str| worker_with(name, &router.endpoint, &dir.join(name), &config, &[]);
    let (mut w1, mut w2) = (spawn_worker("w1"), spawn_worker("w2"));
    assert!(sup.wait(LIMIT), "supervisor failed:\n{}", sup.log());
    assert!(w1.wait(Duration::from_secs(30)), "w1:\n{}", w1.log());
    assert!(w2.wait(Duration::from_secs(30)), "w2:\n{}", w2.log());
    assert_eq!(by_index(&results(&out)), expected, "trial for trial the results of the local run");
    let ran = |log: &str| log.matches("result accepted").count();
    assert_eq!(ran(&w1.log()) + ran(&w2.log()), 4, "{}\n{}", w1.log(), w2.log());
    let _ = std::fs::remove_dir_all(&dir);
}

/// The supervisor's threads now (`Threads:` of `/proc/PID/status`).
fn thread_count(pid: u32) -> usize {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).expect("the supervisor is running");
    let line = status.lines().find(|l| l.starts_with("Threads:")).expect("a Threads line");
    line["Threads:".len()..].trim().parse().expect("a count")
}

/// Leases under way hold no thread of the supervisor's: eight leases taken by workers that never
/// report leave its thread count where it was (one waiting thread per lease would add eight).
/// When the holders go, their trials are run again elsewhere and recorded once each.
#[test]
fn leases_under_way_hold_no_supervisor_thread() {
    use explore::experiment_remote::{LeaseReply, RemoteKeys, discover, request_lease};
    use explore::transport::{SessionOptions, open_session};
    const HOLDERS: usize = 8;
    let dir = scratch_dir("remote", "threads");
    let body = TINY.replace("runs = 2", "runs = 4");
    let file = write_experiment_text(&dir, "threads", &body);
    let out = dir.join("out");
    let (mut sup, endpoint) = supervisor(&file, &out, "0");
    let pid = sup.child.id();
    let runtime = tokio::runtime::Builder::new_multi_thread().worker_threads(2).enable_all().build().unwrap();
    let (before, during) = runtime.block_on(async {
        let options = SessionOptions { connect: vec![endpoint.clone()], ..SessionOptions::default() };
        let bounded = Duration::from_secs(20);
        let session =
            tokio::time::timeout(bounded, open_session(&options)).await.expect("bounded").expect("session");
        let offer = discover(&session, None, bounded).await.expect("the experiment on offer");
        let keys = RemoteKeys::new(&offer.sha256);
        let mut tokens = Vec::new();
        for i in 0..HOLDERS {
            let token = session.liveliness().declare_token(keys.worker_token(&format!("holder-{i}")));
            tokens.push(tokio::time::timeout(bounded, token).await.expect("bounded").expect("token"));
        }
        tokio::time::sleep(Duration::from_millis(500)).await;
        let before = thread_count(pid);
        let deadline = Instant::now() + Duration::from_secs(60);
        for i in 0..HOLDERS {
            let worker = format!("holder-{i}");
            loop {
                assert!(Instant::now() < deadline, "no lease for {worker} within 60 s");
                match request_lease(&session, &keys, &worker).await {
                    Ok(Some(LeaseReply::Granted(_))) => break,
                    Ok(Some(LeaseReply::Wait { retry_after_ms })) => {
                        tokio::time::sleep(Duration::from_millis(retry_after_ms.max(20))).await
                    }
                    other => panic!("{worker}: expected a lease, got {other:?}"),
                }
            }
        }
        tokio::time::sleep(Duration::from_millis(500)).await;
        let during = thread_count(pid);
        drop(tokens);
        let _ = tokio::time::timeout(Duration::from_secs(5), session.close()).await;
        (before, during)
    });
    assert!(
        during <= before + 2,
        "{HOLDERS} leases under way took the supervisor from {before} to {during} threads"
    );
    let mut w = worker("w1", &endpoint, &dir.join("w1"), &[]);
    assert!(sup.wait(LIMIT), "supervisor failed:\n{}", sup.log());
    assert!(w.wait(Duration::from_secs(30)), "{}", w.log());
    let log = sup.log();
    assert!(log.contains(&format!("{HOLDERS} lost (holding a lease)")), "{log}");
    assert_eq!(by_index(&results(&out)).len(), 2 * 4, "every trial once");
    let _ = std::fs::remove_dir_all(&dir);
}
