//! The multi-throw suturing skills (paper III-B, IV-B): throws split in contiguous blocks, the needle
//! brought onto each throw's circle, streamed through, regrasped on the exit side and drawn out.

use std::f64::consts::PI;

use nalgebra::{Isometry3, Point3, Translation3};

mod error;
mod predict;
mod streaming;

pub use error::SutureError;
pub use predict::{ArmBlock, ThrowSplitReport, ThrowTime};

use super::arc_stream::{ArcPath, StreamArm};
use super::coordination::ArmKinematics;
use super::schedule::mts::{best_split, even_bounds, SplitInstance};
use super::suture_params::{NeedleGrasp, SutureParams};
use super::throw_marks::{ThrowMarks, ThrowSlot, SAME_THROW_ALONG_M};
use super::view::{ArmView, Detection};
use crate::arm_api::{start_joints, CONTROL_PERIOD_UTIME, HOME_JOINTS};
use crate::exec::{Arm, AssignSplit, ExtractUntil, MoveTarget};
use crate::kinematics::{tool_down_rotation, JointPositions, Psm};
use crate::world::ThrowArc;

/// The needle waits on its throw's circle with the tip this far (rad) before the entry point, above
/// the tissue, before the insertion streams it in. Chosen: 0.3 rad (3 mm of needle), as tests/sim_mts.rs.
pub const APPROACH_RAD: f64 = 0.3;
/// `extract until=out` draws on this far (rad) past the tail leaving the exit. Chosen: 0.1 rad (1 mm).
pub const OUT_MARGIN_RAD: f64 = 0.1;
/// The arm's pose before it moves to insert must match the approach pose this well (m). Chosen: 1 mm,
/// below the scene's 1.5 mm entry tolerance.
pub const AT_APPROACH_M: f64 = 0.001;

/// The approach pose of a throw ([`MoveTarget::Entry`]): the jaws holding the needle (`grasp`, radius
/// `radius_m`) on the throw's circle with the tip [`APPROACH_RAD`] before the entry point.
fn entry_goal(arc: &ThrowArc, grasp: &NeedleGrasp, radius_m: f64) -> Isometry3<f64> {
    arc.needle_pose(-APPROACH_RAD) * grasp.jaw_from_needle(radius_m).inverse()
}

/// Where `insert` stops (progress, rad): the tip out of the exit, as far past it as the jaws
/// (`grasp`) stay clear of the entry, the slack between the two shared evenly.
fn insert_end_rad(arc: &ThrowArc, grasp: &NeedleGrasp) -> f64 {
    let slack = PI - grasp.angle_from_tail_rad - arc.tip_out_rad();
    arc.tip_out_rad() + slack / 2.0
}

/// Where `extract until=..` stops (progress, rad) for a needle inserted with `insert_grasp`.
fn extract_end_rad(arc: &ThrowArc, until: ExtractUntil, insert_grasp: &NeedleGrasp) -> f64 {
    match until {
        // A short end left in: half the insertion grasp's distance from the tail, so the regrasp
        // there is out of the tissue (paper IV-B, Case A).
        ExtractUntil::Partial => arc.drawn_out_rad() - insert_grasp.angle_from_tail_rad / 2.0,
        ExtractUntil::Out => arc.drawn_out_rad() + OUT_MARGIN_RAD,
    }
}

/// The executive's own account of one needle: who holds it and how, and where it is on which throw —
/// what the skills commanded, never the sim's ground truth.
#[derive(Debug, Clone)]
struct NeedleBelief {
    radius_m: f64,
    /// The grasp the needle came with (the scene's): the one insertion uses.
    insert_grasp: NeedleGrasp,
    held: Option<(usize, NeedleGrasp)>,
    /// The throw (index into `Suturing::slots`), its circle and the tip's progress, while in tissue.
    in_throw: Option<(usize, ThrowArc, f64)>,
}

#[derive(Debug)]
struct ArmState {
    arm: Arm,
    psm: Psm,
    world_from_rcm: Isometry3<f64>,
    world_from_home: Option<Isometry3<f64>>,
    view: Option<ArmView>,
    /// Joints the controller ends at after the commands sent so far (the same IK from the same seed).
    q: Option<JointPositions>,
    /// Assigned throws (indices into `Suturing::slots`), in order.
    assigned: Vec<usize>,
    current: Option<(usize, ThrowArc)>,
    /// A grasp the arm moved to (needle, grasp), taken when its jaws close.
    pending_grasp: Option<(usize, NeedleGrasp)>,
}

