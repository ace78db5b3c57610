//! The executive's gate for coordinated arms: every motion command of such an arm (`move_cp`,
//! `move_jp`, jaw `move_jp`) is predicted from where the arm is — its measured joints and jaw, the
//! jaw setpoint the executive last commanded, or the predicted end of a motion it was granted and
//! has not finished — and requested from the [`Reservations`]; the command is held (not sent) until
//! the grant's start, and a blocked request is retried every control period. `servo_*` streams are
//! not predicted: the skills refuse them on a coordinated arm.

use std::collections::VecDeque;

use super::predict::{ArmKinematics, ArmStart, MotionGoal, PredictedMotion};
use super::reservations::{Blocker, Deadlock, Decision, Grant, Reservations, Wait};
use crate::arm_api::ArmCommand;

/// A command the skills would send, with what the gate needs to say about it.
#[derive(Debug, Clone, PartialEq)]
pub struct GatedCommand {
    /// The plan action it belongs to.
    pub action_id: u64,
    /// The action as the trace writes it (`move PSM1 above_bowl`): the motion's label.
    pub label: String,
    pub command_id: i64,
    pub command: ArmCommand,
}

/// What happened to a command at the gate.
#[derive(Debug, Clone, PartialEq)]
pub enum GateEvent {
    /// Not sent now: waiting for its start (`until_utime`) or blocked (`blocked_by`).
    Held {
        arm: String,
        command: GatedCommand,
        reason: String,
    },
    /// Sent after being held `delay_utime`.
    Sent {
        arm: String,
        command: GatedCommand,
        delay_utime: i64,
    },
    /// The arm would refuse the command (unreachable goal, joint limits): never sent.
    Refused {
        arm: String,
        command: GatedCommand,
        reason: String,
    },
}

#[derive(Debug)]
struct Requested {
    command: GatedCommand,
    asked_utime: i64,
    motion: PredictedMotion,
    blocked_by: Vec<Blocker>,
}

/// How long a blocked request waits before an arm that blocks it, asking for its next motion,
/// first steps aside for it (see [`MotionGate::set_step_aside`]). A policy of the executive, not a
/// physical parameter: longer than the holds the reservations give at a shared place (0.1–0.7 s
/// at the bowl), so only a request that no ordinary hold resolves — an arm starved by a neighbour
/// whose every granted motion ends in its way again — gets priority.
pub const PATIENCE_UTIME: i64 = 1_000_000;

/// The first command id of the gate's own commands (steps aside): far above any the skills use.
const OWN_COMMAND_IDS: i64 = 1 << 48;

#[derive(Debug)]
struct ArmGate {
    kinematics: ArmKinematics,
    /// Where the arm may step aside for a starved arm, in order of preference: (label, command).
    aside: Vec<(String, ArmCommand)>,
    /// The jaw goal last commanded (where the next jaw move starts).
    jaw_setpoint_rad: f64,
    /// The predicted end of the last granted motion and when it is reached.
    last_end: Option<(ArmStart, i64)>,
    /// Commands behind the arm's outstanding request (one request per arm at a time).
    queue: VecDeque<(GatedCommand, i64)>,
    /// A request no delay could make safe yet.
    blocked: Option<Requested>,
    /// Granted, to be sent at `start_utime`: (command, asked at, grant).
    granted: VecDeque<(GatedCommand, i64, Grant)>,
    finished: bool,
}

/// The coordinated arms, their reservations and their held commands.
#[derive(Debug)]
pub struct MotionGate {
    arms: Vec<ArmGate>,
    reservations: Reservations,
    /// Commands due now, per arm name, in the order they became due.
    due: Vec<(String, GatedCommand)>,
    events: Vec<GateEvent>,
    /// Commands that already made a detour, with its label (one to each place: a second there
    /// would not change what blocks them).
    detoured: Vec<(i64, String)>,
    /// The next id for a command of the gate's own.
    next_own_id: i64,
}

fn goal_of(command: &ArmCommand) -> Option<MotionGoal> {
    match command {
        ArmCommand::MoveCp(pose) => Some(MotionGoal::MoveCp(*pose)),
        ArmCommand::MoveJp(q) => Some(MotionGoal::MoveJp(*q)),
        ArmCommand::JawMoveJp(rad) => Some(MotionGoal::JawMoveJp(*rad)),
        ArmCommand::ServoCp(_) | ArmCommand::ServoJp(_) => None,
    }
}

