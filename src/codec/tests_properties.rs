//! Property tests of the codec (issue 15): every kind round-trips arbitrary values bit for bit,
//! and any bytes behind a valid header of any kind decode to an error value or to a message that
//! encodes back to exactly those bytes (the encoding is canonical), never to a panic. A fixed seed
//! and a bounded number of cases: CI runs the same cases every time.

use super::*;
use crate::geometry::{Pose2, WorldPoint};
use crate::grid::{CellCounts, CellIndex, GridGeometry};
use crate::message::{
    CellRun, CellUpdate, DecisionCandidate, DtDecisionTerms, ExplorerState, ExplorerStatus, GoalReason,
    LabelRun, Path, RebasedInsertion, ScanInsertion, SegmentLabels, Termination, TrialState,
};
use crate::nodes::LocalizationStats;
use crate::slam::{FirstRegistration, HeadingReferenceStats, SlamStats};
use proptest::collection::vec;
use proptest::prelude::*;
use proptest::test_runner::{Config, RngAlgorithm, RngSeed};

fn config() -> Config {
    Config {
        cases: 256,
        rng_algorithm: RngAlgorithm::ChaCha,
        rng_seed: RngSeed::Fixed(15),
        failure_persistence: None,
        ..Config::default()
    }
}

/// Any bit pattern: NaN payloads, infinities, signed zeros and subnormals must survive too.
fn f64_bits() -> impl Strategy<Value = f64> {
    any::<u64>().prop_map(f64::from_bits)
}

fn f32_bits() -> impl Strategy<Value = f32> {
    any::<u32>().prop_map(f32::from_bits)
}

fn pose() -> impl Strategy<Value = Pose2> {
    (f64_bits(), f64_bits(), f64_bits()).prop_map(|(x_m, y_m, theta_rad)| Pose2 { x_m, y_m, theta_rad })
}

fn point() -> impl Strategy<Value = WorldPoint> {
    (f64_bits(), f64_bits()).prop_map(|(x_m, y_m)| WorldPoint { x_m, y_m })
}

fn scan() -> impl Strategy<Value = Scan> {
    (any::<u64>(), f64_bits(), f64_bits(), f32_bits(), vec(f32_bits(), 0..200)).prop_map(
        |(tick, angle_min_rad, angle_increment_rad, range_max_m, ranges_m)| Scan {
            tick,
            angle_min_rad,
            angle_increment_rad,
            range_max_m,
            ranges_m,
        },
    )
}

fn counts() -> impl Strategy<Value = CellCounts> {
    (any::<u32>(), any::<u32>()).prop_map(|(hits, misses)| CellCounts { hits, misses })
}

fn map_update() -> impl Strategy<Value = MapUpdate> {
    let rebase = vec(
        (any::<u64>(), pose()).prop_map(|(tick, p)| RebasedInsertion { tick, sensor_pose_in_map: p }),
        0..4,
    );
    let insertions = vec(
        (pose(), scan()).prop_map(|(p, scan)| ScanInsertion { sensor_pose_in_map: p, scan: scan.into() }),
        0..3,
    );
    let cells = vec(
        (any::<u32>(), counts()).prop_map(|(flat_index, counts)| CellUpdate { flat_index, counts }),
        0..4,
    );
    (any::<u64>(), rebase, insertions, cells).prop_map(|(tick, rebase, insertions, cells)| MapUpdate {
        tick,
        rebase,
        insertions,
        cells,
    })
}

fn goal(tick: Tick) -> impl Strategy<Value = Goal> {
    let reason = prop_oneof![
        Just(GoalReason::NewGoal),
        Just(GoalReason::Recheck),
        Just(GoalReason::Replan),
        Just(GoalReason::SegmentPreference)
    ];
    (any::<u32>(), any::<i32>(), any::<i32>(), point(), f64_bits(), reason).prop_map(
        move |(revision, x, y, goal_in_map, path_cost_m, reason)| Goal {
            tick,
            revision,
            goal_cell: CellIndex { x, y },
            goal_in_map,
            path_cost_m,
            reason,
        },
    )
}

