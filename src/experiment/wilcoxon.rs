//! The paired Wilcoxon signed-rank test, two-sided, as R's `wilcox.test(x, y, paired = TRUE)` does it:
//! exact null distribution for n < 50 without ties or zeros, else the normal approximation with tie and
//! continuity correction. No well-kept Rust crate offers it (statrs has the distributions only).

use serde::{Deserialize, Serialize};
use statrs::distribution::{ContinuousCDF, Normal};

/// Below this many non-zero differences (and with no ties or zeros) the p-value is exact (R's rule).
pub const EXACT_BELOW_N: usize = 50;

/// Differences closer than this are the same value (trial times are sums of sim ticks; their
/// differences carry floating-point noise that must not break a tie).
const TIE_RESOLUTION: f64 = 1e-9;

/// How the p-value was computed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum WilcoxonMethod {
    /// From the exact distribution of V over all 2ⁿ sign patterns.
    Exact,
    /// Normal approximation, variance corrected for ties, with a 0.5 continuity correction.
    NormalApprox,
}

/// Result of the test on the differences x − y.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SignedRankTest {
    /// Pairs given.
    pub n_pairs: usize,
    /// Zero differences, dropped before ranking (Wilcoxon's method).
    pub zeros: usize,
    /// Non-zero differences ranked.
    pub n: usize,
    /// Whether some absolute differences tie (mid-ranks were used).
    pub ties: bool,
    /// V: the sum of the ranks of the positive differences (R's statistic).
    pub v: f64,
    /// Two-sided p-value.
    pub p_value: f64,
    pub method: WilcoxonMethod,
    /// The standardised statistic of the normal approximation (with continuity correction).
    pub z: Option<f64>,
}

/// Two-sided paired signed-rank test of x against y (differences x − y), or `None` when every pair is
/// equal (the test has nothing to rank). Panics if the lengths differ (a caller bug).
pub fn signed_rank_paired(x: &[f64], y: &[f64]) -> Option<SignedRankTest> {
    assert_eq!(x.len(), y.len(), "paired samples of equal length");
    let diffs: Vec<f64> = x.iter().zip(y).map(|(a, b)| a - b).collect();
    signed_rank(&diffs)
}

/// Two-sided signed-rank test that the differences are symmetric about 0.
pub fn signed_rank(differences: &[f64]) -> Option<SignedRankTest> {
    let rounded: Vec<f64> = differences
        .iter()
        .map(|d| (d / TIE_RESOLUTION).round() * TIE_RESOLUTION)
        .collect();
    let nonzero: Vec<f64> = rounded.iter().copied().filter(|d| *d != 0.0).collect();
    let n = nonzero.len();
    let zeros = differences.len() - n;
    if n == 0 {
        return None;
    }
    let (ranks, tie_sizes) = mid_ranks(&nonzero);
    // `0.0 +` turns the empty sum's −0 into 0.
    let v: f64 = 0.0
        + nonzero
            .iter()
            .zip(&ranks)
            .filter(|(d, _)| **d > 0.0)
            .map(|(_, r)| r)
            .sum::<f64>();
    let ties = tie_sizes.iter().any(|t| *t > 1);
    let nf = n as f64;
    let (p_value, method, z) = if n < EXACT_BELOW_N && !ties && zeros == 0 {
        (
            exact_two_sided(n, v.round() as usize),
            WilcoxonMethod::Exact,
            None,
        )
    } else {
        let tie_term: f64 = tie_sizes
            .iter()
            .map(|&t| (t as f64).powi(3) - t as f64)
            .sum();
        let var = nf * (nf + 1.0) * (2.0 * nf + 1.0) / 24.0 - tie_term / 48.0;
        let centred = v - nf * (nf + 1.0) / 4.0;
        let z = (centred - 0.5 * centred.signum()) / var.sqrt();
        let normal = Normal::standard();
        let p = (2.0 * normal.cdf(-z.abs())).min(1.0);
        (p, WilcoxonMethod::NormalApprox, Some(z))
    };
    Some(SignedRankTest {
        n_pairs: differences.len(),
        zeros,
        n,
        ties,
        v,
        p_value,
        method,
        z,
    })
}

/// Mid-ranks of |d| (1-based; tied values share the mean of their ranks) and the sizes of the tie groups.
fn mid_ranks(d: &[f64]) -> (Vec<f64>, Vec<usize>) {
    let mut order: Vec<usize> = (0..d.len()).collect();
    order.sort_by(|&a, &b| d[a].abs().total_cmp(&d[b].abs()));
    let mut ranks = vec![0.0; d.len()];
    let mut groups = Vec::new();
    let mut start = 0;
    while start < order.len() {
        let value = d[order[start]].abs();
        let end = order[start..]
            .iter()
            .position(|&i| d[i].abs() != value)
            .map_or(order.len(), |k| start + k);
        // Ranks start+1 ..= end share their mean.
        let mid = (start + 1 + end) as f64 / 2.0;
        for &i in &order[start..end] {
            ranks[i] = mid;
        }
        groups.push(end - start);
        start = end;
    }
    (ranks, groups)
}

/// Counts of sign patterns of ranks 1..=n by their positive-rank sum: the coefficients of ∏(1 + q^j).
fn signed_rank_counts(n: usize) -> Vec<f64> {
    let max = n * (n + 1) / 2;
    let mut counts = vec![0.0; max + 1];
    counts[0] = 1.0;
    for j in 1..=n {
        for w in (j..=max).rev() {
            counts[w] += counts[w - j];
        }
    }
    counts
}

/// Exact two-sided p-value of V = `v` with `n` untied non-zero differences.
fn exact_two_sided(n: usize, v: usize) -> f64 {
    let counts = signed_rank_counts(n);
    let total: f64 = counts.iter().sum();
    // The distribution is symmetric about n(n+1)/4: double the smaller tail.
    let lower: f64 = counts[..=v].iter().sum::<f64>() / total;
    let upper: f64 = counts[v..].iter().sum::<f64>() / total;
    (2.0 * lower.min(upper)).min(1.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn counts_are_the_signed_rank_distribution() {
        // n = 3: sums of subsets of {1,2,3}: 0,1,2,3,3,4,5,6.
        assert_eq!(signed_rank_counts(3), [1.0, 1.0, 1.0, 2.0, 1.0, 1.0, 1.0]);
        assert_eq!(signed_rank_counts(10).iter().sum::<f64>(), 1024.0);
    }

    #[test]
    fn mid_ranks_share_tied_ranks() {
        let (r, g) = mid_ranks(&[3.0, -1.0, 1.0, 2.0]);
        assert_eq!(r, [4.0, 1.5, 1.5, 3.0]);
        assert_eq!(g, [2, 1, 1]);
    }

    #[test]
    fn no_positive_difference_gives_v_zero() {
        let t = signed_rank(&[-1.0, -2.0]).unwrap();
        assert!(t.v == 0.0 && t.v.is_sign_positive());
    }

    #[test]
    fn all_equal_pairs_have_no_test() {
        assert!(signed_rank_paired(&[1.0, 2.0], &[1.0, 2.0]).is_none());
    }

    #[test]
    fn noise_below_a_nanosecond_ties() {
        let t = signed_rank(&[0.1 + 0.2 - 0.3 + 1.0, 1.0, 2.0]).unwrap();
        assert!(t.ties);
    }
}
