//! The skills' side of `<ps:schedule>`: the task model built from what the executive perceived and
//! measured, solved, and followed: each arm's pieces in the schedule's order (`pick` takes them in
//! turn), and the order of the bowl uses that conflict (`bowl_turn(ARM)`: every earlier bowl use in
//! the schedule whose carry and drop the model found to meet this one's has dropped its piece, or
//! has started its carry where the model has this one follow it before that drop; the others go at
//! once, and the motion gate keeps every motion apart in any case). Each approach and carry of a
//! scheduled cycle is given to the motion gate at the schedule's time, not before
//! ([`CycleDue`]), and an arm the schedule has wait at home goes there first (`waits_home(ARM)`).
//! A miss, or a piece that perception sees moved from where it was scheduled, re-solves the pieces
//! left from where the arms then are.

use std::collections::BTreeMap;

use nalgebra::Point3;
use serde::Serialize;

use super::{seen_at, AssignedPiece, SimSkills, MAX_MISSES};
use crate::arm_api::CONTROL_PERIOD_UTIME;
use crate::exec::{Arm, MoveTarget, SkillError};
use crate::skills::coordination::ArmStart;
use crate::skills::piece_split::xy_distance;
use crate::skills::schedule::{self, ArmState, ScheduledPiece, Turn, DEFAULT_NODE_BUDGET};

/// A piece perceived this far (xy) from where the schedule placed it has moved: the schedule is
/// solved again. Chosen: 2 mm, well above perception's scatter of the same piece between looks
/// (below 0.5 mm in the debridement scenes) and below the 6 mm that would make it another piece.
pub const MOVED_M: f64 = 0.002;

/// The sim times a schedule gives a piece's cycle (µs, each on a control period): its arm's way
/// home (where it waits there), its approach to the piece and its carry to the bowl are not
/// started before them. The arm waits for them where the model has it wait (at its drop spot or
/// home, above the piece), so the motions happen in the model's order and the motion gate finds
/// what the model found free.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) struct CycleDue {
    /// When it leaves its drop spot for home, if it waits there (`waits_home`).
    pub(super) retreat_utime: Option<i64>,
    pub(super) approach_utime: i64,
    pub(super) carry_utime: i64,
}

/// What a solved schedule predicts, as `parsurg plan schedule` and `parsurg run --json` report it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ScheduleReport {
    /// Makespan of the schedule from its start (s).
    pub predicted_makespan_s: f64,
    /// A lower bound on the makespan of every schedule of these pieces in the model (the gap to
    /// the model's optimum; s).
    pub lower_bound_s: f64,
    /// The root's bound, which uses no conflict: below every schedule of these piece cycles,
    /// however the arms share space (s).
    pub relaxed_lower_bound_s: f64,
    /// Whether the schedule keeps the model's conflicts (false if no schedule could).
    pub conflicts_kept: bool,
    /// Whether the search proved the schedule optimal within its node budget.
    pub optimal: bool,
    /// Search nodes expanded.
    pub nodes: u64,
    /// Sim time of the schedule's start, from the plan's start (s).
    pub start_s: f64,
    /// `start_s + predicted_makespan_s`: the plan's predicted completion time.
    pub predicted_completion_time_s: f64,
    /// `start_s + lower_bound_s`.
    pub lower_bound_completion_s: f64,
    /// Each arm's pieces in its order.
    pub arms: BTreeMap<String, Vec<ScheduledPiece>>,
    /// The bowl sequence: which arm drops which piece (indices as in `arms`' `piece`).
    pub bowl_sequence: Vec<(String, usize)>,
    /// Times the schedule was solved in the trial (1 + re-solves).
    pub solves: u32,
}

