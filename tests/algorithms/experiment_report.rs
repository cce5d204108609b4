//! `explore report` of a fixed, checked-in results file (tests/data/experiment_report/) gives the
//! checked-in report: the tables, statistics and paper numbers, the merge of a trial run outside
//! the supervisor, the run's wall time and throughput. Regenerate the expectation after an
//! intended change with `EXPLORE_BLESS=1 cargo test --test experiment_report`: that run rewrites
//! the file and fails (it compared nothing); the next run without the variable checks it.

use std::path::Path;
use std::process::Command;

const DATA: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/experiment_report");

fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap().flatten() {
        let target = to.join(e.file_name());
        if e.path().is_dir() {
            copy_dir(&e.path(), &target);
        } else if e.file_name() != "expected_report.md" {
            std::fs::copy(e.path(), target).unwrap();
        }
    }
}

#[test]
fn report_of_a_fixed_results_file_matches_the_expected_one() {
    let dir = std::env::temp_dir().join(format!("explore-exp-report-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    copy_dir(Path::new(DATA), &dir);
    let out = Command::new(env!("CARGO_BIN_EXE_explore")).arg("report").arg(&dir).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(String::from_utf8_lossy(&out.stdout).contains("merged           1 results"));
    let report = std::fs::read_to_string(dir.join("report.md")).unwrap();
    let expected_path = Path::new(DATA).join("expected_report.md");
    let expected = std::fs::read_to_string(&expected_path).unwrap();
    if std::env::var_os("EXPLORE_BLESS").is_some() && report != expected {
        // Rewritten, and then failed: a blessed run proves nothing, so it cannot pass. Review the
        // diff and run the test again without EXPLORE_BLESS.
        std::fs::write(&expected_path, &report).unwrap();
        panic!("EXPLORE_BLESS: rewrote {}; review the diff, then rerun without it", expected_path.display());
    }
    assert_eq!(report, expected, "report.md differs from {}", expected_path.display());
    // The merged trial is now in results.jsonl, once; a second report merges nothing.
    let lines = std::fs::read_to_string(dir.join("results.jsonl")).unwrap();
    assert_eq!(lines.lines().filter(|l| l.contains("\"index\":9,")).count(), 1);
    let out = Command::new(env!("CARGO_BIN_EXE_explore")).arg("report").arg(&dir).output().unwrap();
    assert!(!String::from_utf8_lossy(&out.stdout).contains("merged"));
    assert_eq!(std::fs::read_to_string(dir.join("report.md")).unwrap(), expected);
    for world in ["cave", "hospital"] {
        for kind in ["path-length", "coverage"] {
            let svg = std::fs::read_to_string(dir.join(format!("figures/{world}-{kind}.svg"))).unwrap();
            assert!(svg.starts_with("<svg") && svg.trim_end().ends_with("</svg>"));
            let png = std::fs::read(dir.join(format!("figures/{world}-{kind}.png"))).unwrap();
            assert!(png.starts_with(b"\x89PNG\r\n\x1a\n"));
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
}
