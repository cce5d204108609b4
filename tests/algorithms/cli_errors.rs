//! Bad input on the command line: one clear line naming what is wrong, a non-zero exit, no panic.

use crate::common::{explore, scratch_dir};

fn assert_fails_with(args: &[&str], needles: &[&str]) {
    let (ok, _, err) = explore(args);
    assert!(!ok, "{args:?} should fail");
    assert!(!err.contains("panicked"), "{args:?} panicked: {err}");
    for n in needles {
        assert!(err.contains(n), "{args:?}: error should mention {n:?}, got: {err}");
    }
}

#[test]
fn unknown_world_and_strategy() {
    assert_fails_with(&["run", "--world", "moon"], &["--world moon", "unknown world"]);
    assert_fails_with(
        &["run", "--strategy", "greedy"],
        &["unknown strategy 'greedy'", "closest-rr-seg", "dt"],
    );
    assert_fails_with(&["run", "--strategy", "dt", "--samples", "0"], &["--samples", "0"]);
    assert_fails_with(
        &["run", "--localization", "gps"],
        &["--localization", "unknown localization 'gps'", "slam"],
    );
    assert_fails_with(&["run", "--strategy", "dt", "--lambda", "-0.2"], &["--lambda", "-0.2"]);
}

#[test]
fn bad_start_poses() {
    let out = scratch_dir("cli", "start");
    let o = out.to_str().unwrap();
    assert_fails_with(&["run", "--start", "100,100,0", "--out", o], &["--start", "outside the map"]);
    // The cave's outer wall is at the image border; (0.05, 0.05) is within the footprint of it.
    assert_fails_with(&["run", "--start", "0.05,0.05,0", "--out", o], &["--start", "obstacle"]);
    assert_fails_with(&["run", "--start", "1,2", "--out", o], &["--start", "x_m,y_m,theta_deg"]);
    assert_fails_with(&["run", "--start", "1,nan,0", "--out", o], &["--start", "nan"]);
}

#[test]
fn negative_and_nan_parameters() {
    assert_fails_with(&["run", "--sim-time-cap-s", "-5"], &["--sim-time-cap-s", "-5"]);
    assert_fails_with(&["run", "--sim-time-cap-s", "NaN"], &["--sim-time-cap-s"]);
    for pace in ["0", "-2", "NaN", "inf"] {
        assert_fails_with(&["run", "--pace", pace], &["--pace", "positive"]);
    }
    assert_fails_with(&["run", "--pace", "10", "--deploy", "processes"], &["--pace", "in-process"]);
    let dir = scratch_dir("cli", "config");
    let cfg = dir.join("bad.toml");
    std::fs::write(&cfg, "[trial]\nsim_time_cap_s = -5.0\n").unwrap();
    assert_fails_with(&["run", "--config", cfg.to_str().unwrap()], &["trial.sim_time_cap_s", "-5"]);
    std::fs::write(&cfg, "[laser]\nrange_noise_sigma_m = -0.1\n").unwrap();
    assert_fails_with(&["run", "--config", cfg.to_str().unwrap()], &["laser.range_noise_sigma_m", "-0.1"]);
    std::fs::write(&cfg, "[slam]\nmax_iterations = 0\n").unwrap();
    assert_fails_with(&["run", "--config", cfg.to_str().unwrap()], &["slam.max_iterations", "at least 1"]);
    std::fs::write(&cfg, "[slam]\nmin_point_distance_m = -0.05\n").unwrap();
    assert_fails_with(&["run", "--config", cfg.to_str().unwrap()], &["slam.min_point_distance_m", "-0.05"]);
    std::fs::write(&cfg, "[laser]\nrange = 3\n").unwrap();
    assert_fails_with(&["run", "--config", cfg.to_str().unwrap()], &["bad.toml", "range"]);
    assert_fails_with(&["run", "--config", dir.join("missing.toml").to_str().unwrap()], &["missing.toml"]);
}

/// A seconds flag beyond what a duration holds is refused naming the flag (the conversion used to
/// panic).
#[cfg(feature = "zenoh")]
#[test]
fn seconds_flags_beyond_any_duration() {
    assert_fails_with(
        &["watch", "--connect", "tcp/127.0.0.1:9", "--timeout-s", "1e20"],
        &["--timeout-s", "seconds"],
    );
    assert_fails_with(
        &["run", "--deploy", "processes", "--stall-timeout-s", "1e20"],
        &["--stall-timeout-s", "seconds"],
    );
    assert_fails_with(
        &["worker", "--connect", "tcp/127.0.0.1:9", "--patience-s", "1e20"],
        &["--patience-s", "seconds"],
    );
}

