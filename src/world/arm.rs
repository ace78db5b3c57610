//! One simulated PSM's controller with the dVRK's CRTK semantics: `move_jp`/`move_cp` (IK, then a
//! time-synchronised trapezoid), `servo_jp`/`servo_cp` (one setpoint per control period), jaw `move_jp`.

use nalgebra::Isometry3;

use super::trajectory::JointTrajectory;
use crate::kinematics::{JointPositions, LinkFrames, Psm, NUM_JOINTS};

pub use crate::arm_api::{ArmCommand, OperatingState};

/// What the arm publishes each control period.
#[derive(Debug, Clone, PartialEq)]
pub struct ArmState {
    pub operating_state: OperatingState,
    /// Reason of the current fault (cleared by the next accepted command).
    pub fault: Option<String>,
    pub measured_js: JointPositions,
    /// Tool tip in the world frame.
    pub measured_cp: Isometry3<f64>,
    /// Tool tip in the arm's base (RCM) frame.
    pub measured_cp_base: Isometry3<f64>,
    /// The controller's current setpoint (world frame): FK of the trajectory's present point.
    pub setpoint_cp: Isometry3<f64>,
    pub jaw_measured_rad: f64,
    pub jaw_setpoint_rad: f64,
}

pub use super::motion::{
    cartesian_goal_joints, check_joint_limits, jaw_move_trajectory, joint_move_trajectory,
    MotionError,
};

/// A running joint motion: a planned trajectory or one servo interpolation step.
#[derive(Debug, Clone)]
enum Motion {
    Hold,
    Move {
        trajectory: JointTrajectory,
        ticks: u64,
    },
    /// Arm joints only (the jaw has no servo command).
    Servo {
        from: JointPositions,
        to: JointPositions,
        ticks: u64,
        span: u64,
    },
}

impl Motion {
    fn busy(&self) -> bool {
        matches!(self, Motion::Move { .. })
    }

    /// Advances one physics tick and writes the new setpoint; an ended motion becomes `Hold`.
    fn advance(&mut self, dt_secs: f64, out: &mut [f64]) {
        let done = match self {
            Motion::Hold => return,
            Motion::Move { trajectory, ticks } => {
                *ticks += 1;
                let t = *ticks as f64 * dt_secs;
                trajectory.position_at(t, out);
                t >= trajectory.duration_s()
            }
            Motion::Servo {
                from,
                to,
                ticks,
                span,
            } => {
                *ticks += 1;
                let s = (*ticks as f64 / *span as f64).min(1.0);
                for (o, (a, b)) in out.iter_mut().zip(from.iter().zip(to.iter())) {
                    *o = a + (b - a) * s;
                }
                *ticks >= *span
            }
        };
        if done {
            *self = Motion::Hold;
        }
    }
}

/// One PSM: its kinematics, where it stands in the world, and its controller state.
#[derive(Debug)]
pub struct ArmController {
    pub name: String,
    psm: Psm,
    world_from_rcm: Isometry3<f64>,
    q: JointPositions,
    /// FK of the joints whose bits are `links_for` (see [`Self::update_link_frames`]): the link
    /// frames in the world frame and the tool tip in the base frame.
    world_from_links: LinkFrames,
    rcm_from_tip: Isometry3<f64>,
    links_for: [u64; NUM_JOINTS],
    jaw_setpoint: [f64; 1],
    /// Set by the world while the jaws hold something: they cannot close further than this.
    jaw_stop_rad: Option<f64>,
    arm_motion: Motion,
    jaw_motion: Motion,
    fault: Option<String>,
    faults: Vec<String>,
    ticks_per_period: u64,
}

impl ArmController {
    pub fn new(
        name: impl Into<String>,
        psm: Psm,
        world_from_rcm: Isometry3<f64>,
        q0: JointPositions,
        jaw0_rad: f64,
        ticks_per_period: u64,
    ) -> Self {
        let mut arm = Self {
            name: name.into(),
            psm,
            world_from_rcm,
            q: q0,
            world_from_links: [Isometry3::identity(); crate::kinematics::NUM_LINK_FRAMES],
            rcm_from_tip: Isometry3::identity(),
            links_for: [0; NUM_JOINTS],
            jaw_setpoint: [jaw0_rad],
            jaw_stop_rad: None,
            arm_motion: Motion::Hold,
            jaw_motion: Motion::Hold,
            fault: None,
            faults: Vec::new(),
            ticks_per_period: ticks_per_period.max(1),
        };
        arm.compute_link_frames();
        arm
    }

    fn compute_link_frames(&mut self) {
        let rcm_from_links = self.psm.link_frames_array(&self.q);
        self.rcm_from_tip = rcm_from_links[crate::kinematics::NUM_LINK_FRAMES - 1];
        self.world_from_links = rcm_from_links.map(|l| self.world_from_rcm * l);
        self.links_for = self.q.map(f64::to_bits);
    }

    /// Brings [`Self::world_from_links`] up to the present joints: FK only if they changed since the
    /// last call (compared as bits, so that even 0.0 → -0.0 is seen).
    pub fn update_link_frames(&mut self) -> &LinkFrames {
        if self.q.map(f64::to_bits) != self.links_for {
            self.compute_link_frames();
        }
        &self.world_from_links
    }

