//! Benchmarks shared by `explore bench` and `cargo bench`. Each one checks its answer before it
//! is timed: the kernels run on a world's own grid at its native resolution; the SLAM back end on
//! synthetic inputs ([`run_back_end`]).

mod back_end;
mod kernels;
mod registration;
pub(crate) mod synthetic;

pub use back_end::{BackEndReport, run_back_end};
pub use kernels::{BenchError, KernelReport, run_kernels};
pub use registration::{PairRegistration, offsets_up_to_20cm_5deg, register_scan_pairs};
