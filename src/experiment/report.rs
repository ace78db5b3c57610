//! `report.md`: the tables a reader needs — per plan statistics, the paired comparisons against each
//! baseline, the paper's figures beside ours and the fidelity checks — rendered from a [`Summary`].

use std::fmt::Write as _;

use super::paper::{paper_collisions, paper_completion_time_s, Verdict};
use super::plots::FIGURES;
use super::stats::Descriptive;
use super::summary::{PairedMetric, Summary, TaskSummary};
use super::trial_timelines::{self, TimelineFacts};
use super::wilcoxon::WilcoxonMethod;
use super::{report_trade, Task};

/// A p-value as the report prints it.
pub fn fmt_p(p: f64) -> String {
    if p < 1e-4 {
        format!("{p:.2e}")
    } else {
        format!("{p:.4}")
    }
}

fn opt(v: Option<f64>, decimals: usize) -> String {
    v.map_or_else(|| "—".to_owned(), |v| format!("{v:.decimals$}"))
}

fn mean_sd(d: &Descriptive, decimals: usize) -> String {
    match (d.mean, d.sd) {
        (Some(m), Some(s)) => format!("{m:.decimals$} ± {s:.decimals$}"),
        (Some(m), None) => format!("{m:.decimals$}"),
        _ => "—".to_owned(),
    }
}

fn ci(d: &Descriptive, decimals: usize) -> String {
    d.ci95.map_or_else(
        || "—".to_owned(),
        |[lo, hi]| format!("[{lo:.decimals$}, {hi:.decimals$}]"),
    )
}

fn task_title(task: Task) -> &'static str {
    match task {
        Task::Debridement => "Debridement (Sec. IV-A, Figs. 7–8)",
        Task::Mts => "Multi-throw suturing (Sec. IV-B, Fig. 9)",
    }
}

/// The per plan table of one subtask (also what `parsurg experiment` prints).
pub fn plan_table(t: &TaskSummary) -> String {
    let units = match t.task {
        Task::Debridement => "Pieces in bowl",
        Task::Mts => "Throws done",
    };
    let mut s = String::new();
    let _ = writeln!(
        s,
        "| Plan | Trials | Success | Time (s) mean ± sd | Time median | Time 95 % CI | Collisions mean ± sd | \
         Coll. median | Coll. 95 % CI | {units} (mean) | Max arms moving |"
    );
    s.push_str("|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n");
    for p in &t.plans {
        let _ = writeln!(
            s,
            "| {} | {} | {}/{} ({:.0} %) | {} | {} | {} | {} | {} | {} | {} / {} | {} |",
            p.label,
            p.trials,
            p.successes,
            p.trials,
            100.0 * p.success_rate,
            mean_sd(&p.completion_time_s, 2),
            opt(p.completion_time_s.median, 2),
            ci(&p.completion_time_s, 2),
            mean_sd(&p.collisions, 2),
            opt(p.collisions.median, 1),
            ci(&p.collisions, 2),
            opt(p.units_done.mean, 2),
            p.units_total,
            p.max_concurrent_moving_arms,
        );
    }
    s
}

fn test_cells(m: &PairedMetric) -> String {
    match &m.wilcoxon {
        Some(w) => format!(
            "{} | {} | {}",
            w.v,
            fmt_p(w.p_value),
            match w.method {
                WilcoxonMethod::Exact => "exact".to_owned(),
                WilcoxonMethod::NormalApprox => {
                    let mut why = Vec::new();
                    if w.n >= super::wilcoxon::EXACT_BELOW_N {
                        why.push(format!("n = {}", w.n));
                    }
                    if w.ties {
                        why.push("ties".to_owned());
                    }
                    if w.zeros > 0 {
                        why.push(format!("{} zero", w.zeros));
                    }
                    format!("normal approx. ({})", why.join(", "))
                }
            }
        ),
        None if m.pairs == 0 => "— | — | no pairs".to_owned(),
        None => "— | — | all pairs equal".to_owned(),
    }
}