impl MotionGate {
    /// A gate keeping the arms' predicted bodies `margin_m` apart.
    pub fn new(margin_m: f64) -> Self {
        Self {
            arms: Vec::new(),
            reservations: Reservations::new(margin_m),
            due: Vec::new(),
            events: Vec::new(),
            detoured: Vec::new(),
            next_own_id: OWN_COMMAND_IDS,
        }
    }

    /// The places `arm` may step aside to, in order of preference, when it blocks a request that
    /// has waited [`PATIENCE_UTIME`]: before its next `move_cp`/`move_jp` is asked for, the arm
    /// goes to the first of them from which the starved request can be granted at once (both
    /// reserved as usual), then asks for its own motion from there. Without places, it never does.
    pub fn set_step_aside(&mut self, arm: &str, places: Vec<(String, ArmCommand)>) {
        if let Some(i) = self.index(arm) {
            self.arms[i].aside = places;
        }
    }

    fn index(&self, arm: &str) -> Option<usize> {
        self.arms.iter().position(|a| a.kinematics.name == arm)
    }

    pub fn coordinates(&self, arm: &str) -> bool {
        self.index(arm).is_some()
    }

    /// Adds an arm standing at `at` (what the executive measured); an arm already there stays.
    pub fn add_arm(&mut self, kinematics: ArmKinematics, at: ArmStart) {
        if self.coordinates(&kinematics.name) {
            return;
        }
        let hold = kinematics.hold(&at);
        // The arm's name is new to the reservations (checked above).
        let _ =
            self.reservations
                .add_arm(&kinematics.name, hold, "its place when coordination began");
        self.arms.push(ArmGate {
            kinematics,
            aside: Vec::new(),
            jaw_setpoint_rad: at.jaw_setpoint_rad,
            last_end: None,
            queue: VecDeque::new(),
            blocked: None,
            granted: VecDeque::new(),
            finished: false,
        });
    }

    /// Takes a motion command of a coordinated arm at `now_utime`; `measured` is the arm as last
    /// measured (joints, jaw; the setpoint is the gate's own). A `servo_*` command is refused.
    pub fn submit(
        &mut self,
        now_utime: i64,
        arm: &str,
        command: GatedCommand,
        measured: impl Fn(&str) -> Option<ArmStart>,
    ) {
        let Some(i) = self.index(arm) else { return };
        self.arms[i].queue.push_back((command, now_utime));
        self.pump(i, now_utime, &measured);
        self.release(now_utime);
    }

    /// One control period: forgets the past, retries blocked requests, asks for queued commands,
    /// and makes due every granted command whose start has come.
    pub fn tick(&mut self, now_utime: i64, measured: impl Fn(&str) -> Option<ArmStart>) {
        self.reservations.forget_before(now_utime);
        for grant in self.reservations.retry_pending(now_utime) {
            if let Some(i) = self.index(&grant.arm) {
                if let Some(r) = self.arms[i].blocked.take() {
                    self.granted(i, r.command, r.asked_utime, grant, now_utime, true);
                }
            }
        }
        for i in 0..self.arms.len() {
            self.pump(i, now_utime, &measured);
        }
        self.release(now_utime);
    }

    /// The commands to send now, with their arms.
    pub fn take_due(&mut self) -> Vec<(String, GatedCommand)> {
        std::mem::take(&mut self.due)
    }

    pub fn take_events(&mut self) -> Vec<GateEvent> {
        std::mem::take(&mut self.events)
    }

    /// Whether the arm has a command at the gate not yet sent.
    pub fn holds_any(&self, arm: &str) -> bool {
        self.index(arm).is_some_and(|i| {
            let a = &self.arms[i];
            !a.queue.is_empty() || a.blocked.is_some() || !a.granted.is_empty()
        })
    }

    /// Whether `command_id` is held because its reservation is blocked (not merely waiting for a
    /// granted start).
    pub fn is_blocked(&self, command_id: i64) -> bool {
        self.arms.iter().any(|a| {
            a.blocked
                .as_ref()
                .is_some_and(|r| r.command.command_id == command_id)
                || (a.blocked.is_some() && a.queue.iter().any(|(c, _)| c.command_id == command_id))
        })
    }

