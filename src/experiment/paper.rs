//! The paper's own figures (Sec. V, Figs. 7–9; the shape to reproduce as in models/SOURCES.md) and the checks that set ours
//! beside them: the shape of the results is the target, not the absolute seconds.

use serde::{Deserialize, Serialize};

use super::summary::TaskSummary;
use super::Task;

/// The paper's mean completion time of a plan, s, where its text gives one. MTS Cases A and B are
/// derived from the parallel plan's 63 s being 41 % and 47 % shorter (Sec. V-B).
pub fn paper_completion_time_s(plan: &str) -> Option<f64> {
    match plan {
        "case3_parallel" => Some(10.0),
        "hcsm" => Some(11.0),
        "parallel" => Some(63.0),
        "caseA_single" => Some(63.0 / (1.0 - 0.41)),
        "caseB_two_arm" => Some(63.0 / (1.0 - 0.47)),
        _ => None,
    }
}

/// The paper's mean collisions per debridement trial (Sec. V-A, Fig. 8).
pub fn paper_collisions(plan: &str) -> Option<f64> {
    match plan {
        "case1_one_arm" | "case2_sequential" => Some(0.0),
        "case3_parallel" => Some(3.0),
        "hcsm" => Some(0.35),
        _ => None,
    }
}

/// How ours compare with one statement of the paper.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Verdict {
    Agrees,
    Differs,
    /// A plan it needs was not run, or had no successful trial.
    NotEvaluated,
    /// An absolute figure, shown for reference: the target is the shape (models/SOURCES.md), not the seconds.
    Reference,
}

impl Verdict {
    pub fn as_str(self) -> &'static str {
        match self {
            Verdict::Agrees => "agrees",
            Verdict::Differs => "DIFFERS",
            Verdict::NotEvaluated => "not evaluated",
            Verdict::Reference => "reference only",
        }
    }
}

/// One statement of the paper and how ours measure up.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FidelityCheck {
    pub claim: String,
    pub paper: String,
    pub ours: String,
    pub criterion: String,
    pub verdict: Verdict,
}

/// Reduction of the plan's mean time against the baseline's, % (the paper's "x % shorter/faster").
fn reduction(t: &TaskSummary, plan: &str, baseline: &str) -> Option<(f64, usize, Option<f64>)> {
    let c = t.comparison(plan, baseline)?;
    let m = &c.completion_time_s;
    Some((
        -m.percent_change?,
        m.pairs,
        m.wilcoxon.as_ref().map(|w| w.p_value),
    ))
}

fn mean_time(t: &TaskSummary, plan: &str) -> Option<f64> {
    t.plan(plan)?.completion_time_s.mean
}

fn mean_collisions(t: &TaskSummary, plan: &str) -> Option<f64> {
    t.plan(plan)?.collisions.mean
}

fn label(t: &TaskSummary, plan: &str) -> String {
    super::plan_info(plan).map_or(plan, |p| p.label).to_owned()
        + if t.plan(plan).is_some() {
            ""
        } else {
            " (not run)"
        }
}

fn p_text(p: Option<f64>) -> String {
    p.map_or_else(
        || "no test".to_owned(),
        |p| format!("p = {}", super::report::fmt_p(p)),
    )
}

fn speedup_check(
    t: &TaskSummary,
    plan: &str,
    baseline: &str,
    paper: &str,
    at_least_pct: f64,
) -> FidelityCheck {
    let (ours, verdict) = match reduction(t, plan, baseline) {
        Some((r, pairs, p)) => (
            format!("{r:.1} % shorter ({pairs} paired trials, {})", p_text(p)),
            if r >= at_least_pct {
                Verdict::Agrees
            } else {
                Verdict::Differs
            },
        ),
        None => ("—".to_owned(), Verdict::NotEvaluated),
    };
    FidelityCheck {
        claim: format!("{} faster than {}", label(t, plan), label(t, baseline)),
        paper: paper.to_owned(),
        ours,
        criterion: format!("mean completion time at least {at_least_pct:.0} % shorter"),
        verdict,
    }
}

fn reference(claim: String, paper: String, ours: Option<f64>, unit: &str) -> FidelityCheck {
    FidelityCheck {
        claim,
        paper,
        ours: ours.map_or_else(|| "—".to_owned(), |v| format!("{v:.2}{unit}")),
        criterion: "none: absolute values are not a target".to_owned(),
        verdict: if ours.is_some() {
            Verdict::Reference
        } else {
            Verdict::NotEvaluated
        },
    }
}

