//! Tests of [`super::ReflectionGrid`]'s specialised paths against plain ones: the fast beam
//! traversal against the generic one, retraction, and the dense known bits against the counts.

use super::reflection::*;
use super::{CellCounts, GridGeometry, NEIGHBOURS_8};
use crate::geometry::WorldPoint;
use rand::{Rng, SeedableRng};

/// The specialised traversal counts exactly what the generic one counts.
#[test]
fn fast_beam_matches_generic_traversal() {
    let g = GridGeometry::new(WorldPoint::new(-1.0, -2.0), 0.05, 90, 70);
    let mut fast = ReflectionGrid::new(g);
    let mut generic = ReflectionGrid::new(g);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
    for i in 0..5000 {
        let o = WorldPoint::new(rng.random_range(-1.0..3.5), rng.random_range(-2.0..1.5));
        let e = WorldPoint::new(rng.random_range(-3.0..6.0), rng.random_range(-4.0..4.0));
        let ret = i % 3 != 0;
        fast.integrate_beam(o, e, ret);
        generic.integrate_beam_generic::<false>(o, e, ret);
    }
    assert_eq!(fast.counts(), generic.counts());
    // Retracting every beam again, in another order, leaves an all-unknown grid.
    let before = fast.clone();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
    let beams: Vec<(WorldPoint, WorldPoint, bool)> = (0..5000)
        .map(|i| {
            let o = WorldPoint::new(rng.random_range(-1.0..3.5), rng.random_range(-2.0..1.5));
            let e = WorldPoint::new(rng.random_range(-3.0..6.0), rng.random_range(-4.0..4.0));
            (o, e, i % 3 != 0)
        })
        .collect();
    let mut retracted = before.clone();
    for &(o, e, ret) in beams.iter().rev() {
        retracted.retract_beam(o, e, ret);
    }
    assert!(retracted.counts().iter().all(|c| c.is_unknown()), "a retracted beam leaves no trace");
    assert_eq!(retracted.observed_cells(), 0);
    let observed: Vec<usize> = (0..g.len()).filter(|&i| !fast.is_unknown(i)).collect();
    let (x0, y0, x1, y1) = fast.observed_bounds().unwrap();
    let w = g.width as usize;
    assert!(observed.iter().all(|&i| (x0..=x1).contains(&(i % w)) && (y0..=y1).contains(&(i / w))));
    assert_eq!(observed.iter().map(|&i| i % w).min(), Some(x0));
    assert_eq!(observed.iter().map(|&i| i / w).max(), Some(y1));
    assert_eq!(fast.observed_cells(), generic.observed_cells());
}

/// The dense bit per cell that the unknown tests read follows the chunked counts through
/// beams, retractions and set counts, at the grid's edges too.
#[test]
fn the_known_bits_follow_the_counts() {
    let g = GridGeometry::new(WorldPoint::new(0.0, 0.0), 0.1, 37, 29);
    let mut grid = ReflectionGrid::new(g);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
    let point = |rng: &mut rand_chacha::ChaCha8Rng| {
        WorldPoint::new(rng.random_range(-0.5..4.2), rng.random_range(-0.5..3.4))
    };
    let mut beams = Vec::new();
    for round in 0..400 {
        let (o, e, ret) = (point(&mut rng), point(&mut rng), round % 2 == 0);
        match round % 4 {
            3 if !beams.is_empty() => {
                let (o, e, ret) = beams.swap_remove(rng.random_range(0..beams.len()));
                grid.retract_beam(o, e, ret);
            }
            2 => {
                let hits = rng.random_range(0..2);
                grid.set(rng.random_range(0..g.len()), CellCounts { hits, misses: rng.random_range(0..2) });
            }
            _ => {
                grid.integrate_beam(o, e, ret);
                beams.push((o, e, ret));
            }
        }
        let (w, h) = (g.width as i64, g.height as i64);
        let unknown = |x: i64, y: i64| grid.get((y * w + x) as usize).is_unknown();
        for flat in 0..g.len() {
            assert_eq!(grid.is_unknown(flat), grid.get(flat).is_unknown(), "round {round} cell {flat}");
            let (x, y) = (flat as i64 % w, flat as i64 / w);
            let expected = NEIGHBOURS_8.iter().any(|&(dx, dy)| {
                let (nx, ny) = (x + i64::from(dx), y + i64::from(dy));
                (0..w).contains(&nx) && (0..h).contains(&ny) && unknown(nx, ny)
            });
            assert_eq!(grid.has_unknown_neighbour(flat), expected, "round {round} cell {flat}");
        }
    }
    assert_eq!(grid.observed_cells(), (0..g.len()).filter(|&i| !grid.get(i).is_unknown()).count());
}

/// Space no beam reached costs no memory: one scan's worth of beams in a 50 m × 50 m grid at
/// 5 cm holds the chunks its cells fall in, not the million cells.
#[test]
fn only_the_chunks_beams_reached_are_held() {
    let g = GridGeometry::new(WorldPoint::new(0.0, 0.0), 0.05, 1000, 1000);
    let mut grid = ReflectionGrid::new(g);
    let origin = WorldPoint::new(25.0, 25.0);
    for i in 0..181 {
        let a = std::f64::consts::PI * f64::from(i) / 180.0;
        grid.integrate_beam(origin, WorldPoint::new(25.0 + 4.0 * a.cos(), 25.0 + 4.0 * a.sin()), true);
    }
    let chunks = grid.counts().allocated_chunks();
    // A half disc of 4 m radius: 80 rows of at most 160 cells, so at most 80 · (160 / 64 + 2).
    assert!(chunks > 0 && chunks <= 80 * 5, "{chunks} chunks");
    assert!(grid.counts().heap_bytes() < g.len() * size_of::<CellCounts>() / 10);
}
