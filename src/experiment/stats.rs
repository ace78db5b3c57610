//! Descriptive statistics of a sample: mean, sample standard deviation, median, extremes, and the
//! two-sided 95 % confidence interval of the mean from Student's t (statrs) with n − 1 degrees of freedom.

use serde::{Deserialize, Serialize};
use statrs::distribution::{ContinuousCDF, StudentsT};

/// Confidence level of every interval in the report.
pub const CONFIDENCE: f64 = 0.95;

/// Summary of one sample. `sd` and `ci95` need at least two values.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Descriptive {
    pub n: usize,
    pub mean: Option<f64>,
    /// Sample standard deviation (divisor n − 1).
    pub sd: Option<f64>,
    pub median: Option<f64>,
    pub min: Option<f64>,
    pub max: Option<f64>,
    /// `[low, high]`: mean ± t(0.975, n − 1) · sd / √n.
    pub ci95: Option<[f64; 2]>,
}

impl Descriptive {
    /// Summarises `values` (taken in the given order, so that equal inputs give bit-equal sums).
    pub fn of(values: &[f64]) -> Self {
        let n = values.len();
        if n == 0 {
            return Self {
                n,
                mean: None,
                sd: None,
                median: None,
                min: None,
                max: None,
                ci95: None,
            };
        }
        let mean = values.iter().sum::<f64>() / n as f64;
        let mut sorted = values.to_vec();
        sorted.sort_by(f64::total_cmp);
        let median = if n % 2 == 1 {
            sorted[n / 2]
        } else {
            (sorted[n / 2 - 1] + sorted[n / 2]) / 2.0
        };
        let (sd, ci95) = if n >= 2 {
            let var = values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1) as f64;
            let sd = var.sqrt();
            let half = t_quantile(0.5 + CONFIDENCE / 2.0, (n - 1) as f64) * sd / (n as f64).sqrt();
            (Some(sd), Some([mean - half, mean + half]))
        } else {
            (None, None)
        };
        Self {
            n,
            mean: Some(mean),
            sd,
            median: Some(median),
            min: Some(sorted[0]),
            max: Some(sorted[n - 1]),
            ci95,
        }
    }
}

/// The `p`-quantile of Student's t with `df` degrees of freedom.
pub fn t_quantile(p: f64, df: f64) -> f64 {
    StudentsT::new(0.0, 1.0, df)
        .expect("Student's t with df > 0")
        .inverse_cdf(p)
}

/// Percent change of `value` against `baseline`: 100 · (value − baseline) / baseline; `None` when the
/// baseline is 0 (the change is undefined, as for collisions against a sequential model).
pub fn percent_change(value: f64, baseline: f64) -> Option<f64> {
    (baseline != 0.0).then(|| 100.0 * (value - baseline) / baseline)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn empty_and_single_samples_have_no_spread() {
        let none = Descriptive::of(&[]);
        assert_eq!((none.n, none.mean, none.ci95), (0, None, None));
        let one = Descriptive::of(&[4.0]);
        assert_eq!(
            (one.mean, one.median, one.sd, one.ci95),
            (Some(4.0), Some(4.0), None, None)
        );
    }

    #[test]
    fn percent_change_against_zero_is_undefined() {
        assert_eq!(percent_change(1.0, 0.0), None);
        assert_eq!(percent_change(59.0, 100.0), Some(-41.0));
    }
}