fn change(m: &PairedMetric) -> String {
    match (m.percent_change, m.baseline_mean) {
        (Some(c), _) => format!("{c:+.1} %"),
        (None, Some(0.0)) => format!("n/a (baseline 0, plan {})", opt(m.plan_mean, 2)),
        _ => "—".to_owned(),
    }
}

/// The comparisons table of one subtask.
pub fn comparison_table(t: &TaskSummary) -> String {
    let mut s = String::new();
    s.push_str(
        "| Plan | Baseline | Time pairs | Time change | V | p | Test | Coll. pairs | Collision change | V | p | Test |\n",
    );
    s.push_str("|---|---|---:|---:|---:|---:|---|---:|---:|---:|---:|---|\n");
    for c in &t.comparisons {
        let label = super::plan_label;
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | {} | {} | {} | {} |",
            label(&c.plan),
            label(&c.baseline),
            c.completion_time_s.pairs,
            change(&c.completion_time_s),
            test_cells(&c.completion_time_s),
            c.collisions.pairs,
            change(&c.collisions),
            test_cells(&c.collisions),
        );
    }
    s
}

fn paper_table(t: &TaskSummary) -> String {
    let mut s = String::new();
    s.push_str("| Plan | Paper: time (s) | Ours: time (s) | Paper: collisions/trial | Ours: collisions/trial |\n");
    s.push_str("|---|---:|---:|---:|---:|\n");
    for p in t.plans.iter().filter(|p| in_paper(&p.plan)) {
        let paper_t = paper_completion_time_s(&p.plan).map_or_else(
            || "not given in the text".to_owned(),
            |v| {
                if matches!(p.plan.as_str(), "caseA_single" | "caseB_two_arm") {
                    format!("≈ {v:.0} (derived)")
                } else {
                    format!("≈ {v}")
                }
            },
        );
        let paper_c = match t.task {
            Task::Debridement => {
                paper_collisions(&p.plan).map_or("—".to_owned(), |v| v.to_string())
            }
            Task::Mts => "none by design".to_owned(),
        };
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | {} |",
            p.label,
            paper_t,
            opt(p.completion_time_s.mean, 2),
            paper_c,
            opt(p.collisions.mean, 2)
        );
    }
    s
}

/// Whether the paper has the plan (its table beside ours, its fidelity checks, cover only those).
fn in_paper(plan: &str) -> bool {
    super::plan_info(plan).is_some() && plan != "hcsm_clear"
}