/// The schedule being followed.
#[derive(Debug, Clone)]
pub(super) struct ActiveSchedule {
    arms: Vec<Arm>,
    /// The bowl sequence: (arm index in `SimSkills::arms`, piece index in that arm's `pieces`).
    sequence: Vec<(usize, usize)>,
    /// Per entry of `sequence`: the earlier entries it waits for at the bowl (their bowl phases
    /// conflict with its own), and for what of them.
    waits: Vec<Vec<(usize, Turn)>>,
    /// The first solve's report (the trial's prediction), with the count of solves.
    pub(super) report: ScheduleReport,
}

/// `s` seconds after `from_utime`, on the nearest control period (µs).
fn on_period(from_utime: i64, s: f64) -> i64 {
    let period = CONTROL_PERIOD_UTIME as f64;
    from_utime + ((s * 1e6 / period).round() * period) as i64
}

/// A time in seconds to the microsecond (sim time's unit), so that sums of control periods print
/// as they read (`20.22`, not `20.220000000000002`).
fn to_us(s: f64) -> f64 {
    (s * 1e6).round() / 1e6
}

impl SimSkills {
    /// `<ps:schedule arms="..">`: solves the schedule for the pieces on the tissue and gives each arm
    /// its pieces in order.
    pub(super) fn schedule(&mut self, arms: &[Arm]) -> Result<(), SkillError> {
        if arms.is_empty() {
            return Err(SkillError::new("schedule names no arm"));
        }
        let pieces = self.pieces_on_tissue()?;
        let (report, groups, sequence, waits) = self.solve(arms, &pieces, true)?;
        let indices: Vec<usize> = arms
            .iter()
            .map(|a| self.arm_index(*a))
            .collect::<Result<_, _>>()?;
        let positions = groups
            .iter()
            .map(|g| g.iter().map(|(p, _)| *p).collect())
            .collect();
        self.give_pieces(&indices, positions);
        for (&i, group) in indices.iter().zip(&groups) {
            for (piece, (_, due)) in self.arms[i].1.pieces.iter_mut().zip(group) {
                piece.due = Some(*due);
            }
        }
        self.schedule = Some(ActiveSchedule {
            arms: arms.to_vec(),
            sequence,
            waits,
            report,
        });
        Ok(())
    }

    /// The report of the trial's first schedule, if the plan asked for one.
    pub fn schedule_report(&self) -> Option<ScheduleReport> {
        self.schedule.as_ref().map(|s| s.report.clone())
    }

