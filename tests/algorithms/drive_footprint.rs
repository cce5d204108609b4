//! The drive's circular footprint never overlaps an obstacle of the world, whatever it is told.

use explore::geometry::WorldPoint;
use explore::message::{ExplorerState, ExplorerStatus, Path, PoseEstimate};
use explore::nodes::{DriveConfig, DriveNode};
use explore::world::{FreeRule, World, resolve_world};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::sync::Arc;

/// Independent of parry: no obstacle cell (nor the outside of the image) lies within `radius_m`
/// of `p` (cell squares tested by their closest point).
fn overlaps_obstacle(world: &World, p: WorldPoint, radius_m: f64) -> bool {
    let g = world.geometry();
    let r = (radius_m / g.resolution_m).ceil() as i32 + 1;
    let c = g.cell_of(p);
    for dy in -r..=r {
        for dx in -r..=r {
            let cell = c.offset(dx, dy);
            if world.is_free(cell) {
                continue;
            }
            let x0 = g.origin.x_m + cell.x as f64 * g.resolution_m;
            let y0 = g.origin.y_m + cell.y as f64 * g.resolution_m;
            let qx = p.x_m.clamp(x0, x0 + g.resolution_m);
            let qy = p.y_m.clamp(y0, y0 + g.resolution_m);
            if (qx - p.x_m).hypot(qy - p.y_m) < radius_m {
                return true;
            }
        }
    }
    false
}

#[test]
fn footprint_never_overlaps_an_obstacle_in_a_long_random_drive() {
    let spec = resolve_world("cave", FreeRule::MapServer).unwrap();
    let start = spec.start.unwrap();
    let world = Arc::new(spec.world);
    let config = DriveConfig::default();
    let mut drive = DriveNode::new(config, 0.1, &world, start, 7);
    let mut rng = ChaCha8Rng::seed_from_u64(99);
    let (mut pose, _) = drive.initial_outputs();
    let status = |tick, rev| ExplorerStatus {
        tick,
        state: ExplorerState::Exploring,
        goal_revision: rev,
        frontier_cells: 1,
    };
    let mut revision = 0;
    for tick in 0..20_000u64 {
        // Every few seconds a random path, often straight through walls.
        let new_path = if tick % 50 == 0 {
            revision += 1;
            let p = pose.true_pose_in_world;
            let goal =
                WorldPoint::new(p.x_m + rng.random_range(-6.0..6.0), p.y_m + rng.random_range(-6.0..6.0));
            let waypoints = (0..=40).map(|i| {
                let t = i as f64 / 40.0;
                WorldPoint::new(p.x_m + t * (goal.x_m - p.x_m), p.y_m + t * (goal.y_m - p.y_m))
            });
            Some(Path { tick, revision, waypoints_in_map: waypoints.collect() })
        } else {
            None
        };
        let estimate = PoseEstimate { tick, pose_in_map: pose.true_pose_in_world, registration_failures: 0 };
        let out = drive.step(&estimate, &status(tick, revision), new_path.as_ref());
        pose = out.true_pose;
        let p = pose.true_pose_in_world;
        assert!(
            !overlaps_obstacle(&world, p.position(), config.footprint_radius_m),
            "tick {tick}: footprint at {p:?} overlaps an obstacle"
        );
    }
    assert!(drive.blocked_moves() > 0, "the random drive never met a wall: the test tests nothing");
    assert!(pose.true_pose_in_world.position().distance_m(start.position()) > 0.5, "the robot never moved");
}
