//! [`run_kernels`]: the grid kernels timed on a world's own grid, each answer checked first ([`BenchError`]):
//! distance transform, reachability, frontier extraction, the re-checking test, ray casting (grid traversal
//! and parry2d), scan integration and sealing and checking a scan payload; medians in a
//! [`KernelReport`].

use crate::codec::{TrialAuth, TrialKey};
use crate::geometry::{LaserConfig, Pose2};
use crate::grid::{
    CellCounts, DistanceTransform, GridGeometry, ReachabilityMap, ReflectionGrid, TraversabilityMap,
    TraversabilityParams, brute_force_squared_distance, extract_frontiers,
};
use crate::mapping::integrate_scan;
use crate::message::Scan;
use crate::world::{ParryRaycaster, World};
use serde::Serialize;
use std::hint::black_box;
use std::time::Instant;

/// What `explore bench --json` prints: medians over `repeats` runs.
#[derive(Debug, Clone, Serialize)]
pub struct KernelReport {
    pub world: String,
    pub width: u32,
    pub height: u32,
    pub resolution_m: f64,
    pub cells: usize,
    pub repeats: usize,
    /// Euclidean distance transform of the world's free space.
    pub edt_ns_per_cell: f64,
    /// Dijkstra reachability from the start over free cells, per grid cell.
    pub reachability_ns_per_cell: f64,
    pub reachable_cells: usize,
    /// The same, per reached cell.
    pub reachability_ns_per_reached_cell: f64,
    /// Frontier extraction on a map that knows the world within the laser's range of the start.
    pub frontiers_ns_per_cell: f64,
    pub frontier_cells: usize,
    /// The per-tick check of repetitive re-checking: is the goal still next to an unknown cell?
    /// (timed over all frontier cells of the partial map, per check).
    pub recheck_ns_per_check: f64,
    /// Ground-truth laser rays cast from the start (grid traversal), all directions, range 8 m.
    pub raycast_rays_per_s: f64,
    /// The same rays through parry2d's ray casting on the obstacle compound.
    pub raycast_parry_rays_per_s: f64,
    /// Integrating one 181-beam scan from the start into a 5 cm reflection grid.
    pub scan_integration_us: f64,
    /// Encoding that scan as a payload sealed with a trial key (bincode body and HMAC-SHA256
    /// tag), what a sender does once per message.
    pub scan_seal_us: f64,
    /// Checking the tag of that payload and decoding it, what each receiver does.
    pub scan_verify_decode_us: f64,
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum BenchError {
    #[error("benchmark answer check failed: {0}")]
    WrongAnswer(String),
}

fn median_ns(repeats: usize, mut f: impl FnMut()) -> f64 {
    let mut samples: Vec<f64> = (0..repeats.max(1))
        .map(|_| {
            let t0 = Instant::now();
            f();
            t0.elapsed().as_nanos() as f64
        })
        .collect();
    samples.sort_by(f64::total_cmp);
    samples[samples.len() / 2]
}

/// Runs every kernel on `world` from `start`, `repeats` times each.
pub fn run_kernels(world: &World, start: Pose2, repeats: usize) -> Result<KernelReport, BenchError> {
    let g = *world.geometry();
    let (w, h) = (g.width as usize, g.height as usize);
    let cells = g.len();
    let wrong = |s: String| BenchError::WrongAnswer(s);

    // Distance transform, checked against brute force on a corner crop.
    let mut edt = DistanceTransform::default();
    let edt_ns = median_ns(repeats, || edt.compute(w, h, |i| !world.is_free_flat(i)));
    let (cw, ch) = (w.min(48), h.min(48));
    let crop: Vec<bool> = (0..cw * ch).map(|i| !world.is_free_flat((i / cw) * w + i % cw)).collect();
    let mut crop_edt = DistanceTransform::default();
    crop_edt.compute(cw, ch, |i| crop[i]);
    if crop_edt.squared_distance_cells() != brute_force_squared_distance(cw, ch, &crop).as_slice() {
        return Err(wrong("distance transform differs from brute force".into()));
    }

    // Reachability over free cells.
    let free: Vec<bool> = (0..cells).map(|i| world.is_free_flat(i)).collect();
    let start_flat =
        g.flat_index(g.cell_of(start.position())).ok_or_else(|| wrong("start outside the world".into()))?;
    let mut reach = ReachabilityMap::default();
    let reach_ns = median_ns(repeats, || reach.compute(w, h, &free, start_flat));
    let reachable_cells = reach.reached().len();
    if let Some(&far) = reach.reached().last() {
        let path = reach.path_to(far as usize).ok_or_else(|| wrong("no path to a reached cell".into()))?;
        let len: f64 = path
            .windows(2)
            .map(|p| {
                let (a, b) = (g.cell_at(p[0]), g.cell_at(p[1]));
                (((a.x - b.x).pow(2) + (a.y - b.y).pow(2)) as f64).sqrt()
            })
            .sum();
        if (len - f64::from(reach.cost_cells(far as usize))).abs() > 1e-2 * len.max(1.0) {
            return Err(wrong(format!(
                "path length {len} differs from Dijkstra cost {}",
                reach.cost_cells(far as usize)
            )));
        }
    }

    // Ray casting from the start.
    let laser = LaserConfig::default();
    let n_rays = 3600;
    let angles: Vec<f64> = (0..n_rays).map(|i| i as f64 * std::f64::consts::TAU / n_rays as f64).collect();
    let origin = start.position();
    let dda_ns = median_ns(repeats, || {
        for &a in &angles {
            black_box(world.cast_ray(origin, a, laser.range_max_m));
        }
    });
    let parry = ParryRaycaster::new(world);
    let parry_ns = median_ns(repeats.min(5), || {
        for &a in &angles {
            black_box(parry.cast_ray(origin, a, laser.range_max_m));
        }
    });
    for &a in angles.iter().step_by(37) {
        let (d, p) =
            (world.cast_ray(origin, a, laser.range_max_m), parry.cast_ray(origin, a, laser.range_max_m));
        match (d, p) {
            (Some(x), Some(y)) if (x - y).abs() < 2e-3 => {}
            (None, None) => {}
            _ => {
                return Err(wrong(format!("ray at {a:.3} rad: grid {d:?} vs parry {p:?}")));
            }
        }
    }

    // A map that knows the world within laser range of the start, for frontier extraction.
    let mut known = ReflectionGrid::new(g);
    let range_cells = laser.range_max_m / g.resolution_m;
    let sc = g.cell_at(start_flat);
    for i in 0..cells {
        let c = g.cell_at(i);
        let d = (((c.x - sc.x).pow(2) + (c.y - sc.y).pow(2)) as f64).sqrt();
        if d <= range_cells {
            let counts = if world.is_free_flat(i) {
                CellCounts { hits: 0, misses: 3 }
            } else {
                CellCounts { hits: 3, misses: 0 }
            };
            known.set(i, counts);
        }
    }
    let mut trav = TraversabilityMap::default();
    trav.compute(&known, &TraversabilityParams::default());
    let mut known_reach = ReachabilityMap::default();
    known_reach.compute(w, h, trav.traversable(), start_flat);
    let mut frontiers = Vec::new();
    let frontier_ns = median_ns(repeats, || extract_frontiers(&known, &trav, &known_reach, &mut frontiers));

    let checks = frontiers.len().max(1);
    let recheck_ns = median_ns(repeats, || {
        for &f in &frontiers {
            black_box(known.has_unknown_neighbour(black_box(f as usize)));
        }
    }) / checks as f64;
    if frontiers.iter().any(|&f| !known.has_unknown_neighbour(f as usize)) {
        return Err(wrong("a frontier cell without an unknown neighbour".into()));
    }

    // Scan integration into a 5 cm grid covering the world.
    let map_geometry = GridGeometry::covering(g.origin, g.max_corner(), 0.05);
    let scan = Scan {
        tick: 0,
        angle_min_rad: laser.angle_min_rad(),
        angle_increment_rad: laser.angle_increment_rad(),
        range_max_m: laser.range_max_m as f32,
        ranges_m: (0..laser.beam_count)
            .map(|i| {
                let a = start.theta_rad + laser.angle_min_rad() + i as f64 * laser.angle_increment_rad();
                world.cast_ray(origin, a, laser.range_max_m).map_or(f32::INFINITY, |r| r as f32)
            })
            .collect(),
    };
    let mut map = ReflectionGrid::new(map_geometry);
    let integrate_ns = median_ns(repeats, || {
        black_box(integrate_scan(&mut map, start, &scan, |_| {}));
    });

    // The scan as a sealed payload, and checked back.
    let auth = TrialAuth::new(1, TrialKey::from_bytes([7; crate::codec::TRIAL_KEY_LEN]));
    let mut sealed = Vec::new();
    let seal_ns = median_ns(repeats * 100, || sealed = auth.encode(black_box(&scan)).unwrap_or_default());
    let verify_ns = median_ns(repeats * 100, || {
        black_box(auth.decode::<Scan>(black_box(&sealed)).is_ok());
    });
    match auth.decode::<Scan>(&sealed) {
        Ok((_, back)) if back.ranges_m.len() == scan.ranges_m.len() && back.tick == scan.tick => {}
        other => return Err(wrong(format!("the sealed scan does not decode back: {other:?}"))),
    }
    let mut forged = sealed.clone();
    forged[40] ^= 1;
    if auth.decode::<Scan>(&forged).is_ok() {
        return Err(wrong("a changed byte passed the tag".into()));
    }

    Ok(KernelReport {
        world: world.name().to_string(),
        width: g.width,
        height: g.height,
        resolution_m: g.resolution_m,
        cells,
        repeats,
        edt_ns_per_cell: edt_ns / cells as f64,
        reachability_ns_per_cell: reach_ns / cells as f64,
        reachable_cells,
        reachability_ns_per_reached_cell: reach_ns / reachable_cells.max(1) as f64,
        frontiers_ns_per_cell: frontier_ns / cells as f64,
        frontier_cells: frontiers.len(),
        recheck_ns_per_check: recheck_ns,
        raycast_rays_per_s: n_rays as f64 / (dda_ns * 1e-9),
        raycast_parry_rays_per_s: n_rays as f64 / (parry_ns * 1e-9),
        scan_integration_us: integrate_ns / 1e3,
        scan_seal_us: seal_ns / 1e3,
        scan_verify_decode_us: verify_ns / 1e3,
    })
}
