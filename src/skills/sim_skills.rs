//! The executive's skills on the simulated dVRK: each plan action becomes arm commands (`move_cp`, jaw
//! `move_jp`) or a capture request, and ends when the arm's operating state or perception says so.
//! Targets come from perception (detections) and the scene's reach heights, never from ground truth.

use std::path::PathBuf;

use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector2, Vector3};
use rand::Rng;
use rand_chacha::ChaCha8Rng;

use super::coordination::gate::{GatedCommand, MotionGate};
use super::coordination::ArmKinematics;
use super::drop_spots::DropSpots;
use super::piece_split::{split_evenly_by_distance, xy_distance};
use super::suture_params::SutureParams;
use super::suturing::{SutureError, Suturing, ThrowSplitReport};
use super::view::{ArmView, DetectionSet, ExecCommand, SkillWaits};
use crate::arm_api::{ArmCommand, OperatingState};
use crate::exec::trace::TraceEntry;
use crate::exec::{
    ActionId, Arm, AssignSplit, JawTarget, MoveTarget, NamedGuard, Outcome, SkillAction,
    SkillError, Skills,
};
use crate::kinematics::{tool_down_rotation, Psm};
use crate::world::{Layout, SceneConfig};

/// Jaw opening for "open" (rad). Chosen: 1.0 rad (57°), inside the Large Needle Driver's 80° limit and
/// wide enough to take a 5 mm piece at mid-jaw.
pub const JAW_OPEN_RAD: f64 = 1.0;
/// Jaw goal for "closed" (rad): 0, the jaws touching (the dVRK allows down to −40° to squeeze).
pub const JAW_CLOSED_RAD: f64 = 0.0;
/// A jaw that stopped this far above its closed goal is holding something. Chosen: 0.02 rad, well
/// below the ~0.5 rad a 5 mm piece leaves between 10 mm jaws.
pub const JAW_HOLDING_MARGIN_RAD: f64 = 0.02;
/// A detection within this distance (xy) of a piece's assigned position is that piece. Chosen: half
/// the scene's 12 mm minimum spacing.
pub const SAME_PIECE_M: f64 = 0.006;
/// Detections higher than this above the surface are in the air (held), not lying on the tissue.
/// Chosen: twice the 3 mm piece height.
pub const ON_SURFACE_M: f64 = 0.006;
/// Misses on one piece before the arm gives it up. Chosen.
pub const MAX_MISSES: u32 = 3;

/// Scene parameters the skills use (from the scene file, not from ground truth).
#[derive(Debug, Clone, PartialEq)]
pub struct SkillParams {
    pub surface_height_m: f64,
    /// Tool-tip height above the surface at which the jaws close on a piece.
    pub grasp_height_m: f64,
    /// Tool-tip height above the surface for moves between places.
    pub clearance_height_m: f64,
    /// Radius of the bowl area (m) from the bowl's midpoint, outside of which `clear_of_bowl` leaves.
    pub bowl_area_radius_m: f64,
    /// RCM of each arm in the world frame (which side an arm enters from), by arm name.
    pub rcm_positions: Vec<(String, Point3<f64>)>,
    /// The suturing skills' parameters (MTS scenes only).
    pub suturing: Option<SutureParams>,
    /// Where over the bowl's perceived midpoint the jaws open, drop after drop.
    pub drop_spots: DropSpots,
    /// The scene's home pose of the tool tip, by arm name (`move to=home`); an arm without one goes
    /// back to where it started.
    pub home_poses: Vec<(String, Isometry3<f64>)>,
    /// Each arm's dVRK arm file and RCM placement (for `<ps:coordinate>`'s motion prediction: the
    /// executive's model of its own robot, not the sim's state).
    pub arm_models: Vec<(String, PathBuf, Isometry3<f64>)>,
}

impl SkillParams {
    /// Skill parameters from the scene file: heights and the bowl area, no object positions.
    pub fn from_scene(scene: &SceneConfig, layout: &Layout) -> Self {
        let bowl_area_radius_m = scene
            .bowl
            .as_ref()
            // Chosen: the rim plus 14 mm, room for an 8 mm instrument beside it.
            .map(|b| b.top_radius_m + 0.014)
            .unwrap_or(0.0);
        // A piece's footprint at any yaw: the circle through the corners of its x-y face.
        let piece_radius_m = scene
            .pieces
            .as_ref()
            .map(|p| p.size_m[0].hypot(p.size_m[1]) / 2.0)
            .unwrap_or(0.0);
        let floor_radius_m = scene
            .bowl
            .as_ref()
            .map(|b| b.bottom_radius_m)
            .unwrap_or(0.0);
        Self {
            surface_height_m: scene.tissue.surface_height_m,
            grasp_height_m: scene.reach.grasp_height_m,
            clearance_height_m: scene.reach.clearance_height_m,
            bowl_area_radius_m,
            rcm_positions: layout
                .arms
                .iter()
                .map(|a| (a.name.clone(), a.world_from_rcm.translation.vector.into()))
                .collect(),
            // Arm names that are not PSMs already stop `SimSkills::new`.
            suturing: SutureParams::from_scene(scene, layout).ok().flatten(),
            drop_spots: DropSpots::new(floor_radius_m, piece_radius_m),
            home_poses: layout
                .arms
                .iter()
                .filter_map(|a| a.world_from_home.map(|home| (a.name.clone(), home)))
                .collect(),
            arm_models: layout
                .arms
                .iter()
                .map(|a| (a.name.clone(), a.arm_file.clone(), a.world_from_rcm))
                .collect(),
        }
    }
}

