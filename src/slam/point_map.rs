//! [`PointMap`]: the point-cloud map of Holz et al. 2010, sec. 2.1 (a point added only when none lies within
//! the minimum distance), with each point's [`Surface`] and a nearest-point grid for ICP's correspondences.

use super::line_fit::{line_from_axes, line_normal, principal_axes, same_face_normal};
use crate::geometry::WorldPoint;
use crate::grid::{ChunkedCells, GridGeometry};

const NONE: u32 = u32::MAX;
/// A normal estimated from this many points is final: later neighbours no longer refresh it.
const NORMAL_SUPPORT_FINAL: u8 = 7;

/// What the stored points around a point look like.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Surface {
    /// A line-like neighbourhood with this unit normal through this anchor point: match along
    /// the normal only.
    Line([f64; 2], WorldPoint),
    /// A dense neighbourhood that is not line-like (a corner, clutter): match point to point.
    Corner,
    /// Too few neighbours yet, typically the end of a wall at the border of what is mapped: a
    /// point-to-point match there would drag new scan points back into the mapped part, so it is
    /// not used.
    Sparse,
}

/// The map of section 2.1: an unordered point cloud in the map frame, to which a point is added
/// only when no stored point lies within `min_point_distance_m`, so it stays bounded however long
/// the robot looks at the same place. Each point keeps the unit normal of the stored points around
/// it (zero while that neighbourhood is not line-like), refreshed as neighbours arrive until
/// enough of them support it.
///
/// Two lookups serve it: exact buckets of the minimum distance's size (for the insertion rule),
/// and a nearest-point grid over the map's cells, stamped out to the correspondence radius on
/// every insertion, which answers ICP's correspondence queries in O(1). It returns the stored
/// point nearest to the query's cell centre, which is within half a cell diagonal of the nearest
/// to the query itself; point-to-line residuals along the matched point's normal make that
/// approximation harmless.
pub struct PointMap {
    /// Per point, its position and its bucket's next point.
    stored: Vec<Stored>,
    /// Per point, what ICP reads of it besides the position.
    attributes: Vec<Attributes>,
    min_distance_m: f64,
    buckets: GridGeometry,
    /// Per bucket, its newest point ([`NONE`] for none); chunked, so empty space costs nothing.
    bucket_head: ChunkedCells<u32>,
    /// Cells of the bucket grid around a query that [`Self::nearest_refined`] searches: the
    /// minimum distance in bucket cells, rounded up.
    refine_reach_cells: i32,
    /// Whether the bucket grid has the lookup grid's origin and cell size (bit for bit), so that a
    /// query's lookup cell is its bucket cell too and need not be computed twice.
    buckets_match_lookup: bool,
    lookup: GridGeometry,
    lookup_radius_m: f64,
    /// Per lookup cell, the stored point nearest to its centre within the lookup radius
    /// ([`NONE`] for none); chunked, so cells far from every stored point cost nothing. Its
    /// distance is not kept: [`Self::stamp`] computes it again from the point, bit for bit.
    nearest: ChunkedCells<u32>,
    /// Stored points within this distance of a point estimate its normal.
    normal_radius_m: f64,
    /// A return that the minimum-distance rule leaves out and that lies within this of its nearest
    /// stored point's line (along the normal) is averaged into that line's anchor; 0: never (see
    /// [`Self::with_anchor_averaging`]).
    anchor_gate_m: f64,
}

/// A stored point in the order of insertion, with the link of its bucket's list (newest first).
#[derive(Debug, Clone, Copy)]
struct Stored {
    point_in_map: WorldPoint,
    /// The next (older) point of the same bucket, [`NONE`] at the end.
    next_in_bucket: u32,
}

/// What a stored point's neighbourhood and observation say (kept apart from the positions the
/// bucket searches scan).
#[derive(Debug, Clone, Copy)]
struct Attributes {
    /// The unit normal of the stored points around it, `[0, 0]` while not line-like.
    normal: [f64; 2],
    /// The centroid of the neighbourhood its normal came from: the line ICP matches against
    /// passes through it (a smoother anchor than the one noisy return).
    anchor_in_map: WorldPoint,
    /// How many points the normal was estimated from.
    normal_support: u8,
    /// The unit vector from it towards the sensor that first observed it (`[0, 0]` if unknown):
    /// which side of its surface was seen.
    view: [f64; 2],
    /// The anchor the normal's fit gave, before any later return was averaged in.
    anchor_fit: WorldPoint,
    /// The later returns averaged into the anchor: the sum of their offsets from `anchor_fit`
    /// along the normal, and their count.
    offset_sum_m: f64,
    offset_count: u32,
}

