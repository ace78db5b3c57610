//! One trial's wiring: the sim, perception, executive and logger as components on the bus, their
//! adapters (message ↔ value) and the lockstep loop. The executive's skills are in `crate::skills`.

pub mod channels;
pub mod convert;
pub mod endoscope;
pub mod error;
pub mod exec_node;
pub mod finish;
pub mod interrupt;
pub mod lockstep;
pub mod logger;
pub mod peer;
pub mod perception_cv;
pub mod perception_node;
pub mod run;
pub mod run_filter;
pub mod runner;
pub mod setup;
pub mod sim_node;
pub mod sim_server;
pub mod summary;
pub mod wake;
pub mod wiring;

pub use error::TrialError;
pub use run::{run_in_process, run_trial, TrialConfig};
