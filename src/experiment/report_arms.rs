//! The report's "two arms against three" table: one plan run by two arms and by three on the same
//! scene, so the same layouts and the same piece count (`models/scenes/debridement3.toml`: 12 pieces,
//! PSM3 parked at its home when two arms work), per plan: completion time, collisions, and the share
//! of the arms' time spent waiting for the bowl, the shared resource a third arm makes the bottleneck.
//!
//! Where the numbers come from:
//! - time and collisions: the trials' records (`trials.csv`), paired by trial index;
//! - the bowl wait: the trial's timeline ([`Timeline::from_log`], `parsurg log timeline`), the
//!   stretches each arm is queued for the `bowl` lock ([`bowl_wait_share`]). A plan without the lock
//!   (Case III, `coordinated`) waits for none; `coordinated`'s holds at the gate are motions held,
//!   not lock waits, and are not counted here.
//!
//! Not done yet: the experiment writes a log (and so a timeline) for one trial per plan only, so
//! the wait share is given for the trials whose logs the caller has ([`ArmsRow::bowl_wait_share`]
//! is `None` otherwise); recording each trial's lock waits in its result (from the executive's
//! trace, as `max_concurrent_moving_arms` is from the sim) would give it for every trial without
//! logs, in a file of its own so the paper's `trials.csv` rows stay as they are.

use super::stats::Descriptive;
use super::timeline::{SpanKind, Timeline};
use super::TrialRecord;

/// The resource the debridement plans lock (`<ps:acquire resource="bowl">`).
pub const BOWL: &str = "bowl";

/// Mean and sd of `values`, if there are any (sd 0 for one value).
fn mean_sd(values: &[f64]) -> Option<(f64, f64)> {
    let d = Descriptive::of(values);
    Some((d.mean?, d.sd.unwrap_or(0.0)))
}

/// The share of the arms' time (arms × the timeline's length) spent queued for `resource` (its
/// timeline spans `wait RESOURCE`).
pub fn resource_wait_share(timeline: &Timeline, resource: &str) -> f64 {
    let label = format!("wait {resource}");
    let lanes = timeline.lanes.len();
    let end = timeline.end_s();
    if lanes == 0 || end <= 0.0 {
        return 0.0;
    }
    let waited: f64 = timeline
        .lanes
        .iter()
        .map(|lane| {
            lane.spans
                .iter()
                .filter(|s| s.kind == SpanKind::Wait && s.label == label)
                .map(|s| s.duration_s())
                .sum::<f64>()
        })
        .sum();
    waited / (lanes as f64 * end)
}

/// [`resource_wait_share`] of the bowl.
pub fn bowl_wait_share(timeline: &Timeline) -> f64 {
    resource_wait_share(timeline, BOWL)
}

/// One plan with one number of arms.
#[derive(Debug, Clone, PartialEq)]
pub struct ArmsRow {
    /// The plan's label in the tables.
    pub plan: String,
    pub arms: usize,
    /// Successful trials / trials.
    pub successes: usize,
    pub trials: usize,
    /// Completion time of the successful trials (s): mean, sd.
    pub time_s: Option<(f64, f64)>,
    /// Collisions per trial: mean, sd.
    pub collisions: Option<(f64, f64)>,
    /// Mean share of the arms' time queued for the bowl over the trials with a timeline.
    pub bowl_wait_share: Option<f64>,
}

impl ArmsRow {
    /// The row of `records` (one plan's trials) run by `arms` arms; `timelines` those trials'
    /// timelines that were logged.
    pub fn new(plan: &str, arms: usize, records: &[&TrialRecord], timelines: &[Timeline]) -> Self {
        let times: Vec<f64> = records
            .iter()
            .filter(|r| r.result.success)
            .map(|r| r.result.completion_time_s)
            .collect();
        let collisions: Vec<f64> = records
            .iter()
            .map(|r| f64::from(r.result.collisions))
            .collect();
        let shares: Vec<f64> = timelines.iter().map(bowl_wait_share).collect();
        Self {
            plan: plan.to_owned(),
            arms,
            successes: times.len(),
            trials: records.len(),
            time_s: mean_sd(&times),
            collisions: mean_sd(&collisions),
            bowl_wait_share: mean_sd(&shares).map(|(m, _)| m),
        }
    }
}

