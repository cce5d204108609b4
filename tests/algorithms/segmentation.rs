//! Map segmentation (Holz et al. 2010, sec. 2.4, Fig. 7): synthetic floor plans with known rooms
//! and doors, the ipa scoring rules on hand-made labels, one real benchmark map, and the CLI.

use crate::common::{explore, scratch_dir};
use explore::segmentation::{
    Segmentation, SegmentationParams, render_segments_png, render_voronoi_png, score_against_ground_truth,
    score_labels, segment, segment_map_file,
};
use explore::world::{FreeRule, GreyImage, decode_image};
use std::path::{Path, PathBuf};

const RES: f64 = 0.05;

/// A floor plan in grid cells: everything starts as wall; rooms and doors are carved free.
struct Plan {
    width: usize,
    height: usize,
    free: Vec<bool>,
    /// Per room: its rectangle (x0, y0, x1, y1), inclusive.
    rooms: Vec<(usize, usize, usize, usize)>,
    doors: Vec<(usize, usize, usize, usize)>,
}

impl Plan {
    fn new(width: usize, height: usize) -> Self {
        Plan { width, height, free: vec![false; width * height], rooms: Vec::new(), doors: Vec::new() }
    }

    fn carve(&mut self, (x0, y0, x1, y1): (usize, usize, usize, usize)) {
        for y in y0..=y1 {
            for x in x0..=x1 {
                self.free[y * self.width + x] = true;
            }
        }
    }

    fn room(&mut self, r: (usize, usize, usize, usize)) {
        self.carve(r);
        self.rooms.push(r);
    }

    fn door(&mut self, d: (usize, usize, usize, usize)) {
        self.carve(d);
        self.doors.push(d);
    }

    fn in_rect((x0, y0, x1, y1): (usize, usize, usize, usize), i: usize, width: usize) -> bool {
        let (x, y) = (i % width, i / width);
        (x0..=x1).contains(&x) && (y0..=y1).contains(&y)
    }

    fn segment(&self) -> Segmentation {
        segment(&self.free, self.width, self.height, RES, &SegmentationParams::default())
    }

    /// Exactly one segment per room, all cells of a room in it, different rooms in different
    /// segments, and every critical point in a door.
    fn check(&self, seg: &Segmentation) {
        let w = self.width;
        assert_eq!(seg.labels.len(), self.free.len());
        for (i, (&l, &f)) in seg.labels.iter().zip(&self.free).enumerate() {
            assert_eq!(l != 0, f, "cell {i}: label {l}, free {f}");
        }
        let mut room_labels = Vec::new();
        for &r in &self.rooms {
            let labels: std::collections::BTreeSet<u32> =
                (0..self.free.len()).filter(|&i| Self::in_rect(r, i, w)).map(|i| seg.labels[i]).collect();
            assert_eq!(labels.len(), 1, "room {r:?} has labels {labels:?}");
            room_labels.push(*labels.iter().next().unwrap());
        }
        let distinct: std::collections::BTreeSet<u32> = room_labels.iter().copied().collect();
        assert_eq!(distinct.len(), self.rooms.len(), "rooms share segments: {room_labels:?}");
        assert_eq!(seg.segment_count as usize, self.rooms.len(), "segment count");
        assert!(!seg.critical_points.is_empty());
        for &c in &seg.critical_points {
            let (x, y) = (c as usize % w, c as usize / w);
            assert!(
                self.doors.iter().any(|&d| Self::in_rect(d, c as usize, w)),
                "critical point ({x}, {y}) is not in a door {:?}",
                self.doors
            );
        }
        // Every door holds a critical point.
        for &d in &self.doors {
            assert!(
                seg.critical_points.iter().any(|&c| Self::in_rect(d, c as usize, w)),
                "door {d:?} has no critical point: {:?}",
                seg.critical_points.iter().map(|&c| (c as usize % w, c as usize / w)).collect::<Vec<_>>()
            );
        }
    }
}

