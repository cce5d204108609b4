//! Summary statistics for the report: mean, sample standard deviation, 95 % confidence intervals
//! and Welch's unequal-variances t-test, on the Student t distribution of `statrs`.

use statrs::distribution::{ContinuousCDF, StudentsT};

/// Arithmetic mean; `None` for no samples.
pub fn mean(xs: &[f64]) -> Option<f64> {
    (!xs.is_empty()).then(|| xs.iter().sum::<f64>() / xs.len() as f64)
}

/// Sample standard deviation (divisor n − 1); `None` for fewer than two samples.
pub fn sample_std(xs: &[f64]) -> Option<f64> {
    if xs.len() < 2 {
        return None;
    }
    let m = mean(xs)?;
    let ss: f64 = xs.iter().map(|x| (x - m) * (x - m)).sum();
    Some((ss / (xs.len() - 1) as f64).sqrt())
}

/// Student's t with `df` degrees of freedom (statrs), `None` unless `df` is positive.
fn students_t(df: f64) -> Option<StudentsT> {
    StudentsT::new(0.0, 1.0, df).ok()
}

/// Two-sided tail probability P(|T| ≥ |t|) of Student's t with `df` degrees of freedom (NaN
/// unless `df` is positive and `t` a number).
pub fn student_t_two_sided_p(t: f64, df: f64) -> f64 {
    match students_t(df) {
        Some(d) if !t.is_nan() => (2.0 * d.sf(t.abs())).min(1.0),
        _ => f64::NAN,
    }
}

/// The cumulative distribution function of Student's t with `df` (> 0) degrees of freedom.
pub fn student_t_cdf(t: f64, df: f64) -> f64 {
    students_t(df).map_or(f64::NAN, |d| d.cdf(t))
}

/// The `p`-quantile (0 < p < 1) of Student's t with `df` degrees of freedom.
pub fn student_t_quantile(p: f64, df: f64) -> f64 {
    match students_t(df) {
        Some(d) if p > 0.0 && p < 1.0 => d.inverse_cdf(p),
        _ => f64::NAN,
    }
}

/// The 95 % confidence interval of the mean, `mean ± t(0.975, n − 1) · s / √n`; `None` for fewer
/// than two samples.
pub fn confidence_interval_95(xs: &[f64]) -> Option<(f64, f64)> {
    let (m, s) = (mean(xs)?, sample_std(xs)?);
    let half = student_t_quantile(0.975, (xs.len() - 1) as f64) * s / (xs.len() as f64).sqrt();
    Some((m - half, m + half))
}

/// The result of Welch's t-test.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WelchTest {
    pub t: f64,
    /// Welch–Satterthwaite degrees of freedom.
    pub df: f64,
    /// Two-sided p-value.
    pub p: f64,
}

/// Welch's t-test of two samples' means from their summaries (mean, sample standard deviation,
/// size); `None` if a sample has fewer than two values or both have zero variance.
pub fn welch_from_summary(m1: f64, s1: f64, n1: usize, m2: f64, s2: f64, n2: usize) -> Option<WelchTest> {
    if n1 < 2 || n2 < 2 {
        return None;
    }
    let (v1, v2) = (s1 * s1 / n1 as f64, s2 * s2 / n2 as f64);
    if !(v1 + v2).is_finite() || v1 + v2 <= 0.0 {
        return None;
    }
    let t = (m1 - m2) / (v1 + v2).sqrt();
    let df = (v1 + v2).powi(2) / (v1 * v1 / (n1 - 1) as f64 + v2 * v2 / (n2 - 1) as f64);
    Some(WelchTest { t, df, p: student_t_two_sided_p(t, df) })
}

