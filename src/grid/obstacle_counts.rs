//! [`ObstacleCounts`]: for every cell, how many obstacle cells lie closer than the clearance
//! `d_max` (Holz et al. 2010, sec. 2.2), kept up to date cell by cell as obstacles appear and
//! disappear. A cell is traversable exactly when it is free and that count is 0, which is what
//! the distance transform decides over the whole map; the counts decide it where the map changed
//! (issue 16: map products whose cost does not grow with the map).

use super::ChunkedCells;

/// The offsets `(dx, dy)` in cells with `dx² + dy² < threshold_sq_cells`: the cells an obstacle
/// keeps from being traversable (its own cell among them when the threshold is positive).
pub(crate) fn disc_offsets(threshold_sq_cells: u32) -> Vec<(i32, i32)> {
    let t = i64::from(threshold_sq_cells);
    let r = (t as f64).sqrt().ceil() as i32;
    let mut offsets = Vec::new();
    for dy in -r..=r {
        for dx in -r..=r {
            if i64::from(dx * dx + dy * dy) < t {
                offsets.push((dx, dy));
            }
        }
    }
    offsets
}

/// Obstacle cells and, for every cell, the number of obstacle cells within the disc of
/// [`disc_offsets`] around it, over a `width × height` grid (flat index `y · width + x`).
#[derive(Debug, Clone)]
pub(crate) struct ObstacleCounts {
    width: usize,
    height: usize,
    threshold_sq_cells: u32,
    disc: Vec<(i32, i32)>,
    /// One bit per cell: counted as an obstacle.
    obstacle: Vec<u64>,
    /// Obstacle cells within the disc, by flat index; chunked, since only cells near an obstacle
    /// hold a count (2 bytes per cell of the whole grid otherwise: 9.8 MB on `ipa_office_g`).
    near: ChunkedCells<u16>,
}

impl ObstacleCounts {
    /// Whether one obstacle's disc fits the `u16` counts (it always does for the paper's
    /// clearance; a clearance of 144 cells or more does not).
    pub(crate) fn supports(threshold_sq_cells: u32) -> bool {
        // The disc holds fewer than π·t + 4·√t + 1 cells.
        let t = f64::from(threshold_sq_cells);
        std::f64::consts::PI * t + 4.0 * t.sqrt() + 1.0 < f64::from(u16::MAX)
    }

    /// Counts for an all-free `width × height` grid.
    pub(crate) fn new(width: usize, height: usize, threshold_sq_cells: u32) -> Self {
        let n = width * height;
        Self {
            width,
            height,
            threshold_sq_cells,
            disc: disc_offsets(threshold_sq_cells),
            obstacle: vec![0; n.div_ceil(64)],
            near: ChunkedCells::new(n, 0),
        }
    }

    /// Whether these counts are for a `width × height` grid and this threshold.
    pub(crate) fn fits(&self, width: usize, height: usize, threshold_sq_cells: u32) -> bool {
        self.width == width && self.height == height && self.threshold_sq_cells == threshold_sq_cells
    }

    pub(crate) fn is_obstacle(&self, flat: usize) -> bool {
        self.obstacle[flat >> 6] >> (flat & 63) & 1 == 1
    }

    /// Whether no obstacle cell lies within the disc around `flat`.
    #[inline]
    pub(crate) fn is_clear(&self, flat: usize) -> bool {
        self.near[flat] == 0
    }

    /// Makes `flat` an obstacle cell (`true`) or not, updating the counts of its disc. Calls
    /// `on_clear_changed` with every cell whose [`Self::is_clear`] changed. Does nothing if
    /// `flat` already is what it is asked to be.
    pub(crate) fn set_obstacle(
        &mut self,
        flat: usize,
        obstacle: bool,
        mut on_clear_changed: impl FnMut(usize),
    ) {
        if self.is_obstacle(flat) == obstacle {
            return;
        }
        let bit = 1u64 << (flat & 63);
        if obstacle {
            self.obstacle[flat >> 6] |= bit;
        } else {
            self.obstacle[flat >> 6] &= !bit;
        }
        let (x, y) = ((flat % self.width) as i64, (flat / self.width) as i64);
        let (w, h) = (self.width as i64, self.height as i64);
        for &(dx, dy) in &self.disc {
            let (nx, ny) = (x + i64::from(dx), y + i64::from(dy));
            if nx < 0 || ny < 0 || nx >= w || ny >= h {
                continue;
            }
            let n = (ny * w + nx) as usize;
            let count = &mut self.near[n];
            if obstacle {
                *count += 1;
                if *count == 1 {
                    on_clear_changed(n);
                }
            } else {
                *count -= 1;
                if *count == 0 {
                    on_clear_changed(n);
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grid::brute_force_squared_distance;
    use rand::{Rng, SeedableRng};

    #[test]
    fn the_disc_is_the_open_ball_of_the_threshold() {
        assert!(disc_offsets(0).is_empty());
        assert_eq!(disc_offsets(1), vec![(0, 0)]);
        assert_eq!(disc_offsets(2).len(), 5);
        assert_eq!(disc_offsets(3).len(), 9);
        // d_max = 0.30 m at 0.05 m: 36 cells², 109 cells (the lattice points with d² < 36).
        assert_eq!(disc_offsets(36).len(), 109);
        assert!(ObstacleCounts::supports(36) && ObstacleCounts::supports(20_000));
        assert!(!ObstacleCounts::supports(21_000));
    }

    /// After random obstacle flips, a cell is clear exactly when the brute-force distance to the
    /// nearest obstacle is at least the threshold; the callback reports exactly the flips of it.
    #[test]
    fn counts_agree_with_brute_force_distances_under_random_flips() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(16);
        for &(w, h, t) in &[(23usize, 17usize, 36u32), (9, 31, 5), (40, 3, 1), (12, 12, 0)] {
            let mut counts = ObstacleCounts::new(w, h, t);
            let mut obstacle = vec![false; w * h];
            let mut clear: Vec<bool> = (0..w * h).map(|f| counts.is_clear(f)).collect();
            for round in 0..300 {
                let flat = rng.random_range(0..w * h);
                let want = rng.random_bool(0.6);
                obstacle[flat] = want;
                counts.set_obstacle(flat, want, |n| clear[n] = !clear[n]);
                if round % 25 == 0 || round == 299 {
                    let d = brute_force_squared_distance(w, h, &obstacle);
                    for f in 0..w * h {
                        assert_eq!(counts.is_clear(f), d[f] >= t as f32, "{w}×{h} t {t} cell {f}");
                        assert_eq!(clear[f], counts.is_clear(f), "callback missed cell {f}");
                        assert_eq!(counts.is_obstacle(f), obstacle[f]);
                    }
                }
            }
        }
    }
}