/// Three 4 m rooms in a row, 0.2 m walls, 0.8 m doors.
fn three_rooms() -> Plan {
    let (room, wall, door) = (80, 4, 16);
    let mut p = Plan::new(wall + 3 * (room + wall), 2 * wall + room);
    for k in 0..3 {
        let x0 = wall + k * (room + wall);
        p.room((x0, wall, x0 + room - 1, wall + room - 1));
        if k > 0 {
            let mid = wall + room / 2;
            p.door((x0 - wall, mid - door / 2, x0 - 1, mid + door / 2 - 1));
        }
    }
    p
}

#[test]
fn three_rooms_in_a_row_give_three_segments_split_in_the_doors() {
    let p = three_rooms();
    let seg = p.segment();
    p.check(&seg);
    assert_eq!(seg.critical_points.len(), 2);
}

/// A room is one segment whether it is empty or has a pillar in it: no door, so no critical
/// point; the skeleton's loop around the pillar has no narrowing to cut (each passage beside the
/// pillar is 1.8 m wide against the room's 4 m by 3 m).
#[test]
fn a_walled_single_room_and_a_room_with_a_pillar_are_one_segment_each() {
    let (w, h, wall) = (88, 68, 4);
    for pillar in [false, true] {
        let mut p = Plan::new(w, h);
        p.room((wall, wall, w - wall - 1, h - wall - 1));
        if pillar {
            // A 0.4 m square pillar in the middle.
            for y in h / 2 - 4..h / 2 + 4 {
                for x in w / 2 - 4..w / 2 + 4 {
                    p.free[y * w + x] = false;
                }
            }
        }
        let seg = p.segment();
        assert_eq!(seg.segment_count, 1, "pillar {pillar}: {} segments", seg.segment_count);
        assert!(seg.critical_points.is_empty(), "pillar {pillar}: critical points {:?}", seg.critical_points);
        for (i, (&l, &f)) in seg.labels.iter().zip(&p.free).enumerate() {
            assert_eq!(l, u32::from(f), "pillar {pillar}: cell {i} has label {l}");
        }
    }
}

#[test]
fn two_by_two_rooms_with_a_loop_of_doors() {
    let (room, wall, door) = (70, 4, 16);
    let side = 2 * wall + 2 * room + wall;
    let mut p = Plan::new(side, side);
    let origin = |k: usize| wall + k * (room + wall);
    for j in 0..2 {
        for i in 0..2 {
            p.room((origin(i), origin(j), origin(i) + room - 1, origin(j) + room - 1));
        }
    }
    let mid = |k: usize| origin(k) + room / 2;
    let wall_at = origin(1) - wall;
    for k in 0..2 {
        // Vertical walls (between left and right rooms) and horizontal ones.
        p.door((wall_at, mid(k) - door / 2, wall_at + wall - 1, mid(k) + door / 2 - 1));
        p.door((mid(k) - door / 2, wall_at, mid(k) + door / 2 - 1, wall_at + wall - 1));
    }
    let seg = p.segment();
    p.check(&seg);
    assert_eq!(seg.critical_points.len(), 4);
}

#[test]
fn corridor_with_rooms_off_it() {
    // A 12 m x 1.6 m corridor; three 3 m rooms above it, two 4 m rooms below.
    let (wall, door) = (4, 16);
    let (corr_w, corr_h) = (240, 32);
    let above = 60;
    let below = 80;
    let width = 2 * wall + corr_w;
    let height = wall + below + wall + corr_h + wall + above + wall;
    let mut p = Plan::new(width, height);
    let corr_y0 = wall + below + wall;
    p.room((wall, corr_y0, wall + corr_w - 1, corr_y0 + corr_h - 1));
    let up_y0 = corr_y0 + corr_h + wall;
    for k in 0..3 {
        let x0 = wall + k * (above + wall + 16);
        p.room((x0, up_y0, x0 + above - 1, up_y0 + above - 1));
        let dx = x0 + above / 2 - door / 2;
        p.door((dx, up_y0 - wall, dx + door - 1, up_y0 - 1));
    }
    for k in 0..2 {
        let x0 = wall + 20 + k * (below + wall + 40);
        p.room((x0, wall, x0 + below - 1, wall + below - 1));
        let dx = x0 + below / 2 - door / 2;
        p.door((dx, wall + below, dx + door - 1, corr_y0 - 1));
    }
    let seg = p.segment();
    p.check(&seg);
    assert_eq!(seg.critical_points.len(), 5);
}