/// `v.floor() as i32`, bit for bit (saturating, NaN to 0), without the library call `floor` is
/// on targets without SSE 4.1: truncation towards zero, one less for a negative non-integer.
#[inline]
fn floor_to_i32(v: f64) -> i32 {
    let t = v as i32;
    if (t as f64) > v { t.saturating_sub(1) } else { t }
}

/// [`GridGeometry::cell_of`] with [`floor_to_i32`] (the same cell).
#[inline]
fn cell_of(g: &GridGeometry, p: WorldPoint) -> (i32, i32) {
    (
        floor_to_i32((p.x_m - g.origin.x_m) / g.resolution_m),
        floor_to_i32((p.y_m - g.origin.y_m) / g.resolution_m),
    )
}

/// The cells `c - reach ..= c + reach` of an axis of `size` cells that lie in the grid, in
/// ascending order.
#[inline]
fn clipped_span(c: i32, reach: i32, size: u32) -> std::ops::Range<usize> {
    let (c, reach) = (i64::from(c), i64::from(reach));
    let (lo, hi) = ((c - reach).max(0), (c + reach + 1).min(i64::from(size)));
    if lo < hi { lo as usize..hi as usize } else { 0..0 }
}

impl PointMap {
    /// A map over `geometry` (the reflection grid's cells) whose nearest-point queries reach
    /// `lookup_radius_m`.
    pub fn new(geometry: GridGeometry, min_distance_m: f64, lookup_radius_m: f64) -> Self {
        let buckets = GridGeometry::covering(geometry.origin, geometry.max_corner(), min_distance_m);
        Self {
            stored: Vec::new(),
            attributes: Vec::new(),
            min_distance_m,
            bucket_head: ChunkedCells::new(buckets.len(), NONE),
            buckets,
            refine_reach_cells: (min_distance_m / buckets.resolution_m).ceil() as i32,
            buckets_match_lookup: buckets.origin.x_m.to_bits() == geometry.origin.x_m.to_bits()
                && buckets.origin.y_m.to_bits() == geometry.origin.y_m.to_bits()
                && buckets.resolution_m.to_bits() == geometry.resolution_m.to_bits(),
            lookup: geometry,
            lookup_radius_m,
            nearest: ChunkedCells::new(geometry.len(), NONE),
            normal_radius_m: super::NORMAL_RADIUS_DEFAULT_M,
            anchor_gate_m: 0.0,
        }
    }

    /// The map with normals estimated over `radius_m` instead of
    /// [`super::NORMAL_RADIUS_DEFAULT_M`] (see `SlamConfig::normal_radius_m`).
    pub fn with_normal_radius(mut self, radius_m: f64) -> Self {
        self.normal_radius_m = radius_m;
        self
    }

    /// The map with later returns averaged into the lines they fall on (`gate_m` > 0; see
    /// `SlamConfig::anchor_averaging_gate_m`). The minimum-distance rule keeps a wall as its first
    /// scan saw it: each line's anchor is the centroid of a few returns of one or two scans, with
    /// their noise and those scans' pose error, for good. Every later return left out by the rule
    /// that falls on the same face within `gate_m` of the nearest stored point's line moves that
    /// line's anchor along its normal to the mean of all its returns (the fit's counted once per
    /// point it came from). The normal and the point itself stay; a refreshed normal starts its
    /// mean again.
    pub fn with_anchor_averaging(mut self, gate_m: f64) -> Self {
        self.anchor_gate_m = if gate_m.is_finite() && gate_m > 0.0 { gate_m } else { 0.0 };
        self
    }

    pub fn len(&self) -> usize {
        self.stored.len()
    }

    pub fn is_empty(&self) -> bool {
        self.stored.is_empty()
    }

