//! The one rule for the percentiles the project reports (step and plan durations, registration
//! and optimisation times, message latencies): nearest rank.

/// The nearest-rank `p`-percentile (0 < p ≤ 1) of `sorted` (ascending, not empty): the smallest
/// value with at least a fraction `p` of all values at or below it.
pub fn nearest_rank(sorted: &[f64], p: f64) -> f64 {
    let n = sorted.len();
    sorted[((p * n as f64).ceil() as usize).clamp(1, n) - 1]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nearest_rank_by_hand() {
        let v: Vec<f64> = (1..=10).map(f64::from).collect();
        // 5 of 10 values are ≤ 5: the median; 99 % needs all 10; 10 % needs one.
        assert_eq!((nearest_rank(&v, 0.5), nearest_rank(&v, 0.99), nearest_rank(&v, 0.1)), (5.0, 10.0, 1.0));
        assert_eq!(nearest_rank(&v, 0.51), 6.0);
        assert_eq!(nearest_rank(&[7.0], 0.5), 7.0);
        // Three values: the median is the middle one, the 99th percentile the largest.
        assert_eq!((nearest_rank(&[1.0, 2.0, 9.0], 0.5), nearest_rank(&[1.0, 2.0, 9.0], 0.99)), (2.0, 9.0));
    }
}
