//! The experiment's trial runner: each `TrialSpec` becomes one in-process trial over `memq://` (its own
//! LCM handle, so parallel trials never share a queue) and its summary a `TrialResult`.

use std::path::PathBuf;

use super::run::{run_in_process, TrialConfig};
use crate::experiment::{TrialResult, TrialRunner, TrialSpec};

/// Runs trials with the scenes and plans of one models folder.
#[derive(Debug, Clone)]
pub struct SimTrialRunner {
    pub models: PathBuf,
}

impl TrialRunner for SimTrialRunner {
    fn run(&self, spec: &TrialSpec) -> TrialResult {
        let task = spec.task.as_str();
        let config = TrialConfig {
            scene: self.models.join("scenes").join(format!("{task}.toml")),
            plan: self
                .models
                .join("plans")
                .join(format!("{}.scxml", spec.plan)),
            seed: spec.seed,
            collision_response: spec.collision_response,
            url: "memq://".into(),
            log: None,
            realtime: false,
            frame_rate_hz: None,
            models: self.models.clone(),
        };
        // The outcome names the scene's task, the plan file's stem and the seed: the spec's
        // (the experiment checks that it answers the spec).
        match run_in_process(&config) {
            Ok(result) => result,
            Err(e) => TrialResult::failed(spec, e.to_string()),
        }
    }
}
