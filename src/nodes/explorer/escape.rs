//! Passable space beyond traversable space: the escape region grown from a robot that stands
//! outside it, passable filling, and the fallbacks tried before concluding `no_frontier`; rules a
//! real robot needs that Holz et al. 2010, sec. 2.2, does not spell out (README, "The explorer").

use super::ExplorerNode;
use crate::message::Tick;

/// Bound on the escape region grown from a robot that stands outside traversable space
/// (about 25 m² at 5 cm cells).
const ESCAPE_MAX_CELLS: usize = 10_000;

impl ExplorerNode {
    /// Fills the passable cells and finds the frontiers the robot reaches through them: through
    /// traversable space (and an escape region, see [`Self::fill_passable`]) first; if that
    /// reaches none, through the fallbacks below before the caller concludes `no_frontier`.
    pub(super) fn reach_frontiers_or_escape(&mut self, robot_flat: usize, tick: Tick) {
        self.fill_passable(robot_flat, tick);
        self.reach_frontiers(robot_flat);
        if self.frontiers.is_empty() {
            // The robot may stand in a pocket of traversable space cut off by clutter (or the
            // escape region may have led only into one). Before concluding that nothing is left,
            // let it pass through every known-free cell around it where its footprint fits,
            // still avoiding the cells it bumped into.
            self.grow_escape_region(robot_flat, self.footprint_fit_m(), false, tick);
            self.reach_frontiers(robot_flat);
        }
        let behind_bump_marks = self.frontiers.is_empty() && self.stuck.any_bumped(tick);
        let squeezing = !self.traversability.is_traversable(robot_flat);
        if behind_bump_marks
            && squeezing
            && self.stuck.attempts() >= self.config.max_stuck_attempts.div_ceil(2)
        {
            // Half the attempts spent in a passage the map shows barely wide enough (the robot
            // stands closer than d_max to what is mapped), and only through where it bumped
            // would it reach a frontier: the passage is narrower in the world than in the map
            // (furniture legs the map shows a cell farther apart than they are). Give the goal
            // up as unobservable and keep the marks; with nothing else left this is
            // `no_frontier`. A robot blocked in open space, where the map shows nothing that
            // could be a cell off, is wedged by what the map misses: that goes on to `Stuck`.
            if let Some(goal) = &self.goal {
                let flat = goal.flat;
                self.mark_unobservable_around(flat);
            }
        } else if behind_bump_marks {
            // The robot's own bump marks may box it in (also after a goal was reached since
            // they were set): forget them before concluding that nothing is left (if it is
            // still wedged, the stuck series goes on to `Stuck`).
            self.stuck.forget_bumps();
            self.fill_passable(robot_flat, tick);
            self.reach_frontiers(robot_flat);
            if self.frontiers.is_empty() {
                self.grow_escape_region(robot_flat, self.footprint_fit_m(), false, tick);
                self.reach_frontiers(robot_flat);
            }
        }
        if self.frontiers.is_empty() {
            // Last, gaps where the footprint fits only at the map's resolution (the nearest
            // obstacle cell's centre exactly a radius away): the robot may well pass them.
            self.grow_escape_region(robot_flat, self.config.footprint_radius_m, false, tick);
            self.reach_frontiers(robot_flat);
        }
    }

