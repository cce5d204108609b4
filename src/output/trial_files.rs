//! [`write_trial_outputs`]: a trial's files, each written atomically: `summary.json`, `trajectory.csv`, the
//! TUM trajectories ([`tum_trajectory`]), `goals.csv`, `map.png`, the map_server map and, for
//! `closest-rr-seg`, `segments.png`.

use super::map_file::{map_pgm, map_yaml};
use super::map_image::render_map;
use crate::runtime::TrialResult;
use crate::segmentation::render_segments_png;
use crate::strategy::{StrategyKind, segment_known_space};
use std::fmt::Write as _;
use std::fs;
use std::io::Write;
use std::path::{Path, PathBuf};

#[derive(Debug, thiserror::Error)]
pub enum OutputError {
    #[error("cannot write {path}: {source}")]
    Io { path: PathBuf, source: std::io::Error },
    #[error("cannot encode {path}: {message}")]
    Encode { path: PathBuf, message: String },
}

/// The final map's map_server description (loads with `explore run --world DIR/map.yaml`).
pub const MAP_YAML_FILE: &str = "map.yaml";
/// The final map's image, named by [`MAP_YAML_FILE`].
pub const MAP_PGM_FILE: &str = "map.pgm";

/// Writes `bytes` to `dir/name` through a temporary file and a rename.
pub(crate) fn write_atomically(dir: &Path, name: &str, bytes: &[u8]) -> Result<PathBuf, OutputError> {
    let path = dir.join(name);
    let tmp = dir.join(format!(".{name}.tmp"));
    let io = |source| OutputError::Io { path: path.clone(), source };
    let mut f = fs::File::create(&tmp).map_err(io)?;
    f.write_all(bytes).map_err(io)?;
    f.sync_all().map_err(io)?;
    fs::rename(&tmp, &path).map_err(io)?;
    Ok(path)
}

/// Writes all of a trial's files into `dir` (created if missing); returns their paths.
pub fn write_trial_outputs(dir: &Path, result: &TrialResult) -> Result<Vec<PathBuf>, OutputError> {
    fs::create_dir_all(dir).map_err(|source| OutputError::Io { path: dir.to_path_buf(), source })?;
    let mut written = Vec::new();

    let json = serde_json::to_string_pretty(&result.summary)
        .map_err(|e| OutputError::Encode { path: dir.join("summary.json"), message: e.to_string() })?;
    written.push(write_atomically(dir, "summary.json", format!("{json}\n").as_bytes())?);

    let mut csv = String::from("tick,true_x_m,true_y_m,true_theta_rad,est_x_m,est_y_m,est_theta_rad\n");
    for r in &result.trajectory {
        let (t, e) = (r.true_pose_in_world, r.pose_in_map);
        let _ = writeln!(
            csv,
            "{},{},{},{},{},{},{}",
            r.tick, t.x_m, t.y_m, t.theta_rad, e.x_m, e.y_m, e.theta_rad
        );
    }
    written.push(write_atomically(dir, "trajectory.csv", csv.as_bytes())?);

    let dt_s = result.summary.config.dt_s;
    let estimate = tum_trajectory(result.trajectory.iter().map(|r| (r.tick, r.pose_in_map)), dt_s);
    written.push(write_atomically(dir, "trajectory_tum.txt", estimate.as_bytes())?);
    let truth = tum_trajectory(result.trajectory.iter().map(|r| (r.tick, r.true_pose_in_world)), dt_s);
    written.push(write_atomically(dir, "groundtruth_tum.txt", truth.as_bytes())?);
    if !result.optimized_trajectory.is_empty() {
        let optimized = tum_trajectory(result.optimized_trajectory.iter().copied(), dt_s);
        written.push(write_atomically(dir, "trajectory_optimized_tum.txt", optimized.as_bytes())?);
    }

    let mut goals = String::from("tick,revision,cell_x,cell_y,x_m,y_m,path_cost_m,reason\n");
    for g in &result.goals {
        let _ = writeln!(
            goals,
            "{},{},{},{},{},{},{},{}",
            g.tick,
            g.revision,
            g.goal_cell.x,
            g.goal_cell.y,
            g.goal_in_map.x_m,
            g.goal_in_map.y_m,
            g.path_cost_m,
            g.reason.as_str()
        );
    }
    written.push(write_atomically(dir, "goals.csv", goals.as_bytes())?);

    let image = render_map(&result.final_map, &result.trajectory, &result.goals);
    let png_path = dir.join("map.png");
    let png =
        image.encode_png().map_err(|e| OutputError::Encode { path: png_path, message: e.to_string() })?;
    written.push(write_atomically(dir, "map.png", &png)?);

    let p_free = result.summary.config.explorer.traversability.p_free;
    written.push(write_atomically(dir, MAP_PGM_FILE, &map_pgm(&result.final_map, p_free))?);
    written.push(write_atomically(dir, MAP_YAML_FILE, map_yaml(&result.final_map, MAP_PGM_FILE).as_bytes())?);

    let strategy = &result.summary.config.explorer.strategy;
    if strategy.kind == StrategyKind::ClosestRrSeg {
        let mut free = Vec::new();
        if let Some((seg, _, _)) =
            segment_known_space(&result.final_map, p_free, &strategy.segmentation, &mut free)
        {
            let path = dir.join("segments.png");
            let png = render_segments_png(&seg)
                .map_err(|e| OutputError::Encode { path, message: e.to_string() })?;
            written.push(write_atomically(dir, "segments.png", &png)?);
        }
    }
    Ok(written)
}

/// A trajectory in the TUM RGB-D format, one `t x y z qx qy qz qw` line per pose: `t` the sim
/// time in seconds, the planar pose as z = 0 and a rotation about z.
pub fn tum_trajectory(poses: impl Iterator<Item = (u64, crate::geometry::Pose2)>, dt_s: f64) -> String {
    let mut out = String::from("# t x y z qx qy qz qw\n");
    for (tick, p) in poses {
        let half = 0.5 * p.theta_rad;
        let _ = writeln!(
            out,
            "{:.3} {:.6} {:.6} 0 0 0 {:.9} {:.9}",
            tick as f64 * dt_s,
            p.x_m,
            p.y_m,
            half.sin(),
            half.cos()
        );
    }
    out
}
