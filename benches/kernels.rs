//! `cargo bench`: the kernels on the cave and hospital grids (the same code as `explore bench`,
//! which checks each kernel's answer before timing it), then whole closest-frontier trials on the
//! cave, checked for full coverage. Prints one JSON object per line.

use explore::bench::run_kernels;
use explore::config::{TrialConfig, TrialFile};
use explore::message::Termination;
use explore::runtime::{TrialSetup, run_trial};
use explore::world::{FreeRule, resolve_world};
use std::sync::Arc;

fn main() {
    // `cargo bench -- NAME` filters, as libtest does.
    let filter: Option<String> = std::env::args().skip(1).find(|a| !a.starts_with('-'));
    let wanted = |name: &str| filter.as_deref().is_none_or(|f| name.contains(f));

    for world in ["cave", "hospital", "avz"] {
        if !wanted(&format!("kernels/{world}")) {
            continue;
        }
        let spec = resolve_world(world, FreeRule::MapServer).expect("built-in world");
        let report = run_kernels(&spec.world, spec.start.expect("start"), 21).expect("kernel answers check");
        println!("{}", serde_json::json!({ "bench": format!("kernels/{world}"), "report": report }));
    }

    if wanted("trial/cave") {
        let config = TrialConfig::resolve(&TrialFile::default()).expect("defaults");
        let spec = resolve_world("cave", FreeRule::MapServer).expect("cave");
        let setup =
            TrialSetup::new(Arc::new(spec.world), spec.start.expect("start"), &config).expect("setup");
        let mut walls = Vec::new();
        let mut last = None;
        for _ in 0..5 {
            let r = run_trial(&config, &setup, |_| {});
            assert_eq!(r.summary.termination, Termination::NoFrontier);
            assert!(r.summary.coverage >= 0.97, "coverage {}", r.summary.coverage);
            walls.push(r.summary.wall_time_s);
            last = Some(r.summary);
        }
        walls.sort_by(f64::total_cmp);
        let s = last.expect("ran");
        let wall = walls[walls.len() / 2];
        println!(
            "{}",
            serde_json::json!({
                "bench": "trial/cave",
                "strategy": s.strategy,
                "seed": s.seed,
                "path_length_m": s.path_length_m,
                "coverage": s.coverage,
                "sim_time_s": s.sim_time_s,
                "wall_time_s_median": wall,
                "real_time_factor": s.sim_time_s / wall,
                "timing_ms": s.timing_ms,
            })
        );
    }
}