    /// Traversable cells, plus, when the robot itself stands on a cell that is not traversable
    /// (closer than d_max to an obstacle), an escape region: known-free cells where its footprint
    /// fits, grown breadth-first from the robot until it meets traversable space (at most
    /// [`ESCAPE_MAX_CELLS`] cells).
    ///
    /// Only the cells that differ from the last fill are written: those whose traversability
    /// changed and those the last fill's bump marks and escape region set (`passable_overlay`),
    /// so a plan does not copy the whole map (issue 16).
    fn fill_passable(&mut self, robot_flat: usize, tick: Tick) {
        if std::mem::take(&mut self.passable_whole) {
            self.passable.copy_from(self.traversability.traversable());
            self.connected_stale = true;
        } else {
            for i in 0..self.traversable_changes.len() {
                let flat = self.traversable_changes[i] as usize;
                self.set_passable(flat, self.traversability.is_traversable(flat));
            }
        }
        let mut overlay = std::mem::take(&mut self.passable_overlay);
        for &flat in &overlay {
            self.set_passable(flat as usize, self.traversability.is_traversable(flat as usize));
        }
        overlay.clear();
        self.passable_overlay = overlay;
        debug_assert!(
            self.passable == *self.traversability.traversable(),
            "passable cells out of step with traversability"
        );
        let bumped: Vec<usize> = self.stuck.bumped_cells(tick).collect();
        for flat in bumped {
            self.set_passable(flat, false);
            self.passable_overlay.push(flat as u32);
        }
        if self.passable.get(robot_flat) {
            return;
        }
        // First where the footprint fits; if that region never meets traversable space, any
        // known-free cell (the robot got here, so it can get back).
        for min_clearance_m in [self.footprint_fit_m(), 0.0] {
            if self.grow_escape_region(robot_flat, min_clearance_m, true, tick) {
                return;
            }
        }
    }

    /// Writes one passable cell, noting it for the reachable set's update if it changed.
    fn set_passable(&mut self, flat: usize, passable: bool) {
        if self.passable.get(flat) != passable {
            self.passable.set(flat, passable);
            self.passable_changed.push(flat as u32);
        }
    }

    /// The clearance of a cell (between cell centres) at which the footprint surely fits: its
    /// radius plus half a cell's diagonal, since the nearest obstacle cell's edge may lie that
    /// much closer than its centre.
    fn footprint_fit_m(&self) -> f64 {
        let resolution_m = self.replica.grid().geometry().resolution_m;
        self.config.footprint_radius_m + resolution_m * std::f64::consts::FRAC_1_SQRT_2
    }

    /// Grows the escape region; true if it reached a traversable cell. With `stop_at_traversable`
    /// false it grows on to [`ESCAPE_MAX_CELLS`] cells.
    fn grow_escape_region(
        &mut self,
        robot_flat: usize,
        min_clearance_m: f64,
        stop_at_traversable: bool,
        tick: Tick,
    ) -> bool {
        let probe = (min_clearance_m > 0.0)
            .then(|| self.traversability.clearance_probe(self.replica.grid(), min_clearance_m));
        let geometry = *self.replica.grid().geometry();
        let p_free = self.config.traversability.p_free;
        // A fresh revision empties the marks of the last region (one bit per cell, not a new
        // grid-sized array per call).
        self.escape_revision = self.escape_revision.wrapping_add(1);
        let revision = self.escape_revision;
        self.escape_visited.mark(robot_flat, revision);
        self.set_passable(robot_flat, true);
        self.passable_overlay.push(robot_flat as u32);
        let mut queue = std::collections::VecDeque::from([robot_flat]);
        let mut grown = 1;
        while let Some(i) = queue.pop_front() {
            if stop_at_traversable && self.traversability.is_traversable(i) {
                return true;
            }
            if grown >= ESCAPE_MAX_CELLS {
                return false;
            }
            let c = geometry.cell_at(i);
            for (dx, dy) in crate::grid::NEIGHBOURS_8 {
                let Some(n) = geometry.flat_index(c.offset(dx, dy)) else { continue };
                let counts = self.replica.grid().get(n);
                if !self.escape_visited.is_marked(n, revision)
                    && !self.stuck.is_bumped(n, tick)
                    && !counts.is_unknown()
                    && counts.probability() <= p_free
                    && probe.as_ref().is_none_or(|probe| self.traversability.has_clearance(probe, n))
                {
                    self.escape_visited.mark(n, revision);
                    self.set_passable(n, true);
                    self.passable_overlay.push(n as u32);
                    grown += 1;
                    queue.push_back(n);
                }
            }
        }
        false
    }
}
