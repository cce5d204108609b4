//! The report's figures, each as SVG and PNG: per world the path-length bar chart (the paper's
//! Fig. 8), the coverage curves against distance travelled, and the median runs' trajectories
//! over the world's map.

use super::chart::{Anchor, PALETTE, Raster, Rgb, Scene, Shape, nice_ticks, tick_label};
use super::raster::{encode_png, rasterize};
use super::report::{StrategyRow, WorldRows};
use crate::output::{OutputError, write_atomically};
use crate::runtime::CoverageSample;
use crate::world::{FreeRule, resolve_world};
use std::path::{Path, PathBuf};
use std::sync::Arc;

const OURS: Rgb = Rgb(0, 114, 178);
const PAPER: Rgb = Rgb(170, 170, 170);
/// Points per mean coverage curve.
const CURVE_SAMPLES: usize = 120;
/// Longest side of the trajectory figure's map, pixels.
const MAP_FIGURE_PX: f64 = 900.0;
/// Points kept per drawn trajectory.
const TRAJECTORY_POINTS: usize = 3000;

/// `s` with every character but letters, digits, '-', '_' and '.' replaced by '_' (the
/// key-segment rule, so a label's figure names are its trial keys' characters too).
pub fn safe_name(s: &str) -> String {
    crate::key_segment::key_segment_from(s)
}

/// A file name part for a world: its name, or the file stem of a world given as a path.
pub fn file_stem(world: &str) -> String {
    safe_name(&Path::new(world).file_stem().map_or(world.to_string(), |f| f.to_string_lossy().into_owned()))
}

/// Writes `scene` as `dir/name.svg` and `dir/name.png`; returns the two file names.
fn write_scene(dir: &Path, name: &str, scene: &Scene) -> Result<[String; 2], OutputError> {
    let svg = format!("{name}.svg");
    let png = format!("{name}.png");
    write_atomically(dir, &svg, scene.to_svg().as_bytes())?;
    let bytes = rasterize(scene)
        .and_then(|raster| encode_png(&raster))
        .map_err(|e| OutputError::Encode { path: dir.join(&png), message: e.to_string() })?;
    write_atomically(dir, &png, &bytes)?;
    Ok([svg, png])
}

/// An upper bound of the width of `text` at size 12 in DejaVu Sans (its widest glyphs, `W` and
/// `m`, are about 1.0 and 0.97 em; digits 0.64 em).
fn text_width_px(text: &str) -> f64 {
    12.0 * text.chars().count() as f64
}

struct Plot {
    left: f64,
    top: f64,
    width: f64,
    height: f64,
}

impl Plot {
    fn y_of(&self, v: f64, max: f64) -> f64 {
        self.top + self.height * (1.0 - v / max)
    }

    fn x_of(&self, v: f64, max: f64) -> f64 {
        self.left + self.width * v / max
    }
}

fn y_axis(scene: &mut Scene, plot: &Plot, max: f64, step: f64, ticks: &[f64], label: &str) {
    for &t in ticks {
        let y = plot.y_of(t, max);
        scene.line((plot.left, y), (plot.left + plot.width, y), Rgb::LIGHT_GREY, 1.0);
        scene.text(plot.left - 6.0, y + 4.0, tick_label(t, step), 10.0, Anchor::End);
    }
    scene.line((plot.left, plot.top), (plot.left, plot.top + plot.height), Rgb::BLACK, 1.0);
    scene.line(
        (plot.left, plot.top + plot.height),
        (plot.left + plot.width, plot.top + plot.height),
        Rgb::BLACK,
        1.0,
    );
    scene.shapes.push(Shape::Text {
        x: 18.0,
        y: plot.top + plot.height / 2.0,
        text: label.to_string(),
        size: 12.0,
        anchor: Anchor::Middle,
        color: Rgb::BLACK,
        vertical: true,
    });
}

