//! How long each throw takes an arm, as the parallel plan does it (`models/plans/parallel.scxml`):
//! locate (a look), select, approach the entry, insert, release, regrasp, close, pull most of the
//! way, let go, regrasp again, close, pull out. Predicted from what the executive perceived (the
//! throws' marks) and measured (the arm's joints), with the very goals the skills command (the same
//! functions: [`entry_goal`], [`insert_end_rad`], [`extract_end_rad`], `regrasp_on`) and the motion
//! law the sim's controller runs: `move_cp` and the jaw's `move_jp` by [`ArmKinematics::timing`] (the
//! warm-started IK and dVRK trapezoid), each costing its trapezoid in whole control periods (the
//! lockstep adds none: [`command_s`], as the debridement schedule counts them), a look
//! [`look_s`]; the needle streams by the same [`crate::skills::arc_stream::StreamArm::plan`] the
//! skills stream with, one `servo_cp` setpoint per control period: a stream of `k` setpoints ends
//! `k` periods after it starts (the first setpoint goes out with the start, the next each period
//! after, and the period after the last the skill reports it done).

use serde::Serialize;

use super::{entry_goal, extract_end_rad, insert_end_rad, SutureError, Suturing, APPROACH_RAD};
use crate::exec::ExtractUntil;
use crate::skills::arc_stream::ArcPath;
use crate::skills::coordination::{ArmKinematics, ArmStart, MotionGoal};
use crate::skills::schedule::model::{command_s, look_s, periods_s};
use crate::skills::sim_skills::{JAW_CLOSED_RAD, JAW_OPEN_RAD};
use crate::skills::suture_params::NeedleGrasp;

/// One throw's predicted time on one arm.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ThrowTime {
    /// The throw, counted from 1 at the first end of the wound.
    pub throw: usize,
    /// Each step (named as the plan's states, without the arm) and its predicted time (s).
    pub steps: Vec<(&'static str, f64)>,
    /// Their sum (s).
    pub duration_s: f64,
}

/// Where an arm stands between two throws of a prediction, and how it holds its needle.
#[derive(Debug, Clone, Copy)]
pub(super) struct ArmAt {
    at: ArmStart,
    grasp: NeedleGrasp,
}

impl Suturing {
    /// Where arm `i` stands now, for a prediction: its measured joints (else the joints its commands
    /// so far end at), the jaws closed on the needle it holds, and that needle's grasp.
    pub(super) fn prediction_start(&self, i: usize) -> Result<ArmAt, SutureError> {
        let (_, grasp) = self.held_needle(i)?;
        let view = self.arms[i].view.as_ref();
        let joints = view
            .and_then(|v| v.measured_js)
            .or(self.arms[i].q)
            .ok_or(SutureError::NoJointState)?;
        Ok(ArmAt {
            at: ArmStart {
                joints,
                // The jaws hold the needle: closed on it (the scene's start grasp, or the plan's
                // last close), measured wider where the needle stops them.
                jaw_setpoint_rad: JAW_CLOSED_RAD,
                jaw_measured_rad: view.map_or(JAW_CLOSED_RAD, |v| v.jaw_measured_rad),
            },
            grasp,
        })
    }

    /// Arm `i`'s throws from slot `from` to the last, in order, each from where the one before
    /// leaves the arm, the first from `start`. Stops at the first throw the arm could not do (with
    /// why): an unreachable goal, a stream that would flip an IK branch, no regrasp it can draw out.
    pub(super) fn predict_throws(
        &self,
        i: usize,
        kinematics: &ArmKinematics,
        start: ArmAt,
        from: usize,
    ) -> (Vec<ThrowTime>, Option<SutureError>) {
        let mut at = start;
        let mut out = Vec::new();
        for slot in from..self.slots.len() {
            match self.predict_throw(i, kinematics, slot, &mut at) {
                Ok(t) => out.push(t),
                Err(e) => return (out, Some(e)),
            }
        }
        (out, None)
    }