fn decision() -> impl Strategy<Value = Decision> {
    let reason = || {
        prop_oneof![
            Just(GoalReason::NewGoal),
            Just(GoalReason::Recheck),
            Just(GoalReason::Replan),
            Just(GoalReason::SegmentPreference)
        ]
    };
    let candidate = (any::<i32>(), any::<i32>(), point(), f64_bits(), proptest::option::of(any::<bool>()))
        .prop_flat_map(|(x, y, point_in_map, path_cost_m, in_robot_segment)| {
            (proptest::option::of(f64_bits()), proptest::option::of(f64_bits())).prop_map(
                move |(gain_nats, utility)| DecisionCandidate {
                    cell: CellIndex { x, y },
                    point_in_map,
                    path_cost_m,
                    in_robot_segment,
                    gain_nats,
                    utility,
                },
            )
        });
    let dt = (f64_bits(), any::<u32>(), any::<u32>(), any::<u32>(), any::<bool>()).prop_map(
        |(lambda_per_m, candidates, attempts, scored, fell_back_to_closest)| DtDecisionTerms {
            lambda_per_m,
            candidates,
            attempts,
            scored,
            fell_back_to_closest,
        },
    );
    let cell = || (any::<i32>(), any::<i32>()).prop_map(|(x, y)| CellIndex { x, y });
    let run = (cell(), any::<u32>()).prop_map(|(first, cells)| CellRun { first, cells });
    let segments = (cell(), any::<u32>(), any::<u32>(), any::<u32>(), any::<u32>()).prop_flat_map(
        |(corner, width_cells, height_cells, robot_label, segment_count)| {
            vec((any::<u32>(), any::<u32>()).prop_map(|(label, cells)| LabelRun { label, cells }), 0..6)
                .prop_map(move |runs| SegmentLabels {
                    corner,
                    width_cells,
                    height_cells,
                    robot_label,
                    segment_count,
                    runs,
                })
        },
    );
    (
        (any::<u64>(), reason(), proptest::option::of(reason()), pose(), any::<u32>(), any::<u32>()),
        (vec(candidate, 0..12), proptest::option::of(dt)),
        (vec(run, 0..8), vec(cell(), 0..4), f64_bits(), proptest::option::of(segments)),
    )
        .prop_map(
            |(
                (tick, trigger, choice, robot_in_map, frontier_cells, unobservable_cells),
                (candidates, dt),
                (frontier, unobservable_centres, unobservable_radius_m, segments),
            )| {
                Decision {
                    tick,
                    trigger,
                    choice,
                    robot_in_map,
                    frontier_cells,
                    unobservable_cells,
                    frontier,
                    unobservable_centres,
                    unobservable_radius_m,
                    chosen: candidates.first().copied(),
                    candidates,
                    dt,
                    segments,
                }
            },
        )
}

fn explorer_tick() -> impl Strategy<Value = ExplorerTick> {
    let state = prop_oneof![
        Just(ExplorerState::Exploring),
        Just(ExplorerState::NoFrontier),
        Just(ExplorerState::Stuck)
    ];
    (any::<u64>(), state, any::<u32>(), any::<u32>()).prop_flat_map(
        |(tick, state, goal_revision, frontier_cells)| {
            let path = (any::<u32>(), vec(point(), 0..20))
                .prop_map(move |(revision, waypoints_in_map)| Path { tick, revision, waypoints_in_map });
            (proptest::option::of(goal(tick)), proptest::option::of(path)).prop_map(move |(goal, path)| {
                ExplorerTick {
                    status: ExplorerStatus { tick, state, goal_revision, frontier_cells },
                    goal,
                    path,
                }
            })
        },
    )
}