impl ArmState {
    /// The joints the sim's controller starts from (`arm_api::start_joints`): the home joints,
    /// through the scene's home pose if it has one; the home joints if that fails.
    fn controller_start_seed(&self) -> [f64; 6] {
        start_joints(
            &self.psm,
            &self.world_from_rcm,
            self.world_from_home.as_ref(),
            &HOME_JOINTS,
        )
        .unwrap_or(HOME_JOINTS)
    }
}

/// The suturing skills of one trial.
#[derive(Debug)]
pub struct Suturing {
    params: SutureParams,
    arms: Vec<ArmState>,
    needles: Vec<NeedleBelief>,
    marks: ThrowMarks,
    /// Throws as assigned: their marks, and whether each was completed.
    slots: Vec<(ThrowSlot, bool)>,
    /// The end of the wound the slots are counted from (the first assigned arm's RCM).
    first_end: Option<Point3<f64>>,
    streams: Vec<streaming::Stream>,
    /// What the last balanced split (`assign split="balanced"`) chose and predicted.
    split_report: Option<ThrowSplitReport>,
}

impl Suturing {
    pub fn new(params: SutureParams) -> Result<Self, SutureError> {
        let arms = params
            .arms
            .iter()
            .map(|a| {
                Ok(ArmState {
                    arm: a.arm,
                    psm: Psm::load(&a.arm_file)
                        .map_err(|source| SutureError::ArmFile { arm: a.arm, source })?,
                    world_from_rcm: a.world_from_rcm,
                    world_from_home: a.world_from_home,
                    view: None,
                    q: None,
                    assigned: Vec::new(),
                    current: None,
                    pending_grasp: None,
                })
            })
            .collect::<Result<Vec<_>, SutureError>>()?;
        let mut needles = Vec::new();
        for n in &params.needles {
            let holder = arms.iter().position(|a| a.arm == n.held_by);
            needles.push(NeedleBelief {
                radius_m: n.radius_m,
                insert_grasp: n.grasp,
                held: holder.map(|h| (h, n.grasp)),
                in_throw: None,
            });
        }
        Ok(Self {
            marks: ThrowMarks::on_surface(params.eye_world, params.surface_height_m),
            params,
            arms,
            needles,
            slots: Vec::new(),
            first_end: None,
            streams: Vec::new(),
            split_report: None,
        })
    }

    fn arm_index(&self, arm: Arm) -> Result<usize, SutureError> {
        self.arms
            .iter()
            .position(|a| a.arm == arm)
            .ok_or(SutureError::NoSuchArm(arm))
    }

    /// Takes in one tick: arm states and any fresh detections.
    pub fn observe(&mut self, views: &[(Arm, ArmView)], detections: Option<&[Detection]>) {
        for (arm, view) in views {
            if let Some(a) = self.arms.iter_mut().find(|a| a.arm == *arm) {
                if a.q.is_none() {
                    // The controller's start, solved as the sim does (arm_api): from the home
                    // joints, through the scene's home pose if it has one, to where the arm stands.
                    let seed = a.controller_start_seed();
                    let base = a.world_from_rcm.inverse() * view.measured_cp;
                    a.q = a.psm.ik(&base, &seed).ok();
                }
                a.view = Some(view.clone());
            }
        }
        if let Some(d) = detections {
            self.marks.add(d);
        }
    }

