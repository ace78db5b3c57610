//! Experiments: paired randomized trials of every execution model, run in parallel or in shards,
//! summarised with statistics, a report and the paper's figures (issue 7).

mod config;
mod error;
mod merge;
mod output;
pub mod paper;
mod plan_set;
mod plans;
pub mod plots;
mod report;
pub mod report_arms;
mod report_trade;
mod result;
mod resume;
mod runner;
mod spec;
pub mod stats;
pub mod summary;
pub mod timeline;
pub mod timeline_plot;
pub mod trial_timelines;
pub mod trials;
pub mod wilcoxon;

pub use config::{ExperimentConfig, Manifest, ProgressMode, Shard, CONSEQUENCES};
pub use error::ExperimentError;
pub use merge::merge_results;
pub use output::{
    ExperimentOutcome, Timing, EXPERIMENT_JSON, REPORT_MD, SUMMARY_JSON, TIMING_JSON, TRIALS_CSV,
    TRIALS_JSONL,
};
pub use plan_set::{
    load_plan_file, other_plans_in, plan_label, resolve_plan_args, PlanFile, RunPlan,
};
pub use plans::{plan_info, PlanInfo, Suite, Task, TaskPlans, BEYOND_THE_PAPER, PLANS};
pub use report::{comparison_table, fmt_p, plan_table, render as render_report};
pub use report_trade::consequence_table;
pub use result::{TrialRecord, TrialResult, TrialRunner};
pub use resume::run_experiment_resumable;
pub use runner::{run_experiment, run_trials};
pub use spec::{trial_seed, CollisionResponse, TrialSpec};
pub use summary::Summary;