fn trial_status() -> impl Strategy<Value = TrialStatus> {
    let state = prop_oneof![
        Just(TrialState::Running),
        proptest::sample::select(Termination::ALL.to_vec()).prop_map(TrialState::Finished)
    ];
    (any::<u64>(), f64_bits(), f64_bits(), any::<u32>(), f64_bits(), any::<u64>(), state).prop_map(
        |(tick, sim_time_s, path_length_m, goals, coverage, registration_failures, state)| TrialStatus {
            tick,
            sim_time_s,
            path_length_m,
            goals,
            coverage,
            registration_failures,
            state,
        },
    )
}

fn trial_spec() -> impl Strategy<Value = TrialSpec> {
    (any::<u64>(), any::<String>(), any::<String>(), pose(), any::<String>()).prop_map(
        |(run_id, trial, robot, start_pose_in_world, config_json)| TrialSpec {
            run_id,
            trial,
            robot,
            start_pose_in_world,
            config_json,
        },
    )
}

fn node_report() -> impl Strategy<Value = NodeReport> {
    let heading = (proptest::option::of(f64_bits()), any::<u64>()).prop_map(
        |(reference_deg, registrations_with_prior)| HeadingReferenceStats {
            reference_deg,
            registrations_with_prior,
        },
    );
    let first_registration =
        proptest::option::of((any::<u64>(), f64_bits(), f64_bits(), f64_bits()).prop_map(
            |(tick, travelled_m, turned_deg, heading_sigma_deg)| FirstRegistration {
                tick,
                travelled_m,
                turned_deg,
                heading_sigma_deg,
            },
        ));
    let counts = (any::<u64>(), any::<u64>(), f64_bits());
    let slam = (counts, first_registration, vec((any::<u64>(), pose()), 0..5), heading).prop_map(
        |(
            (registrations, novel_scans, longest_dead_reckoning_m),
            first_registration,
            trajectory,
            heading,
        )| SlamStats {
            registrations,
            novel_scans,
            longest_dead_reckoning_m,
            first_registration,
            optimized_trajectory: trajectory,
            heading_reference: heading,
            ..SlamStats::default()
        },
    );
    let localization = proptest::option::of(
        (any::<u64>(), proptest::option::of(slam))
            .prop_map(|(invalid_readings, slam)| LocalizationStats { invalid_readings, slam }),
    );
    let rejected = vec(any::<u64>(), 7).prop_map(|v| RejectCounts {
        undecodable: v[0],
        wrong_version: v[1],
        wrong_kind: v[5],
        other_run: v[2],
        duplicate: v[3],
        stale: v[4],
        unauthenticated: v[6],
    });
    let latency = (any::<u64>(), f64_bits(), f64_bits(), f64_bits())
        .prop_map(|(count, median_us, p99_us, max_us)| LatencySummary { count, median_us, p99_us, max_us });
    let counts = (vec(any::<u64>(), 7), any::<u32>());
    (any::<String>(), counts, f64_bits(), f64_bits(), localization, rejected, latency).prop_map(
        |(node, (n, peer_links), step_total_ms, step_max_ms, localization, rejected, input_latency)| {
            NodeReport {
                node,
                last_tick: n[0],
                ticks_stepped: n[1],
                step_total_ms,
                step_max_ms,
                plans: n[2],
                stuck_events: n[3],
                blocked_moves: n[4],
                localization,
                rejected,
                input_latency,
                vm_rss_kib: n[5],
                vm_hwm_kib: n[6],
                peer_links,
            }
        },
    )
}

fn map_snapshot() -> impl Strategy<Value = MapSnapshot> {
    (any::<u64>(), any::<u64>(), point(), f64_bits(), any::<u32>(), any::<u32>(), vec(counts(), 0..50))
        .prop_map(|(tick, updates_applied, origin, resolution_m, width, height, counts)| MapSnapshot {
            tick,
            updates_applied,
            geometry: GridGeometry { origin, resolution_m, width, height },
            counts,
        })
}

