//! [`CoverageReference`]: the world's free cells that the robot's footprint can reach from the start, and a
//! map's coverage: the fraction of them it has observed (in the world frame or, aligned, in another).

use crate::geometry::WorldPoint;
use crate::grid::{CellBits, DistanceTransform, GridGeometry, ReflectionGrid, set_bits};
use crate::world::{World, clearance_sq_cells};
use std::sync::OnceLock;

/// The world's free cells that the robot's circular footprint can reach from the start: the
/// denominator of `coverage`.
pub struct CoverageReference {
    /// The reference cells, one bit per world-grid cell by flat index (their centres are
    /// computed when needed: keeping them cost 16 bytes per cell, 19 MB on a 4.7-million-cell
    /// map; their indices 4 bytes, 4.7 MB there; the bits 0.6 MB).
    cells: Vec<u64>,
    cell_count: usize,
    world_geometry: GridGeometry,
    /// For the map geometry [`Self::coverage`] was first asked about: the map cells of the
    /// reference cells' centres, so that the coverage sampled through a trial costs only the
    /// map's observed box, not a lookup per reference cell. A trial's map geometry is fixed.
    in_map: OnceLock<(GridGeometry, InMap)>,
}

/// The map cells of the reference cells' centres, for one map geometry: how many centres lie in
/// each map cell, in binary, one bit plane per binary digit (plane `b` holds digit `b` of every
/// map cell's count). The coverage is then `Σ_b 2^b ×` the popcount of plane `b` over the
/// observed cells of the map's observed box: a map of the world's resolution aligned with it
/// (the usual case) has one plane (0.6 MB on `ipa_office_g`), a map twice as coarse as its
/// world (hospital, cave: up to four centres per map cell) three. Centres outside the map are
/// never observed and are left out.
#[derive(Debug, PartialEq)]
struct InMap {
    planes: Vec<CellBits>,
}

impl InMap {
    /// One more centre in map cell `flat`: a binary increment of its digits, carried upwards.
    fn add_one(&mut self, flat: usize, len: usize) {
        for b in 0.. {
            if b == self.planes.len() {
                self.planes.push(CellBits::new(len));
            }
            let plane = &mut self.planes[b];
            if !plane.get(flat) {
                plane.set(flat, true);
                return;
            }
            plane.set(flat, false);
        }
    }
}

impl CoverageReference {
    /// Free cells within `radius_m` of a footprint centre that is reachable from `start` (an
    /// 8-connected flood fill over centres whose clearance is at least `radius_m`).
    pub fn new(world: &World, start: WorldPoint, radius_m: f64) -> Self {
        let g = *world.geometry();
        let (w, h) = (g.width as usize, g.height as usize);
        let r_cells = radius_m / g.resolution_m;
        let r_sq = (r_cells * r_cells) as f32;
        let clearance = clearance_sq_cells(world);
        let ok = |i: usize| world.is_free_flat(i) && clearance[i] >= r_sq;
        let mut reached = vec![false; w * h];
        let mut stack = Vec::new();
        if let Some(s) = g.flat_index(g.cell_of(start))
            && ok(s)
        {
            reached[s] = true;
            stack.push(s);
        }
        while let Some(i) = stack.pop() {
            let (x, y) = ((i % w) as i64, (i / w) as i64);
            for dy in -1..=1 {
                for dx in -1..=1 {
                    let (nx, ny) = (x + dx, y + dy);
                    if nx < 0 || ny < 0 || nx >= w as i64 || ny >= h as i64 {
                        continue;
                    }
                    let j = ny as usize * w + nx as usize;
                    if !reached[j] && ok(j) {
                        reached[j] = true;
                        stack.push(j);
                    }
                }
            }
        }
        let mut to_centres = DistanceTransform::default();
        to_centres.compute(w, h, |i| reached[i]);
        let d = to_centres.squared_distance_cells();
        let mut cells = vec![0u64; (w * h).div_ceil(64)];
        let mut cell_count = 0;
        for i in (0..w * h).filter(|&i| world.is_free_flat(i) && d[i] <= r_sq) {
            cells[i >> 6] |= 1 << (i & 63);
            cell_count += 1;
        }
        Self { cells, cell_count, world_geometry: g, in_map: OnceLock::new() }
    }

