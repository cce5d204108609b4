//! `explore run --deploy processes` against the in-process runtime, node loss, bad payloads and
//! `explore watch`. Every test runs the real binaries on loopback with its own port (multicast
//! scouting is off in every session), and every wait is bounded.
#![cfg(feature = "zenoh")]

use crate::common::{loopback_endpoint_in, wait_bounded};
use explore::codec::{self, TrialKey, TrialSpec, Verify};
use explore::transport::{Channel, SessionOptions, TrialKeys, open_session};
use rustix::process::Signal;
use serde_json::Value;
use std::io::BufRead;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

const EXPLORE: &str = env!("CARGO_BIN_EXE_explore");

/// Payloads from outside the trial: garbage, other versions, kinds and runs, forgeries.
mod hostile;
/// What monitors may do to a running trial: `explore watch`, queries on the node stats.
mod monitors;
/// A secured router (`deploy/zenoh/`): mutual TLS, user/password, access control.
pub(crate) mod secured;

fn out_dir_path(name: &str) -> PathBuf {
    std::env::temp_dir().join(format!("explore-zenoh-test-{}-{name}", std::process::id()))
}

fn out_dir(name: &str) -> PathBuf {
    let d = out_dir_path(name);
    let _ = std::fs::remove_dir_all(&d);
    d
}

fn run_args(world: &str, strategy: &str, localization: &str, out: &Path) -> Vec<String> {
    ["run", "--world", world, "--strategy", strategy, "--localization", localization, "--quiet", "--out"]
        .iter()
        .map(|s| s.to_string())
        .chain([out.display().to_string()])
        .collect()
}

fn summary(out: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap()
}

fn run_in_process(world: &str, strategy: &str, localization: &str, name: &str, extra: &[&str]) -> Value {
    let out = out_dir(name);
    let child = Command::new(EXPLORE)
        .args(run_args(world, strategy, localization, &out))
        .args(extra)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let o = wait_bounded(child, Duration::from_secs(300));
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    summary(&out)
}

/// A deployed trial's launcher (`explore run --deploy processes`), its stderr read as it comes.
struct Launcher {
    child: Child,
    stderr: std::thread::JoinHandle<Vec<u8>>,
}

impl Launcher {
    fn id(&self) -> u32 {
        self.child.id()
    }

    /// SIGKILL, and reaped.
    fn kill(&mut self) {
        self.child.kill().unwrap();
        self.child.wait().unwrap();
    }

    /// [`wait_bounded`], with the whole of its stderr.
    fn wait_bounded(self, limit: Duration) -> Output {
        let mut o = wait_bounded(self.child, limit);
        o.stderr = self.stderr.join().unwrap_or_default();
        o
    }
}

/// Starts the trial deployed as processes on a router at a loopback port the system picks;
/// returns its launcher and the endpoint it reports (once it is listening there).
fn spawn_deployed(
    world: &str,
    strategy: &str,
    localization: &str,
    out: &Path,
    extra: &[&str],
) -> (Launcher, String) {
    let stall_timeout: &[&str] =
        if extra.contains(&"--stall-timeout-s") { &[] } else { &["--stall-timeout-s", "20"] };
    let router: &[&str] = if extra.contains(&"--listen") || extra.contains(&"--connect") {
        &[]
    } else {
        &["--listen", "tcp/127.0.0.1:0"]
    };
    let mut child = Command::new(EXPLORE)
        .args(run_args(world, strategy, localization, out))
        .args(["--deploy", "processes"])
        .args(router)
        .args(stall_timeout)
        .args(extra)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let pipe = child.stderr.take().expect("piped stderr");
    let (lines, rx) = std::sync::mpsc::channel();
    let stderr = std::thread::spawn(move || {
        let mut all = Vec::new();
        for line in std::io::BufReader::new(pipe).lines().map_while(Result::ok) {
            all.extend_from_slice(line.as_bytes());
            all.push(b'\n');
            let _ = lines.send(line);
        }
        all
    });
    let deadline = Instant::now() + Duration::from_secs(60);
    let endpoint = loop {
        let left = deadline.saturating_duration_since(Instant::now());
        let line = rx.recv_timeout(left).expect("the launcher reports its endpoint within 60 s");
        if line.contains("nodes connect to") {
            break loopback_endpoint_in(&line);
        }
    };
    (Launcher { child, stderr }, endpoint)
}

