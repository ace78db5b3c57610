//! The executive on the bus: hears arm states, detections and the clock; runs the plan's statechart
//! with the sim skills; sends arm commands and capture requests; publishes every trace entry on
//! `exec/event` and, at the end, a `run.*` event; acknowledges each tick.

use std::collections::BTreeMap;
use std::sync::Arc;

use super::convert;
use super::sim_node::{ACK, CAPTURE, CLOCK, DETECTIONS, EXEC_EVENT};
use super::skills::SimSkills;
use super::view::{ArmView, DetectionSet, ExecCommand};
use crate::bus::{msg, LcmMessage};
use crate::exec::{Document, Interpreter, Status, TraceEntry, TraceStep};
use crate::world::arm::ArmCommand;

/// Patterns the executive listens to.
pub const EXEC_INPUTS: &[&str] = &[
    "PSM[0-9]+/(operating_state|measured_cp|jaw/measured_js)",
    "perception/detections",
    "sim/clock",
];
/// The executive's name in acks.
pub const PEER: &str = "executive";

#[derive(Default)]
struct ArmMessages {
    state: Option<msg::OperatingState>,
    cp: Option<msg::CartesianState>,
    jaw: Option<msg::JointState>,
}

/// The executive component's bus side.
pub struct ExecNode {
    plan: String,
    interpreter: Interpreter,
    skills: SimSkills,
    arms: BTreeMap<String, ArmMessages>,
    detections: Vec<DetectionSet>,
    clock: Option<msg::ClockTick>,
    /// utime of an outstanding capture request.
    look_requested: Option<i64>,
    started: bool,
    ended: bool,
    /// The last tick run (a tick published again is acknowledged again, not run again).
    last_tick: Option<i64>,
    pub bad_messages: u64,
}

impl ExecNode {
    pub fn new(plan: String, document: Arc<Document>, skills: SimSkills) -> Self {
        Self {
            plan,
            interpreter: Interpreter::new(document),
            skills,
            arms: BTreeMap::new(),
            detections: Vec::new(),
            clock: None,
            look_requested: None,
            started: false,
            ended: false,
            last_tick: None,
            bad_messages: 0,
        }
    }

    pub fn status(&self) -> &Status {
        self.interpreter.status()
    }

    pub fn active_states(&self) -> Vec<String> {
        self.interpreter.active_states()
    }

    /// Takes one message from the bus.
    pub fn handle(&mut self, channel: &str, data: &[u8]) {
        if let Err(reason) = self.try_handle(channel, data) {
            self.bad_messages += 1;
            tracing::warn!(channel, %reason, "executive dropped a message");
        }
    }

    fn try_handle(&mut self, channel: &str, data: &[u8]) -> Result<(), String> {
        let e = |e: crate::bus::DecodeError| e.to_string();
        if channel == CLOCK {
            self.clock = Some(msg::ClockTick::decode(data).map_err(e)?);
            return Ok(());
        }
        if channel == DETECTIONS {
            let list = msg::DetectionList::decode(data).map_err(e)?;
            self.detections.push(DetectionSet {
                request_utime: list.frame_utime,
                detections: list
                    .detections
                    .iter()
                    .map(convert::detection_from_msg)
                    .collect(),
            });
            return Ok(());
        }
        let (arm, verb) = channel
            .split_once('/')
            .ok_or_else(|| format!("unexpected channel `{channel}`"))?;
        let slot = self.arms.entry(arm.to_owned()).or_default();
        match verb {
            "operating_state" => slot.state = Some(msg::OperatingState::decode(data).map_err(e)?),
            "measured_cp" => slot.cp = Some(msg::CartesianState::decode(data).map_err(e)?),
            "jaw/measured_js" => slot.jaw = Some(msg::JointState::decode(data).map_err(e)?),
            _ => return Err(format!("unexpected channel `{channel}`")),
        }
        Ok(())
    }

    /// If the tick's clock has arrived (and, for an outstanding look, its detections), runs the
    /// executive for that tick and publishes its commands, events and ack. Returns whether it ran.
    pub fn step(&mut self, publish: &mut dyn FnMut(&str, Vec<u8>)) -> bool {
        let Some(clock) = self.clock.clone() else {
            return false;
        };
        // The join tick, or a tick published again (its ack was lost): acknowledge, do not run.
        let repeat = clock.tick < 0 || self.last_tick.is_some_and(|t| clock.tick <= t);
        if let (Some(requested), false) = (self.look_requested, repeat) {
            // The sim renders a capture at the tick after the request; its detections are used from
            // the tick after the frame (whenever they arrive, so separate processes agree), and from
            // two periods on they must be waited for.
            let answered = self
                .detections
                .iter()
                .any(|d| d.request_utime > requested && d.request_utime < clock.utime);
            if !answered && clock.utime >= requested + 2 * i64::from(clock.period_us) {
                return false;
            }
        }
        self.clock = None;
        let utime = clock.utime;
        if !repeat {
            self.last_tick = Some(clock.tick);
            if !self.ended {
                self.run_tick(utime, publish);
            }
        }
        let ack = msg::ClockAck {
            utime,
            tick: clock.tick,
            peer: PEER.into(),
        };
        publish(ACK, ack.encode());
        true
    }