/// Two 3 m rooms joined by a 21 m corridor 1.5 m wide with six 0.8 m narrowings.
fn corridor_with_narrowings() -> (Plan, Vec<(usize, usize, usize, usize)>) {
    let (wall, room, corr_h, gap) = (4, 60, 30, 60);
    let corr_len = 7 * gap;
    let width = 2 * wall + 2 * room + corr_len;
    let height = 2 * wall + room;
    let mut p = Plan::new(width, height);
    p.room((wall, wall, wall + room - 1, wall + room - 1));
    let right = wall + room + corr_len;
    p.room((right, wall, right + room - 1, wall + room - 1));
    let cy0 = wall + room / 2 - corr_h / 2;
    p.carve((wall + room, cy0, right - 1, cy0 + corr_h - 1));
    let mut narrowings = Vec::new();
    for k in 1..=6 {
        // Two 4-cell pillars leave 16 cells (0.8 m) free.
        let x = wall + room + k * gap;
        for y in (cy0..cy0 + 7).chain(cy0 + corr_h - 7..cy0 + corr_h) {
            for dx in 0..4 {
                p.free[y * width + x + dx] = false;
            }
        }
        narrowings.push((x, cy0 + 7, x + 3, cy0 + corr_h - 8));
    }
    (p, narrowings)
}

#[test]
fn only_minima_within_two_hops_of_a_junction_are_critical() {
    let (p, narrowings) = corridor_with_narrowings();
    let count = |hops: u32| {
        let params = SegmentationParams { max_junction_hops: hops, ..SegmentationParams::default() };
        let seg = segment(&p.free, p.width, p.height, RES, &params);
        for &c in &seg.critical_points {
            assert!(
                narrowings.iter().any(|&n| Plan::in_rect(n, c as usize, p.width)),
                "{c} not in a narrowing"
            );
        }
        seg.critical_points.len()
    };
    // Holz et al.: the two minima next to each end of the chain; Wurm et al.: one; no limit: six.
    assert_eq!(count(2), 4);
    assert_eq!(count(1), 2);
    assert_eq!(count(10), 6);
}

#[test]
fn pictures_put_the_largest_y_on_top() {
    let (w, h) = (6usize, 4usize);
    // Free and labelled: only the top grid row (y = 3).
    let labels: Vec<u32> = (0..w * h).map(|i| u32::from(i / w == h - 1)).collect();
    let free: Vec<bool> = labels.iter().map(|&l| l != 0).collect();
    let seg = Segmentation { width: w, height: h, labels, segment_count: 1, ..Segmentation::default() };
    let img = decode_image(&render_segments_png(&seg).unwrap()).unwrap();
    assert_eq!((img.width, img.height), (6, 4));
    let bg = img.get(0, 3).unwrap();
    assert!((0..6).all(|x| img.get(x, 0).unwrap() != bg), "top image row must be the segment");
    let img = decode_image(&render_voronoi_png(&seg, &free).unwrap()).unwrap();
    assert_eq!(img.get(2, 0), Some(255));
    assert_eq!(img.get(2, 3), Some(0));
    assert!(render_voronoi_png(&seg, &free[1..]).is_err());
}