#[derive(Debug, Clone)]
enum Waiting {
    /// An arm command; done when the arm reports `command_id` idle again.
    Arm {
        command_id: i64,
        closing_jaw: bool,
        opening_jaw: bool,
    },
    /// A capture; done when its detections arrive.
    Look { request_utime: i64 },
}

#[derive(Debug, Clone)]
struct InFlight {
    id: ActionId,
    waiting: Waiting,
    arm: Option<usize>,
}

#[derive(Debug, Clone)]
struct AssignedPiece {
    position: Point3<f64>,
    taken: bool,
    misses: u32,
    /// The arm's move to the bowl with it was asked for (its carry started, or waits for the
    /// motion gate).
    carrying: bool,
    /// The arm opened its jaw over the bowl on it.
    dropped: bool,
    /// Under a schedule: the sim times its cycle was scheduled at (its approach and its carry are
    /// not started before them).
    due: Option<scheduled::CycleDue>,
}

#[derive(Debug, Clone)]
struct ArmSkill {
    view: Option<ArmView>,
    home: Option<Isometry3<f64>>,
    rcm: Point3<f64>,
    pieces: Vec<AssignedPiece>,
    current_piece: Option<usize>,
    /// utime of the latest successful jaw close on a piece, and whether it still holds it.
    last_grasp_utime: Option<i64>,
    holding: bool,
    /// Moves of this arm to its own side of the bowl so far (`above_bowl_own_side`'s spot).
    drops: usize,
    /// Its latest move was to the bowl (a jaw opening now drops its piece there).
    over_bowl: bool,
}

/// The skills of one trial.
#[derive(Debug)]
pub struct SimSkills {
    params: SkillParams,
    arms: Vec<(Arm, ArmSkill)>,
    detections: Option<DetectionSet>,
    utime: i64,
    next_command_id: i64,
    in_flight: Vec<InFlight>,
    completions: Vec<(ActionId, Outcome)>,
    outbox: Vec<ExecCommand>,
    rng: ChaCha8Rng,
    /// The bowl's midpoint and visible area when it was seen most whole (it does not move; an
    /// instrument over it hides part of it and shifts the centroid of what is left).
    bowl_seen: Option<(Point3<f64>, f64)>,
    /// The tie decided by `bowl_first`: (utime of the tie, the arm that goes first).
    tie: Option<(i64, Arm)>,
    /// The suturing skills, for an MTS scene (`suturing.rs`).
    suturing: Option<Suturing>,
    /// Moves to the bowl started so far, by any arm: the next one aims at drop spot `drops`.
    drops: usize,
    /// Motion coordination (`<ps:coordinate>`), once a plan asks for it (`sim_skills/coordinated.rs`).
    gate: Option<MotionGate>,
    /// Commands of coordinated arms that a schedule has start later: (due utime, arm, command),
    /// given to the gate at their time, as the schedule placed them (the gate reserves from
    /// what it is asked, and a reservation far ahead would hold up the arms around it).
    deferred: Vec<(i64, String, GatedCommand)>,
    /// Trace entries of the gate (held and sent commands), for `exec/event`.
    notes: Vec<TraceEntry>,
    /// The action being started, as the trace writes it (the label of its motion).
    starting: String,
    /// `<ps:coordinate yield=..>`: where an arm goes to break a waits-for cycle.
    yield_to: Option<MoveTarget>,
    /// `<ps:coordinate make_way=..>`: where a finished arm goes when it stands in another's way.
    make_way: Option<MoveTarget>,
    /// The schedule being followed (`<ps:schedule>`, `sim_skills/scheduled.rs`).
    schedule: Option<scheduled::ActiveSchedule>,
}

mod coordinated;
mod scheduled;
pub use scheduled::{ScheduleReport, MOVED_M};