/// Welch's t-test of the means of `a` and `b`.
pub fn welch_t_test(a: &[f64], b: &[f64]) -> Option<WelchTest> {
    welch_from_summary(mean(a)?, sample_std(a)?, a.len(), mean(b)?, sample_std(b)?, b.len())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: f64, b: f64, tol: f64) {
        assert!((a - b).abs() <= tol, "{a} vs {b}");
    }

    #[test]
    fn mean_and_std() {
        let xs = [2.0, 4.0, 4.0, 4.0, 5.0, 5.0, 7.0, 9.0];
        close(mean(&xs).unwrap(), 5.0, 1e-15);
        close(sample_std(&xs).unwrap(), (32.0f64 / 7.0).sqrt(), 1e-15);
        assert_eq!(sample_std(&[1.0]), None);
        assert_eq!(mean(&[]), None);
    }

    #[test]
    fn t_cdf_matches_closed_forms() {
        for t in [-3.0, -0.7, 0.0, 0.4, 1.0, 2.5, 12.0] {
            // df = 1 is the Cauchy distribution; df = 2 has a closed form too.
            close(student_t_cdf(t, 1.0), 0.5 + t.atan() / std::f64::consts::PI, 1e-13);
            close(student_t_cdf(t, 2.0), 0.5 + t / (2.0 * (2.0 + t * t).sqrt()), 1e-13);
        }
    }

    #[test]
    fn t_quantiles_match_tables() {
        for (df, q) in [
            (1.0, 12.706_204_736),
            (2.0, 4.302_652_730),
            (5.0, 2.570_581_836),
            (9.0, 2.262_157_163),
            (10.0, 2.228_138_852),
            (30.0, 2.042_272_456),
        ] {
            close(student_t_quantile(0.975, df), q, 1e-8);
        }
        close(student_t_quantile(0.025, 9.0), -2.262_157_163, 1e-8);
    }

    #[test]
    fn t_cdf_agrees_with_integrating_the_density() {
        let df: f64 = 7.3;
        let ln_gamma = statrs::function::gamma::ln_gamma;
        let c = (ln_gamma(0.5 * (df + 1.0)) - ln_gamma(0.5 * df)).exp() / (df * std::f64::consts::PI).sqrt();
        let pdf = |x: f64| c * (1.0 + x * x / df).powf(-0.5 * (df + 1.0));
        let t = 1.9;
        let n = 20_000;
        let h = t / n as f64;
        let mut s = pdf(0.0) + pdf(t);
        for i in 1..n {
            s += pdf(i as f64 * h) * if i % 2 == 1 { 4.0 } else { 2.0 };
        }
        close(student_t_cdf(t, df), 0.5 + s * h / 3.0, 1e-12);
    }

    #[test]
    fn welch_test_of_a_textbook_example() {
        // Welch (1947)-style example used widely (e.g. the Wikipedia article's first example):
        // t = -2.46, df = 25.0, p = 0.021.
        let a1 = [27.5, 21.0, 19.0, 23.6, 17.0, 17.9, 16.9, 20.1, 21.9, 22.6, 23.1, 19.6, 19.0, 21.7, 21.4];
        let a2 = [27.1, 22.0, 20.8, 23.4, 23.4, 23.5, 25.8, 22.0, 24.8, 20.2, 21.9, 22.1, 22.9, 20.5, 24.4];
        let w = welch_t_test(&a1, &a2).unwrap();
        close(w.t, -2.46, 0.005);
        close(w.df, 25.0, 0.05);
        close(w.p, 0.021, 0.0005);
        // Symmetric, and p = 1 for equal means.
        assert_eq!(welch_t_test(&a2, &a1).unwrap().p, w.p);
        close(welch_t_test(&[1.0, 2.0, 3.0], &[0.0, 2.0, 4.0]).unwrap().p, 1.0, 1e-12);
        assert!(welch_t_test(&[1.0, 1.0], &[1.0, 1.0]).is_none());
        // From summaries: equal-size samples reduce to the pooled t with df = 2(n − 1) when the
        // variances are equal.
        let w = welch_from_summary(10.0, 2.0, 10, 12.0, 2.0, 10).unwrap();
        close(w.df, 18.0, 1e-12);
        close(w.t, -2.0 / (0.8f64).sqrt(), 1e-12);
    }

    #[test]
    fn confidence_interval() {
        let xs = [10.0, 12.0, 14.0];
        let (lo, hi) = confidence_interval_95(&xs).unwrap();
        let half = 4.302_652_730 * 2.0 / 3f64.sqrt();
        close(lo, 12.0 - half, 1e-7);
        close(hi, 12.0 + half, 1e-7);
    }
}
