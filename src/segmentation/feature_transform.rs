//! Exact Euclidean feature transform: for every cell the squared distance (cells², between cell
//! centres) to the nearest obstacle cell **and that obstacle cell itself**. The skeleton needs the
//! nearest obstacle of every free cell (the integer medial axis compares the nearest obstacles of
//! neighbouring cells), which `grid::DistanceTransform` does not keep.
//!
//! Same algorithm as `grid::DistanceTransform` (Felzenszwalb & Huttenlocher, "Distance Transforms
//! of Sampled Functions", 2012): a column pass that finds the nearest obstacle row in every column,
//! then a row pass over the lower envelope of parabolas that picks the best column; the argmin of
//! the envelope is the feature.

/// "No obstacle": the site of cells in a grid without obstacles.
pub(crate) const NO_SITE: u32 = u32::MAX;

/// Squared distances and nearest obstacle cells, by flat index `y · width + x`.
#[derive(Debug, Clone, Default)]
pub(crate) struct FeatureTransform {
    /// Squared distance in cells² to the nearest obstacle (`u32::MAX` if there is none; 0 on
    /// obstacle cells).
    pub sq_dist: Vec<u32>,
    /// For free cells, the flat index of the nearest obstacle cell ([`NO_SITE`] if there is none;
    /// on a tie any of the tied cells). Unspecified on obstacle cells.
    pub site: Vec<u32>,
}

/// The feature transform of a `width × height` grid whose obstacle cells are those with
/// `free[flat] == false`.
pub(crate) fn feature_transform(width: usize, height: usize, free: &[bool]) -> FeatureTransform {
    let n = width * height;
    assert_eq!(free.len(), n, "free mask size");
    // Column pass: the nearest obstacle row in the cell's own column (up, then down sweep).
    let mut near_row = vec![NO_SITE; n];
    for y in 0..height {
        let row = y * width;
        for x in 0..width {
            let i = row + x;
            near_row[i] = if !free[i] {
                y as u32
            } else if y > 0 {
                near_row[i - width]
            } else {
                NO_SITE
            };
        }
    }
    let mut above = vec![NO_SITE; width];
    for y in (0..height).rev() {
        let row = y * width..(y + 1) * width;
        for ((&f, near), up) in free[row.clone()].iter().zip(&mut near_row[row]).zip(&mut above) {
            if !f {
                *up = y as u32;
                continue;
            }
            let a = *up;
            if a != NO_SITE && (*near == NO_SITE || (a as usize - y) < (y - *near as usize)) {
                *near = a;
            }
        }
    }

    let mut out = FeatureTransform { sq_dist: vec![0; n], site: vec![NO_SITE; n] };
    // Row pass: the lower envelope of the parabolas (x − q)² + g(q)² over the columns q with an
    // obstacle (g = distance to it in the column). Breakpoints are exact fractions num / den
    // (den > 0), compared by cross-multiplication. Only the columns from the obstacle cell left of
    // the row's first free cell to the one right of its last take part: an obstacle farther out is
    // farther from every free cell of the row than those two.
    let no_obstacle = u32::MAX;
    let mut env_site: Vec<i64> = Vec::with_capacity(width);
    let mut env_height: Vec<i64> = Vec::with_capacity(width);
    let mut env_start: Vec<(i64, i64)> = Vec::with_capacity(width);
    for y in 0..height {
        let row = y * width;
        let free_row = &free[row..row + width];
        let (Some(first), Some(last)) = (free_row.iter().position(|&f| f), free_row.iter().rposition(|&f| f))
        else {
            continue; // no free cell: every cell is an obstacle at distance 0
        };
        let (lo, hi) = (first.saturating_sub(1), (last + 1).min(width - 1));
        let rows = &near_row[row..row + width];
        env_site.clear();
        env_height.clear();
        env_start.clear();
        for (q, &r) in rows.iter().enumerate().take(hi + 1).skip(lo) {
            if r == NO_SITE {
                continue;
            }
            let qi = q as i64;
            let g = y as i64 - i64::from(r);
            let h = g * g + qi * qi;
            let mut start = (i64::MIN, 1);
            while let Some(&p) = env_site.last() {
                let k = env_site.len() - 1;
                let (num, den) = (h - env_height[k], 2 * (qi - p));
                if k > 0 && num * env_start[k].1 <= env_start[k].0 * den {
                    env_site.pop();
                    env_height.pop();
                    env_start.pop();
                } else {
                    start = (num, den);
                    break;
                }
            }
            env_site.push(qi);
            env_height.push(h);
            env_start.push(start);
        }
        let dist = &mut out.sq_dist[row..row + width];
        let site = &mut out.site[row..row + width];
        if env_site.is_empty() {
            dist[lo..=hi].fill(no_obstacle);
            continue;
        }
        let mut k = 0;
        let last = env_site.len() - 1;
        for x in lo..=hi {
            let xi = x as i64;
            while k < last && env_start[k + 1].0 < xi * env_start[k + 1].1 {
                k += 1;
            }
            let q = env_site[k];
            let d = xi * xi - 2 * xi * q + env_height[k];
            dist[x] = d.min(i64::from(u32::MAX - 1)) as u32;
            site[x] = rows[q as usize] * width as u32 + q as u32;
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn matches_brute_force_and_sites_are_at_the_distance() {
        let mut rng = ChaCha8Rng::seed_from_u64(42);
        for &(w, h) in &[(1, 1), (7, 1), (1, 7), (13, 9), (40, 25), (64, 3)] {
            for density in [0.0, 0.01, 0.1, 0.5, 1.0] {
                let obstacle: Vec<bool> = (0..w * h).map(|_| rng.random_bool(density)).collect();
                let free: Vec<bool> = obstacle.iter().map(|&o| !o).collect();
                let ft = feature_transform(w, h, &free);
                let expected = crate::grid::brute_force_squared_distance(w, h, &obstacle);
                for i in 0..w * h {
                    if expected[i].is_infinite() {
                        assert_eq!(ft.site[i], NO_SITE);
                        assert_eq!(ft.sq_dist[i], u32::MAX);
                        continue;
                    }
                    assert_eq!(ft.sq_dist[i] as f32, expected[i], "{w}x{h} cell {i}");
                    if obstacle[i] {
                        continue;
                    }
                    let s = ft.site[i] as usize;
                    assert!(obstacle[s]);
                    let (dx, dy) = ((s % w) as i64 - (i % w) as i64, (s / w) as i64 - (i / w) as i64);
                    assert_eq!((dx * dx + dy * dy) as u32, ft.sq_dist[i]);
                }
            }
        }
    }
}
