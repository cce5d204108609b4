//! Benchmarks shared by `explore bench` and `cargo bench`. Each one checks its answer before it
//! is timed: the kernels run on a world's own grid at its native resolution; the SLAM back end on
//! synthetic inputs ([`run_back_end`]); whole exploration ticks against the world's size
//! ([`run_scaling`]).

mod back_end;
mod kernels;
mod registration;
mod scaling;
pub(crate) mod synthetic;

pub use back_end::{BackEndReport, run_back_end};
pub use kernels::{BenchError, KernelReport, run_kernels};
pub use registration::{PairRegistration, offsets_up_to_20cm_5deg, register_scan_pairs};
pub use scaling::{
    BLOCK_SIDE_M, SCALING_BLOCKS_DEFAULT, SCALING_RESOLUTION_M, SCALING_TICKS_DEFAULT, ScalingPoint,
    office_blocks, run_scaling,
};
