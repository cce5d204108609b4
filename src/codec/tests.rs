//! Unit tests of the codec: bit-exact round trips, the header layout, body sizes and kind numbers that
//! `PROTOCOL.md` documents, bad payloads rejected and counted with their reason, and the fuzzer's seeds.

use super::*;
use crate::geometry::Pose2;
use crate::message::{ExplorerState, ExplorerStatus, ScanInsertion};

fn truth(tick: Tick) -> TruePose {
    TruePose { tick, true_pose_in_world: Pose2::new(1.5, -2.0, 0.25) }
}

#[test]
fn every_body_round_trips_bit_exactly() {
    let scan = Scan {
        tick: 7,
        angle_min_rad: -1.5,
        angle_increment_rad: 0.01,
        range_max_m: 8.0,
        ranges_m: vec![1.0, f32::INFINITY, f32::NAN, 0.1 + 0.2],
    };
    let (h, back) = decode::<Scan>(&encode(&scan, 42).unwrap(), Some(42)).unwrap();
    assert_eq!((h.kind, h.run_id, h.tick), (MessageKind::Scan, 42, 7));
    let bits = |s: &Scan| s.ranges_m.iter().map(|r| r.to_bits()).collect::<Vec<_>>();
    assert_eq!(bits(&back), bits(&scan));

    let update = MapUpdate {
        tick: 7,
        rebase: vec![crate::message::RebasedInsertion {
            tick: 3,
            sensor_pose_in_map: Pose2::new(0.0, 0.1, 0.2),
        }],
        insertions: vec![ScanInsertion { sensor_pose_in_map: Pose2::new(0.1, 0.2, 0.3), scan: scan.into() }],
        cells: vec![],
    };
    let bytes = encode(&update, 1).unwrap();
    let back = decode::<MapUpdate>(&bytes, None).unwrap().1;
    assert_eq!(bytes[HEADER_LEN..], encode(&back, 1).unwrap()[HEADER_LEN..], "NaN-safe comparison");
    let tick = ExplorerTick {
        status: ExplorerStatus {
            tick: 3,
            state: ExplorerState::NoFrontier,
            goal_revision: 2,
            frontier_cells: 9,
        },
        goal: None,
        path: None,
    };
    assert_eq!(decode::<ExplorerTick>(&encode(&tick, 1).unwrap(), None).unwrap().1, tick);
}

#[test]
fn true_pose_layout_is_the_documented_one() {
    let header = Header {
        schema_version: SCHEMA_VERSION,
        kind: MessageKind::TruePose,
        run_id: 0x0102_0304_0506_0708,
        tick: 5,
        sent_unix_ns: 9,
    };
    let bytes = encode_with_header(&truth(5), header).unwrap();
    assert_eq!(bytes.len(), HEADER_LEN + 8 + 3 * 8);
    assert_eq!(&bytes[0..4], b"EXPL");
    assert_eq!(&bytes[4..6], &SCHEMA_VERSION.to_le_bytes());
    assert_eq!(&bytes[6..8], &1u16.to_le_bytes());
    assert_eq!(&bytes[8..16], &0x0102_0304_0506_0708u64.to_le_bytes());
    assert_eq!(&bytes[16..24], &5u64.to_le_bytes());
    assert_eq!(&bytes[24..32], &9u64.to_le_bytes());
    assert_eq!(&bytes[32..40], &5u64.to_le_bytes());
    assert_eq!(&bytes[40..48], &1.5f64.to_le_bytes());
    assert_eq!(&bytes[48..56], &(-2.0f64).to_le_bytes());
    assert_eq!(&bytes[56..64], &0.25f64.to_le_bytes());
}

#[test]
fn bad_payloads_are_rejected_with_their_reason() {
    let good = encode(&truth(3), 11).unwrap();
    assert!(matches!(decode::<TruePose>(&good[..10], None), Err(CodecError::Truncated { len: 10 })));
    assert!(matches!(decode::<TruePose>(&good[..40], None), Err(CodecError::Body { .. })));
    // A header and no body: the header is whole, the body is what is short.
    assert!(matches!(decode::<TruePose>(&good[..HEADER_LEN], None), Err(CodecError::Body { .. })));
    assert!(matches!(
        decode::<TruePose>(&good[..HEADER_LEN - 1], None),
        Err(CodecError::Truncated { len: 31 })
    ));
    let mut garbage = good.clone();
    garbage[0] = b'X';
    assert_eq!(decode::<TruePose>(&garbage, None).unwrap_err(), CodecError::BadMagic);
    let mut version = good.clone();
    version[4] = 99;
    assert!(matches!(decode::<TruePose>(&version, None), Err(CodecError::WrongVersion { found: 99, .. })));
    assert!(decode::<TruePose>(&good, Some(12)).unwrap_err().is_other_run());
    assert!(!decode::<TruePose>(&good[..10], Some(12)).unwrap_err().is_other_run());
    assert!(matches!(decode::<Odometry>(&good, None), Err(CodecError::WrongKind { .. })));
    let mut trailing = good.clone();
    trailing.extend_from_slice(&[0, 0, 0]);
    assert!(matches!(decode::<TruePose>(&trailing, None), Err(CodecError::TrailingBytes { extra: 3, .. })));
    let mut tick = good;
    tick[16] = 4;
    assert!(matches!(decode::<TruePose>(&tick, None), Err(CodecError::TickMismatch { header: 4, body: 3 })));
}

