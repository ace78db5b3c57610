//! Test binary `plans`: plans, experiments, reports and the command line's usability.
//! Generated layout: one binary per area, each file in `tests/` one module of it, so a build
//! links OpenCV, Bullet and KDL once per area instead of once per file (see tests/suite_layout.rs).

#[path = "../cli_output.rs"]
mod cli_output;
#[path = "../cli_usability.rs"]
mod cli_usability;
#[path = "../cluster.rs"]
mod cluster;
#[path = "../exec_plan_sizes.rs"]
mod exec_plan_sizes;
#[path = "../exec_plans.rs"]
mod exec_plans;
#[path = "../exec_semantics.rs"]
mod exec_semantics;
#[path = "../experiment_csv.rs"]
mod experiment_csv;
#[path = "../experiment_e2e.rs"]
mod experiment_e2e;
#[path = "../experiment_stats.rs"]
mod experiment_stats;
#[path = "../readme.rs"]
mod readme;
#[path = "../suite_layout.rs"]
mod suite_layout;
