use crate::geometry::WorldPoint;
use crate::grid::GridGeometry;

const NONE: u32 = u32::MAX;
/// Stored points within this distance of a point estimate its normal.
const NORMAL_RADIUS_M: f64 = 0.15;
/// A neighbourhood is line-like, and its normal trusted, when the smaller covariance eigenvalue is
/// at most this fraction of the larger.
const LINE_EIGEN_RATIO_MAX: f64 = 0.05;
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
    points_in_map: Vec<WorldPoint>,
    normals: Vec<[f64; 2]>,
    /// Per point, the centroid of the neighbourhood its normal came from: the line ICP matches
    /// against passes through it (a smoother anchor than the one noisy return).
    anchors: Vec<WorldPoint>,
    normal_support: Vec<u8>,
    /// Per point, the unit vector from it towards the sensor that first observed it (`[0, 0]`
    /// if unknown): which side of its surface was seen.
    views: Vec<[f64; 2]>,
    min_distance_m: f64,
    buckets: GridGeometry,
    bucket_head: Vec<u32>,
    bucket_next: Vec<u32>,
    lookup: GridGeometry,
    lookup_radius_m: f64,
    nearest: Vec<u32>,
    nearest_d2: Vec<f32>,
}

impl PointMap {
    /// A map over `geometry` (the reflection grid's cells) whose nearest-point queries reach
    /// `lookup_radius_m`.
    pub fn new(geometry: GridGeometry, min_distance_m: f64, lookup_radius_m: f64) -> Self {
        let buckets = GridGeometry::covering(geometry.origin, geometry.max_corner(), min_distance_m);
        Self {
            points_in_map: Vec::new(),
            normals: Vec::new(),
            anchors: Vec::new(),
            normal_support: Vec::new(),
            views: Vec::new(),
            min_distance_m,
            bucket_head: vec![NONE; buckets.len()],
            buckets,
            bucket_next: Vec::new(),
            lookup: geometry,
            lookup_radius_m,
            nearest: vec![NONE; geometry.len()],
            nearest_d2: vec![f32::INFINITY; geometry.len()],
        }
    }

    pub fn len(&self) -> usize {
        self.points_in_map.len()
    }

    pub fn is_empty(&self) -> bool {
        self.points_in_map.is_empty()
    }

    /// The minimum distance between two stored points: the map's point spacing.
    pub fn min_distance_m(&self) -> f64 {
        self.min_distance_m
    }

    pub fn point(&self, index: u32) -> WorldPoint {
        self.points_in_map[index as usize]
    }

    /// The unit normal stored with point `index`, `[0, 0]` if none.
    pub fn normal(&self, index: u32) -> [f64; 2] {
        self.normals[index as usize]
    }

    /// The unit vector from point `index` towards the sensor that first observed it, `[0, 0]` if
    /// it was inserted without one.
    #[inline]
    pub fn view(&self, index: u32) -> [f64; 2] {
        self.views[index as usize]
    }

    /// How ICP may use point `index` as a correspondence.
    #[inline]
    pub fn surface(&self, index: u32) -> Surface {
        let [nx, ny] = self.normals[index as usize];
        if nx != 0.0 || ny != 0.0 {
            Surface::Line([nx, ny], self.anchors[index as usize])
        } else if self.normal_support[index as usize] >= NORMAL_SUPPORT_FINAL {
            Surface::Corner
        } else {
            Surface::Sparse
        }
    }

    /// The stored point nearest to the centre of `query`'s cell, if one lies within the lookup
    /// radius of that centre.
    #[inline]
    pub fn nearest_to(&self, query: WorldPoint) -> Option<u32> {
        let g = &self.lookup;
        let fx = (query.x_m - g.origin.x_m) / g.resolution_m;
        let fy = (query.y_m - g.origin.y_m) / g.resolution_m;
        if !(fx >= 0.0 && fy >= 0.0 && fx < g.width as f64 && fy < g.height as f64) {
            return None;
        }
        let i = fy as usize * g.width as usize + fx as usize;
        let n = self.nearest[i];
        (n != NONE).then_some(n)
    }

    /// Calls `f` with every stored point within `radius_m` of `p` until `f` returns true;
    /// returns whether it did.
    fn any_within(&self, p: WorldPoint, radius_m: f64, mut f: impl FnMut(u32, f64) -> bool) -> bool {
        let g = &self.buckets;
        let c = g.cell_of(p);
        let reach = (radius_m / g.resolution_m).ceil() as i32;
        let r2 = radius_m * radius_m;
        for dy in -reach..=reach {
            for dx in -reach..=reach {
                let Some(flat) = g.flat_index(crate::grid::CellIndex::new(c.x + dx, c.y + dy)) else {
                    continue;
                };
                let mut j = self.bucket_head[flat];
                while j != NONE {
                    let q = self.points_in_map[j as usize];
                    let (ex, ey) = (q.x_m - p.x_m, q.y_m - p.y_m);
                    let d2 = ex * ex + ey * ey;
                    if d2 <= r2 && f(j, d2) {
                        return true;
                    }
                    j = self.bucket_next[j as usize];
                }
            }
        }
        false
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
        let candidate = self.nearest_to(query)?;
        let q = self.points_in_map[candidate as usize];
        let (ex, ey) = (q.x_m - query.x_m, q.y_m - query.y_m);
        let mut best = (ex * ex + ey * ey, candidate);
        if best.0 <= self.min_distance_m * self.min_distance_m {
            self.any_within(query, self.min_distance_m, |j, d2| {
                if d2 < best.0 {
                    best = (d2, j);
                }
                false
            });
        }
        Some(best.1)
    }