/// The paper's Fig. 8 for one world: mean path length per strategy with standard-deviation error
/// bars, ours beside the published numbers.
pub fn path_length_chart(world: &WorldRows) -> Scene {
    let group_w = 120.0;
    let plot = Plot { left: 80.0, top: 60.0, width: group_w * world.rows.len().max(1) as f64, height: 320.0 };
    let title = format!("{}: path length (m), mean ± std", world.world);
    let paper_label = match world.paper_table {
        Some(t) => format!("Holz et al. 2010, {t}"),
        None => "Holz et al. 2010".to_string(),
    };
    let width = (plot.left + plot.width + 30.0).max(plot.left + text_width_px(&title) + 20.0);
    let mut scene = Scene::new(width as u32, (plot.top + plot.height + 80.0) as u32);
    let top = world
        .rows
        .iter()
        .flat_map(|r| {
            let ours = r.mean_m.map(|m| m + r.std_m.unwrap_or(0.0));
            let paper = r.paper.map(|p| p.mean_m + p.std_m);
            [ours, paper]
        })
        .flatten()
        .fold(0.0f64, f64::max);
    let (step, ticks) = nice_ticks(top * 1.05, 5);
    let max = *ticks.last().unwrap_or(&1.0);
    scene.text(plot.left, 24.0, title, 12.0, Anchor::Start);
    // Legend.
    let lx = plot.left;
    scene.rect(lx, 34.0, 12.0, 12.0, OURS);
    scene.text(lx + 18.0, 45.0, "this run", 10.0, Anchor::Start);
    scene.rect(lx + 100.0, 34.0, 12.0, 12.0, PAPER);
    scene.text(lx + 118.0, 45.0, paper_label, 10.0, Anchor::Start);
    y_axis(&mut scene, &plot, max, step, &ticks, "path length (m)");
    let bar_w = 38.0;
    let bars = |scene: &mut Scene, x: f64, mean: f64, std: Option<f64>, color: Rgb| {
        let y = plot.y_of(mean, max);
        scene.rect(x, y, bar_w, plot.top + plot.height - y, color);
        if let Some(s) = std.filter(|s| *s > 0.0) {
            let cx = x + bar_w / 2.0;
            let (y0, y1) = (plot.y_of((mean - s).max(0.0), max), plot.y_of(mean + s, max));
            scene.line((cx, y0), (cx, y1), Rgb::BLACK, 1.5);
            scene.line((cx - 7.0, y0), (cx + 7.0, y0), Rgb::BLACK, 1.5);
            scene.line((cx - 7.0, y1), (cx + 7.0, y1), Rgb::BLACK, 1.5);
        }
    };
    for (i, row) in world.rows.iter().enumerate() {
        let gx = plot.left + i as f64 * group_w;
        if let Some(m) = row.mean_m {
            bars(&mut scene, gx + 18.0, m, row.std_m, OURS);
        }
        if let Some(p) = row.paper {
            bars(&mut scene, gx + 18.0 + bar_w + 6.0, p.mean_m, Some(p.std_m), PAPER);
        }
        let cx = gx + group_w / 2.0;
        scene.text(cx, plot.top + plot.height + 18.0, row.label.clone(), 10.0, Anchor::Middle);
        scene.text(
            cx,
            plot.top + plot.height + 32.0,
            format!("n={}", row.path_lengths_m.len()),
            10.0,
            Anchor::Middle,
        );
    }
    scene
}

/// Coverage of `curve` after travelling `d` metres (linear between samples; the last value after
/// the end).
fn coverage_at(curve: &[CoverageSample], d: f64) -> f64 {
    match curve.iter().position(|p| p.path_length_m >= d) {
        None => curve.last().map_or(0.0, |p| p.coverage),
        Some(0) => curve[0].coverage,
        Some(i) => {
            let (a, b) = (curve[i - 1], curve[i]);
            let span = b.path_length_m - a.path_length_m;
            if span <= 0.0 {
                b.coverage
            } else {
                a.coverage + (b.coverage - a.coverage) * (d - a.path_length_m) / span
            }
        }
    }
}

/// The mean over `row`'s runs of coverage against distance travelled, up to its longest run.
pub fn mean_coverage_curve(row: &StrategyRow) -> Vec<(f64, f64)> {
    let curves: Vec<&[CoverageSample]> =
        row.runs.iter().filter_map(|r| r.summary.as_ref()).map(|s| s.coverage_curve.as_slice()).collect();
    let end = curves.iter().filter_map(|c| c.last()).map(|p| p.path_length_m).fold(0.0f64, f64::max);
    if curves.is_empty() || end <= 0.0 {
        return Vec::new();
    }
    (0..=CURVE_SAMPLES)
        .map(|i| {
            let d = end * i as f64 / CURVE_SAMPLES as f64;
            (d, curves.iter().map(|c| coverage_at(c, d)).sum::<f64>() / curves.len() as f64)
        })
        .collect()
}