    /// The arm will ask for nothing more (the plan can never move it again): its standing volume
    /// is held for good. Ignored while it still has commands at the gate.
    pub fn finish(&mut self, arm: &str) {
        if let (Some(i), false) = (self.index(arm), self.holds_any(arm)) {
            if !self.arms[i].finished {
                self.arms[i].finished = true;
                let _ = self.reservations.finish(arm);
            }
        }
    }

    /// Whether the arm was declared finished (see [`Self::finish`]).
    pub fn is_finished(&self, arm: &str) -> bool {
        self.index(arm).is_some_and(|i| self.arms[i].finished)
    }

    /// Moves a finished `arm` out of the way of another arm's blocked request (`for_whom`, for the
    /// record): `command` — a motion of the gate's own, not an action of the plan — is predicted
    /// from where the arm stands and reserved like any other, and the arm is finished again where
    /// it ends. False (and nothing changed) if the arm is not finished, has a command at the gate,
    /// or the motion cannot be predicted or granted now.
    pub fn make_way(
        &mut self,
        now_utime: i64,
        arm: &str,
        command: GatedCommand,
        for_whom: &str,
        measured: impl Fn(&str) -> Option<ArmStart>,
    ) -> bool {
        let Some(i) = self.index(arm) else {
            return false;
        };
        if !self.arms[i].finished || self.holds_any(arm) {
            return false;
        }
        let (Some(goal), Some(at)) = (goal_of(&command.command), measured(arm)) else {
            return false;
        };
        let start = ArmStart {
            jaw_setpoint_rad: self.arms[i].jaw_setpoint_rad,
            ..at
        };
        let Ok(motion) = self.arms[i]
            .kinematics
            .predict(&start, &goal, &command.label)
        else {
            return false;
        };
        let _ = self.reservations.reopen(arm);
        let decision = self.reservations.request(&motion, now_utime);
        // Whatever the answer, the arm asks for nothing more of its own.
        let _ = self.reservations.finish(arm);
        let Ok(Decision::Granted(grant)) = decision else {
            return false;
        };
        self.events.push(GateEvent::Held {
            arm: arm.to_owned(),
            command: command.clone(),
            reason: format!("makes way for {for_whom}: `{}`", command.label),
        });
        self.arms[i].last_end = Some((motion.end, grant.end_utime));
        self.granted(i, command, now_utime, grant, now_utime, true);
        self.release(now_utime);
        true
    }

    /// Reservations that can never be granted (waiting on finished arms, or in a waits-for cycle).
    pub fn deadlock(&self) -> Option<Deadlock> {
        self.reservations.deadlock()
    }

    /// Every blocked request, as a deadlock (for when nothing else can ever happen).
    pub fn all_blocked(&self) -> Option<Deadlock> {
        let waits: Vec<Wait> = self
            .arms
            .iter()
            .filter_map(|a| {
                let r = a.blocked.as_ref()?;
                Some(Wait {
                    arm: a.kinematics.name.clone(),
                    motion: r.command.label.clone(),
                    blocked_by: r.blocked_by.clone(),
                })
            })
            .collect();
        (!waits.is_empty()).then_some(Deadlock { waits })
    }

    /// The arms whose requests are blocked, in the order of the arms.
    pub fn blocked_arms(&self) -> Vec<String> {
        self.arms
            .iter()
            .filter(|a| a.blocked.is_some())
            .map(|a| a.kinematics.name.clone())
            .collect()
    }

