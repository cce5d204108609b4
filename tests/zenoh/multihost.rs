//! Several hosts on one machine: each host a network namespace with its own address on
//! 10.77.0.0/24, all joined through a bridge in a switch namespace, so nothing is added to the
//! machine's own network. A host's link is cut and restored on the switch side (`ip link set …
//! down|up`): its processes keep running and see their packets vanish, as on a real network.
//! Every process is a real binary started in its namespace with `ip netns exec`.
//!
//! Needs root and iproute2. Without them each test is skipped, saying why; under `CI=true` (CI
//! runs as root) a skip is a failure.

use crate::common::{by_index, results, scratch_dir};
use crate::workers::Proc;
use std::path::Path;
use std::process::Command;
use std::time::{Duration, Instant};

const EXE: &str = env!("CARGO_BIN_EXE_explore");
const LIMIT: Duration = Duration::from_secs(300);
/// The link lease every process of these tests uses: a cut link is noticed after about this long.
const LEASE_S: &str = "1";

fn ip(args: &[&str]) -> Result<(), String> {
    let o = Command::new("ip").args(args).output().map_err(|e| format!("ip: {e}"))?;
    if o.status.success() {
        Ok(())
    } else {
        Err(format!("ip {}: {}", args.join(" "), String::from_utf8_lossy(&o.stderr).trim()))
    }
}

/// Hosts joined by a switch; removed (namespaces, and with them their links) when dropped.
struct Net {
    switch: String,
    hosts: Vec<Host>,
}

struct Host {
    ns: String,
    /// The switch side of its link: set down to cut the host off.
    port: String,
    addr: String,
}

impl Net {
    /// `n` hosts, `10.77.0.1` … `10.77.0.n`; `tag` (a few letters) tells the tests' namespaces
    /// apart. `None` (with the reason printed) when namespaces cannot be made here, outside CI.
    fn new(tag: &str, n: usize) -> Option<Self> {
        let tag = format!("{tag}{}", std::process::id() % 1000);
        let switch = format!("explore-{tag}-sw");
        let names: Vec<String> = (0..n).map(|i| format!("explore-{tag}-h{i}")).collect();
        for stale in names.iter().chain([&switch]) {
            let _ = ip(&["netns", "del", stale]);
        }
        let mut net = Net { switch: switch.clone(), hosts: Vec::new() };
        let made = (|| {
            ip(&["netns", "add", &switch])?;
            ip(&["-n", &switch, "link", "add", "br0", "type", "bridge"])?;
            ip(&["-n", &switch, "link", "set", "br0", "up"])?;
            for (i, ns) in names.iter().enumerate() {
                ip(&["netns", "add", ns])?;
                let (inside, port) = (format!("e{tag}{i}h"), format!("e{tag}{i}s"));
                ip(&["link", "add", &inside, "type", "veth", "peer", "name", &port])?;
                ip(&["link", "set", &inside, "netns", ns])?;
                ip(&["link", "set", &port, "netns", &switch])?;
                ip(&["-n", &switch, "link", "set", &port, "master", "br0"])?;
                ip(&["-n", &switch, "link", "set", &port, "up"])?;
                let addr = format!("10.77.0.{}", i + 1);
                ip(&["-n", ns, "addr", "add", &format!("{addr}/24"), "dev", &inside])?;
                ip(&["-n", ns, "link", "set", &inside, "up"])?;
                ip(&["-n", ns, "link", "set", "lo", "up"])?;
                net.hosts.push(Host { ns: ns.clone(), port, addr });
            }
            Ok::<_, String>(())
        })();
        match made {
            Ok(()) => Some(net),
            Err(e) if std::env::var("CI").as_deref() == Ok("true") => {
                panic!("network namespaces are needed under CI=true: {e}")
            }
            Err(e) => {
                eprintln!("skipped: cannot make network namespaces here ({e}); run as root with iproute2");
                None
            }
        }
    }

