//! The experiment's trial runner: each `TrialSpec` becomes one in-process trial over `memq://` (its own
//! LCM handle, so parallel trials never share a queue) and its summary a `TrialResult`.

use std::path::{Path, PathBuf};

use super::run::{run_in_process, TrialConfig};
use crate::experiment::{self, TrialResult, TrialRunner, TrialSpec};
use crate::world::collision::CollisionResponse;

/// Runs trials with the scenes and plans of one models folder.
#[derive(Debug, Clone)]
pub struct SimTrialRunner {
    pub models: PathBuf,
}

impl SimTrialRunner {
    fn run_with_log(&self, spec: &TrialSpec, log: Option<&Path>) -> TrialResult {
        let task = spec.task.as_str();
        let config = TrialConfig {
            scene: self.models.join("scenes").join(format!("{task}.toml")),
            plan: spec.plan_file.clone().unwrap_or_else(|| {
                self.models
                    .join("plans")
                    .join(format!("{}.scxml", spec.plan))
            }),
            seed: spec.seed,
            collision_response: match spec.collision_response {
                experiment::CollisionResponse::None => CollisionResponse::None,
                experiment::CollisionResponse::Stop { pause_secs } => CollisionResponse::Stop {
                    seconds: pause_secs,
                },
            },
            url: "memq://".into(),
            log: log.map(Path::to_path_buf),
            realtime: false,
            frame_rate_hz: None,
            models: self.models.clone(),
        };
        match run_in_process(&config) {
            Ok(s) => TrialResult {
                task: spec.task,
                plan: spec.plan.clone(),
                seed: spec.seed,
                success: s.success,
                completion_time_s: s.completion_time_s,
                collisions: s.collisions as u32,
                pieces_in_bowl: s.pieces_in_bowl as u32,
                pieces_total: s.pieces_total as u32,
                throws_completed: s.throws_completed as u32,
                throws_total: s.throws_total as u32,
                max_concurrent_moving_arms: s.max_concurrent_moving_arms as u32,
                failure: s.failure,
                wall_time_s: 0.0,
                sim_time_s: s.sim_time_s,
            },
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
