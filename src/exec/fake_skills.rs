//! TEST DOUBLE, not the sim: a scripted, deterministic stand-in for [`Skills`] used only by the
//! engine's own tests. Actions take scripted sim times and change a toy world of counters.
//!
//! Nothing here is kinematics, perception or physics: the real skills (against the sim, over the
//! bus) come with the integration. What this double does check is plan logic: it faults an action
//! whose preconditions do not hold (a pick with no piece left, an insert away from the entry point,
//! a drop away from the bowl is not counted), and it counts arms inside the bowl area.

use std::collections::{BTreeMap, BTreeSet};
use std::sync::Arc;

use rand::Rng;
use rand_chacha::rand_core::SeedableRng;
use rand_chacha::ChaCha8Rng;

use super::action::{Arm, ExtractUntil, JawTarget, MoveTarget, Outcome, SkillAction};
use super::document::Document;
use super::guard::NamedGuard;
use super::interpreter::{ExecError, Interpreter, Status};
use super::skills::{ActionId, SkillError, Skills};

/// A scripted world for the test double.
#[derive(Debug, Clone)]
pub struct FakeScript {
    /// Debridement pieces on the tissue (split between the arms by `<ps:assign>`).
    pub pieces_total: u32,
    /// MTS throws along the wound (split in contiguous blocks by `<ps:assign>`).
    pub throws_total: u32,
    /// Each arm's distance to the bowl (m) for `bowl_first`; equal values make a tie for the RNG. Its
    /// arms are the double's arms from the start.
    pub bowl_distance_m: BTreeMap<Arm, f64>,
    /// `(arm, k)`: the arm's k-th (0-based) jaw close closes on nothing.
    pub misses: BTreeSet<(Arm, u32)>,
    /// `(arm, k)`: the arm's k-th (0-based) action faults.
    pub fault: Option<(Arm, u32)>,
    /// Each duration gets a uniform extra of 0..=jitter_ms (10 ms steps) from the seeded RNG.
    pub jitter_ms: u32,
    pub seed: u64,
}

impl Default for FakeScript {
    fn default() -> Self {
        Self {
            pieces_total: 4,
            throws_total: 0,
            bowl_distance_m: BTreeMap::from([(Arm::PSM1, 0.05), (Arm::PSM2, 0.05)]),
            misses: BTreeSet::new(),
            fault: None,
            jitter_ms: 0,
            seed: 0,
        }
    }
}

/// The durations of the double (ms of sim time); made up, only their order matters to the tests.
fn base_duration_ms(action: &SkillAction) -> u32 {
    match action {
        SkillAction::Look { .. } => 40,
        SkillAction::Assign { .. }
        | SkillAction::Schedule { .. }
        | SkillAction::Pick { .. }
        | SkillAction::NextThrow { .. } => 0,
        SkillAction::Move { .. } => 700,
        SkillAction::Jaw { .. } => 150,
        SkillAction::Insert { .. } => 1200,
        SkillAction::Extract { .. } => 900,
    }
}

#[derive(Debug, Clone, Default)]
struct ArmState {
    pieces_assigned: u32,
    pieces_delivered: u32,
    has_target_piece: bool,
    holding: bool,
    last_move: Option<MoveTarget>,
    last_grasp_utime: Option<i64>,
    jaw_closes: u32,
    actions: u32,
    throws_assigned: u32,
    throws_done: u32,
    throw_current: bool,
    /// This arm's needle is in the tissue.
    needle_inserted: bool,
}

/// An action whose precondition does not hold in the double's world: the action faults with it
/// as its reason (`PSM1: pick with no piece left or while holding one`).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{arm}: {what}")]
pub struct Precondition {
    pub arm: Arm,
    pub what: &'static str,
}

impl Precondition {
    fn new(arm: Arm, what: &'static str) -> Self {
        Self { arm, what }
    }
}

/// The test double itself.
#[derive(Debug, Clone)]
pub struct FakeSkills {
    script: FakeScript,
    rng: ChaCha8Rng,
    now_utime: i64,
    arms: BTreeMap<Arm, ArmState>,
    scheduled: BTreeMap<(i64, ActionId), (SkillAction, bool)>,
    tie_draw: Option<(i64, Arm)>,
    in_bowl_area: BTreeSet<Arm>,
    /// The most arms inside the bowl area at once (from the start of a move to `above_bowl` until
    /// the arrival of its next move elsewhere).
    pub max_in_bowl_area: usize,
    /// Every fault the double produced, with its reason.
    pub faults: Vec<String>,
}

