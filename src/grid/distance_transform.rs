//! Exact Euclidean distance transform after Felzenszwalb & Huttenlocher, "Distance Transforms of
//! Sampled Functions" (Theory of Computing, 2012): two separable 1D passes of the lower envelope
//! of parabolas, giving for every cell the squared distance (in cells², between cell centres) to
//! the nearest obstacle cell.

/// Marks "no obstacle in this column" in the first pass (`+∞ + 1` stays `+∞`).
const NO_SITE: f32 = f32::INFINITY;

/// A reusable distance transform: the buffers survive between [`DistanceTransform::compute`]
/// calls, so replanning on a grid of fixed size allocates nothing.
#[derive(Debug, Clone, Default)]
pub struct DistanceTransform {
    /// Result: squared distance in cells² to the nearest obstacle, by flat index. The first pass
    /// leaves in it the distance in cells along the column (`y`) to the nearest obstacle, or
    /// `NO_SITE` (integers below 2^21, exact in `f32`); the second pass reads a row of them whole
    /// before it writes the row's squared distances over them, so no second grid-sized buffer is
    /// needed (4 bytes per cell: 20 MB on a 4.7-million-cell map).
    squared_distance_cells: Vec<f32>,
    /// Second pass, per row: the parabolas of the lower envelope, left to right.
    envelope: Vec<Parabola>,
}

impl DistanceTransform {
    /// The largest supported width or height (keeps the exact integer arithmetic of the second
    /// pass within `i64`); larger grids give an empty result.
    pub const MAX_SIDE_CELLS: usize = 1 << 20;

    /// Computes the transform of a `width × height` grid (flat index `y · width + x`) whose
    /// obstacle cells are those with `is_obstacle(flat)`: 0 on obstacle cells, and
    /// `f32::INFINITY` everywhere if there is no obstacle. Values are exact integers while they
    /// are below 2^24 (grids up to ~4096 cells across). Sides above
    /// [`DistanceTransform::MAX_SIDE_CELLS`] give an empty result.
    pub fn compute(&mut self, width: usize, height: usize, is_obstacle: impl Fn(usize) -> bool) {
        let supported = width <= Self::MAX_SIDE_CELLS && height <= Self::MAX_SIDE_CELLS;
        let n = if supported { width.checked_mul(height).unwrap_or(0) } else { 0 };
        self.squared_distance_cells.clear();
        // Exactly `n`: `resize` alone may double the buffer of a grid that grew by a row.
        self.squared_distance_cells.reserve_exact(n);
        self.squared_distance_cells.resize(n, f32::INFINITY);
        if n == 0 {
            return;
        }
        self.column_pass(width, height, is_obstacle);
        for y in 0..height {
            self.row_pass(y * width, width);
        }
    }

    /// The squared distances in cells² from the last [`DistanceTransform::compute`], by flat
    /// index.
    pub fn squared_distance_cells(&self) -> &[f32] {
        &self.squared_distance_cells
    }

    /// First pass, along every column at once. For the 0/∞ indicator function of obstacles, the
    /// lower envelope of the parabolas rooted at the obstacles is just the squared distance to the
    /// nearest obstacle in the column, so this pass reduces to two row-sequential sweeps (up and
    /// down) that keep the distance in cells; cache-friendly and vectorisable.
    fn column_pass(&mut self, width: usize, height: usize, is_obstacle: impl Fn(usize) -> bool) {
        let column = &mut self.squared_distance_cells;
        for (x, cell) in column[..width].iter_mut().enumerate() {
            *cell = if is_obstacle(x) { 0.0 } else { NO_SITE };
        }
        for y in 1..height {
            let (below, rest) = column.split_at_mut(y * width);
            let below = &below[(y - 1) * width..];
            let row = &mut rest[..width];
            for (x, (cell, &under)) in row.iter_mut().zip(below).enumerate() {
                *cell = if is_obstacle(y * width + x) { 0.0 } else { under + 1.0 };
            }
        }
        for y in (0..height.saturating_sub(1)).rev() {
            let (head, above) = column.split_at_mut((y + 1) * width);
            let row = &mut head[y * width..];
            for (cell, &over) in row.iter_mut().zip(&above[..width]) {
                *cell = (*cell).min(over + 1.0);
            }
        }
    }

