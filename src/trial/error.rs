//! Why a trial could not be set up or run (a trial that runs and fails is a summary with
//! `success: false`, not an error).

/// Why a trial could not be set up (a trial that runs and fails is a summary with `success: false`).
#[derive(Debug, thiserror::Error)]
pub enum TrialError {
    #[error(transparent)]
    Scene(#[from] crate::files::FileError),
    #[error(transparent)]
    Sim(#[from] crate::world::sim::SimError),
    #[error("{0}")]
    Plan(String),
    #[error("plan `{plan}` is for {plan_task}, but the scene is {scene_task}")]
    TaskMismatch {
        plan: String,
        plan_task: String,
        scene_task: String,
    },
    #[error(transparent)]
    Transport(#[from] crate::bus::TransportError),
    #[error(transparent)]
    Log(#[from] crate::bus::EventLogError),
    #[error("{0}")]
    Setup(String),
}
