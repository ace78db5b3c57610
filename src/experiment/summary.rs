//! `summary.json`: per plan descriptive statistics, paired comparisons against each baseline
//! (percent change and Wilcoxon signed-rank test), and the checks against the paper's figures.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use super::paper::{fidelity_checks, FidelityCheck};
use super::plans::EXTRA_COMPARISONS;
use super::stats::{percent_change, Descriptive};
use super::wilcoxon::{signed_rank_paired, SignedRankTest, EXACT_BELOW_N};
use super::{CollisionResponse, ExperimentConfig, Manifest, RunPlan, Task, TrialRecord};

/// What `summary.json` holds. Computed from the trial records alone, in canonical order, so a merged
/// set of shards gives the same bytes as one unsharded run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    pub experiment: Manifest,
    pub methods: Methods,
    pub tasks: Vec<TaskSummary>,
}

/// How the numbers were computed, in words (copied into the report).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Methods {
    pub completion_time: String,
    pub collisions: String,
    pub confidence_interval: String,
    pub percent_change: String,
    pub paired_test: String,
}

impl Methods {
    fn current() -> Self {
        Self {
            completion_time: "sim time from plan start to end, s, over the successful trials".into(),
            collisions: "arm-arm collisions per trial, over all trials".into(),
            confidence_interval: "95 % CI of the mean, t-based: mean ± t(0.975, n−1)·sd/√n (sd with divisor n−1)"
                .into(),
            percent_change: "100·(mean(plan) − mean(baseline))/mean(baseline) over the paired trials; \
                negative = shorter/fewer"
                .into(),
            paired_test: format!(
                "two-sided paired Wilcoxon signed-rank test on plan − baseline per trial (same layout); \
                 zero differences dropped; exact p-value when fewer than {EXACT_BELOW_N} non-zero differences \
                 and no ties or zeros, else normal approximation with tie-corrected variance and 0.5 \
                 continuity correction (as R's wilcox.test); V = sum of ranks of positive differences"
            ),
        }
    }
}

/// One subtask's results.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TaskSummary {
    pub task: Task,
    pub plans: Vec<PlanSummary>,
    pub comparisons: Vec<Comparison>,
    pub fidelity: Vec<FidelityCheck>,
    /// The same plans on the same layouts with consequences for collisions, when that run was made.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub with_consequences: Option<ConsequenceSummary>,
}

/// The plans run again with a collision response that has consequences (`stop:1`: each collision
/// halts both arms 1 s), on the same layouts as the free run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ConsequenceSummary {
    pub collision_response: CollisionResponse,
    /// Per plan statistics of the trials with consequences.
    pub plans: Vec<PlanSummary>,
    /// Each plan with consequences (`plan`) against itself in the free run (`baseline`, the same
    /// name), trial by trial.
    pub against_free: Vec<Comparison>,
}

/// One plan's results over its trials.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PlanSummary {
    pub plan: String,
    pub label: String,
    pub trials: usize,
    pub successes: usize,
    pub success_rate: f64,
    pub completion_time_s: Descriptive,
    pub collisions: Descriptive,
    /// Pieces in the bowl (debridement) or throws done (MTS), over all trials.
    pub units_done: Descriptive,
    /// Pieces or throws per trial (the largest total reported).
    pub units_total: u32,
    pub max_concurrent_moving_arms: u32,
    pub sim_time_s_total: f64,
    /// Failure reasons and how often each occurred, sorted by reason.
    pub failures: BTreeMap<String, usize>,
}

/// A plan against a baseline over the same layouts.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Comparison {
    pub plan: String,
    pub baseline: String,
    /// Over the trials where both plans succeeded.
    pub completion_time_s: PairedMetric,
    /// Over all trials.
    pub collisions: PairedMetric,
}

/// A metric compared trial by trial.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PairedMetric {
    pub pairs: usize,
    pub plan_mean: Option<f64>,
    pub baseline_mean: Option<f64>,
    /// `None` with no pairs or a zero baseline mean.
    pub percent_change: Option<f64>,
    /// `None` with no pairs or when every pair is equal.
    pub wilcoxon: Option<SignedRankTest>,
}

impl PairedMetric {
    fn of(plan: &[f64], baseline: &[f64]) -> Self {
        let mean = |v: &[f64]| (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64);
        let (plan_mean, baseline_mean) = (mean(plan), mean(baseline));
        Self {
            pairs: plan.len(),
            plan_mean,
            baseline_mean,
            percent_change: plan_mean
                .zip(baseline_mean)
                .and_then(|(p, b)| percent_change(p, b)),
            wilcoxon: signed_rank_paired(plan, baseline),
        }
    }
}

impl Summary {
    /// Summarises `records` (every trial of `config`, in canonical order).
    pub fn compute(config: &ExperimentConfig, records: &[TrialRecord]) -> Self {
        let mut manifest = config.manifest();
        manifest.shard = None;
        let tasks = config
            .tasks()
            .into_iter()
            .map(|task| summarise_task(config, task, records))
            .collect();
        Self {
            experiment: manifest,
            methods: Methods::current(),
            tasks,
        }
    }

    pub fn task(&self, task: Task) -> Option<&TaskSummary> {
        self.tasks.iter().find(|t| t.task == task)
    }
}

impl TaskSummary {
    pub fn plan(&self, name: &str) -> Option<&PlanSummary> {
        self.plans.iter().find(|p| p.plan == name)
    }

    pub fn comparison(&self, plan: &str, baseline: &str) -> Option<&Comparison> {
        self.comparisons
            .iter()
            .find(|c| c.plan == plan && c.baseline == baseline)
    }
}

