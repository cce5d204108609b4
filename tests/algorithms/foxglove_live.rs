//! The live view of an in-process trial (`FoxgloveLive`, `explore run --foxglove`), read by a
//! Foxglove WebSocket client over loopback, the server on port 0. The library's tests subscribe
//! before the first tick (and check it server-side), so what the client gets does not depend on
//! timing; the binary's test reads the address from its stderr and subscribes while it runs.

use crate::common::{EXPLORE, explore, scratch_dir, wait_bounded};
use crate::foxglove_client::{Event, FoxgloveClient};
use explore::config::TrialConfig;
use explore::recording::{FoxgloveLive, ViewTopic};
use explore::runtime::{
    ObserverFanOut, SimPace, TickMessages, TickObserver, TrialResult, TrialSetup, run_trial,
    run_trial_observed,
};
use std::collections::BTreeMap;
use std::io::BufRead;
use std::net::SocketAddr;
use std::path::Path;
use std::process::{Command, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

/// The topics' prefix of `explore run`'s trial (and `cave-test` in the library's).
const PREFIX: &str = "/explore/cave-closest-seed1/robot1";
/// The bound on any one phase of a test: starting, connecting, receiving, ending.
const PATIENCE: Duration = Duration::from_secs(60);

/// The same trial in the library: the cave's first 30 s with the true pose.
fn short_cave() -> (TrialConfig, TrialSetup) {
    crate::common::short_cave("truth", None)
}

type Received = BTreeMap<String, Vec<(u64, serde_json::Value)>>;

/// Reads message data into `received` (by the topic `topics[subscription]`) until `until` holds
/// or the server closes; false if it closed first.
fn read_until(
    client: &mut FoxgloveClient,
    topics: &[&str],
    received: &mut Received,
    deadline: Instant,
    until: impl Fn(&Received) -> bool,
) -> bool {
    while !until(received) {
        match client.next(deadline).expect("reads") {
            Some(Event::Data(m)) => {
                let topic = topics[m.subscription as usize].to_string();
                let v = serde_json::from_slice(&m.payload).expect("JSON payloads");
                received.entry(topic).or_default().push((m.log_time_ns, v));
            }
            Some(Event::Json(_)) => {}
            Some(Event::Closed) => return false,
            None => panic!("nothing more within {PATIENCE:?}; got {:?}", received.keys()),
        }
    }
    true
}

/// Serves the short cave trial (at `pace`, or unpaced) with a client subscribed to `topics`
/// (every topic if empty) before its first tick; reads what it gets until the last tick's
/// status, or the close.
fn watch_library_trial(topics: &[ViewTopic], pace: Option<f64>) -> (TrialResult, Received) {
    let (config, setup) = short_cave();
    let mut live = FoxgloveLive::start("127.0.0.1:0", "cave-test", "robot1", config.dt_s).expect("serves");
    let deadline = Instant::now() + PATIENCE;
    let mut client = FoxgloveClient::connect(live.address(), deadline).expect("connects");
    let prefix = "/explore/cave-test/robot1";
    let wanted: Vec<ViewTopic> = if topics.is_empty() { ViewTopic::ALL.to_vec() } else { topics.to_vec() };
    let names: Vec<String> = wanted
        .iter()
        .map(|t| match t {
            ViewTopic::Tf => "/tf".to_string(),
            other => format!("{prefix}/{}", format!("{other:?}").to_lowercase()),
        })
        .collect();
    let names: Vec<&str> = names.iter().map(String::as_str).collect();
    client.wait_for(&names, deadline).expect("advertised");
    client.subscribe(&names).expect("subscribed");
    while !wanted.iter().all(|t| live.watched(*t)) {
        assert!(Instant::now() < deadline, "the server never saw the subscriptions");
        std::thread::sleep(Duration::from_millis(5));
    }
    let trial = std::thread::spawn(move || {
        let pace = pace.map(|factor| SimPace::new(factor).expect("a pace"));
        let mut hold = |t: &TickMessages<'_>| {
            if let Some(p) = &pace {
                p.hold(t.status.sim_time_s);
            }
        };
        let mut observers = ObserverFanOut::new([&mut hold as &mut dyn TickObserver, &mut live]);
        let result = run_trial_observed(&config, &setup, &mut observers);
        drop(observers);
        (result, live)
    });
    let status = format!("{prefix}/status");
    let mut received = Received::new();
    let last_tick =
        |r: &Received| r.get(&status).and_then(|s| s.last()).is_some_and(|(_, v)| v["state"] != "running");
    let complete = read_until(&mut client, &names, &mut received, deadline, last_tick);
    let (result, live) = trial.join().expect("the trial ends");
    let served = live.finish();
    assert!(served.messages > 0 && served.encode_errors == 0, "{served:?}");
    if complete {
        assert!(!read_until(&mut client, &names, &mut received, deadline, |_| false), "closed at the end");
    }
    (result, received)
}