    /// The minimum distance between two stored points: the map's point spacing.
    pub fn min_distance_m(&self) -> f64 {
        self.min_distance_m
    }

    pub fn point(&self, index: u32) -> WorldPoint {
        self.stored[index as usize].point_in_map
    }

    /// The unit normal stored with point `index`, `[0, 0]` if none.
    pub fn normal(&self, index: u32) -> [f64; 2] {
        self.attributes[index as usize].normal
    }

    /// The unit vector from point `index` towards the sensor that first observed it, `[0, 0]` if
    /// it was inserted without one.
    #[inline]
    pub fn view(&self, index: u32) -> [f64; 2] {
        self.attributes[index as usize].view
    }

    /// How ICP may use point `index` as a correspondence.
    #[inline]
    pub fn surface(&self, index: u32) -> Surface {
        let a = &self.attributes[index as usize];
        let [nx, ny] = a.normal;
        if nx != 0.0 || ny != 0.0 {
            Surface::Line([nx, ny], a.anchor_in_map)
        } else if a.normal_support >= NORMAL_SUPPORT_FINAL {
            Surface::Corner
        } else {
            Surface::Sparse
        }
    }

    /// Forgets every point: the map as [`Self::new`] made it (its chunks freed).
    pub fn clear(&mut self) {
        self.stored.clear();
        self.attributes.clear();
        self.bucket_head.reset();
        self.nearest.reset();
    }

    /// The stored point nearest to the centre of `query`'s cell, if one lies within the lookup
    /// radius of that centre.
    #[inline]
    pub fn nearest_to(&self, query: WorldPoint) -> Option<u32> {
        self.lookup_cell(query).map(|(_, n)| n)
    }

    /// `query`'s lookup cell (x, y) and the stored point nearest to its centre (see
    /// [`Self::nearest_to`]).
    #[inline]
    fn lookup_cell(&self, query: WorldPoint) -> Option<((usize, usize), u32)> {
        let g = &self.lookup;
        let fx = (query.x_m - g.origin.x_m) / g.resolution_m;
        let fy = (query.y_m - g.origin.y_m) / g.resolution_m;
        if !(fx >= 0.0 && fy >= 0.0 && fx < g.width as f64 && fy < g.height as f64) {
            return None;
        }
        // Both in [0, width or height), below 2³²: the u32 conversion truncates alike and is
        // cheaper than the usize one.
        let (x, y) = (fx as u32 as usize, fy as u32 as usize);
        let n = self.nearest[y * g.width as usize + x];
        (n != NONE).then_some(((x, y), n))
    }

    /// Calls `f` with every stored point within `radius_m` of `p` until `f` returns true;
    /// returns whether it did. Buckets are visited row by row, each bucket's points newest first.
    fn any_within(&self, p: WorldPoint, radius_m: f64, mut f: impl FnMut(u32, f64) -> bool) -> bool {
        let g = &self.buckets;
        let (cx, cy) = cell_of(g, p);
        let reach = (radius_m / g.resolution_m).ceil() as i32;
        let r2 = radius_m * radius_m;
        let w = g.width as usize;
        let xs = clipped_span(cx, reach, g.width);
        for y in clipped_span(cy, reach, g.height) {
            for &head in self.bucket_head.range(y * w + xs.start..y * w + xs.end) {
                let mut j = head;
                while j != NONE {
                    let s = self.stored[j as usize];
                    let (ex, ey) = (s.point_in_map.x_m - p.x_m, s.point_in_map.y_m - p.y_m);
                    let d2 = ex * ex + ey * ey;
                    if d2 <= r2 && f(j, d2) {
                        return true;
                    }
                    j = s.next_in_bucket;
                }
            }
        }
        false
    }

