//! `explore monitor` (`run_monitor`): in-process trials that publish (`TrialPublisher`, `explore
//! run --publish`) bridged to one Foxglove server, read by a Foxglove WebSocket client; the
//! trials appear and disappear, and run as they run unwatched. Loopback, each test its own port;
//! every wait bounded.
#![cfg(feature = "foxglove")]

use crate::common::{loopback_endpoint_in, wait_bounded};
use crate::foxglove_client::{Event, FoxgloveClient};
use explore::codec::TrialSpec;
use explore::config::TrialConfig;
use explore::message::Termination;
use explore::runtime::{
    ObserverFanOut, SimPace, TickMessages, TickObserver, TrialSetup, run_trial, run_trial_observed,
};
use explore::strategy::StrategyKind;
use explore::transport::{
    MonitorEvent, MonitorOptions, RouterEndpoint, SessionOptions, TrialPublisher, new_run_id, run_monitor,
};
use std::collections::BTreeMap;
use std::io::BufRead;
use std::process::{Command, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};
use tokio_util::sync::CancellationToken;

const EXPLORE: &str = env!("CARGO_BIN_EXE_explore");
/// The bound on any one phase: starting, bridging, receiving, ending.
const PATIENCE: Duration = Duration::from_secs(60);

/// The cave's first 30 s (301 ticks) with the true pose, seed `seed`.
fn short_cave(seed: u64) -> (TrialConfig, TrialSetup) {
    crate::common::short_cave("truth", Some(seed))
}

/// [`short_cave`] with `closest-rr-seg`, whose decisions carry segments.
fn short_segmented_cave(seed: u64) -> (TrialConfig, TrialSetup) {
    let (mut config, setup) = short_cave(seed);
    config.strategy = StrategyKind::ClosestRrSeg;
    config.explorer.strategy.kind = StrategyKind::ClosestRrSeg;
    (config, setup)
}

/// A monitor (`run_monitor`) on its own thread, connected to `endpoint`, serving Foxglove on a
/// free port: its thread, its events and its stop signal.
fn start_monitor(
    endpoint: &str,
    trials: &[&str],
    timeout: Duration,
    once: bool,
) -> (
    std::thread::JoinHandle<Result<explore::transport::MonitorSummary, explore::transport::MonitorError>>,
    mpsc::Receiver<MonitorEvent>,
    CancellationToken,
) {
    let options = MonitorOptions {
        session: SessionOptions { connect: vec![endpoint.to_string()], ..SessionOptions::default() },
        foxglove_address: "127.0.0.1:0".into(),
        trials: trials.iter().map(|t| t.to_string()).collect(),
        timeout: Some(timeout),
        stop_on_signal: false,
        once,
    };
    let stop = CancellationToken::new();
    let (events, events_rx) = mpsc::channel();
    let monitor_stop = stop.clone();
    let monitor = std::thread::spawn(move || {
        run_monitor(&options, &monitor_stop, |e| events.send(e.clone()).expect("the test listens"))
    });
    (monitor, events_rx, stop)
}

/// Runs a trial paced at `pace` with `publisher` observing it; returns its sha.
fn run_published(config: TrialConfig, setup: TrialSetup, mut publisher: TrialPublisher, pace: f64) -> String {
    let pace = SimPace::new(pace).expect("a pace");
    let mut hold = |t: &TickMessages<'_>| pace.hold(t.status.sim_time_s);
    let mut observers = ObserverFanOut::new([&mut hold as &mut dyn TickObserver, &mut publisher]);
    let result = run_trial_observed(&config, &setup, &mut observers);
    drop(observers);
    let published = publisher.finish();
    assert!(published.messages > 0 && published.errors == 0, "{published:?}");
    result.summary.trajectory_sha256
}

