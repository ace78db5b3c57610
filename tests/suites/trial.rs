//! Test binary `trial`: whole trials, in one process and as processes over udpm, with lab code and lcm-spy.
//! Generated layout: one binary per area, each file in `tests/` one module of it, so a build
//! links OpenCV, Bullet and KDL once per area instead of once per file (see tests/suite_layout.rs).

#[path = "../distributed.rs"]
mod distributed;
#[path = "../distributed_cpp.rs"]
mod distributed_cpp;
#[path = "../distributed_spy.rs"]
mod distributed_spy;
#[path = "../trial_debridement.rs"]
mod trial_debridement;
#[path = "../trial_mts.rs"]
mod trial_mts;
#[path = "../trial_run.rs"]
mod trial_run;