    /// The reference cells without the cached map lookup (for tests).
    #[cfg(test)]
    fn clone_cells(&self) -> Self {
        Self {
            cells: self.cells.clone(),
            cell_count: self.cell_count,
            world_geometry: self.world_geometry,
            in_map: OnceLock::new(),
        }
    }

    pub fn cell_count(&self) -> usize {
        self.cell_count
    }

    /// The world-grid flat indices of the reference cells, ascending.
    fn reference_cells(&self) -> impl Iterator<Item = u32> + '_ {
        set_bits(&self.cells)
    }

    /// Maps the reference cells onto the cells of a map with geometry `g`, once (the first
    /// geometry asked for is kept): a trial's setup does it, so that the first coverage sample
    /// does not pay for it inside the trial.
    pub fn prepare_for(&self, g: &GridGeometry) {
        self.in_map_of(g);
    }

    fn in_map_of(&self, g: &GridGeometry) -> &(GridGeometry, InMap) {
        self.in_map.get_or_init(|| (*g, self.map_cells(g)))
    }

    /// The map flat index (in a map of geometry `g`) of the centre of world cell `i`.
    fn map_flat_of(&self, g: &GridGeometry, i: u32) -> Option<usize> {
        let world = &self.world_geometry;
        g.flat_index(g.cell_of(world.center_of(world.cell_at(i as usize))))
    }

    /// The [`InMap`] of a map of geometry `g`.
    fn map_cells(&self, g: &GridGeometry) -> InMap {
        let mut in_map = InMap { planes: Vec::new() };
        for f in self.reference_cells().filter_map(|i| self.map_flat_of(g, i)) {
            in_map.add_one(f, g.len());
        }
        in_map
    }

    /// The fraction of reference cells whose centre lies in an observed cell of `map`.
    pub fn coverage(&self, map: &ReflectionGrid) -> f64 {
        let g = map.geometry();
        let (cached, in_map) = self.in_map_of(g);
        if cached != g || self.cell_count == 0 {
            return self.coverage_in(map, |p| p);
        }
        self.coverage_by(in_map, map)
    }

    /// [`Self::coverage`] of `map`, whose geometry `in_map` was made for.
    fn coverage_by(&self, in_map: &InMap, map: &ReflectionGrid) -> f64 {
        // Only cells in the observed box can be observed.
        let Some((x0, y0, x1, y1)) = map.observed_bounds() else { return 0.0 };
        let width = map.geometry().width as usize;
        let observed: usize = in_map
            .planes
            .iter()
            .enumerate()
            .map(|(digit, plane)| {
                let ones: usize = (y0..=y1)
                    .map(|y| common_ones(plane.words(), map.known_words(), y * width + x0, y * width + x1))
                    .sum();
                ones << digit
            })
            .sum();
        observed as f64 / self.cell_count as f64
    }

    /// [`Self::coverage`] of a map whose frame is not the world's: each reference centre is
    /// taken into the map frame by `world_to_map` first (for example by the inverse of the
    /// trajectory's best alignment, [`super::TrajectoryAlignment::world_to_map`]).
    pub fn coverage_in(&self, map: &ReflectionGrid, world_to_map: impl Fn(WorldPoint) -> WorldPoint) -> f64 {
        if self.cell_count == 0 {
            return 0.0;
        }
        let (g, world) = (map.geometry(), &self.world_geometry);
        let observed = self
            .reference_cells()
            .map(|i| world_to_map(world.center_of(world.cell_at(i as usize))))
            .filter(|&p| g.flat_index(g.cell_of(p)).is_some_and(|i| !map.is_unknown(i)))
            .count();
        observed as f64 / self.cell_count as f64
    }
}

