//! The PSM's motion law, shared by the sim's arm controller (`world::arm`) and the executive's motion
//! prediction (`skills::coordination`): joint-limit checks, the `move_cp` goal by KDL IK warm-started
//! from the present joints, and the dVRK's time-synchronised trapezoids under the arm's `move_limits`.

use nalgebra::Isometry3;

use super::trajectory::{JointTrajectory, TrajectoryError};
use crate::kinematics::{JointPositions, KinematicsError, Psm, NUM_JOINTS};

/// Why the arm refuses a motion command (the arm faults with this reason).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MotionError {
    /// A joint goal is not finite or outside the joint's limits; `joint` counts from 1.
    #[error("joint {joint} ({name}) goal {goal:.6} outside [{min:.6}, {max:.6}]")]
    JointLimit {
        joint: usize,
        name: String,
        goal: f64,
        min: f64,
        max: f64,
    },
    /// IK found no joints for a Cartesian goal.
    #[error("unreachable goal: {0}")]
    Unreachable(#[source] KinematicsError),
    /// A jaw goal is not finite or outside the jaw's limits (rad).
    #[error("jaw goal {goal_rad:.6} rad outside [{min:.6}, {max:.6}]")]
    JawLimit { goal_rad: f64, min: f64, max: f64 },
    /// The trapezoid cannot be planned.
    #[error(transparent)]
    Trajectory(#[from] TrajectoryError),
}

/// Whether `q` is a `move_jp`/`servo_jp` goal the arm accepts: finite and within its joint limits.
pub fn check_joint_limits(psm: &Psm, q: &JointPositions) -> Result<(), MotionError> {
    let (lo, hi) = psm.limits();
    for i in 0..NUM_JOINTS {
        if !q[i].is_finite() || q[i] < lo[i] || q[i] > hi[i] {
            return Err(MotionError::JointLimit {
                joint: i + 1,
                name: psm.model().joints[i].name.clone(),
                goal: q[i],
                min: lo[i],
                max: hi[i],
            });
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
) -> Result<JointPositions, MotionError> {
    let base_goal = world_from_rcm.inverse() * world_from_goal;
    psm.ik(&base_goal, seed).map_err(MotionError::Unreachable)
}

/// The time-synchronised trapezoid a `move_jp`/`move_cp` runs from `start` to `goal` under the
/// arm's `move_limits` (evaluated at `ticks × dt` after the command is applied).
pub fn joint_move_trajectory(
    psm: &Psm,
    start: &JointPositions,
    goal: &JointPositions,
) -> Result<JointTrajectory, MotionError> {
    let limits = &psm.model().move_limits;
    Ok(JointTrajectory::plan(
        start,
        goal,
        &limits.velocity,
        &limits.acceleration,
    )?)
}

/// The trapezoid of a jaw `move_jp` from the jaw setpoint `start_rad` to `goal_rad` (checked against
/// the jaw's limits).
pub fn jaw_move_trajectory(
    psm: &Psm,
    start_rad: f64,
    goal_rad: f64,
) -> Result<JointTrajectory, MotionError> {
    let jaw = psm.model().jaw;
    if !goal_rad.is_finite() || goal_rad < jaw.qmin || goal_rad > jaw.qmax {
        return Err(MotionError::JawLimit {
            goal_rad,
            min: jaw.qmin,
            max: jaw.qmax,
        });
    }
    let limits = &psm.model().move_limits;
    Ok(JointTrajectory::plan(
        &[start_rad],
        &[goal_rad],
        &[limits.jaw_velocity],
        &[limits.jaw_acceleration],
    )?)
}
