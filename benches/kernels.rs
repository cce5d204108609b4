//! `cargo bench`: the kernels on the cave and hospital grids (the same code as `explore bench`,
//! which checks each kernel's answer before timing it), the SLAM back end's pose-graph
//! optimisation and correlative match on synthetic inputs, ICP registrations of scan pairs (checked
//! for accuracy), SLAM trials (checked for coverage and trajectory error), then whole
//! closest-frontier trials on the cave, checked for full coverage. Prints one JSON object per line.

use explore::bench::{offsets_up_to_20cm_5deg, register_scan_pairs, run_back_end, run_kernels};
use explore::config::{TrialConfig, TrialFile};
use explore::message::Termination;
use explore::nodes::LaserConfig;
use explore::runtime::{TrialSetup, run_trial};
use explore::segmentation::{SegmentationParams, score_against_ground_truth, segment};
use explore::slam::{DurationSummary, SlamConfig};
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

    if wanted("slam_back_end") {
        let report = run_back_end(11).expect("back-end answers check");
        println!("{}", serde_json::json!({ "bench": "slam_back_end", "report": report }));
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
                let free = world.free_mask().to_bools();
                let mut times = Vec::new();
                let mut last = None;
                for _ in 0..3 {
                    let t0 = Instant::now();
                    let seg = segment(&free, w, h, g.resolution_m, &SegmentationParams::default());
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

    for world in ["cave", "hospital", "avz"] {
        if !wanted(&format!("icp/{world}")) {
            continue;
        }
        // Registration of a 181-beam scan against a one-scan map, from predictions off by up to
        // 20 cm and 5 degrees; repeated so that the timing has enough samples. Checked first.
        let spec = resolve_world(world, FreeRule::MapServer).expect("built-in world");
        let world_arc = Arc::new(spec.world);
        let offsets = offsets_up_to_20cm_5deg();
        let mut times_ms = Vec::new();
        let mut errors_m = Vec::new();
        let mut over_2cm = 0u64;
        let mut iterations = 0u64;
        let mut not_converged = 0u64;
        for seed in 0..20 {
            let start = spec.start.expect("start");
            let laser = LaserConfig::default();
            for r in register_scan_pairs(&world_arc, start, &offsets, laser, &SlamConfig::default(), seed) {
                not_converged += u64::from(!r.converged);
                over_2cm += u64::from(r.error_m > 0.02);
                errors_m.push(r.error_m);
                iterations += u64::from(r.iterations);
                times_ms.push(r.time_ms);
            }
        }
        let n = times_ms.len();
        let t = DurationSummary::of(&times_ms);
        let e = DurationSummary::of(&errors_m);
        assert!(e.median_ms <= 0.01, "{world}: median registration error {} m", e.median_ms);
        println!(
            "{}",
            serde_json::json!({
                "bench": format!("icp/{world}"),
                "registrations": n,
                "median_ms": t.median_ms,
                "p99_ms": t.p99_ms,
                "max_ms": t.max_ms,
                "iterations_mean": iterations as f64 / n as f64,
                "error_m_median": e.median_ms,
                "error_m_p99": e.p99_ms,
                "error_m_max": e.max_ms,
                "errors_over_2cm": over_2cm,
                "not_converged": not_converged,
            })
        );
    }

    for world in ["cave", "hospital", "avz"] {
        if !wanted(&format!("slam/{world}")) {
            continue;
        }
        // Whole closest-frontier trials with SLAM on noisy odometry, checked for coverage and
        // trajectory error; registration time as the trial saw it.
        let config =
            TrialConfig::resolve(&TrialFile::from_toml(&format!("[trial]\nworld = \"{world}\"\n")).unwrap())
                .expect("defaults");
        let spec = resolve_world(world, FreeRule::MapServer).expect("built-in world");
        let setup =
            TrialSetup::new(Arc::new(spec.world), spec.start.expect("start"), &config).expect("setup");
        let s = run_trial(&config, &setup, |_| {}).summary;
        assert!(s.coverage >= 0.95, "{world}: coverage {}", s.coverage);
        assert!(s.ate_rmse_m <= 0.15, "{world}: ATE {}", s.ate_rmse_m);
        println!(
            "{}",
            serde_json::json!({
                "bench": format!("slam/{world}"),
                "path_length_m": s.path_length_m,
                "coverage": s.coverage,
                "ate_rmse_m": s.ate_rmse_m,
                "ate_max_m": s.ate_max_m,
                "ate_rmse_deg": s.ate_rmse_deg,
                "registrations": s.registrations,
                "registration_failures": s.registration_failures,
                "registration_time_ms": s.registration_time_ms,
                "localization_ms_per_tick": s.timing_ms["localization"].mean_per_tick_ms,
                "real_time_factor": s.sim_time_s / s.wall_time_s,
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
