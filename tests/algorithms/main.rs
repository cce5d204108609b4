//! The integration tests that need no Zenoh session, in one test binary: one link instead of one
//! per file, and their tests run side by side. Each module is one area; `cargo test --test
//! algorithms <module>::` runs one of them.

#[path = "../common/mod.rs"]
mod common;
#[cfg(feature = "foxglove")]
#[path = "../common/foxglove_client.rs"]
mod foxglove_client;

mod cave_exploration;
mod cli_errors;
mod decision_theoretic;
mod decisions;
mod drive_footprint;
mod experiment_errors;
mod experiment_missing;
mod experiment_report;
mod experiment_supervisor;
mod floorplan;
#[cfg(feature = "foxglove")]
mod foxglove_live;
mod properties;
mod recording;
mod repetitive_rechecking;
mod replay;
mod run_outputs;
mod segmentation;
mod slam;
mod slam_corridor;
mod slam_robustness;
mod strategies_cave;
mod strategy_rules;
mod stuck_recovery;
mod viewpoint_revisits;
