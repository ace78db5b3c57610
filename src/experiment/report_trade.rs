//! The report's account of what plans trade: the table of every plan with and without consequences
//! for collisions (the same layouts, paired), and the paragraph on the HCSM's two readings (the bowl
//! let go at the drop, `hcsm`, or after a move clear of it, `hcsm_clear`). Every figure is computed
//! from the summary.

use std::fmt::Write as _;

use super::report::fmt_p;
use super::summary::{Comparison, PairedMetric, PlanSummary, TaskSummary};
use super::CollisionResponse;

fn mean(v: Option<f64>, decimals: usize) -> String {
    v.map_or_else(|| "—".to_owned(), |v| format!("{v:.decimals$}"))
}

fn change_cells(m: &PairedMetric) -> String {
    let change = m
        .percent_change
        .map_or_else(|| "—".to_owned(), |c| format!("{c:+.1} %"));
    let p = m
        .wilcoxon
        .as_ref()
        .map_or_else(|| "—".to_owned(), |w| fmt_p(w.p_value));
    format!("{change} | {p}")
}

/// What `stop:S` does, in words.
pub fn response_words(r: CollisionResponse) -> String {
    match r {
        CollisionResponse::None => "collisions are counted only".to_owned(),
        CollisionResponse::Stop { pause_secs } => {
            format!("each collision halts both arms {pause_secs} s")
        }
    }
}

/// The table of the plans with consequences for collisions beside the free run, if it ran.
pub fn consequence_table(t: &TaskSummary) -> Option<String> {
    let c = t.with_consequences.as_ref()?;
    let r = c.collision_response;
    let mut s = String::new();
    let _ = writeln!(
        s,
        "| Plan | Success: free / `{r}` | Time (s): free | Time (s): `{r}` | Time change | p | \
         Collisions: free | Collisions: `{r}` | Collision change | p | Trials changed |"
    );
    s.push_str("|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n");
    for with in &c.plans {
        let Some(free) = t.plan(&with.plan) else {
            continue;
        };
        let Some(cmp) = c.against_free.iter().find(|x| x.plan == with.plan) else {
            continue;
        };
        let _ = writeln!(
            s,
            "| {} | {}/{} / {}/{} | {} | {} | {} | {} | {} | {} | {} |",
            with.label,
            free.successes,
            free.trials,
            with.successes,
            with.trials,
            mean(free.completion_time_s.mean, 2),
            mean(with.completion_time_s.mean, 2),
            change_cells(&cmp.completion_time_s),
            mean(free.collisions.mean, 2),
            mean(with.collisions.mean, 2),
            change_cells(&cmp.collisions),
            slower_trials(cmp),
        );
    }
    Some(s)
}

/// "k of n": paired trials (both successful) whose completion time grew with consequences.
fn slower_trials(c: &Comparison) -> String {
    let m = &c.completion_time_s;
    match &m.wilcoxon {
        // The signed-rank test drops the equal pairs: n is the number of trials that changed.
        Some(w) => format!("{} changed of {}", w.n, m.pairs),
        None if m.pairs > 0 => format!("0 changed of {}", m.pairs),
        None => "—".to_owned(),
    }
}

/// The report's subsection with the table, when the run with consequences was made.
pub fn consequence_section(t: &TaskSummary) -> String {
    let (Some(table), Some(c)) = (consequence_table(t), t.with_consequences.as_ref()) else {
        return String::new();
    };
    let mut s = String::new();
    let _ = writeln!(
        s,
        "### Collisions with consequences (`{}`: {})\n",
        c.collision_response,
        response_words(c.collision_response)
    );
    s.push_str(
        "Every plan ran again on the same layouts with the sim's collision response; the changes are \
         paired trial by trial against the free run (time over the trials where both succeeded, \
         Wilcoxon signed-rank p as above; a trial without collisions runs the same either way).\n\n",
    );
    s.push_str(&table);
    s.push('\n');
    s
}

