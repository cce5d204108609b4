//! Kernel benchmarks shared by `explore bench` and `cargo bench`. Each kernel runs on a world's
//! own grid at its native resolution and checks its answer before it is timed.

mod kernels;
mod registration;

pub use kernels::{BenchError, KernelReport, run_kernels};
pub use registration::{PairRegistration, offsets_up_to_20cm_5deg, register_scan_pairs};