fn assert_same_result(a: &Value, b: &Value, what: &str) {
    for key in [
        "trajectory_sha256",
        "run_digest",
        "path_length_m",
        "goals",
        "ticks",
        "termination",
        "plans",
        "coverage",
    ] {
        assert_eq!(a[key], b[key], "{what}: {key} differs");
    }
}

/// The trial run in-process and as processes, with `extra` flags for both, gives the same result.
fn deployed_matches_in_process(world: &str, strategy: &str, localization: &str, extra: &[&str]) {
    let name = format!("{world}-{strategy}-{localization}");
    let reference = run_in_process(world, strategy, localization, &format!("{name}-inproc"), extra);
    let out = out_dir(&format!("{name}-proc"));
    let (child, _) = spawn_deployed(world, strategy, localization, &out, extra);
    let o = child.wait_bounded(Duration::from_secs(600));
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_same_result(&reference, &summary(&out), &name);
    let goals = |dir: &str| std::fs::read_to_string(out_dir_path(dir).join("goals.csv")).unwrap();
    assert_eq!(goals(&format!("{name}-inproc")), goals(&format!("{name}-proc")), "{name}: goals.csv differs");
    let deploy: Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("deploy.json")).unwrap()).unwrap();
    for node in ["sensor", "drive", "slam", "explorer"] {
        assert!(deploy["nodes"][node].is_object(), "no report from {node}");
        // The launcher's own loopback router: the nodes it starts link to each other directly.
        assert_eq!(deploy["nodes"][node]["peer_links"], 3, "{node} is not linked to the other three nodes");
    }
    // Every tick but the last has a scan → command latency; the ticks with a new goal (one per
    // line of goals.csv after its header) are left out of the no-plan figure.
    let ticks = deploy["ticks"].as_u64().unwrap();
    let all = deploy["scan_to_cmd_latency"]["count"].as_u64().unwrap();
    let no_plan = deploy["scan_to_cmd_latency_no_plan"]["count"].as_u64().unwrap();
    let plans_with_goal = goals(&format!("{name}-proc")).lines().count() as u64 - 1;
    assert!(all + 1 >= ticks && all <= ticks, "{all} latencies for {ticks} ticks");
    let planned = all - no_plan;
    assert!(
        planned <= plans_with_goal && planned + (ticks - all) >= plans_with_goal && plans_with_goal > 1,
        "{name}: {planned} of {all} latencies on plan ticks, {plans_with_goal} goals"
    );
    for f in ["trajectory.csv", "goals.csv", "map.png", "trajectory_tum.txt", "groundtruth_tum.txt"] {
        assert!(out.join(f).is_file(), "{f} missing");
    }
}

#[test]
fn processes_match_in_process_on_cave_closest_rr_truth() {
    deployed_matches_in_process("cave", "closest-rr", "truth", &[]);
}

#[test]
fn processes_match_in_process_on_cave_closest_rr_slam() {
    deployed_matches_in_process("cave", "closest-rr", "slam", &[]);
}

