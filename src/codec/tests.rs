//! Unit tests of the codec: bit-exact round trips, the header layout, body sizes and kind numbers that
//! `PROTOCOL.md` documents, bad payloads rejected and counted with their reason, and the fuzzer's seeds.

use super::*;
use crate::geometry::Pose2;
use crate::message::{ExplorerState, ExplorerStatus, ScanInsertion};

fn truth(tick: Tick) -> TruePose {
    TruePose { tick, true_pose_in_world: Pose2::new(1.5, -2.0, 0.25) }
}

fn key_bytes() -> [u8; TRIAL_KEY_LEN] {
    std::array::from_fn(|i| i as u8 ^ 0x5a)
}

/// The key of these tests.
fn key() -> TrialKey {
    TrialKey::from_bytes(key_bytes())
}

/// Sealed under [`key`].
fn enc<M: WireMessage>(message: &M, run_id: u64) -> Vec<u8> {
    encode(message, run_id, &key()).unwrap()
}

/// Checked against [`key`].
fn dec<M: WireMessage>(bytes: &[u8], run_id: Option<u64>) -> Result<(Header, M), CodecError> {
    decode(bytes, run_id, Verify::Key(&key()))
}

/// Not checked.
fn dec_unchecked<M: WireMessage>(bytes: &[u8]) -> Result<(Header, M), CodecError> {
    decode(bytes, None, Verify::Unchecked)
}

/// `bytes` with its last [`TAG_LEN`] bytes replaced by the tag of the rest under [`key`]: what a
/// sender holding the key would send with that header and body.
fn reseal(mut bytes: Vec<u8>) -> Vec<u8> {
    let n = bytes.len() - TAG_LEN;
    let tag = key().tag(&[&bytes[..n]]);
    bytes[n..].copy_from_slice(&tag);
    bytes
}

/// The body of a payload, without header and tag.
fn body_of(bytes: &[u8]) -> &[u8] {
    &bytes[HEADER_LEN..bytes.len() - TAG_LEN]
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
    let (h, back) = dec::<Scan>(&enc(&scan, 42), Some(42)).unwrap();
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
    let bytes = enc(&update, 1);
    let back = dec::<MapUpdate>(&bytes, None).unwrap().1;
    assert_eq!(body_of(&bytes), body_of(&enc(&back, 1)), "NaN-safe comparison");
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
    assert_eq!(dec::<ExplorerTick>(&enc(&tick, 1), None).unwrap().1, tick);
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
    let bytes = encode_with_header(&truth(5), header, Seal::Key(&key())).unwrap();
    assert_eq!(bytes.len(), HEADER_LEN + 8 + 3 * 8 + TAG_LEN);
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
    // The tag: HMAC-SHA256 of the 64 bytes before it, under the key.
    let mut mac = <hmac::Hmac<sha2::Sha256> as hmac::Mac>::new_from_slice(&key_bytes()).unwrap();
    hmac::Mac::update(&mut mac, &bytes[..64]);
    assert_eq!(&bytes[64..96], &hmac::Mac::finalize(mac).into_bytes()[..]);
    let unsealed = encode_with_header(&truth(5), header, Seal::Unsealed).unwrap();
    assert_eq!((&unsealed[..64], &unsealed[64..]), (&bytes[..64], &[0u8; TAG_LEN][..]));
}

/// A [`TrialAuth`] seals what [`encode`] seals with its run and key, and takes back
/// what it sealed; another run's payload it refuses.
#[test]
fn a_trial_auth_seals_and_opens_its_own_run_s_payloads() {
    let auth = TrialAuth::new(11, key());
    let sealed = auth.encode(&truth(3)).unwrap();
    // The same bytes but for the send time (and so the tag).
    let plain = enc(&truth(3), 11);
    assert_eq!((sealed.len(), &sealed[..24], body_of(&sealed)), (plain.len(), &plain[..24], body_of(&plain)));
    let (header, back) = auth.decode::<TruePose>(&sealed).unwrap();
    assert_eq!((header.run_id, header.tick, back), (11, 3, truth(3)));
    assert_eq!(auth.authenticate(&sealed).unwrap().body, body_of(&sealed));
    assert!(auth.decode::<TruePose>(&enc(&truth(3), 12)).is_err(), "another run's payload");
}

