//! End to end: the closest-frontier strategy explores the Stage cave (Holz et al. 2010, Table 1)
//! until no frontier is left, deterministically.

use explore::config::{TrialConfig, TrialFile};
use explore::message::Termination;
use explore::runtime::{TrialResult, TrialSetup, run_trial};
use explore::world::{FreeRule, resolve_world};
use std::sync::Arc;

fn cave_trial(seed: u64) -> TrialResult {
    let mut file = TrialFile::default();
    file.trial.seed = Some(seed);
    let config = TrialConfig::resolve(&file).expect("default config resolves");
    let spec = resolve_world("cave", FreeRule::MapServer).expect("cave is built in");
    let start = spec.start.expect("cave has a start pose");
    let setup = TrialSetup::new(Arc::new(spec.world), start, &config).expect("start is free");
    run_trial(&config, &setup, |_| {})
}

#[test]
fn cave_is_explored_to_full_coverage_and_deterministically() {
    let a = cave_trial(1);
    let s = &a.summary;
    assert_eq!(s.termination, Termination::NoFrontier, "{s:?}");
    assert!(s.coverage >= 0.97, "coverage {}", s.coverage);
    // The paper's closest-frontier path on the cave is 73.71 ± 1.00 m (Table 1); ours must be of
    // that order, not a degenerate run.
    assert!((40.0..120.0).contains(&s.path_length_m), "path length {}", s.path_length_m);
    // The path length is the true trajectory's length, summed here independently.
    let summed: f64 = a
        .trajectory
        .windows(2)
        .map(|w| w[0].true_pose_in_world.position().distance_m(w[1].true_pose_in_world.position()))
        .sum();
    assert!((summed - s.path_length_m).abs() < 1e-6, "summed {summed} m, reported {} m", s.path_length_m);
    assert!(s.goals > 3);
    assert_eq!(s.trajectory_sha256.len(), 64);

    let again = cave_trial(1);
    assert_eq!(again.summary.trajectory_sha256, s.trajectory_sha256, "same seed, different trajectory");
    assert_eq!(again.summary.path_length_m, s.path_length_m);
    assert_eq!(again.goals, a.goals);

    let other = cave_trial(2);
    assert_ne!(other.summary.trajectory_sha256, s.trajectory_sha256, "noise is on: seeds must differ");
}