    /// Lowers `best` (squared distance in m², index) to the stored point strictly nearer to
    /// `query` than `best.0` in the buckets within [`Self::refine_reach_cells`] of bucket
    /// `(cx, cy)`, the first such in [`Self::any_within`]'s order on ties.
    #[inline]
    fn refine_in_buckets(&self, (cx, cy): (i32, i32), query: WorldPoint, best: &mut (f64, u32)) {
        let g = &self.buckets;
        let reach = self.refine_reach_cells;
        let w = g.width as usize;
        let xs = clipped_span(cx, reach, g.width);
        for y in clipped_span(cy, reach, g.height) {
            for &head in self.bucket_head.range(y * w + xs.start..y * w + xs.end) {
                let mut j = head;
                while j != NONE {
                    let s = self.stored[j as usize];
                    let (ex, ey) = (s.point_in_map.x_m - query.x_m, s.point_in_map.y_m - query.y_m);
                    let d2 = ex * ex + ey * ey;
                    if d2 < best.0 {
                        *best = (d2, j);
                    }
                    j = s.next_in_bucket;
                }
            }
        }
    }

    /// Whether a stored point lies strictly within the minimum distance of `p`.
    pub fn has_point_near(&self, p: WorldPoint) -> bool {
        let d2_min = self.min_distance_m * self.min_distance_m;
        self.any_within(p, self.min_distance_m, |_, d2| d2 < d2_min)
    }

    /// The stored point nearest to `query`: exact when one lies within the minimum distance,
    /// else [`Self::nearest_to`]'s candidate.
    #[inline]
    pub fn nearest_refined(&self, query: WorldPoint) -> Option<u32> {
        let ((x, y), candidate) = self.lookup_cell(query)?;
        let q = self.stored[candidate as usize].point_in_map;
        let (ex, ey) = (q.x_m - query.x_m, q.y_m - query.y_m);
        let mut best = (ex * ex + ey * ey, candidate);
        if best.0 <= self.min_distance_m * self.min_distance_m {
            // Only a point strictly nearer than the candidate replaces it, and the candidate lies
            // within the minimum distance: exactly the points `any_within` would offer. With the
            // grids aligned, the lookup cell (in the grid, so its coordinates are the floors) is
            // the bucket cell.
            let bucket =
                if self.buckets_match_lookup { (x as i32, y as i32) } else { cell_of(&self.buckets, query) };
            self.refine_in_buckets(bucket, query, &mut best);
        }
        Some(best.1)
    }

    /// Re-estimates the normal of point `j` from the stored points around it.
    fn refresh_normal(&mut self, j: u32) {
        let p = self.stored[j as usize].point_in_map;
        let mut near = [WorldPoint::new(0.0, 0.0); 32];
        let mut views = [[0.0; 2]; 32];
        let mut n = 0usize;
        self.any_within(p, self.normal_radius_m, |k, _| {
            near[n] = self.stored[k as usize].point_in_map;
            views[n] = self.attributes[k as usize].view;
            n += 1;
            n == near.len()
        });
        let (normal, anchor) = if n < 3 {
            line_normal(&near[..n])
        } else {
            let axes = principal_axes(&near[..n]);
            match line_from_axes(axes) {
                ([0.0, 0.0], centroid) => {
                    let own = (p, self.attributes[j as usize].view);
                    same_face_normal(&near[..n], &views[..n], own, axes).unwrap_or(([0.0, 0.0], centroid))
                }
                line => line,
            }
        };
        let a = &mut self.attributes[j as usize];
        a.normal_support = n.min(u8::MAX as usize) as u8;
        a.normal = normal;
        a.anchor_in_map = anchor;
        a.anchor_fit = anchor;
        a.offset_sum_m = 0.0;
        a.offset_count = 0;
    }

    /// Averages return `p`, seen from `sensor_in_map` and left out by the minimum-distance rule,
    /// into the anchor of its nearest stored point's line (see [`Self::with_anchor_averaging`]).
    fn average_into_anchor(&mut self, p: WorldPoint, sensor_in_map: WorldPoint) {
        let Some(j) = self.nearest_refined(p) else {
            return;
        };
        let a = &mut self.attributes[j as usize];
        let [nx, ny] = a.normal;
        // The same face: seen from the side the point was first seen from.
        let side = a.view[0] * (sensor_in_map.x_m - p.x_m) + a.view[1] * (sensor_in_map.y_m - p.y_m);
        let same_face = side > 0.0; // false for NaN too
        if (nx == 0.0 && ny == 0.0) || !same_face {
            return;
        }
        let offset_m = nx * (p.x_m - a.anchor_fit.x_m) + ny * (p.y_m - a.anchor_fit.y_m);
        let within_gate = offset_m.abs() <= self.anchor_gate_m; // false for NaN too
        if !within_gate {
            return;
        }
        a.offset_sum_m += offset_m;
        a.offset_count = a.offset_count.saturating_add(1);
        let mean_m = a.offset_sum_m / (f64::from(a.normal_support) + f64::from(a.offset_count));
        a.anchor_in_map = WorldPoint::new(a.anchor_fit.x_m + nx * mean_m, a.anchor_fit.y_m + ny * mean_m);
    }