/// `message` encoded under a header with the given run and send time decodes to a message that
/// encodes back to the same bytes, with the same header.
fn round_trips<M: WireMessage>(message: &M, run_id: u64, sent_unix_ns: u64) -> Result<(), TestCaseError> {
    let header = Header {
        schema_version: SCHEMA_VERSION,
        kind: M::KIND,
        run_id,
        tick: message.wire_tick(),
        sent_unix_ns,
    };
    let key = TrialKey::from_bytes([run_id as u8; TRIAL_KEY_LEN]);
    let seal = Seal::Key(&key);
    let bytes = encode_with_header(message, header, seal).map_err(|e| TestCaseError::fail(e.to_string()))?;
    let (back_header, back) = decode::<M>(&bytes, Some(run_id), Verify::Key(&key))
        .map_err(|e| TestCaseError::fail(e.to_string()))?;
    prop_assert_eq!(back_header, header);
    let again = encode_with_header(&back, header, seal).map_err(|e| TestCaseError::fail(e.to_string()))?;
    prop_assert_eq!(again, bytes, "{} does not round-trip bit for bit", M::KIND.as_str());
    Ok(())
}

/// Whatever `bytes` hold, decoding them as `M` without checking the tag gives an error value or
/// a message that encodes back to exactly `bytes` (header included; the tag is not the decoder's).
fn rejected_or_canonical<M: WireMessage>(bytes: &[u8]) -> Result<(), TestCaseError> {
    match decode::<M>(bytes, None, Verify::Unchecked) {
        Err(e) => {
            // An error value that says what is wrong, not a catch-all.
            prop_assert!(!e.to_string().is_empty());
        }
        Ok((header, message)) => {
            let again = encode_with_header(&message, header, Seal::Unsealed)
                .map_err(|e| TestCaseError::fail(e.to_string()))?;
            let n = bytes.len() - TAG_LEN;
            prop_assert_eq!(
                &again[..n],
                &bytes[..n],
                "{} decoded from bytes it does not encode to",
                M::KIND.as_str()
            );
        }
    }
    Ok(())
}

/// [`rejected_or_canonical`] for the kind in the header of `bytes` (the body decoder of that kind
/// is the one reached), and a [`CodecError::WrongKind`] for every other kind.
fn check_every_decoder(bytes: &[u8]) -> Result<(), TestCaseError> {
    // A payload too short for the tag is truncated whatever its kind.
    let kind = Header::parse(bytes).ok().filter(|_| bytes.len() >= HEADER_LEN + TAG_LEN).map(|h| h.kind);
    macro_rules! each {
        ($($t:ty),*) => {$(
            if kind == Some(<$t as WireMessage>::KIND) {
                rejected_or_canonical::<$t>(bytes)?;
            } else if kind.is_some() {
                prop_assert!(
                    matches!(decode::<$t>(bytes, None, Verify::Unchecked), Err(CodecError::WrongKind { .. })),
                    "a {:?} payload decoded as {}", kind, <$t as WireMessage>::KIND.as_str()
                );
            } else {
                prop_assert!(decode::<$t>(bytes, None, Verify::Unchecked).is_err());
            }
        )*};
    }
    each!(
        TruePose,
        Odometry,
        Scan,
        PoseEstimate,
        MapUpdate,
        ExplorerTick,
        Goal,
        VelocityCommand,
        TrialStatus,
        TrialSpec,
        StartSignal,
        NodeReport,
        MapSnapshot,
        Decision
    );
    Ok(())
}

