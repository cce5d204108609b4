//! `cargo bench`: the kernels on the cave and hospital grids (the same code as `explore bench`,
//! which checks each kernel's answer before timing it), then whole closest-frontier trials on the
//! cave, checked for full coverage. Prints one JSON object per line.

use explore::bench::run_kernels;
use explore::config::{TrialConfig, TrialFile};
use explore::message::Termination;
use explore::runtime::{TrialSetup, run_trial};
use explore::segmentation::{SegmentationParams, score_against_ground_truth, segment};
use explore::world::{FreeRule, World, decode_image, resolve_world};
use std::sync::Arc;
use std::time::Instant;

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

    if wanted("segmentation") {
        let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/config/segmentation");
        for name in [
            "lab_ipa",
            "lab_c_scan",
            "Freiburg52_scan",
            "Freiburg101_scan",
            "office_a",
            "office_b",
            "office_g",
        ] {
            for variant in ["", "_furnitures"] {
                let yaml = format!("{dir}/ipa_{name}{variant}.yaml");
                let world = World::load(std::path::Path::new(&yaml), FreeRule::GreyAtLeast(250))
                    .expect("benchmark map");
                let gt_bytes =
                    std::fs::read(format!("{dir}/ipa_{name}_gt_segmentation.png")).expect("ground truth");
                let gt = decode_image(&gt_bytes).expect("ground truth decodes");
                let g = world.geometry();
                let (w, h) = (g.width as usize, g.height as usize);
                let mut times = Vec::new();
                let mut last = None;
                for _ in 0..3 {
                    let t0 = Instant::now();
                    let seg =
                        segment(world.free_mask(), w, h, g.resolution_m, &SegmentationParams::default());
                    times.push(t0.elapsed().as_secs_f64() * 1e3);
                    last = Some(seg);
                }
                times.sort_by(f64::total_cmp);
                let seg = last.expect("segmented");
                let score = score_against_ground_truth(&seg.labels, w, h, &gt).expect("same size");
                println!(
                    "{}",
                    serde_json::json!({ "bench": format!("segmentation/{name}{variant}"), "segment_ms_median": times[1], "score": score })
                );
            }
        }
    }

    if wanted("dt/hospital") {
        let mut file = TrialFile::default();
        file.trial.world = Some("hospital".into());
        file.trial.strategy = Some("dt".into());
        let config = TrialConfig::resolve(&file).expect("config");
        let spec = resolve_world("hospital", FreeRule::MapServer).expect("hospital");
        let setup =
            TrialSetup::new(Arc::new(spec.world), spec.start.expect("start"), &config).expect("setup");
        let r = run_trial(&config, &setup, |_| {});
        assert_eq!(r.summary.termination, Termination::NoFrontier);
        let explorer = &r.summary.timing_ms["explorer"];
        println!(
            "{}",
            serde_json::json!({
                "bench": "dt/hospital",
                "decisions": r.summary.plans,
                "explorer_max_ms": explorer.max_ms,
                "explorer_ms_per_decision_incl_per_tick_work": explorer.total_ms / r.summary.plans.max(1) as f64,
                "path_length_m": r.summary.path_length_m,
            })
        );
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
