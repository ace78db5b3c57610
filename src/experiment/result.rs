//! What one trial produced ([`TrialResult`], the shape of `parsurg run --json`) and the interface through
//! which the experiment asks for trials ([`TrialRunner`]), which the sim/executive integration implements.

use serde::{Deserialize, Serialize};

use super::{CollisionResponse, ExperimentError, Task, TrialSpec};

/// The outcome of one trial, the one type for it: what `parsurg run --json` and `parsurg sim` print,
/// what the sim's summary holds and what an experiment records (with its wall time).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrialResult {
    pub task: Task,
    pub plan: String,
    pub seed: u64,
    /// Whether the subtask was completed (every piece in the bowl, every throw done).
    pub success: bool,
    /// Sim time from the start of the plan to its end (success or failure), s.
    pub completion_time_s: f64,
    /// Arm-arm collisions counted in the trial (contact onsets, not contact ticks).
    pub collisions: u32,
    /// Debridement: tissue pieces that ended in the bowl (0 for MTS).
    pub pieces_in_bowl: u32,
    pub pieces_total: u32,
    /// MTS: throws completed (0 for debridement).
    pub throws_completed: u32,
    pub throws_total: u32,
    /// The most arms that were moving at the same sim tick (1 for the sequential models).
    pub max_concurrent_moving_arms: u32,
    /// Why the trial failed, when it did (timeout, IK failure, grasp missed…).
    pub failure: Option<String>,
    /// Wall-clock time the trial took, s. Set by the experiment runner from its own clock; absent
    /// (and not printed) for a trial run on its own.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub wall_time_s: Option<f64>,
    /// Sim time simulated in the trial, s (≥ `completion_time_s`).
    pub sim_time_s: f64,
    /// A scheduled plan (`ps:schedule`): the completion time its first schedule predicted (s from
    /// the plan's start; absent for other plans).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub predicted_completion_time_s: Option<f64>,
    /// A scheduled plan: the schedule's lower bound on the completion time (s from the plan's start).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub lower_bound_s: Option<f64>,
    /// A scheduled plan: the whole first schedule (for `parsurg plan schedule`; not written out).
    #[serde(skip)]
    pub schedule: Option<crate::skills::sim_skills::ScheduleReport>,
}

impl TrialResult {
    /// A failed trial with nothing done, for a runner that could not start or finish `spec`.
    pub fn failed(spec: &TrialSpec, reason: impl Into<String>) -> Self {
        Self {
            task: spec.task,
            plan: spec.plan.clone(),
            seed: spec.seed,
            success: false,
            completion_time_s: 0.0,
            collisions: 0,
            pieces_in_bowl: 0,
            pieces_total: 0,
            throws_completed: 0,
            throws_total: 0,
            max_concurrent_moving_arms: 0,
            failure: Some(reason.into()),
            wall_time_s: None,
            sim_time_s: 0.0,
            predicted_completion_time_s: None,
            lower_bound_s: None,
            schedule: None,
        }
    }

    /// Checks that the result answers `spec` and holds usable numbers.
    pub(crate) fn check_answers(&self, spec: &TrialSpec) -> Result<(), ExperimentError> {
        let contract = |message: String| ExperimentError::RunnerContract {
            task: spec.task.to_string(),
            plan: spec.plan.clone(),
            trial: spec.trial,
            message,
        };
        if self.task != spec.task || self.plan != spec.plan || self.seed != spec.seed {
            return Err(contract(format!(
                "a result for {} `{}` seed {} (asked for seed {})",
                self.task, self.plan, self.seed, spec.seed
            )));
        }
        for (field, value) in [
            ("completion_time_s", self.completion_time_s),
            ("sim_time_s", self.sim_time_s),
        ] {
            if !value.is_finite() || value < 0.0 {
                return Err(contract(format!("{field} = {value}")));
            }
        }
        if self.success && self.failure.is_some() {
            return Err(contract("success together with a failure reason".into()));
        }
        Ok(())
    }
}

/// Runs single trials. The integration of sim, perception and executive implements it (what
/// `parsurg run` does for one trial); the experiment calls it from several threads at once.
///
/// A trial that cannot complete is still a result: `success = false` with `failure` saying why
/// ([`TrialResult::failed`]). The result must carry the spec's task, plan and seed.
pub trait TrialRunner: Sync {
    fn run(&self, spec: &TrialSpec) -> TrialResult;

    /// Runs `spec` as [`Self::run`] does (the same result) and writes the trial's event log to `log`,
    /// for the report's timeline of the plan; `None` (the default) when this runner keeps no log, and
    /// the trial is then run with [`Self::run`].
    fn run_logged(&self, spec: &TrialSpec, log: &std::path::Path) -> Option<TrialResult> {
        let _ = (spec, log);
        None
    }
}

/// One row of an experiment: the trial index with its result.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrialRecord {
    pub trial: u32,
    pub result: TrialResult,
    /// The collision response the trial ran with (files written before it was recorded: `none`).
    #[serde(default)]
    pub collision_response: CollisionResponse,
}

impl TrialRecord {
    /// Whether this is a trial of `task`'s `plan` run with `response`.
    pub fn is_of(&self, task: Task, plan: &str, response: CollisionResponse) -> bool {
        self.result.task == task && self.result.plan == plan && self.collision_response == response
    }

    /// Pieces (debridement) or throws (MTS) done.
    pub fn units_done(&self) -> u32 {
        match self.result.task {
            Task::Debridement => self.result.pieces_in_bowl,
            Task::Mts => self.result.throws_completed,
        }
    }
}