/// A world where the SLAM back end closes a loop and rebases past insertions: every replica (the
/// explorer's, the launcher's) follows the rebase through the message stream, so both runtimes
/// still give the same trajectory, and the launcher's replica of the final map equals the
/// localization node's map of the in-process run cell for cell (`map.pgm`). (`gen:loop:2`, used
/// before, closes its loops without moving anything since the heading reference, and
/// `gen:office:1` since sparse registrations are accepted, and `gen:office:2` since each face of a
/// thin wall is a line: every closure agrees with the estimate already, and `gen:office:5` since
/// the map's anchors are averaged, which left it one closure and no rebase. `gen:office:7`, seed
/// 1: 5 closures accepted, 771 insertions rebased.)
#[test]
fn processes_match_in_process_on_a_world_with_loop_closures() {
    let world = "gen:office:7";
    deployed_matches_in_process(world, "closest-rr", "slam", &[]);
    let name = format!("{world}-closest-rr-slam");
    let reference = summary(&out_dir_path(&format!("{name}-inproc")));
    assert!(
        reference["loop_closure"]["accepted"].as_u64() > Some(0),
        "no closure: {}",
        reference["loop_closure"]
    );
    assert!(
        reference["loop_closure"]["rebased_insertions"].as_u64() > Some(0),
        "no rebase: {}",
        reference["loop_closure"]
    );
    let pgm = |dir: String| std::fs::read(out_dir_path(&dir).join("map.pgm")).expect("map.pgm");
    assert!(pgm(format!("{name}-inproc")) == pgm(format!("{name}-proc")), "the final maps differ");
}

/// The other four strategies, each for its first 40 s of sim time (closest-rr runs whole above):
/// their decisions (the random draw, the decision-theoretic samples, the segmentation) and the
/// SLAM under them give the same trajectory in both runtimes.
#[test]
fn processes_match_in_process_for_all_five_strategies() {
    for strategy in ["random", "closest", "closest-rr-seg", "dt"] {
        deployed_matches_in_process("cave", strategy, "slam", &["--sim-time-cap-s", "40"]);
    }
}

/// Pids whose parent is `pid`.
fn children_of(pid: u32) -> Vec<u32> {
    let mut out = Vec::new();
    for entry in std::fs::read_dir("/proc").unwrap().flatten() {
        let Ok(child) = entry.file_name().to_string_lossy().parse::<u32>() else { continue };
        let Ok(stat) = std::fs::read_to_string(entry.path().join("stat")) else { continue };
        let Some(rest) = stat.rsplit_once(')').map(|(_, r)| r) else { continue };
        let fields: Vec<&str> = rest.split_whitespace().collect();
        if fields.get(1).and_then(|p| p.parse::<u32>().ok()) == Some(pid) {
            out.push(child);
        }
    }
    out
}

fn is_alive(pid: u32) -> bool {
    std::fs::read_to_string(format!("/proc/{pid}/stat"))
        .map(|s| s.rsplit_once(')').is_some_and(|(_, r)| !r.trim_start().starts_with('Z')))
        .unwrap_or(false)
}

fn cmdline(pid: u32) -> String {
    std::fs::read_to_string(format!("/proc/{pid}/cmdline")).unwrap_or_default().replace('\0', " ")
}

/// The launcher's four node processes, once they are all up.
fn node_pids(launcher: u32) -> Vec<(u32, String)> {
    let t0 = Instant::now();
    loop {
        let kids: Vec<(u32, String)> = children_of(launcher).into_iter().map(|p| (p, cmdline(p))).collect();
        if kids.len() == 4 {
            return kids;
        }
        assert!(t0.elapsed() < Duration::from_secs(20), "node processes did not start: {kids:?}");
        std::thread::sleep(Duration::from_millis(50));
    }
}

fn wait_gone(pids: &[u32], limit: Duration) {
    let t0 = Instant::now();
    while pids.iter().any(|p| is_alive(*p)) {
        assert!(
            t0.elapsed() < limit,
            "orphans left: {:?}",
            pids.iter().filter(|p| is_alive(**p)).collect::<Vec<_>>()
        );
        std::thread::sleep(Duration::from_millis(50));
    }
}