/// A map snapshot gives back the grid it was taken of, count for count; one whose counts do not
/// fill its geometry gives none.
#[test]
fn a_map_snapshot_gives_back_its_grid() {
    use crate::geometry::WorldPoint;
    use crate::grid::{GridGeometry, ReflectionGrid};
    let mut grid = ReflectionGrid::new(GridGeometry::new(WorldPoint::new(0.0, 0.0), 0.1, 20, 10));
    grid.integrate_beam(WorldPoint::new(0.35, 0.45), WorldPoint::new(1.72, 0.81), true);
    grid.integrate_beam(WorldPoint::new(0.35, 0.45), WorldPoint::new(0.51, 0.93), false);
    let snapshot = MapSnapshot::of(&grid, 7, 2);
    let back = snapshot.to_grid().expect("a whole snapshot");
    assert!(grid.counts().iter().any(|c| !c.is_unknown()));
    assert_eq!(back.counts(), grid.counts());
    let mut short = snapshot;
    short.counts.pop();
    assert!(short.to_grid().is_none());
}

/// `Header::parse` needs the header's 32 bytes and no more (the tag and the body are checked by
/// their own readers): exactly a header parses.
#[test]
fn exactly_a_header_s_bytes_parse() {
    let good = enc(&truth(3), 11);
    let header = Header::parse(&good[..HEADER_LEN]).expect("a header's 32 bytes");
    assert_eq!((header.kind, header.run_id, header.tick), (MessageKind::TruePose, 11, 3));
    assert!(matches!(Header::parse(&good[..HEADER_LEN - 1]), Err(CodecError::Truncated { len: 31 })));
}

/// The body limit is inclusive: a body of exactly [`BODY_LIMIT_BYTES`] decodes (a string of that
/// many bytes less its 8-byte length), one byte more is refused before bincode reads it.
#[test]
fn a_body_of_exactly_the_limit_decodes_and_one_byte_more_does_not() {
    let mut body = vec![b'a'; BODY_LIMIT_BYTES + 1];
    body[..8].copy_from_slice(&((BODY_LIMIT_BYTES - 8) as u64).to_le_bytes());
    let (text, used) = decode_body::<String>(&body[..BODY_LIMIT_BYTES]).expect("a body of exactly the limit");
    assert_eq!((text.len(), used), (BODY_LIMIT_BYTES - 8, BODY_LIMIT_BYTES));
    drop(text);
    assert!(matches!(decode_body::<String>(&body), Err(bincode::error::DecodeError::LimitExceeded)));
}

#[test]
fn bad_payloads_are_rejected_with_their_reason() {
    let good = enc(&truth(3), 11);
    assert!(matches!(dec::<TruePose>(&good[..10], None), Err(CodecError::Truncated { len: 10 })));
    assert!(matches!(dec::<TruePose>(&good[..HEADER_LEN - 1], None), Err(CodecError::Truncated { len: 31 })));
    // A header and no tag: too short to hold one.
    assert!(matches!(dec::<TruePose>(&good[..HEADER_LEN], None), Err(CodecError::Truncated { len: 32 })));
    let mut garbage = good.clone();
    garbage[0] = b'X';
    assert_eq!(dec::<TruePose>(&garbage, None).unwrap_err(), CodecError::BadMagic);
    let mut version = good.clone();
    version[4] = 99;
    assert!(matches!(dec::<TruePose>(&version, None), Err(CodecError::WrongVersion { found: 99, .. })));
    assert!(dec::<TruePose>(&good, Some(12)).unwrap_err().is_other_run());
    assert!(!dec::<TruePose>(&good[..10], Some(12)).unwrap_err().is_other_run());
    assert!(matches!(dec::<Odometry>(&good, None), Err(CodecError::WrongKind { .. })));
    // Sealed by the key's holder, malformed bodies are rejected for what is wrong with them.
    let mut short = good[..40].to_vec();
    short.extend_from_slice(&[0; TAG_LEN]);
    assert!(matches!(dec::<TruePose>(&reseal(short), None), Err(CodecError::Body { .. })));
    let mut trailing = good[..good.len() - TAG_LEN].to_vec();
    trailing.extend_from_slice(&[0, 0, 0]);
    trailing.extend_from_slice(&[0; TAG_LEN]);
    let trailing = reseal(trailing);
    assert!(matches!(dec::<TruePose>(&trailing, None), Err(CodecError::TrailingBytes { extra: 3, .. })));
    let mut tick = good.clone();
    tick[16] = 4;
    assert!(matches!(
        dec::<TruePose>(&reseal(tick), None),
        Err(CodecError::TickMismatch { header: 4, body: 3 })
    ));
}

