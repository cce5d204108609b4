//! `explore segment` and `explore segment-eval`: room segmentation of a map (Holz et al. 2010,
//! sec. 2.4) and its score against a ground-truth image (ipa room-segmentation benchmark).

use anyhow::{Context, Result, bail};
use clap::Args;
use explore::grid::GridGeometry;
use explore::segmentation::{
    Segmentation, SegmentationParams, render_segments_png, render_voronoi_png, score_against_ground_truth,
    segment,
};
use explore::world::{FreeRule, World, decode_image};
use serde::Serialize;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::Instant;

#[derive(Args)]
pub struct SegmentArgs {
    /// Map: a ROS map_server .yaml (its image is read relative to it)
    #[arg(long)]
    map: PathBuf,
    /// Output directory for segments.png, voronoi.png and segments.json (created if missing)
    #[arg(long)]
    out: PathBuf,
    /// Free iff grey >= N (the ipa benchmark reads its maps with 250) [default: the YAML's
    /// map_server thresholds]
    #[arg(long, value_name = "N")]
    free_threshold: Option<u8>,
}

#[derive(Args)]
pub struct SegmentEvalArgs {
    /// Map: a ROS map_server .yaml
    #[arg(long)]
    map: PathBuf,
    /// Ground-truth image of the same size (rooms = 8-connected regions of grey > 250)
    #[arg(long)]
    gt: PathBuf,
    /// Print one JSON object instead of a table
    #[arg(long)]
    json: bool,
    /// Free iff grey >= N [default: the YAML's map_server thresholds]
    #[arg(long, value_name = "N")]
    free_threshold: Option<u8>,
}

fn rule(threshold: Option<u8>) -> FreeRule {
    threshold.map_or(FreeRule::MapServer, FreeRule::GreyAtLeast)
}

fn load(map: &Path, threshold: Option<u8>) -> Result<World> {
    if !map.is_file() {
        bail!("--map {}: no such file", map.display());
    }
    World::load(map, rule(threshold)).with_context(|| format!("--map {}", map.display()))
}

/// Segments the world's free mask; the result and the time it took in milliseconds.
fn run_segmentation(world: &World) -> (Segmentation, f64) {
    let g = world.geometry();
    let started = Instant::now();
    let seg = segment(
        world.free_mask(),
        g.width as usize,
        g.height as usize,
        g.resolution_m,
        &SegmentationParams::default(),
    );
    (seg, started.elapsed().as_secs_f64() * 1e3)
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

fn rule_name(threshold: Option<u8>) -> String {
    match threshold {
        Some(t) => format!("grey >= {t}"),
        None => "map_server".into(),
    }
}

pub fn segment_map(args: SegmentArgs) -> Result<()> {
    let world = load(&args.map, args.free_threshold)?;
    let g = *world.geometry();
    let (seg, ms) = run_segmentation(&world);
    std::fs::create_dir_all(&args.out).with_context(|| format!("--out {}", args.out.display()))?;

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
    let params = SegmentationParams::default();
    let file = SegmentsFile {
        map: args.map.display().to_string(),
        width: seg.width,
        height: seg.height,
        resolution_m: g.resolution_m,
        free_rule: rule_name(args.free_threshold),
        free_cells: world.free_mask().iter().filter(|&&f| f).count(),
        segment_count: seg.segment_count,
        segments,
        critical_points,
        skeleton_cells: seg.skeleton.len(),
        timing_ms: Timing { segment: ms },
        params: &params,
    };
    let write = |name: &str, bytes: &[u8]| -> Result<PathBuf> {
        let path = args.out.join(name);
        std::fs::write(&path, bytes).with_context(|| format!("writing {}", path.display()))?;
        Ok(path)
    };
    let segments_png = render_segments_png(&seg).map_err(anyhow::Error::msg).context("segments.png")?;
    let voronoi_png =
        render_voronoi_png(&seg, world.free_mask()).map_err(anyhow::Error::msg).context("voronoi.png")?;
    let written = [
        write("segments.png", &segments_png)?,
        write("voronoi.png", &voronoi_png)?,
        write("segments.json", format!("{}\n", serde_json::to_string_pretty(&file)?).as_bytes())?,
    ];
    let mut out = std::io::stdout().lock();
    writeln!(
        out,
        "{}: {} segments, {} critical points, {:.1} ms",
        args.map.display(),
        seg.segment_count,
        seg.critical_points.len(),
        ms
    )?;
    for p in written {
        writeln!(out, "wrote {}", p.display())?;
    }
    Ok(())
}

#[derive(Serialize)]
struct EvalJson {
    map: String,
    gt: String,
    free_rule: String,
    recall_mean: f64,
    precision_mean: f64,
    recall_pooled: f64,
    precision_pooled: f64,
    segments: usize,
    rooms: usize,
    segment_count: u32,
    critical_points: usize,
    segment_time_ms: f64,
}

pub fn segment_eval(args: SegmentEvalArgs) -> Result<()> {
    let world = load(&args.map, args.free_threshold)?;
    let bytes = std::fs::read(&args.gt).with_context(|| format!("--gt {}", args.gt.display()))?;
    let gt = decode_image(&bytes).with_context(|| format!("--gt {}", args.gt.display()))?;
    let g = *world.geometry();
    if gt.width != g.width || gt.height != g.height {
        bail!(
            "--gt {}: ground truth is {} x {} pixels but the map {} is {} x {}",
            args.gt.display(),
            gt.width,
            gt.height,
            args.map.display(),
            g.width,
            g.height
        );
    }
    let (seg, ms) = run_segmentation(&world);
    let score = score_against_ground_truth(&seg.labels, seg.width, seg.height, &gt)
        .with_context(|| format!("--gt {}", args.gt.display()))?;
    let eval = EvalJson {
        map: args.map.display().to_string(),
        gt: args.gt.display().to_string(),
        free_rule: rule_name(args.free_threshold),
        recall_mean: score.recall_mean,
        precision_mean: score.precision_mean,
        recall_pooled: score.recall_pooled,
        precision_pooled: score.precision_pooled,
        segments: score.segments,
        rooms: score.rooms,
        segment_count: seg.segment_count,
        critical_points: seg.critical_points.len(),
        segment_time_ms: ms,
    };
    let mut out = std::io::stdout().lock();
    if args.json {
        writeln!(out, "{}", serde_json::to_string_pretty(&eval)?)?;
    } else {
        let e = &eval;
        writeln!(out, "map               {}", e.map)?;
        writeln!(out, "ground truth      {}", e.gt)?;
        writeln!(out, "free rule         {}", e.free_rule)?;
        writeln!(out, "rooms             {}", e.rooms)?;
        writeln!(out, "segments          {} ({} before dropping <= 100 px)", e.segments, e.segment_count)?;
        writeln!(out, "critical points   {}", e.critical_points)?;
        writeln!(out, "recall, mean      {:.4}", e.recall_mean)?;
        writeln!(out, "precision, mean   {:.4}", e.precision_mean)?;
        writeln!(out, "recall, pooled    {:.4}", e.recall_pooled)?;
        writeln!(out, "precision, pooled {:.4}", e.precision_pooled)?;
        writeln!(out, "segment time      {:.1} ms", e.segment_time_ms)?;
    }
    Ok(())
}
