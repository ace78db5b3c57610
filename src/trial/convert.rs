//! Message ↔ value conversion for the trial's components: the only place where the sim's, the
//! camera's and the executive's plain values meet the generated LCM types (`bus::msg`).

use nalgebra::{Isometry3, Point3, Quaternion, Translation3, UnitQuaternion};

use super::channels::{ArmMessage, ArmVerb};
use super::summary::RunEnd;
use super::wake::Wake;
use crate::arm_api::{ArmCommand, OperatingState, CONTROL_PERIOD_UTIME};
use crate::bus::msg;
use crate::camera::Detection as Found;
use crate::exec::{TraceEntry, TraceStep};
use crate::experiment::TrialResult;
use crate::skills::view::{ArmView, Detection, DetectionSet};
use crate::world::arm::ArmState;
use crate::world::collision::CollisionEpisode;
use crate::world::sim::Sim;
use crate::world::Task;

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
    js: Option<&msg::JointState>,
) -> Option<ArmView> {
    Some(ArmView {
        name: name.to_owned(),
        operating_state: operating_state_from_code(state.state)?,
        command_id: state.command_id,
        fault: (!state.reason.is_empty()).then(|| state.reason.clone()),
        measured_cp: pose_from_msg(&cp.pose)?,
        jaw_measured_rad: *jaw.position.first()?,
        measured_js: js.and_then(|m| m.position.get(..6)?.try_into().ok()),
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

/// `sim/collision` for the `k`th (from 0) contact episode of the trial.
pub fn collision(k: usize, c: &CollisionEpisode) -> msg::Collision {
    msg::Collision {
        utime: c.start_utime,
        episode: k as i32 + 1,
        body_a: format!("{}/{}", c.arms[0], c.bodies[0].name()),
        body_b: format!("{}/{}", c.arms[1], c.bodies[1].name()),
        point_world_m: [c.point.x, c.point.y, c.point.z],
        depth_m: c.max_depth_m,
    }
}

/// `ECM/stereo`: a rendered pair of packed BGR images.
pub fn stereo_frame(
    utime: i64,
    request_utime: i64,
    (width, height): (u32, u32),
    left_bgr: Vec<u8>,
    right_bgr: Vec<u8>,
) -> msg::StereoFrame {
    let image = |data: Vec<u8>| msg::Image {
        width: width as i32,
        height: height as i32,
        row_stride: width as i32 * 3,
        pixel_format: "bgr8".into(),
        size: data.len() as i32,
        data,
    };
    msg::StereoFrame {
        utime,
        camera_id: "ECM".into(),
        request_utime,
        left: image(left_bgr),
        right: image(right_bgr),
    }
}

/// `sim/clock` of tick `tick` at sim time `utime`.
pub fn clock_tick(utime: i64, tick: i64, real_time: bool, run_id: i64) -> msg::ClockTick {
    msg::ClockTick {
        utime,
        tick,
        period_us: CONTROL_PERIOD_UTIME as i32,
        real_time,
        run_id,
    }
}

/// `sim/ack`: `peer` has handled the tick `clock` (echoing its time, index and run id) and waits
/// for `wake` next.
pub fn clock_ack(clock: &msg::ClockTick, peer: &str, wake: &Wake) -> msg::ClockAck {
    let mut ack = msg::ClockAck {
        utime: clock.utime,
        tick: clock.tick,
        peer: peer.into(),
        run_id: clock.run_id,
        ..Default::default()
    };
    wake.write_to(&mut ack);
    ack
}

/// `ECM/capture`.
pub fn capture_request(utime: i64, requester: &str) -> msg::CaptureRequest {
    msg::CaptureRequest {
        utime,
        requester: requester.into(),
    }
}

/// An arm command as the message on its channel: (verb, encoded message).
pub fn arm_command_to_msg(utime: i64, command_id: i64, command: &ArmCommand) -> ArmMessage {
    let cartesian = |goal| msg::CartesianCommand {
        utime,
        command_id,
        goal: pose_to_msg(goal),
    };
    let joints = |q: &[f64]| msg::JointCommand {
        utime,
        command_id,
        num_joints: q.len() as i32,
        position: q.to_vec(),
    };
    match command {
        ArmCommand::MoveCp(g) => ArmMessage::MoveCp(cartesian(g)),
        ArmCommand::ServoCp(g) => ArmMessage::ServoCp(cartesian(g)),
        ArmCommand::MoveJp(q) => ArmMessage::MoveJp(joints(q)),
        ArmCommand::ServoJp(q) => ArmMessage::ServoJp(joints(q)),
        ArmCommand::JawMoveJp(j) => ArmMessage::JawMoveJp(joints(&[*j])),
    }
}

/// Why a message on an arm's command channel is not a command the arm can take.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum BadArmCommand {
    #[error("goal pose is not finite or has a zero quaternion")]
    Goal,
    #[error("{verb} needs 6 joints, got {got}")]
    JointCount { verb: &'static str, got: usize },
    #[error("{verb}: non-finite joint value")]
    NonFiniteJoint { verb: &'static str },
    #[error("jaw/move_jp needs one finite jaw angle")]
    Jaw,
}

/// A command message from an arm channel: (command id, command). `Ok(None)`: not a command channel.
pub fn arm_command_from_msg(m: &ArmMessage) -> Result<Option<(i64, ArmCommand)>, BadArmCommand> {
    let goal = |c: &msg::CartesianCommand| pose_from_msg(&c.goal).ok_or(BadArmCommand::Goal);
    let arm_joints = |verb: ArmVerb, c: &msg::JointCommand| -> Result<[f64; 6], BadArmCommand> {
        let verb = verb.as_str();
        let q: [f64; 6] =
            c.position
                .as_slice()
                .try_into()
                .map_err(|_| BadArmCommand::JointCount {
                    verb,
                    got: c.position.len(),
                })?;
        if !q.iter().all(|v| v.is_finite()) {
            return Err(BadArmCommand::NonFiniteJoint { verb });
        }
        Ok(q)
    };
    Ok(Some(match m {
        ArmMessage::MoveCp(c) => (c.command_id, ArmCommand::MoveCp(goal(c)?)),
        ArmMessage::ServoCp(c) => (c.command_id, ArmCommand::ServoCp(goal(c)?)),
        ArmMessage::MoveJp(c) => (
            c.command_id,
            ArmCommand::MoveJp(arm_joints(ArmVerb::MoveJp, c)?),
        ),
        ArmMessage::ServoJp(c) => (
            c.command_id,
            ArmCommand::ServoJp(arm_joints(ArmVerb::ServoJp, c)?),
        ),
        ArmMessage::JawMoveJp(c) => {
            let jaw = match c.position.as_slice() {
                [v] if v.is_finite() => *v,
                _ => return Err(BadArmCommand::Jaw),
            };
            (c.command_id, ArmCommand::JawMoveJp(jaw))
        }
        _ => return Ok(None),
    }))
}

/// A `perception/detections` list from what perception found in the frame of `frame_utime`.
pub fn detection_list(frame_utime: i64, found: Vec<Found>) -> msg::DetectionList {
    msg::DetectionList {
        utime: frame_utime,
        frame_utime,
        num_detections: found.len() as i32,
        detections: found
            .into_iter()
            .map(|f| msg::Detection {
                label: f.label,
                position_camera_m: f.position_camera_m.coords.into(),
                position_world_m: f.position_world_m.coords.into(),
                pixel_left: f.left_px.coords.into(),
                pixel_right: f.right_px.coords.into(),
                area_px2: f.area_px,
            })
            .collect(),
    }
}

/// The detections of one `perception/detections` list, as the executive keeps them.
pub fn detection_set(list: &msg::DetectionList) -> DetectionSet {
    DetectionSet {
        request_utime: list.frame_utime,
        detections: list.detections.iter().map(detection_from_msg).collect(),
    }
}

/// `exec/event` for one entry of the executive's trace.
pub fn exec_event(plan: &str, entry: &TraceEntry) -> msg::ExecEvent {
    let (kind, source, target, event) = entry.fields();
    let arm = match &entry.step {
        TraceStep::ActionStarted { arm: Some(a), .. }
        | TraceStep::LockGranted { arm: a, .. }
        | TraceStep::LockQueued { arm: a, .. }
        | TraceStep::LockReleased { arm: a, .. }
        | TraceStep::MotionHeld { arm: a, .. }
        | TraceStep::MotionSent { arm: a, .. } => a.to_string(),
        _ => String::new(),
    };
    let code = match &entry.step {
        TraceStep::Transition { .. } => msg::ExecEvent::TRANSITION,
        TraceStep::Enter { .. } => msg::ExecEvent::ENTER,
        TraceStep::Exit { .. } => msg::ExecEvent::EXIT,
        TraceStep::ActionStarted { .. } => msg::ExecEvent::ACTION_STARTED,
        TraceStep::ActionCompleted { .. } => msg::ExecEvent::ACTION_COMPLETED,
        TraceStep::LockGranted { .. } => msg::ExecEvent::LOCK_GRANTED,
        TraceStep::LockQueued { .. } => msg::ExecEvent::LOCK_QUEUED,
        TraceStep::LockReleased { .. } => msg::ExecEvent::LOCK_RELEASED,
        TraceStep::Finished { .. } => msg::ExecEvent::FINISHED,
        TraceStep::Deadlock { .. } => msg::ExecEvent::DEADLOCK,
        TraceStep::Coordinate { .. } => msg::ExecEvent::COORDINATE,
        TraceStep::MotionHeld { .. } => msg::ExecEvent::MOTION_HELD,
        TraceStep::MotionSent { .. } => msg::ExecEvent::MOTION_SENT,
    };
    msg::ExecEvent {
        utime: entry.utime,
        plan: plan.to_owned(),
        source_state: source,
        target_state: target,
        event: if event.is_empty() {
            kind.to_owned()
        } else {
            format!("{kind}:{event}")
        },
        arm,
        kind: code,
        reason: String::new(),
    }
}

/// The executive's last `exec/event`: how its run ended.
pub fn run_end_event(
    utime: i64,
    plan: &str,
    end: RunEnd,
    final_state: String,
    reason: String,
) -> msg::ExecEvent {
    let (kind, event) = match end {
        RunEnd::Finished => (msg::ExecEvent::RUN_FINISHED, "run.finished"),
        RunEnd::Failed => (msg::ExecEvent::RUN_FAILED, "run.failed"),
        RunEnd::Deadlock => (msg::ExecEvent::RUN_DEADLOCK, "run.deadlock"),
        RunEnd::Stopped => (msg::ExecEvent::RUN_STOPPED, "run.stopped"),
    };
    msg::ExecEvent {
        utime,
        plan: plan.to_owned(),
        source_state: String::new(),
        target_state: final_state,
        event: event.into(),
        arm: String::new(),
        kind,
        reason,
    }
}

/// What an `exec/event` tells the sim.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ExecEventKind {
    /// A state entered (`target_state`).
    Enter,
    /// A state left (`source_state`).
    Exit,
    /// The run ended (`reason`).
    RunEnd(RunEnd),
    /// Any other trace entry.
    Other,
    /// A kind this build does not know.
    Unknown(i8),
}

pub fn exec_event_kind(m: &msg::ExecEvent) -> ExecEventKind {
    match m.kind {
        msg::ExecEvent::ENTER => ExecEventKind::Enter,
        msg::ExecEvent::EXIT => ExecEventKind::Exit,
        msg::ExecEvent::RUN_FINISHED => ExecEventKind::RunEnd(RunEnd::Finished),
        msg::ExecEvent::RUN_FAILED => ExecEventKind::RunEnd(RunEnd::Failed),
        msg::ExecEvent::RUN_DEADLOCK => ExecEventKind::RunEnd(RunEnd::Deadlock),
        msg::ExecEvent::RUN_STOPPED => ExecEventKind::RunEnd(RunEnd::Stopped),
        k if (msg::ExecEvent::TRANSITION..=msg::ExecEvent::DEADLOCK).contains(&k)
            || (msg::ExecEvent::COORDINATE..=msg::ExecEvent::MOTION_SENT).contains(&k) =>
        {
            ExecEventKind::Other
        }
        k => ExecEventKind::Unknown(k),
    }
}

/// The `sim/trial` message: the end of the trial for every peer.
pub fn trial_summary(summary: &TrialResult, utime: i64, run_id: i64) -> msg::TrialSummary {
    let (items_total, items_done) = if summary.task == Task::Mts {
        (summary.throws_total, summary.throws_completed)
    } else {
        (summary.pieces_total, summary.pieces_in_bowl)
    };
    msg::TrialSummary {
        utime,
        seed: summary.seed as i64,
        trial_index: 0,
        task: summary.task.as_str().to_owned(),
        model: summary.plan.clone(),
        success: summary.success,
        completion_time_s: summary.completion_time_s,
        num_collisions: summary.collisions as i32,
        items_total: items_total as i32,
        items_done: items_done as i32,
        failure_reason: summary.failure.clone().unwrap_or_default(),
        run_id,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bus::LcmMessage;

    #[test]
    fn the_run_end_travels_as_a_kind_and_a_reason_not_in_the_trace_strings() {
        for end in [
            RunEnd::Finished,
            RunEnd::Failed,
            RunEnd::Deadlock,
            RunEnd::Stopped,
        ] {
            let m = run_end_event(7, "hcsm", end, "done".into(), "why".into());
            let back = msg::ExecEvent::decode(&m.encode()).unwrap();
            assert_eq!(exec_event_kind(&back), ExecEventKind::RunEnd(end));
            assert_eq!(
                (back.target_state.as_str(), back.reason.as_str()),
                ("done", "why")
            );
        }
        let entry = |step| TraceEntry { utime: 1, step };
        let enter = exec_event("p", &entry(TraceStep::Enter { state: "s".into() }));
        assert_eq!(exec_event_kind(&enter), ExecEventKind::Enter);
        let exit = exec_event("p", &entry(TraceStep::Exit { state: "s".into() }));
        assert_eq!(exec_event_kind(&exit), ExecEventKind::Exit);
        // A trace entry whose strings look like a run's end is still only a trace entry.
        let mut lookalike = exec_event("p", &entry(TraceStep::Finished { state: "x".into() }));
        lookalike.event = "run.finished".into();
        assert_eq!(exec_event_kind(&lookalike), ExecEventKind::Other);
        lookalike.kind = 99;
        assert_eq!(exec_event_kind(&lookalike), ExecEventKind::Unknown(99));
    }

    /// A bad arm command is refused with what is wrong, word for word (the sim counts and warns).
    #[test]
    fn a_bad_arm_command_says_what_is_wrong() {
        let joints = |position: Vec<f64>| msg::JointCommand {
            num_joints: position.len() as i32,
            position,
            ..Default::default()
        };
        for (m, message) in [
            (
                ArmMessage::MoveCp(msg::CartesianCommand::default()),
                "goal pose is not finite or has a zero quaternion",
            ),
            (
                ArmMessage::MoveJp(joints(vec![0.0; 5])),
                "move_jp needs 6 joints, got 5",
            ),
            (
                ArmMessage::ServoJp(joints(vec![0.0, 0.0, f64::NAN, 0.0, 0.0, 0.0])),
                "servo_jp: non-finite joint value",
            ),
            (
                ArmMessage::JawMoveJp(joints(vec![0.1, 0.2])),
                "jaw/move_jp needs one finite jaw angle",
            ),
        ] {
            let err = arm_command_from_msg(&m).unwrap_err();
            assert_eq!(err.to_string(), message);
        }
    }
}
