//! The robot's circular footprint against the world, with parry2d.
//!
//! parry works in f32 with glam vectors; this is the only file that converts between those and
//! the crate's f64 types. To keep f32 precise, parry coordinates are relative to the world
//! grid's origin (maps are at most a few hundred metres across: f32 resolves ~10 µm there).

use super::occupancy::World;
use super::rectangles::obstacle_rectangles;
use crate::geometry::WorldPoint;
use parry2d::math::{Pose, Vector};
use parry2d::query::{self, PointQuery, Ray, RayCast, ShapeCastOptions};
use parry2d::shape::{Ball, Compound, Cuboid, SharedShape};

/// Distance (metres) that [`FootprintCollider::sweep_footprint`] keeps from the obstacle it
/// stops at.
pub const SWEEP_SAFETY_MARGIN_M: f64 = 1e-3;

/// A world's obstacles as parry shapes: its obstacle cells merged into rectangles plus four
/// boundary boxes around the image (outside is an obstacle), in one [`Compound`] (with a BVH).
#[derive(Clone)]
pub struct ObstacleGeometry {
    compound: Compound,
    /// World position of parry's (0, 0): the grid origin.
    offset: WorldPoint,
    rectangles: usize,
}

impl ObstacleGeometry {
    /// Builds the shapes of `world`'s obstacles.
    pub fn from_world(world: &World) -> Self {
        let g = world.geometry();
        let res = g.resolution_m;
        let mut shapes = Vec::new();
        let mut push = |x0_m: f64, y0_m: f64, x1_m: f64, y1_m: f64| {
            let centre = Vector::new(((x0_m + x1_m) / 2.0) as f32, ((y0_m + y1_m) / 2.0) as f32);
            let half = Vector::new(((x1_m - x0_m) / 2.0) as f32, ((y1_m - y0_m) / 2.0) as f32);
            shapes.push((Pose::from_translation(centre), SharedShape::new(Cuboid::new(half))));
        };
        let rects = obstacle_rectangles(world);
        for r in &rects {
            let (x0, y0) = (f64::from(r.x0) * res, f64::from(r.y0) * res);
            push(x0, y0, f64::from(r.x1) * res, f64::from(r.y1) * res);
        }
        let (w_m, h_m) = (f64::from(g.width) * res, f64::from(g.height) * res);
        let t = w_m.max(h_m).max(1.0);
        push(-t, -t, 0.0, h_m + t); // left
        push(w_m, -t, w_m + t, h_m + t); // right
        push(0.0, -t, w_m, 0.0); // bottom
        push(0.0, h_m, w_m, h_m + t); // top
        // Never empty (the boundary boxes), and no nested composites: `Compound::new` cannot panic.
        Self { compound: Compound::new(shapes), offset: g.origin, rectangles: rects.len() }
    }

    /// How many rectangles cover the obstacle cells (the four boundary boxes not counted).
    pub fn rectangle_count(&self) -> usize {
        self.rectangles
    }

    fn local(&self, p: WorldPoint) -> Vector {
        Vector::new((p.x_m - self.offset.x_m) as f32, (p.y_m - self.offset.y_m) as f32)
    }

    /// Ray cast in metres; see [`super::ParryRaycaster::cast_ray`].
    pub(crate) fn cast_ray_m(&self, origin: WorldPoint, angle_rad: f64, range_max_m: f64) -> Option<f64> {
        if !origin.is_finite() {
            return Some(0.0);
        }
        if !angle_rad.is_finite() || range_max_m.is_nan() {
            return None;
        }
        let (s, c) = angle_rad.sin_cos();
        let ray = Ray::new(self.local(origin), Vector::new(c as f32, s as f32));
        let max = range_max_m.min(f64::from(f32::MAX)) as f32;
        self.compound.cast_ray(&Pose::IDENTITY, &ray, max, true).map(f64::from)
    }

    fn ball_collides(&self, center: Vector, radius_m: f32) -> bool {
        let ball = Ball::new(radius_m);
        let pose = Pose::from_translation(center);
        // Ball vs compound is always supported; treat the impossible error as a collision.
        query::intersection_test(&pose, &ball, &Pose::IDENTITY, &self.compound)
            .map_or(true, |r| r.intersecting)
    }
}

