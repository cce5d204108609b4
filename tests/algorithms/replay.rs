//! `explore replay`: a recording's SLAM and explorer re-run from the recorded inputs and checked
//! against what the recording holds.

use crate::common::{explore, scratch_dir};
use crate::recording::short_cave;
use explore::codec;
use explore::message::{Scan, Tick};
use explore::recording::{Mismatch, RAW_MESSAGE_ENCODING, ReplayError, replay, run_recorded_trial};
use explore::runtime::TrialSummary;
use std::collections::BTreeMap;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

fn record(dir: &Path, seed: u64) -> (PathBuf, TrialSummary) {
    let (mut config, setup) = short_cave();
    config.seed = seed;
    let path = dir.join(format!("seed{seed}.mcap"));
    let (result, written) =
        run_recorded_trial(&config, &setup, &path, "replay-test", |_| {}).expect("created");
    written.expect("recorded");
    (path, result.summary)
}

/// Copies the MCAP file `from` to `to` message by message, metadata included, with `edit`
/// rewriting the data of the raw protocol messages: (topic, tick, data) → new data.
fn rewrite(from: &Path, to: &Path, mut edit: impl FnMut(&str, Tick, Vec<u8>) -> Vec<u8>) {
    let bytes = std::fs::read(from).expect("read");
    let file = std::fs::File::create(to).expect("create");
    let mut writer = mcap::Writer::new(BufWriter::new(file)).expect("writer");
    let mut ids: BTreeMap<String, u16> = BTreeMap::new();
    for message in mcap::MessageStream::new(&bytes).expect("mcap") {
        let m = message.expect("message");
        let c = &m.channel;
        let id = match ids.get(&c.topic) {
            Some(id) => *id,
            None => {
                let schema = c.schema.as_ref().expect("every channel has a schema");
                let schema_id =
                    writer.add_schema(&schema.name, &schema.encoding, &schema.data).expect("schema");
                let id = writer
                    .add_channel(schema_id, &c.topic, &c.message_encoding, &c.metadata)
                    .expect("channel");
                ids.insert(c.topic.clone(), id);
                id
            }
        };
        let data = if c.message_encoding == RAW_MESSAGE_ENCODING {
            let tick = codec::Header::parse(&m.data).expect("header").tick;
            edit(&c.topic, tick, m.data.to_vec())
        } else {
            m.data.to_vec()
        };
        let header = mcap::records::MessageHeader {
            channel_id: id,
            sequence: m.sequence,
            log_time: m.log_time,
            publish_time: m.publish_time,
        };
        writer.write_to_known_channel(&header, &data).expect("write");
    }
    let summary = mcap::Summary::read(&bytes).expect("summary").expect("a summary section");
    for index in &summary.metadata_indexes {
        writer.write_metadata(&mcap::read::metadata(&bytes, index).expect("metadata")).expect("metadata");
    }
    writer.finish().expect("finish");
}

#[test]
fn a_recording_replays_bit_for_bit_with_the_trial_s_digest_and_sha() {
    let dir = scratch_dir("replay", "identical");
    let (path, summary) = record(&dir, 1);
    let report = replay(&path).expect("replays");
    assert_eq!(report.ticks, 301);
    assert_eq!(report.mismatched_ticks, 0, "{:?}", report.first_mismatch);
    assert_eq!(report.run_digest, summary.run_digest);
    assert_eq!(report.trajectory_sha256, summary.trajectory_sha256);
    assert_eq!(report.recorded_run_digest.as_deref(), Some(summary.run_digest.as_str()));
    assert!(report.is_identical());
    assert_eq!((report.trial.as_str(), report.robot.as_str()), ("replay-test", "robot1"));
    // The digest is of this trial: another seed gives another.
    let (_, other) = record(&dir, 2);
    assert_ne!(other.run_digest, summary.run_digest);

    let (ok, stdout, stderr) = explore(&["replay", path.to_str().expect("utf-8"), "--check"]);
    assert!(ok, "{stderr}");
    assert!(stdout.contains(&summary.run_digest) && stdout.contains("identical"), "{stdout}");
}