    /// Solves for `pieces` over `arms` from where they are now. Returns the report, each arm's
    /// pieces in order with their cycles' times, the bowl sequence as (arm index in `self.arms`,
    /// index in its group), and what each entry waits for at the bowl.
    #[allow(clippy::type_complexity)]
    fn solve(
        &self,
        arms: &[Arm],
        pieces: &[Point3<f64>],
        open_jaw_first: bool,
    ) -> Result<
        (
            ScheduleReport,
            Vec<Vec<(Point3<f64>, CycleDue)>>,
            Vec<(usize, usize)>,
            Vec<Vec<(usize, Turn)>>,
        ),
        SkillError,
    > {
        let bowl = self.bowl()?;
        let rcms: Vec<Point3<f64>> = self.arms.iter().map(|(_, a)| a.rcm).collect();
        let mut kinematics = Vec::new();
        let mut starts = Vec::new();
        for arm in arms {
            let i = self.arm_index(*arm)?;
            let name = arm.to_string();
            kinematics.push(self.arm_kinematics(*arm)?);
            let slot = &self.arms[i].1;
            let view = slot
                .view
                .as_ref()
                .ok_or_else(|| SkillError::new(format!("no state from {name} yet")))?;
            let joints = view.measured_js.ok_or_else(|| {
                SkillError::new(format!("no measured joints of {name} yet to schedule it"))
            })?;
            let home = slot
                .home
                .ok_or_else(|| SkillError::new(format!("no home pose of {name}")))?;
            starts.push((
                i,
                ArmStart {
                    joints,
                    jaw_setpoint_rad: view.jaw_measured_rad,
                    jaw_measured_rad: view.jaw_measured_rad,
                },
                home,
            ));
        }
        let states: Vec<ArmState<'_>> = kinematics
            .iter()
            .zip(&starts)
            .map(|(k, (i, start, home))| ArmState {
                kinematics: k,
                start: *start,
                rcm: self.arms[*i].1.rcm,
                home: *home,
                drops_done: self.arms[*i].1.drops,
                open_jaw_first,
            })
            .collect();
        let inst = schedule::build(&self.params, &rcms, &bowl, pieces, &states)
            .map_err(|e| SkillError::new(format!("schedule: {e}")))?;
        let sol = schedule::solve(&inst, DEFAULT_NODE_BUDGET)
            .map_err(|e| SkillError::new(format!("schedule: {e}")))?;
        let mut groups: Vec<Vec<(Point3<f64>, CycleDue)>> = vec![Vec::new(); arms.len()];
        let mut per_arm: BTreeMap<String, Vec<ScheduledPiece>> =
            arms.iter().map(|a| (a.to_string(), Vec::new())).collect();
        let mut sequence = Vec::new();
        let mut bowl_sequence = Vec::new();
        for (turn, (u, t)) in sol.sequence.iter().zip(&sol.timed.cycles).enumerate() {
            let p = pieces[u.piece];
            sequence.push((starts[u.arm].0, groups[u.arm].len()));
            let due = CycleDue {
                retreat_utime: t.retreat_s.map(|r| on_period(self.utime, r)),
                approach_utime: on_period(self.utime, t.start_s),
                carry_utime: on_period(self.utime, t.carry_start_s),
            };
            groups[u.arm].push((p, due));
            bowl_sequence.push((arms[u.arm].to_string(), u.piece));
            per_arm
                .entry(arms[u.arm].to_string())
                .or_default()
                .push(ScheduledPiece {
                    piece: u.piece,
                    position_m: [p.x, p.y, p.z],
                    retreat_s: t.retreat_s.map(to_us),
                    start_s: to_us(t.start_s),
                    lifted_s: to_us(t.lifted_s),
                    carry_start_s: to_us(t.carry_start_s),
                    dropped_s: to_us(t.dropped_s),
                    end_s: to_us(t.end_s),
                    bowl_turn: turn,
                });
        }
        let start_s = self.utime as f64 / 1e6;
        let report = ScheduleReport {
            predicted_makespan_s: to_us(sol.timed.makespan_s),
            lower_bound_s: to_us(sol.lower_bound_s),
            relaxed_lower_bound_s: to_us(sol.relaxed_bound_s),
            conflicts_kept: sol.conflicts_kept,
            optimal: sol.optimal,
            nodes: sol.nodes,
            start_s,
            predicted_completion_time_s: to_us(start_s + sol.timed.makespan_s),
            lower_bound_completion_s: to_us(start_s + sol.lower_bound_s),
            arms: per_arm,
            bowl_sequence,
            solves: 1,
        };
        Ok((report, groups, sequence, sol.bowl_waits))
    }

    /// `bowl_turn(ARM)`: every bowl use the arm's current piece waits for in the schedule (an
    /// earlier one whose carry and drop meet its own) has dropped its piece or given it up, or is
    /// an arm whose motion the motion gate has blocked (an arm not in the schedule may always go).
    pub(super) fn bowl_turn(&self, arm: Arm) -> Result<bool, SkillError> {
        let i = self.arm_index(arm)?;
        let Some(s) = &self.schedule else {
            return Err(SkillError::new(
                "bowl_turn: no schedule (the plan must run ps:schedule first)",
            ));
        };
        let Some(current) = self.arms[i].1.current_piece else {
            return Ok(true);
        };
        let Some(at) = s.sequence.iter().position(|&e| e == (i, current)) else {
            return Ok(true);
        };
        // An arm whose motion the gate has blocked (no delay makes it safe: it would pass where
        // another arm stands, often the very arm waiting for its turn) cannot use its turn now;
        // the arms after it may go first rather than wait on it for ever.
        let blocked = self
            .gate
            .as_ref()
            .map(|g| g.blocked_arms())
            .unwrap_or_default();
        Ok(s.waits[at].iter().all(|&(e, turn)| {
            let (a, k) = s.sequence[e];
            let p = &self.arms[a].1.pieces[k];
            p.dropped
                || (turn == Turn::Carrying && p.carrying)
                || p.misses >= MAX_MISSES
                || (a != i && blocked.contains(&self.arms[a].0.to_string()))
        }))
    }