#[test]
fn missing_and_malformed_maps() {
    let dir = scratch_dir("cli", "maps");
    let missing = dir.join("nope.yaml");
    assert_fails_with(&["run", "--world", missing.to_str().unwrap()], &["nope.yaml"]);

    let yaml = dir.join("bad.yaml");
    std::fs::write(&yaml, "image: bad.png\nresolution: -0.05\norigin: [0, 0, 0]\nnegate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n").unwrap();
    assert_fails_with(&["run", "--world", yaml.to_str().unwrap()], &["bad.yaml", "resolution"]);

    std::fs::write(&yaml, "image: [unclosed\n").unwrap();
    assert_fails_with(&["run", "--world", yaml.to_str().unwrap()], &["bad.yaml"]);

    std::fs::write(&yaml, "image: garbage.png\nresolution: 0.05\norigin: [0, 0, 0]\nnegate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n").unwrap();
    std::fs::write(dir.join("garbage.png"), b"\x89PNG\r\n\x1a\nthis is not a png").unwrap();
    assert_fails_with(&["run", "--world", yaml.to_str().unwrap()], &["garbage.png"]);
}

/// Every cause of an error is said once: a library error that names its cause, printed with its
/// chain of sources, once printed the cause twice (`image too large (…): image too large (…)`).
#[test]
fn each_cause_of_an_error_is_said_once() {
    let dir = scratch_dir("cli", "causes");
    let yaml = dir.join("huge.yaml");
    std::fs::write(&yaml, "image: huge.pgm\nresolution: 0.05\norigin: [0, 0, 0]\nnegate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n").unwrap();
    std::fs::write(dir.join("huge.pgm"), b"P5\n70000 70000\n255\n").unwrap();
    let missing = dir.join("missing.yaml");
    std::fs::write(&missing, "image: absent.pgm\nresolution: 0.05\norigin: [0, 0, 0]\nnegate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n").unwrap();
    let no_file = dir.join("no-such-experiment.toml");
    for (args, cause) in [
        (vec!["run", "--world", yaml.to_str().unwrap()], "image too large"),
        (vec!["run", "--world", missing.to_str().unwrap()], "No such file or directory"),
        (vec!["experiment", no_file.to_str().unwrap()], "No such file or directory"),
    ] {
        let (ok, _, err) = explore(&args);
        assert!(!ok, "{args:?} should fail");
        assert_eq!(err.matches(cause).count(), 1, "{args:?}: {cause:?} once, got: {err}");
    }
}

#[test]
fn help_lists_every_flag_with_its_default() {
    let (ok, out, _) = explore(&["run", "--help"]);
    assert!(ok);
    for flag in [
        "--world",
        "--start",
        "--strategy",
        "--seed",
        "--out",
        "--config",
        "--sim-time-cap-s",
        "--quiet",
        "--localization",
    ] {
        assert!(out.contains(flag), "run --help lacks {flag}");
    }
    assert!(out.contains("default: cave"));
    let (ok, out, _) = explore(&["bench", "--help"]);
    assert!(ok && out.contains("--json") && out.contains("--world"));
}

/// `explore bench --scaling` runs the office floors it is given and prints one checked point
/// each; bad sizes and worlds are errors naming the flag.
#[test]
fn scaling_benchmark_runs_and_refuses_bad_flags() {
    let (ok, out, err) = explore(&["bench", "--scaling", "--blocks", "2", "--ticks", "150", "--json"]);
    assert!(ok, "{err}");
    let points: serde_json::Value = serde_json::from_str(&out).expect("JSON");
    let point = &points[0];
    assert_eq!(point["world"], "office-blocks-2x2");
    assert!(point["ticks"].as_u64().unwrap() >= 150, "{point}");
    assert!(point["plans"].as_u64().unwrap() > 0 && point["free_cells"].as_u64().unwrap() > 100_000);
    assert_fails_with(&["bench", "--scaling", "--blocks", "0"], &["--blocks", "0"]);
    assert_fails_with(&["bench", "--scaling", "--ticks", "0"], &["--ticks"]);
    assert_fails_with(&["bench", "--scaling", "--blocks", "2", "--also", "moon"], &["--world moon"]);
}
