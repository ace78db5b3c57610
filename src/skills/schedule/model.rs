//! The task model: how long each step of a piece cycle takes on each arm, predicted from what the
//! executive perceived (piece and bowl positions from a look) and measured (each arm's joints), with
//! the poses the skills command (`sim_skills::pose_at_height`, `own_side_drop_goal`) and the motion
//! law the sim's controller runs ([`ArmKinematics::timing`]: the same warm-started IK and dVRK
//! trapezoid the motion gate predicts with).
//!
//! An action's duration in the executive is its trapezoid rounded up to control periods (the
//! lockstep adds no round trip, below); a look is the capture round trip. Both are counted in
//! control periods from the trial loop's protocol, not fitted, and checked against a trial's
//! `exec/event` trace: every state of an arm's cycles that no other arm holds up starts at the
//! control period the model predicts.

use nalgebra::{Isometry3, Point3, Vector3};

use super::solver::{Instance, Phase, Place, Segment};
use crate::arm_api::CONTROL_PERIOD_UTIME;
use crate::skills::coordination::{
    ArmKinematics, ArmStart, Capsule, InstrumentVolume, JawRange, MotionGoal, MotionTiming,
    MARGIN_M,
};
use crate::skills::sim_skills::{
    own_side_drop_goal, pose_at_height, SkillParams, JAW_CLOSED_RAD, JAW_OPEN_RAD,
};

/// Control periods an arm command costs besides its trapezoid: none. The executive publishes a
/// tick's commands before its ack of the tick (`trial::exec_node`), the sim steps from the tick
/// only after the ack, so the trapezoid starts at the tick the command was sent, and the arm's
/// state at the period its trapezoid ends is what the executive runs that tick with; the next
/// command goes out at that same tick.
pub const COMMAND_ROUND_TRIP_PERIODS: u64 = 0;
/// Control periods of a look: the sim renders the capture at the tick after the request and the
/// executive uses its detections from the tick after the frame (`trial::exec_node`); the next
/// action starts at that tick.
pub const LOOK_PERIODS: u64 = 2;
/// Control periods of an action that ends at once (`pick`): its completion is delivered at the
/// tick after it started.
pub const INSTANT_PERIODS: u64 = 0;

/// Drop spots each arm takes in turn on its own side of the bowl (`DropSpots::offset_on_side`).
pub const OWN_SIDE_SPOTS: usize = 2;

/// One arm as the schedule sees it.
#[derive(Debug)]
pub struct ArmState<'a> {
    pub kinematics: &'a ArmKinematics,
    /// Where it is now (measured joints and jaw).
    pub start: ArmStart,
    /// Its RCM (which side of the bowl is its own).
    pub rcm: Point3<f64>,
    /// Its home pose (where an arm that finishes early parks).
    pub home: Isometry3<f64>,
    /// Its own-side drops so far (which spot its next drop takes).
    pub drops_done: usize,
    /// Whether its jaw must still be opened before the first piece.
    pub open_jaw_first: bool,
}

/// Why the model cannot be built: an arm would refuse a motion of the cycle.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{what}: {reason}")]
pub struct ModelError {
    /// The piece (`piece 3 at (x, y) m`) or the bowl spot the motion goes to.
    pub what: String,
    pub reason: String,
}

/// `periods` control periods in seconds.
pub(crate) fn periods_s(periods: u64) -> f64 {
    periods as f64 * CONTROL_PERIOD_UTIME as f64 / 1e6
}

/// A command's time in the executive (s): its trapezoid in whole periods (plus the lockstep's
/// round trip, none).
pub fn command_s(t: &MotionTiming) -> f64 {
    periods_s(t.periods + COMMAND_ROUND_TRIP_PERIODS)
}

/// A look's time in the executive (s).
pub fn look_s() -> f64 {
    periods_s(LOOK_PERIODS)
}

