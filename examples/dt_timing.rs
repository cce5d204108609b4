// THROWAWAY: timing of dt decisions on partially explored hospital maps. Delete after use.
use explore::config::{TrialConfig, TrialFile};
use explore::geometry::Pose2;
use explore::grid::{
    CellCounts, ReachabilityMap, ReflectionGrid, TraversabilityMap, TraversabilityParams, extract_frontiers,
};
use explore::message::GoalReason;
use explore::runtime::{TrialSetup, run_trial};
use explore::strategy::{DecisionTheoretic, DecisionTheoreticParams, ExplorationView, Strategy};
use explore::world::{FreeRule, resolve_world};
use rand::SeedableRng;
use std::sync::Arc;
use std::time::Instant;

const CAPS: [f64; 4] = [40.0, 120.0, 250.0, 400.0];

fn hospital_config(cap: f64) -> TrialConfig {
    let mut file = TrialFile::default();
    file.trial.world = Some("hospital".into());
    file.trial.seed = Some(1);
    file.trial.sim_time_cap_s = Some(cap);
    TrialConfig::resolve(&file).unwrap()
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let mode = args.get(1).map(String::as_str).unwrap_or("time");
    let reps: usize = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(30);
    let only: Option<usize> = args.get(3).and_then(|s| s.parse().ok());
    let spec = resolve_world("hospital", FreeRule::MapServer).unwrap();
    let start = spec.start.unwrap();
    let world = Arc::new(spec.world);
    if mode == "dump" {
        for (k, cap) in CAPS.iter().enumerate() {
            let config = hospital_config(*cap);
            let setup = TrialSetup::new(world.clone(), start, &config).unwrap();
            let r = run_trial(&config, &setup, |_| {});
            let pose = r.trajectory.last().unwrap().pose_in_map;
            let mut bytes = Vec::new();
            for v in [pose.x_m, pose.y_m, pose.theta_rad] {
                bytes.extend_from_slice(&v.to_le_bytes());
            }
            for c in r.final_map.counts() {
                bytes.extend_from_slice(&c.hits.to_le_bytes());
                bytes.extend_from_slice(&c.misses.to_le_bytes());
            }
            std::fs::write(format!("/tmp/dtmaps/cap{k}.bin"), bytes).unwrap();
        }
        return;
    }
    for (k, cap) in CAPS.iter().enumerate() {
        if only.is_some_and(|o| o != k) {
            continue;
        }
        let config = hospital_config(*cap);
        let g = config.map.geometry_for(world.geometry().origin, world.geometry().max_corner());
        let bytes = std::fs::read(format!("/tmp/dtmaps/cap{k}.bin")).unwrap();
        let f = |i: usize| f64::from_le_bytes(bytes[i * 8..i * 8 + 8].try_into().unwrap());
        let pose = Pose2::new(f(0), f(1), f(2));
        let mut grid = ReflectionGrid::new(g);
        for i in 0..g.len() {
            let o = 24 + i * 8;
            let hits = u32::from_le_bytes(bytes[o..o + 4].try_into().unwrap());
            let misses = u32::from_le_bytes(bytes[o + 4..o + 8].try_into().unwrap());
            grid.set(i, CellCounts { hits, misses });
        }
        let robot = g.flat_index(g.cell_of(pose.position())).unwrap();
        let mut t = TraversabilityMap::default();
        t.compute(&grid, &TraversabilityParams::default());
        let mut passable = t.traversable().to_vec();
        passable[robot] = true;
        let mut reach = ReachabilityMap::default();
        reach.compute(g.width as usize, g.height as usize, &passable, robot);
        let mut frontiers = Vec::new();
        extract_frontiers(&grid, &t, &reach, &mut frontiers);
        let view = ExplorationView {
            grid: &grid,
            traversability: &t,
            reachability: &reach,
            frontiers: &frontiers,
            robot_flat: robot,
            pose_in_map: pose,
        };
        let mut dt =
            DecisionTheoretic::new(DecisionTheoreticParams { sensor: config.laser, ..Default::default() });
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let _ = dt.select_goal(&view, GoalReason::NewGoal, &mut rng);
        let mut times = Vec::new();
        let mut sum = 0.0;
        for _ in 0..reps {
            let t0 = Instant::now();
            let c = dt.select_goal(&view, GoalReason::NewGoal, &mut rng);
            times.push(t0.elapsed().as_secs_f64() * 1e3);
            sum += dt.last_decision().best.map_or(0.0, |b| b.gain_nats);
            std::hint::black_box(c);
        }
        times.sort_by(f64::total_cmp);
        let d = dt.last_decision();
        println!(
            "cap {cap:>5} s: cells {} observed {} frontiers {} | cand {} att {} best {:?} sum {sum:.3} | ms min {:.2} median {:.2} max {:.2}",
            g.len(),
            grid.observed_cells(),
            frontiers.len(),
            d.candidates,
            d.attempts,
            d.best.map(|b| (b.flat, b.gain_nats, b.path_length_m)),
            times[0],
            times[times.len() / 2],
            times[times.len() - 1]
        );
    }
}
