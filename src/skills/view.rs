//! What the executive knows of the world: arm states and detections as they arrive on the bus, and the
//! commands it sends back. Plain values; the wiring converts them to and from bus messages.

use nalgebra::{Isometry3, Point3};

use crate::arm_api::{ArmCommand, OperatingState};
use crate::kinematics::JointPositions;

/// One arm as its published state shows it (`PSM*/operating_state`, `measured_cp`, `jaw/measured_js`,
/// `measured_js`).
#[derive(Debug, Clone, PartialEq)]
pub struct ArmView {
    pub name: String,
    pub operating_state: OperatingState,
    /// The command the state refers to (running, completed or failed); 0 before the first.
    pub command_id: i64,
    pub fault: Option<String>,
    /// Tool tip in the world frame.
    pub measured_cp: Isometry3<f64>,
    pub jaw_measured_rad: f64,
    /// The arm's joints (`measured_js`), if heard.
    pub measured_js: Option<JointPositions>,
}

/// One object perception reported (`perception/detections`), world frame.
#[derive(Debug, Clone, PartialEq)]
pub struct Detection {
    pub label: String,
    pub position_world: Point3<f64>,
    pub area_px: f64,
}

/// Detections answering one capture request.
#[derive(Debug, Clone, PartialEq)]
pub struct DetectionSet {
    /// utime of the `ECM/capture` request they answer.
    pub request_utime: i64,
    pub detections: Vec<Detection>,
}

/// What the executive sends.
#[derive(Debug, Clone, PartialEq)]
pub enum ExecCommand {
    /// A command to one arm, with the id its operating state will echo.
    Arm {
        arm: String,
        command_id: i64,
        command: ArmCommand,
    },
    /// `ECM/capture`: render a stereo pair now and perceive it.
    Capture { request_utime: i64 },
}

/// What the skills wait for before they can act again, when only the world can end the wait.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct SkillWaits {
    /// `(arm, command_id)` of every arm command in flight: done when the arm reports it not busy.
    pub arms: Vec<(String, i64)>,
    /// Whether a look is in flight (it ends with the detections of the frame it asked for).
    pub looking: bool,
    /// The sim time (µs) at which the skills act by themselves: the earliest command held for its
    /// schedule's time (`ps:schedule`); none if only the world can end the wait.
    pub until_utime: Option<i64>,
}
