//! Helpers the integration tests share: the `explore` binary, fresh scratch directories, bounded
//! waits on child processes, and the processes still running. Each test binary uses a subset.
#![allow(dead_code, reason = "each test binary (algorithms, zenoh) uses a different subset")]

use std::collections::BTreeMap;
use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output};
use std::time::{Duration, Instant};

/// The `explore` binary Cargo built for these tests.
pub const EXPLORE: &str = env!("CARGO_BIN_EXE_explore");

/// A fresh, empty directory `explore-<group>-<name>-<pid>` under the system's temporary
/// directory: unique per test binary run (the pid) and per test (`group` and `name`).
pub fn scratch_dir(group: &str, name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("explore-{group}-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("the temporary directory is writable");
    dir
}

/// Runs `explore` with `args` to its end; returns (success, stdout, stderr).
pub fn explore(args: &[&str]) -> (bool, String, String) {
    let out = Command::new(EXPLORE).args(args).output().expect("binary runs");
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// Waits for `child` at most `limit`, reading its piped stdout and stderr meanwhile (a child
/// blocked on a full pipe would never exit); past the limit it is killed and the test fails,
/// showing its stderr.
pub fn wait_bounded(mut child: Child, limit: Duration) -> Output {
    let drain = |pipe: Option<Box<dyn Read + Send>>| {
        std::thread::spawn(move || {
            let mut buf = Vec::new();
            if let Some(mut p) = pipe {
                let _ = p.read_to_end(&mut buf);
            }
            buf
        })
    };
    let out = drain(child.stdout.take().map(|p| Box::new(p) as Box<dyn Read + Send>));
    let err = drain(child.stderr.take().map(|p| Box::new(p) as Box<dyn Read + Send>));
    let t0 = Instant::now();
    let mut status = None;
    while t0.elapsed() < limit {
        if let Some(s) = child.try_wait().expect("the child can be waited for") {
            status = Some(s);
            break;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    let timed_out = status.is_none();
    if timed_out {
        let _ = child.kill();
        status = Some(child.wait().expect("the killed child can be reaped"));
    }
    let o = Output {
        status: status.expect("set above"),
        stdout: out.join().expect("the stdout reader ends"),
        stderr: err.join().expect("the stderr reader ends"),
    };
    assert!(!timed_out, "still running after {limit:?}; stderr:\n{}", String::from_utf8_lossy(&o.stderr));
    o
}

/// Processes still running (not zombies) other than this one whose command line mentions
/// `needle`.
pub fn processes_mentioning(needle: &str) -> Vec<u32> {
    let mut found = Vec::new();
    let Ok(entries) = std::fs::read_dir("/proc") else { return found };
    for e in entries.flatten() {
        let Ok(pid) = e.file_name().to_string_lossy().parse::<u32>() else { continue };
        let Ok(cmdline) = std::fs::read(e.path().join("cmdline")) else { continue };
        if !cmdline.is_empty()
            && String::from_utf8_lossy(&cmdline).contains(needle)
            && pid != std::process::id()
        {
            found.push(pid);
        }
    }
    found
}

/// The result lines of a finished experiment in `dir` (every line complete JSON).
pub fn results(dir: &Path) -> Vec<serde_json::Value> {
    let text = std::fs::read_to_string(dir.join("results.jsonl")).unwrap_or_default();
    text.lines().map(|l| serde_json::from_str(l).expect("complete JSON lines")).collect()
}

/// index -> (status, trajectory sha256) of result lines, checking that each trial appears once.
pub fn by_index(lines: &[serde_json::Value]) -> BTreeMap<u64, (String, String)> {
    let mut m = BTreeMap::new();
    for l in lines {
        let i = l["index"].as_u64().expect("a result line has an index");
        let sha = l["summary"]["trajectory_sha256"].as_str().unwrap_or("").to_string();
        let status = l["status"].as_str().expect("a result line has a status").to_string();
        assert!(m.insert(i, (status, sha)).is_none(), "trial {i} twice");
    }
    m
}

/// A short cave trial: 30 s of sim time (301 ticks) from the cave's start pose, with
/// `localization` (`slam` or `truth`) and `seed` (the default seed without one).
pub fn short_cave(
    localization: &str,
    seed: Option<u64>,
) -> (explore::config::TrialConfig, explore::runtime::TrialSetup) {
    use explore::world::{FreeRule, resolve_world};
    let mut file = explore::config::TrialFile::default();
    file.trial.sim_time_cap_s = Some(30.0);
    file.trial.seed = seed;
    file.localization.mode = Some(localization.into());
    let config = explore::config::TrialConfig::resolve(&file).expect("config");
    let spec = resolve_world("cave", FreeRule::MapServer).expect("cave");
    let start = spec.start.expect("cave's start pose");
    let setup =
        explore::runtime::TrialSetup::new(std::sync::Arc::new(spec.world), start, &config).expect("setup");
    (config, setup)
}

/// The loopback endpoint a process's log line names (`tcp/127.0.0.1:PORT` or `quic/…`), with the
/// port the system picked for its `…/127.0.0.1:0` (never 0).
pub fn loopback_endpoint_in(line: &str) -> String {
    let endpoint = line
        .split(|c: char| c.is_whitespace() || c == ';' || c == ',')
        .find(|w| w.starts_with("tcp/127.0.0.1:") || w.starts_with("quic/127.0.0.1:"))
        .unwrap_or_else(|| panic!("no endpoint in {line:?}"));
    assert!(!endpoint.ends_with(":0"), "the bound port: {line}");
    endpoint.to_string()
}
