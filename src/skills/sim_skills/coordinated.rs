//! The skills' side of `<ps:coordinate>`: the arms' motion commands go through the
//! [`MotionGate`] (predicted from the measured joints and jaw, reserved, held until their start),
//! its events become trace entries for `exec/event`, and the run learns when a coordinated arm has
//! finished and when reservations can never be granted.
//!
//! Where a prediction starts: the arm's `measured_js` and `jaw/measured_js` as last heard (the
//! executive subscribes to both), the jaw setpoint the executive last commanded, or — while the arm
//! still runs a granted motion, or has one granted and not yet sent — that motion's predicted end.

use std::collections::BTreeSet;

use super::{ArmSkill, SimSkills, Waiting};
use crate::arm_api::ArmCommand;
use crate::exec::trace::{TraceEntry, TraceStep};
use crate::exec::{Arm, MoveTarget, Outcome, SkillAction, SkillError};
use crate::skills::coordination::gate::{GateEvent, GatedCommand, MotionGate};
use crate::skills::coordination::{ArmStart, Deadlock, MARGIN_M};
use crate::skills::view::ExecCommand;

/// Where the arm named `name` was last measured (joints and jaw; the setpoint is the gate's).
fn measured(arms: &[(Arm, ArmSkill)], name: &str) -> Option<ArmStart> {
    let (_, slot) = arms.iter().find(|(a, _)| a.to_string() == name)?;
    let view = slot.view.as_ref()?;
    Some(ArmStart {
        joints: view.measured_js?,
        jaw_setpoint_rad: view.jaw_measured_rad,
        jaw_measured_rad: view.jaw_measured_rad,
    })
}

/// The target's keyword (`home`), as plans write it.
fn snake_target(to: MoveTarget) -> String {
    serde_json::to_value(to)
        .ok()
        .and_then(|v| v.as_str().map(str::to_owned))
        .unwrap_or_default()
}

impl SimSkills {
    /// Whether a plan asked for motion coordination.
    pub fn coordinating(&self) -> bool {
        self.gate.is_some()
    }

    /// The gate's trace entries since the last call (commands held, sent).
    pub fn take_notes(&mut self) -> Vec<TraceEntry> {
        std::mem::take(&mut self.notes)
    }

    pub(super) fn start_coordinating(
        &mut self,
        arms: &[Arm],
        yield_to: Option<MoveTarget>,
        make_way: Option<MoveTarget>,
    ) -> Result<(), SkillError> {
        if yield_to.is_some() {
            self.yield_to = yield_to;
        }
        if make_way.is_some() {
            self.make_way = make_way;
        }
        let mut added = Vec::new();
        for arm in arms {
            let name = arm.to_string();
            self.arm_index(*arm)?;
            let kinematics = self.arm_kinematics(*arm)?;
            let at = measured(&self.arms, &name).ok_or_else(|| {
                SkillError::new(format!("no measured joints of {name} yet to coordinate it"))
            })?;
            added.push((kinematics, at, self.aside_places(*arm)?));
        }
        let gate = self.gate.get_or_insert_with(|| MotionGate::new(MARGIN_M));
        for (kinematics, at, places) in added {
            let name = kinematics.name.clone();
            gate.add_arm(kinematics, at);
            gate.set_step_aside(&name, places);
        }
        Ok(())
    }

    /// Where an arm goes to make way for others: the plan's `yield` target, then `home` (out of every
    /// other arm's way in every scene; with three arms the yield target can lie on another's way).
    /// None without a `yield` target: the plan did not ask arms to make way for each other.
    fn yield_targets(&self) -> Vec<MoveTarget> {
        match self.yield_to {
            None => Vec::new(),
            Some(MoveTarget::Home) => vec![MoveTarget::Home],
            Some(first) => vec![first, MoveTarget::Home],
        }
    }

    /// `move ARM TARGET` for the gate's own motions (detours, making way, stepping aside): its
    /// label and command.
    fn move_to_target(&self, arm: Arm, to: MoveTarget) -> Result<(String, ArmCommand), SkillError> {
        let goal = self.move_goal(self.arm_index(arm)?, to)?;
        Ok((
            format!("move {arm} {}", snake_target(to)),
            ArmCommand::MoveCp(goal),
        ))
    }

