//! One trial: the sim, perception, executive and logger as components on the bus, their adapters
//! (message ↔ value), the executive's skills on the simulated dVRK, and the lockstep wiring.

pub mod arc_stream;
pub mod convert;
pub mod drop_spots;
pub mod endoscope;
pub mod exec_node;
pub mod inbox;
pub mod interrupt;
pub mod lockstep;
pub mod peer;
pub mod perception_cv;
pub mod perception_node;
pub mod run;
pub mod runner;
pub mod sim_node;
pub mod sim_server;
pub mod skills;
pub mod summary;
pub mod suture_params;
pub mod suturing;
pub mod throw_marks;
pub mod view;

pub use run::{run_in_process, run_trial, TrialConfig, TrialError};
pub use summary::TrialSummary;