/// How many bits `first..=last` are set in both `a` and `b` (bit `i % 64` of word `i / 64`).
fn common_ones(a: &[u64], b: &[u64], first: usize, last: usize) -> usize {
    let (first_word, last_word) = (first >> 6, last >> 6);
    (first_word..=last_word)
        .map(|word| {
            let mut common = a[word] & b[word];
            if word == first_word {
                common &= !0u64 << (first & 63);
            }
            if word == last_word {
                common &= !0u64 >> (63 - (last & 63));
            }
            common.count_ones() as usize
        })
        .sum()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grid::CellCounts;
    use crate::world::FreeRule;

    /// A 10 × 10-cell room of 0.1 m cells, walled on its border (P2 PGM: 0 wall, 254 free).
    pub(super) fn room() -> World {
        let mut pgm = String::from("P2\n10 10\n255\n");
        for y in 0..10 {
            for x in 0..10 {
                let wall = x == 0 || y == 0 || x == 9 || y == 9;
                pgm.push_str(if wall { "0 " } else { "254 " });
            }
            pgm.push('\n');
        }
        let yaml = "image: room.pgm\nresolution: 0.1\norigin: [0.0, 0.0, 0.0]\nnegate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n";
        World::from_bytes("room", yaml, pgm.as_bytes(), FreeRule::MapServer).unwrap()
    }

    /// By hand: a 0.15 m footprint (1.5 cells) fits where the nearest wall cell is 2 cells away,
    /// the centres 2..=7 in x and y; every one of the 8 × 8 free cells lies within 1.5 cells of
    /// such a centre, so the reference is all 64. A map that has observed the columns x ≤ 4 (5
    /// of them, 4 free) covers 4 × 8 = 32 of them: 0.5. Shifted 0.2 m to the right by its
    /// frame, the map's columns x ≤ 4 are the world's x ≤ 2 (2 free columns): 0.25.
    #[test]
    fn coverage_of_a_walled_room_is_the_hand_counted_fraction() {
        let world = room();
        let reference = CoverageReference::new(&world, WorldPoint::new(0.55, 0.55), 0.15);
        assert_eq!(reference.cell_count(), 64);
        let mut map = ReflectionGrid::new(*world.geometry());
        assert_eq!(reference.coverage(&map), 0.0);
        for y in 0..10 {
            for x in 0..5 {
                map.set(y * 10 + x, CellCounts { hits: 0, misses: 1 });
            }
        }
        assert_eq!(reference.coverage(&map), 0.5);
        let shifted = reference.coverage_in(&map, |p| WorldPoint::new(p.x_m + 0.2, p.y_m));
        assert_eq!(shifted, 0.25);
        // A start in the wall reaches nothing: no reference, coverage 0 rather than NaN.
        let walled = CoverageReference::new(&world, WorldPoint::new(0.05, 0.05), 0.15);
        assert_eq!((walled.cell_count(), walled.coverage(&map)), (0, 0.0));
    }
    /// The coverage counted in the observed box is the coverage counted over every reference
    /// cell, on maps coarser than the world, shifted against it, and observed in patches.
    #[test]
    fn counting_in_the_observed_box_counts_every_observed_reference_cell() {
        use rand::{Rng, SeedableRng};
        let world = room();
        let reference = CoverageReference::new(&world, WorldPoint::new(0.55, 0.55), 0.15);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(16);
        for (origin, resolution_m, side) in
            [((0.0, 0.0), 0.1, 10), ((-0.33, 0.07), 0.2, 7), ((0.21, -0.4), 0.05, 30)]
        {
            let geometry = GridGeometry::new(WorldPoint::new(origin.0, origin.1), resolution_m, side, side);
            let mut map = ReflectionGrid::new(geometry);
            for _ in 0..12 {
                for _ in 0..rng.random_range(1..6) {
                    map.set(rng.random_range(0..geometry.len()), CellCounts { hits: 0, misses: 1 });
                }
                let fresh = reference.clone_cells();
                assert_eq!(fresh.coverage(&map), reference.coverage_in(&map, |p| p), "{geometry:?}");
                // Prepared for this map's geometry (as a trial's setup does), or for another one
                // (the map's is then counted without the cache): the same count.
                for prepared_for in [geometry, GridGeometry::new(WorldPoint::new(-1.0, 0.0), 0.3, 4, 4)] {
                    let prepared = reference.clone_cells();
                    prepared.prepare_for(&prepared_for);
                    assert_eq!(
                        prepared.coverage(&map),
                        reference.coverage_in(&map, |p| p),
                        "{prepared_for:?}"
                    );
                }
            }
        }
    }
}