    /// Re-estimates the normal of point `j` from the stored points around it.
    fn refresh_normal(&mut self, j: u32) {
        let p = self.points_in_map[j as usize];
        let mut near = [WorldPoint::new(0.0, 0.0); 32];
        let mut n = 0usize;
        self.any_within(p, NORMAL_RADIUS_M, |k, _| {
            near[n] = self.points_in_map[k as usize];
            n += 1;
            n == near.len()
        });
        self.normal_support[j as usize] = n.min(u8::MAX as usize) as u8;
        let (normal, anchor) = line_normal(&near[..n]);
        self.normals[j as usize] = normal;
        self.anchors[j as usize] = anchor;
    }

    /// Adds `p` unless a stored point lies within the minimum distance or `p` is outside the map,
    /// and refreshes the normals around it. Returns whether it was added.
    pub fn insert(&mut self, p: WorldPoint) -> bool {
        self.insert_seen_from(p, p)
    }

    /// [`Self::insert`] for a point observed from `sensor_in_map`, which is remembered as the side
    /// of the surface that was seen (none if the two coincide).
    pub fn insert_seen_from(&mut self, p: WorldPoint, sensor_in_map: WorldPoint) -> bool {
        if !p.is_finite() || self.has_point_near(p) {
            return false;
        }
        let Some(bucket) = self.buckets.flat_index(self.buckets.cell_of(p)) else {
            return false;
        };
        let index = self.points_in_map.len() as u32;
        self.points_in_map.push(p);
        self.normals.push([0.0, 0.0]);
        self.anchors.push(p);
        self.normal_support.push(0);
        let (vx, vy) = (sensor_in_map.x_m - p.x_m, sensor_in_map.y_m - p.y_m);
        let norm = vx.hypot(vy);
        self.views.push(if norm > 0.0 && norm.is_finite() { [vx / norm, vy / norm] } else { [0.0, 0.0] });
        self.bucket_next.push(self.bucket_head[bucket]);
        self.bucket_head[bucket] = index;
        self.stamp(index, p);
        let mut stale = Vec::new();
        self.any_within(p, NORMAL_RADIUS_M, |k, _| {
            if self.normal_support[k as usize] < NORMAL_SUPPORT_FINAL {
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
        let c = g.cell_of(p);
        let r2 = self.lookup_radius_m * self.lookup_radius_m;
        let (w, h) = (g.width as i64, g.height as i64);
        let (x0, x1) = ((c.x as i64 - r_cells).max(0), (c.x as i64 + r_cells).min(w - 1));
        let (y0, y1) = ((c.y as i64 - r_cells).max(0), (c.y as i64 + r_cells).min(h - 1));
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
                if d2 < self.nearest_d2[i] {
                    self.nearest_d2[i] = d2;
                    self.nearest[i] = index;
                }
            }
        }
    }
}

/// The unit normal of the line through `points` (principal component analysis) and their
/// centroid; the normal is `[0, 0]` when they are fewer than three or not line-like.
fn line_normal(points: &[WorldPoint]) -> ([f64; 2], WorldPoint) {
    if points.len() < 3 {
        return ([0.0, 0.0], points.first().copied().unwrap_or(WorldPoint::new(0.0, 0.0)));
    }
    let n = points.len() as f64;
    let mx = points.iter().map(|p| p.x_m).sum::<f64>() / n;
    let my = points.iter().map(|p| p.y_m).sum::<f64>() / n;
    let (mut cxx, mut cxy, mut cyy) = (0.0, 0.0, 0.0);
    for p in points {
        let (dx, dy) = (p.x_m - mx, p.y_m - my);
        cxx += dx * dx;
        cxy += dx * dy;
        cyy += dy * dy;
    }
    let tr = cxx + cyy;
    let disc = ((cxx - cyy) * (cxx - cyy) + 4.0 * cxy * cxy).sqrt();
    let (l_max, l_min) = (0.5 * (tr + disc), 0.5 * (tr - disc));
    let centroid = WorldPoint::new(mx, my);
    if l_max <= 0.0 || l_min > LINE_EIGEN_RATIO_MAX * l_max {
        return ([0.0, 0.0], centroid);
    }
    // Perpendicular to the major axis, whose angle is atan2(2 cxy, cxx - cyy) / 2.
    let (s, c) = (0.5 * (2.0 * cxy).atan2(cxx - cyy)).sin_cos();
    ([-s, c], centroid)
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