#[test]
fn segmentation_is_deterministic_and_the_graph_is_consistent() {
    let p = three_rooms();
    let (a, b) = (p.segment(), p.segment());
    assert_eq!(a, b);
    let g = &a.graph;
    assert_eq!(g.cells, a.skeleton);
    assert_eq!(g.cells.len(), g.degree.len());
    assert_eq!(g.cells.len(), g.clearance_m.len());
    assert!(g.cells.windows(2).all(|w| w[0] < w[1]));
    for (k, &c) in g.cells.iter().enumerate() {
        assert!(p.free[c as usize], "skeleton cell {c} is not free");
        assert!((1..=8).contains(&g.degree[k]), "skeleton cell {c} has degree {}", g.degree[k]);
        assert!(g.clearance_m[k] >= 0.15 - 1e-6);
    }
    // Critical points are degree-2 skeleton cells, with their clearance about half the door.
    for (&c, &cl) in a.critical_points.iter().zip(&a.critical_clearance_m) {
        let k = g.cells.binary_search(&c).expect("critical point on the skeleton");
        assert_eq!(g.degree[k], 2);
        assert!((0.35..=0.45).contains(&cl), "clearance {cl}");
    }
}

#[test]
fn empty_and_all_free_grids() {
    let params = SegmentationParams::default();
    let seg = segment(&[false; 12], 4, 3, RES, &params);
    assert_eq!(seg.segment_count, 0);
    assert_eq!(seg.labels, vec![0; 12]);
    let seg = segment(&[true; 30 * 20], 30, 20, RES, &params);
    assert_eq!(seg.segment_count, 1);
    assert!(seg.labels.iter().all(|&l| l == 1));
    // A mask shorter than the grid: the missing cells are not free.
    let seg = segment(&[true; 5], 4, 3, RES, &params);
    assert_eq!(seg.labels.iter().filter(|&&l| l != 0).count(), 5);
}

/// A 40 x 20 ground truth: two rooms side by side, separated by a dark line in column 20 (so the
/// left room is 20 x 20 = 400 px, the right one 19 x 20 = 380 px).
fn two_room_gt() -> GreyImage {
    let (w, h) = (40usize, 20usize);
    let mut pixels = vec![255u8; w * h];
    for row in 0..h {
        pixels[row * w + 20] = 0;
    }
    GreyImage { width: w as u32, height: h as u32, pixels }
}

#[test]
fn scores_of_hand_made_labels() {
    let (w, h) = (40usize, 20usize);
    let gt = two_room_gt();
    // Labels exactly the rooms (the separating line unlabelled): everything 1.
    let exact: Vec<u32> = (0..w * h)
        .map(|i| {
            if i % w < 20 {
                1
            } else if i % w == 20 {
                0
            } else {
                2
            }
        })
        .collect();
    let s = score_against_ground_truth(&exact, w, h, &gt).unwrap();
    assert_eq!((s.rooms, s.segments), (2, 2));
    for v in [s.recall_mean, s.precision_mean, s.recall_pooled, s.precision_pooled] {
        assert!((v - 1.0).abs() < 1e-12, "{s:?}");
    }
    // The line pixels given to the right room's segment: precision 380 / 400 there.
    let perfect: Vec<u32> = (0..w * h).map(|i| if i % w < 20 { 1 } else { 2 }).collect();
    let s = score_against_ground_truth(&perfect, w, h, &gt).unwrap();
    assert_eq!((s.rooms, s.segments), (2, 2));
    assert!((s.recall_mean - 1.0).abs() < 1e-12 && (s.recall_pooled - 1.0).abs() < 1e-12);
    // Segment 2 also holds the 20 line pixels: precision 380 / 400.
    assert!((s.precision_mean - (1.0 + 0.95) / 2.0).abs() < 1e-12, "{s:?}");
    assert!((s.precision_pooled - 780.0 / 800.0).abs() < 1e-12);

    // The left room split in two halves (rows y < 10 and y >= 10): recall 0.5 for it.
    let split: Vec<u32> = (0..w * h)
        .map(|i| {
            if i % w >= 20 {
                2
            } else if i / w < 10 {
                1
            } else {
                3
            }
        })
        .collect();
    let s = score_against_ground_truth(&split, w, h, &gt).unwrap();
    assert_eq!((s.rooms, s.segments), (2, 3));
    assert!((s.recall_mean - 0.75).abs() < 1e-12, "{s:?}");
    assert!((s.recall_pooled - (200.0 + 380.0) / 780.0).abs() < 1e-12);

    // One segment for everything: recall 1, precision 400 / 800.
    let one = vec![1u32; w * h];
    let s = score_against_ground_truth(&one, w, h, &gt).unwrap();
    assert_eq!(s.segments, 1);
    assert!((s.recall_mean - 1.0).abs() < 1e-12);
    assert!((s.precision_mean - 0.5).abs() < 1e-12);

    // Segments and rooms of at most 100 px are dropped.
    let mut small = perfect.clone();
    for (i, l) in small.iter_mut().enumerate() {
        if i % w < 5 && i / w < 20 {
            *l = 7; // 5 x 20 = 100 px
        }
    }
    let s = score_against_ground_truth(&small, w, h, &gt).unwrap();
    assert_eq!(s.segments, 2);
    assert!((s.recall_mean - (300.0 / 400.0 + 1.0) / 2.0).abs() < 1e-12);
    let rooms = vec![1u32; 100];
    let s = score_labels(&[1; 100], &rooms, 1);
    assert_eq!((s.segments, s.rooms), (0, 1));
    assert_eq!(s.precision_mean, 0.0);
}

