//! The suturing skills' needle streams: `insert` and `extract` as one `servo_cp` setpoint per control
//! period along the throw's circle, ending when the last is reached or the arm faults.

use std::collections::VecDeque;

use nalgebra::Isometry3;

use super::{
    entry_goal, extract_end_rad, insert_end_rad, SutureError, Suturing, APPROACH_RAD, AT_APPROACH_M,
};
use crate::arm_api::{ArmCommand, OperatingState};
use crate::exec::{ActionId, Arm, ExtractUntil, Outcome};
use crate::skills::arc_stream::ArcPath;
use crate::skills::view::ExecCommand;

/// One running `insert` or `extract`.
#[derive(Debug, Clone)]
pub(super) struct Stream {
    id: ActionId,
    arm: usize,
    needle: usize,
    setpoints: VecDeque<(Isometry3<f64>, f64)>,
    first_command_id: i64,
    end: StreamEnd,
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum StreamEnd {
    Inserted,
    Partial,
    Out,
}

impl Stream {
    /// The arm (index) streaming.
    #[cfg(test)]
    pub(super) fn arm(&self) -> usize {
        self.arm
    }
}

impl Suturing {
    /// Starts `insert` (tip from the approach pose until it is out of the exit, as far past it as the
    /// jaws stay clear of the entry) or `extract` (on along the arc). Sends the first setpoint.
    pub fn start_stream(
        &mut self,
        id: ActionId,
        arm: Arm,
        extract: Option<ExtractUntil>,
        next_command_id: &mut i64,
        outbox: &mut Vec<ExecCommand>,
    ) -> Result<(), SutureError> {
        let i = self.arm_index(arm)?;
        let (k, grasp) = self.held_needle(i)?;
        let radius = self.needles[k].radius_m;
        let (arc, from, to, end) = match extract {
            None => {
                let (_, arc) = self.arms[i]
                    .current
                    .clone()
                    .ok_or(SutureError::NoCurrentThrow(arm))?;
                let expected = entry_goal(&arc, &grasp, radius);
                let off = (self.tip(i)?.translation.vector - expected.translation.vector).norm();
                if off > AT_APPROACH_M {
                    return Err(SutureError::NotAtApproach { arm, off_m: off });
                }
                let to = insert_end_rad(&arc, &grasp);
                (arc, -APPROACH_RAD, to, StreamEnd::Inserted)
            }
            Some(until) => {
                let (_, arc, p) = self.needles[k]
                    .in_throw
                    .clone()
                    .ok_or(SutureError::NeedleNotInTissue(arm))?;
                let to = extract_end_rad(&arc, until, &self.needles[k].insert_grasp);
                let end = match until {
                    ExtractUntil::Partial => StreamEnd::Partial,
                    ExtractUntil::Out => StreamEnd::Out,
                };
                (arc, p, to, end)
            }
        };
        let path = ArcPath {
            arc,
            jaw_from_needle: grasp.jaw_from_needle(radius),
            from_rad: from,
            to_rad: to,
        };
        let q0 = self.arms[i].q.ok_or(SutureError::NoJointState)?;
        let plan = self.stream_arm(i).plan(&path, &q0)?;
        tracing::debug!(
            %arm,
            from_rad = from,
            to_rad = to,
            periods = plan.setpoints.len(),
            "needle stream"
        );
        if let Some(q) = plan.joints.last() {
            self.arms[i].q = Some(*q);
        }
        let mut stream = Stream {
            id,
            arm: i,
            needle: k,
            setpoints: plan.setpoints.into_iter().zip(plan.progress_rad).collect(),
            first_command_id: *next_command_id,
            end,
        };
        if end == StreamEnd::Inserted {
            let slot = self.arms[i].current.as_ref().map(|c| c.0).unwrap_or(0);
            self.needles[k].in_throw = Some((slot, path.arc.clone(), from));
        }
        self.send_next(&mut stream, next_command_id, outbox);
        self.streams.push(stream);
        Ok(())
    }

    fn send_next(
        &mut self,
        s: &mut Stream,
        next_command_id: &mut i64,
        outbox: &mut Vec<ExecCommand>,
    ) {
        if let Some((goal, p)) = s.setpoints.pop_front() {
            let command_id = *next_command_id;
            *next_command_id += 1;
            outbox.push(ExecCommand::Arm {
                arm: self.arms[s.arm].arm.to_string(),
                command_id,
                command: ArmCommand::ServoCp(goal),
            });
            if let Some(t) = &mut self.needles[s.needle].in_throw {
                t.2 = p;
            }
        }
    }

    /// Whether a stream is running (it sends a setpoint every control period).
    pub fn streaming(&self) -> bool {
        !self.streams.is_empty()
    }

    /// One tick of the running streams: the next setpoint of each, or its end. Returns what ended.
    pub fn tick(
        &mut self,
        next_command_id: &mut i64,
        outbox: &mut Vec<ExecCommand>,
    ) -> Vec<(ActionId, Outcome)> {
        let mut done = Vec::new();
        for mut s in std::mem::take(&mut self.streams) {
            let view = self.arms[s.arm].view.clone();
            if let Some(v) = view.filter(|v| {
                v.operating_state == OperatingState::Fault && v.command_id >= s.first_command_id
            }) {
                let reason = v.fault.unwrap_or_else(|| "arm fault".into());
                done.push((s.id, Outcome::Fault(reason)));
                continue;
            }
            if s.setpoints.is_empty() {
                self.finish(&s);
                done.push((s.id, Outcome::Done));
            } else {
                self.send_next(&mut s, next_command_id, outbox);
                self.streams.push(s);
            }
        }
        done
    }

    fn finish(&mut self, s: &Stream) {
        if s.end == StreamEnd::Out {
            if let Some((slot, _, _)) = self.needles[s.needle].in_throw.take() {
                self.slots[slot].1 = true;
            }
        }
    }
}