    fn addr(&self, host: usize) -> &str {
        &self.hosts[host].addr
    }

    fn cut(&self, host: usize) {
        ip(&["-n", &self.switch, "link", "set", &self.hosts[host].port, "down"]).unwrap();
    }

    fn restore(&self, host: usize) {
        ip(&["-n", &self.switch, "link", "set", &self.hosts[host].port, "up"]).unwrap();
    }

    /// `program` (a binary of this package) with `args` on `host`.
    fn spawn(&self, host: usize, name: &str, program: &str, args: &[&str], env: &[(&str, &str)]) -> Proc {
        let mut cmd = Command::new("ip");
        cmd.args(["netns", "exec", &self.hosts[host].ns, program]);
        Proc::spawn_command(name, cmd, args, env)
    }

    /// Whether any process still runs in a namespace of this net.
    fn processes_left(&self) -> Vec<String> {
        let mut left = Vec::new();
        for h in self.hosts.iter().map(|h| &h.ns).chain([&self.switch]) {
            let o = Command::new("ip").args(["netns", "pids", h]).output().unwrap();
            left.extend(String::from_utf8_lossy(&o.stdout).split_whitespace().map(|p| format!("{h}: {p}")));
        }
        left
    }
}

impl Drop for Net {
    fn drop(&mut self) {
        for h in &self.hosts {
            let _ = ip(&["netns", "del", &h.ns]);
        }
        let _ = ip(&["netns", "del", &self.switch]);
    }
}

/// `2 × runs` short trials (cave, closest and random, 20 s of sim time each).
fn experiment(dir: &Path, name: &str, runs: usize) -> String {
    let path = dir.join(format!("{name}.toml"));
    let body = format!(
        "name = \"{name}\"\nworlds = [\"cave\"]\nstrategies = [\"closest\", \"random\"]\nruns = {runs}\ntime_limit_s = 120.0\nmax_attempts = 3\n[config.trial]\nsim_time_cap_s = 20.0\n"
    );
    std::fs::write(&path, body).unwrap();
    path.display().to_string()
}

/// `EXPLORE_TRIAL_FAULT` making the first attempt of each of trials `0..n` wait 6 s.
fn all_slow(n: usize) -> String {
    (0..n).map(|i| format!("slow:{i}")).collect::<Vec<_>>().join(",")
}

/// The results of the experiment run on this host alone, by index (`n` trials).
fn local_results(file: &str, dir: &Path, n: usize) -> std::collections::BTreeMap<u64, (String, String)> {
    let local = dir.join("local");
    let mut p = Proc::spawn(
        "local supervisor",
        &["experiment", file, "--workers", "2", "--quiet", "--out", local.to_str().unwrap()],
        &[],
    );
    assert!(p.wait(LIMIT), "{}", p.log());
    let m = by_index(&results(&local));
    assert_eq!(m.len(), n);
    m
}

fn supervisor(net: &Net, file: &str, out: &Path, extra: &[&str]) -> Proc {
    let listen = format!("tcp/{}:7447", net.addr(0));
    let mut args = vec!["experiment", file, "--workers", "0", "--quiet", "--link-lease-s", LEASE_S];
    args.extend(["--listen", &listen, "--out", out.to_str().unwrap()]);
    args.extend_from_slice(extra);
    let mut sup = net.spawn(0, "supervisor", EXE, &args, &[]);
    sup.wait_line("serving remote workers", Duration::from_secs(60));
    sup
}

fn worker(net: &Net, host: usize, dir: &Path, env: &[(&str, &str)]) -> Proc {
    let name = format!("w{host}");
    let connect = format!("tcp/{}:7447", net.addr(0));
    let out = dir.join(&name);
    let args = [
        "worker",
        "--connect",
        &connect,
        "--slots",
        "1",
        "--id",
        &name,
        "--patience-s",
        "60",
        "--link-lease-s",
        LEASE_S,
        "--out",
        out.to_str().unwrap(),
    ];
    net.spawn(host, &name, EXE, &args, env)
}