#[test]
fn the_monitor_bridges_every_published_trial_and_they_run_as_unwatched() {
    // The second trial segments its map (closest-rr-seg).
    let trials = [("mon-a", 1u64), ("mon-b", 2u64)];
    let trial_of = |seed: u64| if seed == 2 { short_segmented_cave(seed) } else { short_cave(seed) };
    let unwatched: Vec<String> = trials
        .iter()
        .map(|(_, seed)| {
            let (config, setup) = trial_of(*seed);
            run_trial(&config, &setup, |_| {}).summary.trajectory_sha256
        })
        .collect();
    let publisher = |trial: &str, seed: u64, router: RouterEndpoint| {
        let (config, setup) = trial_of(seed);
        let spec = TrialSpec::new(new_run_id(), trial, "robot1", setup.start, &config);
        let (publisher, endpoint) =
            TrialPublisher::serve(&router, None, &spec, explore::codec::TrialKey::generate().unwrap())
                .expect("publishes");
        (config, setup, publisher, endpoint)
    };
    // The first trial hosts the router on a port the system picks; the monitor and the second
    // trial join it there.
    let (c, s, p, endpoint) =
        publisher(trials[0].0, trials[0].1, RouterEndpoint::Listen("tcp/127.0.0.1:0".into()));
    assert!(endpoint.starts_with("tcp/127.0.0.1:") && !endpoint.ends_with(":0"), "{endpoint}");
    let first = (c, s, p);
    let (monitor, events_rx, stop) = start_monitor(&endpoint, &[], PATIENCE, false);
    let address = match events_rx.recv_timeout(PATIENCE).expect("the monitor starts") {
        MonitorEvent::Serving { address } => address,
        other => panic!("{other:?}"),
    };
    let deadline = Instant::now() + PATIENCE;
    let mut client = FoxgloveClient::connect(address, deadline).expect("connects");
    let (c, s, p, _) = publisher(trials[1].0, trials[1].1, RouterEndpoint::Connect(endpoint.clone()));
    let second = (c, s, p);
    let runs: Vec<_> = [first, second]
        .into_iter()
        .map(|(config, setup, publisher)| {
            std::thread::spawn(move || run_published(config, setup, publisher, 10.0))
        })
        .collect();

    // Subscribe to every channel as it is advertised, until both trials are unadvertised.
    let mut received: BTreeMap<String, Vec<(u64, serde_json::Value)>> = BTreeMap::new();
    let gone =
        |c: &FoxgloveClient, trial: &str| c.unadvertised.iter().any(|t| t.contains(&format!("/{trial}/")));
    while !trials.iter().all(|(t, _)| gone(&client, t)) {
        match client.next(deadline).expect("reads") {
            Some(Event::Data(m)) => {
                let topic = client.subscribed[&m.subscription].clone();
                let v = serde_json::from_slice(&m.payload).expect("JSON payloads");
                received.entry(topic).or_default().push((m.log_time_ns, v));
            }
            Some(Event::Json(_)) => {
                client.subscribe_new().expect("subscribes");
            }
            Some(Event::Closed) => panic!("the monitor closed"),
            None => panic!("the trials did not end within {PATIENCE:?}; got {:?}", received.keys()),
        }
    }
    let shas: Vec<String> = runs.into_iter().map(|r| r.join().expect("the trial ends")).collect();
    assert_eq!(shas, unwatched, "a monitored trial runs as an unwatched one");
    stop.cancel();
    let summary = monitor.join().expect("the monitor stops").expect("the monitor ran");
    assert_eq!((summary.trials, summary.rejected), (2, 0), "{summary:?}");
    let events: Vec<MonitorEvent> = events_rx.try_iter().collect();
    for (trial, _) in trials {
        let prefix = format!("/explore/{trial}/robot1");
        let finished = events.iter().any(|e| {
            matches!(e, MonitorEvent::Finished { trial: t, termination: Termination::TimeCap, tick: 300, .. } if t == trial)
        });
        assert!(finished, "{trial}: {events:?}");
        assert!(events.iter().any(|e| matches!(e, MonitorEvent::Gone { trial: t, .. } if t == trial)));
        // Stamped with sim time, in the trial's own frames.
        let scans = received.get(&format!("{prefix}/scan")).unwrap_or_else(|| panic!("{trial}: no scan"));
        for (time, s) in scans {
            let stamp = s["timestamp"]["sec"].as_u64().expect("sec") * 1_000_000_000
                + s["timestamp"]["nsec"].as_u64().expect("nsec");
            assert_eq!(stamp, *time);
            assert_eq!(s["frame_id"], format!("explore/{trial}/robot1/base_link"));
            assert_eq!(s["ranges"].as_array().map(Vec::len), Some(181));
            assert!(*time <= 30_000_000_000);
        }
        let maps = received.get(&format!("{prefix}/map")).unwrap_or_else(|| panic!("{trial}: no map"));
        assert!(maps.iter().all(|(_, g)| g["frame_id"] == format!("explore/{trial}/robot1/map")));
        let tf = received.get(&format!("{prefix}/tf")).unwrap_or_else(|| panic!("{trial}: no tf"));
        let frames = &tf[0].1["transforms"];
        assert_eq!(frames[0]["child_frame_id"], format!("explore/{trial}/robot1/map"), "{frames}");
        assert!(received.contains_key(&format!("{prefix}/status")), "{trial}");
        // The plan and the decision as scenes in the trial's map frame: a frontier only with a
        // decision, and the last decision's drawn (the first may come before the client
        // subscribed to either).
        let times = |topic: &str| -> Vec<u64> {
            received
                .get(&format!("{prefix}/{topic}"))
                .map_or(Vec::new(), |m| m.iter().map(|(t, _)| *t).collect())
        };
        let (decisions, frontiers) = (times("decision"), times("frontiers"));
        let first_decision = *decisions.first().unwrap_or_else(|| panic!("{trial}: no decision"));
        assert!(
            frontiers.iter().filter(|t| **t >= first_decision).all(|t| decisions.contains(t)),
            "{trial}: frontiers {frontiers:?}, decisions {decisions:?}"
        );
        assert!(frontiers.contains(decisions.last().expect("a decision")), "{trial}: the last frontier");
        let frontiers = &received[&format!("{prefix}/frontiers")];
        for scene in ["frontiers", "goal", "path"] {
            let first = &received
                .get(&format!("{prefix}/{scene}"))
                .unwrap_or_else(|| panic!("{trial}: no {scene}"))[0]
                .1;
            assert_eq!(first["entities"][0]["frame_id"], format!("explore/{trial}/robot1/map"), "{scene}");
        }
        assert!(frontiers[0].1["entities"][0]["cubes"].as_array().is_some_and(|c| !c.is_empty()));
        // Segments for the segmenting trial only, at most every map period.
        let segments = received.get(&format!("{prefix}/segments")).map_or(0, Vec::len);
        if trial == "mon-b" {
            assert!((1..=7).contains(&segments), "{trial}: {segments} segment grids");
        } else {
            assert_eq!(segments, 0, "{trial}");
        }
    }
    assert!(!received.contains_key("/tf"), "no trial's transforms on the shared /tf");
}