/// Every byte of header and body is under the tag: a change anywhere, a payload cut short, one
/// sealed with another key or not sealed at all is `Unauthenticated` (unless the change breaks
/// the header first), and is not even decoded; `Verify::Unchecked` takes them all.
#[test]
fn a_payload_altered_anywhere_or_sealed_with_another_key_is_unauthenticated() {
    let good = enc(&truth(3), 11);
    assert_eq!(dec::<TruePose>(&good, Some(11)).unwrap().1, truth(3));
    for i in 8..good.len() {
        let mut altered = good.clone();
        altered[i] ^= 0x10;
        let e = dec::<TruePose>(&altered, Some(11)).unwrap_err();
        assert_eq!(e, CodecError::Unauthenticated { kind: "TruePose" }, "byte {i}");
    }
    let cut = &good[..good.len() - 1];
    assert!(matches!(dec::<TruePose>(cut, None), Err(CodecError::Unauthenticated { .. })));
    let other_key = encode(&truth(3), 11, &TrialKey::from_bytes([1; TRIAL_KEY_LEN])).unwrap();
    assert!(matches!(dec::<TruePose>(&other_key, None), Err(CodecError::Unauthenticated { .. })));
    let header = Header::parse(&good).unwrap();
    let unsealed = encode_with_header(&truth(3), header, Seal::Unsealed).unwrap();
    assert!(matches!(dec::<TruePose>(&unsealed, None), Err(CodecError::Unauthenticated { .. })));
    // Checked before the body: a payload of another kind that does not verify is unauthenticated.
    assert!(matches!(dec::<Odometry>(&other_key, None), Err(CodecError::Unauthenticated { .. })));
    for bytes in [&other_key, &unsealed, &good] {
        assert_eq!(dec_unchecked::<TruePose>(bytes).unwrap().1, truth(3));
    }
    let e = CodecError::Unauthenticated { kind: "Scan" }.to_string();
    assert!(e.contains("Scan") && e.contains("key"), "{e}");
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
            bytes.extend((0..len + TAG_LEN).map(|_| rng.random::<u8>()));
            // A huge length prefix must fail on the limit, not allocate.
            let _ = dec_unchecked::<Scan>(&bytes);
            let _ = dec_unchecked::<MapUpdate>(&bytes);
            let _ = dec_unchecked::<MapSnapshot>(&bytes);
            let _ = dec_unchecked::<TrialSpec>(&bytes);
            let _ = dec_unchecked::<NodeReport>(&bytes);
            let _ = dec_unchecked::<ExplorerTick>(&bytes);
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
    huge.extend_from_slice(&[0; TAG_LEN]);
    assert!(matches!(dec::<Scan>(&reseal(huge), None), Err(CodecError::Body { .. })));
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
    let body = |bytes: Vec<u8>| bytes.len() - HEADER_LEN - TAG_LEN;
    let scan = Scan {
        tick: 1,
        angle_min_rad: 0.0,
        angle_increment_rad: 0.0,
        range_max_m: 8.0,
        ranges_m: vec![1.0; 181],
    };
    assert_eq!(body(enc(&scan, 0)), 760);
    let status = TrialStatus {
        tick: 1,
        sim_time_s: 0.1,
        path_length_m: 0.0,
        goals: 0,
        coverage: 0.0,
        registration_failures: 0,
        state: TrialState::Running,
    };
    assert_eq!(body(enc(&status, 0)), 48);
    let finished =
        TrialStatus { state: TrialState::Finished(crate::message::Termination::TimeCap), ..status };
    let bytes = enc(&finished, 0);
    assert_eq!(body(bytes.clone()), 52);
    assert_eq!(&body_of(&bytes)[44..], &[1, 0, 0, 0, 1, 0, 0, 0]);
    let estimate = PoseEstimate { tick: 1, pose_in_map: Pose2::default(), registration_failures: 2 };
    assert_eq!(body(enc(&estimate, 0)), 40);
    assert_eq!(body(enc(&StartSignal { nodes: 4 }, 0)), 4);
    let status =
        ExplorerStatus { tick: 1, state: ExplorerState::Exploring, goal_revision: 0, frontier_cells: 0 };
    let tick = ExplorerTick { status, goal: None, path: None };
    assert_eq!(body(enc(&tick, 0)), 22);
}

