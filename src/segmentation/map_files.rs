//! Segmentation of a map file (`explore segment`, `explore segment-eval`): load a map_server map,
//! segment its free space, then write `segments.png`, `voronoi.png` and `segments.json`, or score
//! the segments against a ground-truth image.

use super::{
    RenderError, Segmentation, SegmentationError, SegmentationParams, SegmentationScore, render_segments_png,
    render_voronoi_png, score_against_ground_truth, segment,
};
use crate::grid::GridGeometry;
use crate::world::{FreeRule, ImageError, World, WorldError, decode_image};
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// The segments in colour, in the output directory.
pub const SEGMENTS_PNG_FILE: &str = "segments.png";
/// The free space with the Voronoi skeleton and the critical lines, in the output directory.
pub const VORONOI_PNG_FILE: &str = "voronoi.png";
/// The segments, critical points, timing and parameters, in the output directory.
pub const SEGMENTS_JSON_FILE: &str = "segments.json";

/// Which file a [`SegmentRunError::File`] is about.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RunFile {
    Map,
    GroundTruth,
    OutDir,
}

impl std::fmt::Display for RunFile {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            RunFile::Map => "map",
            RunFile::GroundTruth => "ground truth",
            RunFile::OutDir => "output directory",
        })
    }
}

/// What is wrong with the file of a [`SegmentRunError::File`]; the message does not name the
/// file (the error around it does).
#[derive(Debug, thiserror::Error)]
pub enum FileProblem {
    #[error("no such file")]
    Missing,
    #[error(transparent)]
    World(#[from] WorldError),
    #[error(transparent)]
    Io(#[from] std::io::Error),
    #[error(transparent)]
    Image(#[from] ImageError),
    #[error(
        "ground truth is {gt_width} x {gt_height} pixels but the map {} is {map_width} x {map_height}",
        map.display()
    )]
    SizeMismatch { map: PathBuf, map_width: u32, map_height: u32, gt_width: u32, gt_height: u32 },
    #[error(transparent)]
    Score(#[from] SegmentationError),
}

/// Why a map file could not be segmented, scored or its results written.
#[derive(Debug, thiserror::Error)]
pub enum SegmentRunError {
    /// The map or the ground truth cannot be used, or the output directory cannot be made.
    #[error("{file} {}", path.display())]
    File {
        file: RunFile,
        path: PathBuf,
        #[source]
        source: FileProblem,
    },
    #[error("writing {}: {source}", path.display())]
    Write { path: PathBuf, source: std::io::Error },
    #[error("{name}: {source}")]
    Render { name: &'static str, source: RenderError },
    #[error(transparent)]
    Json(#[from] serde_json::Error),
}

fn file_error(file: RunFile, path: &Path, source: impl Into<FileProblem>) -> SegmentRunError {
    SegmentRunError::File { file, path: path.to_path_buf(), source: source.into() }
}

/// A map file's world and its segmentation.
#[derive(Debug, Clone)]
pub struct MapSegmentation {
    pub world: World,
    pub segmentation: Segmentation,
    /// Wall time of [`segment`] in milliseconds.
    pub segment_ms: f64,
}

/// Loads the map_server map `map` with `rule` and segments its free space with the default
/// parameters.
pub fn segment_map_file(map: &Path, rule: FreeRule) -> Result<MapSegmentation, SegmentRunError> {
    let world = load(map, rule)?;
    let (segmentation, segment_ms) = run_segmentation(&world);
    Ok(MapSegmentation { world, segmentation, segment_ms })
}

fn load(map: &Path, rule: FreeRule) -> Result<World, SegmentRunError> {
    if !map.is_file() {
        return Err(file_error(RunFile::Map, map, FileProblem::Missing));
    }
    World::load(map, rule).map_err(|e| file_error(RunFile::Map, map, e))
}

/// Segments the world's free mask; the result and the time it took in milliseconds.
fn run_segmentation(world: &World) -> (Segmentation, f64) {
    let g = world.geometry();
    let started = Instant::now();
    let seg = segment(
        &world.free_mask().to_bools(),
        g.width as usize,
        g.height as usize,
        g.resolution_m,
        &SegmentationParams::default(),
    );
    (seg, started.elapsed().as_secs_f64() * 1e3)
}

/// How `segments.json` and the score name a free rule.
fn rule_name(rule: FreeRule) -> String {
    match rule {
        FreeRule::GreyAtLeast(t) => format!("grey >= {t}"),
        FreeRule::MapServer => "map_server".into(),
    }
}

#[derive(Serialize)]
struct PointJson {
    x_m: f64,
    y_m: f64,
}

#[derive(Serialize)]
struct SegmentJson {
    label: u32,
    cells: usize,
    area_m2: f64,
    centroid: PointJson,
}

#[derive(Serialize)]
struct CriticalJson {
    x_m: f64,
    y_m: f64,
    clearance_m: f64,
    line: [PointJson; 2],
}

#[derive(Serialize)]
struct SegmentsFile<'a> {
    map: String,
    width: usize,
    height: usize,
    resolution_m: f64,
    free_rule: String,
    free_cells: usize,
    segment_count: u32,
    segments: Vec<SegmentJson>,
    critical_points: Vec<CriticalJson>,
    skeleton_cells: usize,
    timing_ms: Timing,
    params: &'a SegmentationParams,
}

#[derive(Serialize)]
struct Timing {
    segment: f64,
}

fn centre(g: &GridGeometry, flat: u32) -> PointJson {
    let p = g.center_of(g.cell_at(flat as usize));
    PointJson { x_m: p.x_m, y_m: p.y_m }
}

/// `segments.json` of a segmented map: per segment its cells, area and centroid, per critical
/// point its position, clearance and critical line.
fn segments_file<'a>(
    map: &Path,
    rule: FreeRule,
    s: &MapSegmentation,
    params: &'a SegmentationParams,
) -> SegmentsFile<'a> {
    let (g, seg) = (*s.world.geometry(), &s.segmentation);
    let cell_area = g.resolution_m * g.resolution_m;
    let n = seg.segment_count as usize;
    let (mut count, mut sx, mut sy) = (vec![0usize; n + 1], vec![0.0f64; n + 1], vec![0.0f64; n + 1]);
    for (i, &l) in seg.labels.iter().enumerate() {
        if l != 0 {
            let p = centre(&g, i as u32);
            count[l as usize] += 1;
            sx[l as usize] += p.x_m;
            sy[l as usize] += p.y_m;
        }
    }
    let segments = (1..=n)
        .map(|l| SegmentJson {
            label: l as u32,
            cells: count[l],
            area_m2: count[l] as f64 * cell_area,
            centroid: PointJson { x_m: sx[l] / count[l].max(1) as f64, y_m: sy[l] / count[l].max(1) as f64 },
        })
        .collect();
    let critical_points = seg
        .critical_points
        .iter()
        .zip(&seg.critical_lines)
        .zip(&seg.critical_clearance_m)
        .map(|((&c, ends), &cl)| {
            let p = centre(&g, c);
            CriticalJson {
                x_m: p.x_m,
                y_m: p.y_m,
                clearance_m: f64::from(cl),
                line: [centre(&g, ends[0]), centre(&g, ends[1])],
            }
        })
        .collect();
    SegmentsFile {
        map: map.display().to_string(),
        width: seg.width,
        height: seg.height,
        resolution_m: g.resolution_m,
        free_rule: rule_name(rule),
        free_cells: s.world.free_cell_count(),
        segment_count: seg.segment_count,
        segments,
        critical_points,
        skeleton_cells: seg.skeleton.len(),
        timing_ms: Timing { segment: s.segment_ms },
        params,
    }
}

/// A segmented map and the files written of it.
#[derive(Debug, Clone)]
pub struct WrittenSegmentation {
    pub segmentation: MapSegmentation,
    /// [`SEGMENTS_PNG_FILE`], [`VORONOI_PNG_FILE`] and [`SEGMENTS_JSON_FILE`] in the output
    /// directory.
    pub written: [PathBuf; 3],
}

/// Segments the map file `map` (see [`segment_map_file`]) and writes [`SEGMENTS_PNG_FILE`],
/// [`VORONOI_PNG_FILE`] and [`SEGMENTS_JSON_FILE`] to `out`, created if missing.
pub fn write_map_segmentation(
    map: &Path,
    rule: FreeRule,
    out: &Path,
) -> Result<WrittenSegmentation, SegmentRunError> {
    let s = segment_map_file(map, rule)?;
    std::fs::create_dir_all(out).map_err(|e| file_error(RunFile::OutDir, out, e))?;
    let params = SegmentationParams::default();
    let file = segments_file(map, rule, &s, &params);
    let write = |name: &str, bytes: &[u8]| -> Result<PathBuf, SegmentRunError> {
        let path = out.join(name);
        std::fs::write(&path, bytes)
            .map_err(|source| SegmentRunError::Write { path: path.clone(), source })?;
        Ok(path)
    };
    let render =
        |name, r: Result<Vec<u8>, RenderError>| r.map_err(|source| SegmentRunError::Render { name, source });
    let segments_png = render(SEGMENTS_PNG_FILE, render_segments_png(&s.segmentation))?;
    let voronoi_png =
        render(VORONOI_PNG_FILE, render_voronoi_png(&s.segmentation, &s.world.free_mask().to_bools()))?;
    let written = [
        write(SEGMENTS_PNG_FILE, &segments_png)?,
        write(VORONOI_PNG_FILE, &voronoi_png)?,
        write(SEGMENTS_JSON_FILE, format!("{}\n", serde_json::to_string_pretty(&file)?).as_bytes())?,
    ];
    Ok(WrittenSegmentation { segmentation: s, written })
}

/// A map's segmentation scored against its ground truth (what `explore segment-eval --json`
/// prints).
#[derive(Debug, Clone, Serialize)]
pub struct SegmentationEval {
    pub map: String,
    pub gt: String,
    pub free_rule: String,
    #[serde(flatten)]
    pub score: SegmentationScore,
    /// Segments before the small ones are dropped.
    pub segment_count: u32,
    pub critical_points: usize,
    pub segment_time_ms: f64,
}

/// Segments the map file `map` (see [`segment_map_file`]) and scores the segments against the
/// ground-truth image `gt`, which must be as large as the map.
pub fn evaluate_map_segmentation(
    map: &Path,
    rule: FreeRule,
    gt: &Path,
) -> Result<SegmentationEval, SegmentRunError> {
    let world = load(map, rule)?;
    let gt_error = |source: FileProblem| file_error(RunFile::GroundTruth, gt, source);
    let bytes = std::fs::read(gt).map_err(|e| gt_error(e.into()))?;
    let image = decode_image(&bytes).map_err(|e| gt_error(e.into()))?;
    let g = *world.geometry();
    if image.width != g.width || image.height != g.height {
        return Err(gt_error(FileProblem::SizeMismatch {
            map: map.to_path_buf(),
            map_width: g.width,
            map_height: g.height,
            gt_width: image.width,
            gt_height: image.height,
        }));
    }
    let (seg, ms) = run_segmentation(&world);
    let score = score_against_ground_truth(&seg.labels, seg.width, seg.height, &image)
        .map_err(|e| gt_error(e.into()))?;
    Ok(SegmentationEval {
        map: map.display().to_string(),
        gt: gt.display().to_string(),
        free_rule: rule_name(rule),
        score,
        segment_count: seg.segment_count,
        critical_points: seg.critical_points.len(),
        segment_time_ms: ms,
    })
}