impl SimSkills {
    /// Skills for the arms named in `params.rcm_positions`; `rng` is the trial's seeded RNG.
    pub fn new(params: SkillParams, rng: ChaCha8Rng) -> Result<Self, SkillError> {
        let mut arms = Vec::new();
        for (name, rcm) in &params.rcm_positions {
            let arm = name
                .parse::<Arm>()
                .map_err(|e| SkillError::new(e.to_string()))?;
            let home = params
                .home_poses
                .iter()
                .find(|(n, _)| n == name)
                .map(|(_, pose)| *pose);
            arms.push((
                arm,
                ArmSkill {
                    view: None,
                    home,
                    rcm: *rcm,
                    pieces: Vec::new(),
                    current_piece: None,
                    last_grasp_utime: None,
                    holding: false,
                    drops: 0,
                    over_bowl: false,
                },
            ));
        }
        let suturing = match &params.suturing {
            Some(p) => Some(Suturing::new(p.clone()).map_err(|e| SkillError::new(e.to_string()))?),
            None => None,
        };
        Ok(Self {
            params,
            arms,
            detections: None,
            utime: 0,
            next_command_id: 1,
            in_flight: Vec::new(),
            completions: Vec::new(),
            outbox: Vec::new(),
            rng,
            bowl_seen: None,
            tie: None,
            suturing,
            drops: 0,
            gate: None,
            deferred: Vec::new(),
            notes: Vec::new(),
            starting: String::new(),
            yield_to: None,
            make_way: None,
            schedule: None,
        })
    }

    /// Takes in what arrived during one tick: arm states and, if any, the detections of a capture.
    /// Returns the actions that ended, in action-id order.
    pub fn observe(
        &mut self,
        utime: i64,
        views: &[ArmView],
        detections: Option<DetectionSet>,
    ) -> Vec<(ActionId, Outcome)> {
        self.utime = utime;
        for view in views {
            if let Some(i) = self
                .arms
                .iter()
                .position(|(a, _)| a.to_string() == view.name)
            {
                let slot = &mut self.arms[i].1;
                slot.home.get_or_insert(view.measured_cp);
                slot.view = Some(view.clone());
            }
        }
        if let Some(s) = self.suturing.as_mut() {
            let views: Vec<(Arm, ArmView)> = self
                .arms
                .iter()
                .filter_map(|(a, slot)| Some((*a, slot.view.clone()?)))
                .collect();
            s.observe(&views, detections.as_ref().map(|d| &d.detections[..]));
            let ended = s.tick(&mut self.next_command_id, &mut self.outbox);
            self.completions.extend(ended);
        }
        if let Some(d) = detections {
            if let Some(bowl) = d.detections.iter().find(|d| d.label == "bowl") {
                if self.bowl_seen.is_none_or(|(_, area)| bowl.area_px > area) {
                    self.bowl_seen = Some((bowl.position_world, bowl.area_px));
                }
            }
            self.detections = Some(d);
        }
        self.gate_tick();
        let mut still = Vec::new();
        for flight in std::mem::take(&mut self.in_flight) {
            match self.check(&flight) {
                Some(outcome) => self.completions.push((flight.id, outcome)),
                None => still.push(flight),
            }
        }
        self.in_flight = still;
        self.take_completions()
    }

    /// What the skills wait for, if nothing but an arm's operating state, a look's detections or
    /// the time of a command held for its schedule can make them act (observing a tick that shows
    /// none of them then changes nothing and sends nothing); `None` if they must see the next
    /// tick: a needle stream sends a setpoint every control period, the motion gate retries or
    /// releases held commands, or something is still to hand over.
    pub fn waits(&self) -> Option<SkillWaits> {
        let pending = !self.completions.is_empty() || !self.outbox.is_empty();
        let streaming = self.suturing.as_ref().is_some_and(|s| s.streaming());
        let gated = self.gate.as_ref().is_some_and(|g| {
            self.arms
                .iter()
                .any(|(arm, _)| g.holds_any(&arm.to_string()))
        });
        if pending || streaming || gated || !self.notes.is_empty() {
            return None;
        }
        let mut waits = SkillWaits {
            until_utime: self.deferred.iter().map(|(at, ..)| *at).min(),
            ..SkillWaits::default()
        };
        for flight in &self.in_flight {
            match flight.waiting {
                Waiting::Arm { command_id, .. } => {
                    let arm = self.arms.get(flight.arm?)?.0;
                    waits.arms.push((arm.to_string(), command_id));
                }
                Waiting::Look { .. } => waits.looking = true,
            }
        }
        Some(waits)
    }

    /// What the trial's balanced throw split (`assign split="balanced"`) chose and predicted.
    pub fn throw_split_report(&self) -> Option<ThrowSplitReport> {
        self.suturing.as_ref()?.split_report().cloned()
    }

