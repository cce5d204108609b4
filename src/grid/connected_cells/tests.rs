//! Tests of [`super::ConnectedCells`] against the whole Dijkstra search from the start.

use super::*;
use crate::grid::ReachabilityMap;
use rand::{Rng, SeedableRng};

fn sorted_reached(search: &ReachabilityMap) -> Vec<u32> {
    let mut b = search.reached().to_vec();
    b.sort_unstable();
    b
}

#[test]
fn the_connected_cells_are_what_the_whole_search_reaches() {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0xf111);
    let (mut connected, mut search) = (ConnectedCells::default(), ReachabilityMap::default());
    for round in 0..120 {
        let (w, h) = (rng.random_range(1..50), rng.random_range(1..50));
        let density = [0.0, 0.2, 0.4, 0.55][round % 4];
        let passable: Vec<bool> = (0..w * h).map(|_| !rng.random_bool(density)).collect();
        let start = rng.random_range(0..w * h);
        connected.compute(w, h, &passable, start);
        search.compute(w, h, &passable, start);
        assert_eq!(connected.iter().collect::<Vec<_>>(), sorted_reached(&search), "round {round}");
        assert!((0..w * h).all(|f| connected.contains(f) == search.is_reachable(f)), "round {round}");
        assert!(connected.contains(start));
    }
}

#[test]
fn invalid_input_finds_nothing_and_a_blocked_start_is_found() {
    let mut connected = ConnectedCells::default();
    connected.compute(3, 3, &[true; 8], 0);
    assert!(connected.iter().next().is_none() && !connected.contains(0));
    connected.compute(3, 3, &[true; 9], 9);
    assert!(connected.iter().next().is_none());
    // A blocked start in the middle of a passable ring: found, and the ring with it; a
    // diagonal-only neighbour is not (its sides are blocked).
    let passable = [false, true, false, true, false, true, false, false, false];
    connected.compute(3, 3, &passable, 4);
    assert_eq!(connected.iter().collect::<Vec<_>>(), vec![1, 3, 4, 5]);
    assert!(!connected.contains(8));
}

/// Passability changed at random between updates, cells opening and closing (discs of
/// closed cells, as a newly mapped obstacle makes): every update finds what a compute finds,
/// and many follow the changes instead of filling again.
#[test]
fn updates_find_what_a_compute_finds() {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0xf112);
    let (mut incremental, mut search) = (ConnectedCells::default(), ReachabilityMap::default());
    let (mut followed, mut updates) = (0, 0);
    for density in [0.25, 0.4, 0.5] {
        let (w, h) = (48, 36);
        let mut passable: Vec<bool> = (0..w * h).map(|_| !rng.random_bool(density)).collect();
        let start = 18 * w + 24;
        passable[start] = true;
        incremental.compute(w, h, &passable, start);
        for round in 0..150 {
            let mut changed = Vec::new();
            let (cx, cy) = (rng.random_range(0..w) as i64, rng.random_range(0..h) as i64);
            let closing = rng.random_bool(0.4);
            let r = rng.random_range(0..3i64);
            for dy in -r..=r {
                for dx in -r..=r {
                    let (x, y) = (cx + dx, cy + dy);
                    if x < 0 || y < 0 || x >= w as i64 || y >= h as i64 || dx * dx + dy * dy > r * r {
                        continue;
                    }
                    let c = y as usize * w + x as usize;
                    if c != start && passable[c] == closing {
                        passable[c] = !closing;
                        changed.push(c as u32);
                    }
                }
            }
            updates += 1;
            followed +=
                usize::from(incremental.update(w, h, &passable, start, &changed) != ConnectedUpdate::Filled);
            search.compute(w, h, &passable, start);
            assert_eq!(
                incremental.iter().collect::<Vec<_>>(),
                sorted_reached(&search),
                "{density} round {round}"
            );
        }
    }
    assert!(followed > updates / 3 && followed < updates, "{followed} of {updates} updates followed");
    // A start outside the set is a fill.
    let passable = vec![true; 100];
    incremental.compute(10, 10, &passable, 0);
    let mut cut = passable.clone();
    for y in 0..10 {
        cut[y * 10 + 5] = false;
    }
    let changed: Vec<u32> = (0..10).map(|y| y * 10 + 5).collect();
    assert_eq!(
        incremental.update(10, 10, &cut, 0, &changed),
        ConnectedUpdate::Split,
        "a wall splits it: the far side is dropped without a fill"
    );
    assert_eq!(incremental.iter().collect::<Vec<_>>(), (0..100).filter(|c| c % 10 < 5).collect::<Vec<_>>());
    assert_eq!(incremental.update(10, 10, &cut, 9, &[]), ConnectedUpdate::Filled, "start not found");
    assert_eq!(incremental.iter().count(), 40);
    // The start's side the smaller one: its search runs out first, and so it fills.
    incremental.compute(10, 10, &passable, 0);
    let mut near_start = passable.clone();
    for y in 0..10 {
        near_start[y * 10 + 2] = false;
    }
    let changed: Vec<u32> = (0..10).map(|y| y * 10 + 2).collect();
    assert_eq!(incremental.update(10, 10, &near_start, 0, &changed), ConnectedUpdate::Filled);
    assert_eq!(incremental.iter().collect::<Vec<_>>(), (0..100).filter(|c| c % 10 < 2).collect::<Vec<_>>());
}