    /// Splits the throws in contiguous blocks along the wound, one per arm, all moving the same way
    /// (III-B): counted from the end on the first named arm's side, the blocks go to the arms in the
    /// order their RCMs lie along the wound (with two arms: the first from its end, the other from the
    /// middle; with three, the one between them takes the middle block). `split`: blocks of equal
    /// size, or the boundaries of least predicted makespan (`start_s`: the sim time now, from the
    /// plan's start, for the report).
    pub fn assign(
        &mut self,
        arms: &[Arm],
        split: AssignSplit,
        start_s: f64,
    ) -> Result<(), SutureError> {
        let first = arms.first().ok_or(SutureError::AssignNoArm)?;
        let first_end: Point3<f64> = self.arms[self.arm_index(*first)?]
            .world_from_rcm
            .translation
            .vector
            .into();
        let slots = self.marks.slots(&first_end)?;
        let n = self.params.throw_count;
        if slots.len() != n {
            return Err(SutureError::ThrowCount {
                found: slots.len(),
                marks: self.marks.len(),
                expected: n,
            });
        }
        self.slots = slots.into_iter().map(|s| (s, false)).collect();
        let mut indices: Vec<usize> = arms
            .iter()
            .map(|a| self.arm_index(*a))
            .collect::<Result<_, _>>()?;
        let mut along = Vec::with_capacity(indices.len());
        for &i in &indices {
            let rcm: Point3<f64> = self.arms[i].world_from_rcm.translation.vector.into();
            along.push((self.marks.along_of(&rcm, &first_end)?, i));
        }
        // Stable: arms level along the wound keep the plan's order.
        along.sort_by(|a, b| a.0.total_cmp(&b.0));
        indices = along.into_iter().map(|(_, i)| i).collect();
        self.first_end = Some(first_end);
        let bounds = match split {
            AssignSplit::Even => even_bounds(n, indices.len()),
            AssignSplit::Balanced => {
                let (bounds, report) = self.balanced_split(&indices, start_s)?;
                self.split_report = Some(report);
                bounds
            }
        };
        for (k, &i) in indices.iter().enumerate() {
            self.arms[i].assigned = (bounds[k]..bounds[k + 1]).collect();
            self.arms[i].current = None;
        }
        Ok(())
    }

    /// The split of least predicted makespan for the arms `indices` (in the order they stand along
    /// the wound), every split tried (`schedule::mts`), each arm's throws predicted from where it
    /// stands now ([`Self::predict_throws`]): the blocks' boundaries and the report.
    fn balanced_split(
        &self,
        indices: &[usize],
        start_s: f64,
    ) -> Result<(Vec<usize>, ThrowSplitReport), SutureError> {
        let n = self.slots.len();
        let mut block_s = Vec::with_capacity(indices.len());
        let mut times = Vec::with_capacity(indices.len());
        for (j, &i) in indices.iter().enumerate() {
            let a = &self.arms[i];
            let kinematics = self.arm_kinematics(i)?;
            let start = self.prediction_start(i)?;
            let mut rows = Vec::with_capacity(n + 1);
            let mut arm_times = Vec::with_capacity(n + 1);
            for from in 0..=n {
                // The first arm's block always starts at the first end.
                let (throws, why) = if from == n || (j == 0 && from > 0) {
                    (Vec::new(), None)
                } else {
                    self.predict_throws(i, &kinematics, start, from)
                };
                if let Some(e) = why {
                    tracing::debug!(arm = %a.arm, from = from + 1, reason = %e, "balanced split: throws out of reach");
                }
                let mut row = vec![0.0];
                for t in &throws {
                    row.push(row[row.len() - 1] + t.duration_s);
                }
                rows.push(row);
                arm_times.push(throws);
            }
            block_s.push(rows);
            times.push(arm_times);
        }
        let inst = SplitInstance { throws: n, block_s };
        let split = best_split(&inst)?;
        let even_makespan_s = inst.makespan(&even_bounds(n, indices.len()));
        let arms = indices
            .iter()
            .enumerate()
            .map(|(j, &i)| {
                let (a, b) = (split.bounds[j], split.bounds[j + 1]);
                ArmBlock {
                    arm: self.arms[i].arm.to_string(),
                    throws: (a + 1..=b).collect(),
                    predicted_s: split.arm_s[j],
                    throw_times: times[j][a][..b - a].to_vec(),
                }
            })
            .collect();
        tracing::info!(
            bounds = ?split.bounds,
            makespan_s = split.makespan_s,
            arms_s = ?split.arm_s,
            runner_up_s = ?split.runner_up_s,
            even_makespan_s = ?even_makespan_s,
            "balanced throw split"
        );
        // To the microsecond (sim time's unit): sums of control periods print as they read.
        let to_us = |s: f64| (s * 1e6).round() / 1e6;
        let report = ThrowSplitReport {
            start_s,
            predicted_makespan_s: to_us(split.makespan_s),
            predicted_completion_time_s: to_us(start_s + split.makespan_s),
            even_makespan_s: even_makespan_s.map(to_us),
            runner_up_makespan_s: split.runner_up_s.map(to_us),
            splits_tried: split.tried,
            arms,
        };
        tracing::debug!(
            report = %serde_json::to_string(&report).unwrap_or_default(),
            "balanced throw split: the prediction"
        );
        Ok((split.bounds, report))
    }

