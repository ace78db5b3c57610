//! What the executive's skills and the sim must agree on about a PSM, in one place both import: the
//! commands an arm takes (CRTK names), the operating state it reports, the control period, the joints an
//! arm starts at and the IK seed that turns a scene's home pose into start joints.
//!
//! It sits on top of `kinematics` and below both `world` (the sim's arm controllers) and `skills` (the
//! executive's account of each arm), so neither reaches into the other.

use nalgebra::Isometry3;

use crate::kinematics::{JointPositions, KinematicsError, Psm};

/// A command to one arm (CRTK names). Poses are world-frame tool-tip goals.
#[derive(Debug, Clone, PartialEq)]
pub enum ArmCommand {
    MoveJp(JointPositions),
    MoveCp(Isometry3<f64>),
    ServoJp(JointPositions),
    ServoCp(Isometry3<f64>),
    /// Jaw opening (rad), as a trapezoidal move.
    JawMoveJp(f64),
}

/// CRTK operating state, reduced to what an executive needs to know.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum OperatingState {
    Idle,
    Busy,
    Fault,
}

/// Control (commands, published state) runs at 100 Hz, as the dVRK's PSM controllers do: one command
/// and one published state per 10 ms period.
pub const CONTROL_PERIOD_UTIME: i64 = 10_000;
/// Physics, contacts and the arm controllers' trajectories are evaluated at 1 kHz (parsurg's design:
/// ten physics ticks per control period), so a prediction samples motions where the sim does.
pub const PHYSICS_DT_S: f64 = 0.001;
/// Physics ticks per control period.
pub const TICKS_PER_PERIOD: u64 = 10;

/// Joints of an arm that holds nothing at the start, unless the scene gives the arm a home
/// (`home_tip_m`; these are then the IK's seed). Chosen: all zero but 8 cm of insertion, which puts the
/// tool tips of the scenes' arms ~6 cm apart above the workspace centre.
pub const HOME_JOINTS: JointPositions = [0.0, 0.0, 0.08, 0.0, 0.0, 0.0];

/// The joints an arm starts at before any needle is placed in its jaws: `home_joints`, or, when the
/// scene gives a home pose of the tool tip, the IK of that pose (world frame) seeded from them.
pub fn start_joints(
    psm: &Psm,
    world_from_rcm: &Isometry3<f64>,
    world_from_home: Option<&Isometry3<f64>>,
    home_joints: &JointPositions,
) -> Result<JointPositions, KinematicsError> {
    match world_from_home {
        Some(home) => psm.ik(&(world_from_rcm.inverse() * home), home_joints),
        None => Ok(*home_joints),
    }
}