    /// Actions that ended without waiting for the world (pick, assign, refused commands).
    pub fn take_completions(&mut self) -> Vec<(ActionId, Outcome)> {
        let mut out = std::mem::take(&mut self.completions);
        out.sort_by_key(|(id, _)| *id);
        out
    }

    /// Commands to send this tick.
    pub fn take_outbox(&mut self) -> Vec<ExecCommand> {
        std::mem::take(&mut self.outbox)
    }

    fn check(&mut self, flight: &InFlight) -> Option<Outcome> {
        match &flight.waiting {
            Waiting::Look { request_utime } => {
                // Any frame captured at or after the request answers it: when two arms look in turn
                // before the first capture is answered, the executive waits for the later one only.
                let d = self.detections.as_ref()?;
                (d.request_utime >= *request_utime).then_some(Outcome::Done)
            }
            Waiting::Arm {
                command_id,
                closing_jaw,
                opening_jaw,
            } => {
                let i = flight.arm?;
                let slot = &mut self.arms[i].1;
                let view = slot.view.as_ref()?;
                if view.command_id != *command_id {
                    return None;
                }
                match view.operating_state {
                    OperatingState::Busy => None,
                    OperatingState::Fault => Some(Outcome::Fault(
                        view.fault.clone().unwrap_or_else(|| "arm fault".into()),
                    )),
                    OperatingState::Idle if *closing_jaw => {
                        if view.jaw_measured_rad > JAW_CLOSED_RAD + JAW_HOLDING_MARGIN_RAD {
                            slot.holding = true;
                            slot.last_grasp_utime = Some(self.utime);
                            if let Some(p) = slot.current_piece {
                                slot.pieces[p].taken = true;
                            }
                            Some(Outcome::Done)
                        } else {
                            if let Some(p) = slot.current_piece {
                                slot.pieces[p].misses += 1;
                            }
                            Some(Outcome::Missed)
                        }
                    }
                    OperatingState::Idle => {
                        // The jaw opening over the bowl ended: the piece is dropped.
                        if slot.over_bowl && *opening_jaw {
                            if let Some(p) = slot.current_piece {
                                if slot.pieces[p].taken {
                                    slot.pieces[p].dropped = true;
                                }
                            }
                        }
                        Some(Outcome::Done)
                    }
                }
            }
        }
    }

    fn arm_index(&self, arm: Arm) -> Result<usize, SkillError> {
        self.arms
            .iter()
            .position(|(a, _)| *a == arm)
            .ok_or_else(|| SkillError::new(format!("the scene has no arm {arm}")))
    }

    /// The arms (indices, in the scene's order) holding a piece grasped at the latest instant any
    /// holding arm closed its jaws on one: more than one is a tie at the bowl (`grasped_together`).
    fn tied_grasp(&self) -> Vec<usize> {
        let latest = self
            .arms
            .iter()
            .filter(|(_, s)| s.holding)
            .filter_map(|(_, s)| s.last_grasp_utime)
            .max();
        (0..self.arms.len())
            .filter(|&k| {
                let s = &self.arms[k].1;
                s.holding && latest.is_some() && s.last_grasp_utime == latest
            })
            .collect()
    }

    fn tip(&self, i: usize) -> Result<Point3<f64>, SkillError> {
        self.arms[i]
            .1
            .view
            .as_ref()
            .map(|v| Point3::from(v.measured_cp.translation.vector))
            .ok_or_else(|| SkillError::new(format!("no state from {} yet", self.arms[i].0)))
    }

    fn latest(&self) -> Result<&DetectionSet, SkillError> {
        self.detections
            .as_ref()
            .ok_or_else(|| SkillError::new("no detections yet: the plan must look first"))
    }

    fn bowl(&self) -> Result<Point3<f64>, SkillError> {
        self.bowl_seen
            .map(|(p, _)| p)
            .ok_or_else(|| SkillError::new("perception has not found the bowl"))
    }

    /// Pieces lying on the tissue outside the bowl, from the latest detections.
    fn pieces_on_tissue(&self) -> Result<Vec<Point3<f64>>, SkillError> {
        let bowl = self.bowl().ok();
        let surface = self.params.surface_height_m;
        Ok(self
            .latest()?
            .detections
            .iter()
            .filter(|d| d.label.starts_with("piece"))
            .map(|d| d.position_world)
            .filter(|p| p.z - surface < ON_SURFACE_M)
            .filter(|p| {
                bowl.is_none_or(|b| xy_distance(p, &b) > self.params.bowl_area_radius_m * 0.5)
            })
            .collect())
    }