    /// Adds `p` unless a stored point lies within the minimum distance or `p` is outside the map,
    /// and refreshes the normals around it. Returns whether it was added.
    pub fn insert(&mut self, p: WorldPoint) -> bool {
        self.insert_seen_from(p, p)
    }

    /// [`Self::insert`] for a point observed from `sensor_in_map`, which is remembered as the side
    /// of the surface that was seen (none if the two coincide). A point left out is averaged into
    /// its line if the map is so made ([`Self::with_anchor_averaging`]).
    pub fn insert_seen_from(&mut self, p: WorldPoint, sensor_in_map: WorldPoint) -> bool {
        if !p.is_finite() {
            return false;
        }
        if self.has_point_near(p) {
            if self.anchor_gate_m > 0.0 {
                self.average_into_anchor(p, sensor_in_map);
            }
            return false;
        }
        let (bx, by) = cell_of(&self.buckets, p);
        let Some(bucket) = self.buckets.flat_index(crate::grid::CellIndex::new(bx, by)) else {
            return false;
        };
        let index = self.stored.len() as u32;
        self.stored.push(Stored { point_in_map: p, next_in_bucket: self.bucket_head[bucket] });
        let (vx, vy) = (sensor_in_map.x_m - p.x_m, sensor_in_map.y_m - p.y_m);
        let norm = vx.hypot(vy);
        let view = if norm > 0.0 && norm.is_finite() { [vx / norm, vy / norm] } else { [0.0, 0.0] };
        self.attributes.push(Attributes {
            normal: [0.0, 0.0],
            anchor_in_map: p,
            normal_support: 0,
            view,
            anchor_fit: p,
            offset_sum_m: 0.0,
            offset_count: 0,
        });
        self.bucket_head[bucket] = index;
        self.stamp(index, p);
        let mut stale = Vec::new();
        self.any_within(p, self.normal_radius_m, |k, _| {
            if self.attributes[k as usize].normal_support < NORMAL_SUPPORT_FINAL {
                stale.push(k);
            }
            false
        });
        for k in stale {
            self.refresh_normal(k);
        }
        true
    }