#[test]
fn killing_a_node_ends_the_trial_with_its_name_and_leaves_no_process() {
    let out = out_dir("kill-node");
    let (child, endpoint) =
        spawn_deployed("hospital", "closest", "truth", &out, &["--trial", "kill-node", "--robot", "r1"]);
    let launcher = child.id();
    let nodes = node_pids(launcher);
    wait_until_stepping(&endpoint, "kill-node", "r1");
    let (slam, _) = nodes.iter().find(|(_, c)| c.contains("explore-slam")).expect("slam node").clone();
    signal(slam, Signal::KILL);
    let o = child.wait_bounded(Duration::from_secs(60));
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success(), "the trial should fail");
    // Noticed by the event (the node's exit or its liveliness token), not by the stall timeout.
    assert!(
        stderr.contains("error:")
            && (stderr.contains("node slam is gone") || stderr.contains("node slam exited")),
        "error must name the node and how it left: {stderr}"
    );
    assert!(!stderr.contains("stalled"), "noticed only by the stall timeout: {stderr}");
    wait_gone(&nodes.iter().map(|(p, _)| *p).collect::<Vec<_>>(), Duration::from_secs(5));
    assert_partial_outputs(&out, "slam");
}

/// A failed trial leaves what it had (issue 12): `summary.json` with termination `error` and the
/// error, naming `node`, as its detail, and the trajectory, TUM and map files of the ticks so far.
fn assert_partial_outputs(out: &Path, node: &str) {
    let s = summary(out);
    assert_eq!(s["termination"], "error", "{s}");
    let detail = s["termination_detail"].as_str().unwrap();
    assert!(detail.contains(node), "the detail names {node}: {detail}");
    let ticks = s["ticks"].as_u64().unwrap();
    assert!(ticks >= 5, "the ticks recorded before the failure: {ticks}");
    let rows = std::fs::read_to_string(out.join("trajectory_tum.txt")).unwrap();
    assert_eq!(rows.lines().filter(|l| !l.starts_with('#')).count() as u64, ticks, "one TUM row per tick");
    for f in ["trajectory.csv", "goals.csv", "map.png", "groundtruth_tum.txt"] {
        assert!(out.join(f).is_file(), "{f} missing");
    }
}

/// SIGKILLs a process when dropped, so that a failing test leaves no stopped process behind.
struct KillOnDrop(u32);

impl Drop for KillOnDrop {
    fn drop(&mut self) {
        // The test's own grandchild, or nothing once it is gone.
        signal(self.0, Signal::KILL);
    }
}

#[test]
fn a_hung_node_ends_the_trial_by_the_stall_timeout_naming_it_and_leaves_no_process() {
    // A stopped process keeps its sockets and its Zenoh session (until the 10 s lease runs out)
    // but answers nothing: only the stall timeout, shorter than the lease, can notice it.
    let out = out_dir("hang-node");
    let (child, endpoint) = spawn_deployed(
        "hospital",
        "closest",
        "truth",
        &out,
        &["--trial", "hang-node", "--robot", "r1", "--stall-timeout-s", "4"],
    );
    let nodes = node_pids(child.id());
    wait_until_stepping(&endpoint, "hang-node", "r1");
    let (slam, _) = nodes.iter().find(|(_, c)| c.contains("explore-slam")).expect("slam node").clone();
    let _cleanup = KillOnDrop(slam);
    signal(slam, Signal::STOP);
    let o = child.wait_bounded(Duration::from_secs(60));
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success(), "the trial should fail");
    assert!(
        stderr.contains("the chain stalled at tick") && stderr.contains("no output of node slam"),
        "error must name the stalled node: {stderr}"
    );
    // The launcher's SIGTERM cannot reach a stopped process; its SIGKILL must.
    wait_gone(&nodes.iter().map(|(p, _)| *p).collect::<Vec<_>>(), Duration::from_secs(10));
    assert_partial_outputs(&out, "slam");
}

#[test]
fn killing_the_launcher_leaves_no_orphans() {
    let out = out_dir("kill-launcher");
    let (mut child, endpoint) =
        spawn_deployed("hospital", "closest", "truth", &out, &["--trial", "kill-launcher", "--robot", "r1"]);
    let nodes = node_pids(child.id());
    wait_until_stepping(&endpoint, "kill-launcher", "r1");
    child.kill();
    wait_gone(&nodes.iter().map(|(p, _)| *p).collect::<Vec<_>>(), Duration::from_secs(5));
}

