//! MCAP recordings of in-process trials, read back with the `mcap` crate's reader.

use crate::common::{explore, scratch_dir};
use explore::codec::{self, ExplorerTick, TrialSpec};
use explore::config::{TrialConfig, TrialFile};
use explore::message::{Decision, MapUpdate, Odometry, PoseEstimate, Scan, TruePose, VelocityCommand};
use explore::recording::{
    McapRecorder, RAW_MESSAGE_ENCODING, RecordingError, TRIAL_METADATA, run_recorded_trial,
};
use explore::runtime::{TrialSetup, run_trial};
use std::collections::BTreeMap;
use std::path::Path;

/// A short cave trial: 30 s of sim time, 301 ticks.
pub(crate) fn short_cave() -> (TrialConfig, TrialSetup) {
    crate::common::short_cave("slam", None)
}

struct Read {
    per_topic: BTreeMap<String, u64>,
    /// Topic → (schema name, schema encoding, message encoding).
    channels: BTreeMap<String, (String, String, String)>,
}

fn read_back(path: &Path) -> (Vec<u8>, Read) {
    let bytes = std::fs::read(path).expect("the recording exists");
    let mut per_topic = BTreeMap::new();
    let mut channels = BTreeMap::new();
    let mut last_time = 0;
    for message in mcap::MessageStream::new(&bytes).expect("an MCAP file") {
        let m = message.expect("every message reads");
        let c = &m.channel;
        let schema = c
            .schema
            .as_ref()
            .map_or((String::new(), String::new()), |s| (s.name.clone(), s.encoding.clone()));
        channels.insert(c.topic.clone(), (schema.0.clone(), schema.1, c.message_encoding.clone()));
        *per_topic.entry(c.topic.clone()).or_insert(0) += 1;
        assert!(m.log_time >= last_time, "log times in order");
        last_time = m.log_time;
        if c.message_encoding == "json" {
            let v: serde_json::Value = serde_json::from_slice(&m.data).expect("JSON");
            match schema.0.as_str() {
                "foxglove.FrameTransforms" => assert!(v["transforms"][0]["timestamp"]["sec"].is_u64()),
                "foxglove.SceneUpdate" => {
                    let entities = v["entities"].as_array().expect("entities");
                    assert!(entities.iter().all(|e| e["timestamp"]["sec"].is_u64() && e["id"].is_string()));
                }
                _ => assert!(v["timestamp"]["sec"].is_u64(), "{}: {v}", c.topic),
            }
        } else {
            assert_eq!(c.message_encoding, RAW_MESSAGE_ENCODING);
            let data = &m.data[..];
            let ok = match schema.0.as_str() {
                "explore.TruePose" => {
                    codec::decode::<TruePose>(data, Some(0), codec::Verify::Unchecked).is_ok()
                }
                "explore.Odometry" => {
                    codec::decode::<Odometry>(data, Some(0), codec::Verify::Unchecked).is_ok()
                }
                "explore.Scan" => codec::decode::<Scan>(data, Some(0), codec::Verify::Unchecked).is_ok(),
                "explore.PoseEstimate" => {
                    codec::decode::<PoseEstimate>(data, Some(0), codec::Verify::Unchecked).is_ok()
                }
                "explore.MapUpdate" => {
                    codec::decode::<MapUpdate>(data, Some(0), codec::Verify::Unchecked).is_ok()
                }
                "explore.ExplorerTick" => {
                    codec::decode::<ExplorerTick>(data, Some(0), codec::Verify::Unchecked).is_ok()
                }
                "explore.TrialSpec" => {
                    codec::decode::<TrialSpec>(data, Some(0), codec::Verify::Unchecked).is_ok()
                }
                "explore.VelocityCommand" => {
                    codec::decode::<VelocityCommand>(data, Some(0), codec::Verify::Unchecked).is_ok()
                }
                "explore.Decision" => {
                    codec::decode::<Decision>(data, Some(0), codec::Verify::Unchecked).is_ok()
                }
                other => panic!("unexpected raw schema {other}"),
            };
            assert!(ok, "{} decodes as {}", c.topic, schema.0);
        }
    }
    (bytes, Read { per_topic, channels })
}