#[test]
fn a_client_subscribed_before_the_first_tick_gets_every_scan_status_and_map() {
    let (result, received) = watch_library_trial(&[ViewTopic::Scan, ViewTopic::Map, ViewTopic::Status], None);
    let prefix = "/explore/cave-test/robot1";
    let ticks = result.summary.ticks;
    assert_eq!(ticks, 301);
    // 903 messages, within the server's backlog of 1024 per client: none dropped.
    let scans = &received[&format!("{prefix}/scan")];
    assert_eq!(scans.len() as u64, ticks, "a scan per tick");
    for (i, (time, s)) in scans.iter().enumerate() {
        assert_eq!(s["ranges"].as_array().map(Vec::len), Some(181), "{s}");
        let stamp = s["timestamp"]["sec"].as_u64().expect("sec") * 1_000_000_000
            + s["timestamp"]["nsec"].as_u64().expect("nsec");
        assert_eq!((*time, stamp), (i as u64 * 100_000_000, *time), "log time = the tick's sim time");
    }
    // Every 5 s of sim time (ticks 0, 50, ..., 300): 7 grids, as in a recording.
    let maps = &received[&format!("{prefix}/map")];
    assert_eq!(maps.len(), 7);
    for (_, g) in maps {
        assert!(g["column_count"].as_u64().expect("columns") > 0 && g["frame_id"] == "map", "{g}");
    }
    let statuses = &received[&format!("{prefix}/status")];
    assert_eq!(statuses.len() as u64, ticks);
    let (_, last) = statuses.last().expect("statuses");
    assert_eq!(
        (last["tick"].as_u64(), &last["state"]["finished"]),
        (Some(300), &serde_json::json!("time_cap"))
    );
    assert_eq!(last["coverage"].as_f64(), Some(result.summary.coverage), "{last}");
}

#[test]
fn a_client_subscribed_to_everything_changes_nothing_in_the_trial() {
    let (config, setup) = short_cave();
    let plain = run_trial(&config, &setup, |_| {});
    // Unwatched: nothing is even encoded.
    let mut unwatched =
        FoxgloveLive::start("127.0.0.1:0", "cave-test", "robot1", config.dt_s).expect("serves");
    let alone = run_trial_observed(&config, &setup, &mut unwatched);
    assert_eq!(unwatched.finish().messages, 0);
    // Paced at 20x (1.5 s): 8 topics of 301 ticks would outrun the server's backlog of 1024
    // messages per client if unpaced, and the oldest (the first goal) be dropped.
    let (watched, received) = watch_library_trial(&[], Some(20.0));
    for r in [&alone, &watched] {
        assert_eq!(r.summary.trajectory_sha256, plain.summary.trajectory_sha256, "the same trajectory");
        assert_eq!(r.summary.coverage, plain.summary.coverage);
    }
    for suffix in ["scan", "pose", "truth", "map", "status", "goal", "path"] {
        let topic = format!("/explore/cave-test/robot1/{suffix}");
        assert!(received.get(&topic).is_some_and(|m| !m.is_empty()), "{topic}: {:?}", received.keys());
    }
    let tf = &received["/tf"];
    assert!(tf.iter().all(|(_, v)| v["transforms"].as_array().map(Vec::len) == Some(3)), "three transforms");
}

/// The same trial on the command line.
fn trial_args(out: &Path) -> Vec<String> {
    ["run", "--world", "cave", "--localization", "truth", "--sim-time-cap-s", "30", "--quiet", "--out"]
        .into_iter()
        .map(String::from)
        .chain([out.to_str().expect("utf-8").to_string()])
        .collect()
}

fn trajectory_sha(stdout: &str) -> String {
    let line = stdout.lines().find(|l| l.starts_with("trajectory sha")).unwrap_or_else(|| panic!("{stdout}"));
    line.split_whitespace().last().expect("a hash").to_string()
}