    /// Breaks a waits-for cycle: the blocked `arm` first makes `detour` (a motion to somewhere out of
    /// the way, not an action of the plan), then asks again for its blocked command from there. A
    /// blocked jaw move acts where the arm stood, not anywhere: the arm first moves back there (joint
    /// space, to the joints it had; command `return_command_id`) and then moves its jaw, so a piece
    /// is never dropped at the yield target. False (and nothing changed) if the detour itself
    /// cannot be granted.
    pub fn detour(
        &mut self,
        now_utime: i64,
        arm: &str,
        detour: GatedCommand,
        return_command_id: i64,
        measured: impl Fn(&str) -> Option<ArmStart>,
    ) -> bool {
        let Some(i) = self.index(arm) else {
            return false;
        };
        let (Some(goal), Some(at)) = (goal_of(&detour.command), measured(arm)) else {
            return false;
        };
        let Some(blocked) = self.arms[i].blocked.take() else {
            return false;
        };
        let key = (blocked.command.command_id, detour.label.clone());
        if self.detoured.contains(&key) {
            self.arms[i].blocked = Some(blocked);
            return false;
        }
        let detour = GatedCommand {
            action_id: blocked.command.action_id,
            ..detour
        };
        let start = ArmStart {
            jaw_setpoint_rad: self.arms[i].jaw_setpoint_rad,
            ..at
        };
        let granted = match self.arms[i]
            .kinematics
            .predict(&start, &goal, &detour.label)
        {
            Ok(motion) => match self.reservations.request(&motion, now_utime) {
                Ok(Decision::Granted(g)) => Some((motion, g)),
                _ => None,
            },
            Err(_) => None,
        };
        let Some((motion, grant)) = granted else {
            // Put the blocked request back as it was.
            let _ = self.reservations.request(&blocked.motion, now_utime);
            self.arms[i].blocked = Some(blocked);
            return false;
        };
        self.events.push(GateEvent::Held {
            arm: arm.to_owned(),
            command: blocked.command.clone(),
            reason: format!(
                "yields: `{}` first, to break a waits-for cycle with {}",
                detour.label,
                blocked
                    .blocked_by
                    .iter()
                    .map(|b| b.arm.clone())
                    .collect::<Vec<_>>()
                    .join(" and ")
            ),
        });
        self.detoured.push(key);
        self.arms[i].last_end = Some((motion.end, grant.end_utime));
        let back =
            matches!(blocked.command.command, ArmCommand::JawMoveJp(_)).then(|| GatedCommand {
                action_id: blocked.command.action_id,
                label: format!(
                    "move {arm} back to where `{}` starts",
                    blocked.command.label
                ),
                command_id: return_command_id,
                command: ArmCommand::MoveJp(start.joints),
            });
        self.granted(i, detour, now_utime, grant, now_utime, true);
        self.arms[i]
            .queue
            .push_front((blocked.command, blocked.asked_utime));
        if let Some(back) = back {
            self.arms[i].queue.push_front((back, now_utime));
        }
        self.release(now_utime);
        true
    }

    /// Asks for the arm's next queued command if nothing of it is blocked.
    fn pump(&mut self, i: usize, now: i64, measured: &dyn Fn(&str) -> Option<ArmStart>) {
        while self.arms[i].blocked.is_none() {
            let Some((command, asked)) = self.arms[i].queue.pop_front() else {
                return;
            };
            let arm = &self.arms[i];
            let name = arm.kinematics.name.clone();
            let Some(goal) = goal_of(&command.command) else {
                self.events.push(GateEvent::Refused {
                    arm: name,
                    command,
                    reason: "servo streams of a coordinated arm are not predicted".into(),
                });
                continue;
            };
            let start = match arm.last_end {
                // Still moving, or granted and not yet sent: it starts where that motion ends.
                Some((end, end_utime)) if end_utime > now || !arm.granted.is_empty() => end,
                _ => match measured(&name) {
                    Some(m) => ArmStart {
                        jaw_setpoint_rad: arm.jaw_setpoint_rad,
                        ..m
                    },
                    None => {
                        self.events.push(GateEvent::Refused {
                            arm: name.clone(),
                            command,
                            reason: format!("no measured joints of {name} yet"),
                        });
                        continue;
                    }
                },
            };
            if !matches!(command.command, ArmCommand::JawMoveJp(_))
                && self.step_aside(i, &start, &command, now)
            {
                // Asked again from where the arm stepped aside to.
                self.arms[i].queue.push_front((command, asked));
                continue;
            }
            let arm = &self.arms[i];
            let motion: PredictedMotion =
                match arm.kinematics.predict(&start, &goal, &command.label) {
                    Ok(m) => m,
                    Err(e) => {
                        self.events.push(GateEvent::Refused {
                            arm: name,
                            command,
                            reason: e.to_string(),
                        });
                        continue;
                    }
                };
            match self.reservations.request(&motion, now) {
                Ok(Decision::Granted(g)) => {
                    self.arms[i].last_end = Some((motion.end, g.end_utime));
                    self.granted(i, command, asked, g, now, false);
                }
                Ok(Decision::Blocked(b)) => {
                    let reason = format!(
                        "blocked by {}",
                        b.by.iter()
                            .map(|x| format!("{} ({})", x.arm, x.what))
                            .collect::<Vec<_>>()
                            .join(" and ")
                    );
                    self.arms[i].last_end = Some((motion.end, i64::MAX));
                    self.events.push(GateEvent::Held {
                        arm: name,
                        command: command.clone(),
                        reason,
                    });
                    self.arms[i].blocked = Some(Requested {
                        command,
                        asked_utime: asked,
                        motion,
                        blocked_by: b.by,
                    });
                }
                Err(e) => self.events.push(GateEvent::Refused {
                    arm: name,
                    command,
                    reason: e.to_string(),
                }),
            }
        }
    }

