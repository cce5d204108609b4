//! Generated floor plans: deterministic, connected, the documented hard cases, loadable as
//! `--world gen:KIND:SEED`, and written as map_server maps that load back bit for bit.

use explore::world::floorplan::{
    CONNECTIVITY_CLEARANCE_M, FloorPlanKind, generate, reachable_with_clearance, write_map_server,
};
use explore::world::{FreeRule, StartPose, WorldSource, clearance_sq_cells, resolve_world};
use std::path::PathBuf;
use std::process::Command;

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("explore-floorplan-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

#[test]
fn same_kind_and_seed_give_the_same_map_and_other_seeds_other_maps() {
    for kind in FloorPlanKind::ALL {
        let a = generate(kind, 7).unwrap();
        let b = generate(kind, 7).unwrap();
        assert_eq!(a.name, format!("gen-{kind}-7"));
        assert_eq!(a.world.geometry(), b.world.geometry(), "{kind}");
        assert_eq!(a.world.free_mask(), b.world.free_mask(), "{kind}");
        assert_eq!(a.start, b.start, "{kind}");
        let c = generate(kind, 8).unwrap();
        assert!(
            a.world.geometry() != c.world.geometry() || a.world.free_mask() != c.world.free_mask(),
            "{kind}: seeds 7 and 8 give the same map"
        );
    }
}

#[test]
fn every_kind_is_connected_for_a_footprint_needing_d_max() {
    for kind in FloorPlanKind::ALL {
        for seed in 1..=5 {
            // `generate` itself fails if a room is out of reach; check the share of wide cells too.
            let plan = generate(kind, seed).unwrap_or_else(|e| panic!("{kind} {seed}: {e}"));
            let w = &plan.world;
            assert!(w.is_free_point(plan.start.position()), "{}", plan.name);
            assert_eq!(plan.start.theta_rad, 0.0);
            let reached = reachable_with_clearance(w, plan.start.position(), CONNECTIVITY_CLEARANCE_M);
            let clearance = clearance_sq_cells(w);
            let wide = clearance.iter().enumerate().filter(|&(i, &c)| w.is_free_flat(i) && c >= 36.0).count();
            let reached_n = reached.iter().filter(|&&r| r).count();
            let share = reached_n as f64 / wide as f64;
            let floor = if kind == FloorPlanKind::Clutter { 0.9 } else { 0.999 };
            assert!(share >= floor, "{}: {reached_n} of {wide} wide cells reachable", plan.name);
            // Everything outside the building is occupied: the grid's border cells are obstacles.
            let g = w.geometry();
            for x in 0..g.width as i32 {
                for y in [0, g.height as i32 - 1] {
                    assert!(!w.is_free(explore::grid::CellIndex::new(x, y)), "{}", plan.name);
                }
            }
        }
    }
}

#[test]
fn the_hall_start_sees_nothing_within_laser_range() {
    for seed in 1..=5 {
        let plan = generate(FloorPlanKind::Hall, seed).unwrap();
        let p = plan.start.position();
        for i in 0..360 {
            let angle = f64::from(i).to_radians();
            assert_eq!(plan.world.cast_ray(p, angle, 8.0), None, "{}: beam {i}°", plan.name);
        }
        // And the start is the hall's centre: the free cells span as far left as right of it.
        let g = plan.world.geometry();
        let centre_x = g.origin.x_m + f64::from(g.width) * g.resolution_m / 2.0;
        assert!((p.x_m - centre_x).abs() < 1.0, "{}: start x {} vs {}", plan.name, p.x_m, centre_x);
    }
}

#[test]
fn the_corridor_is_at_least_40_m_long() {
    for seed in 1..=5 {
        let plan = generate(FloorPlanKind::Corridor, seed).unwrap();
        let p = plan.start.position();
        let east = plan.world.cast_ray(p, 0.0, 100.0).unwrap();
        let west = plan.world.cast_ray(p, std::f64::consts::PI, 100.0).unwrap();
        assert!(east + west >= 40.0, "{}: {east} + {west} m", plan.name);
        // 2 m wide (more where the start faces a recess, at most 0.6 m deep).
        let up = plan.world.cast_ray(p, std::f64::consts::FRAC_PI_2, 10.0).unwrap();
        let down = plan.world.cast_ray(p, -std::f64::consts::FRAC_PI_2, 10.0).unwrap();
        assert!((1.9..=2.7).contains(&(up + down)), "{}: {up} + {down} m", plan.name);
    }
}

#[test]
fn gen_specs_resolve_and_bad_ones_are_clear_errors() {
    let spec = resolve_world("gen:office:3", FreeRule::MapServer).unwrap();
    assert_eq!(spec.name, "gen-office-3");
    assert_eq!(spec.world.name(), "gen-office-3");
    assert_eq!(spec.source, WorldSource::Generated { kind: FloorPlanKind::Office, seed: 3 });
    assert_eq!(spec.start, Some(generate(FloorPlanKind::Office, 3).unwrap().start));
    for (bad, needle) in [
        ("gen:kitchen:3", "unknown floor plan kind 'kitchen'"),
        ("gen:office:x", "seed 'x'"),
        ("gen:office:-2", "seed '-2'"),
        ("gen:office", "missing ':SEED'"),
    ] {
        let e = resolve_world(bad, FreeRule::MapServer).unwrap_err().to_string();
        assert!(e.contains(&format!("'{bad}'")) && e.contains(needle), "{bad}: {e}");
        assert!(e.contains("office, corridor, loop, aliasing, clutter, hall"), "{bad}: {e}");
    }
}

#[test]
fn written_maps_load_back_into_the_same_free_mask() {
    let dir = scratch("roundtrip");
    for kind in [FloorPlanKind::Clutter, FloorPlanKind::Loop] {
        let plan = generate(kind, 4).unwrap();
        let (yaml, pgm) = write_map_server(&plan.world, &dir, &plan.name).unwrap();
        assert_eq!(yaml, dir.join(format!("{}.yaml", plan.name)));
        assert!(std::fs::read(&pgm).unwrap().starts_with(b"P5\n"));
        let spec = resolve_world(yaml.to_str().unwrap(), FreeRule::MapServer).unwrap();
        assert_eq!(spec.world.geometry(), plan.world.geometry(), "{kind}");
        assert_eq!(spec.world.free_mask(), plan.world.free_mask(), "{kind}");
        // A bare map starts where the generator starts (except the hall, whose start is its centre).
        assert_eq!(spec.start_pose(None), Some(plan.start), "{kind}");
    }
    let leftovers: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .filter_map(|e| e.ok()?.file_name().into_string().ok())
        .filter(|n| n.ends_with(".tmp"))
        .collect();
    assert!(leftovers.is_empty(), "{leftovers:?}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn worldgen_writes_a_map_that_the_run_command_can_name() {
    let dir = scratch("cli");
    let out = Command::new(env!("CARGO_BIN_EXE_explore"))
        .args(["worldgen", "--kind", "aliasing", "--seed", "2", "--out", dir.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let spec = resolve_world(dir.join("gen-aliasing-2.yaml").to_str().unwrap(), FreeRule::MapServer).unwrap();
    let plan = generate(FloorPlanKind::Aliasing, 2).unwrap();
    assert_eq!(spec.world.free_mask(), plan.world.free_mask());
    let out = Command::new(env!("CARGO_BIN_EXE_explore"))
        .args(["worldgen", "--kind", "attic", "--seed", "2", "--out", dir.to_str().unwrap()])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success() && err.contains("--kind") && err.contains("attic"), "{err}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn start_auto_on_a_bare_map_is_the_widest_free_cell() {
    let yaml = format!("{}/config/segmentation/ipa_office_a.yaml", env!("CARGO_MANIFEST_DIR"));
    let spec = resolve_world(&yaml, FreeRule::MapServer).unwrap();
    assert_eq!(spec.start, None);
    let start = spec.start_pose(Some(StartPose::Auto)).unwrap();
    assert_eq!(spec.start_pose(None), Some(start), "a bare map starts as with auto");
    let w = &spec.world;
    assert!(w.is_free_point(start.position()));
    assert_eq!(start.theta_rad, 0.0);
    let g = w.geometry();
    let clearance = clearance_sq_cells(w);
    let best = (0..g.len()).filter(|&i| w.is_free_flat(i)).map(|i| clearance[i]).fold(0.0_f32, f32::max);
    let at = clearance[g.flat_index(g.cell_of(start.position())).unwrap()];
    assert_eq!(at, best);
    assert!(best >= 100.0, "clearance {} cells", best.sqrt());
    // auto also overrides a world's own start.
    let cave = resolve_world("cave", FreeRule::MapServer).unwrap();
    assert_ne!(cave.start_pose(Some(StartPose::Auto)), cave.start);
}
