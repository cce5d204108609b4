//! Payloads from outside the trial's nodes: garbage, other schema versions, kinds and runs,
//! malformed bodies, and forgeries of well-formed messages (`PROTOCOL.md`, "Authentication"),
//! each rejected and counted under its own reason, the trajectory unchanged.

use super::*;
use explore::codec::{Header, MessageKind, SCHEMA_VERSION, Seal};
use explore::message::TruePose;

/// The chain keys some node takes as input (goal and command are outputs only).
const CHAIN_INPUTS: [Channel; 6] =
    [Channel::Truth, Channel::Odometry, Channel::Scan, Channel::Pose, Channel::MapUpdate, Channel::Explorer];

#[test]
fn garbage_wrong_versions_kinds_runs_keys_and_bodies_are_rejected_and_counted_exactly() {
    let reference = run_in_process("cave", "closest-rr", "truth", "garbage-inproc", &[]);
    let out = out_dir("garbage-proc");
    let (key_path, key) = key_file("garbage");
    let key_arg = key_path.to_str().unwrap();
    let (child, endpoint) = spawn_deployed(
        "cave",
        "closest-rr",
        "truth",
        &out,
        &["--trial", "garbage", "--robot", "r1", "--trial-key-file", key_arg],
    );
    let seal = |mut bytes: Vec<u8>| {
        let tag = key.tag(&[&bytes]);
        bytes.extend_from_slice(&tag);
        bytes
    };
    let keys = TrialKeys::new("garbage", "r1").unwrap();
    let rt = runtime();
    let sent = rt.block_on(async {
        let session = client(&endpoint).await;
        let spec = fetch_spec(&session, &keys).await;
        wait_for_tick(&session, &keys, spec.run_id, 5).await;
        // One publisher per chain key a node listens on, plus the status and start keys.
        let channels: Vec<Channel> =
            CHAIN_INPUTS.into_iter().chain([Channel::Status, Channel::Start]).collect();
        let mut sent = 0u64;
        for round in 0..3u64 {
            for &ch in &channels {
                // Block: none of the payloads may be dropped, the counts below are exact.
                let p = session
                    .declare_publisher(keys.channel(ch))
                    .congestion_control(zenoh::qos::CongestionControl::Block)
                    .await
                    .unwrap();
                let garbage: Vec<u8> = (0..100u64).map(|i| (i * 37 + round) as u8).collect();
                let mut wrong_version = Header {
                    schema_version: SCHEMA_VERSION,
                    kind: MessageKind::TruePose,
                    run_id: spec.run_id,
                    tick: 1_000 + round,
                    sent_unix_ns: 0,
                }
                .to_bytes()
                .to_vec();
                wrong_version[4..6].copy_from_slice(&(SCHEMA_VERSION + 7).to_le_bytes());
                let other_run = codec::encode(
                    &TruePose { tick: 2_000, true_pose_in_world: Default::default() },
                    spec.run_id ^ 1,
                    &key,
                )
                .unwrap();
                // This run's, well-formed, sealed with another key: a forgery.
                let forged = codec::encode(
                    &TruePose { tick: 3_000 + round, true_pose_in_world: Default::default() },
                    spec.run_id,
                    &TrialKey::generate().unwrap(),
                )
                .unwrap();
                let mut payloads = vec![
                    garbage.clone(),
                    garbage[..5].to_vec(),
                    wrong_version,
                    other_run,
                    Vec::new(),
                    forged,
                ];
                // This run's valid header of the key's own kind over a malformed body, on the keys
                // decoded whole (a chain key files a payload by its tick before its body is read).
                let whole_kind = match ch {
                    Channel::Status => Some(MessageKind::TrialStatus),
                    Channel::Start => Some(MessageKind::StartSignal),
                    _ => None,
                };
                if let Some(kind) = whole_kind {
                    let header = Header {
                        schema_version: SCHEMA_VERSION,
                        kind,
                        run_id: spec.run_id,
                        tick: 0,
                        sent_unix_ns: 0,
                    };
                    let mut malformed = header.to_bytes().to_vec();
                    malformed.extend_from_slice(&[0xff; 7]);
                    payloads.push(seal(malformed));
                }
                for payload in payloads {
                    p.put(payload).await.unwrap();
                    sent += 1;
                }
            }
            // A duplicate: a real truth payload, published a second time. The subscriber is
            // dropped right after: an undrained subscriber on a congestion-control-Block key
            // would hold the whole chain back.
            let truth_sub = session.declare_subscriber(keys.channel(Channel::Truth)).await.unwrap();
            let got = tokio::time::timeout(Duration::from_secs(5), truth_sub.recv_async()).await;
            drop(truth_sub);
            if let Ok(Ok(s)) = got {
                session.put(keys.channel(Channel::Truth), s.payload().to_bytes().into_owned()).await.unwrap();
            }
            tokio::time::sleep(Duration::from_millis(100)).await;
        }
        let _ = session.close().await;
        sent
    });
    let o = child.wait_bounded(Duration::from_secs(120));
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(sent, 3 * (8 * 6 + 2), "three rounds of six payloads on eight keys, and two malformed bodies");
    assert_same_result(&reference, &summary(&out), "with garbage");
    let deploy: Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("deploy.json")).unwrap()).unwrap();
    // What each listens on, of the eight keys the test sent to (README, "Message flow"): its
    // chain inputs, which it files by header (run first); and the status key (every node) and
    // the start key (the drive, which starts the chain), which it decodes whole (kind first).
    let listens: [(&str, &[Channel], &[Channel]); 5] = [
        ("sensor", &[Channel::Truth], &[Channel::Status]),
        ("slam", &[Channel::Scan, Channel::Odometry, Channel::Truth], &[Channel::Status]),
        ("explorer", &[Channel::Pose, Channel::MapUpdate], &[Channel::Status]),
        ("drive", &[Channel::Pose, Channel::Explorer], &[Channel::Status, Channel::Start]),
        ("launcher", &CHAIN_INPUTS, &[]),
    ];
    for (node, by_header, whole) in listens {
        let counts = if node == "launcher" {
            &deploy["launcher_rejected"]
        } else {
            &deploy["nodes"][node]["rejected"]
        };
        let keys = (by_header.len() + whole.len()) as u64;
        // Per key and round: the garbage (no magic), its first five bytes and the empty payload
        // are undecodable (and the malformed body on a key decoded whole), the header is of
        // another version, and the other run's TruePose is another run where the header is
        // checked first and a wrong kind where the kind is; the forgery is unauthenticated
        // everywhere, whatever its kind (the tag is checked right after the header).
        let expected = [
            ("undecodable", 3 * (3 * keys + whole.len() as u64)),
            ("wrong_version", 3 * keys),
            ("other_run", 3 * by_header.len() as u64),
            ("wrong_kind", 3 * whole.len() as u64),
            ("unauthenticated", 3 * keys),
        ];
        for (reason, n) in expected {
            assert_eq!(counts[reason].as_u64(), Some(n), "{node} {reason}: {counts}");
        }
    }
    let rejected = |node: &str, field: &str| deploy["nodes"][node]["rejected"][field].as_u64().unwrap();
    let dup_or_stale = rejected("sensor", "duplicate") + rejected("sensor", "stale");
    assert!(dup_or_stale >= 1, "the republished truth must be rejected");
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(
        stderr.contains("rejected payload") && stderr.contains("explore/garbage/r1/"),
        "logged with the key"
    );
}