/// One valid payload of every kind, from the strategies above.
fn any_payload() -> impl Strategy<Value = Vec<u8>> {
    fn enc<M: WireMessage>(m: M) -> Vec<u8> {
        encode_with_header(
            &m,
            Header {
                schema_version: SCHEMA_VERSION,
                kind: M::KIND,
                run_id: 7,
                tick: m.wire_tick(),
                sent_unix_ns: 0,
            },
            Seal::Key(&TrialKey::from_bytes([7; TRIAL_KEY_LEN])),
        )
        .unwrap_or_default()
    }
    prop_oneof![
        (any::<u64>(), pose()).prop_map(|(tick, p)| enc(TruePose { tick, true_pose_in_world: p })),
        (any::<u64>(), pose()).prop_map(|(tick, p)| enc(Odometry { tick, pose_in_odom: p })),
        scan().prop_map(enc),
        (any::<u64>(), pose(), any::<u64>()).prop_map(|(tick, p, f)| enc(PoseEstimate {
            tick,
            pose_in_map: p,
            registration_failures: f
        })),
        map_update().prop_map(enc),
        explorer_tick().prop_map(enc),
        any::<u64>().prop_flat_map(goal).prop_map(enc),
        (any::<u64>(), f64_bits(), f64_bits()).prop_map(|(tick, linear_m_s, angular_rad_s)| enc(
            VelocityCommand { tick, linear_m_s, angular_rad_s }
        )),
        trial_status().prop_map(enc),
        trial_spec().prop_map(enc),
        any::<u32>().prop_map(|nodes| enc(StartSignal { nodes })),
        node_report().prop_map(enc),
        map_snapshot().prop_map(enc),
        decision().prop_map(enc),
    ]
}

/// What is done to a valid payload's body: a byte changed, the body cut, bytes inserted, or a
/// u64 written over (a length prefix that claims more, or less, than the body holds).
#[derive(Debug, Clone)]
enum Mutation {
    Flip { at: usize, xor: u8 },
    Truncate { keep: usize },
    Insert { at: usize, bytes: Vec<u8> },
    Overwrite { at: usize, value: u64 },
}

fn mutation() -> impl Strategy<Value = Mutation> {
    prop_oneof![
        (any::<usize>(), 1u8..).prop_map(|(at, xor)| Mutation::Flip { at, xor }),
        any::<usize>().prop_map(|keep| Mutation::Truncate { keep }),
        (any::<usize>(), vec(any::<u8>(), 1..16)).prop_map(|(at, bytes)| Mutation::Insert { at, bytes }),
        (any::<usize>(), prop_oneof![any::<u64>(), 0u64..1024, Just(u64::MAX), Just(1 << 27)])
            .prop_map(|(at, value)| Mutation::Overwrite { at, value }),
    ]
}

fn mutate(mut bytes: Vec<u8>, m: &Mutation) -> Vec<u8> {
    let body = bytes.len() - HEADER_LEN;
    let at = |i: usize, span: usize| HEADER_LEN + i % (span + 1);
    match m {
        Mutation::Flip { at: i, xor } if body > 0 => bytes[HEADER_LEN + i % body] ^= xor,
        Mutation::Flip { .. } => {}
        Mutation::Truncate { keep } => bytes.truncate(at(*keep, body)),
        Mutation::Insert { at: i, bytes: b } => {
            let i = at(*i, body);
            bytes.splice(i..i, b.iter().copied());
        }
        Mutation::Overwrite { at: i, value } if body >= 8 => {
            let i = at(*i, body - 8);
            bytes[i..i + 8].copy_from_slice(&value.to_le_bytes());
        }
        Mutation::Overwrite { .. } => {}
    }
    bytes
}