    fn stamp(&mut self, index: u32, p: WorldPoint) {
        let g = self.lookup;
        let r_cells = (self.lookup_radius_m / g.resolution_m).ceil() as i64;
        let (cell_x, cell_y) = cell_of(&g, p);
        let r2 = self.lookup_radius_m * self.lookup_radius_m;
        let (w, h) = (g.width as i64, g.height as i64);
        let (x0, x1) = ((cell_x as i64 - r_cells).max(0), (cell_x as i64 + r_cells).min(w - 1));
        let (y0, y1) = ((cell_y as i64 - r_cells).max(0), (cell_y as i64 + r_cells).min(h - 1));
        for y in y0..=y1 {
            let cy = g.origin.y_m + (y as f64 + 0.5) * g.resolution_m;
            let ey = cy - p.y_m;
            let row = (y * w) as usize;
            for x in x0..=x1 {
                let cx = g.origin.x_m + (x as f64 + 0.5) * g.resolution_m;
                let ex = cx - p.x_m;
                let d2 = ex * ex + ey * ey;
                if d2 > r2 {
                    continue;
                }
                let i = row + x as usize;
                let d2 = d2 as f32;
                // The cell's current point's squared distance, as computed when it was stamped.
                let current = self.nearest[i];
                let current_d2 = match self.stored.get(current as usize) {
                    Some(q) => {
                        let (qx, qy) = (cx - q.point_in_map.x_m, cy - q.point_in_map.y_m);
                        (qx * qx + qy * qy) as f32
                    }
                    None => f32::INFINITY,
                };
                if d2 < current_d2 {
                    self.nearest[i] = index;
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn map() -> PointMap {
        PointMap::new(GridGeometry::new(WorldPoint::new(0.0, 0.0), 0.05, 100, 100), 0.05, 0.5)
    }

    #[test]
    fn minimum_distance_rule_and_nearest_lookup() {
        let mut m = map();
        assert!(m.insert(WorldPoint::new(1.0, 1.0)));
        assert!(!m.insert(WorldPoint::new(1.03, 1.0)), "3 cm from a stored point");
        assert!(m.insert(WorldPoint::new(1.06, 1.0)));
        assert_eq!(m.len(), 2);
        assert_eq!(m.nearest_to(WorldPoint::new(0.9, 1.0)), Some(0));
        assert_eq!(m.nearest_to(WorldPoint::new(1.2, 1.0)), Some(1));
        assert_eq!(m.nearest_to(WorldPoint::new(3.0, 3.0)), None, "beyond the lookup radius");
        assert_eq!(m.nearest_to(WorldPoint::new(-1.0, 1.0)), None, "outside the map");
        assert!(!m.insert(WorldPoint::new(f64::NAN, 1.0)));
        assert_eq!(m.nearest_refined(WorldPoint::new(1.07, 1.01)), Some(1));
    }

    /// The nearest-point lookup as it was before the aligned-grid shortcut: the candidate, lowered
    /// through [`PointMap::any_within`].
    fn nearest_refined_reference(m: &PointMap, query: WorldPoint) -> Option<u32> {
        let candidate = m.nearest_to(query)?;
        let q = m.point(candidate);
        let (ex, ey) = (q.x_m - query.x_m, q.y_m - query.y_m);
        let mut best = (ex * ex + ey * ey, candidate);
        if best.0 <= m.min_distance_m * m.min_distance_m {
            m.any_within(query, m.min_distance_m, |j, d2| {
                if d2 < best.0 {
                    best = (d2, j);
                }
                false
            });
        }
        Some(best.1)
    }

    #[test]
    fn refined_lookup_matches_the_bucket_search() {
        use rand::{Rng, SeedableRng};
        for origin in [WorldPoint::new(0.0, 0.0), WorldPoint::new(-3.17, 2.03)] {
            let mut m = PointMap::new(GridGeometry::new(origin, 0.05, 80, 60), 0.05, 0.5);
            assert!(m.buckets_match_lookup);
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
            let at = |rng: &mut rand_chacha::ChaCha8Rng| {
                WorldPoint::new(
                    origin.x_m + rng.random_range(-0.2..4.2),
                    origin.y_m + rng.random_range(-0.2..3.2),
                )
            };
            for _ in 0..1500 {
                let p = at(&mut rng);
                m.insert(p);
            }
            for _ in 0..20000 {
                let q = at(&mut rng);
                assert_eq!(m.nearest_refined(q), nearest_refined_reference(&m, q), "{q:?}");
            }
        }
    }

    #[test]
    fn fast_floor_is_floor() {
        for v in
            [0.0, -0.0, 0.5, -0.5, 1.0, -1.0, 2.9999, -2.0000001, 1e10, -1e10, 2147483647.5, -2147483648.5]
                .into_iter()
                .chain([f64::NAN, f64::INFINITY, f64::NEG_INFINITY, -2147483648.0, -2147483649.0])
        {
            assert_eq!(floor_to_i32(v), v.floor() as i32, "{v}");
        }
    }

    #[test]
    fn a_wall_gets_its_normal() {
        let mut m = map();
        for i in 0..20 {
            m.insert(WorldPoint::new(2.0 + 0.003 * (i % 2) as f64, 1.0 + 0.06 * i as f64));
        }
        let [nx, ny] = m.normal(10);
        assert!((nx.abs() - 1.0).abs() < 0.01 && ny.abs() < 0.1, "{nx} {ny}");
        let lone = m.len() as u32;
        m.insert(WorldPoint::new(4.0, 4.0));
        assert_eq!(m.normal(lone), [0.0, 0.0], "a lone point has no normal");
    }
}
