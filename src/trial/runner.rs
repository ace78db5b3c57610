//! The experiment's trial runner: each `TrialSpec` becomes one in-process trial over `memq://` (its own
//! LCM handle, so parallel trials never share a queue) and its summary a `TrialResult`.

use std::path::{Path, PathBuf};

use super::run::{run_in_process, TrialConfig};
use super::wake::LockstepMode;
use crate::experiment::{TrialResult, TrialRunner, TrialSpec};

/// Runs trials with the scenes and plans of one models folder.
#[derive(Debug, Clone)]
pub struct SimTrialRunner {
    pub models: PathBuf,
    /// Sleeping peers, or an ack every tick (the same results).
    pub lockstep: LockstepMode,
}

impl SimTrialRunner {
    fn run_with_log(&self, spec: &TrialSpec, log: Option<&Path>) -> TrialResult {
        let task = spec.task.as_str();
        let config = TrialConfig {
            scene: spec
                .scene_file
                .clone()
                .unwrap_or_else(|| self.models.join("scenes").join(format!("{task}.toml"))),
            plan: spec.plan_file.clone().unwrap_or_else(|| {
                self.models
                    .join("plans")
                    .join(format!("{}.scxml", spec.plan))
            }),
            seed: spec.seed,
            collision_response: spec.collision_response,
            url: "memq://".into(),
            log: log.map(Path::to_path_buf),
            realtime: false,
            frame_rate_hz: None,
            models: self.models.clone(),
            lockstep: self.lockstep,
        };
        // The outcome names the scene's task, the plan file's stem and the seed: the spec's
        // (the experiment checks that it answers the spec). A user's plan file is named in the
        // tables by its SCXML name, which may differ from its stem.
        match run_in_process(&config) {
            Ok(mut result) => {
                if spec.plan_file.is_some() {
                    result.plan = spec.plan.clone();
                }
                result
            }
            Err(e) => TrialResult::failed(spec, e.to_string()),
        }
    }
}

impl TrialRunner for SimTrialRunner {
    fn run(&self, spec: &TrialSpec) -> TrialResult {
        self.run_with_log(spec, None)
    }

    /// The same trial, its every message also written to `log` (logging changes no result).
    fn run_logged(&self, spec: &TrialSpec, log: &Path) -> Option<TrialResult> {
        Some(self.run_with_log(spec, Some(log)))
    }
}