/// Collision tests for the robot's circular footprint against a world's obstacles.
#[derive(Clone)]
pub struct FootprintCollider {
    obstacles: ObstacleGeometry,
}

impl World {
    /// A [`FootprintCollider`] for this world (builds the obstacle shapes: not free).
    pub fn collider(&self) -> FootprintCollider {
        FootprintCollider::new(self)
    }
}

impl FootprintCollider {
    /// Builds the obstacle shapes of `world`.
    pub fn new(world: &World) -> Self {
        Self { obstacles: ObstacleGeometry::from_world(world) }
    }

    /// The obstacle shapes.
    pub fn obstacles(&self) -> &ObstacleGeometry {
        &self.obstacles
    }

    /// Whether a disc of `radius_m` at `center` touches or overlaps an obstacle (the outside of
    /// the image included). Non-finite input counts as a collision.
    pub fn footprint_collides(&self, center: WorldPoint, radius_m: f64) -> bool {
        if !(center.is_finite() && radius_m.is_finite() && radius_m >= 0.0) {
            return true;
        }
        self.obstacles.ball_collides(self.obstacles.local(center), radius_m as f32)
    }

    /// The fraction `t ∈ [0, 1]` of the straight motion `from → to` that a disc of `radius_m`
    /// can make without touching an obstacle; it stops [`SWEEP_SAFETY_MARGIN_M`] short of the
    /// first contact, and the disc at `from + t · (to − from)` never collides. Returns 0 if the
    /// disc already collides at `from` (or for non-finite input), 1 if the whole motion is free.
    pub fn sweep_footprint(&self, from: WorldPoint, to: WorldPoint, radius_m: f64) -> f64 {
        if !to.is_finite() || self.footprint_collides(from, radius_m) {
            return 0.0;
        }
        let (dx, dy) = (to.x_m - from.x_m, to.y_m - from.y_m);
        let length_m = dx.hypot(dy);
        if length_m == 0.0 {
            return 1.0;
        }
        let at = |t: f64| WorldPoint::new(from.x_m + t * dx, from.y_m + t * dy);
        let ball = Ball::new(radius_m as f32);
        let options = ShapeCastOptions {
            max_time_of_impact: 1.0,
            target_distance: 0.0,
            stop_at_penetration: false,
            compute_impact_geometry_on_penetration: false,
        };
        let hit = query::cast_shapes(
            &Pose::from_translation(self.obstacles.local(from)),
            Vector::new(dx as f32, dy as f32),
            &ball,
            &Pose::IDENTITY,
            Vector::ZERO,
            &self.obstacles.compound,
            options,
        );
        let margin = SWEEP_SAFETY_MARGIN_M / length_m;
        let mut t = match hit {
            Ok(None) => 1.0,
            Ok(Some(h)) => (f64::from(h.time_of_impact).min(1.0) - margin).max(0.0),
            Err(_) => 0.0,
        };
        // f32 and the iterative shape cast are approximate: check the end pose, back off if needed.
        let mut back_off = margin;
        for _ in 0..16 {
            if t <= 0.0 || !self.footprint_collides(at(t), radius_m) {
                return t.max(0.0);
            }
            t -= back_off;
            back_off *= 2.0;
        }
        0.0
    }