impl FakeSkills {
    pub fn new(script: FakeScript) -> Self {
        let rng = ChaCha8Rng::seed_from_u64(script.seed);
        // The arms the script places; an arm a plan names besides is added when it first acts.
        let arms = script
            .bowl_distance_m
            .keys()
            .map(|a| (*a, ArmState::default()))
            .collect();
        Self {
            script,
            rng,
            now_utime: 0,
            arms,
            scheduled: BTreeMap::new(),
            tie_draw: None,
            in_bowl_area: BTreeSet::new(),
            max_in_bowl_area: 0,
            faults: Vec::new(),
        }
    }

    /// The arms holding a piece grasped at the latest instant any holding arm closed its jaws on
    /// one (more than one: a tie at the bowl).
    fn tied_grasp(&self) -> Vec<Arm> {
        let latest = self
            .arms
            .values()
            .filter(|a| a.holding)
            .filter_map(|a| a.last_grasp_utime)
            .max();
        self.arms
            .iter()
            .filter(|(_, a)| a.holding && latest.is_some() && a.last_grasp_utime == latest)
            .map(|(arm, _)| *arm)
            .collect()
    }

    pub fn pieces_delivered(&self) -> u32 {
        self.arms.values().map(|a| a.pieces_delivered).sum()
    }

    pub fn throws_done(&self) -> u32 {
        self.arms.values().map(|a| a.throws_done).sum()
    }

    fn arm(&mut self, arm: Arm) -> &mut ArmState {
        self.arms.entry(arm).or_default()
    }

    /// The arm whose needle `arm` handles: its own if it has throws, else the one arm that has.
    fn needle_owner(&self, arm: Arm) -> Arm {
        if self.arms.get(&arm).is_some_and(|a| a.throws_assigned > 0) {
            return arm;
        }
        self.arms
            .iter()
            .find(|(_, a)| a.throws_assigned > 0)
            .map(|(k, _)| *k)
            .unwrap_or(arm)
    }

    /// Applies an action's effects at its completion; `Err` is the reason it faults.
    fn finish(&mut self, action: &SkillAction) -> Result<Outcome, Precondition> {
        match action {
            SkillAction::Look { .. } => Ok(Outcome::Done),
            SkillAction::Assign { arms, .. } | SkillAction::Schedule { arms } => self.assign(arms),
            SkillAction::Pick { arm } => self.pick(*arm),
            SkillAction::Move { arm, to } => self.move_to(*arm, *to),
            SkillAction::Jaw {
                arm,
                to: JawTarget::Closed,
            } => self.close_jaw(*arm),
            SkillAction::Jaw {
                arm,
                to: JawTarget::Open,
            } => self.open_jaw(*arm),
            SkillAction::NextThrow { arm } => self.next_throw(*arm),
            SkillAction::Insert { arm } => self.insert(*arm),
            SkillAction::Extract { arm, until } => self.extract(*arm, *until),
        }
    }

    /// `<ps:assign>`: the pieces and throws shared out in order, the first arms taking one more
    /// of a remainder.
    fn assign(&mut self, arms: &[Arm]) -> Result<Outcome, Precondition> {
        let n = arms.len() as u32;
        for (i, arm) in arms.iter().enumerate() {
            let i = i as u32;
            let share = |total: u32| total / n + u32::from(i < total % n);
            let (pieces, throws) = (
                share(self.script.pieces_total),
                share(self.script.throws_total),
            );
            let a = self.arm(*arm);
            a.pieces_assigned = pieces;
            a.throws_assigned = throws;
            // MTS: an arm with throws starts holding its needle (the paper's setup).
            a.holding = throws > 0;
        }
        Ok(Outcome::Done)
    }

    fn pick(&mut self, arm: Arm) -> Result<Outcome, Precondition> {
        let a = self.arm(arm);
        if a.holding || a.pieces_delivered >= a.pieces_assigned {
            return Err(Precondition::new(
                arm,
                "pick with no piece left or while holding one",
            ));
        }
        a.has_target_piece = true;
        Ok(Outcome::Done)
    }