    /// Second pass along the row starting at flat index `row_start`: the lower envelope of the
    /// parabolas `(x − q)² + f(q)` with `f(q)` the squared column distance, skipping columns
    /// without any obstacle (`f = ∞`). The breakpoints between parabolas are rationals kept as
    /// exact integer fractions and compared by cross-multiplication, so the envelope is exact and
    /// there is no division at all.
    fn row_pass(&mut self, row_start: usize, width: usize) {
        let f_row = &self.squared_distance_cells[row_start..row_start + width];
        let envelope = &mut self.envelope;
        envelope.clear();
        for (q, &g) in f_row.iter().enumerate() {
            if g == NO_SITE {
                continue;
            }
            let (q, g) = (q as i64, g as i64);
            let height = g * g + q * q;
            let mut start = Fraction { num: i64::MIN, den: 1 };
            while let Some(last) = envelope.last() {
                // Where parabola `q` starts to lie below `last`: (height − last.height) / 2(q − p).
                let candidate = Fraction { num: height - last.height, den: 2 * (q - last.site) };
                if envelope.len() > 1 && candidate.at_most(last.start) {
                    envelope.pop(); // `last` is nowhere the lowest
                } else {
                    start = candidate;
                    break;
                }
            }
            envelope.push(Parabola { site: q, height, start });
        }
        if envelope.is_empty() {
            return; // no obstacle in any column: the row stays infinite
        }
        // Parabola k is the lowest for the columns q with start_k < q < start_{k+1} (either one
        // at a tie): the integer range [first_k, first_{k+1}) with first = floor(start) + 1.
        let out = &mut self.squared_distance_cells[row_start..row_start + width];
        let width = width as i64;
        let mut lo = 0;
        for (k, parabola) in envelope.iter().enumerate() {
            let hi = match envelope.get(k + 1) {
                Some(next) => (next.start.floor() + 1).clamp(lo, width),
                None => width,
            };
            let Parabola { site, height, .. } = *parabola;
            for q in lo..hi {
                // (q − site)² + g² = q² − 2·q·site + height
                out[q as usize] = (q * q - 2 * q * site + height) as f32;
            }
            lo = hi;
        }
    }
}

/// A non-negative-denominator fraction `num / den` (`den > 0`).
#[derive(Debug, Clone, Copy)]
struct Fraction {
    num: i64,
    den: i64,
}

impl Fraction {
    /// `self ≤ other`, exactly: all magnitudes stay below 2^62 for sides up to
    /// [`DistanceTransform::MAX_SIDE_CELLS`].
    fn at_most(self, other: Fraction) -> bool {
        self.num * other.den <= other.num * self.den
    }

    /// The largest integer not above `self`.
    fn floor(self) -> i64 {
        self.num.div_euclid(self.den)
    }
}

/// One parabola of a row's lower envelope: rooted at column `site` with `height = f(site) +
/// site²`, the lowest from `start` on (the first one from −∞).
#[derive(Debug, Clone, Copy)]
struct Parabola {
    site: i64,
    height: i64,
    start: Fraction,
}