/// Per plan statistics of `task`'s trials run with `response`.
fn summarise_plans(
    plans: &[RunPlan],
    task: Task,
    response: CollisionResponse,
    records: &[TrialRecord],
) -> Vec<PlanSummary> {
    plans
        .iter()
        .map(|info| {
            let rows = rows_of(records, task, &info.name, response);
            let successes = rows.iter().filter(|r| r.result.success).count();
            let times: Vec<f64> = rows
                .iter()
                .filter(|r| r.result.success)
                .map(|r| r.result.completion_time_s)
                .collect();
            let collisions: Vec<f64> = rows
                .iter()
                .map(|r| f64::from(r.result.collisions))
                .collect();
            let units: Vec<f64> = rows.iter().map(|r| f64::from(r.units_done())).collect();
            let mut failures = BTreeMap::new();
            for r in &rows {
                if let Some(reason) = &r.result.failure {
                    *failures.entry(reason.clone()).or_insert(0) += 1;
                }
            }
            PlanSummary {
                plan: info.name.clone(),
                label: info.label.clone(),
                trials: rows.len(),
                successes,
                success_rate: if rows.is_empty() {
                    0.0
                } else {
                    successes as f64 / rows.len() as f64
                },
                completion_time_s: Descriptive::of(&times),
                collisions: Descriptive::of(&collisions),
                units_done: Descriptive::of(&units),
                units_total: rows
                    .iter()
                    .map(|r| match task {
                        Task::Debridement => r.result.pieces_total,
                        Task::Mts => r.result.throws_total,
                    })
                    .max()
                    .unwrap_or(0),
                max_concurrent_moving_arms: rows
                    .iter()
                    .map(|r| r.result.max_concurrent_moving_arms)
                    .max()
                    .unwrap_or(0),
                sim_time_s_total: rows.iter().map(|r| r.result.sim_time_s).sum(),
                failures,
            }
        })
        .collect()
}

/// The trials of `task`'s `plan` run with `response`, in canonical order.
fn rows_of<'a>(
    records: &'a [TrialRecord],
    task: Task,
    plan: &str,
    response: CollisionResponse,
) -> Vec<&'a TrialRecord> {
    records
        .iter()
        .filter(|r| r.is_of(task, plan, response))
        .collect()
}

fn summarise_task(config: &ExperimentConfig, task: Task, records: &[TrialRecord]) -> TaskSummary {
    let plans = config.plans_of(task);
    let free = config.collision_response;
    let of_plan = |name: &str| rows_of(records, task, name, free);
    let plan_summaries = summarise_plans(&plans, task, free, records);

    let mut pairs_to_compare: Vec<(&str, &str)> = Vec::new();
    for (b_pos, baseline) in plans.iter().enumerate().filter(|(_, p)| p.baseline) {
        for plan in &plans[b_pos + 1..] {
            pairs_to_compare.push((&plan.name, &baseline.name));
        }
    }
    let selected = |name: &str| plans.iter().any(|p| p.name == name);
    pairs_to_compare.extend(
        EXTRA_COMPARISONS
            .iter()
            .filter(|(p, b)| selected(p) && selected(b)),
    );
    let comparisons = pairs_to_compare
        .into_iter()
        .map(|(plan, baseline)| compare(&of_plan(plan), &of_plan(baseline), plan, baseline))
        .collect();
    let with_consequences = config.consequences_of(task).map(|response| {
        let against_free = plans
            .iter()
            .map(|p| {
                compare(
                    &rows_of(records, task, &p.name, response),
                    &of_plan(&p.name),
                    &p.name,
                    &p.name,
                )
            })
            .collect();
        ConsequenceSummary {
            collision_response: response,
            plans: summarise_plans(&plans, task, response, records),
            against_free,
        }
    });
    let mut summary = TaskSummary {
        task,
        plans: plan_summaries,
        comparisons,
        fidelity: Vec::new(),
        with_consequences,
    };
    summary.fidelity = fidelity_checks(&summary);
    summary
}

/// `plan` against `baseline` over the trials both ran (paired by trial index).
fn compare(
    plan_rows: &[&TrialRecord],
    base_rows: &[&TrialRecord],
    plan: &str,
    baseline: &str,
) -> Comparison {
    let pairs: Vec<(&TrialRecord, &TrialRecord)> = plan_rows
        .iter()
        .filter_map(|p| {
            base_rows
                .iter()
                .find(|b| b.trial == p.trial)
                .map(|b| (*p, *b))
        })
        .collect();
    let both_ok: Vec<_> = pairs
        .iter()
        .filter(|(p, b)| p.result.success && b.result.success)
        .collect();
    let plan_times: Vec<f64> = both_ok
        .iter()
        .map(|(p, _)| p.result.completion_time_s)
        .collect();
    let base_times: Vec<f64> = both_ok
        .iter()
        .map(|(_, b)| b.result.completion_time_s)
        .collect();
    let plan_hits: Vec<f64> = pairs
        .iter()
        .map(|(p, _)| f64::from(p.result.collisions))
        .collect();
    let base_hits: Vec<f64> = pairs
        .iter()
        .map(|(_, b)| f64::from(b.result.collisions))
        .collect();
    Comparison {
        plan: plan.to_owned(),
        baseline: baseline.to_owned(),
        completion_time_s: PairedMetric::of(&plan_times, &base_times),
        collisions: PairedMetric::of(&plan_hits, &base_hits),
    }
}