    /// Distance in metres from `center` to the nearest obstacle (0 inside one). Non-finite
    /// input gives 0.
    pub fn clearance_m(&self, center: WorldPoint) -> f64 {
        if !center.is_finite() {
            return 0.0;
        }
        let p = self.obstacles.local(center);
        f64::from(self.obstacles.compound.distance_to_point(&Pose::IDENTITY, p, true))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grid::{CellIndex, GridGeometry};
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// A 4 x 3 m room of 0.05 m cells at origin (10, -5), walls 0.1 m thick, a pillar in it.
    fn room() -> World {
        let g = GridGeometry::new(WorldPoint::new(10.0, -5.0), 0.05, 80, 60);
        let free = (0..g.len())
            .map(|i| {
                let c = g.cell_at(i);
                let wall = c.x < 2 || c.y < 2 || c.x >= 78 || c.y >= 58;
                let pillar = (50..56).contains(&c.x) && (20..40).contains(&c.y);
                !wall && !pillar
            })
            .collect();
        World::from_free_mask("room", g, free).unwrap()
    }

    /// Independent check: an obstacle cell (inside or outside the image) whose centre lies
    /// within `radius_m` of `center`.
    fn cell_centre_within(world: &World, center: WorldPoint, radius_m: f64) -> bool {
        let g = world.geometry();
        let lo = g.cell_of(WorldPoint::new(center.x_m - radius_m, center.y_m - radius_m));
        let hi = g.cell_of(WorldPoint::new(center.x_m + radius_m, center.y_m + radius_m));
        (lo.y..=hi.y).any(|y| {
            (lo.x..=hi.x).any(|x| {
                let c = CellIndex::new(x, y);
                !world.is_free(c) && g.center_of(c).distance_m(center) < radius_m
            })
        })
    }

    #[test]
    fn ball_in_room_and_against_wall() {
        let w = room();
        let c = w.collider();
        assert!(c.obstacles().rectangle_count() >= 5);
        assert!(!c.footprint_collides(WorldPoint::new(11.0, -3.5), 0.3));
        // Inner face of the left wall at x = 10.1: a ball of 0.3 at x = 10.35 overlaps it.
        assert!(c.footprint_collides(WorldPoint::new(10.35, -3.5), 0.3));
        assert!(!c.footprint_collides(WorldPoint::new(10.41, -3.5), 0.3));
        assert!(c.footprint_collides(WorldPoint::new(9.0, -3.5), 0.1), "outside the image");
        assert!(c.footprint_collides(WorldPoint::new(f64::NAN, -3.5), 0.1));
        assert!((c.clearance_m(WorldPoint::new(11.0, -3.5)) - 0.9).abs() < 1e-4);
        assert_eq!(c.clearance_m(WorldPoint::new(10.02, -3.5)), 0.0);
    }

    #[test]
    fn sweep_stops_before_the_wall() {
        let w = room();
        let c = w.collider();
        // Above the pillar, through the right wall (inner face x = 13.9).
        let from = WorldPoint::new(11.0, -2.5);
        let to = WorldPoint::new(15.0, -2.5);
        let t = c.sweep_footprint(from, to, 0.3);
        let end_x = 11.0 + 4.0 * t;
        assert!(end_x < 13.6 && end_x > 13.59, "{end_x}");
        assert!(!c.footprint_collides(WorldPoint::new(end_x, -2.5), 0.3));
        // Onto the pillar (left face x = 12.5).
        let t = c.sweep_footprint(WorldPoint::new(11.0, -3.5), WorldPoint::new(15.0, -3.5), 0.3);
        let end_x = 11.0 + 4.0 * t;
        assert!(end_x < 12.2 && end_x > 12.19, "{end_x}");
        assert_eq!(c.sweep_footprint(from, WorldPoint::new(11.5, -3.0), 0.3), 1.0);
        assert_eq!(c.sweep_footprint(WorldPoint::new(10.2, -2.5), to, 0.3), 0.0);
        assert_eq!(c.sweep_footprint(from, from, 0.3), 1.0);
    }

    #[test]
    fn random_sweeps_never_end_in_collision() {
        let w = room();
        let c = w.collider();
        let mut rng = ChaCha8Rng::seed_from_u64(2010);
        let radius = 0.25;
        let mut p = WorldPoint::new(11.0, -3.5);
        let mut stopped = 0;
        for i in 0..10_000 {
            let a = rng.random_range(-std::f64::consts::PI..std::f64::consts::PI);
            let len = rng.random_range(0.0..1.5);
            let to = WorldPoint::new(p.x_m + len * a.cos(), p.y_m + len * a.sin());
            let t = c.sweep_footprint(p, to, radius);
            assert!((0.0..=1.0).contains(&t));
            stopped += usize::from(t < 1.0);
            p = WorldPoint::new(p.x_m + t * (to.x_m - p.x_m), p.y_m + t * (to.y_m - p.y_m));
            assert!(!c.footprint_collides(p, radius), "move {i} ends colliding at {p:?}");
            assert!(!cell_centre_within(&w, p, radius), "move {i}: cell check at {p:?}");
        }
        assert!(stopped > 1000, "{stopped}");
    }
}