/// Coverage against distance travelled, one curve (the mean over runs) per strategy.
pub fn coverage_chart(world: &WorldRows) -> Scene {
    let plot = Plot { left: 80.0, top: 50.0, width: 640.0, height: 340.0 };
    let mut scene = Scene::new(760, 450);
    let curves: Vec<Vec<(f64, f64)>> = world.rows.iter().map(mean_coverage_curve).collect();
    let end = curves.iter().filter_map(|c| c.last()).map(|p| p.0).fold(0.0f64, f64::max);
    let (xstep, xticks) = nice_ticks(end, 6);
    let xmax = *xticks.last().unwrap_or(&1.0);
    let (ystep, yticks) = nice_ticks(1.0, 5);
    scene.text(plot.left, 24.0, format!("{}: coverage, mean over runs", world.world), 12.0, Anchor::Start);
    y_axis(&mut scene, &plot, 1.0, ystep, &yticks, "coverage");
    for &t in &xticks {
        let x = plot.x_of(t, xmax);
        scene.line((x, plot.top + plot.height), (x, plot.top + plot.height + 4.0), Rgb::BLACK, 1.0);
        scene.text(x, plot.top + plot.height + 18.0, tick_label(t, xstep), 10.0, Anchor::Middle);
    }
    scene.text(
        plot.left + plot.width / 2.0,
        plot.top + plot.height + 40.0,
        "distance travelled (m)",
        12.0,
        Anchor::Middle,
    );
    for (i, (row, curve)) in world.rows.iter().zip(&curves).enumerate() {
        let color = PALETTE[i % PALETTE.len()];
        let points = curve.iter().map(|&(d, c)| (plot.x_of(d, xmax), plot.y_of(c, 1.0))).collect();
        scene.shapes.push(Shape::Polyline { points, color, width: 2.0 });
        let ly = plot.top + plot.height - 20.0 - 16.0 * (world.rows.len() - 1 - i) as f64;
        let lx = plot.left + plot.width - 190.0;
        scene.line((lx, ly - 4.0), (lx + 24.0, ly - 4.0), color, 3.0);
        scene.text(lx + 30.0, ly, row.label.clone(), 10.0, Anchor::Start);
    }
    scene
}

/// Reads the true trajectory (x, y) from a `trajectory.csv`.
fn read_trajectory(path: &Path) -> Option<Vec<(f64, f64)>> {
    let text = std::fs::read_to_string(path).ok()?;
    let pts: Vec<(f64, f64)> = text
        .lines()
        .skip(1)
        .filter_map(|l| {
            let mut f = l.split(',').skip(1);
            Some((f.next()?.parse().ok()?, f.next()?.parse().ok()?))
        })
        .collect();
    let stride = pts.len().div_ceil(TRAJECTORY_POINTS).max(1);
    let mut kept: Vec<(f64, f64)> = pts.iter().step_by(stride).copied().collect();
    if let Some(last) = pts.last()
        && kept.last() != Some(last)
    {
        kept.push(*last);
    }
    (!kept.is_empty()).then_some(kept)
}

