//! `explore run` as a user starts it: the files it writes and what summary.json holds.

use std::process::Command;

fn run_in(dir: &std::path::Path, args: &[&str]) -> serde_json::Value {
    let _ = std::fs::remove_dir_all(dir);
    let out = Command::new(env!("CARGO_BIN_EXE_explore"))
        .args(["run", "--quiet", "--out", dir.to_str().unwrap()])
        .args(args)
        .output()
        .expect("binary runs");
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let text = std::fs::read_to_string(dir.join("summary.json")).expect("summary.json written");
    serde_json::from_str(&text).expect("summary.json is JSON")
}

#[test]
fn run_writes_summary_trajectory_goals_and_map() {
    let dir = std::env::temp_dir().join(format!("explore-run-{}", std::process::id()));
    let s = run_in(&dir, &["--strategy", "closest-rr"]);
    for key in [
        "world",
        "strategy",
        "seed",
        "path_length_m",
        "coverage",
        "sim_time_s",
        "wall_time_s",
        "goals",
        "termination",
        "trajectory_sha256",
        "run_digest",
        "timing_ms",
        "localization",
        "ate_rmse_m",
        "ate_max_m",
        "ate_rmse_deg",
        "registration_failures",
        "registration_time_ms",
        "coverage_curve",
    ] {
        assert!(s.get(key).is_some(), "summary.json lacks {key}");
    }
    assert_eq!(s["world"], "cave");
    assert_eq!(s["strategy"], "closest-rr");
    assert_eq!(s["termination"], "no_frontier");
    for node in ["sensor", "localization", "explorer", "drive"] {
        assert!(s["timing_ms"][node]["total_ms"].as_f64().unwrap() > 0.0, "timing of {node}");
        // Only the explorer plans; its plan steps are some of its steps, so their maximum is at
        // most that of all its steps.
        assert_eq!(s["timing_ms"][node].get("plan_ms").is_some(), node == "explorer", "plan_ms of {node}");
    }
    let (explorer, plan) = (&s["timing_ms"]["explorer"], &s["timing_ms"]["explorer"]["plan_ms"]);
    let ms = |v: &serde_json::Value, k: &str| v[k].as_f64().unwrap();
    assert!(
        0.0 < ms(plan, "median_ms")
            && ms(plan, "median_ms") <= ms(plan, "p99_ms")
            && ms(plan, "p99_ms") <= ms(plan, "max_ms")
            && ms(plan, "max_ms") <= ms(explorer, "max_ms"),
        "plan_ms {plan} of explorer {explorer}"
    );
    let goals = std::fs::read_to_string(dir.join("goals.csv")).unwrap();
    assert!(goals.starts_with("tick,revision,cell_x,cell_y,x_m,y_m,path_cost_m,reason\n"));
    assert!(goals.lines().skip(1).any(|l| l.ends_with(",recheck")), "re-checking never fired");
    let trajectory = std::fs::read_to_string(dir.join("trajectory.csv")).unwrap();
    assert_eq!(trajectory.lines().count() as u64, s["ticks"].as_u64().unwrap() + 1);
    assert_eq!(s["localization"], "slam");
    assert!(s["ate_rmse_m"].as_f64().unwrap() < 0.1, "ATE {}", s["ate_rmse_m"]);
    assert!(s["registration_time_ms"]["median_ms"].as_f64().unwrap() > 0.0);
    let curve = s["coverage_curve"].as_array().unwrap();
    assert!(curve.len() >= 2);
    let last = curve.last().unwrap();
    assert_eq!(last["coverage"], s["coverage"], "the curve ends at the final coverage");
    assert_eq!(last["path_length_m"], s["path_length_m"]);
    // TUM trajectories: a header, then `t x y z qx qy qz qw` per tick, unit quaternions.
    for name in ["trajectory_tum.txt", "groundtruth_tum.txt"] {
        let text = std::fs::read_to_string(dir.join(name)).unwrap();
        let mut lines = text.lines();
        assert!(lines.next().unwrap().starts_with('#'));
        let rows: Vec<Vec<f64>> =
            lines.map(|l| l.split(' ').map(|v| v.parse::<f64>().unwrap()).collect()).collect();
        assert_eq!(rows.len() as u64, s["ticks"].as_u64().unwrap(), "{name}");
        for r in &rows {
            assert_eq!(r.len(), 8, "{name}");
            let norm = r[4] * r[4] + r[5] * r[5] + r[6] * r[6] + r[7] * r[7];
            assert!((norm - 1.0).abs() < 1e-6 && r[3] == 0.0, "{name}: {r:?}");
        }
        assert!((rows[1][0] - rows[0][0] - 0.1).abs() < 1e-9, "{name}: t in seconds of sim time");
    }
    let png = std::fs::read(dir.join("map.png")).unwrap();
    assert!(png.starts_with(b"\x89PNG\r\n\x1a\n"));
    assert!(!dir.join("segments.png").exists());
    assert!(dir.join("map.yaml").is_file() && dir.join("map.pgm").is_file());
    let rpe = s["rpe"].as_array().unwrap();
    assert_eq!(rpe[0]["window_m"], 1.0);
    assert!(rpe[0]["translation_rmse_pct"].as_f64().unwrap() < 10.0, "{rpe:?}");
    assert!(s["map_inconsistent_fraction"].as_f64().unwrap() < 0.2, "{}", s["map_inconsistent_fraction"]);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn segmented_strategy_also_writes_segments_png() {
    let dir = std::env::temp_dir().join(format!("explore-run-seg-{}", std::process::id()));
    let s = run_in(&dir, &["--strategy", "closest-rr-seg"]);
    assert_eq!(s["strategy"], "closest-rr-seg");
    let png = std::fs::read(dir.join("segments.png")).expect("segments.png written");
    assert!(png.starts_with(b"\x89PNG\r\n\x1a\n"));
    let goals = std::fs::read_to_string(dir.join("goals.csv")).unwrap();
    assert!(goals.lines().any(|l| l.ends_with(",segment_preference")));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn truth_localization_reproduces_the_pass_through_trajectory() {
    let dir = std::env::temp_dir().join(format!("explore-run-truth-{}", std::process::id()));
    let s = run_in(&dir, &["--localization", "truth"]);
    assert_eq!(s["localization"], "truth");
    assert_eq!(s["ate_rmse_m"], 0.0);
    assert_eq!(s["registration_failures"], 0);
    // The closest-frontier trajectory of cave, seed 1, with the true pose (issue 2's figure).
    assert_eq!(s["trajectory_sha256"], "cebace87cfca46785bf09eb2edddf91b0580de506fac37a93d8d6b76f1d3c8b4");
    // On the true pose the relative pose error is 0 and the map's walls are the world's.
    let rpe = s["rpe"].as_array().unwrap();
    assert_eq!(rpe.len(), 2, "{rpe:?}");
    for (r, window_m) in rpe.iter().zip([1.0, 5.0]) {
        assert_eq!(r["window_m"], window_m);
        assert!(r["pairs"].as_u64().unwrap() > 100, "{r}");
        assert_eq!(r["translation_rmse_m"], 0.0);
        assert_eq!(r["rotation_rmse_deg"], 0.0);
    }
    assert!(s["map_occupied_cells"].as_u64().unwrap() > 1000, "{}", s["map_occupied_cells"]);
    let inconsistent = s["map_inconsistent_fraction"].as_f64().unwrap();
    assert!(inconsistent < 0.01, "map inconsistent fraction {inconsistent}");
    // map.yaml + map.pgm load back as a world whose free cells are the map's observed free cells.
    let yaml = std::fs::read_to_string(dir.join("map.yaml")).unwrap();
    assert!(yaml.contains("image: map.pgm\n") && yaml.contains("negate: 0\n"), "{yaml}");
    assert!(yaml.contains("occupied_thresh: 0.65\n") && yaml.contains("free_thresh: 0.196\n"), "{yaml}");
    let pgm = std::fs::read(dir.join("map.pgm")).unwrap();
    assert!(pgm.starts_with(b"P5\n"));
    let map = explore::world::World::load(&dir.join("map.yaml"), explore::world::FreeRule::MapServer)
        .expect("map.yaml loads with the project's map loader");
    let cave = explore::world::resolve_world("cave", explore::world::FreeRule::MapServer).unwrap().world;
    assert_eq!(map.geometry().resolution_m, s["config"]["map"]["resolution_m"].as_f64().unwrap());
    assert!(map.free_cell_count() > 0);
    // Every free map cell is free in the world (the true pose observes no free space in walls).
    let g = map.geometry();
    let wrong = (0..g.len())
        .filter(|&i| map.is_free_flat(i) && !cave.is_free_point(g.center_of(g.cell_at(i))))
        .count();
    assert!(
        wrong * 100 < map.free_cell_count(),
        "{wrong} of {} free map cells in walls",
        map.free_cell_count()
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// `explore run … | head`: the reader closes stdout and stderr before the trial ends. The run
/// carries on, exits 0 and writes every file (`println!` panicked at the first line after the
/// close, before the files were written).
#[test]
fn a_closed_stdout_neither_stops_the_run_nor_loses_its_files() {
    let dir = std::env::temp_dir().join(format!("explore-run-closed-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let mut child = Command::new(env!("CARGO_BIN_EXE_explore"))
        .args(["run", "--sim-time-cap-s", "20", "--out", dir.to_str().unwrap()])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("binary runs");
    drop(child.stdout.take());
    drop(child.stderr.take());
    let status = child.wait().expect("the run ends");
    assert!(status.success(), "exit status {status}");
    for file in ["summary.json", "trajectory.csv", "trajectory_tum.txt", "goals.csv", "map.png", "map.yaml"] {
        assert!(dir.join(file).is_file(), "{file} not written");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// `--pace` holds sim time to the wall clock and changes nothing else: 20 s of sim time at 100x
/// take at least 0.2 s (a lower bound; an upper bound would race a loaded machine), with the
/// unpaced trajectory.
#[test]
fn a_paced_run_is_the_same_trial_and_no_faster_than_its_pace() {
    let base = std::env::temp_dir().join(format!("explore-pace-{}", std::process::id()));
    let plain = run_in(&base.join("plain"), &["--sim-time-cap-s", "20"]);
    let t0 = std::time::Instant::now();
    let paced = run_in(&base.join("paced"), &["--sim-time-cap-s", "20", "--pace", "100"]);
    assert!(t0.elapsed() >= std::time::Duration::from_millis(200), "{:?}", t0.elapsed());
    assert_eq!(paced["trajectory_sha256"], plain["trajectory_sha256"]);
    assert_eq!(paced["ticks"], plain["ticks"]);
    let _ = std::fs::remove_dir_all(&base);
}

/// `explore run`'s printed summary (`output::summary_lines`): every figure with the trial's value,
/// the SLAM ones (the heading reference among them) only with SLAM.
#[test]
fn the_printed_summary_gives_the_trial_s_figures() {
    use explore::output::summary_lines;
    use explore::runtime::run_trial;
    let (config, setup) = crate::common::short_cave("slam", Some(1));
    let s = run_trial(&config, &setup, |_| {}).summary;
    let lines = summary_lines(&s);
    assert_eq!(lines[0], format!("world            {}", s.world));
    assert_eq!(lines.last(), Some(&format!("trajectory sha   {}", s.trajectory_sha256)));
    let heading =
        lines.iter().find(|l| l.starts_with("heading ref")).expect("the heading reference with SLAM");
    match s.heading_reference.reference_deg {
        Some(deg) => assert!(heading.contains(&format!("{deg:.2}°")), "{heading}"),
        None => assert!(heading.contains("none"), "{heading}"),
    }
    let (config, setup) = crate::common::short_cave("truth", Some(1));
    let truth = summary_lines(&run_trial(&config, &setup, |_| {}).summary);
    assert!(
        !truth.iter().any(|l| l.starts_with("heading ref") || l.starts_with("registrations")),
        "{truth:?}"
    );
}

/// The library's in-process run (`launch::InProcessRun`, what `explore run` and `explore trial`
/// use): with a recording it gives the plain trial's result, its status line sees every tick, and
/// the recording ends with the trial; the start and status lines say the trial's figures.
#[test]
fn an_in_process_run_with_a_recording_is_the_plain_trial() {
    use explore::launch::InProcessRun;
    use explore::output::{start_line, status_line};
    use explore::runtime::run_trial;
    let (config, setup) = crate::common::short_cave("slam", Some(2));
    let plain = run_trial(&config, &setup, |_| {}).summary;
    let dir = crate::common::scratch_dir("run-outputs", "in-process-run");
    let mut run = InProcessRun::new(&config, &setup, "t", "robot");
    run.record(&dir.join("t.mcap")).expect("recording");
    let mut last = String::new();
    let mut ticks = 0u64;
    let outcome = run.run(|s| {
        ticks += 1;
        last = status_line(s);
    });
    assert_eq!(outcome.result.summary.trajectory_sha256, plain.trajectory_sha256);
    assert_eq!(ticks, plain.ticks);
    assert!(last.contains(&format!("coverage {:.3}", plain.coverage)), "{last}");
    let recorded = outcome.recording.expect("a recording").expect("recorded");
    assert!(recorded.messages > plain.ticks && recorded.path.exists(), "{recorded:?}");
    let start = start_line(&config, &setup);
    assert!(start.starts_with("exploring cave with closest and slam localization (seed 2)"), "{start}");
    let _ = std::fs::remove_dir_all(&dir);
}