/// Reads `child`'s stderr lines into a channel, from a thread of its own.
fn stderr_lines(child: &mut std::process::Child) -> mpsc::Receiver<String> {
    let (lines, rx) = mpsc::channel();
    let stderr = child.stderr.take().expect("piped stderr");
    std::thread::spawn(move || {
        for line in std::io::BufReader::new(stderr).lines().map_while(Result::ok) {
            if lines.send(line).is_err() {
                break;
            }
        }
    });
    rx
}

/// The first line of `lines` that contains `needle`, within [`PATIENCE`].
fn line_with(lines: &mpsc::Receiver<String>, needle: &str, seen: &mut Vec<String>) -> String {
    let deadline = Instant::now() + PATIENCE;
    loop {
        let left = deadline.saturating_duration_since(Instant::now());
        match lines.recv_timeout(left) {
            Ok(line) if line.contains(needle) => return line,
            Ok(line) => seen.push(line),
            Err(_) => panic!("no line with {needle:?} within {PATIENCE:?}; saw {seen:#?}"),
        }
    }
}

#[test]
fn explore_monitor_bridges_explore_run_publish() {
    let out = std::env::temp_dir().join(format!("explore-zenoh-test-{}-monitor-cli", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    // The trial waits for the monitor's subscription before its first tick (the monitor's start
    // under the other tests' load took longer than a trial paced to a few seconds, twice in
    // CI), then runs 10 s of wall time for the Foxglove client to subscribe to its channels.
    let mut run = Command::new(EXPLORE)
        .args(["run", "--world", "cave", "--localization", "truth", "--sim-time-cap-s", "40"])
        .args(["--publish", "--listen", "tcp/127.0.0.1:0", "--pace", "4", "--trial", "cli-mon"])
        .args(["--wait-for-watcher-s", "120", "--out"])
        .arg(&out)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("explore run starts");
    let run_lines = stderr_lines(&mut run);
    let mut seen = Vec::new();
    let publishing = line_with(&run_lines, "zenoh: publishing explore/cli-mon/robot1/", &mut seen);
    let endpoint = loopback_endpoint_in(&publishing);
    let mut monitor = Command::new(EXPLORE)
        .args(["monitor", "--connect", &endpoint, "--foxglove", "127.0.0.1:0", "--once", "cli-mon"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("explore monitor starts");
    let monitor_lines = stderr_lines(&mut monitor);
    let serving = line_with(&monitor_lines, "foxglove: serving ws://", &mut seen);
    let address = serving.rsplit("ws://").next().expect("an address").trim().parse().expect("HOST:PORT");
    let deadline = Instant::now() + PATIENCE;
    let mut client = FoxgloveClient::connect(address, deadline).expect("connects");
    let mut scans = 0;
    let mut events: Vec<String> = Vec::new();
    let t0 = Instant::now();
    while client.unadvertised.is_empty() {
        match client.next(deadline).expect("reads") {
            Some(Event::Data(m)) => {
                let topic = &client.subscribed[&m.subscription];
                scans += usize::from(topic.ends_with("/scan"));
                if events.len() < 40 {
                    events.push(format!("{:.2} s data {topic}", t0.elapsed().as_secs_f64()));
                }
            }
            Some(Event::Json(j)) => {
                let n = client.subscribe_new().expect("subscribes");
                events.push(format!(
                    "{:.2} s json {} (+{n} subscriptions)",
                    t0.elapsed().as_secs_f64(),
                    j["op"]
                ));
            }
            Some(Event::Closed) => break,
            None => panic!("the trial was not unadvertised within {PATIENCE:?}"),
        }
    }
    let said: Vec<String> = monitor_lines.try_iter().collect();
    let ran: Vec<String> = run_lines.try_iter().collect();
    assert!(
        scans > 0,
        "scans of the published trial reach Foxglove: {events:#?}\nmonitor: {said:#?}\nrun: {ran:#?}"
    );
    let monitor_out = wait_bounded(monitor, PATIENCE);
    let run_out = wait_bounded(run, PATIENCE);
    assert!(
        run_out.status.success() && monitor_out.status.success(),
        "--once ends the monitor with the trial"
    );
    let said: Vec<String> = said.into_iter().chain(monitor_lines.try_iter()).collect();
    for needle in ["cli-mon robot robot1: bridged", "finished, time_cap at tick 400", "gone, unadvertised"] {
        assert!(said.iter().any(|l| l.contains(needle)), "{needle}: {said:#?}");
    }
    let summary = String::from_utf8_lossy(&monitor_out.stdout);
    assert!(
        summary.contains("monitor: 1 trials bridged") && summary.contains("0 samples rejected"),
        "{summary}"
    );
    let published = String::from_utf8_lossy(&run_out.stdout);
    assert!(published.contains("termination      time_cap"), "{published}");
}

/// `--wait-for-watcher-s` with nobody watching: the trial starts after the time given, says so,
/// and gives the trajectory it gives unpublished.
#[test]
fn a_published_trial_without_a_watcher_starts_after_the_wait_given() {
    let dir = std::env::temp_dir().join(format!("explore-zenoh-test-{}-no-watcher", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let trial = ["run", "--world", "cave", "--localization", "truth", "--sim-time-cap-s", "5"];
    let plain = Command::new(EXPLORE).args(trial).arg("--out").arg(dir.join("plain")).output().unwrap();
    assert!(plain.status.success(), "{}", String::from_utf8_lossy(&plain.stderr));
    let t0 = Instant::now();
    let waited = Command::new(EXPLORE)
        .args(trial)
        .args(["--publish", "--listen", "tcp/127.0.0.1:0", "--wait-for-watcher-s", "1", "--out"])
        .arg(dir.join("waited"))
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&waited.stderr);
    assert!(waited.status.success(), "{stderr}");
    assert!(stderr.contains("no watcher within 1 s; starting"), "{stderr}");
    assert!(t0.elapsed() >= Duration::from_secs(1), "it waited");
    let sha = |d: &str| {
        let s: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(dir.join(d).join("summary.json")).unwrap())
                .unwrap();
        s["trajectory_sha256"].clone()
    };
    assert_eq!(sha("plain"), sha("waited"));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn bad_monitor_and_publish_flags_are_errors_that_name_them() {
    let cases: [(&[&str], &str); 3] = [
        (&["monitor", "--foxglove", "nonsense", "--timeout-s", "1"], "--foxglove nonsense"),
        (&["monitor", "--timeout-s", "-1"], "--timeout-s"),
        (&["run", "--world", "cave", "--publish", "--deploy", "processes"], "--publish"),
    ];
    for (args, needle) in cases {
        let child = Command::new(EXPLORE).args(args).stdout(Stdio::piped()).stderr(Stdio::piped()).spawn();
        let output = wait_bounded(child.expect("starts"), PATIENCE);
        let stderr = String::from_utf8_lossy(&output.stderr);
        assert!(!output.status.success() && stderr.contains(needle), "{args:?}: {stderr}");
        assert!(!stderr.contains("panicked"), "{stderr}");
    }
}

#[test]
fn an_experiment_with_publish_puts_its_trials_on_zenoh_for_the_monitor() {
    let dir =
        std::env::temp_dir().join(format!("explore-zenoh-test-{}-monitor-experiment", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("scratch");
    let file = dir.join("published.toml");
    let text = "name = \"published\"\nworlds = [\"hospital\"]\nstrategies = [\"closest\"]\nruns = 2\npublish = true\n\n[config.localization]\nmode = \"truth\"\n";
    std::fs::write(&file, text).expect("writes");
    let out = dir.join("out");
    let mut experiment = Command::new(EXPLORE)
        .args(["experiment", "--workers", "1", "--no-report", "--out"])
        .arg(&out)
        .arg(&file)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("explore experiment starts");
    let lines = stderr_lines(&mut experiment);
    let mut seen = Vec::new();
    let said = line_with(&lines, "zenoh: the trials are published on ", &mut seen);
    let endpoint = said.split(" on ").nth(1).and_then(|r| r.split_whitespace().next()).expect("an endpoint");
    let (monitor, events_rx, stop) = start_monitor(endpoint, &[], PATIENCE, false);
    let status = wait_bounded(experiment, PATIENCE * 2).status;
    assert!(status.success(), "the experiment runs");
    // The last trial's token goes as its process ends; give the monitor a bounded moment.
    let deadline = Instant::now() + PATIENCE;
    let mut events: Vec<MonitorEvent> = Vec::new();
    while !events.iter().any(|e| matches!(e, MonitorEvent::Gone { trial, .. } if trial == "published-1")) {
        let left = deadline.saturating_duration_since(Instant::now());
        events.push(
            events_rx.recv_timeout(left).unwrap_or_else(|_| panic!("no end of published-1: {events:?}")),
        );
    }
    stop.cancel();
    let summary = monitor.join().expect("the monitor stops").expect("the monitor ran");
    assert_eq!(summary.rejected, 0, "{summary:?}");
    // Each trial the monitor bridged, it saw to its end: the final status before the token went.
    let bridged: Vec<&str> = events
        .iter()
        .filter_map(|e| match e {
            MonitorEvent::Bridged { trial, .. } => Some(trial.as_str()),
            _ => None,
        })
        .collect();
    assert!(bridged.contains(&"published-1"), "{events:?}");
    for trial in bridged {
        let finished =
            events.iter().position(|e| matches!(e, MonitorEvent::Finished { trial: t, .. } if t == trial));
        let gone = events.iter().position(|e| matches!(e, MonitorEvent::Gone { trial: t, .. } if t == trial));
        assert!(finished.is_some() && finished < gone, "{trial}: {events:?}");
    }
    // And the trials ran as unpublished ones.
    let plan = explore::experiment::Experiment::load(&file).expect("the plan");
    let results = crate::common::results(&out);
    assert_eq!(results.len(), 2);
    for line in results {
        let index = line["index"].as_u64().expect("index") as usize;
        let config = &plan.trials[index].config;
        let spec =
            explore::world::resolve_world("hospital", explore::world::FreeRule::MapServer).expect("world");
        let start = spec.start_pose(config.start).expect("a start");
        let setup = TrialSetup::new(std::sync::Arc::new(spec.world), start, config).expect("setup");
        let sha = run_trial(config, &setup, |_| {}).summary.trajectory_sha256;
        assert_eq!(line["summary"]["trajectory_sha256"], sha, "trial {index}");
    }
}

#[test]
fn a_remote_worker_s_trials_publish_on_the_network_it_joined() {
    let dir = std::env::temp_dir().join(format!("explore-zenoh-test-{}-monitor-remote", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("scratch");
    let file = dir.join("remote-published.toml");
    let text = "name = \"remote-published\"\nworlds = [\"hospital\"]\nstrategies = [\"closest\"]\nruns = 2\npublish = true\n\n[config.localization]\nmode = \"truth\"\n";
    std::fs::write(&file, text).expect("writes");
    let mut supervisor = Command::new(EXPLORE)
        .args(["experiment", "--workers", "0", "--no-report", "--listen", "tcp/127.0.0.1:0", "--out"])
        .arg(dir.join("out"))
        .arg(&file)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("the supervisor starts");
    let lines = stderr_lines(&mut supervisor);
    let mut seen = Vec::new();
    line_with(&lines, "zenoh: the trials are published on the workers' network", &mut seen);
    let serving = line_with(&lines, "serving remote workers on listen tcp/127.0.0.1:", &mut seen);
    let endpoint = loopback_endpoint_in(&serving);
    let (monitor, events_rx, stop) =
        start_monitor(&endpoint, &["remote-published-0", "remote-published-1"], PATIENCE * 2, true);
    let worker = Command::new(EXPLORE)
        .args(["worker", "--connect", &endpoint, "--slots", "1", "--id", "w1", "--patience-s", "30", "--out"])
        .arg(dir.join("w1"))
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("the worker starts");
    assert!(wait_bounded(supervisor, PATIENCE * 2).status.success(), "the experiment runs");
    assert!(wait_bounded(worker, PATIENCE).status.success(), "the worker ends with the experiment");
    // --once: the monitor ends once both named trials were bridged and are gone, or at its timeout.
    let summary = monitor.join().expect("the monitor stops").expect("the monitor ran");
    stop.cancel();
    let events: Vec<MonitorEvent> = events_rx.try_iter().collect();
    assert_eq!((summary.trials, summary.rejected), (2, 0), "{summary:?}; {events:?}");
    for trial in ["remote-published-0", "remote-published-1"] {
        let gone = events.iter().any(|e| matches!(e, MonitorEvent::Gone { trial: t, .. } if t == trial));
        assert!(gone, "{trial}: {events:?}");
    }
}
