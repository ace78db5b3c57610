//! A trial's outcome: the JSON summary `parsurg run` and `parsurg sim` print (a contract), built from
//! the sim's state and how the lockstep loop ended, and its `sim/trial` message.

use std::time::Duration;

use crate::experiment::TrialResult;
use crate::world::sim::Sim;
use crate::world::Layout;
use crate::world::Task;

/// How the executive's run of the plan ended (its last `exec/event`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RunEnd {
    /// The plan reached its `done` final state.
    Finished,
    /// The plan reached another final state.
    Failed,
    /// Nothing could happen any more.
    Deadlock,
    /// A skill or the engine stopped the run with an error.
    Stopped,
}

/// How the lockstep loop ended.
#[derive(Debug, Clone, PartialEq)]
pub enum Ending {
    /// The executive's run ended (its `RUN_*` event) at sim time `utime`; `reason` is empty when it
    /// finished.
    Plan {
        end: RunEnd,
        reason: String,
        utime: i64,
    },
    /// The scene's sim-time limit was reached.
    Timeout,
    /// These peers did not acknowledge `tick` within the deadline.
    PeerLost {
        peers: Vec<String>,
        tick: i64,
        utime: i64,
        waited: Duration,
    },
    /// SIGINT (Ctrl-C), SIGTERM or SIGHUP arrived at `tick`.
    Interrupted { tick: i64, utime: i64 },
}

/// What the summary is made of besides the sim.
pub struct SummaryInputs<'a> {
    pub layout: &'a Layout,
    pub plan: String,
    pub seed: u64,
    pub ending: &'a Ending,
    /// The executive's active states when the loop ended (named in a timeout's failure).
    pub active_states: Vec<String>,
    pub max_concurrent_moving_arms: usize,
    /// The executive's first schedule, for a scheduled plan.
    pub schedule: Option<crate::skills::sim_skills::ScheduleReport>,
    /// The executive's balanced throw split, for a plan with `assign split="balanced"`.
    pub throw_split: Option<crate::skills::suturing::ThrowSplitReport>,
}

/// The outcome of a trial whose sim is `sim` (settled, if the plan ended): what `parsurg run` prints
/// (a contract: scripts read these fields).
pub fn summarize(sim: &Sim, inputs: SummaryInputs<'_>) -> TrialResult {
    let layout = inputs.layout;
    let pieces_total = layout.pieces.len();
    let throws_total = layout.throws.len();
    let pieces_in_bowl = sim.pieces_in_bowl();
    let throws_completed = sim.throws_completed();
    let work_done = match layout.task {
        Task::Debridement => pieces_in_bowl == pieces_total,
        Task::Mts => throws_completed == throws_total,
    };
    let (completion_utime, failure) = match inputs.ending {
        Ending::Plan {
            end: RunEnd::Finished,
            utime,
            ..
        } if work_done => (*utime, None),
        Ending::Plan {
            end: RunEnd::Finished,
            utime,
            ..
        } => (
            *utime,
            Some(match layout.task {
                Task::Debridement => format!(
                    "the plan finished with {pieces_in_bowl} of {pieces_total} pieces in the bowl"
                ),
                Task::Mts => format!(
                    "the plan finished with {throws_completed} of {throws_total} throws completed"
                ),
            }),
        ),
        Ending::Plan { reason, utime, .. } => (*utime, Some(reason.clone())),
        Ending::Timeout => (
            sim.utime(),
            Some(format!(
                "timeout after {} s of sim time; active states: {}",
                layout.timeout_s,
                inputs.active_states.join(", ")
            )),
        ),
        Ending::PeerLost {
            peers,
            tick,
            utime,
            waited,
        } => (
            *utime,
            Some(format!(
                "peer {} missed its deadline: no ack of tick {tick} within {} s (the process died or \
                 its messages are lost)",
                peers
                    .iter()
                    .map(|p| format!("`{p}`"))
                    .collect::<Vec<_>>()
                    .join(", "),
                waited.as_secs_f64()
            )),
        ),
        Ending::Interrupted { tick, utime } => (
            *utime,
            Some(format!(
                "interrupted ({}) at tick {tick}",
                super::interrupt::signal_name().unwrap_or("SIGINT")
            )),
        ),
    };
    TrialResult {
        task: layout.task,
        plan: inputs.plan,
        seed: inputs.seed,
        success: failure.is_none(),
        completion_time_s: completion_utime as f64 / 1e6,
        collisions: count(sim.collisions().len()),
        pieces_in_bowl: count(pieces_in_bowl),
        pieces_total: count(pieces_total),
        throws_completed: count(throws_completed),
        throws_total: count(throws_total),
        max_concurrent_moving_arms: count(inputs.max_concurrent_moving_arms),
        failure,
        wall_time_s: None,
        sim_time_s: sim.time_s(),
        predicted_completion_time_s: inputs
            .schedule
            .as_ref()
            .map(|s| s.predicted_completion_time_s)
            .or(inputs
                .throw_split
                .as_ref()
                .map(|s| s.predicted_completion_time_s)),
        lower_bound_s: inputs.schedule.as_ref().map(|s| s.lower_bound_completion_s),
        schedule: inputs.schedule,
    }
}

/// A count as the outcome holds it (counts of pieces, throws, arms, collisions: far below `u32::MAX`).
fn count(n: usize) -> u32 {
    u32::try_from(n).unwrap_or(u32::MAX)
}