/// The tables the solver needs, for `pieces` (perceived, world frame) and `arms` (in the scene's
/// order; `rcms` every arm's RCM, for the own-side spots), the bowl perceived at `bowl`.
pub fn build(
    params: &SkillParams,
    rcms: &[Point3<f64>],
    bowl: &Point3<f64>,
    pieces: &[Point3<f64>],
    arms: &[ArmState<'_>],
) -> Result<Instance, ModelError> {
    let s = OWN_SIDE_SPOTS;
    let clearance = params.clearance_height_m;
    let above: Vec<Isometry3<f64>> = pieces
        .iter()
        .map(|p| pose_at_height(params.surface_height_m, p, clearance))
        .collect();
    let down: Vec<Isometry3<f64>> = pieces
        .iter()
        .map(|p| pose_at_height(params.surface_height_m, p, params.grasp_height_m))
        .collect();
    let mut inst = Instance {
        spots: s,
        ready_s: Vec::new(),
        from_start_s: Vec::new(),
        from_spot_s: Vec::new(),
        work_s: Vec::new(),
        carry_s: Vec::new(),
        drop_s: Vec::new(),
        look_s: Vec::new(),
        park_s: Vec::new(),
        from_home_s: Vec::new(),
        allowed: Vec::new(),
        conflicts: Vec::new(),
        segments: Vec::new(),
        segment_conflicts: Vec::new(),
    };
    for arm in arms {
        let k = arm.kinematics;
        let fail = |piece: usize| {
            let what = match pieces.get(piece) {
                Some(p) => format!("piece {piece} at ({:.4}, {:.4}) m", p.x, p.y),
                None => format!("{}'s drop spots and home", k.name),
            };
            move |e: crate::skills::coordination::PredictError| ModelError {
                what,
                reason: e.to_string(),
            }
        };
        // The jaw opened first (its position does not change the arm's joints).
        let mut start = arm.start;
        let mut ready = 0.0;
        if arm.open_jaw_first {
            let t = k
                .timing(&start, &MotionGoal::JawMoveJp(JAW_OPEN_RAD), "open")
                .map_err(fail(usize::MAX))?;
            ready += command_s(&t);
            start = t.end;
        }
        let pick = periods_s(INSTANT_PERIODS);
        // Where the arm stands over each of its next two drop spots (reached from its start: the
        // warm-started IK lands on the same joints from anywhere near).
        let spot_goals: Vec<Isometry3<f64>> = (0..s)
            .map(|p| own_side_drop_goal(params, rcms, &arm.rcm, bowl, arm.drops_done + p))
            .collect();
        let mut at_spot = Vec::with_capacity(s);
        for goal in &spot_goals {
            let t = k
                .timing(&start, &MotionGoal::MoveCp(*goal), "above_bowl_own_side")
                .map_err(fail(usize::MAX))?;
            at_spot.push(t.end);
        }
        let n = pieces.len();
        let mut from_start = vec![0.0; n];
        let mut from_spot = vec![vec![0.0; n]; s];
        let mut work = vec![0.0; n];
        let mut carry = vec![vec![0.0; n]; s];
        for j in 0..n {
            let approach = k
                .timing(&start, &MotionGoal::MoveCp(above[j]), "above_piece")
                .map_err(fail(j))?;
            from_start[j] = pick + command_s(&approach);
            for p in 0..s {
                let t = k
                    .timing(&at_spot[p], &MotionGoal::MoveCp(above[j]), "above_piece")
                    .map_err(fail(j))?;
                from_spot[p][j] = pick + command_s(&t);
            }
            let descend = k
                .timing(&approach.end, &MotionGoal::MoveCp(down[j]), "piece")
                .map_err(fail(j))?;
            let grasp = k
                .timing(
                    &descend.end,
                    &MotionGoal::JawMoveJp(JAW_CLOSED_RAD),
                    "closed",
                )
                .map_err(fail(j))?;
            let lift = k
                .timing(&grasp.end, &MotionGoal::MoveCp(above[j]), "above_piece")
                .map_err(fail(j))?;
            work[j] = command_s(&descend) + command_s(&grasp) + command_s(&lift);
            for p in 0..s {
                let t = k
                    .timing(&lift.end, &MotionGoal::MoveCp(spot_goals[p]), "to bowl")
                    .map_err(fail(j))?;
                carry[p][j] = command_s(&t);
            }
        }
        let closed = ArmStart {
            jaw_setpoint_rad: JAW_CLOSED_RAD,
            jaw_measured_rad: JAW_CLOSED_RAD,
            ..at_spot[0]
        };
        let drop = k
            .timing(&closed, &MotionGoal::JawMoveJp(JAW_OPEN_RAD), "open")
            .map_err(fail(usize::MAX))?;
        let mut park = Vec::with_capacity(s);
        let mut at_home = start;
        for at in &at_spot {
            let t = k
                .timing(at, &MotionGoal::MoveCp(arm.home), "home")
                .map_err(fail(usize::MAX))?;
            park.push(command_s(&t));
            at_home = t.end;
        }
        // Back from home to each piece, for an arm that waits at home between pieces.
        let mut from_home = vec![0.0; n];
        for (j, goal) in above.iter().enumerate() {
            let t = k
                .timing(&at_home, &MotionGoal::MoveCp(*goal), "above_piece")
                .map_err(fail(j))?;
            from_home[j] = pick + command_s(&t);
        }
        inst.ready_s.push(ready);
        inst.from_start_s.push(from_start);
        inst.from_spot_s.push(from_spot);
        inst.work_s.push(work);
        inst.carry_s.push(carry);
        inst.drop_s.push(command_s(&drop));
        inst.look_s.push(look_s());
        inst.park_s.push(park);
        inst.from_home_s.push(from_home);
    }
    let (conflicts, segments, segment_conflicts) =
        conflicts(&inst, params, rcms, bowl, &above, &down, arms)?;
    inst.conflicts = conflicts;
    inst.segments = segments;
    inst.segment_conflicts = segment_conflicts;
    Ok(inst)
}

/// The volumes of one phase of a piece cycle (`solver::Phase`): every sample of its motions and
/// the volumes it stands in, with boxes around chunks of them for a quick test.
struct PhaseVolumes {
    volumes: Vec<InstrumentVolume>,
    /// Per chunk of [`CHUNK`] volumes: a box around each of its shaft halves and its wrist and
    /// jaws (min, max corners).
    boxes: Vec<[Aabb; 3]>,
    /// The same around the whole phase.
    whole: [Aabb; 3],
}

/// Volumes per chunk of a phase's box test.
const CHUNK: usize = 8;

type Aabb = (Vector3<f64>, Vector3<f64>);

fn capsule_box(c: &Capsule) -> Aabb {
    let r = Vector3::repeat(c.radius_m);
    (
        c.a.coords.inf(&c.b.coords) - r,
        c.a.coords.sup(&c.b.coords) + r,
    )
}

fn merge(a: Aabb, b: Aabb) -> Aabb {
    (a.0.inf(&b.0), a.1.sup(&b.1))
}

/// Whether two boxes are farther apart than `margin` along some axis.
fn apart(a: &Aabb, b: &Aabb, margin: f64) -> bool {
    (0..3).any(|i| a.0[i] > b.1[i] + margin || b.0[i] > a.1[i] + margin)
}

fn boxes_of(volumes: &[InstrumentVolume]) -> [Aabb; 3] {
    let empty = (
        Vector3::repeat(f64::INFINITY),
        Vector3::repeat(f64::NEG_INFINITY),
    );
    let mut out = [empty; 3];
    for v in volumes {
        for (i, c) in v.capsules.iter().enumerate() {
            let k = i.min(2);
            out[k] = merge(out[k], capsule_box(c));
        }
    }
    out
}

fn boxes_apart(a: &[Aabb; 3], b: &[Aabb; 3], margin: f64) -> bool {
    a.iter().all(|x| b.iter().all(|y| apart(x, y, margin)))
}

impl PhaseVolumes {
    fn new(volumes: Vec<InstrumentVolume>) -> Self {
        let boxes = volumes.chunks(CHUNK).map(boxes_of).collect();
        let whole = boxes_of(&volumes);
        Self {
            volumes,
            boxes,
            whole,
        }
    }

    /// Whether some volume of `self` comes within `margin_m` of some volume of `other` (the motion
    /// gate's test, over every pair of the two phases' volumes, whenever they run).
    fn meets(&self, other: &PhaseVolumes, margin_m: f64) -> bool {
        if boxes_apart(&self.whole, &other.whole, margin_m) {
            return false;
        }
        for (ca, ba) in self.volumes.chunks(CHUNK).zip(&self.boxes) {
            if boxes_apart(ba, &other.whole, margin_m) {
                continue;
            }
            for (cb, bb) in other.volumes.chunks(CHUNK).zip(&other.boxes) {
                if boxes_apart(ba, bb, margin_m) {
                    continue;
                }
                if ca
                    .iter()
                    .any(|x| cb.iter().any(|y| !x.clear_of(y, margin_m)))
                {
                    return true;
                }
            }
        }
        false
    }
}

/// Control periods per segment of a motion (`solver::Segment`): 0.05 s, so that the model keeps
/// two arms' motions apart to within a few hundredths of a second of what the motion gate, which
/// tests every period, would let them do (each segment is tested as one volume containing its
/// samples, [`hull`]).
pub const SEGMENT_PERIODS: usize = 5;

/// A phase under construction: its segments (from, to after the phase's start, s; volumes).
type Stretches = Vec<(f64, f64, Vec<InstrumentVolume>)>;

/// A command's samples as segments from `offset_s` on: each segment's samples (the first at the
/// tick the command is sent and applied) over its span (widened by the lockstep's round trip,
/// none today); the last one to `to_end` (the phase's end) if asked, else to the command's end.
fn motion_stretches(
    out: &mut Stretches,
    samples: &[InstrumentVolume],
    offset_s: f64,
    to_end: bool,
) {
    let k = SEGMENT_PERIODS;
    let chunks = samples.len().div_ceil(k).max(1);
    let end_s =
        offset_s + periods_s(samples.len().saturating_sub(1) as u64 + COMMAND_ROUND_TRIP_PERIODS);
    for c in 0..chunks {
        let lo = c * k;
        let hi = ((c + 1) * k + 1).min(samples.len());
        let from = offset_s + periods_s(lo as u64);
        let last = c + 1 == chunks;
        let to = match (last, to_end) {
            (true, true) => f64::INFINITY,
            (true, false) => end_s,
            _ => offset_s + periods_s((hi as u64 - 1) + COMMAND_ROUND_TRIP_PERIODS),
        };
        out.push((from, to, samples[lo..hi].to_vec()));
    }
}

/// One volume that contains every volume of `volumes` (consecutive samples of one motion): each
/// capsule of the middle sample fattened by the farthest the same capsule's ends are from its own
/// in any other sample (a point of a rigid segment moves no farther than its ends), plus the
/// difference of radii.
fn hull(volumes: &[InstrumentVolume]) -> InstrumentVolume {
    let mid = volumes[volumes.len() / 2];
    let mut capsules = mid.capsules;
    for (i, c) in capsules.iter_mut().enumerate() {
        let by = volumes
            .iter()
            .map(|v| {
                let o = &v.capsules[i];
                (o.a - c.a).norm().max((o.b - c.b).norm()) + (o.radius_m - c.radius_m).max(0.0)
            })
            .fold(0.0, f64::max);
        *c = c.inflated(by);
    }
    InstrumentVolume::from_capsules(capsules)
}

/// The conflict tables (`solver::Instance::conflicts`, `segments`, `segment_conflicts`): every
/// phase of every arm's cycles, predicted with the motions the skills command — the approach from
/// the arm's start, either drop spot or home, the descend and lift (and the grasp between, jaws
/// anywhere between open and closed), the carry to either drop spot and the drop there, the way
/// from either spot home, the arm standing over a spot, above a piece or at home — cut into segments of [`SEGMENT_PERIODS`] at the times the
/// executive runs them, and each pair of segments of different arms tested volume against volume
/// with the motion gate's margin.
#[allow(clippy::type_complexity)]
fn conflicts(
    inst: &Instance,
    params: &SkillParams,
    rcms: &[Point3<f64>],
    bowl: &Point3<f64>,
    above: &[Isometry3<f64>],
    down: &[Isometry3<f64>],
    arms: &[ArmState<'_>],
) -> Result<(Vec<Vec<u64>>, Vec<Vec<Segment>>, Vec<Vec<u64>>), ModelError> {
    let s = OWN_SIDE_SPOTS;
    let n = above.len();
    let fail = |name: &str| {
        let what = format!("{name}'s phases between its drop spots and the pieces");
        move |e: crate::skills::coordination::PredictError| ModelError {
            what: what.clone(),
            reason: e.to_string(),
        }
    };
    let jaw = |at: ArmStart, rad: f64| ArmStart {
        jaw_setpoint_rad: rad,
        jaw_measured_rad: rad,
        ..at
    };
    let cmd = |m: &crate::skills::coordination::PredictedMotion| {
        periods_s(m.samples.len().saturating_sub(1) as u64 + COMMAND_ROUND_TRIP_PERIODS)
    };
    let mut phases: Vec<(usize, Stretches)> = Vec::new();
    for (a, arm) in arms.iter().enumerate() {
        let k = arm.kinematics;
        let err = fail(&k.name);
        let either = JawRange::between(JAW_CLOSED_RAD, JAW_OPEN_RAD);
        let mut spots = Vec::new();
        for p in 0..s {
            let goal = own_side_drop_goal(params, rcms, &arm.rcm, bowl, arm.drops_done + p);
            let t = k
                .timing(&arm.start, &MotionGoal::MoveCp(goal), "above_bowl_own_side")
                .map_err(&err)?;
            let hold = k.volume_at(&t.end.joints, either);
            phases.push((
                inst.phase(Phase::Hold { arm: a, spot: p }),
                vec![(0.0, f64::INFINITY, vec![hold])],
            ));
            spots.push((goal, t.end, hold));
        }
        // From each spot home, and standing there.
        let mut home = arm.start;
        for (p, (_, at, _)) in spots.iter().enumerate() {
            let m = k
                .predict(
                    &jaw(*at, JAW_OPEN_RAD),
                    &MotionGoal::MoveCp(arm.home),
                    "home",
                )
                .map_err(&err)?;
            let mut st = Stretches::new();
            motion_stretches(&mut st, &m.samples, 0.0, true);
            phases.push((inst.phase(Phase::Retreat { arm: a, spot: p }), st));
            home = m.end;
        }
        for j in 0..n {
            let places = std::iter::once((Place::Start, arm.start))
                .chain(
                    spots
                        .iter()
                        .enumerate()
                        .map(|(p, sp)| (Place::Spot(p), sp.1)),
                )
                .chain(std::iter::once((Place::Home, home)));
            let mut there = None;
            for (from, at) in places {
                let m = k
                    .predict(
                        &jaw(at, JAW_OPEN_RAD),
                        &MotionGoal::MoveCp(above[j]),
                        "above_piece",
                    )
                    .map_err(&err)?;
                if from == Place::Start {
                    there = Some(m.end);
                }
                let id = inst.phase(Phase::Approach {
                    arm: a,
                    from,
                    piece: j,
                });
                let mut st = Stretches::new();
                motion_stretches(&mut st, &m.samples, 0.0, true);
                phases.push((id, st));
            }
            let there = there.expect("the approach from the start");
            let descend = k
                .predict(
                    &jaw(there, JAW_OPEN_RAD),
                    &MotionGoal::MoveCp(down[j]),
                    "piece",
                )
                .map_err(&err)?;
            let grasp = k.volume_at(&descend.end.joints, either);
            let closing = k
                .timing(
                    &jaw(descend.end, JAW_OPEN_RAD),
                    &MotionGoal::JawMoveJp(JAW_CLOSED_RAD),
                    "closed",
                )
                .map_err(&err)?;
            let lift = k
                .predict(
                    &jaw(descend.end, JAW_CLOSED_RAD),
                    &MotionGoal::MoveCp(above[j]),
                    "above_piece",
                )
                .map_err(&err)?;
            let mut st = Stretches::new();
            motion_stretches(&mut st, &descend.samples, 0.0, false);
            let at_grasp = cmd(&descend);
            let at_lift = at_grasp + command_s(&closing);
            st.push((at_grasp, at_lift, vec![grasp]));
            motion_stretches(&mut st, &lift.samples, at_lift, false);
            // Standing above the piece until the carry.
            st.push((at_lift + cmd(&lift), f64::INFINITY, vec![lift.end_hold]));
            phases.push((inst.phase(Phase::Work { arm: a, piece: j }), st));
            for (p, (goal, _, hold)) in spots.iter().enumerate() {
                let carry = k
                    .predict(
                        &jaw(lift.end, JAW_CLOSED_RAD),
                        &MotionGoal::MoveCp(*goal),
                        "to bowl",
                    )
                    .map_err(&err)?;
                let mut st = Stretches::new();
                motion_stretches(&mut st, &carry.samples, 0.0, false);
                st.push((cmd(&carry), f64::INFINITY, vec![*hold]));
                phases.push((
                    inst.phase(Phase::Bowl {
                        arm: a,
                        spot: p,
                        piece: j,
                    }),
                    st,
                ));
            }
        }
    }
    // Segment ids in phase order; the boxes of each segment and of each whole phase.
    let mut segments = vec![Vec::new(); inst.phase_count()];
    let mut seg_volumes: Vec<PhaseVolumes> = Vec::new();
    let mut whole: Vec<PhaseVolumes> = Vec::new();
    for (id, st) in &phases {
        let mut all = Vec::new();
        for (from_s, to_s, v) in st {
            segments[*id].push(Segment {
                id: seg_volumes.len(),
                from_s: *from_s,
                to_s: *to_s,
            });
            all.extend(v.iter().copied());
            seg_volumes.push(PhaseVolumes::new(vec![hull(v)]));
        }
        whole.push(PhaseVolumes::new(all));
    }
    let per_arm = inst.phase_count() / arms.len().max(1);
    let mut table = inst.no_conflicts();
    let words = seg_volumes.len().div_ceil(64);
    let mut seg_table = vec![vec![0u64; words]; seg_volumes.len()];
    for x in 0..phases.len() {
        for y in x + 1..phases.len() {
            let (px, py) = (phases[x].0, phases[y].0);
            if px / per_arm == py / per_arm
                || boxes_apart(&whole[x].whole, &whole[y].whole, MARGIN_M)
            {
                continue;
            }
            let mut any = false;
            for sx in &segments[px] {
                for sy in &segments[py] {
                    if seg_volumes[sx.id].meets(&seg_volumes[sy.id], MARGIN_M) {
                        any = true;
                        seg_table[sx.id][sy.id / 64] |= 1 << (sy.id % 64);
                        seg_table[sy.id][sx.id / 64] |= 1 << (sx.id % 64);
                    }
                }
            }
            if any {
                table[px][py / 64] |= 1 << (py % 64);
                table[py][px / 64] |= 1 << (px % 64);
            }
        }
    }
    Ok((table, segments, seg_table))
}