    /// Under a schedule, the soonest the arm's `move` `to` may start: its current piece's approach
    /// (`above_piece` before the grasp), carry (over the bowl with it) or way home (`home`, where
    /// the schedule has it wait there) at the schedule's time.
    pub(super) fn scheduled_start(&self, i: usize, to: MoveTarget) -> Option<i64> {
        let (piece, due) = self.current_due(i)?;
        match to {
            MoveTarget::Home if !piece.taken => due.retreat_utime,
            MoveTarget::AbovePiece if !piece.taken => Some(due.approach_utime),
            to if to.is_over_bowl() && piece.taken => Some(due.carry_utime),
            _ => None,
        }
    }

    /// `waits_home(ARM)`: the schedule has the arm wait at home before the approach to its current
    /// piece. False without a schedule, or for an arm it does not cover.
    pub(super) fn waits_home(&self, arm: Arm) -> Result<bool, SkillError> {
        let i = self.arm_index(arm)?;
        Ok(self
            .current_due(i)
            .is_some_and(|(_, d)| d.retreat_utime.is_some()))
    }

    /// Arm `i`'s current piece and its cycle's times, if a schedule covering the arm gave them.
    fn current_due(&self, i: usize) -> Option<(&AssignedPiece, CycleDue)> {
        let s = self.schedule.as_ref()?;
        if !s.arms.contains(&self.arms[i].0) {
            return None;
        }
        let slot = &self.arms[i].1;
        let piece = &slot.pieces[slot.current_piece?];
        Some((piece, piece.due?))
    }

    /// Under a schedule, `pick` takes the arm's next piece in its order. A miss on it, or the piece
    /// seen moved by more than [`MOVED_M`], first re-solves every piece no arm has taken yet from
    /// where the arms now are (pieces another arm is working on stay with it, first in its order).
    pub(super) fn scheduled_pick(&mut self, i: usize) -> Option<Result<(), SkillError>> {
        let s = self.schedule.as_ref()?;
        if !s.arms.contains(&self.arms[i].0) {
            return None;
        }
        let seen = self.pieces_on_tissue().unwrap_or_default();
        let next = self.arms[i]
            .1
            .pieces
            .iter()
            .position(|p| !p.taken && p.misses < MAX_MISSES);
        let Some(k) = next else {
            return Some(Err(SkillError::new("no assigned piece left to pick")));
        };
        let scheduled = self.arms[i].1.pieces[k].position;
        let fresh = seen_at(&seen, &scheduled);
        let moved = fresh.is_some_and(|f| xy_distance(&f, &scheduled) > MOVED_M);
        let missed = self.arms[i].1.pieces[k].misses > 0;
        if moved || missed {
            if let Some(f) = fresh {
                self.arms[i].1.pieces[k].position = f;
            }
            if let Err(e) = self.resolve(i) {
                return Some(Err(e));
            }
        }
        let slot = &mut self.arms[i].1;
        let k = slot
            .pieces
            .iter()
            .position(|p| !p.taken && p.misses < MAX_MISSES)?;
        if let Some(f) = seen_at(&seen, &slot.pieces[k].position) {
            slot.pieces[k].position = f;
        }
        slot.current_piece = Some(k);
        Some(Ok(()))
    }

