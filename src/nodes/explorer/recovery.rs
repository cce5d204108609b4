//! Stuck recovery: progress watch, bump marks, the series of stuck attempts that ends in
//! termination `stuck`, and unobservable marks; rules a real robot needs that Holz et al. 2010,
//! sec. 2.2, does not spell out (README, "The explorer").

use super::ExplorerNode;
use crate::geometry::WorldPoint;
use crate::grid::GridGeometry;
use crate::message::Tick;
use std::collections::BTreeMap;

/// Frontier cells within this distance of a goal that was reached (or given up) while still a
/// frontier are not chosen again: their unknown neighbours cannot be observed from there.
pub const UNOBSERVABLE_RADIUS_DEFAULT_M: f64 = 0.25;
/// The robot has made no progress when its estimate stayed within this distance...
pub const STUCK_DISTANCE_M: f64 = 0.05;
/// ... for this long while following a path: it is stuck (wedged against something its map
/// shows thinner or elsewhere than it is, such as furniture legs smeared by pose noise).
pub const STUCK_TIME_S: f64 = 5.0;
/// A stuck robot marks the path ahead of it impassable, as a bumper hit would: a disc of this
/// radius centred this far along the path.
pub const BUMPED_RADIUS_M: f64 = 0.15;
pub const BUMPED_AHEAD_M: f64 = 0.25;
/// Cells marked so are impassable for this long, then tried again.
pub const BUMPED_EXPIRY_S: f64 = 60.0;
/// A stuck event farther than this from the first of the current series of stuck events starts a
/// new series: the robot got somewhere in between.
const STUCK_SERIES_RESET_M: f64 = 1.0;
/// Consecutive stuck events (each after [`STUCK_TIME_S`] without progress, each followed by a
/// replan around the marked cells) within `STUCK_SERIES_RESET_M` and without reaching a goal,
/// after which the explorer gives up with termination `stuck`: 12 attempts are at least a minute
/// of sim time, enough to try every way around a blockage a bumper would find, and the trial
/// ends well before any time cap instead of staying wedged for an hour.
pub const MAX_STUCK_ATTEMPTS_DEFAULT: u32 = 12;

/// The explorer's stuck-recovery state: the progress watch, the bump marks and the stuck series.
pub(super) struct StuckRecovery {
    /// Where and when the robot last made progress along its path.
    progress_anchor: (Tick, WorldPoint),
    /// `bumped_until[i] > tick`: cell `i` is impassable (the path ran through it when the robot
    /// got stuck). Only the marked cells, by flat index (a few hundred at most, against one `u32`
    /// per map cell when it was dense: 20 MB on a 100 m × 115 m map at 5 cm); marks that have
    /// expired are dropped when the next are made.
    bumped_until: BTreeMap<usize, Tick>,
    events: u64,
    /// The current series of stuck events: how many, and where the first was.
    series: (u32, WorldPoint),
}

impl StuckRecovery {
    /// No bump marks, no progress anchor and no series yet.
    pub(super) fn new() -> Self {
        Self {
            progress_anchor: (0, WorldPoint::new(f64::NAN, f64::NAN)),
            bumped_until: BTreeMap::new(),
            events: 0,
            series: (0, WorldPoint::new(f64::NAN, f64::NAN)),
        }
    }

    /// How many times the robot got stuck.
    pub(super) fn events(&self) -> u64 {
        self.events
    }

    /// Stuck events in the current series.
    pub(super) fn attempts(&self) -> u32 {
        self.series.0
    }

    /// A goal was reached: the series ends.
    pub(super) fn goal_reached(&mut self) {
        self.series.0 = 0;
    }

    /// The robot starts on a new path here and now.
    pub(super) fn start_path(&mut self, tick: Tick, position: WorldPoint) {
        self.progress_anchor = (tick, position);
    }