#[test]
fn a_tampered_scan_is_detected_at_its_tick() {
    let dir = scratch_dir("replay", "tampered");
    let (path, _) = record(&dir, 1);
    let tampered = dir.join("tampered.mcap");
    let mut edited = 0;
    rewrite(&path, &tampered, |topic, tick, data| {
        if tick != 150 || !topic.ends_with("/scan") {
            return data;
        }
        edited += 1;
        let (header, mut scan) =
            codec::decode::<Scan>(&data, Some(0), codec::Verify::Unchecked).expect("a scan");
        for r in &mut scan.ranges_m {
            *r *= 0.9;
        }
        codec::encode_with_header(&scan, header, codec::Seal::Unsealed).expect("encode")
    });
    assert_eq!(edited, 1);
    let report = replay(&tampered).expect("replays");
    assert_eq!(report.first_mismatch, Some(Mismatch { tick: 150, channel: "pose" }));
    assert!(!report.is_identical());
    assert_eq!(report.ticks, 301, "the replay runs to the end");

    let file = tampered.to_str().expect("utf-8");
    let (ok, stdout, _) = explore(&["replay", file]);
    assert!(ok, "without --check a difference is reported, not an error");
    assert!(stdout.contains("tick 150, pose"), "{stdout}");
    let (ok, _, stderr) = explore(&["replay", file, "--check"]);
    assert!(!ok, "--check fails on a difference");
    assert!(stderr.contains("tick 150") && stderr.contains("pose") && stderr.contains(file), "{stderr}");
    assert_eq!(stderr.trim().lines().count(), 1, "{stderr}");
}

#[test]
fn a_truncated_foreign_or_corrupt_recording_gets_an_error_naming_what_is_wrong() {
    let dir = scratch_dir("replay", "broken");
    let (path, _) = record(&dir, 1);
    let bytes = std::fs::read(&path).expect("read");

    let truncated = dir.join("truncated.mcap");
    std::fs::write(&truncated, &bytes[..bytes.len() / 2]).expect("write");
    match replay(&truncated) {
        Err(e @ ReplayError::NotMcap { .. }) => {
            assert!(e.to_string().contains("truncated.mcap") && e.to_string().contains("truncated"), "{e}")
        }
        other => panic!("{other:?}"),
    }
    let (ok, _, stderr) = explore(&["replay", truncated.to_str().expect("utf-8"), "--check"]);
    assert!(!ok && stderr.contains("not a complete MCAP file"), "{stderr}");
    assert_eq!(stderr.trim().lines().count(), 1, "{stderr}");

    let foreign = dir.join("foreign.mcap");
    std::fs::write(&foreign, b"not an mcap file at all").expect("write");
    assert!(matches!(replay(&foreign), Err(ReplayError::NotMcap { .. })));
    assert!(matches!(replay(&dir.join("missing.mcap")), Err(ReplayError::Io { .. })));

    // A valid container whose scan of tick 10 has a body that does not decode.
    let corrupt = dir.join("corrupt.mcap");
    rewrite(&path, &corrupt, |topic, tick, mut data| {
        if tick == 10 && topic.ends_with("/scan") {
            data.truncate(codec::HEADER_LEN + 3);
        }
        data
    });
    match replay(&corrupt) {
        Err(e @ ReplayError::BadMessage { .. }) => {
            assert!(e.to_string().contains("explore/replay-test/robot1/scan"), "{e}")
        }
        other => panic!("{other:?}"),
    }
    // A scan stamped with an earlier tick in the middle of the stream.
    let gap = dir.join("gap.mcap");
    rewrite(&path, &gap, |topic, tick, data| {
        if tick == 20 && topic.ends_with("/scan") {
            // Another tick's scan in its place: out of order.
            let (mut header, scan) =
                codec::decode::<Scan>(&data, Some(0), codec::Verify::Unchecked).expect("a scan");
            header.tick = 5;
            return codec::encode_with_header(&Scan { tick: 5, ..scan }, header, codec::Seal::Unsealed)
                .expect("encode");
        }
        data
    });
    match replay(&gap) {
        Err(e @ ReplayError::OutOfOrder { .. }) => assert!(e.to_string().contains("out of order"), "{e}"),
        other => panic!("{other:?}"),
    }
}