    /// One throw (slot `slot`) from `at`; leaves `at` where the throw ends.
    fn predict_throw(
        &self,
        i: usize,
        kinematics: &ArmKinematics,
        slot: usize,
        at: &mut ArmAt,
    ) -> Result<ThrowTime, SutureError> {
        let (k, _) = self.held_needle(i)?;
        let needle = &self.needles[k];
        let radius = needle.radius_m;
        let arc = self.slots[slot]
            .0
            .throw(slot + 1)
            .ok_or(SutureError::MarksUnseen { throw: slot + 1 })?
            .arc(self.radius_for(i))?;
        let stream = self.stream_arm(i);
        let mut steps: Vec<(&'static str, f64)> = vec![("locate", look_s()), ("select", 0.0)];
        let mut state = at.at;
        let motion = |state: &mut ArmStart, goal: MotionGoal, label: &str| {
            let t = kinematics.timing(state, &goal, label)?;
            *state = t.end;
            Ok::<f64, SutureError>(command_s(&t))
        };
        // A needle stream: one setpoint per control period, the arm left at the last one's joints.
        let streamed = |state: &mut ArmStart, path: &ArcPath| {
            let planned = stream.plan(path, &state.joints)?;
            state.joints = planned.joints.last().copied().unwrap_or(state.joints);
            Ok::<f64, SutureError>(periods_s(planned.setpoints.len() as u64))
        };
        let entry = entry_goal(&arc, &at.grasp, arc.radius_m);
        steps.push((
            "approach",
            motion(&mut state, MotionGoal::MoveCp(entry), "entry")?,
        ));
        let insert = ArcPath {
            arc: arc.clone(),
            jaw_from_needle: at.grasp.jaw_from_needle(radius),
            from_rad: -APPROACH_RAD,
            to_rad: insert_end_rad(&arc, &at.grasp),
        };
        steps.push(("insert", streamed(&mut state, &insert)?));
        let mut progress = insert.to_rad;
        let mut grasp = at.grasp;
        let pulls = [
            (
                ExtractUntil::Partial,
                ["release", "regrasp", "regrasp_close", "pull_most"],
            ),
            (
                ExtractUntil::Out,
                ["let_go", "regrasp_again", "regrasp_again_close", "pull_out"],
            ),
        ];
        for (until, [open, regrasp, close, pull]) in pulls {
            steps.push((
                open,
                motion(&mut state, MotionGoal::JawMoveJp(JAW_OPEN_RAD), "open")?,
            ));
            let (goal, g) = self.regrasp_on(
                i,
                &state.joints,
                radius,
                &needle.insert_grasp,
                &arc,
                progress,
            )?;
            steps.push((
                regrasp,
                motion(&mut state, MotionGoal::MoveCp(goal), "needle")?,
            ));
            steps.push((
                close,
                motion(&mut state, MotionGoal::JawMoveJp(JAW_CLOSED_RAD), "closed")?,
            ));
            let path = ArcPath {
                arc: arc.clone(),
                jaw_from_needle: g.jaw_from_needle(radius),
                from_rad: progress,
                to_rad: extract_end_rad(&arc, until, &needle.insert_grasp),
            };
            steps.push((pull, streamed(&mut state, &path)?));
            progress = path.to_rad;
            grasp = g;
        }
        *at = ArmAt { at: state, grasp };
        let duration_s = steps.iter().map(|(_, s)| s).sum();
        Ok(ThrowTime {
            throw: slot + 1,
            steps,
            duration_s,
        })
    }
}

/// One arm's block of a balanced split.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ArmBlock {
    pub arm: String,
    /// Its throws (from 1 at the first end), in order.
    pub throws: Vec<usize>,
    /// The block's predicted time from the split (s).
    pub predicted_s: f64,
    /// Each throw's predicted time.
    pub throw_times: Vec<ThrowTime>,
}

/// What `<ps:assign split="balanced">` chose and predicted, as `parsurg run --json` reports it
/// (`predicted_completion_time_s`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ThrowSplitReport {
    /// Sim time of the split, from the plan's start (s).
    pub start_s: f64,
    /// The longest block's predicted time (s).
    pub predicted_makespan_s: f64,
    /// `start_s + predicted_makespan_s`: the plan's predicted completion time.
    pub predicted_completion_time_s: f64,
    /// The even split's (`ps:assign`'s default) predicted makespan (s), if every arm can do its block.
    pub even_makespan_s: Option<f64>,
    /// The least predicted makespan of the other splits (s), if any other can be done.
    pub runner_up_makespan_s: Option<f64>,
    /// Splits compared (every one: the chosen is the model's best).
    pub splits_tried: u64,
    /// The arms in the order they stand along the wound, each with its block.
    pub arms: Vec<ArmBlock>,
}
