//! The interface between the engine and the arms: the engine starts skills and asks named guards; the
//! integration (against the sim) later reports each skill's [`Outcome`] to the interpreter.

use super::action::{Arm, MoveTarget, SkillAction};
use super::guard::NamedGuard;

/// Names one started skill; unique within a run, increasing in start order.
pub type ActionId = u64;

/// Why the skills could not answer.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{message}")]
pub struct SkillError {
    pub message: String,
}

impl SkillError {
    pub fn new(message: impl Into<String>) -> Self {
        Self {
            message: message.into(),
        }
    }
}

/// What the engine needs from the world. The integration implements it against the sim (commands on
/// `PSM*/move_cp`, `PSM*/jaw/move_jp`, `ECM/capture`; completions read from `PSM*/operating_state`
/// and `perception/detections`); tests use `exec::fake_skills::FakeSkills`.
///
/// Protocol: [`Skills::start`] begins an action and returns at once; when the action ends, the
/// integration calls `Interpreter::complete(.., id, outcome)` (or `complete_all` for everything that
/// ended in one tick) with the same `id`. Every started action must be completed exactly once, or the
/// run waits for it. Guards must answer from the world at the sim time of the completions being
/// delivered, with every action that ended at that tick already applied (`grasped_together()` relies on
/// it when both jaws close in the same tick).
pub trait Skills {
    /// Starts `action`. An `Err` is turned into the action's fault event (e.g. `PSM1.fault`), queued
    /// as if the action had failed at once.
    fn start(&mut self, id: ActionId, action: &SkillAction) -> Result<(), SkillError>;

    /// Answers a named guard. An `Err` stops the run (the guard cannot be decided).
    fn guard(&mut self, guard: &NamedGuard) -> Result<bool, SkillError>;

    /// `<ps:coordinate arms=".." yield="T"/>`: from now on, predict and reserve every motion of these
    /// arms before sending it (arms already coordinated stay so); with `yield_to`, break a waits-for
    /// cycle of blocked motions by first moving one of its arms to that target; with `make_way`, a
    /// finished arm standing where another must go moves to that target. An `Err` stops the
    /// run; skills that cannot coordinate motions say so (the default).
    fn coordinate(
        &mut self,
        arms: &[Arm],
        yield_to: Option<MoveTarget>,
        make_way: Option<MoveTarget>,
    ) -> Result<(), SkillError> {
        let _ = (yield_to, make_way);
        let arms: Vec<String> = arms.iter().map(Arm::to_string).collect();
        Err(SkillError::new(format!(
            "these skills cannot coordinate motions (asked for {})",
            arms.join(" ")
        )))
    }
}
