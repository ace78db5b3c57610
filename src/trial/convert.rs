//! Message ↔ value conversion for the trial's components: the only place where the sim's, the
//! camera's and the executive's plain values meet the generated LCM types (`bus::msg`).

use nalgebra::{Isometry3, Point3, Quaternion, Translation3, UnitQuaternion};

use super::view::{ArmView, Detection};
use crate::bus::msg;
use crate::world::arm::{ArmState, OperatingState};
use crate::world::sim::Sim;

/// A pose as `pose_t`: the quaternion with `w >= 0`, as the type says (q and −q are one rotation).
pub fn pose_to_msg(pose: &Isometry3<f64>) -> msg::Pose {
    let t = pose.translation.vector;
    let q = pose.rotation.quaternion();
    let q = if q.w < 0.0 { -q } else { *q };
    msg::Pose {
        position_m: [t.x, t.y, t.z],
        orientation_wxyz: [q.w, q.i, q.j, q.k],
    }
}

/// A pose from a message; `None` if a value is not finite or the quaternion has no length.
pub fn pose_from_msg(p: &msg::Pose) -> Option<Isometry3<f64>> {
    let [w, x, y, z] = p.orientation_wxyz;
    let all = p.position_m.iter().chain(p.orientation_wxyz.iter());
    if !all.clone().all(|v| v.is_finite()) {
        return None;
    }
    let q = Quaternion::new(w, x, y, z);
    if q.norm() < 1e-9 {
        return None;
    }
    Some(Isometry3::from_parts(
        Translation3::new(p.position_m[0], p.position_m[1], p.position_m[2]),
        UnitQuaternion::from_quaternion(q),
    ))
}

pub fn operating_state_code(state: OperatingState) -> i8 {
    match state {
        OperatingState::Idle => msg::OperatingState::IDLE,
        OperatingState::Busy => msg::OperatingState::BUSY,
        OperatingState::Fault => msg::OperatingState::FAULT,
    }
}

pub fn operating_state_from_code(code: i8) -> Option<OperatingState> {
    match code {
        msg::OperatingState::IDLE => Some(OperatingState::Idle),
        msg::OperatingState::BUSY => Some(OperatingState::Busy),
        msg::OperatingState::FAULT => Some(OperatingState::Fault),
        _ => None,
    }
}

pub const JOINT_NAMES: [&str; 6] = [
    "outer_yaw",
    "outer_pitch",
    "outer_insertion",
    "outer_roll",
    "outer_wrist_pitch",
    "outer_wrist_jaw",
];

pub fn joint_state(utime: i64, names: &[&str], position: &[f64]) -> msg::JointState {
    msg::JointState {
        utime,
        num_joints: position.len() as i32,
        name: names.iter().map(|s| s.to_string()).collect(),
        position: position.to_vec(),
        velocity: vec![0.0; position.len()],
        effort: vec![0.0; position.len()],
    }
}

pub fn cartesian_state(
    utime: i64,
    reference: &str,
    moving: &str,
    pose: &Isometry3<f64>,
) -> msg::CartesianState {
    msg::CartesianState {
        utime,
        reference_frame: reference.into(),
        moving_frame: moving.into(),
        pose: pose_to_msg(pose),
    }
}

pub fn operating_state(utime: i64, state: &ArmState, command_id: i64) -> msg::OperatingState {
    msg::OperatingState {
        utime,
        state: operating_state_code(state.operating_state),
        command_id,
        reason: state.fault.clone().unwrap_or_default(),
    }
}

/// Builds an arm view from its latest messages, if all three have arrived.
pub fn arm_view(
    name: &str,
    state: &msg::OperatingState,
    cp: &msg::CartesianState,
    jaw: &msg::JointState,
) -> Option<ArmView> {
    Some(ArmView {
        name: name.to_owned(),
        operating_state: operating_state_from_code(state.state)?,
        command_id: state.command_id,
        fault: (!state.reason.is_empty()).then(|| state.reason.clone()),
        measured_cp: pose_from_msg(&cp.pose)?,
        jaw_measured_rad: *jaw.position.first()?,
    })
}

pub fn detection_from_msg(d: &msg::Detection) -> Detection {
    let p = d.position_world_m;
    Detection {
        label: d.label.clone(),
        position_world: Point3::new(p[0], p[1], p[2]),
        area_px: d.area_px2,
    }
}

/// Ground truth for `sim/ground_truth`: every piece (`piece_ID_COLOUR`) and needle (`needle_ID`) where the
/// sim has it. For logs and evaluation only; the executive never subscribes to it.
pub fn object_poses(utime: i64, sim: &Sim) -> msg::ObjectPoses {
    let mut name = Vec::new();
    let mut pose = Vec::new();
    for p in sim.pieces() {
        name.push(format!("piece_{}_{}", p.id, p.color));
        pose.push(pose_to_msg(&p.world_from_piece));
    }
    for n in sim.needles() {
        name.push(format!("needle_{}", n.id));
        pose.push(pose_to_msg(&n.world_from_needle));
    }
    msg::ObjectPoses {
        utime,
        num_objects: name.len() as i32,
        name,
        pose,
    }
}