    /// Re-solves the pieces not yet taken (other than the current pieces of arms other than `i`,
    /// which keep them) over the schedule's arms from where they stand now, keeping each arm's
    /// pieces done or in hand and the bowl uses already made or under way ahead of the new ones.
    fn resolve(&mut self, i: usize) -> Result<(), SkillError> {
        let Some(s) = self.schedule.clone() else {
            return Ok(());
        };
        // Pieces that stay where they are: taken, given up, or another arm's current piece.
        let keeps = |a: usize, k: usize, skills: &SimSkills| {
            let p = &skills.arms[a].1.pieces[k];
            p.taken
                || p.misses >= MAX_MISSES
                || (a != i && skills.arms[a].1.current_piece == Some(k))
        };
        // The pieces to schedule again, with the misses they had.
        let mut open: Vec<(Point3<f64>, u32)> = Vec::new();
        for &(a, k) in &s.sequence {
            if !keeps(a, k, self) {
                let p = &self.arms[a].1.pieces[k];
                open.push((p.position, p.misses));
            }
        }
        if open.is_empty() {
            return Ok(());
        }
        let positions: Vec<Point3<f64>> = open.iter().map(|(p, _)| *p).collect();
        let (_, groups, new_sequence, new_waits) = self.solve(&s.arms, &positions, false)?;
        // The kept entries, in their old order (with their waits among them), then the new ones
        // (which also wait for every kept entry of another arm: the new model did not see them).
        let mut sequence = Vec::new();
        let mut waits: Vec<Vec<(usize, Turn)>> = Vec::new();
        let mut kept_at: Vec<Option<usize>> = vec![None; s.sequence.len()];
        let mut rebuilt: Vec<Vec<AssignedPiece>> = vec![Vec::new(); self.arms.len()];
        let mut current: Vec<Option<usize>> = vec![None; self.arms.len()];
        for (old, &(a, k)) in s.sequence.iter().enumerate() {
            if keeps(a, k, self) {
                if self.arms[a].1.current_piece == Some(k) {
                    current[a] = Some(rebuilt[a].len());
                }
                kept_at[old] = Some(sequence.len());
                waits.push(
                    s.waits[old]
                        .iter()
                        .filter_map(|&(e, turn)| kept_at[e].map(|k| (k, turn)))
                        .collect(),
                );
                sequence.push((a, rebuilt[a].len()));
                rebuilt[a].push(self.arms[a].1.pieces[k].clone());
            }
        }
        let kept = sequence.len();
        let indices: Vec<usize> = s
            .arms
            .iter()
            .map(|a| self.arm_index(*a))
            .collect::<Result<_, _>>()?;
        let offsets: Vec<usize> = (0..self.arms.len()).map(|a| rebuilt[a].len()).collect();
        for (g, group) in groups.into_iter().enumerate() {
            let a = indices[g];
            for (position, due) in group {
                let misses = open
                    .iter()
                    .find(|(p, _)| *p == position)
                    .map_or(0, |(_, m)| *m);
                rebuilt[a].push(AssignedPiece {
                    position,
                    taken: false,
                    misses,
                    carrying: false,
                    dropped: false,
                    due: Some(due),
                });
            }
        }
        for ((a, k), w) in new_sequence.into_iter().zip(new_waits) {
            let mut after: Vec<(usize, Turn)> = (0..kept)
                .filter(|&e| sequence[e].0 != a)
                .map(|e| (e, Turn::Dropped))
                .collect();
            after.extend(w.into_iter().map(|(e, turn)| (kept + e, turn)));
            waits.push(after);
            sequence.push((a, offsets[a] + k));
        }
        for (a, pieces) in rebuilt.into_iter().enumerate() {
            if indices.contains(&a) {
                self.arms[a].1.pieces = pieces;
                self.arms[a].1.current_piece = current[a];
            }
        }
        if let Some(active) = self.schedule.as_mut() {
            active.sequence = sequence;
            active.waits = waits;
            active.report.solves += 1;
        }
        Ok(())
    }
}