    fn move_to(&mut self, arm: Arm, to: MoveTarget) -> Result<Outcome, Precondition> {
        let owner = self.needle_owner(arm);
        let owner_current = self.arms.get(&owner).is_some_and(|o| o.throw_current);
        let a = self.arm(arm);
        match to {
            MoveTarget::AbovePiece | MoveTarget::Piece if !a.has_target_piece => {
                return Err(Precondition::new(arm, "move to a piece with none picked"))
            }
            MoveTarget::Entry if !(a.throw_current && a.holding) => {
                return Err(Precondition::new(
                    arm,
                    "move to an entry point without a throw and needle",
                ))
            }
            MoveTarget::Needle if !owner_current => {
                return Err(Precondition::new(
                    arm,
                    "move to a needle with no throw under way",
                ))
            }
            _ => {}
        }
        a.last_move = Some(to);
        if !to.is_over_bowl() {
            self.in_bowl_area.remove(&arm);
        }
        Ok(Outcome::Done)
    }

    /// A jaw close grasps the arm's piece or needle unless scripted to miss.
    fn close_jaw(&mut self, arm: Arm) -> Result<Outcome, Precondition> {
        let now = self.now_utime;
        let k = self.arm(arm).jaw_closes;
        self.arm(arm).jaw_closes += 1;
        let missed = self.script.misses.contains(&(arm, k));
        let a = self.arm(arm);
        let on_object = match a.last_move {
            Some(MoveTarget::Piece) => a.has_target_piece,
            Some(MoveTarget::Needle) => true,
            _ => false,
        };
        if on_object && !missed && !a.holding {
            a.holding = true;
            a.last_grasp_utime = Some(now);
            Ok(Outcome::Done)
        } else if a.holding {
            Ok(Outcome::Done)
        } else {
            Ok(Outcome::Missed)
        }
    }

    /// A jaw open over the bowl delivers the piece held.
    fn open_jaw(&mut self, arm: Arm) -> Result<Outcome, Precondition> {
        let a = self.arm(arm);
        if a.holding && a.has_target_piece && a.last_move.is_some_and(MoveTarget::is_over_bowl) {
            a.pieces_delivered += 1;
            a.has_target_piece = false;
        }
        a.holding = false;
        Ok(Outcome::Done)
    }

    fn next_throw(&mut self, arm: Arm) -> Result<Outcome, Precondition> {
        let a = self.arm(arm);
        if a.throw_current || a.throws_done >= a.throws_assigned {
            return Err(Precondition::new(
                arm,
                "next throw with none left or one under way",
            ));
        }
        a.throw_current = true;
        Ok(Outcome::Done)
    }

    fn insert(&mut self, arm: Arm) -> Result<Outcome, Precondition> {
        let a = self.arm(arm);
        if !(a.holding && a.throw_current && a.last_move == Some(MoveTarget::Entry)) {
            return Err(Precondition::new(
                arm,
                "insert without the needle at an entry point",
            ));
        }
        a.needle_inserted = true;
        Ok(Outcome::Done)
    }

    fn extract(&mut self, arm: Arm, until: ExtractUntil) -> Result<Outcome, Precondition> {
        let owner = self.needle_owner(arm);
        let holding = self.arm(arm).holding && self.arm(arm).last_move == Some(MoveTarget::Needle);
        let o = self.arm(owner);
        if !(holding && o.needle_inserted) {
            return Err(Precondition::new(
                arm,
                "extract without holding an inserted needle",
            ));
        }
        if until == ExtractUntil::Out {
            o.needle_inserted = false;
            o.throw_current = false;
            o.throws_done += 1;
        }
        Ok(Outcome::Done)
    }

    /// The sim time of the next scheduled completion.
    pub fn next_completion_utime(&self) -> Option<i64> {
        self.scheduled.keys().next().map(|(t, _)| *t)
    }

    /// Completes everything due at `utime`, in action-id order.
    pub fn complete_due(&mut self, utime: i64) -> Vec<(ActionId, Outcome)> {
        self.now_utime = utime;
        let due: Vec<(i64, ActionId)> = self
            .scheduled
            .range(..=(utime, ActionId::MAX))
            .map(|(k, _)| *k)
            .collect();
        let mut out = Vec::new();
        for key in due {
            let (action, scripted_fault) = self.scheduled.remove(&key).expect("listed above");
            let outcome = if scripted_fault {
                Outcome::Fault(format!("scripted fault of `{action}`"))
            } else {
                self.finish(&action)
                    .unwrap_or_else(|e| Outcome::Fault(e.to_string()))
            };
            if let Outcome::Fault(reason) = &outcome {
                self.faults.push(reason.clone());
            }
            out.push((key.1, outcome));
        }
        out
    }
}