    /// Pieces split evenly among the arms by how close they are to each tool tip (paper IV-A;
    /// [`split_evenly_by_distance`]).
    fn assign(&mut self, arms: &[Arm]) -> Result<(), SkillError> {
        if arms.is_empty() {
            return Err(SkillError::new("assign names no arm"));
        }
        let pieces = self.pieces_on_tissue()?;
        let indices: Vec<usize> = arms
            .iter()
            .map(|a| self.arm_index(*a))
            .collect::<Result<_, _>>()?;
        let tips: Vec<Point3<f64>> = indices
            .iter()
            .map(|&i| self.tip(i))
            .collect::<Result<_, _>>()?;
        let groups = split_evenly_by_distance(pieces, &tips);
        self.give_pieces(&indices, groups);
        Ok(())
    }

    /// Gives arm `indices[k]` the pieces `groups[k]`, in that order, none taken yet.
    fn give_pieces(&mut self, indices: &[usize], groups: Vec<Vec<Point3<f64>>>) {
        for (&i, group) in indices.iter().zip(groups) {
            let slot = &mut self.arms[i].1;
            slot.pieces = group
                .into_iter()
                .map(|position| AssignedPiece {
                    position,
                    taken: false,
                    misses: 0,
                    carrying: false,
                    dropped: false,
                    due: None,
                })
                .collect();
            slot.current_piece = None;
        }
    }

    /// The kinematics of `arm` as the scene gives them (its arm file and RCM pose).
    fn arm_kinematics(&self, arm: Arm) -> Result<ArmKinematics, SkillError> {
        let name = arm.to_string();
        let (_, file, world_from_rcm) = self
            .params
            .arm_models
            .iter()
            .find(|(n, ..)| *n == name)
            .ok_or_else(|| SkillError::new(format!("the scene gives no arm model of {name}")))?;
        let psm = Psm::load(file).map_err(|e| SkillError::new(format!("{name}: {e}")))?;
        Ok(ArmKinematics::new(&name, psm, *world_from_rcm))
    }

    /// Makes the nearest remaining assigned piece current, its position refreshed from the latest
    /// detections when perception still sees it there.
    fn pick(&mut self, i: usize) -> Result<(), SkillError> {
        let tip = self.tip(i)?;
        let seen = self.pieces_on_tissue().unwrap_or_default();
        let slot = &mut self.arms[i].1;
        let best = slot
            .pieces
            .iter()
            .enumerate()
            .filter(|(_, p)| !p.taken && p.misses < MAX_MISSES)
            .min_by(|(_, a), (_, b)| {
                xy_distance(&a.position, &tip).total_cmp(&xy_distance(&b.position, &tip))
            })
            .map(|(k, _)| k)
            .ok_or_else(|| SkillError::new("no assigned piece left to pick"))?;
        let piece = &mut slot.pieces[best];
        if let Some(fresh) = seen_at(&seen, &piece.position) {
            piece.position = fresh;
        }
        slot.current_piece = Some(best);
        Ok(())
    }

    fn at_height(&self, xy: &Point3<f64>, height_m: f64) -> Isometry3<f64> {
        pose_at_height(self.params.surface_height_m, xy, height_m)
    }

    fn move_goal(&self, i: usize, to: MoveTarget) -> Result<Isometry3<f64>, SkillError> {
        let slot = &self.arms[i].1;
        let current_piece = || {
            slot.current_piece
                .map(|k| slot.pieces[k].position)
                .ok_or_else(|| SkillError::new("no current piece: the plan must pick first"))
        };
        let clearance = self.params.clearance_height_m;
        Ok(match to {
            MoveTarget::AbovePiece => self.at_height(&current_piece()?, clearance),
            MoveTarget::Piece => self.at_height(&current_piece()?, self.params.grasp_height_m),
            MoveTarget::AboveBowl => {
                let bowl = self.bowl()?;
                let spot = bowl + self.params.drop_spots.offset(self.drops).push(0.0);
                self.at_height(&spot, clearance)
            }
            MoveTarget::AboveBowlOwnSide => {
                let rcms: Vec<Point3<f64>> = self.arms.iter().map(|(_, a)| a.rcm).collect();
                own_side_drop_goal(&self.params, &rcms, &slot.rcm, &self.bowl()?, slot.drops)
            }
            MoveTarget::ClearOfBowl => {
                let bowl = self.bowl()?;
                let away = Vector3::new(slot.rcm.x - bowl.x, slot.rcm.y - bowl.y, 0.0);
                let away = if away.norm() > 1e-9 {
                    away.normalize()
                } else {
                    Vector3::x()
                };
                let p = bowl + away * self.params.bowl_area_radius_m;
                self.at_height(&p, clearance)
            }
            MoveTarget::Clear => self.at_height(&self.tip(i)?, clearance),
            MoveTarget::Home => slot
                .home
                .ok_or_else(|| SkillError::new("no state from the arm yet"))?,
            MoveTarget::Entry | MoveTarget::Needle => {
                return Err(SkillError::new(format!(
                    "move to `{to:?}` is a suturing target, which these skills do not drive yet"
                )))
            }
        })
    }

