//! The published path lengths of Holz, Basilico, Amigoni and Behnke (2010), Tables 1–3: mean ±
//! standard deviation over 10 runs, in metres.

use crate::strategy::StrategyKind;
use StrategyKind::{Closest, ClosestRr, ClosestRrSeg, DecisionTheoretic as Dt, Random};

/// One published row.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PaperResult {
    /// Our name of the world.
    pub world: &'static str,
    pub strategy: StrategyKind,
    /// For `dt`: the number of samples n.
    pub dt_samples: Option<usize>,
    pub mean_m: f64,
    pub std_m: f64,
    /// Which table of the paper.
    pub table: &'static str,
}

/// Runs per strategy behind each published number (sec. 3.3: "measured over 10 runs").
pub const PAPER_RUNS: usize = 10;

const fn row(
    world: &'static str,
    strategy: StrategyKind,
    dt_samples: Option<usize>,
    mean_m: f64,
    std_m: f64,
    table: &'static str,
) -> PaperResult {
    PaperResult { world, strategy, dt_samples, mean_m, std_m, table }
}

/// Tables 1 (the open cave), 2 (the AVZ building) and 3 (the Stage hospital).
pub const PAPER_RESULTS: [PaperResult; 16] = [
    row("cave", Random, None, 102.84, 34.50, "Table 1"),
    row("cave", Closest, None, 73.71, 1.00, "Table 1"),
    row("cave", ClosestRr, None, 70.45, 0.97, "Table 1"),
    row("cave", ClosestRrSeg, None, 72.89, 5.77, "Table 1"),
    row("cave", Dt, Some(100), 100.01, 17.64, "Table 1"),
    row("cave", Dt, Some(500), 98.27, 11.76, "Table 1"),
    row("avz", Random, None, 601.51, 141.93, "Table 2"),
    row("avz", Closest, None, 382.07, 3.99, "Table 2"),
    row("avz", ClosestRr, None, 361.88, 3.01, "Table 2"),
    row("avz", ClosestRrSeg, None, 359.77, 12.91, "Table 2"),
    row("avz", Dt, Some(500), 447.68, 32.78, "Table 2"),
    row("hospital", Random, None, 669.17, 186.41, "Table 3"),
    row("hospital", Closest, None, 281.07, 3.82, "Table 3"),
    row("hospital", ClosestRr, None, 253.09, 3.12, "Table 3"),
    row("hospital", ClosestRrSeg, None, 221.37, 19.97, "Table 3"),
    row("hospital", Dt, Some(500), 312.68, 38.11, "Table 3"),
];

/// The published result for `strategy` (with `dt_samples` for `dt`) in `world`, if any.
pub fn paper_result(
    world: &str,
    strategy: StrategyKind,
    dt_samples: Option<usize>,
) -> Option<&'static PaperResult> {
    PAPER_RESULTS.iter().find(|r| {
        r.world == world && r.strategy == strategy && (r.dt_samples.is_none() || r.dt_samples == dt_samples)
    })
}

/// The paper's table for `world`, if it has one.
pub fn paper_table(world: &str) -> Option<&'static str> {
    PAPER_RESULTS.iter().find(|r| r.world == world).map(|r| r.table)
}