    /// Where a coordinated arm steps aside for an arm it starves (see
    /// [`MotionGate::set_step_aside`]): [`Self::yield_targets`].
    fn aside_places(&self, arm: Arm) -> Result<Vec<(String, ArmCommand)>, SkillError> {
        self.yield_targets()
            .into_iter()
            .map(|to| self.move_to_target(arm, to))
            .collect()
    }

    /// `insert` and `extract` stream `servo_cp` setpoints, which the gate does not predict: a
    /// coordinated arm refuses them (the action faults) rather than move unreserved.
    pub(super) fn refuse_uncoordinated_stream(
        &self,
        action: &SkillAction,
    ) -> Result<(), SkillError> {
        let stream = matches!(
            action,
            SkillAction::Insert { .. } | SkillAction::Extract { .. }
        );
        match (stream, action.arm(), &self.gate) {
            (true, Some(arm), Some(gate)) if gate.coordinates(&arm.to_string()) => {
                Err(SkillError::new(format!(
                    "`{action}`: {arm} is coordinated, and its servo_cp streams are not predicted"
                )))
            }
            _ => Ok(()),
        }
    }

    pub(super) fn submit_gated(&mut self, arm: &str, command: GatedCommand) {
        if let Some(gate) = self.gate.as_mut() {
            let arms = &self.arms;
            gate.submit(self.utime, arm, command, |n| measured(arms, n));
        }
        self.drain_gate();
    }

    pub(super) fn gate_tick(&mut self) {
        // Deferred commands whose time has come, in the order they were deferred (a few at most,
        // one per arm: nothing is allocated on a tick).
        let now = self.utime;
        while let Some(k) = self.deferred.iter().position(|(at, ..)| *at <= now) {
            let (_, arm, command) = self.deferred.remove(k);
            self.submit_gated(&arm, command);
        }
        if let Some(gate) = self.gate.as_mut() {
            let arms = &self.arms;
            gate.tick(self.utime, |n| measured(arms, n));
        }
        self.drain_gate();
    }

    /// Sends what is due, records what was held or sent, and faults what the arm would refuse.
    fn drain_gate(&mut self) {
        let Some(gate) = self.gate.as_mut() else {
            return;
        };
        for (arm, c) in gate.take_due() {
            self.outbox.push(ExecCommand::Arm {
                arm,
                command_id: c.command_id,
                command: c.command,
            });
        }
        for event in gate.take_events() {
            let utime = self.utime;
            let arm_of = |name: &str| name.parse::<Arm>().ok();
            match event {
                GateEvent::Held {
                    arm,
                    command,
                    reason,
                } => {
                    if let Some(arm) = arm_of(&arm) {
                        self.notes.push(TraceEntry {
                            utime,
                            step: TraceStep::MotionHeld {
                                id: command.action_id,
                                arm,
                                action: command.label,
                                reason,
                            },
                        });
                    }
                }
                GateEvent::Sent {
                    arm,
                    command,
                    delay_utime,
                } => {
                    if let Some(arm) = arm_of(&arm) {
                        self.notes.push(TraceEntry {
                            utime,
                            step: TraceStep::MotionSent {
                                id: command.action_id,
                                arm,
                                action: command.label,
                                delay_utime,
                            },
                        });
                    }
                }
                GateEvent::Refused {
                    arm,
                    command,
                    reason,
                } => {
                    self.in_flight.retain(|f| {
                        !matches!(f.waiting, Waiting::Arm { command_id, .. } if command_id == command.command_id)
                    });
                    let reason = format!("{arm}: `{}` refused: {reason}", command.label);
                    self.completions
                        .push((command.action_id, Outcome::Fault(reason)));
                }
            }
        }
    }

