//! [`SimPace`]: holds a trial's sim clock to a multiple of the wall clock, for a person watching.

use std::time::{Duration, Instant};

/// Paces a trial for someone watching it: sim time runs `factor` times as fast as the wall clock
/// (1 = real time). It only waits, between ticks, so the trial's result is the same as unpaced;
/// a trial slower than the pace just runs as fast as it can.
#[derive(Debug, Clone)]
pub struct SimPace {
    start: Instant,
    factor: f64,
}

/// Why a pace factor was refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("a pace must be a positive number (1 = real time, 10 = ten times faster), got {0}")]
pub struct InvalidPace(pub f64);

impl SimPace {
    /// A pace of `factor` sim seconds per wall second, starting now.
    pub fn new(factor: f64) -> Result<Self, InvalidPace> {
        if !(factor.is_finite() && factor > 0.0) {
            return Err(InvalidPace(factor));
        }
        Ok(Self { start: Instant::now(), factor })
    }

    /// How long to wait now so that `sim_time_s` is not reached before its paced wall time.
    pub fn wait_for(&self, sim_time_s: f64) -> Duration {
        let due = Duration::try_from_secs_f64(sim_time_s.max(0.0) / self.factor).unwrap_or(Duration::MAX);
        due.saturating_sub(self.start.elapsed())
    }

    /// Sleeps until `sim_time_s` is due.
    pub fn hold(&self, sim_time_s: f64) {
        let wait = self.wait_for(sim_time_s);
        if !wait.is_zero() {
            std::thread::sleep(wait);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nonsense_factors_are_refused() {
        for bad in [0.0, -1.0, f64::NAN, f64::INFINITY] {
            assert!(SimPace::new(bad).is_err(), "{bad}");
        }
        assert!(SimPace::new(0.5).is_ok());
    }

    #[test]
    fn sim_time_is_held_to_the_wall_clock() {
        let pace = SimPace::new(100.0).expect("pace");
        assert!(pace.wait_for(0.0).is_zero());
        // 1 s of sim time at 100x is due 10 ms after the start: never earlier.
        pace.hold(1.0);
        assert!(pace.start.elapsed() >= Duration::from_millis(10));
        assert!(pace.wait_for(1.0).is_zero(), "already due");
        assert!(pace.wait_for(1e300) > Duration::from_secs(1), "far in the future, no overflow");
    }
}