/// The squared distance in cells² from every cell of a `width × height` grid to the nearest cell
/// with `obstacle[flat]` (entries beyond `obstacle.len()` are free), by brute force over all
/// obstacle cells: O(cells · obstacles). The reference for tests and benchmark answer checks.
pub fn brute_force_squared_distance(width: usize, height: usize, obstacle: &[bool]) -> Vec<f32> {
    let n = width.saturating_mul(height);
    let sites: Vec<(i64, i64)> = obstacle
        .iter()
        .take(n)
        .enumerate()
        .filter(|&(_, &o)| o)
        .map(|(flat, _)| ((flat % width) as i64, (flat / width) as i64))
        .collect();
    (0..n)
        .map(|flat| {
            let (x, y) = ((flat % width) as i64, (flat / width) as i64);
            sites
                .iter()
                .map(|&(sx, sy)| (sx - x) * (sx - x) + (sy - y) * (sy - y))
                .min()
                .map_or(f32::INFINITY, |d| d as f32)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn check(dt: &mut DistanceTransform, width: usize, height: usize, obstacle: &[bool]) {
        dt.compute(width, height, |flat| obstacle[flat]);
        let expected = brute_force_squared_distance(width, height, obstacle);
        assert_eq!(dt.squared_distance_cells(), &expected[..], "{width}×{height}: {obstacle:?}");
    }

    #[test]
    fn small_known_answer() {
        // Row 0 (bottom): obstacle at x = 0; row 2: obstacle at x = 3.
        let obstacle = [true, false, false, false, false, false, false, false, false, false, false, true];
        let mut dt = DistanceTransform::default();
        dt.compute(4, 3, |f| obstacle[f]);
        #[rustfmt::skip]
        let expected = [
            0.0, 1.0, 4.0, 4.0,
            1.0, 2.0, 2.0, 1.0,
            4.0, 4.0, 1.0, 0.0,
        ];
        assert_eq!(dt.squared_distance_cells(), &expected);
    }

    #[test]
    fn no_obstacles_is_infinite_and_all_obstacles_is_zero() {
        let mut dt = DistanceTransform::default();
        dt.compute(7, 5, |_| false);
        assert!(dt.squared_distance_cells().iter().all(|d| d.is_infinite()));
        assert_eq!(dt.squared_distance_cells().len(), 35);
        dt.compute(5, 7, |_| true);
        assert!(dt.squared_distance_cells().iter().all(|&d| d == 0.0));
        dt.compute(0, 7, |_| true);
        assert!(dt.squared_distance_cells().is_empty());
        assert_eq!(brute_force_squared_distance(3, 1, &[false; 3]), vec![f32::INFINITY; 3]);
    }

    #[test]
    fn matches_brute_force_on_random_grids() {
        let mut rng = ChaCha8Rng::seed_from_u64(0x0ed7);
        let mut dt = DistanceTransform::default();
        let sizes = [(1, 1), (1, 9), (9, 1), (1, 40), (40, 1), (2, 3), (17, 13), (32, 32), (61, 7)];
        for &(width, height) in &sizes {
            for density in [0.0, 0.002, 0.02, 0.1, 0.5, 0.9, 1.0] {
                for _ in 0..4 {
                    let obstacle: Vec<bool> = (0..width * height).map(|_| rng.random_bool(density)).collect();
                    check(&mut dt, width, height, &obstacle);
                }
            }
        }
    }

    #[test]
    fn single_obstacles_far_apart_are_exact() {
        // Few far-apart sites stress the parabola intersections (large, non-integer breakpoints).
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let mut dt = DistanceTransform::default();
        for _ in 0..20 {
            let (width, height) = (rng.random_range(50..200), rng.random_range(1..60));
            let mut obstacle = vec![false; width * height];
            for _ in 0..rng.random_range(1..4) {
                obstacle[rng.random_range(0..width * height)] = true;
            }
            check(&mut dt, width, height, &obstacle);
        }
    }

    #[test]
    fn buffers_are_reused_across_sizes() {
        let mut dt = DistanceTransform::default();
        check(&mut dt, 30, 20, &[true; 600]);
        let mut obstacle = vec![false; 50];
        obstacle[49] = true;
        check(&mut dt, 5, 10, &obstacle);
        check(&mut dt, 50, 1, &obstacle);
    }

    /// A side past the supported one gives the empty result even when the other side is small
    /// (a one-cell-wide strip: a million cells, cheap to refuse and cheap to get wrong).
    #[test]
    fn one_side_past_the_limit_gives_an_empty_result() {
        let mut dt = DistanceTransform::default();
        let past = DistanceTransform::MAX_SIDE_CELLS + 1;
        for (width, height) in [(past, 1), (1, past)] {
            dt.compute(width, height, |flat| flat == 0);
            assert!(dt.squared_distance_cells().is_empty(), "{width} x {height}");
        }
        dt.compute(DistanceTransform::MAX_SIDE_CELLS, 1, |flat| flat == 0);
        assert_eq!(
            dt.squared_distance_cells().len(),
            DistanceTransform::MAX_SIDE_CELLS,
            "the limit itself is fine"
        );
    }
}
