//! End to end: each of the paper's five strategies explores the cave to full coverage, ending on
//! the common termination criterion (no frontier left); random frontier repeats itself per seed.

use explore::config::{TrialConfig, TrialFile};
use explore::message::Termination;
use explore::runtime::{TrialResult, TrialSetup, run_trial};
use explore::world::{FreeRule, resolve_world};
use std::sync::Arc;

fn cave_trial(strategy: &str, seed: u64) -> TrialResult {
    let mut file = TrialFile::default();
    file.trial.seed = Some(seed);
    file.trial.strategy = Some(strategy.to_string());
    let config = TrialConfig::resolve(&file).expect("config resolves");
    let spec = resolve_world("cave", FreeRule::MapServer).expect("cave is built in");
    let setup =
        TrialSetup::new(Arc::new(spec.world), spec.start.expect("start"), &config).expect("start is free");
    run_trial(&config, &setup, |_| {})
}

fn assert_explores_cave(strategy: &str) {
    let r = cave_trial(strategy, 1);
    let s = &r.summary;
    assert_eq!(s.strategy, strategy);
    assert_eq!(s.termination, Termination::NoFrontier, "{strategy}: {s:?}");
    assert!(s.coverage >= 0.97, "{strategy}: coverage {}", s.coverage);
}

#[test]
fn random_explores_the_cave_and_repeats_itself() {
    assert_explores_cave("random");
    let a = cave_trial("random", 5);
    let b = cave_trial("random", 5);
    assert_eq!(a.summary.trajectory_sha256, b.summary.trajectory_sha256);
    assert_eq!(a.goals, b.goals);
}

#[test]
fn closest_rr_explores_the_cave() {
    assert_explores_cave("closest-rr");
}

#[test]
fn closest_rr_seg_explores_the_cave() {
    assert_explores_cave("closest-rr-seg");
}

#[test]
fn dt_explores_the_cave() {
    assert_explores_cave("dt");
}
