//! `explore segment` and `explore segment-eval`: room segmentation of a map (Holz et al. 2010,
//! sec. 2.4) and its score against a ground-truth image (ipa room-segmentation benchmark).

use anyhow::Result;
use clap::Args;
use explore::segmentation::{RunFile, SegmentRunError, evaluate_map_segmentation, write_map_segmentation};
use explore::world::FreeRule;
use std::io::Write;
use std::path::PathBuf;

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

/// The error with the flag that named its file in front: `--map PATH: no such file`.
fn flagged(e: SegmentRunError) -> anyhow::Error {
    match e {
        SegmentRunError::File { file, path, source } => {
            let flag = match file {
                RunFile::Map => "--map",
                RunFile::GroundTruth => "--gt",
                RunFile::OutDir => "--out",
            };
            anyhow::Error::new(source).context(format!("{flag} {}", path.display()))
        }
        e => e.into(),
    }
}

pub fn segment_map(args: SegmentArgs) -> Result<()> {
    let r = write_map_segmentation(&args.map, rule(args.free_threshold), &args.out).map_err(flagged)?;
    let (seg, ms) = (&r.segmentation.segmentation, r.segmentation.segment_ms);
    let mut out = std::io::stdout().lock();
    writeln!(
        out,
        "{}: {} segments, {} critical points, {:.1} ms",
        args.map.display(),
        seg.segment_count,
        seg.critical_points.len(),
        ms
    )?;
    for p in r.written {
        writeln!(out, "wrote {}", p.display())?;
    }
    Ok(())
}

pub fn segment_eval(args: SegmentEvalArgs) -> Result<()> {
    let eval = evaluate_map_segmentation(&args.map, rule(args.free_threshold), &args.gt).map_err(flagged)?;
    let mut out = std::io::stdout().lock();
    if args.json {
        writeln!(out, "{}", serde_json::to_string_pretty(&eval)?)?;
    } else {
        let e = &eval;
        writeln!(out, "map               {}", e.map)?;
        writeln!(out, "ground truth      {}", e.gt)?;
        writeln!(out, "free rule         {}", e.free_rule)?;
        writeln!(out, "rooms             {}", e.score.rooms)?;
        writeln!(
            out,
            "segments          {} ({} before dropping <= 100 px)",
            e.score.segments, e.segment_count
        )?;
        writeln!(out, "critical points   {}", e.critical_points)?;
        writeln!(out, "recall, mean      {:.4}", e.score.recall_mean)?;
        writeln!(out, "precision, mean   {:.4}", e.score.precision_mean)?;
        writeln!(out, "recall, pooled    {:.4}", e.score.recall_pooled)?;
        writeln!(out, "precision, pooled {:.4}", e.score.precision_pooled)?;
        writeln!(out, "segment time      {:.1} ms", e.segment_time_ms)?;
    }
    Ok(())
}