    fn send(&mut self, id: ActionId, i: usize, command: ArmCommand, closing_jaw: bool) {
        self.send_not_before(id, i, command, closing_jaw, None);
    }

    /// [`Self::send`] for a command that a coordinated arm is not to start before
    /// `not_before_utime` (its schedule's time).
    fn send_not_before(
        &mut self,
        id: ActionId,
        i: usize,
        command: ArmCommand,
        closing_jaw: bool,
        not_before_utime: Option<i64>,
    ) {
        let command_id = self.next_command_id;
        self.next_command_id += 1;
        let opening_jaw = matches!(command, ArmCommand::JawMoveJp(rad) if rad > JAW_CLOSED_RAD);
        self.in_flight.push(InFlight {
            id,
            waiting: Waiting::Arm {
                command_id,
                closing_jaw,
                opening_jaw: opening_jaw && !closing_jaw,
            },
            arm: Some(i),
        });
        let arm = self.arms[i].0.to_string();
        if self.gate.as_ref().is_some_and(|g| g.coordinates(&arm)) {
            let gated = GatedCommand {
                action_id: id,
                label: self.starting.clone(),
                command_id,
                command,
            };
            match not_before_utime {
                Some(due) if due > self.utime => self.deferred.push((due, arm, gated)),
                _ => self.submit_gated(&arm, gated),
            }
            return;
        }
        self.outbox.push(ExecCommand::Arm {
            arm,
            command_id,
            command,
        });
    }
}

impl SimSkills {
    /// The actions the suturing skills own (assign, next_throw, the moves, insert, extract); a jaw
    /// action also tells them, then runs as the shared jaw skill. `None`: not theirs.
    fn start_suturing(
        &mut self,
        s: &mut Suturing,
        id: ActionId,
        action: &SkillAction,
    ) -> Option<Result<(), SkillError>> {
        let fault = |e: SutureError| Outcome::Fault(e.to_string());
        let outcome = |r: Result<(), SutureError>| r.map_or_else(fault, |()| Outcome::Done);
        match action {
            SkillAction::Assign { arms, split } => {
                let start_s = self.utime as f64 / 1e6;
                self.completions
                    .push((id, outcome(s.assign(arms, *split, start_s))))
            }
            SkillAction::NextThrow { arm } => {
                self.completions.push((id, outcome(s.next_throw(*arm))))
            }
            SkillAction::Move { arm, to } => {
                let i = match self.arm_index(*arm) {
                    Ok(i) => i,
                    Err(e) => return Some(Err(e)),
                };
                match s.move_goal(*arm, *to) {
                    Ok(goal) => self.send(id, i, ArmCommand::MoveCp(goal), false),
                    Err(e) => self.completions.push((id, fault(e))),
                }
            }
            SkillAction::Jaw { arm, to } => {
                return s
                    .jaw(*arm, *to == JawTarget::Closed)
                    .err()
                    .map(|e| Err(SkillError::new(e.to_string())))
            }
            SkillAction::Insert { arm } | SkillAction::Extract { arm, .. } => {
                let until = match action {
                    SkillAction::Extract { until, .. } => Some(*until),
                    _ => None,
                };
                let r =
                    s.start_stream(id, *arm, until, &mut self.next_command_id, &mut self.outbox);
                if let Err(e) = r {
                    self.completions.push((id, fault(e)));
                }
            }
            _ => return None,
        }
        Some(Ok(()))
    }
}