#[test]
fn a_recorded_trial_reads_back_topic_by_topic_and_is_the_same_trial() {
    let (config, setup) = short_cave();
    let dir = scratch_dir("recording", "reads-back");
    let path = dir.join("cave.mcap");
    let (recorded, summary) =
        run_recorded_trial(&config, &setup, &path, "cave-test", |_| {}).expect("created");
    let summary = summary.expect("recorded");
    let plain = run_trial(&config, &setup, |_| {});
    assert_eq!(
        recorded.summary.trajectory_sha256, plain.summary.trajectory_sha256,
        "recording changes nothing"
    );
    let ticks = recorded.summary.ticks;
    assert_eq!(ticks, 301);

    let (bytes, read) = read_back(&path);
    let view = "/explore/cave-test/robot1";
    let raw = "explore/cave-test/robot1";
    for (topic, schema) in [
        (format!("{view}/scan"), "foxglove.LaserScan"),
        (format!("{view}/pose"), "foxglove.PoseInFrame"),
        (format!("{view}/truth"), "foxglove.PoseInFrame"),
        ("/tf".to_string(), "foxglove.FrameTransforms"),
        (format!("{view}/status"), "explore.TrialStatus"),
    ] {
        assert_eq!(read.per_topic.get(&topic), Some(&ticks), "{topic}");
        assert_eq!(read.channels[&topic], (schema.into(), "jsonschema".into(), "json".into()), "{topic}");
    }
    // The goal and the path in the ticks where the explorer planned: the same ticks.
    let plans = read.per_topic.get(&format!("{view}/goal")).copied().unwrap_or(0);
    assert!(plans >= 1 && plans < ticks, "{plans} plans");
    assert_eq!(read.per_topic.get(&format!("{view}/path")), Some(&plans));
    for scene in ["goal", "path", "frontiers"] {
        assert_eq!(read.channels[&format!("{view}/{scene}")].0, "foxglove.SceneUpdate", "{scene}");
    }
    // Every 5 s of sim time (ticks 0, 50, ..., 300): 7 grids.
    assert_eq!(read.per_topic.get(&format!("{view}/map")), Some(&7));
    for suffix in ["truth", "odom", "scan", "pose", "map/update", "explorer"] {
        assert_eq!(read.per_topic.get(&format!("{raw}/{suffix}")), Some(&ticks), "{suffix}");
    }
    assert_eq!(read.per_topic.get(&format!("{raw}/config")), Some(&1));
    // A decision at every plan, raw and as JSON.
    let decisions = read.per_topic.get(&format!("{raw}/decision")).copied().unwrap_or(0);
    assert!(decisions >= recorded.goals.len() as u64 && decisions > 0, "{decisions} decisions");
    assert_eq!(read.per_topic.get(&format!("{view}/decision")), Some(&decisions));
    assert_eq!(read.per_topic.get(&format!("{view}/frontiers")), Some(&decisions), "a frontier per decision");
    assert_eq!(read.per_topic.get(&format!("{view}/segments")), None, "closest has no segments");
    assert_eq!(read.per_topic.get(&format!("{raw}/cmd")), Some(&(ticks - 1)), "no command in the last tick");
    assert_eq!(summary.messages, read.per_topic.values().sum::<u64>());
    assert_eq!(summary.per_topic, read.per_topic);
    assert_eq!(summary.bytes, bytes.len() as u64);

    let index = mcap::Summary::read(&bytes).expect("summary").expect("a summary section");
    let trial = index
        .metadata_indexes
        .iter()
        .find(|m| m.name == TRIAL_METADATA)
        .map(|m| mcap::read::metadata(&bytes, m).expect("metadata"))
        .expect("the trial's metadata");
    assert_eq!(trial.metadata["trial"], "cave-test");
    assert!(trial.metadata["config"].contains("\"seed\":1"), "{}", trial.metadata["config"]);
    assert!(trial.metadata["program_version"].starts_with("explore "));
    let compressed = index.chunk_indexes.iter().all(|c| c.compression == "zstd");
    assert!(compressed && !index.chunk_indexes.is_empty(), "zstd chunks");

    // The same trial recorded again: the same bytes.
    let again = dir.join("again.mcap");
    run_recorded_trial(&config, &setup, &again, "cave-test", |_| {}).expect("created").1.expect("recorded");
    assert!(std::fs::read(&again).expect("second") == bytes, "a recording is a function of the trial");
    assert_eq!(std::fs::read_dir(&dir).expect("dir").count(), 2, "no partial file left behind");
}

#[test]
fn a_recording_that_cannot_be_written_names_its_path_and_leaves_earlier_files_alone() {
    let (config, setup) = short_cave();
    let dir = scratch_dir("recording", "unwritable");
    let missing = dir.join("no-such-dir").join("x.mcap");
    match McapRecorder::create(&missing, "t", "robot1", &setup, &config) {
        Err(e @ RecordingError::Io { .. }) => assert!(e.to_string().contains("no-such-dir"), "{e}"),
        Err(e) => panic!("{e}"),
        Ok(_) => panic!("created in a missing directory"),
    }
    match McapRecorder::create(&dir.join("x.mcap"), "bad/trial", "robot1", &setup, &config) {
        Err(e @ RecordingError::Keys { .. }) => assert!(e.to_string().contains("bad/trial"), "{e}"),
        Err(e) => panic!("{e}"),
        Ok(_) => panic!("a trial id with a slash"),
    }
    // An earlier recording at the path stays as it was until a new one is finished.
    let earlier = dir.join("earlier.mcap");
    std::fs::write(&earlier, b"earlier").expect("write");
    let recorder = McapRecorder::create(&earlier, "t", "robot1", &setup, &config).expect("created");
    assert_eq!(std::fs::read(&earlier).expect("read"), b"earlier");
    drop(recorder);
    assert_eq!(
        std::fs::read(&earlier).expect("read"),
        b"earlier",
        "an unfinished recording replaces nothing"
    );
    assert_eq!(std::fs::read_dir(&dir).expect("dir").count(), 1, "no partial file left behind");
}