/// Sends `sig` to process `pid` (a child or grandchild of the test); an error (it is gone) is
/// ignored.
fn signal(pid: u32, sig: Signal) {
    if let Some(pid) = rustix::process::Pid::from_raw(pid as i32) {
        let _ = rustix::process::kill_process(pid, sig);
    }
}

fn runtime() -> tokio::runtime::Runtime {
    tokio::runtime::Builder::new_multi_thread().worker_threads(2).enable_all().build().unwrap()
}

async fn client(endpoint: &str) -> zenoh::Session {
    client_with(endpoint, None).await
}

/// [`client`], with a Zenoh configuration file (a secured router's client certificate).
async fn client_with(endpoint: &str, config_file: Option<&Path>) -> zenoh::Session {
    let options = SessionOptions {
        connect: vec![endpoint.to_string()],
        config_file: config_file.map(Path::to_path_buf),
        ..SessionOptions::default()
    };
    let t0 = Instant::now();
    loop {
        match open_session(&options).await {
            Ok(s) => return s,
            Err(e) => {
                assert!(t0.elapsed() < Duration::from_secs(20), "cannot connect: {e}");
                tokio::time::sleep(Duration::from_millis(100)).await;
            }
        }
    }
}

async fn fetch_spec(session: &zenoh::Session, keys: &TrialKeys) -> TrialSpec {
    tokio::time::timeout(
        Duration::from_secs(20),
        explore::transport::fetch_spec(session, keys, Duration::from_secs(20), Verify::Unchecked),
    )
    .await
    .expect("spec in time")
    .expect("spec")
}

/// Blocks until the deployed trial `trial`/`robot` behind `endpoint` has recorded tick 5: its
/// nodes are all up and stepping (an event, not a guess at how long starting takes).
fn wait_until_stepping(endpoint: &str, trial: &str, robot: &str) {
    wait_until_tick(endpoint, trial, robot, 5);
}

/// Blocks until the deployed trial `trial`/`robot` behind `endpoint` has recorded `tick`.
fn wait_until_tick(endpoint: &str, trial: &str, robot: &str, tick: u64) {
    let keys = TrialKeys::new(trial, robot).unwrap();
    runtime().block_on(async {
        let session = client(endpoint).await;
        let spec = fetch_spec(&session, &keys).await;
        wait_for_tick(&session, &keys, spec.run_id, tick).await;
        let _ = session.close().await;
    });
}

/// Waits until the trial has recorded `tick` (from its `status`). Payloads on the key that are not
/// this run's status (a test's own injections) are skipped.
async fn wait_for_tick(session: &zenoh::Session, keys: &TrialKeys, run_id: u64, tick: u64) {
    let sub = session.declare_subscriber(keys.channel(Channel::Status)).await.unwrap();
    tokio::time::timeout(Duration::from_secs(60), async {
        loop {
            let s = sub.recv_async().await.unwrap();
            let decoded = codec::decode::<explore::message::TrialStatus>(
                &s.payload().to_bytes(),
                Some(run_id),
                Verify::Unchecked,
            );
            if let Ok((_, status)) = decoded {
                assert_eq!(status.state, explore::message::TrialState::Running, "ended before tick {tick}");
                if status.tick >= tick {
                    return;
                }
            }
        }
    })
    .await
    .expect("the trial should progress")
}

/// A fresh key file for a test (`explore trial-key`), and the key it holds.
fn key_file(name: &str) -> (PathBuf, TrialKey) {
    let path = out_dir_path(&format!("{name}.key"));
    let _ = std::fs::remove_file(&path);
    let o = Command::new(EXPLORE).arg("trial-key").arg(&path).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let again = Command::new(EXPLORE).arg("trial-key").arg(&path).output().unwrap();
    assert!(!again.status.success(), "an existing key file is not overwritten");
    let key = TrialKey::read_file(&path).unwrap();
    (path, key)
}