#[test]
fn random_bytes_behind_a_valid_header_never_panic_or_overallocate() {
    use rand::{Rng, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
    for kind in MessageKind::ALL {
        for len in [0usize, 1, 7, 8, 9, 16, 64, 300] {
            let mut bytes =
                Header { schema_version: SCHEMA_VERSION, kind, run_id: 0, tick: 0, sent_unix_ns: 0 }
                    .to_bytes()
                    .to_vec();
            bytes.extend((0..len).map(|_| rng.random::<u8>()));
            // A huge length prefix must fail on the limit, not allocate.
            let _ = decode::<Scan>(&bytes, None);
            let _ = decode::<MapUpdate>(&bytes, None);
            let _ = decode::<MapSnapshot>(&bytes, None);
            let _ = decode::<TrialSpec>(&bytes, None);
            let _ = decode::<NodeReport>(&bytes, None);
            let _ = decode::<ExplorerTick>(&bytes, None);
        }
    }
    let mut huge = Header {
        schema_version: SCHEMA_VERSION,
        kind: MessageKind::Scan,
        run_id: 0,
        tick: 0,
        sent_unix_ns: 0,
    }
    .to_bytes()
    .to_vec();
    huge.extend_from_slice(&[0u8; 28]);
    huge.extend_from_slice(&u64::MAX.to_le_bytes());
    assert!(matches!(decode::<Scan>(&huge, None), Err(CodecError::Body { .. })));
}

#[test]
fn latency_percentiles_use_nearest_rank() {
    let mut v: Vec<f64> = (1..=100).map(f64::from).collect();
    let s = LatencySummary::of(&mut v);
    assert_eq!((s.count, s.median_us, s.p99_us, s.max_us), (100, 50.0, 99.0, 100.0));
    assert_eq!(LatencySummary::of(&mut []), LatencySummary::default());
}

#[test]
fn body_sizes_are_the_documented_ones() {
    use crate::message::{TrialState, TrialStatus};
    let body = |bytes: Vec<u8>| bytes.len() - HEADER_LEN;
    let scan = Scan {
        tick: 1,
        angle_min_rad: 0.0,
        angle_increment_rad: 0.0,
        range_max_m: 8.0,
        ranges_m: vec![1.0; 181],
    };
    assert_eq!(body(encode(&scan, 0).unwrap()), 760);
    let status = TrialStatus {
        tick: 1,
        sim_time_s: 0.1,
        path_length_m: 0.0,
        goals: 0,
        coverage: 0.0,
        registration_failures: 0,
        state: TrialState::Running,
    };
    assert_eq!(body(encode(&status, 0).unwrap()), 48);
    let finished =
        TrialStatus { state: TrialState::Finished(crate::message::Termination::TimeCap), ..status };
    let bytes = encode(&finished, 0).unwrap();
    assert_eq!(body(bytes.clone()), 52);
    assert_eq!(&bytes[HEADER_LEN + 44..], &[1, 0, 0, 0, 1, 0, 0, 0]);
    let estimate = PoseEstimate { tick: 1, pose_in_map: Pose2::default(), registration_failures: 2 };
    assert_eq!(body(encode(&estimate, 0).unwrap()), 40);
    assert_eq!(body(encode(&StartSignal { nodes: 4 }, 0).unwrap()), 4);
    let status =
        ExplorerStatus { tick: 1, state: ExplorerState::Exploring, goal_revision: 0, frontier_cells: 0 };
    let tick = ExplorerTick { status, goal: None, path: None };
    assert_eq!(body(encode(&tick, 0).unwrap()), 22);
}

#[test]
fn rejections_are_counted_under_their_own_reason() {
    let good = encode(&truth(3), 11).unwrap();
    let mut version = good.clone();
    version[4] = 99;
    let mut unknown = good.clone();
    unknown[6] = 200;
    let mut counts = RejectCounts::default();
    for bytes in [&good[..10], &version[..], &unknown[..]] {
        counts.count(&decode::<TruePose>(bytes, None).unwrap_err());
    }
    counts.count(&decode::<Odometry>(&good, None).unwrap_err());
    counts.count(&decode::<TruePose>(&good, Some(12)).unwrap_err());
    let expected = RejectCounts {
        undecodable: 1,
        wrong_version: 1,
        wrong_kind: 2,
        other_run: 1,
        duplicate: 0,
        stale: 0,
    };
    assert_eq!(counts, expected);
    assert_eq!(counts.total(), 5);
    counts.duplicate = 2;
    counts.stale = 3;
    assert_eq!(counts.total(), 10);
    let mut sum = RejectCounts { undecodable: 10, ..RejectCounts::default() };
    sum.add(&counts);
    let total = RejectCounts {
        undecodable: 11,
        wrong_version: 1,
        wrong_kind: 2,
        other_run: 1,
        duplicate: 2,
        stale: 3,
    };
    assert_eq!(sum, total);
}

/// Every kind's number and name are the ones PROTOCOL.md's table gives (the names also appear
/// in rejection messages).
#[test]
fn kind_numbers_and_names_are_the_documented_ones() {
    let protocol = include_str!("../../PROTOCOL.md");
    for kind in MessageKind::ALL {
        let row = format!("| {} | `{}` |", kind as u16, kind.as_str());
        assert!(protocol.contains(&row), "PROTOCOL.md lacks {row}");
        assert_eq!(MessageKind::from_u16(kind as u16), Some(kind));
    }
    assert_eq!(MessageKind::from_u16(0), None);
    assert_eq!(MessageKind::from_u16(15), None);
    let good = encode(&truth(3), 11).unwrap();
    let e = decode::<Odometry>(&good, None).unwrap_err();
    assert_eq!(e.to_string(), "expected a Odometry payload, got TruePose");
}

/// The send time is the wall clock in nanoseconds since the epoch (after 2020-09-13, when it
/// passed 1.6·10¹⁸), and `encode` stamps it into the header.
#[test]
fn the_send_time_is_the_wall_clock_in_nanoseconds() {
    let before = unix_time_ns();
    assert!(before > 1_600_000_000_000_000_000, "{before}");
    let bytes = encode(&truth(1), 0).unwrap();
    let sent = Header::parse(&bytes).unwrap().sent_unix_ns;
    assert!(sent >= before && sent <= unix_time_ns(), "{before} {sent}");
}

/// `encode_with_header` writes the message's own kind whatever the header it is given says.
#[test]
fn the_header_carries_the_message_s_own_kind() {
    let header = Header {
        schema_version: SCHEMA_VERSION,
        kind: MessageKind::Scan,
        run_id: 2,
        tick: 4,
        sent_unix_ns: 0,
    };
    let bytes = encode_with_header(&truth(4), header).unwrap();
    assert_eq!(Header::parse(&bytes).unwrap(), Header { kind: MessageKind::TruePose, ..header });
    assert_eq!(decode::<TruePose>(&bytes, Some(2)).unwrap().1, truth(4));
}

/// The codec fuzzer's seeds (`fuzz/seeds/codec/`) are messages of this schema version that decode
/// as the kind their header names, so that the fuzzer starts past the version check.
#[test]
fn the_fuzzer_s_codec_seeds_are_current_messages() {
    use crate::message::{Decision, Scan, TrialStatus, TruePose};
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("fuzz/seeds/codec");
    let mut seen = Vec::new();
    for entry in std::fs::read_dir(&dir).expect("the seeds") {
        let path = entry.expect("an entry").path();
        let bytes = std::fs::read(&path).expect("a seed");
        let header = Header::parse(&bytes).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        let decoded = match header.kind {
            MessageKind::TruePose => decode::<TruePose>(&bytes, None).map(|_| ()),
            MessageKind::Scan => decode::<Scan>(&bytes, None).map(|_| ()),
            MessageKind::TrialStatus => decode::<TrialStatus>(&bytes, None).map(|_| ()),
            MessageKind::TrialSpec => decode::<TrialSpec>(&bytes, None).map(|_| ()),
            MessageKind::StartSignal => decode::<StartSignal>(&bytes, None).map(|_| ()),
            MessageKind::Decision => decode::<Decision>(&bytes, None).map(|_| ()),
            other => panic!("{}: no check for {other:?}", path.display()),
        };
        decoded.unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        seen.push(header.kind);
    }
    assert!(seen.len() >= 6 && seen.contains(&MessageKind::Decision), "{seen:?}");
}