#[test]
fn rejections_are_counted_under_their_own_reason() {
    let good = enc(&truth(3), 11);
    let mut version = good.clone();
    version[4] = 99;
    let mut unknown = good.clone();
    unknown[6] = 200;
    let mut counts = RejectCounts::default();
    for bytes in [&good[..10], &version[..], &unknown[..]] {
        counts.count(&dec::<TruePose>(bytes, None).unwrap_err());
    }
    counts.count(&dec::<Odometry>(&good, None).unwrap_err());
    counts.count(&dec::<TruePose>(&good, Some(12)).unwrap_err());
    let mut forged = good.clone();
    forged[16] = 9;
    counts.count(&dec::<TruePose>(&forged, Some(11)).unwrap_err());
    let expected = RejectCounts {
        undecodable: 1,
        wrong_version: 1,
        wrong_kind: 2,
        other_run: 1,
        duplicate: 0,
        stale: 0,
        unauthenticated: 1,
    };
    assert_eq!(counts, expected);
    assert_eq!(counts.total(), 6);
    counts.duplicate = 2;
    counts.stale = 3;
    assert_eq!(counts.total(), 11);
    let mut sum = RejectCounts { undecodable: 10, ..RejectCounts::default() };
    sum.add(&counts);
    let total = RejectCounts {
        undecodable: 11,
        wrong_version: 1,
        wrong_kind: 2,
        other_run: 1,
        duplicate: 2,
        stale: 3,
        unauthenticated: 1,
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
    assert_eq!(MessageKind::from_u16(20), None);
    let good = enc(&truth(3), 11);
    let e = dec::<Odometry>(&good, None).unwrap_err();
    assert_eq!(e.to_string(), "expected a Odometry payload, got TruePose");
}

/// The send time is the wall clock in nanoseconds since the epoch (after 2020-09-13, when it
/// passed 1.6·10¹⁸), and `encode` stamps it into the header.
#[test]
fn the_send_time_is_the_wall_clock_in_nanoseconds() {
    let before = unix_time_ns();
    assert!(before > 1_600_000_000_000_000_000, "{before}");
    let bytes = enc(&truth(1), 0);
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
    let bytes = encode_with_header(&truth(4), header, Seal::Key(&key())).unwrap();
    assert_eq!(Header::parse(&bytes).unwrap(), Header { kind: MessageKind::TruePose, ..header });
    assert_eq!(dec::<TruePose>(&bytes, Some(2)).unwrap().1, truth(4));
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
            MessageKind::TruePose => dec_unchecked::<TruePose>(&bytes).map(|_| ()),
            MessageKind::Scan => dec_unchecked::<Scan>(&bytes).map(|_| ()),
            MessageKind::TrialStatus => dec_unchecked::<TrialStatus>(&bytes).map(|_| ()),
            MessageKind::TrialSpec => dec_unchecked::<TrialSpec>(&bytes).map(|_| ()),
            MessageKind::StartSignal => dec_unchecked::<StartSignal>(&bytes).map(|_| ()),
            MessageKind::Decision => dec_unchecked::<Decision>(&bytes).map(|_| ()),
            other => panic!("{}: no check for {other:?}", path.display()),
        };
        decoded.unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        seen.push(header.kind);
    }
    assert!(seen.len() >= 6 && seen.contains(&MessageKind::Decision), "{seen:?}");
}

/// PROTOCOL.md's sizes of `SlamStats` and `LocalizationStats`: 298 + f + 32t bytes (306 + f + 32t
/// with a heading reference), f = 32 with a `first_registration`, t trajectory entries; and 9
/// more for the localization figures around them.
#[test]
fn slam_figures_are_the_size_the_protocol_gives() {
    use crate::nodes::LocalizationStats;
    use crate::slam::{FirstRegistration, HeadingReferenceStats, SlamStats};
    fn size<T: Serialize>(v: &T) -> usize {
        bincode::serde::encode_to_vec(v, bincode_config()).expect("encodes").len()
    }
    let mut slam = SlamStats::default();
    assert_eq!(size(&slam), 298);
    slam.first_registration = Some(FirstRegistration::default());
    assert_eq!(size(&slam), 298 + 32);
    slam.optimized_trajectory = vec![(1, Pose2::default()); 3];
    slam.heading_reference = HeadingReferenceStats { reference_deg: Some(0.5), registrations_with_prior: 1 };
    assert_eq!(size(&slam), 306 + 32 + 3 * 32);
    let stats = LocalizationStats { invalid_readings: 0, slam: Some(slam) };
    assert_eq!(size(&stats), 315 + 32 + 3 * 32);
    assert_eq!(size(&LocalizationStats { invalid_readings: 0, slam: None }), 9);
}