/// An update can follow only a set that is one component of passable cells of the same
/// grid: after a fill from a blocked start, on a grid of another size, or from a start
/// outside the grid, it fills.
#[test]
fn an_update_after_a_blocked_start_or_on_another_grid_fills() {
    let mut connected = ConnectedCells::default();
    let mut passable = vec![true; 100];
    passable[0] = false;
    connected.compute(10, 10, &passable, 0);
    passable[0] = true;
    assert_eq!(connected.update(10, 10, &passable, 0, &[0]), ConnectedUpdate::Filled);
    assert_eq!(connected.iter().count(), 100);
    let wider = vec![true; 120];
    assert_eq!(connected.update(12, 10, &wider, 0, &[]), ConnectedUpdate::Filled);
    assert_eq!(connected.iter().count(), 120);
    assert_eq!(connected.update(12, 10, &wider, 0, &[]), ConnectedUpdate::Followed);
    // A start just outside the grid finds nothing, and reads no cell.
    assert_eq!(connected.update(12, 10, &wider, 120, &[]), ConnectedUpdate::Filled);
    assert_eq!(connected.iter().count(), 0);
}

/// Walls that cut the set into pieces, many at once and across each other, on grids large
/// enough that the cut-off pieces are searched rather than filled: every update finds what a
/// compute finds (the whole search from the start, an independent algorithm), and the splits
/// are followed, not filled.
#[test]
fn pieces_cut_off_are_dropped_as_a_compute_drops_them() {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0xf113);
    let (mut incremental, mut search) = (ConnectedCells::default(), ReachabilityMap::default());
    let (w, h) = (90, 70);
    let (mut split, mut filled) = (0, 0);
    for trial in 0..40 {
        let mut passable: Vec<bool> = (0..w * h).map(|_| !rng.random_bool(0.15)).collect();
        let start = rng.random_range(0..w * h);
        passable[start] = true;
        incremental.compute(w, h, &passable, start);
        for round in 0..12 {
            // One to three straight walls (horizontal or vertical, full or partial), some
            // with a gap: each may cut off a piece, a room behind a door, or nothing.
            let mut changed = Vec::new();
            for _ in 0..rng.random_range(1..4) {
                let vertical = rng.random_bool(0.5);
                let (len, across) = if vertical { (h, w) } else { (w, h) };
                let at = rng.random_range(0..across);
                let (from, to) = (rng.random_range(0..len / 2), rng.random_range(len / 2..=len));
                let gap = rng.random_bool(0.3).then(|| rng.random_range(from..to));
                for i in from..to {
                    let c = if vertical { i * w + at } else { at * w + i };
                    if c != start && Some(i) != gap && passable[c] {
                        passable[c] = false;
                        changed.push(c as u32);
                    }
                }
            }
            // And a few cells open again.
            for _ in 0..rng.random_range(0..20) {
                let c = rng.random_range(0..w * h);
                if !passable[c] {
                    passable[c] = true;
                    changed.push(c as u32);
                }
            }
            match incremental.update(w, h, &passable, start, &changed) {
                ConnectedUpdate::Split => split += 1,
                ConnectedUpdate::Filled => filled += 1,
                ConnectedUpdate::Followed => {}
            }
            search.compute(w, h, &passable, start);
            assert_eq!(
                incremental.iter().collect::<Vec<_>>(),
                sorted_reached(&search),
                "trial {trial} round {round}"
            );
            assert_eq!(incremental.found_count, search.reached().len(), "trial {trial} round {round}");
        }
    }
    assert!(split > 100 && split > 3 * filled, "{split} splits followed, {filled} filled");
}