#[test]
fn ground_truth_is_flipped_to_grid_order_and_sizes_must_match() {
    // GT: top half (image rows 0..10) white, bottom half black. In grid order (row 0 = bottom
    // image row) the room is rows 10..20.
    let (w, h) = (20usize, 20usize);
    let mut pixels = vec![0u8; w * h];
    pixels[..w * 10].fill(255);
    let gt = GreyImage { width: w as u32, height: h as u32, pixels };
    let top: Vec<u32> = (0..w * h).map(|i| u32::from(i / w >= 10)).collect();
    let s = score_against_ground_truth(&top, w, h, &gt).unwrap();
    assert!((s.recall_mean - 1.0).abs() < 1e-12 && (s.precision_mean - 1.0).abs() < 1e-12);
    let bottom: Vec<u32> = (0..w * h).map(|i| u32::from(i / w < 10)).collect();
    let s = score_against_ground_truth(&bottom, w, h, &gt).unwrap();
    assert_eq!(s.recall_mean, 0.0);
    // Grey 250 is not white (the ipa threshold is > 250).
    let grey = GreyImage { width: w as u32, height: h as u32, pixels: vec![250; w * h] };
    assert_eq!(score_against_ground_truth(&top, w, h, &grey).unwrap().rooms, 0);

    let err = score_against_ground_truth(&top, w, h + 1, &gt).unwrap_err().to_string();
    assert!(err.contains("20 x 20") && err.contains("20 x 21"), "{err}");
}

fn data(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("config/segmentation").join(name)
}

#[test]
fn benchmark_map_freiburg52_scores_well() {
    // Through the pipeline `explore segment` runs: the map loaded, segmented with the defaults.
    let seg = segment_map_file(&data("ipa_Freiburg52_scan.yaml"), FreeRule::GreyAtLeast(250))
        .expect("the benchmark map segments")
        .segmentation;
    let gt = decode_image(&std::fs::read(data("ipa_Freiburg52_scan_gt_segmentation.png")).unwrap()).unwrap();
    let s = score_against_ground_truth(&seg.labels, seg.width, seg.height, &gt).unwrap();
    assert_eq!(s.rooms, 10);
    assert!(s.recall_mean >= 0.9, "{s:?}");
    assert!(s.precision_mean >= 0.85, "{s:?}");
    assert!((7..=14).contains(&s.segments), "{s:?}");
}

