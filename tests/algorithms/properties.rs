//! Property tests of the loaders a user hands files to (issue 15): map YAML + image, the trial
//! configuration and the experiment file, and the experiment wire format between a supervisor
//! and its workers. Valid input generated from the format's own rules loads to exactly what it
//! describes (the expected values are computed here from the rules, not by the loader); invalid
//! or mutated input gives an error value naming what is wrong, never a panic.
//!
//! A fixed seed and a bounded number of cases: CI runs the same cases every time.

mod config;
mod experiment;
mod map_loading;
/// The experiment wire format is part of the Zenoh-only remote workers.
#[cfg(feature = "zenoh")]
mod wire;

use proptest::test_runner::{Config, RngAlgorithm, RngSeed};

/// The runner's settings: `cases` per property, the same every run.
pub fn runner(cases: u32) -> Config {
    Config {
        cases,
        rng_algorithm: RngAlgorithm::ChaCha,
        rng_seed: RngSeed::Fixed(15),
        failure_persistence: None,
        ..Config::default()
    }
}

/// A float as TOML or YAML writes it (`nan`, `inf` and `-inf` in TOML's spelling).
pub fn toml_float(v: f64) -> String {
    if v.is_nan() {
        "nan".into()
    } else if v.is_infinite() {
        if v > 0.0 { "inf".into() } else { "-inf".into() }
    } else {
        format!("{v:?}")
    }
}