fn ordering(
    t: &TaskSummary,
    claim: &str,
    paper: &str,
    faster: &str,
    slower: &str,
) -> FidelityCheck {
    let (ours, verdict) = match (mean_time(t, faster), mean_time(t, slower)) {
        (Some(f), Some(s)) => (
            format!("{f:.2} s vs {s:.2} s"),
            if f < s {
                Verdict::Agrees
            } else {
                Verdict::Differs
            },
        ),
        _ => ("—".to_owned(), Verdict::NotEvaluated),
    };
    FidelityCheck {
        claim: claim.to_owned(),
        paper: paper.to_owned(),
        ours,
        criterion: format!(
            "mean time of {} below that of {}",
            label(t, faster),
            label(t, slower)
        ),
        verdict,
    }
}

/// The paper's statements about one subtask, checked against our summary of it.
pub fn fidelity_checks(t: &TaskSummary) -> Vec<FidelityCheck> {
    match t.task {
        Task::Debridement => debridement_checks(t),
        Task::Mts => mts_checks(t),
    }
}

/// Sec. V-A: the parallel plans' speed-ups, Case III against the HCSM, their times, and the
/// collisions of the sequential plans and of the HCSM against Case III.
fn debridement_checks(t: &TaskSummary) -> Vec<FidelityCheck> {
    let mut checks = Vec::new();
    for plan in ["case3_parallel", "hcsm"] {
        for baseline in ["case1_one_arm", "case2_sequential"] {
            checks.push(speedup_check(
                t,
                plan,
                baseline,
                "≥ 40 % faster (Sec. V-A)",
                40.0,
            ));
        }
    }
    checks.push(ordering(
        t,
        "Case III slightly faster than the HCSM",
        "10 s vs 11 s (Sec. V-A)",
        "case3_parallel",
        "hcsm",
    ));
    for plan in ["hcsm", "case3_parallel"] {
        checks.push(reference(
            format!("{} mean completion time", label(t, plan)),
            format!("≈ {} s", paper_completion_time_s(plan).unwrap_or(f64::NAN)),
            mean_time(t, plan),
            " s",
        ));
    }
    checks.push(sequential_collisions_check(t));
    checks.push(hcsm_collisions_check(t));
    checks
}

fn sequential_collisions_check(t: &TaskSummary) -> FidelityCheck {
    let seq: Vec<Option<f64>> = ["case1_one_arm", "case2_sequential"]
        .iter()
        .map(|p| mean_collisions(t, p))
        .collect();
    let (ours, verdict) = match (seq[0], seq[1]) {
        (Some(a), Some(b)) => (
            format!("{a:.2} and {b:.2} per trial"),
            if a == 0.0 && b == 0.0 {
                Verdict::Agrees
            } else {
                Verdict::Differs
            },
        ),
        _ => ("—".to_owned(), Verdict::NotEvaluated),
    };
    FidelityCheck {
        claim: "No collisions for the sequential models (Cases I, II)".to_owned(),
        paper: "none (Sec. V-A)".to_owned(),
        ours,
        criterion: "zero collisions in every trial of both".to_owned(),
        verdict,
    }
}

fn hcsm_collisions_check(t: &TaskSummary) -> FidelityCheck {
    let (ours, verdict) = match (
        mean_collisions(t, "hcsm"),
        mean_collisions(t, "case3_parallel"),
    ) {
        (Some(h), Some(c)) => {
            let p = t
                .comparison("hcsm", "case3_parallel")
                .and_then(|c| c.collisions.wilcoxon.as_ref())
                .map(|w| w.p_value);
            (
                format!("{h:.2} vs {c:.2} per trial (paired test {})", p_text(p)),
                if c > 0.0 && h <= 0.5 * c {
                    Verdict::Agrees
                } else {
                    Verdict::Differs
                },
            )
        }
        _ => ("—".to_owned(), Verdict::NotEvaluated),
    };
    FidelityCheck {
        claim: "HCSM collisions far below Case III's".to_owned(),
        paper: "0.35 vs 3 per trial (Sec. V-A, Fig. 8)".to_owned(),
        ours,
        criterion: "Case III collides, and the HCSM's mean is at most half of Case III's"
            .to_owned(),
        verdict,
    }
}

/// Sec. V-B: the parallel plan's speed-ups, Case A against Case B, and its time.
fn mts_checks(t: &TaskSummary) -> Vec<FidelityCheck> {
    let mut checks = Vec::new();
    for (baseline, paper) in [
        ("caseA_single", "41 % shorter"),
        ("caseB_two_arm", "47 % shorter"),
    ] {
        checks.push(speedup_check(
            t,
            "parallel",
            baseline,
            &format!("{paper} (Sec. V-B); target ≥ 35 %"),
            35.0,
        ));
    }
    checks.push(ordering(
        t,
        "Case A (single arm) faster than Case B (two arms, traditional)",
        "41 % vs 47 % slower than the parallel plan (Sec. V-B)",
        "caseA_single",
        "caseB_two_arm",
    ));
    checks.push(reference(
        format!("{} mean completion time", label(t, "parallel")),
        "≈ 63 s".to_owned(),
        mean_time(t, "parallel"),
        " s",
    ));
    checks
}