#[test]
fn explore_run_serves_its_trial_live_on_the_port_it_says_and_runs_the_same_trial() {
    let dir = scratch_dir("foxglove", "cli");
    let (ok, plain, stderr) =
        explore(&trial_args(&dir.join("plain")).iter().map(String::as_str).collect::<Vec<_>>());
    assert!(ok, "{stderr}");
    // At 5x real time the 30 s trial lasts 6 s: the client subscribes while it runs.
    let mut args = trial_args(&dir.join("live"));
    args.extend(["--pace", "5", "--foxglove", "127.0.0.1:0"].map(String::from));
    let mut child = Command::new(EXPLORE)
        .args(&args)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("explore starts");
    let (tx, lines) = mpsc::channel();
    let stderr = child.stderr.take().expect("piped");
    let reader = std::thread::spawn(move || {
        let mut all = String::new();
        for line in std::io::BufReader::new(stderr).lines().map_while(Result::ok) {
            let _ = tx.send(line.clone());
            all.push_str(&line);
            all.push('\n');
        }
        all
    });
    let address: SocketAddr = loop {
        let line = lines.recv_timeout(PATIENCE).expect("explore says where it serves");
        if let Some(url) = line.strip_prefix("foxglove: serving ws://") {
            break url.parse().expect("an address");
        }
    };
    assert_ne!(address.port(), 0, "the port the system chose");
    let deadline = Instant::now() + PATIENCE;
    let mut client = FoxgloveClient::connect(address, deadline).expect("connects");
    assert_eq!(client.server_info["name"], "explore", "{}", client.server_info);
    let (scan, map) = (format!("{PREFIX}/scan"), format!("{PREFIX}/map"));
    let topics = [scan.as_str(), map.as_str()];
    client.wait_for(&topics, deadline).expect("advertised");
    assert_eq!(client.channels[&scan].schema_name, "foxglove.LaserScan");
    assert_eq!(
        (client.channels[&map].schema_name.as_str(), client.channels[&map].encoding.as_str()),
        ("foxglove.Grid", "json")
    );
    client.subscribe(&topics).expect("subscribed");
    let mut received = Received::new();
    // A map as soon as the server sees the subscription, whatever the tick.
    let both = |r: &Received| topics.iter().all(|t| r.get(*t).is_some_and(|m| !m.is_empty()));
    assert!(
        read_until(&mut client, &topics, &mut received, deadline, both),
        "closed first: {:?}",
        received.keys()
    );
    let (time, s) = &received[&scan][0];
    assert_eq!(s["ranges"].as_array().map(Vec::len), Some(181), "{s}");
    assert!(*time <= 30_000_000_000, "sim time, not the wall clock: {time}");
    let (_, g) = &received[&map][0];
    assert!(g["column_count"].as_u64().expect("columns") > 0, "{g}");
    // The server closes the connection when the trial ends.
    assert!(!read_until(&mut client, &topics, &mut received, deadline, |_| false));
    let out = wait_bounded(child, PATIENCE);
    let stderr = reader.join().expect("stderr read");
    assert!(out.status.success() && !stderr.contains("panicked"), "{stderr}");
    let live = String::from_utf8_lossy(&out.stdout);
    assert_eq!(trajectory_sha(&live), trajectory_sha(&plain), "a client changes nothing");
}

#[test]
fn bad_foxglove_flags_are_refused_naming_the_flag() {
    let dir = scratch_dir("foxglove", "refused");
    let out = dir.join("out");
    let base = trial_args(&out);
    let run = |extra: &[&str]| {
        let args: Vec<&str> = base.iter().map(String::as_str).chain(extra.iter().copied()).collect();
        explore(&args)
    };
    // Without a value, then with one: in-process only.
    for extra in [
        &["--foxglove", "--deploy", "processes"][..],
        &["--deploy", "processes", "--foxglove", "127.0.0.1:0"],
    ] {
        let (ok, _, stderr) = run(extra);
        assert!(!ok && stderr.contains("--foxglove") && stderr.contains("in-process"), "{stderr}");
    }
    // A bad address, and a port in use: one line naming the flag and the address.
    let taken = std::net::TcpListener::bind("127.0.0.1:0").expect("a free port");
    let in_use = taken.local_addr().expect("address").to_string();
    for address in ["no-such-address", "127.0.0.1:99999", in_use.as_str()] {
        let (ok, _, stderr) = run(&["--foxglove", address]);
        assert!(!ok && stderr.contains("--foxglove") && stderr.contains(address), "{stderr}");
        assert!(!stderr.contains("panicked") && stderr.trim().lines().count() == 1, "one line: {stderr}");
    }
    assert!(!out.exists(), "no trial ran");
}
