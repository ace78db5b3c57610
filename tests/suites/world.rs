//! Test binary `world`: the sim's parts: PSM kinematics over KDL, scenes and layouts, arms, contacts, motion prediction.
//! Generated layout: one binary per area, each file in `tests/` one module of it, so a build
//! links OpenCV, Bullet and KDL once per area instead of once per file (see tests/suite_layout.rs).

#[path = "../cli_kin.rs"]
mod cli_kin;
#[path = "../coordination.rs"]
mod coordination;
#[path = "../kinematics.rs"]
mod kinematics;
#[path = "../kinematics_closed_form.rs"]
mod kinematics_closed_form;
#[path = "../scene_cli.rs"]
mod scene_cli;
#[path = "../scene_layout.rs"]
mod scene_layout;
#[path = "../scene_load.rs"]
mod scene_load;
#[path = "../scene_needle_reach.rs"]
mod scene_needle_reach;
#[path = "../scene_reach.rs"]
mod scene_reach;
#[path = "../sim_arm.rs"]
mod sim_arm;
#[path = "../sim_cli.rs"]
mod sim_cli;
#[path = "../sim_collisions.rs"]
mod sim_collisions;
#[path = "../sim_debridement.rs"]
mod sim_debridement;
#[path = "../sim_mts.rs"]
mod sim_mts;