proptest! {
    #![proptest_config(config())]

    #[test]
    fn every_kind_round_trips_arbitrary_values_bit_for_bit(
        run_id in any::<u64>(),
        sent in any::<u64>(),
        truth in (any::<u64>(), pose()),
        odom in (any::<u64>(), pose()),
        scan in scan(),
        estimate in (any::<u64>(), pose(), any::<u64>()),
        update in map_update(),
        tick in explorer_tick(),
        goal in any::<u64>().prop_flat_map(goal),
        command in (any::<u64>(), f64_bits(), f64_bits()),
        status in trial_status(),
        spec in trial_spec(),
        nodes in any::<u32>(),
        report in node_report(),
        snapshot in map_snapshot(),
    ) {
        round_trips(&TruePose { tick: truth.0, true_pose_in_world: truth.1 }, run_id, sent)?;
        round_trips(&Odometry { tick: odom.0, pose_in_odom: odom.1 }, run_id, sent)?;
        round_trips(&scan, run_id, sent)?;
        let (t, p, f) = estimate;
        round_trips(&PoseEstimate { tick: t, pose_in_map: p, registration_failures: f }, run_id, sent)?;
        round_trips(&update, run_id, sent)?;
        round_trips(&tick, run_id, sent)?;
        round_trips(&goal, run_id, sent)?;
        let (t, linear_m_s, angular_rad_s) = command;
        round_trips(&VelocityCommand { tick: t, linear_m_s, angular_rad_s }, run_id, sent)?;
        round_trips(&status, run_id, sent)?;
        round_trips(&spec, run_id, sent)?;
        round_trips(&StartSignal { nodes }, run_id, sent)?;
        round_trips(&report, run_id, sent)?;
        round_trips(&snapshot, run_id, sent)?;
    }

    #[test]
    fn a_mutated_payload_of_any_kind_is_rejected_or_canonical(
        payload in any_payload(),
        mutations in vec(mutation(), 1..4),
    ) {
        prop_assert!(!payload.is_empty());
        check_every_decoder(&payload)?;
        let mutated = mutations.iter().fold(payload, mutate);
        check_every_decoder(&mutated)?;
    }

    #[test]
    fn random_bytes_behind_any_header_are_rejected_or_canonical(
        kind in proptest::sample::select(MessageKind::ALL.to_vec()),
        tick in prop_oneof![Just(0u64), any::<u64>()],
        body in vec(any::<u8>(), 0..400),
    ) {
        let mut bytes = Header { schema_version: SCHEMA_VERSION, kind, run_id: 0, tick, sent_unix_ns: 0 }
            .to_bytes()
            .to_vec();
        bytes.extend_from_slice(&body);
        check_every_decoder(&bytes)?;
    }

    #[test]
    fn a_mutated_payload_never_passes_its_key(
        payload in any_payload(),
        mutations in vec(mutation(), 1..4),
    ) {
        let key = TrialKey::from_bytes([7; TRIAL_KEY_LEN]);
        prop_assert!(authenticate(&payload, Verify::Key(&key)).is_ok());
        let mutated = mutations.iter().fold(payload.clone(), mutate);
        if mutated != payload {
            prop_assert!(authenticate(&mutated, Verify::Key(&key)).is_err());
        }
    }
}

/// A body decodes only within its own length: a string whose length prefix claims 128 MiB (under
/// the former fixed 256 MiB limit, which allocated that much before finding the body short) in a
/// 100-byte payload is an error at once.
#[test]
fn a_length_prefix_beyond_the_body_is_refused_before_allocating() {
    let spec = TrialSpec {
        run_id: 1,
        trial: "t".into(),
        robot: "r".into(),
        start_pose_in_world: Pose2::default(),
        config_json: "{}".into(),
    };
    let mut bytes = encode_with_header(
        &spec,
        Header {
            schema_version: SCHEMA_VERSION,
            kind: MessageKind::TrialSpec,
            run_id: 1,
            tick: 0,
            sent_unix_ns: 0,
        },
        Seal::Unsealed,
    )
    .unwrap();
    // The `trial` string's length prefix follows the run id.
    bytes[HEADER_LEN + 8..HEADER_LEN + 16].copy_from_slice(&(1u64 << 27).to_le_bytes());
    let err = decode::<TrialSpec>(&bytes, None, Verify::Unchecked).unwrap_err();
    assert!(matches!(&err, CodecError::Body { message, .. } if message.contains("LimitExceeded")), "{err}");
    // A body larger than the largest limit is refused whole.
    assert!(decode_body::<Vec<u8>>(&vec![0u8; BODY_LIMIT_BYTES + 1]).is_err());
}
