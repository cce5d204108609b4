//! Entropy in nats of the reflection grid (Holz et al. 2010, sec. 3.2): of one binary cell, of one
//! grid cell from its counts, and of the whole map, whose expected decrease is a scan's gain.

use crate::grid::{CellCounts, ReflectionGrid};
use std::f64::consts::LN_2;

/// Entropy in nats of a cell with reflection probability `p`: `−p ln p − (1 − p) ln(1 − p)`,
/// 0 at `p = 0` and `p = 1`, `ln 2` at `p = 0.5`.
pub fn binary_entropy_nats(p: f64) -> f64 {
    if p <= 0.0 || p >= 1.0 { 0.0 } else { -(p * p.ln() + (1.0 - p) * (1.0 - p).ln()) }
}

/// Entropy in nats of one cell of the reflection grid: `ln 2` when unknown (the prior 0.5),
/// else [`binary_entropy_nats`] of `#hits / (#hits + #misses)` (in `f64`).
pub fn cell_entropy_nats(counts: CellCounts) -> f64 {
    if counts.is_unknown() {
        return LN_2;
    }
    let hits = f64::from(counts.hits);
    binary_entropy_nats(hits / (hits + f64::from(counts.misses)))
}

/// Entropy in nats of the whole grid, `Σ` [`cell_entropy_nats`] (O(cells): for tests and
/// diagnostics, not for the strategy).
pub fn map_entropy_nats(grid: &ReflectionGrid) -> f64 {
    grid.counts().iter().map(cell_entropy_nats).sum()
}