impl Skills for SimSkills {
    fn start(&mut self, id: ActionId, action: &SkillAction) -> Result<(), SkillError> {
        self.starting = action.to_string();
        self.refuse_uncoordinated_stream(action)?;
        if let Some(mut suturing) = self.suturing.take() {
            let handled = self.start_suturing(&mut suturing, id, action);
            self.suturing = Some(suturing);
            if let Some(result) = handled {
                return result;
            }
        }
        match action {
            SkillAction::Look { .. } => {
                let request_utime = self.utime;
                self.outbox.push(ExecCommand::Capture { request_utime });
                self.in_flight.push(InFlight {
                    id,
                    waiting: Waiting::Look { request_utime },
                    arm: None,
                });
            }
            SkillAction::Assign { arms, split } => {
                if *split != AssignSplit::Even {
                    return Err(SkillError::new(format!(
                        "assign split=\"{}\": balanced blocks are for throws (an MTS scene); \
                         pieces are split evenly, or by ps:schedule",
                        "balanced"
                    )));
                }
                self.assign(arms)?;
                self.completions.push((id, Outcome::Done));
            }
            SkillAction::Schedule { arms } => {
                self.schedule(arms)?;
                self.completions.push((id, Outcome::Done));
            }
            SkillAction::Pick { arm } => {
                let i = self.arm_index(*arm)?;
                match self.scheduled_pick(i) {
                    Some(picked) => picked?,
                    None => self.pick(i)?,
                }
                self.completions.push((id, Outcome::Done));
            }
            SkillAction::Move { arm, to } => {
                let i = self.arm_index(*arm)?;
                let goal = self.move_goal(i, *to)?;
                if to.is_over_bowl() {
                    self.drops += 1;
                    self.arms[i].1.drops += 1;
                    let slot = &mut self.arms[i].1;
                    if let Some(p) = slot.current_piece {
                        if slot.pieces[p].taken {
                            slot.pieces[p].carrying = true;
                        }
                    }
                }
                self.arms[i].1.over_bowl = to.is_over_bowl();
                let due = self.scheduled_start(i, *to);
                self.send_not_before(id, i, ArmCommand::MoveCp(goal), false, due);
            }
            SkillAction::Jaw { arm, to } => {
                let i = self.arm_index(*arm)?;
                let (rad, closing) = match to {
                    JawTarget::Open => (JAW_OPEN_RAD, false),
                    JawTarget::Closed => (JAW_CLOSED_RAD, true),
                };
                if !closing {
                    self.arms[i].1.holding = false;
                }
                self.send(id, i, ArmCommand::JawMoveJp(rad), closing);
            }
            SkillAction::NextThrow { .. }
            | SkillAction::Insert { .. }
            | SkillAction::Extract { .. } => {
                return Err(SkillError::new(format!(
                    "`{action:?}`: the suturing skills are not implemented yet"
                )))
            }
        }
        Ok(())
    }

    fn guard(&mut self, guard: &NamedGuard) -> Result<bool, SkillError> {
        match guard {
            NamedGuard::PiecesLeft(arm) => {
                let i = self.arm_index(*arm)?;
                Ok(self.arms[i]
                    .1
                    .pieces
                    .iter()
                    .any(|p| !p.taken && p.misses < MAX_MISSES))
            }
            NamedGuard::ThrowsLeft(arm) => match &self.suturing {
                Some(s) => s
                    .throws_left(*arm)
                    .map_err(|e| SkillError::new(e.to_string())),
                None => Err(SkillError::new("throws_left: this scene has no throws")),
            },
            NamedGuard::GraspedTogether => Ok(self.tied_grasp().len() > 1),
            NamedGuard::BowlTurn(arm) => self.bowl_turn(*arm),
            NamedGuard::WaitsHome(arm) => self.waits_home(*arm),
            NamedGuard::BowlFirst(arm) => {
                let tied = self.tied_grasp();
                let tie_utime = tied
                    .first()
                    .and_then(|&k| self.arms[k].1.last_grasp_utime)
                    .unwrap_or(self.utime);
                if let Some((utime, first)) = self.tie {
                    if utime == tie_utime {
                        return Ok(first == *arm);
                    }
                }
                // Among the arms of the tie; outside a tie, among all.
                let candidates: Vec<usize> = if tied.len() > 1 {
                    tied
                } else {
                    (0..self.arms.len()).collect()
                };
                let bowl = self.bowl()?;
                let mut best: Vec<(f64, Arm)> = Vec::new();
                for k in candidates {
                    let d = (self.tip(k)? - bowl).norm();
                    best.push((d, self.arms[k].0));
                }
                best.sort_by(|a, b| a.0.total_cmp(&b.0));
                let first = if best.len() > 1 && (best[0].0 - best[1].0).abs() < 1e-9 {
                    let tied: Vec<Arm> = best
                        .iter()
                        .filter(|(d, _)| (d - best[0].0).abs() < 1e-9)
                        .map(|(_, a)| *a)
                        .collect();
                    tied[self.rng.gen_range(0..tied.len())]
                } else {
                    best[0].1
                };
                self.tie = Some((tie_utime, first));
                Ok(first == *arm)
            }
        }
    }

    fn coordinate(
        &mut self,
        arms: &[Arm],
        yield_to: Option<MoveTarget>,
        make_way: Option<MoveTarget>,
    ) -> Result<(), SkillError> {
        self.start_coordinating(arms, yield_to, make_way)
    }
}

/// The detection among `seen` that is the piece at `at`: the nearest within [`SAME_PIECE_M`] (xy).
fn seen_at(seen: &[Point3<f64>], at: &Point3<f64>) -> Option<Point3<f64>> {
    seen.iter()
        .filter(|q| xy_distance(q, at) < SAME_PIECE_M)
        .min_by(|a, b| xy_distance(a, at).total_cmp(&xy_distance(b, at)))
        .copied()
}