    /// Declares finished every coordinated arm the plan can never move again (not in `may_move`)
    /// and that has nothing in flight: its standing volume is then held for good.
    pub fn finish_arms(&mut self, may_move: &BTreeSet<Arm>) {
        let Some(gate) = self.gate.as_mut() else {
            return;
        };
        for (i, (arm, _)) in self.arms.iter().enumerate() {
            let busy = self.in_flight.iter().any(|f| f.arm == Some(i));
            if !busy && !may_move.contains(arm) && gate.coordinates(&arm.to_string()) {
                gate.finish(&arm.to_string());
            }
        }
    }

    /// Reservations that can never be granted (see [`Self::deadlock_now`]), unless the plan's
    /// `yield` target lets one of the waiting arms make way: the last of them in arm order whose
    /// move there can be granted goes there first, and asks again from there (once per command and
    /// place); if none can, the same with `home`.
    ///
    /// Before that, with a `make_way` target, a finished arm that blocks a waiting one goes there
    /// (a motion of the gate's own; the arm stays finished).
    pub fn coordination_deadlock(&mut self) -> Option<Deadlock> {
        let deadlock = self.deadlock_now()?;
        if self.make_way_for(&deadlock) {
            return None;
        }
        for (wait, to) in self
            .yield_targets()
            .into_iter()
            .flat_map(|to| deadlock.waits.iter().rev().map(move |w| (w, to)))
        {
            let Ok(arm) = wait.arm.parse::<Arm>() else {
                continue;
            };
            let Ok((label, command)) = self.move_to_target(arm, to) else {
                continue;
            };
            let detour = GatedCommand {
                action_id: 0,
                label,
                command_id: self.next_command_id,
                command,
            };
            let made = match self.gate.as_mut() {
                Some(gate) => {
                    let arms = &self.arms;
                    let back = self.next_command_id + 1;
                    gate.detour(self.utime, &wait.arm, detour, back, |n| measured(arms, n))
                }
                None => false,
            };
            if made {
                // The detour and, for a blocked jaw move, the way back (see `MotionGate::detour`).
                self.next_command_id += 2;
                self.drain_gate();
                return None;
            }
        }
        Some(deadlock)
    }

    /// Sends the first finished arm that blocks a wait of `deadlock` to the `make_way` target, if
    /// that motion can be granted; whether one went.
    fn make_way_for(&mut self, deadlock: &Deadlock) -> bool {
        let Some(to) = self.make_way else {
            return false;
        };
        for wait in &deadlock.waits {
            for blocker in &wait.blocked_by {
                let finished = self
                    .gate
                    .as_ref()
                    .is_some_and(|g| g.is_finished(&blocker.arm));
                if !finished {
                    continue;
                }
                let Ok(arm) = blocker.arm.parse::<Arm>() else {
                    continue;
                };
                let Ok((label, command)) = self.move_to_target(arm, to) else {
                    continue;
                };
                let command = GatedCommand {
                    action_id: 0,
                    label,
                    command_id: self.next_command_id,
                    command,
                };
                let for_whom = format!("{}'s `{}`", wait.arm, wait.motion);
                let made = match self.gate.as_mut() {
                    Some(gate) => {
                        let arms = &self.arms;
                        gate.make_way(self.utime, &blocker.arm, command, &for_whom, |n| {
                            measured(arms, n)
                        })
                    }
                    None => false,
                };
                if made {
                    self.next_command_id += 1;
                    self.drain_gate();
                    return true;
                }
            }
        }
        false
    }

    /// Reservations that can never be granted: waiting on finished arms or on each other, or —
    /// when everything the plan waits for is a blocked motion — all of them (nothing else can
    /// ever happen to unblock them).
    fn deadlock_now(&self) -> Option<Deadlock> {
        let gate = self.gate.as_ref()?;
        if let Some(d) = gate.deadlock() {
            return Some(d);
        }
        let stalled = !self.in_flight.is_empty()
            && self.completions.is_empty()
            && self.in_flight.iter().all(|f| match f.waiting {
                Waiting::Arm { command_id, .. } => gate.is_blocked(command_id),
                Waiting::Look { .. } => false,
            });
        if stalled {
            gate.all_blocked()
        } else {
            None
        }
    }
}