    /// Arm `i`'s kinematics for predictions: its arm file (loaded afresh) at its RCM.
    fn arm_kinematics(&self, i: usize) -> Result<ArmKinematics, SutureError> {
        let a = &self.arms[i];
        let psm = Psm::load(&self.params.arms[i].arm_file)
            .map_err(|source| SutureError::ArmFile { arm: a.arm, source })?;
        Ok(ArmKinematics::new(a.arm.to_string(), psm, a.world_from_rcm))
    }

    /// What the last balanced split chose and predicted.
    pub fn split_report(&self) -> Option<&ThrowSplitReport> {
        self.split_report.as_ref()
    }

    pub fn throws_left(&self, arm: Arm) -> Result<bool, SutureError> {
        let a = &self.arms[self.arm_index(arm)?];
        Ok(a.assigned.iter().any(|&s| !self.slots[s].1))
    }

    /// Makes the arm's next assigned throw current, its marks refreshed from the latest detections.
    pub fn next_throw(&mut self, arm: Arm) -> Result<(), SutureError> {
        let i = self.arm_index(arm)?;
        let slot = *self.arms[i]
            .assigned
            .iter()
            .find(|&&s| !self.slots[s].1)
            .ok_or(SutureError::NoThrowLeft(arm))?;
        let first_end = self
            .first_end
            .unwrap_or_else(|| self.arms[0].world_from_rcm.translation.vector.into());
        let fresh = self.marks.slots(&first_end)?;
        let along = self.slots[slot].0.along_m;
        if let Some(seen) = fresh
            .into_iter()
            .filter(|s| (s.along_m - along).abs() < SAME_THROW_ALONG_M)
            .min_by(|a, b| {
                (a.along_m - along)
                    .abs()
                    .total_cmp(&(b.along_m - along).abs())
            })
        {
            self.slots[slot].0 = seen;
        }
        let throw = self.slots[slot]
            .0
            .throw(slot + 1)
            .ok_or(SutureError::MarksUnseen { throw: slot + 1 })?;
        tracing::debug!(%arm, throw = throw.id, entry = ?throw.entry, exit = ?throw.exit, "next throw");
        let radius = self.radius_for(i);
        let arc = throw.arc(radius)?;
        self.arms[i].current = Some((slot, arc));
        Ok(())
    }

    fn radius_for(&self, arm: usize) -> f64 {
        self.needles
            .iter()
            .find(|n| n.held.is_some_and(|(h, _)| h == arm))
            .or(self.needles.first())
            .map(|n| n.radius_m)
            .unwrap_or(0.01)
    }

    fn held_needle(&self, arm: usize) -> Result<(usize, NeedleGrasp), SutureError> {
        self.needles
            .iter()
            .enumerate()
            .find_map(|(k, n)| n.held.filter(|(h, _)| *h == arm).map(|(_, g)| (k, g)))
            .ok_or(SutureError::NoNeedleHeld(self.arms[arm].arm))
    }

    fn tip(&self, arm: usize) -> Result<Isometry3<f64>, SutureError> {
        self.arms[arm]
            .view
            .as_ref()
            .map(|v| v.measured_cp)
            .ok_or(SutureError::NoState(self.arms[arm].arm))
    }