/// The trial index of a worker's "trial N (…" line.
fn trial_of(line: &str) -> u64 {
    let rest = line.split("trial ").nth(1).unwrap_or_else(|| panic!("no trial in {line:?}"));
    rest.split(|c: char| !c.is_ascii_digit()).next().unwrap().parse().unwrap()
}

/// A supervisor and two workers on three hosts, eight trials whose first attempts wait 6 s.
/// Worker 1's link is cut while its first trial runs: the supervisor notices within the link
/// lease and hands the trial to worker 2. The link restored, worker 1 goes on: it runs more
/// trials, and ends when the experiment is done. Every trial is recorded once, with the local
/// run's results.
#[test]
fn a_worker_cut_off_mid_trial_has_its_trial_re_leased_and_goes_on_once_restored() {
    let Some(net) = Net::new("cut", 3) else { return };
    let dir = scratch_dir("multihost", "cut");
    let file = experiment(&dir, "cut", 4);
    let expected = local_results(&file, &dir, 8);
    let out = dir.join("remote");
    let mut sup = supervisor(&net, &file, &out, &[]);
    let slow = all_slow(8);
    let slow = [("EXPLORE_TRIAL_FAULT", slow.as_str())];
    let mut w1 = worker(&net, 1, &dir, &slow);
    let first = trial_of(&w1.wait_line("trial ", Duration::from_secs(60)));
    let mut w2 = worker(&net, 2, &dir, &slow);
    net.cut(1);
    let cut_at = Instant::now();
    sup.wait_line("was lost", Duration::from_secs(30));
    let noticed = cut_at.elapsed();
    w2.wait_line(&format!("trial {first} ("), Duration::from_secs(60));
    let re_leased = cut_at.elapsed();
    net.restore(1);
    assert!(sup.wait(LIMIT), "supervisor failed:\n{}", sup.log());
    assert!(w1.wait(Duration::from_secs(120)), "w1 after the link came back:\n{}", w1.log());
    assert!(w2.wait(Duration::from_secs(60)), "w2:\n{}", w2.log());
    let log1 = w1.log();
    assert!(log1.contains("the experiment is done"), "w1 learnt the end: {log1}");
    let after_restore = log1.matches("result accepted").count();
    assert!(after_restore >= 1, "w1 ran trials again once its link was back: {log1}");
    assert_eq!(by_index(&results(&out)), expected, "every trial once, the local run's results");
    eprintln!("cut noticed after {noticed:?}, trial {first} re-leased after {re_leased:?}");
    assert!(noticed < Duration::from_secs(10), "a 1 s lease notices a cut link in {noticed:?}");
    assert!(net.processes_left().is_empty(), "{:?}", net.processes_left());
    let _ = std::fs::remove_dir_all(&dir);
}

/// The supervisor's host loses its supervisor to SIGKILL after the first result; started again
/// with `--resume` on the same address, it completes the experiment with the workers that
/// waited: every trial once, the local run's results.
#[test]
fn a_supervisor_killed_and_resumed_on_its_host_completes_every_trial_once() {
    let Some(net) = Net::new("kil", 3) else { return };
    let dir = scratch_dir("multihost", "kill");
    let file = experiment(&dir, "kill", 2);
    let expected = local_results(&file, &dir, 4);
    let out = dir.join("remote");
    let mut sup = supervisor(&net, &file, &out, &[]);
    let slow = [("EXPLORE_TRIAL_FAULT", "slow:2,slow:3")];
    let (mut w1, mut w2) = (worker(&net, 1, &dir, &slow), worker(&net, 2, &dir, &slow));
    let results_file = out.join("results.jsonl");
    let start = Instant::now();
    while std::fs::read_to_string(&results_file).map_or(true, |t| t.lines().count() < 1) {
        assert!(start.elapsed() < LIMIT, "no result within {LIMIT:?}:\n{}", sup.log());
        std::thread::sleep(Duration::from_millis(20));
    }
    sup.kill();
    let mut again = supervisor(&net, &file, &out, &["--resume"]);
    assert!(again.wait(LIMIT), "the resumed supervisor:\n{}", again.log());
    assert!(w1.wait(Duration::from_secs(90)), "w1:\n{}", w1.log());
    assert!(w2.wait(Duration::from_secs(90)), "w2:\n{}", w2.log());
    assert_eq!(by_index(&results(&out)), expected, "every trial once, the local run's results");
    assert!(net.processes_left().is_empty(), "{:?}", net.processes_left());
    let _ = std::fs::remove_dir_all(&dir);
}