#[cfg(test)]
mod bits_tests {
    use super::*;
    use crate::grid::CellCounts;
    use rand::{Rng, SeedableRng};

    /// The bit planes count exactly what a lookup of every reference centre counts: on maps of
    /// the world's cells, finer and shifted, and with rows of 67 cells that straddle 64-bit words
    /// (one plane: one centre per map cell); on maps two and three times coarser (up to 4 and 9
    /// centres per map cell: three and four planes, so digits carry) and a map too small for the
    /// reference (centres outside it are never observed); with cells observed and then set back
    /// to unknown.
    #[test]
    fn bit_planes_count_what_a_lookup_of_every_centre_counts() {
        let world = tests::room();
        let reference = CoverageReference::new(&world, WorldPoint::new(0.55, 0.55), 0.15);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(38);
        for (origin, resolution_m, (w, h), planes_expected) in [
            ((0.0, 0.0), 0.1, (10, 10), 1),
            ((-0.12, 0.03), 0.05, (31, 30), 1),
            ((-3.0, 0.0), 0.1, (67, 12), 1),
            ((0.0, 0.0), 0.2, (5, 5), 3),
            ((-0.33, 0.07), 0.2, (7, 7), 3),
            ((0.0, 0.0), 0.3, (4, 4), 4),
            ((0.0, 0.0), 0.1, (5, 10), 1),
        ] {
            let g = GridGeometry::new(WorldPoint::new(origin.0, origin.1), resolution_m, w, h);
            let in_map = reference.map_cells(&g);
            assert_eq!(in_map.planes.len(), planes_expected, "{g:?}");
            // Digit by digit, the planes hold each map cell's number of centres.
            let centres_in = |f: usize| {
                reference.reference_cells().filter(|&i| reference.map_flat_of(&g, i) == Some(f)).count()
            };
            for f in 0..g.len() {
                let digits: usize =
                    in_map.planes.iter().enumerate().map(|(b, p)| usize::from(p.get(f)) << b).sum();
                assert_eq!(digits, centres_in(f), "{g:?} cell {f}");
            }
            let mut map = ReflectionGrid::new(g);
            for round in 0..40 {
                for _ in 0..rng.random_range(1..8) {
                    let counts = if round % 5 == 4 {
                        CellCounts::default()
                    } else {
                        CellCounts { hits: 0, misses: 1 }
                    };
                    map.set(rng.random_range(0..g.len()), counts);
                }
                let by_lookup = reference.coverage_in(&map, |p| p);
                assert_eq!(reference.coverage_by(&in_map, &map).to_bits(), by_lookup.to_bits(), "{g:?}");
            }
        }
    }

    /// The masked popcount of a range of bits is the count of the bits one by one.
    #[test]
    fn common_ones_counts_the_range_bit_by_bit() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let (a, b): (Vec<u64>, Vec<u64>) = (0..4).map(|_| (rng.random::<u64>(), rng.random::<u64>())).unzip();
        let bit = |words: &[u64], i: usize| words[i >> 6] >> (i & 63) & 1 == 1;
        for first in 0..256 {
            for last in (first..256).step_by(7).chain([first, 255]) {
                let expected = (first..=last).filter(|&i| bit(&a, i) && bit(&b, i)).count();
                assert_eq!(common_ones(&a, &b, first, last), expected, "{first}..={last}");
            }
        }
    }
}
