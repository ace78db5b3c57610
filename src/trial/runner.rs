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
