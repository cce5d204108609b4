//! Covering a world's obstacle cells with few axis-aligned rectangles.

use super::occupancy::World;

/// A rectangle of cells, half-open: columns `x0..x1`, rows `y0..y1` (grid rows, 0 at the bottom).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct CellRect {
    pub x0: u32,
    pub y0: u32,
    pub x1: u32,
    pub y1: u32,
}

/// Covers exactly the obstacle cells of `world` (inside the image) with disjoint rectangles:
/// each row's maximal horizontal runs of obstacle cells, stacked while consecutive rows have a
/// run with the very same columns. Greedy, not minimal; in row-major order of their first row.
pub fn obstacle_rectangles(world: &World) -> Vec<CellRect> {
    let g = world.geometry();
    let w = g.width as usize;
    let mask = world.free_mask();
    let mut done = Vec::new();
    // Runs open since an earlier row, sorted by x0 and disjoint: (x0, x1, y0).
    let mut open: Vec<(u32, u32, u32)> = Vec::new();
    let mut next_open = Vec::new();
    let mut runs = Vec::new();
    for y in 0..g.height as usize {
        let free = |x: usize| mask.get(y * w + x);
        let y = y as u32;
        runs.clear();
        let mut x = 0;
        while x < w {
            if free(x) {
                x += 1;
                continue;
            }
            let start = x;
            while x < w && !free(x) {
                x += 1;
            }
            runs.push((start as u32, x as u32));
        }
        // Merge-walk the two sorted lists: equal runs continue, the rest close or open.
        next_open.clear();
        let mut i = 0;
        for &(x0, x1) in &runs {
            while i < open.len() && open[i].0 < x0 {
                let (a, b, y0) = open[i];
                done.push(CellRect { x0: a, y0, x1: b, y1: y });
                i += 1;
            }
            if i < open.len() && open[i].0 == x0 && open[i].1 == x1 {
                next_open.push(open[i]);
                i += 1;
            } else {
                next_open.push((x0, x1, y));
            }
        }
        for &(a, b, y0) in &open[i..] {
            done.push(CellRect { x0: a, y0, x1: b, y1: y });
        }
        std::mem::swap(&mut open, &mut next_open);
    }
    let h = g.height;
    done.extend(open.iter().map(|&(x0, x1, y0)| CellRect { x0, y0, x1, y1: h }));
    done.sort_by_key(|r| (r.y0, r.x0));
    done
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::WorldPoint;
    use crate::grid::GridGeometry;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn rectangles_cover_exactly_the_obstacles() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        for case in 0..50 {
            let (w, h) = (rng.random_range(1..30), rng.random_range(1..30));
            let g = GridGeometry::new(WorldPoint::new(0.0, 0.0), 1.0, w, h);
            let p = if case % 2 == 0 { 0.3 } else { 0.8 };
            let free: Vec<bool> = (0..g.len()).map(|_| rng.random_bool(p)).collect();
            let world = World::from_free_mask("r", g, free.clone()).unwrap();
            let rects = obstacle_rectangles(&world);
            let mut count = vec![0u32; g.len()];
            for r in &rects {
                assert!(r.x0 < r.x1 && r.y0 < r.y1 && r.x1 <= w && r.y1 <= h, "{r:?}");
                for y in r.y0..r.y1 {
                    for x in r.x0..r.x1 {
                        count[(y * w + x) as usize] += 1;
                    }
                }
            }
            for (i, &f) in free.iter().enumerate() {
                assert_eq!(count[i], u32::from(!f), "cell {i} of case {case}");
            }
        }
    }

    #[test]
    fn a_solid_block_is_one_rectangle() {
        let g = GridGeometry::new(WorldPoint::new(0.0, 0.0), 1.0, 6, 5);
        let free: Vec<bool> = (0..30).map(|i| !((1..4).contains(&(i % 6)) && i / 6 >= 1)).collect();
        let rects = obstacle_rectangles(&World::from_free_mask("b", g, free).unwrap());
        assert_eq!(rects, vec![CellRect { x0: 1, y0: 1, x1: 4, y1: 5 }]);
    }
}