fn plan_and_consequences<'a>(
    t: &'a TaskSummary,
    name: &str,
) -> Option<(&'a PlanSummary, Option<&'a PlanSummary>)> {
    let free = t.plan(name)?;
    let with = t
        .with_consequences
        .as_ref()
        .and_then(|c| c.plans.iter().find(|p| p.plan == name));
    Some((free, with))
}

fn range(p: &PlanSummary) -> String {
    match (p.collisions.min, p.collisions.max) {
        (Some(lo), Some(hi)) if lo != hi => format!("{lo:.0}–{hi:.0}"),
        (Some(lo), Some(_)) => format!("{lo:.0}"),
        _ => "—".to_owned(),
    }
}

/// One paragraph on the HCSM's two readings, when both ran: time against collisions, free and with
/// consequences.
pub fn hcsm_readings(t: &TaskSummary) -> Option<String> {
    let (drop, drop_with) = plan_and_consequences(t, "hcsm")?;
    let (clear, clear_with) = plan_and_consequences(t, "hcsm_clear")?;
    let (dt, ct) = (drop.completion_time_s.mean?, clear.completion_time_s.mean?);
    let mut s = String::from("### The HCSM's two readings\n\n");
    let _ = write!(
        s,
        "Letting go of the bowl at the drop (`hcsm`, Figs. 4–5: the waiting arm comes in as soon as the \
         piece falls) takes {dt:.2} s per trial against {ct:.2} s when the bowl is let go only after a \
         move clear of it (`hcsm_clear`)"
    );
    if let Some(c) = t.comparison("hcsm", "hcsm_clear") {
        let m = &c.completion_time_s;
        if let Some(pc) = m.percent_change {
            let _ = write!(
                s,
                ": {:.1} % {} over {} paired trials ({})",
                pc.abs(),
                if pc < 0.0 { "shorter" } else { "longer" },
                m.pairs,
                m.wilcoxon
                    .as_ref()
                    .map_or("no test".to_owned(), |w| format!(
                        "p = {}",
                        fmt_p(w.p_value)
                    ))
            );
        }
    }
    if let Some(c3) = t
        .plan("case3_parallel")
        .and_then(|p| p.completion_time_s.mean)
    {
        let _ = write!(
            s,
            "; Case III's uncoordinated arms take {c3:.2} s, so the HCSM is {:.1} % (at the drop) and \
             {:.1} % (clear of the bowl) slower than them",
            100.0 * (dt - c3) / c3,
            100.0 * (ct - c3) / c3
        );
    }
    let _ = write!(
        s,
        ". The time is paid for in collisions: {:.2} per trial at the drop ({} per trial) against {:.2} \
         clear of the bowl ({})",
        drop.collisions.mean.unwrap_or(f64::NAN),
        range(drop),
        clear.collisions.mean.unwrap_or(f64::NAN),
        range(clear)
    );
    if let Some(c3) = t.plan("case3_parallel") {
        let _ = write!(
            s,
            " and {:.2} for Case III",
            c3.collisions.mean.unwrap_or(f64::NAN)
        );
    }
    s.push('.');
    if let (Some(dw), Some(cw), Some(c)) = (drop_with, clear_with, t.with_consequences.as_ref()) {
        if let (Some(dwt), Some(cwt)) = (dw.completion_time_s.mean, cw.completion_time_s.mean) {
            let _ = write!(
                s,
                " When collisions have consequences (`{}`: {}), the drop reading takes {dwt:.2} s \
                 ({}/{} successful) and the clear reading {cwt:.2} s ({}/{} successful): {}.",
                c.collision_response,
                response_words(c.collision_response),
                dw.successes,
                dw.trials,
                cw.successes,
                cw.trials,
                if dwt < cwt {
                    format!(
                        "letting go at the drop stays {:.1} % faster",
                        100.0 * (cwt - dwt) / cwt
                    )
                } else {
                    format!(
                        "letting go clear of the bowl is then {:.1} % faster",
                        100.0 * (dwt - cwt) / dwt
                    )
                }
            );
        }
    }
    s.push_str("\n\n");
    Some(s)
}