/// The markdown table: a row per plan and arm count, in the order given.
pub fn arms_table(rows: &[ArmsRow]) -> String {
    let mut out = String::from(
        "| Plan | Arms | Success | Time (s) mean ± sd | Collisions mean ± sd | Waiting for the bowl |\n\
         |---|---:|---:|---:|---:|---:|\n",
    );
    let pm =
        |v: Option<(f64, f64)>| v.map_or("—".to_owned(), |(m, s)| format!("{m:.2} ± {s:.2}"));
    for r in rows {
        out.push_str(&format!(
            "| {} | {} | {}/{} | {} | {} | {} |\n",
            r.plan,
            r.arms,
            r.successes,
            r.trials,
            pm(r.time_s),
            pm(r.collisions),
            r.bowl_wait_share
                .map_or("—".to_owned(), |s| format!("{:.1} %", 100.0 * s)),
        ));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::super::timeline::{Lane, Span};
    use super::*;

    fn wait(start_s: f64, end_s: f64, label: &str) -> Span {
        Span {
            kind: SpanKind::Wait,
            start_utime: (start_s * 1e6) as i64,
            end_utime: (end_s * 1e6) as i64,
            label: format!("wait {label}"),
            closed: true,
        }
    }

    fn timeline(lanes: Vec<Vec<Span>>, end_s: f64) -> Timeline {
        Timeline {
            plan: "hcsm".into(),
            end_utime: (end_s * 1e6) as i64,
            outcome: None,
            lanes: lanes
                .into_iter()
                .enumerate()
                .map(|(k, spans)| Lane {
                    arm: format!("PSM{}", k + 1),
                    spans,
                })
                .collect(),
            collisions: Vec::new(),
        }
    }

    #[test]
    fn the_wait_share_counts_bowl_waits_over_every_arm_and_the_whole_trial() {
        // Three arms, 10 s: PSM2 waits 2 s and PSM3 4 s for the bowl, PSM1 1 s for something else.
        let t = timeline(
            vec![
                vec![wait(0.0, 1.0, "tool")],
                vec![wait(1.0, 3.0, BOWL)],
                vec![wait(2.0, 4.0, BOWL), wait(6.0, 8.0, BOWL)],
            ],
            10.0,
        );
        assert!((bowl_wait_share(&t) - 6.0 / 30.0).abs() < 1e-9);
        assert!((resource_wait_share(&t, "tool") - 1.0 / 30.0).abs() < 1e-9);
        assert_eq!(bowl_wait_share(&timeline(vec![], 10.0)), 0.0);
    }

    #[test]
    fn the_table_has_a_row_per_plan_and_arm_count() {
        let rows = [
            ArmsRow {
                plan: "hcsm".into(),
                arms: 2,
                successes: 20,
                trials: 20,
                time_s: Some((20.0, 0.5)),
                collisions: Some((0.4, 0.6)),
                bowl_wait_share: Some(0.05),
            },
            ArmsRow {
                plan: "hcsm".into(),
                arms: 3,
                successes: 19,
                trials: 20,
                time_s: Some((22.5, 0.3)),
                collisions: Some((5.0, 1.7)),
                bowl_wait_share: None,
            },
        ];
        let t = arms_table(&rows);
        assert!(
            t.contains("| hcsm | 2 | 20/20 | 20.00 ± 0.50 | 0.40 ± 0.60 | 5.0 % |"),
            "{t}"
        );
        assert!(
            t.contains("| hcsm | 3 | 19/20 | 22.50 ± 0.30 | 5.00 ± 1.70 | — |"),
            "{t}"
        );
    }
}
