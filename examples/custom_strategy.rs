//! A strategy of one's own, plugged into a trial through the library: the frontier cell farthest
//! from the start among the reachable ones within 1.5 times the closest one's path cost (a
//! "sweep outwards" rule of thumb), against the paper's closest frontier (Holz et al. 2010,
//! Fig. 3), on the cave (at most 600 s of sim time each).
//!
//! `cargo run --release --example custom_strategy [-- WORLD]`

use explore::config::{TrialConfig, TrialFile};
use explore::geometry::WorldPoint;
use explore::message::GoalReason;
use explore::runtime::{TickMessages, TrialSetup, run_trial, run_trial_with_strategy};
use explore::strategy::{ExplorationView, GoalChoice, Strategy, StrategyKind, closest_of};
use explore::world::{FreeRule, resolve_world};
use rand_chacha::ChaCha8Rng;
use std::sync::Arc;

/// How much longer than the closest frontier's path a farther frontier's may be.
const DETOUR_FACTOR: f32 = 1.5;

/// Among the frontier cells at most [`DETOUR_FACTOR`] times as far (by path) as the closest,
/// the one farthest from the start; ties to the lowest flat index, so the trial stays
/// deterministic.
struct SweepOutwards {
    start: WorldPoint,
}

impl Strategy for SweepOutwards {
    /// The kind this strategy reports as (the summary names the configured strategy).
    fn kind(&self) -> StrategyKind {
        StrategyKind::Closest
    }

    fn select_goal(
        &mut self,
        view: &ExplorationView<'_>,
        reason: GoalReason,
        _rng: &mut ChaCha8Rng,
    ) -> Option<GoalChoice> {
        let closest = closest_of(view, view.frontiers.iter().copied())?;
        let limit = view.reachability.cost_cells(closest as usize) * DETOUR_FACTOR;
        let g = view.grid.geometry();
        let from_start = |flat: u32| {
            let p = g.center_of(g.cell_at(flat as usize));
            (p.x_m - self.start.x_m).hypot(p.y_m - self.start.y_m)
        };
        let best = view
            .frontiers
            .iter()
            .copied()
            .filter(|&f| view.reachability.cost_cells(f as usize) <= limit)
            .max_by(|&a, &b| from_start(a).total_cmp(&from_start(b)).then(b.cmp(&a)))
            .unwrap_or(closest);
        Some(GoalChoice::frontier(best, reason))
    }
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let world = std::env::args().nth(1).unwrap_or_else(|| "cave".into());
    let mut file = TrialFile::default();
    file.trial.sim_time_cap_s = Some(600.0);
    file.localization.mode = Some("truth".into());
    let config = TrialConfig::resolve(&file)?;
    let spec = resolve_world(&world, FreeRule::MapServer)?;
    let start = spec.start.ok_or("the world has no start pose")?;
    let setup = TrialSetup::new(Arc::new(spec.world), start, &config)?;

    let closest = run_trial(&config, &setup, |_| {});
    let sweep = SweepOutwards { start: start.position() };
    let mut unobserved = |_: &TickMessages<'_>| {};
    let custom = run_trial_with_strategy(&config, &setup, Box::new(sweep), &mut unobserved);
    for (name, r) in [("closest frontier", &closest), ("sweep outwards", &custom)] {
        let s = &r.summary;
        println!(
            "{name:>16}: coverage {:.3} after {:.0} s, path {:.2} m, {} goals, {}",
            s.coverage, s.sim_time_s, s.path_length_m, s.goals, s.termination
        );
    }
    Ok(())
}