/// One trial's nodes on two hosts: the launcher with the sensor and the drive on host 0, the slam
/// and explorer nodes on host 1. Host 1 cut off mid-trial, the launcher ends within the link
/// lease and about two seconds with an error naming a node of host 1, writes what it had, and every process
/// on both hosts exits.
#[test]
fn a_trial_split_over_two_hosts_ends_with_a_named_error_when_one_is_cut_off() {
    let Some(net) = Net::new("spl", 2) else { return };
    let dir = scratch_dir("multihost", "split");
    let key = dir.join("trial.key");
    let o = Command::new(EXE).arg("trial-key").arg(&key).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let key = key.to_str().unwrap();
    let out = dir.join("out");
    let endpoint = format!("tcp/{}:7447", net.addr(0));
    let launcher_args = [
        "run",
        "--world",
        "hospital",
        "--strategy",
        "closest",
        "--localization",
        "truth",
        "--deploy",
        "processes",
        "--listen",
        &endpoint,
        "--external-nodes",
        "--trial",
        "split",
        "--trial-key-file",
        key,
        "--link-lease-s",
        LEASE_S,
        "--stall-timeout-s",
        "60",
        "--out",
        out.to_str().unwrap(),
    ];
    let mut launcher = net.spawn(0, "launcher", EXE, &launcher_args, &[]);
    launcher.wait_line("nodes connect to", Duration::from_secs(60));
    let node_args =
        ["--trial", "split", "--connect", &endpoint, "--trial-key-file", key, "--link-lease-s", LEASE_S];
    let mut nodes: Vec<Proc> = [
        (0, "sensor", env!("CARGO_BIN_EXE_explore-sensor")),
        (0, "drive", env!("CARGO_BIN_EXE_explore-drive")),
        (1, "slam", env!("CARGO_BIN_EXE_explore-slam")),
        (1, "explorer", env!("CARGO_BIN_EXE_explore-explorer")),
    ]
    .into_iter()
    .map(|(host, name, exe)| net.spawn(host, name, exe, &node_args, &[]))
    .collect();
    launcher.wait_line("tick ", Duration::from_secs(60));
    net.cut(1);
    let cut_at = Instant::now();
    assert!(!launcher.wait(Duration::from_secs(30)), "the trial cannot finish with host 1 cut off");
    let ended = cut_at.elapsed();
    let log = launcher.log();
    let error = log.lines().find(|l| l.starts_with("error:")).unwrap_or_else(|| panic!("{log}"));
    assert!(
        error.contains("node slam") || error.contains("node explorer"),
        "names a node of host 1: {error}"
    );
    // Documented: the lease and about 2 s (3.2 s measured at a 1 s lease); slack for a loaded CI.
    assert!(ended < Duration::from_secs(1 + 8), "ended {ended:?} after the cut: {log}");
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).expect("partial summary"))
            .unwrap();
    assert_eq!(summary["termination"], "error", "{summary}");
    for n in &mut nodes {
        let name = n.name().to_string();
        assert!(!n.wait(Duration::from_secs(30)), "{name} ends with an error, not as if the trial finished");
    }
    assert!(net.processes_left().is_empty(), "{:?}", net.processes_left());
    eprintln!("host 1 cut off: the launcher ended {ended:?} later with: {error}");
    let _ = std::fs::remove_dir_all(&dir);
}
