//! Frontier-based exploration after Holz, Basilico, Amigoni and Behnke, "Evaluating the Efficiency
//! of Frontier-based Exploration Strategies" (ISR/ROBOTIK 2010).
//!
//! The algorithms (grid, planning, strategies, the simulated world) do no I/O and link neither
//! zenoh nor tokio; nodes are a state plus a step function from input messages to output
//! messages, and runtimes move the messages.

pub mod bench;
pub mod codec;
pub mod config;
pub mod error_text;
pub mod evaluation;
pub mod experiment;
#[cfg(feature = "zenoh")]
pub mod experiment_remote;
pub mod geometry;
pub mod grid;
pub mod key_segment;
pub mod launch;
pub mod mapping;
pub mod message;
pub mod nodes;
pub mod output;
pub mod percentile;
pub mod process;
pub mod recording;
pub mod runtime;
pub mod segmentation;
pub mod slam;
pub mod strategy;
#[cfg(feature = "zenoh")]
pub mod transport;
pub mod trial_keys;
pub mod world;