/// The tool pointing down ([`tool_down_rotation`]), its tip `height_m` above the surface over `xy`:
/// the pose of `above_piece`, `piece` and the other targets at a height.
pub fn pose_at_height(surface_height_m: f64, xy: &Point3<f64>, height_m: f64) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::new(xy.x, xy.y, surface_height_m + height_m),
        tool_down_rotation(),
    )
}

/// Which way (xy) an arm's own side of the bowl lies: from the bowl's midpoint away from the mean
/// of every arm's direction (from the midpoint to its RCM, `rcms`) towards the arm's own (`own`);
/// with two arms facing each other, straight towards its side of the line between them.
pub fn bowl_side(rcms: &[Point3<f64>], own: &Point3<f64>, bowl: &Point3<f64>) -> Vector2<f64> {
    let toward = |rcm: &Point3<f64>| {
        let v = Vector2::new(rcm.x - bowl.x, rcm.y - bowl.y);
        if v.norm() > 1e-12 {
            v.normalize()
        } else {
            v
        }
    };
    let mean = rcms.iter().map(toward).sum::<Vector2<f64>>() / rcms.len().max(1) as f64;
    toward(own) - mean
}

/// The goal of `above_bowl_own_side` for the `k`-th own-side drop (from 0) of the arm whose RCM is
/// `own` among the scene's arms' `rcms`, over the perceived bowl midpoint `bowl`: the clearance
/// height above its drop spot, the jaws turned to open across its side ([`jaws_across`]).
pub fn own_side_drop_goal(
    params: &SkillParams,
    rcms: &[Point3<f64>],
    own: &Point3<f64>,
    bowl: &Point3<f64>,
    k: usize,
) -> Isometry3<f64> {
    let side = bowl_side(rcms, own, bowl);
    let spot = bowl + params.drop_spots.offset_on_side(k, side).push(0.0);
    let mut goal = pose_at_height(params.surface_height_m, &spot, params.clearance_height_m);
    goal.rotation = jaws_across(side) * goal.rotation;
    goal
}

/// The turn about the vertical that makes an arm dropping on its own side of the bowl (`side`, xy,
/// from the midpoint towards it) open its jaws across that direction instead of along it. The
/// jaws open in the tool-tip frame's y–z plane (`world::geometry`), and the tool pointing down
/// ([`tool_down_rotation`]) has the tip's y along the world's x: with the arms on either side of
/// the bowl in x, open jaws reach towards each other. Turned so the tip's y is perpendicular to
/// `side` (the smaller of the two turns that do it, within ±90°), two arms standing at their own
/// spots spread their jaws past each other. No turn for a zero `side`.
fn jaws_across(side: Vector2<f64>) -> UnitQuaternion<f64> {
    if side.norm() < 1e-12 {
        return UnitQuaternion::identity();
    }
    let half_turn = std::f64::consts::PI;
    let mut angle = side.y.atan2(side.x) + half_turn / 2.0;
    while angle > half_turn / 2.0 {
        angle -= half_turn;
    }
    while angle <= -half_turn / 2.0 {
        angle += half_turn;
    }
    UnitQuaternion::from_axis_angle(&Vector3::z_axis(), angle)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The tip's y (the direction the jaws spread in) after the turn, in the world.
    fn jaw_spread(side: Vector2<f64>) -> Vector3<f64> {
        (jaws_across(side) * tool_down_rotation()) * Vector3::y()
    }

    #[test]
    fn jaws_open_across_the_side_and_the_tool_still_points_down() {
        for deg in [0.0_f64, 30.0, 90.0, 135.0, 180.0, 250.0, -60.0] {
            let side = Vector2::new(deg.to_radians().cos(), deg.to_radians().sin());
            let spread = jaw_spread(side);
            assert!(
                spread.xy().dot(&side).abs() < 1e-12,
                "side {deg} deg: jaws spread along {spread:?}"
            );
            let z = (jaws_across(side) * tool_down_rotation()) * Vector3::z();
            assert!((z - Vector3::new(0.0, 0.0, -1.0)).norm() < 1e-12);
            // The smaller of the two turns: at most a quarter turn from pointing down as usual.
            assert!(jaws_across(side).angle() <= std::f64::consts::FRAC_PI_2 + 1e-12);
        }
        // Two arms facing each other in x: untouched the jaws would spread along x, at each other.
        assert!((tool_down_rotation() * Vector3::y() - Vector3::x()).norm() < 1e-12);
        assert_eq!(jaws_across(Vector2::zeros()), UnitQuaternion::identity());
    }
}