/// The median run of each strategy drawn over the world's map, or `None` if neither the world
/// nor any trajectory can be read. `href` is the map image the SVG refers to.
pub fn trajectory_chart(world: &WorldRows, dir: &Path, map_href: &str) -> Option<(Scene, Raster)> {
    let world_arg =
        world.rows.iter().flat_map(|r| r.runs.iter()).find_map(|l| l.parameters.get("world")?.as_str())?;
    let spec = resolve_world(world_arg, FreeRule::MapServer).ok()?;
    let g = *spec.world.geometry();
    let mut rgb = Vec::with_capacity(g.len() * 3);
    for row in (0..g.height).rev() {
        for col in 0..g.width {
            let free = spec.world.is_free_flat(row as usize * g.width as usize + col as usize);
            let v = if free { 255 } else { 110 };
            rgb.extend_from_slice(&[v, v, v]);
        }
    }
    let map = Arc::new(Raster { width: g.width, height: g.height, rgb });
    let s = MAP_FIGURE_PX / g.width.max(g.height) as f64;
    let (mw, mh) = (g.width as f64 * s, g.height as f64 * s);
    let (ox, oy) = (20.0, 50.0);
    let legend_h = 18.0 * world.rows.len() as f64;
    let mut scene = Scene::new((mw + 40.0) as u32, (mh + oy + legend_h + 30.0) as u32);
    scene.text(ox, 24.0, format!("{}: median run of each strategy", world.world), 12.0, Anchor::Start);
    scene.shapes.push(Shape::Image {
        x: ox,
        y: oy,
        w: mw,
        h: mh,
        href: map_href.to_string(),
        raster: map.clone(),
    });
    let to_px = |(x, y): (f64, f64)| {
        (ox + (x - g.origin.x_m) / g.resolution_m * s, oy + mh - (y - g.origin.y_m) / g.resolution_m * s)
    };
    let mut any = false;
    for (i, row) in world.rows.iter().enumerate() {
        let color = PALETTE[i % PALETTE.len()];
        let ly = oy + mh + 22.0 + 18.0 * i as f64;
        let Some(run) = row.median_run() else { continue };
        let Some(pts) = trial_dir(dir, run).and_then(|d| read_trajectory(&d.join("trajectory.csv"))) else {
            scene.text(ox, ly, format!("{}: no trajectory.csv", row.label), 10.0, Anchor::Start);
            continue;
        };
        any = true;
        let points: Vec<(f64, f64)> = pts.into_iter().map(to_px).collect();
        if let Some(&(x, y)) = points.first() {
            scene.shapes.push(Shape::Circle { cx: x, cy: y, r: 5.0, fill: Rgb(20, 160, 40) });
        }
        scene.shapes.push(Shape::Polyline { points, color, width: 2.0 });
        scene.line((ox, ly - 4.0), (ox + 24.0, ly - 4.0), color, 3.0);
        let length = run.summary.as_ref().map_or(0.0, |s| s.path_length_m);
        scene.text(
            ox + 30.0,
            ly,
            format!("{} (seed {}, {:.1} m)", row.label, run.seed, length),
            10.0,
            Anchor::Start,
        );
    }
    any.then(|| (scene, (*map).clone()))
}

/// The directory holding a result's trial files, if it exists.
pub fn trial_dir(dir: &Path, line: &super::result_line::TrialResultLine) -> Option<PathBuf> {
    let candidates = [
        line.trial_dir
            .as_ref()
            .map(|d| if Path::new(d).is_absolute() { PathBuf::from(d) } else { dir.join(d) }),
        Some(super::RunDir::new(dir).trial(line.index)),
    ];
    candidates
        .into_iter()
        .flatten()
        .find(|d| d.join("summary.json").is_file() || d.join("trajectory.csv").is_file())
}

/// The figures of one world, as file names relative to the figures directory.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct WorldFigures {
    pub path_length: Option<[String; 2]>,
    pub coverage: Option<[String; 2]>,
    pub trajectories: Option<[String; 2]>,
    /// Per strategy label: a copy of its median run's `map.png` (final map and trajectory).
    pub median_maps: Vec<(String, String)>,
}

/// Writes every figure of `world` into `figures_dir`; `dir` is the experiment's output directory.
pub fn write_world_figures(
    world: &WorldRows,
    dir: &Path,
    figures_dir: &Path,
) -> Result<WorldFigures, OutputError> {
    std::fs::create_dir_all(figures_dir)
        .map_err(|source| OutputError::Io { path: figures_dir.to_path_buf(), source })?;
    let stem = file_stem(&world.world);
    let mut out = WorldFigures::default();
    if world.rows.iter().any(|r| r.mean_m.is_some()) {
        out.path_length =
            Some(write_scene(figures_dir, &format!("{stem}-path-length"), &path_length_chart(world))?);
        out.coverage = Some(write_scene(figures_dir, &format!("{stem}-coverage"), &coverage_chart(world))?);
    }
    let map_name = format!("{stem}-map.png");
    if let Some((scene, map)) = trajectory_chart(world, dir, &map_name) {
        let png = encode_png(&map)
            .map_err(|e| OutputError::Encode { path: figures_dir.join(&map_name), message: e.to_string() })?;
        write_atomically(figures_dir, &map_name, &png)?;
        out.trajectories = Some(write_scene(figures_dir, &format!("{stem}-trajectories"), &scene)?);
    }
    for row in &world.rows {
        let Some(run) = row.median_run() else { continue };
        let Some(src) = trial_dir(dir, run).map(|d| d.join("map.png")).filter(|p| p.is_file()) else {
            continue;
        };
        let bytes = std::fs::read(&src).map_err(|source| OutputError::Io { path: src.clone(), source })?;
        let name = format!("{stem}-{}-median-map.png", safe_name(&row.label));
        write_atomically(figures_dir, &name, &bytes)?;
        out.median_maps.push((row.label.clone(), name));
    }
    Ok(out)
}
