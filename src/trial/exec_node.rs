//! The executive on the bus: hears arm states, detections and the clock; runs the plan's statechart
//! with the sim skills; sends arm commands and capture requests; publishes every trace entry on
//! `exec/event` and, at the end, a `run.*` event; acknowledges each tick.

use std::collections::BTreeMap;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;

use super::channels::{ArmMessage, Message, ACK, CAPTURE, EXEC_EVENT};
use super::convert;
use super::summary::RunEnd;
use super::wake::{LockstepMode, TickFacts, Wake, WakeOn};
use crate::bus::{msg, LcmMessage};
use crate::exec::{ActionId, Document, ExecError, Interpreter, Outcome, Status};
use crate::skills::sim_skills::SimSkills;
use crate::skills::view::{ArmView, DetectionSet, ExecCommand};

/// The executive's name in acks.
pub const PEER: &str = "executive";

/// Ticks at which an executive acking every tick sent something although the wake it would have
/// slept on did not cover the tick (counted over the process; a sleeping executive would have missed
/// them, so this stays 0 unless the wake logic is wrong — the trial tests check it).
pub static WAKE_MISSES: AtomicU64 = AtomicU64::new(0);

#[derive(Default)]
struct ArmMessages {
    state: Option<msg::OperatingState>,
    cp: Option<msg::CartesianState>,
    jaw: Option<msg::JointState>,
    js: Option<msg::JointState>,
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
    /// Sleeping, or acking every tick.
    mode: LockstepMode,
    /// What the last ack said the executive waits for (sleeping: the ticks it runs at).
    wake: Wake,
    /// Acking every tick: the wake it would have slept on (checked against what each tick sends).
    would_sleep_on: Wake,
    /// Ticks slept through.
    pub slept_ticks: u64,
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
            mode: LockstepMode::default(),
            wake: Wake::NextTick,
            would_sleep_on: Wake::NextTick,
            slept_ticks: 0,
            bad_messages: 0,
        }
    }

    /// Sleeps between the ticks it needs (the default), or runs and acks every tick.
    pub fn set_lockstep(&mut self, mode: LockstepMode) {
        self.mode = mode;
    }

    pub fn status(&self) -> &Status {
        self.interpreter.status()
    }

    /// The first schedule the skills solved (a plan with `ps:schedule`).
    pub fn schedule_report(&self) -> Option<crate::skills::sim_skills::ScheduleReport> {
        self.skills.schedule_report()
    }

    /// The balanced throw split the skills chose (a plan with `assign split="balanced"`).
    pub fn throw_split_report(&self) -> Option<crate::skills::suturing::ThrowSplitReport> {
        self.skills.throw_split_report()
    }

    pub fn active_states(&self) -> Vec<String> {
        self.interpreter.active_states()
    }

    /// Takes one message from the bus.
    pub fn handle(&mut self, message: &Message) {
        match message {
            Message::Clock(clock) => self.clock = Some(clock.clone()),
            Message::Detections(list) => self.detections.push(convert::detection_set(list)),
            Message::Arm { arm, message } => {
                let slot = self.arms.entry(arm.clone()).or_default();
                match message {
                    ArmMessage::OperatingState(m) => slot.state = Some(m.clone()),
                    ArmMessage::MeasuredCp(m) => slot.cp = Some(m.clone()),
                    ArmMessage::JawMeasuredJs(m) => slot.jaw = Some(m.clone()),
                    ArmMessage::MeasuredJs(m) => slot.js = Some(m.clone()),
                    other => self.unexpected(other),
                }
            }
            other => self.unexpected(other),
        }
    }

    fn unexpected(&mut self, message: &dyn std::fmt::Debug) {
        self.bad_messages += 1;
        tracing::warn!(
            ?message,
            "executive dropped a message it does not listen to"
        );
    }

    /// What the tick of `clock` shows the executive's wake can depend on: the arms' operating states
    /// it heard (they come before the clock). Its wakes never name a channel.
    fn tick_facts<'a>(&'a self, clock: &msg::ClockTick) -> TickFacts<'a> {
        TickFacts {
            utime: clock.utime,
            arms: self
                .arms
                .iter()
                .filter_map(|(arm, m)| {
                    let s = m.state.as_ref()?;
                    Some((
                        arm.as_str(),
                        s.command_id,
                        s.state == msg::OperatingState::BUSY,
                    ))
                })
                .collect(),
            channels: Vec::new(),
        }
    }

    /// What the executive waits for after running the tick at `utime`: the arm commands and the look
    /// in flight (a look's detections are used from two periods after the request, see
    /// [`Self::step`]) and the time of the first command held for its schedule, or nothing once the
    /// run has ended; the next tick if the skills cannot say.
    fn next_wake(&self, utime: i64, period_us: i64) -> Wake {
        let on = |at_utime, arms| {
            Wake::On(WakeOn {
                at_utime,
                arms,
                channels: Vec::new(),
            })
        };
        if self.ended {
            return on(-1, Vec::new()).capped(utime);
        }
        let Some(waits) = self.skills.waits() else {
            return Wake::NextTick;
        };
        let look_utime = match self.look_requested {
            Some(requested) => Some(requested + 2 * period_us),
            None if waits.looking => return Wake::NextTick,
            None => None,
        };
        let at_utime = look_utime.into_iter().chain(waits.until_utime).min();
        on(at_utime.unwrap_or(-1), waits.arms).capped(utime)
    }

    /// If the tick's clock has arrived (and, for an outstanding look, its detections), runs the
    /// executive for that tick and publishes its commands, events and ack. Returns whether it ran.
    /// Sleeping, a tick its last ack's wake does not cover is taken without running or acking: the
    /// skills would do nothing at it (`SimSkills::waits`), and the arm states it shows are kept.
    pub fn step(&mut self, publish: &mut dyn FnMut(&str, Vec<u8>)) -> bool {
        let Some(clock) = self.clock.clone() else {
            return false;
        };
        // The join tick, or a tick published again (its ack was lost): acknowledge, do not run.
        let repeat = clock.tick < 0 || self.last_tick.is_some_and(|t| clock.tick <= t);
        if !repeat && self.mode == LockstepMode::Sleep && !self.wake.due(&self.tick_facts(&clock)) {
            self.clock = None;
            self.slept_ticks += 1;
            return false;
        }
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
            let would_wake = self.would_sleep_on.due(&self.tick_facts(&clock));
            self.last_tick = Some(clock.tick);
            let mut sent = 0;
            if !self.ended {
                self.run_tick(utime, &mut |channel, bytes| {
                    sent += 1;
                    publish(channel, bytes)
                });
            }
            let next = self.next_wake(utime, i64::from(clock.period_us));
            match self.mode {
                LockstepMode::Sleep => self.wake = next,
                LockstepMode::EveryTick => {
                    if sent > 0 && !would_wake {
                        WAKE_MISSES.fetch_add(1, Ordering::Relaxed);
                        tracing::error!(
                            tick = clock.tick,
                            sent,
                            wake = ?self.would_sleep_on,
                            "the executive acted at a tick its wake did not cover"
                        );
                    }
                    self.would_sleep_on = next;
                }
            }
        }
        let ack = convert::clock_ack(&clock, PEER, &self.wake);
        publish(ACK, ack.encode());
        true
    }

    fn run_tick(&mut self, utime: i64, publish: &mut dyn FnMut(&str, Vec<u8>)) {
        let views: Vec<ArmView> = self
            .arms
            .iter()
            .filter_map(|(name, m)| {
                let (state, cp, jaw) = (m.state.as_ref()?, m.cp.as_ref()?, m.jaw.as_ref()?);
                convert::arm_view(name, state, cp, jaw, m.js.as_ref())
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
        let mut run_end = run_end(result, self.interpreter.status());
        // Coordinated arms: which can no longer move, and reservations that can never be granted
        // (a detour the plan allows may still break them: its command goes out with this tick's).
        if self.skills.coordinating()
            && run_end.is_none()
            && *self.interpreter.status() == Status::Running
        {
            self.skills
                .finish_arms(&self.interpreter.arms_that_may_move());
            if let Some(deadlock) = self.skills.coordination_deadlock() {
                run_end = Some((RunEnd::Deadlock, String::new(), deadlock.to_string()));
            }
        }
        for command in self.skills.take_outbox() {
            self.publish_command(utime, command, publish);
        }
        for entry in self.interpreter.drain_trace() {
            publish(EXEC_EVENT, convert::exec_event(&self.plan, &entry).encode());
        }
        for entry in self.skills.take_notes() {
            publish(EXEC_EVENT, convert::exec_event(&self.plan, &entry).encode());
        }
        if let Some((end, final_state, reason)) = run_end {
            self.ended = true;
            let m = convert::run_end_event(utime, &self.plan, end, final_state, reason);
            publish(EXEC_EVENT, m.encode());
        }
    }

    fn deliver(
        &mut self,
        utime: i64,
        completions: Vec<(ActionId, Outcome)>,
    ) -> Result<(), ExecError> {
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
                // Arms that look in the same tick share one capture: the sim takes one per peer
                // per tick, and the frame answers every look asked for up to it.
                // (A request is made at the tick's time, and answered ones are cleared before the
                // tick's commands: an equal outstanding one was asked for in this tick.)
                let again = self.look_requested == Some(request_utime);
                self.look_requested = Some(request_utime);
                if !again {
                    let m = convert::capture_request(request_utime, PEER);
                    publish(CAPTURE, m.encode());
                }
            }
            ExecCommand::Arm {
                arm,
                command_id,
                command,
            } => {
                let m = convert::arm_command_to_msg(utime, command_id, &command);
                publish(&m.verb().channel(&arm), m.encode());
            }
        }
    }
}

/// How the run ended, if it did: (end, final state, reason).
fn run_end(result: Result<(), ExecError>, status: &Status) -> Option<(RunEnd, String, String)> {
    Some(match (result, status) {
        (Err(e), _) => (RunEnd::Stopped, String::new(), e.to_string()),
        (Ok(()), Status::Running) => return None,
        (Ok(()), Status::Finished { state }) if state == "done" => {
            (RunEnd::Finished, state.clone(), String::new())
        }
        (Ok(()), Status::Finished { state }) => (
            RunEnd::Failed,
            state.clone(),
            format!("the plan ended in `{state}`"),
        ),
        (Ok(()), Status::Deadlock { active }) => (
            RunEnd::Deadlock,
            String::new(),
            format!("deadlock: active states {}", active.join(", ")),
        ),
        (Ok(()), other) => (RunEnd::Stopped, String::new(), format!("{other:?}")),
    })
}
