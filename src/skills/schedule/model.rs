//! The task model: how long each step of a piece cycle takes on each arm, predicted from what the
//! executive perceived (piece and bowl positions from a look) and measured (each arm's joints), with
//! the poses the skills command (`sim_skills::pose_at_height`, `own_side_drop_goal`) and the motion
//! law the sim's controller runs ([`ArmKinematics::timing`]: the same warm-started IK and dVRK
//! trapezoid the motion gate predicts with).
//!
//! An action's duration in the executive is its trapezoid rounded up to control periods plus the
//! lockstep's round trip (below); a look is the capture round trip. Both are counted in control
//! periods from the trial loop's protocol, not fitted.

use nalgebra::{Isometry3, Point3};

use super::solver::Instance;
use crate::arm_api::CONTROL_PERIOD_UTIME;
use crate::skills::coordination::{ArmKinematics, ArmStart, MotionGoal, MotionTiming, MARGIN_M};
use crate::skills::sim_skills::{
    own_side_drop_goal, pose_at_height, SkillParams, JAW_CLOSED_RAD, JAW_OPEN_RAD,
};

/// Control periods an arm command costs besides its trapezoid: the executive sends it at a tick,
/// the sim applies it at the next period's start, and the arm's idle state at the period after the
/// trapezoid's end reaches the executive at the tick after that (`trial::exec_node`).
pub const COMMAND_ROUND_TRIP_PERIODS: u64 = 2;
/// Control periods of a look: the sim renders the capture at the tick after the request and the
/// executive uses its detections from the tick after the frame (`trial::exec_node`), plus the
/// tick at which the completion's next action starts.
pub const LOOK_PERIODS: u64 = 3;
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

/// A command's time in the executive (s): its trapezoid in whole periods plus the round trip.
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
        allowed: Vec::new(),
        conflicts: Vec::new(),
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
        for at in &at_spot {
            let t = k
                .timing(at, &MotionGoal::MoveCp(arm.home), "home")
                .map_err(fail(usize::MAX))?;
            park.push(command_s(&t));
        }
        inst.ready_s.push(ready);
        inst.from_start_s.push(from_start);
        inst.from_spot_s.push(from_spot);
        inst.work_s.push(work);
        inst.carry_s.push(carry);
        inst.drop_s.push(command_s(&drop));
        inst.look_s.push(look_s());
        inst.park_s.push(park);
    }
    inst.conflicts = conflicts(params, rcms, bowl, &above, &down, arms)?;
    Ok(inst)
}

/// Where arms' ways cross: arm `a`'s way to piece `j` from its drop spots, or back to them, passes
/// through where arm `b` stands above or down on piece `j'` (predicted volumes against the
/// standing volume, the motion gate's margin): `conflicts[a][j][b]` has bit `j'` set. The motion
/// gate blocks such a motion while `b` works on `j'` (or waits there for the bowl), so a schedule
/// in which the two overlap in time cannot run as timed (`solver`).
fn conflicts(
    params: &SkillParams,
    rcms: &[Point3<f64>],
    bowl: &Point3<f64>,
    above: &[Isometry3<f64>],
    down: &[Isometry3<f64>],
    arms: &[ArmState<'_>],
) -> Result<Vec<Vec<Vec<u64>>>, ModelError> {
    let s = OWN_SIDE_SPOTS;
    let n = above.len();
    let fail = |name: &str| {
        let what = format!("{name}'s ways between its drop spots and the pieces");
        move |e: crate::skills::coordination::PredictError| ModelError {
            what,
            reason: e.to_string(),
        }
    };
    // Per arm: its volumes standing above and down on each piece, and the motions between its
    // drop spots and each piece.
    let mut standing = Vec::new();
    let mut ways = Vec::new();
    for arm in arms {
        let k = arm.kinematics;
        let mut spots = Vec::new();
        for p in 0..s {
            let goal = own_side_drop_goal(params, rcms, &arm.rcm, bowl, arm.drops_done + p);
            let t = k
                .timing(&arm.start, &MotionGoal::MoveCp(goal), "above_bowl_own_side")
                .map_err(fail(&k.name))?;
            spots.push((goal, t.end));
        }
        let mut stand = Vec::new();
        let mut way = Vec::new();
        for j in 0..n {
            let up = k
                .timing(&arm.start, &MotionGoal::MoveCp(above[j]), "above_piece")
                .map_err(fail(&k.name))?;
            let dn = k
                .timing(&up.end, &MotionGoal::MoveCp(down[j]), "piece")
                .map_err(fail(&k.name))?;
            let open = |at: ArmStart| ArmStart {
                jaw_setpoint_rad: JAW_OPEN_RAD,
                jaw_measured_rad: JAW_OPEN_RAD,
                ..at
            };
            stand.push([k.hold(&open(up.end)), k.hold(&open(dn.end))]);
            let mut samples = Vec::new();
            for (goal, at) in &spots {
                let there = k
                    .predict(&open(*at), &MotionGoal::MoveCp(above[j]), "above_piece")
                    .map_err(fail(&k.name))?;
                let lifted = ArmStart {
                    jaw_setpoint_rad: JAW_CLOSED_RAD,
                    ..there.end
                };
                let back = k
                    .predict(&lifted, &MotionGoal::MoveCp(*goal), "to bowl")
                    .map_err(fail(&k.name))?;
                samples.extend(there.samples);
                samples.extend(back.samples);
            }
            way.push(samples);
        }
        standing.push(stand);
        ways.push(way);
    }
    let m = arms.len();
    let mut out = vec![vec![vec![0u64; m]; n]; m];
    for a in 0..m {
        for b in (0..m).filter(|&b| b != a) {
            for j in 0..n {
                for jj in (0..n).filter(|&jj| jj != j) {
                    let crosses = ways[a][j]
                        .iter()
                        .any(|v| standing[b][jj].iter().any(|h| !v.clear_of(h, MARGIN_M)));
                    if crosses {
                        out[a][j][b] |= 1 << jj;
                    }
                }
            }
        }
    }
    Ok(out)
}
