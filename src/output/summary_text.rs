//! A trial as `explore run` prints it: [`start_line`] before it runs, [`status_line`] while it
//! runs, and [`summary_lines`] (its summary, one figure per line, the name padded to one column)
//! after.

use crate::config::TrialConfig;
use crate::message::TrialStatus;
use crate::nodes::LocalizationMode;
use crate::runtime::{TrialSetup, TrialSummary};

/// What is about to run: world, strategy, localization, seed, start pose and the cells to cover.
pub fn start_line(config: &TrialConfig, setup: &TrialSetup) -> String {
    format!(
        "exploring {} with {} and {} localization (seed {}) from ({:.2}, {:.2}, {:.0}°); {} reachable free cells to cover",
        config.world,
        config.strategy,
        config.localization.mode,
        config.seed,
        setup.start.x_m,
        setup.start.y_m,
        setup.start.theta_rad.to_degrees(),
        setup.coverage_reference.cell_count()
    )
}

/// The trial's progress after a tick, in fixed-width columns.
pub fn status_line(s: &TrialStatus) -> String {
    format!(
        "tick {:>6}  sim {:>7.1} s  path {:>7.2} m  goals {:>4}  coverage {:>5.3}  failed registrations {}",
        s.tick, s.sim_time_s, s.path_length_m, s.goals, s.coverage, s.registration_failures
    )
}

/// The summary's figures as text lines (`name   value`), in the order `explore run` prints them:
/// the trial, its result, the SLAM figures when it ran SLAM, the relative errors, the map's
/// consistency, the times and the trajectory's sha.
pub fn summary_lines(s: &TrialSummary) -> Vec<String> {
    let mut lines = vec![
        format!("world            {}", s.world),
        format!("strategy         {}", s.strategy),
        format!("localization     {}", s.localization),
        format!("seed             {}", s.seed),
        format!("termination      {}", s.termination.as_str()),
        format!("path length      {:.2} m", s.path_length_m),
        format!("coverage         {:.4}", s.coverage),
        format!("goals            {}", s.goals),
    ];
    if s.localization == LocalizationMode::Slam {
        lines.push(format!(
            "trajectory error RMSE {:.3} m (max {:.3} m), {:.2}°",
            s.ate_rmse_m, s.ate_max_m, s.ate_rmse_deg
        ));
        lines.push(format!(
            "registrations    {} failed of {}; {:.3} ms median, {:.3} ms p99 per registration; {} map points",
            s.registration_failures,
            s.ticks,
            s.registration_time_ms.median_ms,
            s.registration_time_ms.p99_ms,
            s.map_points
        ));
        lines.push(format!(
            "dead reckoning   {:.2} m at most without a registered scan",
            s.longest_dead_reckoning_m
        ));
        if let Some(f) = s.first_registration.filter(|f| f.tick > 0) {
            lines.push(format!(
                "map anchored     at tick {} after {:.2} m and {:.0}° by odometry: a heading error of about \
                 {:.2}° (1 σ) that no later scan can correct",
                f.tick, f.travelled_m, f.turned_deg, f.heading_sigma_deg
            ));
        }
        let h = &s.heading_reference;
        lines.push(match h.reference_deg {
            Some(deg) => format!(
                "heading ref      walls at {deg:.2}° modulo 90°, in {} registrations",
                h.registrations_with_prior
            ),
            None => {
                "heading ref      none (the first scans' walls did not agree modulo 90°, or it is off)".into()
            }
        });
    }
    for r in &s.rpe {
        lines.push(format!(
            "relative error   {:.3} m ({:.2} %), {:.2}° RMSE over {} m windows ({} pairs)",
            r.translation_rmse_m, r.translation_rmse_pct, r.rotation_rmse_deg, r.window_m, r.pairs
        ));
    }
    lines.push(match s.map_inconsistent_fraction {
        Some(f) => format!(
            "map consistency  {f:.4} of {} obstacle cells off the true obstacles",
            s.map_occupied_cells
        ),
        None => "map consistency  no obstacle cells".into(),
    });
    lines.push(format!("sim time         {:.1} s", s.sim_time_s));
    lines.push(format!(
        "wall time        {:.3} s ({:.0}x real time)",
        s.wall_time_s,
        s.sim_time_s / s.wall_time_s.max(1e-9)
    ));
    lines.push(format!("trajectory sha   {}", s.trajectory_sha256));
    lines
}
