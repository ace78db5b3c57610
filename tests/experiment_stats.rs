//! The experiment's statistics against values computed independently: published t tables, R's own
//! `wilcox.test` example, hand-worked signed-rank tests, and SciPy 1.17 (`scipy.stats.wilcoxon`).

use approx::assert_relative_eq;
use parsurg::experiment::stats::{percent_change, t_quantile, Descriptive};
use parsurg::experiment::wilcoxon::{signed_rank, signed_rank_paired, WilcoxonMethod};

#[test]
fn t_quantiles_match_the_published_table() {
    // Two-sided 95 % critical values of Student's t (any statistics textbook's table, 3 decimals).
    for (df, table) in [
        (1.0, 12.706),
        (2.0, 4.303),
        (7.0, 2.365),
        (9.0, 2.262),
        (19.0, 2.093),
        (29.0, 2.045),
    ] {
        assert_relative_eq!(t_quantile(0.975, df), table, epsilon = 5e-4);
    }
    // More digits (SciPy's stats.t.ppf(0.975, 19)).
    assert_relative_eq!(t_quantile(0.975, 19.0), 2.0930240544083087, epsilon = 1e-9);
}

#[test]
fn descriptive_statistics_of_a_hand_worked_sample() {
    // mean 5; squared deviations 9+1+1+1+0+0+4+16 = 32, sd = √(32/7); half width t(0.975,7)·sd/√8.
    let d = Descriptive::of(&[2.0, 4.0, 4.0, 4.0, 5.0, 5.0, 7.0, 9.0]);
    assert_eq!(d.n, 8);
    assert_relative_eq!(d.mean.unwrap(), 5.0);
    let sd = (32.0_f64 / 7.0).sqrt();
    assert_relative_eq!(d.sd.unwrap(), sd, epsilon = 1e-12);
    assert_relative_eq!(d.median.unwrap(), 4.5);
    assert_eq!((d.min, d.max), (Some(2.0), Some(9.0)));
    let half = 2.364624251592784 * sd / 8.0_f64.sqrt();
    let [lo, hi] = d.ci95.unwrap();
    assert_relative_eq!(lo, 5.0 - half, epsilon = 1e-9);
    assert_relative_eq!(hi, 5.0 + half, epsilon = 1e-9);
    assert_relative_eq!(Descriptive::of(&[3.0, 1.0, 2.0]).median.unwrap(), 2.0);
}

#[test]
fn percent_change_is_relative_to_the_baseline() {
    // The paper's MTS figure: 63 s is 41 % shorter than a single arm's 106.78 s.
    assert_relative_eq!(
        percent_change(63.0, 63.0 / 0.59).unwrap(),
        -41.0,
        epsilon = 1e-9
    );
}

#[test]
#[allow(clippy::approx_constant)] // 3.14 is a measurement of R's data set, not π
fn wilcoxon_matches_rs_documented_example() {
    // R's ?wilcox.test (Hollander & Wolfe, depression scale): V = 40, one-sided p = 0.01953, so the
    // two-sided exact p is 2 · 10/512 = 0.0390625 (SciPy's exact method gives the same).
    let x = [1.83, 0.50, 1.62, 2.48, 1.68, 1.88, 1.55, 3.06, 1.30];
    let y = [0.878, 0.647, 0.598, 2.05, 1.06, 1.29, 1.06, 3.14, 1.29];
    let t = signed_rank_paired(&x, &y).unwrap();
    assert_eq!(t.method, WilcoxonMethod::Exact);
    assert_eq!((t.n, t.zeros, t.ties), (9, 0, false));
    assert_relative_eq!(t.v, 40.0);
    assert_relative_eq!(t.p_value, 0.0390625, epsilon = 1e-12);
    // Swapping the samples mirrors V (45 − 40) and keeps p.
    let back = signed_rank_paired(&y, &x).unwrap();
    assert_relative_eq!(back.v, 5.0);
    assert_relative_eq!(back.p_value, t.p_value, epsilon = 1e-12);
}