/// The forging client of issue 14, which has the network but not the key: it copies every
/// `explorer` message it sees and republishes it, relabelled for a tick a few steps ahead, before
/// the real one (first come would win the lockstep slot), once with the original tag and once
/// sealed with a key of its own; and it replays the original bytes as they are. The drive and
/// the launcher reject every forgery as unauthenticated, the replays are duplicates or stale,
/// and the trial gives the in-process trajectory.
#[test]
fn a_client_without_the_key_cannot_steer_the_robot_with_forged_explorer_messages() {
    let reference = run_in_process("cave", "closest-rr", "truth", "forged-inproc", &[]);
    let out = out_dir("forged-proc");
    let (child, endpoint) = spawn_deployed("cave", "closest-rr", "truth", &out, &["--trial", "forged"]);
    let keys = TrialKeys::new("forged", "robot1").unwrap();
    let (forged, replayed) = runtime().block_on(async {
        let session = client(&endpoint).await;
        // What anyone on the network can read: the run id (access control is the router's).
        let spec = fetch_spec(&session, &keys).await;
        let explorer = session.declare_subscriber(keys.channel(Channel::Explorer)).await.unwrap();
        let status = session.declare_subscriber(keys.channel(Channel::Status)).await.unwrap();
        let publisher = session
            .declare_publisher(keys.channel(Channel::Explorer))
            .congestion_control(zenoh::qos::CongestionControl::Block)
            .await
            .unwrap();
        let own_key = TrialKey::generate().unwrap();
        let (mut forged, mut replayed) = (0u64, 0u64);
        // The session hears its own puts too: what it sent is not copied again.
        let mut sent = std::collections::HashSet::new();
        let deadline = tokio::time::Instant::now() + Duration::from_secs(240);
        loop {
            tokio::select! {
                s = explorer.recv_async() => {
                    let bytes = s.unwrap().payload().to_bytes().into_owned();
                    if sent.remove(&bytes) {
                        continue;
                    }
                    let Ok((header, mut tick)) =
                        codec::decode::<explore::codec::ExplorerTick>(&bytes, Some(spec.run_id), Verify::Unchecked)
                    else {
                        continue;
                    };
                    let original_tag = bytes[bytes.len() - codec::TAG_LEN..].to_vec();
                    tick.status.tick += 3;
                    let ahead = Header { tick: tick.status.tick, ..header };
                    let mut copied_tag = codec::encode_with_header(&tick, ahead, Seal::Unsealed).unwrap();
                    let n = copied_tag.len() - codec::TAG_LEN;
                    copied_tag[n..].copy_from_slice(&original_tag);
                    let own_tag = codec::encode_with_header(&tick, ahead, Seal::Key(&own_key)).unwrap();
                    for payload in [copied_tag, own_tag] {
                        sent.insert(payload.clone());
                        publisher.put(payload).await.unwrap();
                        forged += 1;
                    }
                    sent.insert(bytes.clone());
                    publisher.put(bytes).await.unwrap();
                    replayed += 1;
                }
                s = status.recv_async() => {
                    let bytes = s.unwrap().payload().to_bytes().into_owned();
                    let decoded = codec::decode::<explore::message::TrialStatus>(&bytes, None, Verify::Unchecked);
                    if decoded.is_ok_and(|(_, st)| st.state != explore::message::TrialState::Running) {
                        break;
                    }
                }
                _ = tokio::time::sleep_until(deadline) => panic!("the trial did not finish in 240 s"),
            }
        }
        drop(explorer);
        let _ = session.close().await;
        (forged, replayed)
    });
    let o = child.wait_bounded(Duration::from_secs(120));
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_same_result(&reference, &summary(&out), "with forged explorer messages");
    let deploy: Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("deploy.json")).unwrap()).unwrap();
    let ticks = reference["ticks"].as_u64().unwrap();
    assert!(forged >= ticks, "the forger saw most ticks: {forged} forgeries over {ticks} ticks");
    for (who, counts) in
        [("drive", &deploy["nodes"]["drive"]["rejected"]), ("launcher", &deploy["launcher_rejected"])]
    {
        let n = |reason: &str| counts[reason].as_u64().unwrap();
        // Every forgery that reached it before it stopped listening, and nothing else.
        assert!(n("unauthenticated") >= forged / 2, "{who}: {counts} after {forged} forgeries");
        assert!(n("unauthenticated") <= forged, "{who}: {counts}");
        assert!(n("duplicate") + n("stale") >= replayed / 2, "{who}: replays {counts} of {replayed}");
        assert_eq!(
            n("undecodable") + n("other_run") + n("wrong_kind") + n("wrong_version"),
            0,
            "{who}: {counts}"
        );
    }
}