    fn run_tick(&mut self, utime: i64, publish: &mut dyn FnMut(&str, Vec<u8>)) {
        let views: Vec<ArmView> = self
            .arms
            .iter()
            .filter_map(|(name, m)| {
                convert::arm_view(name, m.state.as_ref()?, m.cp.as_ref()?, m.jaw.as_ref()?)
            })
            .collect();
        // Detections answering the outstanding look: the first frame after the request.
        let mut fresh = None;
        if let Some(requested) = self.look_requested {
            if let Some(k) = self
                .detections
                .iter()
                .position(|d| d.request_utime > requested && d.request_utime < utime)
            {
                let mut set = self.detections.remove(k);
                set.request_utime = requested;
                fresh = Some(set);
                self.look_requested = None;
            }
        }
        // Frames of this tick or later (possible when perception is another process) wait their turn.
        self.detections.retain(|d| d.request_utime >= utime);
        let result = if !self.started {
            self.started = true;
            self.skills.observe(utime, &views, fresh);
            self.interpreter.start(&mut self.skills, utime).map(|_| ())
        } else {
            let done = self.skills.observe(utime, &views, fresh);
            self.deliver(utime, done)
        };
        let result = result.and_then(|()| {
            // Actions that ended at once (pick, assign) may start more such actions.
            loop {
                let more = self.skills.take_completions();
                if more.is_empty() || *self.interpreter.status() != Status::Running {
                    break Ok(());
                }
                self.deliver(utime, more)?;
            }
        });
        for command in self.skills.take_outbox() {
            self.publish_command(utime, command, publish);
        }
        for entry in self.interpreter.drain_trace() {
            publish(EXEC_EVENT, self.event(&entry).encode());
        }
        let end = match (result, self.interpreter.status()) {
            (Err(e), _) => Some(("run.stopped", e.to_string())),
            (Ok(()), Status::Running) => None,
            (Ok(()), Status::Finished { state }) if state == "done" => {
                Some(("run.finished", state.clone()))
            }
            (Ok(()), Status::Finished { state }) => {
                Some(("run.failed", format!("the plan ended in `{state}`")))
            }
            (Ok(()), Status::Deadlock { active }) => Some((
                "run.deadlock",
                format!("deadlock: active states {}", active.join(", ")),
            )),
            (Ok(()), other) => Some(("run.stopped", format!("{other:?}"))),
        };
        if let Some((event, reason)) = end {
            self.ended = true;
            let m = msg::ExecEvent {
                utime,
                plan: self.plan.clone(),
                source_state: String::new(),
                target_state: reason,
                event: event.into(),
                arm: String::new(),
            };
            publish(EXEC_EVENT, m.encode());
        }
    }

    fn deliver(
        &mut self,
        utime: i64,
        completions: Vec<(crate::exec::ActionId, crate::exec::Outcome)>,
    ) -> Result<(), crate::exec::ExecError> {
        if completions.is_empty() || *self.interpreter.status() != Status::Running {
            return Ok(());
        }
        self.interpreter
            .complete_all(&mut self.skills, utime, completions)
            .map(|_| ())
    }

    fn publish_command(
        &mut self,
        utime: i64,
        command: ExecCommand,
        publish: &mut dyn FnMut(&str, Vec<u8>),
    ) {
        match command {
            ExecCommand::Capture { request_utime } => {
                self.look_requested = Some(request_utime);
                let m = msg::CaptureRequest {
                    utime: request_utime,
                    requester: PEER.into(),
                };
                publish(CAPTURE, m.encode());
            }
            ExecCommand::Arm {
                arm,
                command_id,
                command,
            } => {
                let cartesian = |goal| msg::CartesianCommand {
                    utime,
                    command_id,
                    goal: convert::pose_to_msg(goal),
                };
                let joints = |q: &[f64]| msg::JointCommand {
                    utime,
                    command_id,
                    num_joints: q.len() as i32,
                    position: q.to_vec(),
                };
                let (verb, bytes) = match &command {
                    ArmCommand::MoveCp(g) => ("move_cp", cartesian(g).encode()),
                    ArmCommand::ServoCp(g) => ("servo_cp", cartesian(g).encode()),
                    ArmCommand::MoveJp(q) => ("move_jp", joints(q).encode()),
                    ArmCommand::ServoJp(q) => ("servo_jp", joints(q).encode()),
                    ArmCommand::JawMoveJp(j) => ("jaw/move_jp", joints(&[*j]).encode()),
                };
                publish(&format!("{arm}/{verb}"), bytes);
            }
        }
    }

    fn event(&self, entry: &TraceEntry) -> msg::ExecEvent {
        let (kind, source, target, event) = entry.fields();
        let arm = match &entry.step {
            TraceStep::ActionStarted { arm: Some(a), .. }
            | TraceStep::LockGranted { arm: a, .. }
            | TraceStep::LockQueued { arm: a, .. }
            | TraceStep::LockReleased { arm: a, .. } => a.to_string(),
            _ => String::new(),
        };
        msg::ExecEvent {
            utime: entry.utime,
            plan: self.plan.clone(),
            source_state: source,
            target_state: target,
            event: if event.is_empty() {
                kind.to_owned()
            } else {
                format!("{kind}:{event}")
            },
            arm,
        }
    }
}