#[test]
fn wilcoxon_exact_small_cases_worked_by_hand() {
    // All five positive: V = 15 is the largest of 2⁵ = 32 equally likely sums, p = 2 · 1/32.
    let t = signed_rank(&[1.0, 2.0, 3.0, 4.0, 5.0]).unwrap();
    assert_relative_eq!(t.v, 15.0);
    assert_relative_eq!(t.p_value, 0.0625, epsilon = 1e-12);
    // n = 6, only rank 1 negative: V = 20; sums ≥ 20 are {1..6} and {2..6}: p = 2 · 2/64.
    let t = signed_rank(&[-0.1, 0.2, 0.3, 0.4, 0.5, 0.6]).unwrap();
    assert_relative_eq!(t.v, 20.0);
    assert_relative_eq!(t.p_value, 0.0625, epsilon = 1e-12);
    // Balanced signs: V = 3 for n = 3 is the centre; p capped at 1.
    let t = signed_rank(&[1.0, 2.0, -3.0]).unwrap();
    assert_relative_eq!(t.p_value, 1.0);
}

#[test]
fn wilcoxon_normal_approximation_with_ties_and_zeros_worked_by_hand() {
    // d = 1, 1, 2, −2, 3, 4, 5, 0: the zero is dropped (n = 7); |d| mid-ranks 1.5 1.5 3.5 3.5 5 6 7;
    // V = 1.5 + 1.5 + 3.5 + 5 + 6 + 7 = 24.5; E = 7·8/4 = 14; Var = 7·8·15/24 − (6 + 6)/48 = 34.75;
    // z = (24.5 − 14 − 0.5)/√34.75 = 1.69638; p = 2·(1 − Φ(z)) = 0.08981 (SciPy: 0.08981434395829534).
    let t = signed_rank(&[1.0, 1.0, 2.0, -2.0, 3.0, 4.0, 5.0, 0.0]).unwrap();
    assert_eq!(t.method, WilcoxonMethod::NormalApprox);
    assert_eq!((t.n_pairs, t.zeros, t.n, t.ties), (8, 1, 7, true));
    assert_relative_eq!(t.v, 24.5);
    assert_relative_eq!(t.z.unwrap(), 10.0 / 34.75_f64.sqrt(), epsilon = 1e-12);
    assert_relative_eq!(t.p_value, 0.08981434395829534, epsilon = 1e-9);
}

#[test]
fn wilcoxon_uses_the_normal_approximation_from_fifty_pairs() {
    // 60 untied differences (NumPy default_rng(0).normal(0.3, 1, 60) rounded to 3 decimals); SciPy:
    // W− = 517 (so V = 60·61/2 − 517 = 1313), p = 0.0034308924519063488 with continuity correction.
    let d = [
        0.426, 0.168, 0.94, 0.405, -0.236, 0.662, 1.604, 1.247, -0.404, -0.965, -0.323, 0.341,
        -2.025, 0.081, -0.946, -0.432, -0.244, -0.016, 0.712, 1.343, 0.171, 1.666, -0.365, 0.652,
        1.203, 0.394, -0.443, -0.622, -0.158, 0.52, -0.71, 0.091, 0.141, 0.841, 0.515, 0.655,
        -0.354, 0.17, 1.084, 1.793, -0.959, 1.814, 1.646, 1.081, 0.564, -0.014, 1.758, 2.26, 2.102,
        1.615, 0.657, -0.908, 0.296, 0.956, -0.988, 0.695, 0.73, 0.996, -0.884, -0.362,
    ];
    let t = signed_rank(&d).unwrap();
    assert_eq!(t.method, WilcoxonMethod::NormalApprox);
    assert!(!t.ties);
    assert_relative_eq!(t.v, 1313.0);
    assert_relative_eq!(t.p_value, 0.0034308924519063488, epsilon = 1e-9);
}

#[test]
fn wilcoxon_of_identical_samples_is_undefined() {
    assert!(signed_rank_paired(&[0.0, 0.0, 0.0], &[0.0, 0.0, 0.0]).is_none());
}
