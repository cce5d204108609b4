//! Frontier cells, Holz et al. 2010, Fig. 3 steps 3–4: the candidates `C = T ∩ R` (traversable and
//! reachable cells, eq. 1), and among them the frontier cells `F`, those with an unknown cell in
//! their 8-neighbourhood (eq. 2).

use super::{ReachabilityMap, ReflectionGrid, TraversabilityMap};

/// Whether cell `flat` is a frontier cell: reachable, traversable, and next to an unknown cell.
/// The start cell of the search counts only if it is traversable itself.
pub fn is_frontier(
    grid: &ReflectionGrid,
    traversability: &TraversabilityMap,
    reachability: &ReachabilityMap,
    flat: usize,
) -> bool {
    reachability.is_reachable(flat) && traversability.is_traversable(flat) && grid.has_unknown_neighbour(flat)
}

/// Clears `out` and fills it with every frontier cell in ascending flat order. Only the reached
/// cells are visited, so the cost is proportional to the reachable area, not to the grid.
pub fn extract_frontiers(
    grid: &ReflectionGrid,
    traversability: &TraversabilityMap,
    reachability: &ReachabilityMap,
    out: &mut Vec<u32>,
) {
    out.clear();
    out.extend(reachability.reached().iter().copied().filter(|&flat| {
        let flat = flat as usize;
        traversability.is_traversable(flat) && grid.has_unknown_neighbour(flat)
    }));
    out.sort_unstable();
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grid::TraversabilityParams;
    use crate::grid::reflection::grid_from_picture;

    /// Room A (x 1..=5, y 1..=4) opens onto unknown space at (5, 4) and through the wall gap at
    /// (3, 0); room B (x 6..=7) opens onto unknown space at (8, 2) but is cut off from room A: the
    /// only link would be the diagonal (5, 3) → (6, 4), which cuts the wall corner (6, 3).
    #[rustfmt::skip]
    const PICTURE: [&str; 6] = [
        "#########",
        "#....?..#",
        "#.....#.#",
        "#.....#.?",
        "#.....#.#",
        "###?#####",
    ];
    const WIDTH: usize = 9;

    fn flat(x: usize, y: usize) -> usize {
        y * WIDTH + x
    }

    fn frontiers(clearance_m: f64, start: usize) -> (Vec<u32>, Vec<bool>) {
        let grid = grid_from_picture(&PICTURE, 1.0);
        let mut traversability = TraversabilityMap::default();
        traversability.compute(&grid, &TraversabilityParams { p_free: 0.25, clearance_m });
        let mut reachability = ReachabilityMap::default();
        let geometry = grid.geometry();
        let (w, h) = (geometry.width as usize, geometry.height as usize);
        reachability.compute(w, h, traversability.traversable(), start);
        let mut out = vec![999];
        extract_frontiers(&grid, &traversability, &reachability, &mut out);
        let each: Vec<bool> =
            (0..w * h).map(|f| is_frontier(&grid, &traversability, &reachability, f)).collect();
        (out, each)
    }

    fn as_flags(cells: &[u32]) -> Vec<bool> {
        (0..PICTURE.len() * WIDTH).map(|f| cells.contains(&(f as u32))).collect()
    }

    #[test]
    fn frontiers_on_a_hand_drawn_map() {
        let (out, each) = frontiers(0.0, flat(3, 2));
        let expected: Vec<u32> = [flat(2, 1), flat(3, 1), flat(4, 1), flat(4, 3), flat(5, 3), flat(4, 4)]
            .map(|f| f as u32)
            .to_vec();
        assert_eq!(out, expected);
        assert_eq!(each, as_flags(&expected));
        // Room B borders unknown space but is unreachable: (7, 2) is not a frontier.
        assert!(!each[flat(7, 2)]);
    }

    #[test]
    fn start_cell_counts_only_if_traversable() {
        // Clearance 1.5 cells leaves only x 2..=4, y 2..=3 traversable. The start (3, 1) is next to
        // the unknown gap (3, 0) but too close to the wall, so it is not a frontier; (4, 3) is.
        let (out, each) = frontiers(1.5, flat(3, 1));
        assert_eq!(out, vec![flat(4, 3) as u32]);
        assert_eq!(each, as_flags(&out));
        // From a traversable start the same frontier is found.
        let (out, _) = frontiers(1.5, flat(2, 2));
        assert_eq!(out, vec![flat(4, 3) as u32]);
    }
}
