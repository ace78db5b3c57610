//! The run's trace: every transition, state entry and exit, action start and completion and lock
//! change as plain values with the sim time, for `exec/event` (a bus adapter publishes each entry).

use serde::Serialize;

use super::action::Arm;
use super::skills::ActionId;

/// One thing that happened, at `utime` (µs of sim time).
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct TraceEntry {
    pub utime: i64,
    #[serde(flatten)]
    pub step: TraceStep,
}

#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum TraceStep {
    /// A transition was taken; `event` is `None` for an eventless one, `targets` empty for a
    /// targetless one.
    Transition {
        source: String,
        targets: Vec<String>,
        event: Option<String>,
    },
    Enter {
        state: String,
    },
    Exit {
        state: String,
    },
    /// A skill was handed to the skills; `motion` is true for arm motion (move, jaw, insert, extract).
    ActionStarted {
        id: ActionId,
        action: String,
        arm: Option<Arm>,
        motion: bool,
    },
    /// A skill completed, raising `event` (queued as an external event).
    ActionCompleted {
        id: ActionId,
        event: String,
    },
    LockGranted {
        resource: String,
        arm: Arm,
    },
    LockQueued {
        resource: String,
        arm: Arm,
        place: usize,
    },
    LockReleased {
        resource: String,
        arm: Arm,
    },
    /// `<ps:coordinate>`: these arms' motions are reserved in space and time from now on.
    Coordinate {
        arms: Vec<Arm>,
    },
    /// A coordinated arm's command is held (not sent) while its reservation waits: `reason` says
    /// until when, or which arm's standing volume blocks it.
    MotionHeld {
        id: ActionId,
        arm: Arm,
        action: String,
        reason: String,
    },
    /// A held command was sent, `delay_utime` after it was asked for.
    MotionSent {
        id: ActionId,
        arm: Arm,
        action: String,
        delay_utime: i64,
    },
    /// A top-level `<final>` was reached: the run is over.
    Finished {
        state: String,
    },
    /// Nothing can happen any more: no enabled transition, no pending action, no queued event.
    Deadlock {
        active: Vec<String>,
    },
}

impl TraceEntry {
    /// The entry as the four plain fields of an `exec/event` message: (kind, source, target, event).
    /// A state entry puts the state in `target`, an exit in `source`, an action its id in `source`.
    pub fn fields(&self) -> (&'static str, String, String, String) {
        match &self.step {
            TraceStep::Transition {
                source,
                targets,
                event,
            } => (
                "transition",
                source.clone(),
                targets.join(" "),
                event.clone().unwrap_or_default(),
            ),
            TraceStep::Enter { state } => ("enter", String::new(), state.clone(), String::new()),
            TraceStep::Exit { state } => ("exit", state.clone(), String::new(), String::new()),
            TraceStep::ActionStarted { id, action, .. } => (
                "action_started",
                id.to_string(),
                action.clone(),
                String::new(),
            ),
            TraceStep::ActionCompleted { id, event } => (
                "action_completed",
                id.to_string(),
                String::new(),
                event.clone(),
            ),
            TraceStep::LockGranted { resource, arm } => (
                "lock_granted",
                resource.clone(),
                arm.to_string(),
                format!("{resource}.granted.{arm}"),
            ),
            TraceStep::LockQueued { resource, arm, .. } => (
                "lock_queued",
                resource.clone(),
                arm.to_string(),
                String::new(),
            ),
            TraceStep::LockReleased { resource, arm } => (
                "lock_released",
                resource.clone(),
                arm.to_string(),
                String::new(),
            ),
            TraceStep::Coordinate { arms } => (
                "coordinate",
                String::new(),
                arms.iter()
                    .map(Arm::to_string)
                    .collect::<Vec<_>>()
                    .join(" "),
                String::new(),
            ),
            TraceStep::MotionHeld {
                id, action, reason, ..
            } => (
                "motion_held",
                id.to_string(),
                action.clone(),
                reason.clone(),
            ),
            TraceStep::MotionSent {
                id,
                action,
                delay_utime,
                ..
            } => (
                "motion_sent",
                id.to_string(),
                action.clone(),
                format!("after {} ms", delay_utime / 1000),
            ),
            TraceStep::Finished { state } => {
                ("finished", String::new(), state.clone(), String::new())
            }
            TraceStep::Deadlock { active } => {
                ("deadlock", active.join(" "), String::new(), String::new())
            }
        }
    }
}

/// The most arms with a motion action outstanding at the same time, read from a trace.
pub fn max_concurrent_moving_arms(trace: &[TraceEntry]) -> usize {
    use std::collections::{BTreeMap, BTreeSet};
    let mut outstanding: BTreeMap<ActionId, Arm> = BTreeMap::new();
    let mut max = 0;
    for entry in trace {
        match &entry.step {
            TraceStep::ActionStarted {
                id,
                arm: Some(arm),
                motion: true,
                ..
            } => {
                outstanding.insert(*id, *arm);
                let arms: BTreeSet<Arm> = outstanding.values().copied().collect();
                max = max.max(arms.len());
            }
            TraceStep::ActionCompleted { id, .. } => {
                outstanding.remove(id);
            }
            _ => {}
        }
    }
    max
}

#[cfg(test)]
mod tests {
    use super::*;

    fn started(utime: i64, id: ActionId, arm: Arm, motion: bool) -> TraceEntry {
        TraceEntry {
            utime,
            step: TraceStep::ActionStarted {
                id,
                action: "move".into(),
                arm: Some(arm),
                motion,
            },
        }
    }

    fn completed(utime: i64, id: ActionId) -> TraceEntry {
        TraceEntry {
            utime,
            step: TraceStep::ActionCompleted {
                id,
                event: "x".into(),
            },
        }
    }

    #[test]
    fn concurrent_motion_is_counted_per_arm() {
        let sequential = [
            started(0, 1, Arm::PSM1, true),
            completed(5, 1),
            started(5, 2, Arm::PSM2, true),
            started(5, 3, Arm::PSM2, true),
            started(5, 4, Arm::PSM1, false),
            completed(9, 2),
        ];
        assert_eq!(max_concurrent_moving_arms(&sequential), 1);
        let parallel = [
            started(0, 1, Arm::PSM1, true),
            started(1, 2, Arm::PSM2, true),
        ];
        assert_eq!(max_concurrent_moving_arms(&parallel), 2);
    }

    #[test]
    fn fields_flatten_for_the_bus() {
        let e = TraceEntry {
            utime: 10,
            step: TraceStep::Transition {
                source: "a".into(),
                targets: vec!["b".into(), "c".into()],
                event: Some("PSM1.arrived".into()),
            },
        };
        assert_eq!(
            e.fields(),
            (
                "transition",
                "a".into(),
                "b c".into(),
                "PSM1.arrived".into()
            )
        );
        let json = serde_json::to_string(&e).unwrap();
        assert!(json.contains("\"kind\":\"transition\""), "{json}");
    }
}
