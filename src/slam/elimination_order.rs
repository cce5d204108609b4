//! The elimination order of the pose graph's normal equations: exact minimum degree with explicit
//! fill, ties broken by the lowest vertex (George and Liu, "The evolution of the minimum degree
//! ordering algorithm", SIAM Review 1989, sec. 2: the plain algorithm, without their
//! approximations, so the order is a function of the graph alone).
//!
//! The chain of odometry edges contracts first (its vertices have degree 2), so the fill stays
//! near the loop closures' endpoints. The order decides the factor's arithmetic, so it must not
//! depend on anything but the graph: the same graph gives the same order on every host.
//!
//! Sets are sorted vectors and the queue is a binary heap with lazy deletion (an entry whose
//! degree is no longer its vertex's is skipped): the vertices of a pose graph have a handful of
//! neighbours, where a vector beats a tree set several times over.

use std::cmp::Reverse;
use std::collections::BinaryHeap;

/// The minimum-degree elimination order of the undirected graph on `vertex_count` vertices with
/// `edges` (pairs of vertices below `vertex_count`; self-loops and repeated edges are ignored).
/// Each step eliminates the vertex of least degree, the lowest on a tie, and joins its
/// neighbours pairwise.
pub(super) fn minimum_degree_order(
    vertex_count: usize,
    edges: impl IntoIterator<Item = (usize, usize)>,
) -> Vec<usize> {
    let mut adjacency: Vec<Vec<usize>> = vec![Vec::new(); vertex_count];
    for (a, b) in edges {
        if a != b {
            insert(&mut adjacency[a], b);
            insert(&mut adjacency[b], a);
        }
    }
    let mut queue: BinaryHeap<Reverse<(usize, usize)>> =
        adjacency.iter().enumerate().map(|(v, n)| Reverse((n.len(), v))).collect();
    let mut eliminated = vec![false; vertex_count];
    let mut order = Vec::with_capacity(vertex_count);
    let mut neighbours = Vec::new();
    while let Some(Reverse((degree, v))) = queue.pop() {
        if eliminated[v] || degree != adjacency[v].len() {
            continue; // stale: the vertex is gone or its degree changed since this entry
        }
        eliminated[v] = true;
        order.push(v);
        neighbours.clear();
        neighbours.append(&mut adjacency[v]);
        for &a in &neighbours {
            remove(&mut adjacency[a], v);
        }
        for (k, &a) in neighbours.iter().enumerate() {
            for &b in &neighbours[k + 1..] {
                insert(&mut adjacency[a], b);
                insert(&mut adjacency[b], a);
            }
        }
        for &a in &neighbours {
            queue.push(Reverse((adjacency[a].len(), a)));
        }
    }
    order
}

fn insert(set: &mut Vec<usize>, value: usize) {
    if let Err(at) = set.binary_search(&value) {
        set.insert(at, value);
    }
}

fn remove(set: &mut Vec<usize>, value: usize) {
    if let Ok(at) = set.binary_search(&value) {
        set.remove(at);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;
    use std::collections::BTreeSet;

    /// The textbook algorithm on tree sets, the queue an ordered set of (degree, vertex) updated
    /// in place: an independent statement of the same rule.
    fn reference_order(vertex_count: usize, edges: &[(usize, usize)]) -> Vec<usize> {
        let mut adjacency = vec![BTreeSet::new(); vertex_count];
        for &(a, b) in edges {
            if a != b {
                adjacency[a].insert(b);
                adjacency[b].insert(a);
            }
        }
        let mut queue: BTreeSet<(usize, usize)> =
            adjacency.iter().enumerate().map(|(v, n)| (n.len(), v)).collect();
        let mut order = Vec::new();
        while let Some((_, v)) = queue.pop_first() {
            order.push(v);
            let neighbours: Vec<usize> = std::mem::take(&mut adjacency[v]).into_iter().collect();
            for &a in &neighbours {
                queue.remove(&(adjacency[a].len(), a));
                adjacency[a].remove(&v);
            }
            for (k, &a) in neighbours.iter().enumerate() {
                for &b in &neighbours[k + 1..] {
                    adjacency[a].insert(b);
                    adjacency[b].insert(a);
                }
            }
            for &a in &neighbours {
                queue.insert((adjacency[a].len(), a));
            }
        }
        order
    }

    #[test]
    fn a_path_is_eliminated_from_its_ends_and_a_star_leaves_its_centre_for_last() {
        // Path 0-1-2-3-4: the ends have degree 1; 0 goes first, then 1 has degree 1, and so on.
        let path: Vec<(usize, usize)> = (0..4).map(|v| (v, v + 1)).collect();
        assert_eq!(minimum_degree_order(5, path), vec![0, 1, 2, 3, 4]);
        // Star with centre 2: the leaves 0, 1, 3 go first (degree 1, lowest first); then the
        // centre and the last leaf both have degree 1, and the centre is lower.
        let star = [(2, 0), (2, 1), (2, 3), (2, 4)];
        assert_eq!(minimum_degree_order(5, star), vec![0, 1, 3, 2, 4]);
        // An isolated vertex has degree 0 and goes first; self-loops and repeats are ignored.
        assert_eq!(minimum_degree_order(3, [(1, 2), (2, 1), (1, 1)]), vec![0, 1, 2]);
        assert!(minimum_degree_order(0, []).is_empty());
    }

    #[test]
    fn eliminating_a_vertex_joins_its_neighbours() {
        // A 4-cycle 0-1-2-3-0 plus the pendant 4 on 0: 4 goes first (degree 1). Every cycle
        // vertex then has degree 2; 0 goes, which joins 1 and 3 (1: {2, 3}, 3: {1, 2}), so all
        // three left have degree 2 and the lowest, 1, goes, then 2 and 3.
        let edges = [(0, 1), (1, 2), (2, 3), (3, 0), (0, 4)];
        assert_eq!(minimum_degree_order(5, edges), vec![4, 0, 1, 2, 3]);
    }

    #[test]
    fn matches_the_tree_set_algorithm_on_random_pose_graphs() {
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        for round in 0..60 {
            let n = rng.random_range(1..400);
            // A chain (odometry) plus random chords (loop closures), some repeated.
            let mut edges: Vec<(usize, usize)> = (1..n).map(|v| (v - 1, v)).collect();
            for _ in 0..rng.random_range(0..(n / 4 + 2)) {
                edges.push((rng.random_range(0..n), rng.random_range(0..n)));
            }
            if round % 3 == 0 {
                // Dense pieces too, where fill and ties abound.
                for _ in 0..n {
                    let a = rng.random_range(0..n);
                    edges.push((a, (a + rng.random_range(1..6)) % n));
                }
            }
            let order = minimum_degree_order(n, edges.iter().copied());
            assert_eq!(order, reference_order(n, &edges), "round {round}, {n} vertices");
            let mut sorted = order.clone();
            sorted.sort_unstable();
            assert_eq!(sorted, (0..n).collect::<Vec<_>>(), "a permutation");
        }
    }
}
