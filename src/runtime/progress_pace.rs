//! [`ProgressPace`]: which of a running trial's statuses (one per tick) are worth showing: on a
//! terminal a line redrawn in place at most every [`REDRAW_PERIOD`], in a log one line per
//! [`LOG_PERIOD_SIM_S`] of simulated time; the trial's last status always.

use crate::message::{TrialState, TrialStatus};
use std::time::{Duration, Instant};

/// Least wall time between two redraws of the progress line on a terminal.
pub const REDRAW_PERIOD: Duration = Duration::from_millis(100);
/// Least simulated time between two logged progress lines.
pub const LOG_PERIOD_SIM_S: f64 = 60.0;

/// How to show a status that [`ProgressPace::show`] picked.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ShowProgress {
    /// Redraw the line in place (`\r`); `last`: the trial's last status, end the line after it.
    Redraw { last: bool },
    /// Write it as a line of its own.
    Log,
}

/// Picks the statuses of a running trial to show.
#[derive(Debug, Clone)]
pub struct ProgressPace {
    interactive: bool,
    last_redraw: Instant,
    last_logged_sim_s: f64,
}

impl ProgressPace {
    /// `interactive`: the progress goes to a terminal (redrawn in place), else to a log.
    pub fn new(interactive: bool) -> Self {
        Self { interactive, last_redraw: Instant::now(), last_logged_sim_s: 0.0 }
    }

    /// Whether and how to show `status`, the trial's latest.
    pub fn show(&mut self, status: &TrialStatus) -> Option<ShowProgress> {
        let last = status.state != TrialState::Running;
        if self.interactive {
            if last || self.last_redraw.elapsed() >= REDRAW_PERIOD {
                self.last_redraw = Instant::now();
                return Some(ShowProgress::Redraw { last });
            }
        } else if last || status.sim_time_s - self.last_logged_sim_s >= LOG_PERIOD_SIM_S {
            self.last_logged_sim_s = status.sim_time_s;
            return Some(ShowProgress::Log);
        }
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::message::Termination;

    fn status(sim_time_s: f64, state: TrialState) -> TrialStatus {
        TrialStatus {
            tick: 0,
            sim_time_s,
            path_length_m: 0.0,
            goals: 0,
            coverage: 0.0,
            registration_failures: 0,
            state,
        }
    }

    #[test]
    fn a_log_gets_a_line_per_period_of_sim_time_and_the_last_status() {
        let mut pace = ProgressPace::new(false);
        let shown: Vec<f64> = [0.0, 30.0, 60.0, 90.0, 119.9, 120.0, 130.0]
            .into_iter()
            .filter(|&t| pace.show(&status(t, TrialState::Running)).is_some())
            .collect();
        assert_eq!(shown, [60.0, 120.0]);
        let end = status(131.0, TrialState::Finished(Termination::NoFrontier));
        assert_eq!(pace.show(&end), Some(ShowProgress::Log));
    }

    #[test]
    fn a_terminal_gets_the_last_status_redrawn_and_the_line_ended() {
        let mut pace = ProgressPace::new(true);
        let end = status(2.0, TrialState::Finished(Termination::TimeCap));
        assert_eq!(pace.show(&end), Some(ShowProgress::Redraw { last: true }));
    }
}