    fn stream_arm(&self, arm: usize) -> StreamArm<'_> {
        StreamArm {
            psm: &self.arms[arm].psm,
            world_from_rcm: &self.arms[arm].world_from_rcm,
            period_s: CONTROL_PERIOD_UTIME as f64 / 1e6,
        }
    }

    /// The goal of `move to=T` for the suturing task; updates the joints the arm will end at.
    pub fn move_goal(&mut self, arm: Arm, to: MoveTarget) -> Result<Isometry3<f64>, SutureError> {
        let i = self.arm_index(arm)?;
        let goal = match to {
            MoveTarget::Entry => {
                let (_, grasp) = self.held_needle(i)?;
                let (_, arc) = self.arms[i]
                    .current
                    .clone()
                    .ok_or(SutureError::NoCurrentThrow(arm))?;
                entry_goal(&arc, &grasp, arc.radius_m)
            }
            MoveTarget::Needle => self.regrasp_goal(i)?,
            MoveTarget::Clear => {
                let tip = self.tip(i)?;
                let mut t = tip.translation;
                t.z =
                    t.z.max(self.params.surface_height_m + self.params.clearance_height_m);
                Isometry3::from_parts(t, tip.rotation)
            }
            MoveTarget::Home => {
                // Parked straight below the RCM at the clearance height: outside the wound's span, the
                // other arm's side and the endoscope's view.
                let rcm = self.arms[i].world_from_rcm.translation.vector;
                Isometry3::from_parts(
                    Translation3::new(
                        rcm.x,
                        rcm.y,
                        self.params.surface_height_m + self.params.clearance_height_m,
                    ),
                    tool_down_rotation(),
                )
            }
            other => return Err(SutureError::NotATarget(other)),
        };
        self.commanded(i, &goal);
        Ok(goal)
    }

    /// Tracks the joints the controller solves for a commanded goal (warm-started IK, as the arm does).
    fn commanded(&mut self, i: usize, goal: &Isometry3<f64>) {
        let a = &mut self.arms[i];
        if let Some(q) = a.q {
            if let Ok(next) = a.psm.ik(&(a.world_from_rcm.inverse() * goal), &q) {
                a.q = Some(next);
            }
        }
    }

    /// A grasp on the exposed exit side of the needle in the tissue nearest the arm: near the tail
    /// (the insertion grasp) once that part is out, else mid-way along what shows past the exit. Of
    /// the grasp and its half-turn, the first whose draw-out the arm can follow without a branch flip.
    fn regrasp_goal(&mut self, i: usize) -> Result<Isometry3<f64>, SutureError> {
        let tip = self.tip(i)?.translation.vector;
        let (k, arc, progress) = self
            .needles
            .iter()
            .enumerate()
            .filter(|(_, n)| n.held.is_none())
            .filter_map(|(k, n)| n.in_throw.as_ref().map(|(_, arc, p)| (k, arc.clone(), *p)))
            .min_by(|a, b| {
                let da = (a.1.world_from_circle.translation.vector - tip).norm();
                let db = (b.1.world_from_circle.translation.vector - tip).norm();
                da.total_cmp(&db)
            })
            .ok_or(SutureError::NoNeedleInTissue(self.arms[i].arm))?;
        let q = self.arms[i].q.ok_or(SutureError::NoJointState)?;
        let needle = &self.needles[k];
        let (goal, grasp) =
            self.regrasp_on(i, &q, needle.radius_m, &needle.insert_grasp, &arc, progress)?;
        self.arms[i].pending_grasp = Some((k, grasp));
        Ok(goal)
    }

    /// The regrasp of a needle (radius, insertion grasp) standing at `progress` on `arc`, for arm
    /// `i` at joints `q`: the jaw pose and the grasp it takes ([`Self::regrasp_goal`]'s choice).
    fn regrasp_on(
        &self,
        i: usize,
        q: &JointPositions,
        radius_m: f64,
        insert_grasp: &NeedleGrasp,
        arc: &ThrowArc,
        progress: f64,
    ) -> Result<(Isometry3<f64>, NeedleGrasp), SutureError> {
        let past_exit = (progress - arc.tip_out_rad()).clamp(0.0, PI);
        let insert_angle = insert_grasp.angle_from_tail_rad;
        let (angle, prefer_half_turn) = if PI - past_exit < insert_angle {
            (insert_angle, false)
        } else {
            (PI - past_exit / 2.0, true)
        };
        // The needle's axis along the jaws, which point away from the RCM (III-B's single-arm throws).
        let away = arc.world_from_circle.translation.vector
            - self.arms[i].world_from_rcm.translation.vector;
        let axis = arc.world_from_circle.rotation * nalgebra::Vector3::z();
        let axis_sign = if axis.dot(&away) >= 0.0 { 1.0 } else { -1.0 };
        let mut tried = Vec::new();
        for half_turn in [prefer_half_turn, !prefer_half_turn] {
            let grasp = NeedleGrasp {
                angle_from_tail_rad: angle,
                depth_m: insert_grasp.depth_m,
                axis_sign,
                half_turn,
            };
            let path = ArcPath {
                arc: arc.clone(),
                jaw_from_needle: grasp.jaw_from_needle(radius_m),
                from_rad: progress,
                to_rad: arc.drawn_out_rad() + OUT_MARGIN_RAD,
            };
            let goal = path.jaw_pose(progress);
            let stream = self.stream_arm(i);
            match stream.ik(&goal, q).and_then(|q0| stream.plan(&path, &q0)) {
                Ok(_) => return Ok((goal, grasp)),
                Err(e) => tried.push(format!("half turn {half_turn}: {e}")),
            }
        }
        Err(SutureError::NoRegrasp {
            arm: self.arms[i].arm,
            tried: tried.join("; "),
        })
    }

    /// The jaws open (drops the needle in place) or close (takes the grasp the arm moved to).
    pub fn jaw(&mut self, arm: Arm, closing: bool) -> Result<(), SutureError> {
        let i = self.arm_index(arm)?;
        if closing {
            if let Some((k, grasp)) = self.arms[i].pending_grasp.take() {
                self.needles[k].held = Some((i, grasp));
            }
        } else {
            for n in &mut self.needles {
                if n.held.is_some_and(|(h, _)| h == i) {
                    n.held = None;
                }
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::exec::ActionId;
    use crate::skills::suture_params::SutureParams;
    use crate::world::{SceneConfig, Throw};
    use nalgebra::Point3;

    fn suturing(seed: u64) -> (Suturing, Vec<Throw>) {
        suturing_in("mts", seed)
    }

    fn suturing_in(scene: &str, seed: u64) -> (Suturing, Vec<Throw>) {
        let file = crate::models::models_dir(None).join(format!("scenes/{scene}.toml"));
        let scene = SceneConfig::load(&file).unwrap();
        let layout = scene.layout(seed).unwrap();
        let params = SutureParams::from_scene(&scene, &layout).unwrap().unwrap();
        (Suturing::new(params).unwrap(), layout.throws)
    }

    /// Perfect detections of every mark, on the surface (as perception reports an unhidden one).
    fn marks(throws: &[Throw]) -> Vec<Detection> {
        throws
            .iter()
            .flat_map(|t| [t.entry, t.exit])
            .map(|p: Point3<f64>| Detection {
                label: "throw_mark".into(),
                position_world: p,
                area_px: 58.0,
            })
            .collect()
    }

    #[test]
    fn two_arms_take_contiguous_blocks_the_first_from_its_end_the_second_from_the_middle() {
        let (mut s, throws) = suturing(3);
        s.observe(&[], Some(&marks(&throws)));
        s.assign(&[Arm::PSM1, Arm::PSM2], AssignSplit::Even, 0.0)
            .unwrap();
        assert_eq!(s.arms[0].assigned, vec![0, 1, 2]);
        assert_eq!(s.arms[1].assigned, vec![3, 4, 5]);
        // Slot k is the scene's throw k+1 (throw 1 at PSM1's +x end), both arms moving towards -x.
        for (k, t) in throws.iter().enumerate() {
            let seen = s.slots[k].0.throw(k + 1).unwrap();
            assert!((seen.entry - t.entry).norm() < 1e-12, "throw {}", t.id);
            assert!((seen.exit - t.exit).norm() < 1e-12, "throw {}", t.id);
        }
        s.next_throw(Arm::PSM2).unwrap();
        assert_eq!(s.arms[1].current.as_ref().unwrap().0, 3);
        assert!(s.throws_left(Arm::PSM2).unwrap());
        // A completed throw is not handed out again; when all are, none is left.
        for k in 3..6 {
            s.slots[k].1 = true;
        }
        assert!(!s.throws_left(Arm::PSM2).unwrap());
        assert!(s.next_throw(Arm::PSM2).is_err());
        assert!(s.throws_left(Arm::PSM1).unwrap());
    }

    #[test]
    fn three_arms_take_three_blocks_in_the_order_they_stand_along_the_wound() {
        // mts3: PSM1 at the +x end, PSM3 beside it further round, PSM2 at the -x end.
        let psm3: Arm = "PSM3".parse().unwrap();
        for seed in 0..4 {
            let (mut s, throws) = suturing_in("mts3", seed);
            s.observe(&[], Some(&marks(&throws)));
            // Named in any order, the arms take the blocks on their sides, counted from the first
            // named arm's end.
            s.assign(&[Arm::PSM1, Arm::PSM2, psm3], AssignSplit::Even, 0.0)
                .unwrap();
            assert_eq!(s.arms[0].assigned, vec![0, 1], "seed {seed}: PSM1");
            assert_eq!(s.arms[2].assigned, vec![2, 3], "seed {seed}: PSM3");
            assert_eq!(s.arms[1].assigned, vec![4, 5], "seed {seed}: PSM2");
            s.assign(&[psm3, Arm::PSM1, Arm::PSM2], AssignSplit::Even, 0.0)
                .unwrap();
            assert_eq!(s.arms[0].assigned, vec![0, 1], "seed {seed}: PSM1");
            assert_eq!(s.arms[2].assigned, vec![2, 3], "seed {seed}: PSM3");
            // From PSM2's end the order turns round: PSM2 first, PSM1 last.
            s.assign(&[Arm::PSM2, Arm::PSM1, psm3], AssignSplit::Even, 0.0)
                .unwrap();
            assert_eq!(s.arms[1].assigned, vec![0, 1], "seed {seed}: PSM2");
            assert_eq!(s.arms[2].assigned, vec![2, 3], "seed {seed}: PSM3");
            assert_eq!(s.arms[0].assigned, vec![4, 5], "seed {seed}: PSM1");
            // The throws a slot holds are those from the first named arm's end, also when the arm's
            // next throw is refreshed from new detections.
            s.next_throw(Arm::PSM2).unwrap();
            let (slot, _) = s.arms[1].current.as_ref().unwrap();
            assert_eq!(*slot, 0);
            let t = s.slots[0].0.throw(1).unwrap();
            assert!((t.entry - throws[5].entry).norm() < 1e-12, "seed {seed}");
        }
    }

    /// The scene of `seed` surveyed, both arms parked and the throws split `Balanced` at the trial's
    /// time `start_s`, with the split's report.
    fn balanced(seed: u64, start_s: f64) -> (Suturing, ThrowSplitReport) {
        let (mut s, throws) = suturing(seed);
        s.observe(&[], Some(&marks(&throws)));
        parked(&mut s);
        s.assign(&[Arm::PSM1, Arm::PSM2], AssignSplit::Balanced, start_s)
            .unwrap();
        let report = s.split_report().unwrap().clone();
        (s, report)
    }

    /// Every arm parked at its home pose (as the plans park before the survey), measured there.
    fn parked(s: &mut Suturing) {
        let mut views = Vec::new();
        for i in 0..s.arms.len() {
            let arm = s.arms[i].arm;
            let home = s.move_goal(arm, MoveTarget::Home).unwrap();
            let a = &s.arms[i];
            let seed = a.controller_start_seed();
            let q = a
                .psm
                .ik(&(a.world_from_rcm.inverse() * home), &seed)
                .unwrap();
            views.push((
                arm,
                ArmView {
                    name: arm.to_string(),
                    operating_state: crate::arm_api::OperatingState::Idle,
                    command_id: 0,
                    fault: None,
                    measured_cp: home,
                    jaw_measured_rad: 0.1,
                    measured_js: Some(q),
                },
            ));
        }
        s.observe(&views, None);
        for (a, (_, view)) in s.arms.iter_mut().zip(&views) {
            a.q = view.measured_js;
        }
    }

    /// The makespan of the split `bounds` (arms along the wound as `order`), each block predicted
    /// on its own.
    fn makespan_of(s: &Suturing, order: &[usize], bounds: &[usize]) -> f64 {
        let mut worst = 0.0_f64;
        for (j, &i) in order.iter().enumerate() {
            let k = s.arm_kinematics(i).unwrap();
            let start = s.prediction_start(i).unwrap();
            let (times, _) = s.predict_throws(i, &k, start, bounds[j]);
            let len = bounds[j + 1] - bounds[j];
            if times.len() < len {
                return f64::INFINITY;
            }
            worst = worst.max(times[..len].iter().map(|t| t.duration_s).sum());
        }
        worst
    }

    #[test]
    fn a_balanced_split_takes_contiguous_same_direction_blocks_of_least_predicted_makespan() {
        let (s, report) = balanced(3, 1.5);
        // Contiguous blocks covering every throw once, PSM1's from its end, PSM2's after it: both
        // arms work towards -x, in the same direction.
        let (a, b) = (&s.arms[0].assigned, &s.arms[1].assigned);
        assert_eq!(a.first(), Some(&0), "{a:?}");
        assert!(a.windows(2).all(|w| w[1] == w[0] + 1), "{a:?}");
        assert!(b.windows(2).all(|w| w[1] == w[0] + 1), "{b:?}");
        assert_eq!(a.len() + b.len(), 6);
        assert_eq!(b.first(), Some(&a.len()), "{a:?} {b:?}");
        assert_eq!(report.arms[0].arm, "PSM1");
        assert_eq!(report.arms[0].throws, (1..=a.len()).collect::<Vec<_>>());
        // Every split tried; the chosen is the least of all seven, each predicted on its own.
        assert_eq!(report.splits_tried, 7);
        let all: Vec<f64> = (0..=6)
            .map(|k| makespan_of(&s, &[0, 1], &[0, k, 6]))
            .collect();
        let least = all.iter().copied().fold(f64::INFINITY, f64::min);
        assert!(
            (report.predicted_makespan_s - least).abs() < 1e-6,
            "{report:?} {all:?}"
        );
        let chosen = makespan_of(&s, &[0, 1], &[0, a.len(), 6]);
        assert!((chosen - least).abs() < 1e-9, "{all:?}");
        assert!(report.predicted_makespan_s <= report.even_makespan_s.unwrap() + 1e-9);
        assert!(
            (report.predicted_completion_time_s - report.predicted_makespan_s - 1.5).abs() < 1e-6
        );
        // A throw as the plan does it: a look, the approach, three streams, and four jaw moves and
        // two regrasps, each a few tenths of a second to a second and a half.
        for block in &report.arms {
            let sum: f64 = block.throw_times.iter().map(|t| t.duration_s).sum();
            assert!((sum - block.predicted_s).abs() < 1e-9);
            for t in &block.throw_times {
                assert_eq!(t.steps.len(), 12, "{t:?}");
                for (step, time) in &t.steps {
                    assert!(*time <= 2.0, "{step}: {time} s");
                }
                assert!(t.duration_s > 4.0 && t.duration_s < 15.0, "{t:?}");
            }
        }
    }

    #[test]
    fn the_predicted_insertion_is_the_stream_the_skill_sends() {
        let (mut s, report) = balanced(4, 0.0);
        for (i, arm) in [Arm::PSM1, Arm::PSM2].into_iter().enumerate() {
            s.next_throw(arm).unwrap();
            let goal = s.move_goal(arm, MoveTarget::Entry).unwrap();
            // The arm stands at the approach pose (as the sim leaves it after the move).
            let mut view = s.arms[i].view.clone().unwrap();
            view.measured_cp = goal;
            s.observe(&[(arm, view)], None);
            let mut id = 1;
            let mut outbox = Vec::new();
            s.start_stream(i as ActionId, arm, None, &mut id, &mut outbox)
                .unwrap();
            let mut periods = 0;
            while s.streams.iter().any(|st| st.arm() == i) {
                periods += 1;
                s.tick(&mut id, &mut outbox);
            }
            let predicted = report.arms[i].throw_times[0]
                .steps
                .iter()
                .find(|(step, _)| *step == "insert")
                .unwrap()
                .1;
            assert!(
                (predicted - periods as f64 * 0.01).abs() < 1e-9,
                "{arm}: predicted {predicted} s, streamed {periods} periods"
            );
        }
    }

    #[test]
    fn one_arm_takes_every_throw_and_missing_marks_are_reported() {
        let (mut s, throws) = suturing(5);
        let mut seen = marks(&throws);
        // Both marks of throw 6 hidden: five throws found of six.
        seen.truncate(10);
        s.observe(&[], Some(&seen));
        let err = s
            .assign(&[Arm::PSM1], AssignSplit::Even, 0.0)
            .unwrap_err()
            .to_string();
        assert!(err.contains("found 5 throws"), "{err}");
        s.observe(&[], Some(&marks(&throws)));
        s.assign(&[Arm::PSM1], AssignSplit::Even, 0.0).unwrap();
        assert_eq!(s.arms[0].assigned, (0..6).collect::<Vec<_>>());
    }
}