impl Skills for FakeSkills {
    fn start(&mut self, id: ActionId, action: &SkillAction) -> Result<(), SkillError> {
        let jitter = if self.script.jitter_ms >= 10 {
            10 * self.rng.gen_range(0..=self.script.jitter_ms / 10)
        } else {
            0
        };
        let duration_us = i64::from(base_duration_ms(action) + jitter) * 1000;
        let mut scripted_fault = false;
        if let Some(arm) = action.arm() {
            let k = self.arm(arm).actions;
            self.arm(arm).actions += 1;
            scripted_fault = self.script.fault == Some((arm, k));
        }
        if let SkillAction::Move {
            arm,
            to: MoveTarget::AboveBowl,
        } = action
        {
            self.in_bowl_area.insert(*arm);
            self.max_in_bowl_area = self.max_in_bowl_area.max(self.in_bowl_area.len());
        }
        self.scheduled.insert(
            (self.now_utime + duration_us, id),
            (action.clone(), scripted_fault),
        );
        Ok(())
    }

    fn guard(&mut self, guard: &NamedGuard) -> Result<bool, SkillError> {
        let get = |arm: &Arm| self.arms.get(arm).cloned().unwrap_or_default();
        Ok(match guard {
            NamedGuard::PiecesLeft(arm) => {
                let a = get(arm);
                a.pieces_delivered < a.pieces_assigned
            }
            NamedGuard::ThrowsLeft(arm) => {
                let a = get(arm);
                a.throws_done < a.throws_assigned
            }
            NamedGuard::GraspedTogether => self.tied_grasp().len() > 1,
            // The double does not schedule: every arm may always go to the bowl.
            NamedGuard::BowlTurn(_) => true,
            NamedGuard::WaitsHome(_) => false,
            NamedGuard::BowlFirst(arm) => {
                // Among the arms of the tie; outside a tie, among all.
                let tied = self.tied_grasp();
                let candidates: Vec<Arm> = if tied.len() > 1 {
                    tied
                } else {
                    self.arms.keys().copied().collect()
                };
                let d = |a: &Arm| self.script.bowl_distance_m.get(a).copied().unwrap_or(0.0);
                let nearest = candidates.iter().map(d).fold(f64::INFINITY, f64::min);
                let at_nearest: Vec<Arm> =
                    candidates.into_iter().filter(|a| d(a) == nearest).collect();
                let winner = match at_nearest[..] {
                    [only] => only,
                    _ => match self.tie_draw {
                        Some((t, w)) if t == self.now_utime => w,
                        _ => {
                            let w = match at_nearest[..] {
                                [first, second] => {
                                    if self.rng.gen_bool(0.5) {
                                        first
                                    } else {
                                        second
                                    }
                                }
                                _ => at_nearest[self.rng.gen_range(0..at_nearest.len())],
                            };
                            self.tie_draw = Some((self.now_utime, w));
                            w
                        }
                    },
                };
                winner == *arm
            }
        })
    }
}

/// How a plan ran against the double.
#[derive(Debug)]
pub struct FakeRun {
    pub interpreter: Interpreter,
    pub skills: FakeSkills,
    /// The run stopped on an engine error.
    pub error: Option<ExecError>,
    /// The run passed `limit_utime` still running.
    pub timed_out: bool,
}

impl FakeRun {
    pub fn status(&self) -> &Status {
        self.interpreter.status()
    }
}

/// Runs a plan against the double until it ends or passes `limit_utime` (µs of sim time).
pub fn run_fake(doc: Arc<Document>, script: FakeScript, limit_utime: i64) -> FakeRun {
    let mut skills = FakeSkills::new(script);
    let mut interpreter = Interpreter::new(doc);
    let mut error = interpreter.start(&mut skills, 0).err();
    let mut timed_out = false;
    while error.is_none() && *interpreter.status() == Status::Running {
        let Some(t) = skills.next_completion_utime() else {
            break;
        };
        if t > limit_utime {
            timed_out = true;
            break;
        }
        let done = skills.complete_due(t);
        error = interpreter.complete_all(&mut skills, t, done).err();
    }
    FakeRun {
        interpreter,
        skills,
        error,
        timed_out,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A precondition that does not hold faults the action with the arm and what was wrong, and the
    /// double records the reason.
    #[test]
    fn a_pick_with_no_piece_faults_naming_the_arm() {
        let mut skills = FakeSkills::new(FakeScript::default());
        skills
            .start(1, &SkillAction::Pick { arm: Arm::PSM1 })
            .unwrap();
        let reason = "PSM1: pick with no piece left or while holding one";
        assert_eq!(
            skills.complete_due(0),
            [(1, Outcome::Fault(reason.to_owned()))]
        );
        assert_eq!(skills.faults, [reason]);
    }
}
