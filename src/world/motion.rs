//! The PSM's motion law, shared by the sim's arm controller (`world::arm`) and the executive's motion
//! prediction (`skills::coordination`): joint-limit checks, the `move_cp` goal by KDL IK warm-started
//! from the present joints, and the dVRK's time-synchronised trapezoids under the arm's `move_limits`.

use nalgebra::Isometry3;

use super::trajectory::JointTrajectory;
use crate::kinematics::{JointPositions, Psm, NUM_JOINTS};

/// Whether `q` is a `move_jp`/`servo_jp` goal the arm accepts: finite and within its joint limits.
pub fn check_joint_limits(psm: &Psm, q: &JointPositions) -> Result<(), String> {
    let (lo, hi) = psm.limits();
    for i in 0..NUM_JOINTS {
        if !q[i].is_finite() || q[i] < lo[i] || q[i] > hi[i] {
            let name = &psm.model().joints[i].name;
            return Err(format!(
                "joint {} ({name}) goal {:.6} outside [{:.6}, {:.6}]",
                i + 1,
                q[i],
                lo[i],
                hi[i]
            ));
        }
    }
    Ok(())
}

/// The joint goal of a `move_cp`/`servo_cp` to a world-frame tool-tip goal: KDL IK warm-started from
/// `seed` (the controller passes its present joints).
pub fn cartesian_goal_joints(
    psm: &Psm,
    world_from_rcm: &Isometry3<f64>,
    seed: &JointPositions,
    world_from_goal: &Isometry3<f64>,
) -> Result<JointPositions, String> {
    let base_goal = world_from_rcm.inverse() * world_from_goal;
    psm.ik(&base_goal, seed)
        .map_err(|e| format!("unreachable goal: {e}"))
}

/// The time-synchronised trapezoid a `move_jp`/`move_cp` runs from `start` to `goal` under the
/// arm's `move_limits` (evaluated at `ticks × dt` after the command is applied).
pub fn joint_move_trajectory(
    psm: &Psm,
    start: &JointPositions,
    goal: &JointPositions,
) -> Result<JointTrajectory, String> {
    let limits = &psm.model().move_limits;
    JointTrajectory::plan(start, goal, &limits.velocity, &limits.acceleration)
        .map_err(|e| e.to_string())
}

/// The trapezoid of a jaw `move_jp` from the jaw setpoint `start_rad` to `goal_rad` (checked against
/// the jaw's limits).
pub fn jaw_move_trajectory(
    psm: &Psm,
    start_rad: f64,
    goal_rad: f64,
) -> Result<JointTrajectory, String> {
    let jaw = psm.model().jaw;
    if !goal_rad.is_finite() || goal_rad < jaw.qmin || goal_rad > jaw.qmax {
        return Err(format!(
            "jaw goal {goal_rad:.6} rad outside [{:.6}, {:.6}]",
            jaw.qmin, jaw.qmax
        ));
    }
    let limits = &psm.model().move_limits;
    JointTrajectory::plan(
        &[start_rad],
        &[goal_rad],
        &[limits.jaw_velocity],
        &[limits.jaw_acceleration],
    )
    .map_err(|e| e.to_string())
}