    /// The cells marked impassable at `tick`, in ascending flat order.
    pub(super) fn bumped_cells(&self, tick: Tick) -> impl Iterator<Item = usize> + '_ {
        self.bumped_until.iter().filter(move |&(_, &until)| until > tick).map(|(&flat, _)| flat)
    }

    /// Whether cell `flat` is marked impassable at `tick`.
    pub(super) fn is_bumped(&self, flat: usize, tick: Tick) -> bool {
        self.bumped_until.get(&flat).is_some_and(|&until| until > tick)
    }

    /// Whether any cell is marked impassable at `tick`.
    pub(super) fn any_bumped(&self, tick: Tick) -> bool {
        self.bumped_cells(tick).next().is_some()
    }

    /// Forgets every bump mark.
    pub(super) fn forget_bumps(&mut self) {
        self.bumped_until.clear();
    }

    /// Whether the robot at `position` has made no progress for [`STUCK_TIME_S`]; if so it is a
    /// stuck event, counted in the current series or starting a new one.
    fn no_progress(&mut self, tick: Tick, position: WorldPoint, dt_s: f64) -> bool {
        let (since, anchor) = self.progress_anchor;
        // NaN (no anchor yet) counts as progress.
        let moved_m = position.distance_m(anchor);
        if moved_m.is_nan() || moved_m > STUCK_DISTANCE_M {
            self.progress_anchor = (tick, position);
            return false;
        }
        if ((tick - since) as f64) * dt_s < STUCK_TIME_S {
            return false;
        }
        self.progress_anchor = (tick, position);
        self.events += 1;
        let (count, first) = self.series;
        // NaN (no series yet) starts one.
        self.series = if count > 0 && position.distance_m(first) <= STUCK_SERIES_RESET_M {
            (count + 1, first)
        } else {
            (1, position)
        };
        true
    }

    /// Marks the disc of [`BUMPED_RADIUS_M`] around `ahead`, less the robot's own cell,
    /// impassable for [`BUMPED_EXPIRY_S`].
    fn bump(
        &mut self,
        tick: Tick,
        position: WorldPoint,
        ahead: WorldPoint,
        dt_s: f64,
        geometry: &GridGeometry,
    ) {
        let robot_cell = geometry.cell_of(position);
        // Ticks only go forward: a mark expired now stays expired.
        self.bumped_until.retain(|_, &mut until| until > tick);
        let until = tick + (BUMPED_EXPIRY_S / dt_s).ceil() as Tick;
        let r = (BUMPED_RADIUS_M / geometry.resolution_m).ceil() as i32;
        let c = geometry.cell_of(ahead);
        for dy in -r..=r {
            for dx in -r..=r {
                let cell = c.offset(dx, dy);
                if cell == robot_cell || geometry.center_of(cell).distance_m(ahead) > BUMPED_RADIUS_M {
                    continue;
                }
                if let Some(i) = geometry.flat_index(cell) {
                    self.bumped_until.insert(i, until);
                }
            }
        }
    }
}

impl ExplorerNode {
    /// Whether the robot has made no progress for [`STUCK_TIME_S`]; if so, marks the path ahead
    /// of it impassable for [`BUMPED_EXPIRY_S`] so that the replan goes around.
    pub(super) fn check_stuck(&mut self, tick: Tick, position: WorldPoint) -> bool {
        if !self.stuck.no_progress(tick, position, self.dt_s) {
            return false;
        }
        let geometry = *self.replica.grid().geometry();
        let ahead = self
            .path_cells
            .iter()
            .map(|&c| geometry.center_of(geometry.cell_at(c)))
            .find(|p| p.distance_m(position) >= BUMPED_AHEAD_M);
        let ahead = match (ahead, self.path_cells.last()) {
            (Some(ahead), _) => ahead,
            // The goal lies closer than that and the robot cannot get there: whatever hides its
            // unknown neighbours is in the way. Give it up as unobservable, and mark the spot.
            (None, Some(&goal_flat)) => {
                self.mark_unobservable_around(goal_flat);
                geometry.center_of(geometry.cell_at(goal_flat))
            }
            (None, None) => return true,
        };
        self.stuck.bump(tick, position, ahead, self.dt_s, &geometry);
        true
    }

    /// Marks the cells within [`ExplorerConfig::unobservable_radius_m`] of `flat` unobservable.
    ///
    /// [`ExplorerConfig::unobservable_radius_m`]: super::ExplorerConfig::unobservable_radius_m
    pub(super) fn mark_unobservable_around(&mut self, flat: usize) {
        let geometry = *self.replica.grid().geometry();
        let r = (self.config.unobservable_radius_m / geometry.resolution_m).ceil() as i32;
        let c = geometry.cell_at(flat);
        self.unobservable_centres.push(c);
        for dy in -r..=r {
            for dx in -r..=r {
                if dx * dx + dy * dy <= r * r
                    && let Some(i) = geometry.flat_index(c.offset(dx, dy))
                    && !self.unobservable[i]
                {
                    self.unobservable[i] = true;
                    self.unobservable_cells += 1;
                }
            }
        }
    }
}