    /// `Psm::link_frames` in the world frame (DH frames 1–6, then the tool tip) as of the last
    /// [`Self::update_link_frames`].
    pub fn world_from_links(&self) -> &LinkFrames {
        &self.world_from_links
    }

    pub fn psm(&self) -> &Psm {
        &self.psm
    }

    pub fn world_from_rcm(&self) -> &Isometry3<f64> {
        &self.world_from_rcm
    }

    pub fn joints(&self) -> &JointPositions {
        &self.q
    }

    /// Jaw opening as measured: the setpoint, unless something held between the jaws stops them.
    pub fn jaw_rad(&self) -> f64 {
        match self.jaw_stop_rad {
            Some(stop) => self.jaw_setpoint[0].max(stop),
            None => self.jaw_setpoint[0],
        }
    }

    pub fn jaw_setpoint_rad(&self) -> f64 {
        self.jaw_setpoint[0]
    }

    pub fn set_jaw_stop(&mut self, stop_rad: Option<f64>) {
        self.jaw_stop_rad = stop_rad;
    }

    /// Every fault reason so far, in order.
    pub fn faults(&self) -> &[String] {
        &self.faults
    }

    pub fn operating_state(&self) -> OperatingState {
        if self.fault.is_some() {
            OperatingState::Fault
        } else if self.arm_motion.busy() || self.jaw_motion.busy() {
            OperatingState::Busy
        } else {
            OperatingState::Idle
        }
    }

    fn set_fault(&mut self, reason: String) {
        tracing::warn!(arm = %self.name, %reason, "command refused");
        self.arm_motion = Motion::Hold;
        self.faults.push(reason.clone());
        self.fault = Some(reason);
    }

    fn check_joint_limits(&self, q: &JointPositions) -> Result<(), MotionError> {
        check_joint_limits(&self.psm, q)
    }

    fn ik_world(&self, world_from_goal: &Isometry3<f64>) -> Result<JointPositions, MotionError> {
        cartesian_goal_joints(&self.psm, &self.world_from_rcm, &self.q, world_from_goal)
    }

    fn plan_move(&self, goal: &JointPositions) -> Result<Motion, MotionError> {
        Ok(Motion::Move {
            trajectory: joint_move_trajectory(&self.psm, &self.q, goal)?,
            ticks: 0,
        })
    }

    fn servo_to(&self, goal: &JointPositions) -> Motion {
        Motion::Servo {
            from: self.q,
            to: *goal,
            ticks: 0,
            span: self.ticks_per_period,
        }
    }

    fn plan_jaw(&self, angle: f64) -> Result<Motion, MotionError> {
        Ok(Motion::Move {
            trajectory: jaw_move_trajectory(&self.psm, self.jaw_setpoint[0], angle)?,
            ticks: 0,
        })
    }

    /// Accepts a command at the start of a control period. A refused command faults the arm, which then
    /// holds still; an accepted one clears the fault. A jaw move leaves the arm's motion running.
    pub fn command(&mut self, command: &ArmCommand) {
        let result = match command {
            ArmCommand::MoveJp(q) => self
                .check_joint_limits(q)
                .and_then(|()| self.plan_move(q))
                .map(|m| self.arm_motion = m),
            ArmCommand::MoveCp(goal) => self
                .ik_world(goal)
                .and_then(|q| self.plan_move(&q))
                .map(|m| self.arm_motion = m),
            ArmCommand::ServoJp(q) => self
                .check_joint_limits(q)
                .map(|()| self.arm_motion = self.servo_to(q)),
            ArmCommand::ServoCp(goal) => self
                .ik_world(goal)
                .map(|q| self.arm_motion = self.servo_to(&q)),
            ArmCommand::JawMoveJp(angle) => self.plan_jaw(*angle).map(|m| self.jaw_motion = m),
        };
        match result {
            Ok(()) => self.fault = None,
            Err(reason) => self.set_fault(reason.to_string()),
        }
    }

    /// Advances the controller by one physics tick (unless halted) and returns the new joints.
    pub fn tick(&mut self, dt_secs: f64, halted: bool) -> &JointPositions {
        if !halted {
            self.arm_motion.advance(dt_secs, &mut self.q);
            self.jaw_motion.advance(dt_secs, &mut self.jaw_setpoint);
        }
        &self.q
    }

    /// The published state (measured follows the setpoint exactly: an ideal joint servo).
    pub fn state(&self) -> ArmState {
        // The cached tip frame, when current, is bit for bit `self.psm.fk(&self.q)` (same KDL products).
        let measured_cp_base = if self.q.map(f64::to_bits) == self.links_for {
            self.rcm_from_tip
        } else {
            self.psm.fk(&self.q)
        };
        let measured_cp = self.world_from_rcm * measured_cp_base;
        ArmState {
            operating_state: self.operating_state(),
            fault: self.fault.clone(),
            measured_js: self.q,
            measured_cp,
            measured_cp_base,
            // An ideal joint servo: the setpoint is where the arm is.
            setpoint_cp: measured_cp,
            jaw_measured_rad: self.jaw_rad(),
            jaw_setpoint_rad: self.jaw_setpoint[0],
        }
    }
}