#[test]
fn explore_run_records_and_refuses_a_recording_of_processes() {
    let dir = scratch_dir("recording", "cli");
    let file = dir.join("run.mcap");
    let out = dir.join("out");
    let (ok, stdout, stderr) = explore(&[
        "run",
        "--world",
        "cave",
        "--sim-time-cap-s",
        "10",
        "--quiet",
        "--record",
        file.to_str().expect("utf-8"),
        "--out",
        out.to_str().expect("utf-8"),
    ]);
    assert!(ok, "{stderr}");
    assert!(stdout.contains("recorded") && stdout.contains("run.mcap"), "{stdout}");
    let (_, read) = read_back(&file);
    assert_eq!(
        read.per_topic.get("/explore/cave-closest-seed1/robot1/scan"),
        Some(&101),
        "{:?}",
        read.per_topic
    );
    // What `explore run --record` wrote replays to the trial's own digest and sha.
    let (ok, stdout, stderr) = explore(&["replay", file.to_str().expect("utf-8"), "--check"]);
    assert!(ok, "{stderr}");
    assert_eq!(stdout.matches("(the recording's: identical)").count(), 2, "{stdout}");
    let (ok, _, stderr) = explore(&["run", "--world", "cave", "--deploy", "processes", "--record", "x.mcap"]);
    assert!(!ok && stderr.contains("--record") && stderr.contains("in-process"), "{stderr}");
}

#[test]
fn an_experiment_with_record_writes_each_trial_s_recording() {
    let dir = scratch_dir("recording", "experiment");
    let file = dir.join("rec.toml");
    std::fs::write(
        &file,
        "name = \"rec\"\nworlds = [\"cave\"]\nstrategies = [\"closest\"]\nruns = 2\nrecord = true\n\
         [config.trial]\nsim_time_cap_s = 10.0\n",
    )
    .expect("write");
    let out = dir.join("out");
    let (ok, _, stderr) = explore(&[
        "experiment",
        file.to_str().expect("utf-8"),
        "--out",
        out.to_str().expect("utf-8"),
        "--workers",
        "2",
        "--quiet",
        "--no-report",
    ]);
    assert!(ok, "{stderr}");
    for index in 0..2 {
        let (_, read) = read_back(&out.join("trials").join(index.to_string()).join("trial.mcap"));
        let scans = read.per_topic.get(&format!("/explore/rec-{index}/robot1/scan"));
        assert_eq!(scans, Some(&101), "trial {index}: {:?}", read.per_topic);
    }
    // A build without Zenoh refuses `--deploy processes` before it looks at `record`.
    if cfg!(feature = "zenoh") {
        let (ok, _, stderr) =
            explore(&["experiment", file.to_str().expect("utf-8"), "--deploy", "processes"]);
        assert!(!ok && stderr.contains("record = true") && stderr.contains("in-process"), "{stderr}");
    }
}

#[test]
fn the_foxglove_layout_shows_only_topics_of_the_view_of_explore_run_s_hospital_trial() {
    use explore::recording::{FoxgloveView, ViewTopic};
    use explore::trial_keys::{TrialKeys, default_trial_id};
    let text =
        std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("deploy/foxglove/layout.json"))
            .expect("the layout");
    let layout: serde_json::Value = serde_json::from_str(&text).expect("JSON");
    let mut file = TrialFile::default();
    file.trial.world = Some("hospital".into());
    let trial = default_trial_id(&TrialConfig::resolve(&file).expect("config"));
    let view = FoxgloveView::new(&TrialKeys::new(&trial, "robot1").expect("keys"), 0.1);
    let topics: Vec<String> = ViewTopic::ALL.iter().map(|t| view.topic(*t)).collect();
    let panels = layout["configById"].as_object().expect("panels");
    let mut named = Vec::new();
    for config in panels.values() {
        named.extend(config["topics"].as_object().into_iter().flatten().map(|(t, _)| t.clone()));
        named.extend(config["topicPath"].as_str().map(String::from));
        for path in config["paths"].as_array().into_iter().flatten() {
            let value = path["value"].as_str().expect("a message path");
            named.push(value.split('.').next().expect("a topic").to_string());
        }
    }
    assert!(named.len() >= 7, "{named:?}");
    for topic in &named {
        assert!(topics.contains(topic), "{topic} is not one of {topics:?}");
    }
    assert!(panels.keys().any(|k| k.starts_with("3D!")) && panels.keys().any(|k| k.starts_with("Plot!")));
}