    /// Arm `i`, standing at `start` and about to ask for `next`, steps aside for the longest
    /// starved request it blocks (waiting at least [`PATIENCE_UTIME`]) if one of its aside places
    /// lets that request be granted now: both are reserved and the starved command granted.
    fn step_aside(&mut self, i: usize, start: &ArmStart, next: &GatedCommand, now: i64) -> bool {
        let me = self.arms[i].kinematics.name.clone();
        let starved = (0..self.arms.len())
            .filter(|&x| x != i)
            .filter_map(|x| {
                let r = self.arms[x].blocked.as_ref()?;
                let blocks = r.blocked_by.iter().any(|b| b.arm == me);
                (blocks && now - r.asked_utime >= PATIENCE_UTIME).then_some((r.asked_utime, x))
            })
            .min();
        let Some((_, x)) = starved else {
            return false;
        };
        for (label, command) in self.arms[i].aside.clone() {
            let Some(goal) = goal_of(&command) else {
                continue;
            };
            let Ok(aside) = self.arms[i].kinematics.predict(start, &goal, &label) else {
                continue;
            };
            let Some(waiting) = self.arms[x].blocked.as_ref() else {
                return false;
            };
            let mut trial = self.reservations.clone();
            let Ok(Decision::Granted(mine)) = trial.request(&aside, now) else {
                continue;
            };
            let Ok(Decision::Granted(theirs)) = trial.request(&waiting.motion, now) else {
                continue;
            };
            self.reservations = trial;
            let Some(r) = self.arms[x].blocked.take() else {
                return false;
            };
            let reason = format!(
                "steps aside: `{label}` first, for {}'s `{}` (blocked {:.2} s)",
                self.arms[x].kinematics.name,
                r.command.label,
                (now - r.asked_utime) as f64 * 1e-6
            );
            self.granted(x, r.command, r.asked_utime, theirs, now, true);
            let own = GatedCommand {
                action_id: next.action_id,
                label,
                command_id: self.next_own_id,
                command,
            };
            self.next_own_id += 1;
            self.events.push(GateEvent::Held {
                arm: me,
                command: next.clone(),
                reason,
            });
            self.arms[i].last_end = Some((aside.end, mine.end_utime));
            self.granted(i, own, now, mine, now, true);
            return true;
        }
        false
    }

    fn granted(
        &mut self,
        i: usize,
        command: GatedCommand,
        asked: i64,
        grant: Grant,
        now: i64,
        was_held: bool,
    ) {
        let arm = &mut self.arms[i];
        if let ArmCommand::JawMoveJp(rad) = command.command {
            arm.jaw_setpoint_rad = rad;
        }
        if let Some((end, _)) = arm.last_end {
            arm.last_end = Some((end, grant.end_utime));
        }
        if grant.start_utime > now && !was_held {
            self.events.push(GateEvent::Held {
                arm: arm.kinematics.name.clone(),
                command: command.clone(),
                reason: format!(
                    "granted from {:.2} s (a {} ms delay)",
                    grant.start_utime as f64 * 1e-6,
                    (grant.start_utime - asked) / 1000
                ),
            });
        }
        arm.granted.push_back((command, asked, grant));
    }

    /// Moves every granted command whose start has come to `due`.
    fn release(&mut self, now: i64) {
        for arm in &mut self.arms {
            while arm
                .granted
                .front()
                .is_some_and(|(_, _, g)| g.start_utime <= now)
            {
                let Some((command, asked, _)) = arm.granted.pop_front() else {
                    break;
                };
                let name = arm.kinematics.name.clone();
                if now > asked {
                    self.events.push(GateEvent::Sent {
                        arm: name.clone(),
                        command: command.clone(),
                        delay_utime: now - asked,
                    });
                }
                self.due.push((name, command));
            }
        }
    }
}
