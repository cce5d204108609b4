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
        "timing_ms",
    ] {
        assert!(s.get(key).is_some(), "summary.json lacks {key}");
    }
    assert_eq!(s["world"], "cave");
    assert_eq!(s["strategy"], "closest-rr");
    assert_eq!(s["termination"], "no_frontier");
    for node in ["sensor", "localization", "explorer", "drive"] {
        assert!(s["timing_ms"][node]["total_ms"].is_number(), "timing of {node}");
    }
    let goals = std::fs::read_to_string(dir.join("goals.csv")).unwrap();
    assert!(goals.starts_with("tick,revision,cell_x,cell_y,x_m,y_m,path_cost_m,reason\n"));
    assert!(goals.lines().skip(1).any(|l| l.ends_with(",recheck")), "re-checking never fired");
    let trajectory = std::fs::read_to_string(dir.join("trajectory.csv")).unwrap();
    assert_eq!(trajectory.lines().count() as u64, s["ticks"].as_u64().unwrap() + 1);
    let png = std::fs::read(dir.join("map.png")).unwrap();
    assert!(png.starts_with(b"\x89PNG\r\n\x1a\n"));
    assert!(!dir.join("segments.png").exists());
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