/// The whole of `report.md`, with the timelines drawn for it. Deterministic: no wall-clock time or
/// host detail appears in it.
pub fn render(summary: &Summary, timelines: &[TimelineFacts]) -> String {
    let e = &summary.experiment;
    let mut s = String::new();
    let _ = writeln!(s, "# parsurg experiment `{}`\n", e.suite);
    let _ = writeln!(
        s,
        "{} paired trials per plan: every plan ran on the same {} randomized layouts (trial seeds \
         derived from experiment seed {}: {}). Collision response: `{}`. parsurg {}.\n",
        e.trials, e.trials, e.seed, e.trial_seeds, e.collision_response, e.parsurg_version
    );
    if !e.scenes.is_empty() {
        let scenes: Vec<String> = e
            .scenes
            .iter()
            .map(|(task, file)| format!("{task} in `{}`", file.display()))
            .collect();
        let _ = writeln!(
            s,
            "Scenes other than the subtasks' own: {}.\n",
            scenes.join(", ")
        );
    }
    s.push_str(
        "Raw data: `trials.csv`, `trials.jsonl`; numbers below: `summary.json`. Wall-clock times are only \
         in `trials.csv` and `timing.json`, so this report is the same for any `--jobs` and any sharding.\n\n",
    );
    for t in &summary.tasks {
        let _ = writeln!(s, "## {}\n", task_title(t.task));
        s.push_str("### Per plan\n\n");
        s.push_str(&plan_table(t));
        s.push_str("\nCompletion time over successful trials; collisions over all trials.\n\n");
        if !t.comparisons.is_empty() {
            s.push_str(match t.task {
                Task::Debridement => {
                    "### Against the baselines (paired; the HCSM's readings against Case III \
                     and each other; the motion-coordinated plan against Case III and the HCSM)\n\n"
                }
                Task::Mts => "### Against the baselines (paired)\n\n",
            });
            s.push_str(&comparison_table(t));
            s.push('\n');
        }
        s.push_str(&report_trade::consequence_section(t));
        if let Some(paragraph) = report_trade::hcsm_readings(t) {
            s.push_str(&paragraph);
        }
        s.push_str("### The paper's figures beside ours\n\n");
        s.push_str(&paper_table(t));
        let others: Vec<&str> = t
            .plans
            .iter()
            .filter(|p| !in_paper(&p.plan))
            .map(|p| p.label.as_str())
            .collect();
        if !others.is_empty() {
            let _ = writeln!(
                s,
                "\nNot plans of the paper (no figures to set beside): {}.",
                others.join(", ")
            );
        }
        s.push('\n');
        let failures: Vec<_> = t.plans.iter().filter(|p| !p.failures.is_empty()).collect();
        if !failures.is_empty() {
            s.push_str("### Failed trials\n\n");
            for p in failures {
                for (reason, count) in &p.failures {
                    let _ = writeln!(s, "- {}: {count} × {reason}", p.label);
                }
            }
            s.push('\n');
        }
    }
    s.push_str(&fidelity_section(summary));
    s.push_str(&trial_timelines::section(timelines));
    s.push_str("## Methods\n\n");
    let m = &summary.methods;
    for (what, how) in [
        ("Completion time", &m.completion_time),
        ("Collisions", &m.collisions),
        ("Confidence interval", &m.confidence_interval),
        ("Percent change", &m.percent_change),
        ("Paired test", &m.paired_test),
    ] {
        let _ = writeln!(s, "- **{what}**: {how}.");
    }
    s.push_str("\n## Figures\n\n");
    for fig in FIGURES {
        if summary.task(fig.task).is_some() {
            let _ = writeln!(
                s,
                "![{}]({}.png) ([SVG]({}.svg))\n",
                fig.caption, fig.file_stem, fig.file_stem
            );
        }
    }
    s
}

fn fidelity_section(summary: &Summary) -> String {
    let mut s = String::from("## Fidelity to the paper\n\n");
    s.push_str(
        "The target is the shape of the paper's results, not its absolute seconds: our \
         parameters come from the dVRK, the scene and the paper, never tuned to a result.\n\n",
    );
    s.push_str("| Subtask | Paper's statement | Paper | Ours | Criterion | Verdict |\n|---|---|---|---|---|---|\n");
    let mut judged = 0;
    let mut agree = 0;
    let mut differ = Vec::new();
    for t in &summary.tasks {
        for c in &t.fidelity {
            let _ = writeln!(
                s,
                "| {} | {} | {} | {} | {} | {} |",
                t.task,
                c.claim,
                c.paper,
                c.ours,
                c.criterion,
                c.verdict.as_str()
            );
            match c.verdict {
                Verdict::Agrees => {
                    judged += 1;
                    agree += 1;
                }
                Verdict::Differs => {
                    judged += 1;
                    differ.push(format!("{} ({})", c.claim, c.ours));
                }
                _ => {}
            }
        }
    }
    let _ = writeln!(s, "\n**{agree} of {judged} judged statements agree.**");
    if differ.is_empty() {
        s.push('\n');
    } else {
        s.push_str(" Ours differ on:\n\n");
        for d in differ {
            let _ = writeln!(s, "- {d}");
        }
        s.push('\n');
    }
    s
}