#[test]
fn cli_segment_writes_pictures_and_json() {
    let out = scratch_dir("seg", "segment");
    let map = data("ipa_Freiburg52_scan.yaml");
    let (ok, stdout, stderr) = explore(&[
        "segment",
        "--map",
        map.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--free-threshold",
        "250",
    ]);
    assert!(ok, "{stderr}");
    assert!(stdout.contains("segments"), "{stdout}");
    for f in ["segments.png", "voronoi.png"] {
        let img = decode_image(&std::fs::read(out.join(f)).unwrap()).unwrap();
        assert_eq!((img.width, img.height), (643, 354), "{f}");
    }
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("segments.json")).unwrap()).unwrap();
    let count = json["segment_count"].as_u64().unwrap();
    let segments = json["segments"].as_array().unwrap();
    assert_eq!(segments.len() as u64, count);
    let s = &segments[0];
    assert_eq!(s["label"], 1);
    let (x, y) = (s["centroid"]["x_m"].as_f64().unwrap(), s["centroid"]["y_m"].as_f64().unwrap());
    assert!((0.0..=32.15).contains(&x) && (0.0..=17.7).contains(&y));
    assert!(s["area_m2"].as_f64().unwrap() > 0.0);
    let cps = json["critical_points"].as_array().unwrap();
    assert!(!cps.is_empty());
    assert!(cps[0]["x_m"].is_f64() && cps[0]["clearance_m"].is_f64());
    assert!(json["timing_ms"]["segment"].as_f64().unwrap() > 0.0);
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn cli_segment_eval_json_and_errors() {
    let map = data("ipa_Freiburg52_scan.yaml");
    let gt = data("ipa_Freiburg52_scan_gt_segmentation.png");
    let (m, g) = (map.to_str().unwrap(), gt.to_str().unwrap());
    let (ok, stdout, stderr) =
        explore(&["segment-eval", "--map", m, "--gt", g, "--json", "--free-threshold", "250"]);
    assert!(ok, "{stderr}");
    let json: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    for key in ["recall_mean", "precision_mean", "recall_pooled", "precision_pooled", "segment_time_ms"] {
        assert!(json[key].is_f64(), "{key} in {stdout}");
    }
    assert_eq!(json["rooms"], 10);
    assert!(json["segments"].is_u64());
    // The table form, map_server rule.
    let (ok, stdout, _) = explore(&["segment-eval", "--map", m, "--gt", g]);
    assert!(ok && stdout.contains("recall, mean"), "{stdout}");

    let fail = |args: &[&str], needles: &[&str]| {
        let (ok, _, err) = explore(args);
        assert!(!ok, "{args:?} should fail");
        assert!(!err.contains("panicked"), "{args:?} panicked: {err}");
        assert_eq!(err.trim().lines().count(), 1, "{args:?}: one line expected, got {err}");
        for n in needles {
            assert!(err.contains(n), "{args:?}: error should mention {n:?}, got {err}");
        }
    };
    // Ground truth of another map: both sizes named.
    let other = data("ipa_lab_ipa_gt_segmentation.png");
    fail(&["segment-eval", "--map", m, "--gt", other.to_str().unwrap()], &["864 x 768", "643 x 354", "--gt"]);
    fail(&["segment-eval", "--map", "missing.yaml", "--gt", g], &["--map", "missing.yaml"]);
    fail(&["segment-eval", "--map", m, "--gt", "missing.png"], &["--gt", "missing.png"]);
    // A map image as YAML, a YAML as ground truth.
    fail(&["segment-eval", "--map", g, "--gt", g], &["--map"]);
    fail(&["segment-eval", "--map", m, "--gt", m], &["--gt"]);
    // A flag out of range: clap's error (first line), exit status 2, no panic.
    let (ok, _, err) = explore(&["segment-eval", "--map", m, "--gt", g, "--free-threshold", "300"]);
    assert!(
        !ok && !err.contains("panicked") && err.lines().next().unwrap().contains("--free-threshold"),
        "{err}"
    );
    let out = scratch_dir("seg", "bad-out");
    let file = out.join("file");
    std::fs::write(&file, "x").unwrap();
    fail(&["segment", "--map", m, "--out", file.to_str().unwrap()], &["--out"]);
    let _ = std::fs::remove_dir_all(&out);
}
