//! The sim component: built once from a [`Layout`], advanced one 10 ms control period per [`Sim::step`]
//! (ten 1 ms physics and contact ticks). Commands in, plain-value state out; sim time only, no I/O.

use nalgebra::{Isometry3, Vector3};

use super::arm::{ArmCommand, ArmController, ArmState};
use super::bullet::{BodyId, BulletError, CollisionWorld, ConvexShape, DynamicsWorld};
use super::collision::{ArmBody, CollisionEpisode, CollisionResponse, CollisionTracker};
use super::geometry::{body_poses, InstrumentBody};
use super::layout::{ArmPlacement, Layout};
use super::needle::ThrowEvent;
use super::needles::{NeedleTruth, Needles};
use super::pieces::{PieceTruth, Pieces, TISSUE_MATERIAL};
use super::visual::VisualShape;
use crate::kinematics::{JointPositions, Psm};

/// Physics and contacts run at 1 kHz, control (commands, published state) at 100 Hz: ten physics
/// ticks per period (the values are shared with the skills through `arm_api`).
pub use crate::arm_api::{CONTROL_PERIOD_UTIME, PHYSICS_DT_S, TICKS_PER_PERIOD};
pub const PHYSICS_DT_UTIME: i64 = 1_000;
const _: () = assert!(PHYSICS_DT_UTIME * TICKS_PER_PERIOD as i64 == CONTROL_PERIOD_UTIME);
/// Standard gravity, world −z.
pub const GRAVITY_M_S2: f64 = 9.80665;
/// Instrument colours as the camera sees them: black shaft, steel wrist and jaws. Chosen.
const SHAFT_RGB: [u8; 3] = [45, 45, 50];
const STEEL_RGB: [u8; 3] = [175, 175, 180];

/// How a sim is set up beyond its layout.
#[derive(Debug, Clone, PartialEq)]
pub struct SimOptions {
    pub collision_response: CollisionResponse,
    /// Joints of an arm that holds nothing at the start, unless the scene gives the arm a home
    /// (`home_tip_m`; these are then the IK's seed). Default: [`crate::arm_api::HOME_JOINTS`], which
    /// the executive's skills assume too.
    pub home_joints: JointPositions,
}

impl Default for SimOptions {
    fn default() -> Self {
        Self {
            collision_response: CollisionResponse::None,
            home_joints: crate::arm_api::HOME_JOINTS,
        }
    }
}

/// Why a sim could not be built or stepped.
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    #[error("arm {arm}: {message}")]
    Arm { arm: String, message: String },
    #[error("no arm named `{name}` in this scene (arms: {known})")]
    UnknownArm { name: String, known: String },
    #[error(transparent)]
    Bullet(#[from] BulletError),
}

/// The stages of one physics tick, in order (for profiling through [`Sim::step_observed`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stage {
    /// Commands (once per period) and the joint controllers' setpoints.
    Controllers,
    /// Link frames, instrument poses, jaws carrying pieces and needles.
    Kinematics,
    /// Arm-arm collision detection and episodes.
    Contacts,
    /// One dynamics step of the pieces.
    BulletStep,
}

#[derive(Debug)]
struct ArmSlot {
    controller: ArmController,
    objects: [BodyId; 4],
    halted_until_utime: i64,
    body_poses: [Isometry3<f64>; 4],
    /// The joints and jaw (as bits) `body_poses` and the collision objects were last posed for.
    posed_for: Option<([u64; 6], u64)>,
    jaw_before_rad: f64,
}

/// The simulated world: PSMs, instruments, tissue, pieces, bowl, needles.
#[derive(Debug)]
pub struct Sim {
    options: SimOptions,
    arms: Vec<ArmSlot>,
    collision_world: CollisionWorld,
    dynamics: DynamicsWorld,
    pieces: Pieces,
    needles: Needles,
    tracker: CollisionTracker,
    pending: Vec<(usize, ArmCommand)>,
    utime: i64,
    static_visuals: Vec<VisualShape>,
}

impl Sim {
    /// Builds the world of `layout`: loads each arm's dVRK model, places the instruments (arms holding
    /// a needle start with their tool tip where the layout's grasp puts it), adds tissue, pieces, bowl.
    pub fn new(layout: &Layout, options: SimOptions) -> Result<Self, SimError> {
        let mut collision_world = CollisionWorld::new()?;
        let mut dynamics = DynamicsWorld::new(&Vector3::new(0.0, 0.0, -GRAVITY_M_S2))?;
        for s in &layout.surfaces {
            let shape = ConvexShape::Box {
                half_extents_m: Vector3::new(
                    s.extent_m[0] / 2.0,
                    s.extent_m[1] / 2.0,
                    s.thickness_m / 2.0,
                ),
            };
            let pose =
                s.world_from_surface * nalgebra::Translation3::new(0.0, 0.0, -s.thickness_m / 2.0);
            dynamics.add_static(&shape, &pose, TISSUE_MATERIAL)?;
        }
        let pieces = Pieces::new(&mut dynamics, &layout.pieces, layout.bowl.as_ref())?;
        let arm_names: Vec<String> = layout.arms.iter().map(|a| a.name.clone()).collect();
        let needles = Needles::new(layout, &arm_names)
            .map_err(|(arm, message)| SimError::Arm { arm, message })?;

        let mut arms = Vec::with_capacity(layout.arms.len());
        let mut objects = Vec::new();
        for (index, placement) in layout.arms.iter().enumerate() {
            arms.push(Self::new_arm(
                index,
                placement,
                &options,
                &needles,
                &mut collision_world,
                &mut objects,
            )?);
        }
        let mut static_visuals = layout.visual_shapes();
        static_visuals
            .retain(|v| v.class.as_deref() != Some("needle") && !v.name.starts_with("piece"));
        let mut sim = Self {
            options,
            arms,
            collision_world,
            dynamics,
            pieces,
            needles,
            tracker: CollisionTracker::new(objects, arm_names),
            pending: Vec::new(),
            utime: 0,
            static_visuals,
        };
        for i in 0..sim.arms.len() {
            sim.pose_arm(i)?;
        }
        Ok(sim)
    }

    /// Arm `index` of the layout: its model and controller at its start joints (holding its needle if
    /// the layout gives it one), and its instrument's bodies in the collision world.
    fn new_arm(
        index: usize,
        placement: &ArmPlacement,
        options: &SimOptions,
        needles: &Needles,
        collision_world: &mut CollisionWorld,
        objects: &mut Vec<ArmBody>,
    ) -> Result<ArmSlot, SimError> {
        let arm_error = |message: String| SimError::Arm {
            arm: placement.name.clone(),
            message,
        };
        let psm = Psm::load(&placement.arm_file).map_err(|e| arm_error(format!("{e:#}")))?;
        let mut q0 = crate::arm_api::start_joints(
            &psm,
            &placement.world_from_rcm,
            placement.world_from_home.as_ref(),
            &options.home_joints,
        )
        .map_err(|e| arm_error(format!("cannot reach the scene's home_tip_m: {e}")))?;
        let mut jaw_stop = None;
        if let Some(start) = needles.start_grasp(index) {
            let base_goal = placement.world_from_rcm.inverse() * start.world_from_tip;
            q0 = psm.ik(&base_goal, &q0).map_err(|e| {
                arm_error(format!(
                    "cannot hold needle {} where the scene puts it: {e}",
                    start.needle
                ))
            })?;
            jaw_stop = Some(start.grip_jaw_rad);
        }
        let mut controller = ArmController::new(
            placement.name.clone(),
            psm,
            placement.world_from_rcm,
            q0,
            0.0,
            TICKS_PER_PERIOD,
        );
        controller.set_jaw_stop(jaw_stop);
        let group = u16::try_from(index).map_err(|_| arm_error("too many arms".into()))?;
        let mut ids = [BodyId(0); 4];
        for (k, body) in InstrumentBody::ALL.iter().enumerate() {
            ids[k] = collision_world.add(
                &body.collision_shape(),
                &Isometry3::identity(),
                Some(group),
            )?;
            objects.push(ArmBody {
                arm: index,
                body: *body,
            });
        }
        let jaw = controller.jaw_rad();
        Ok(ArmSlot {
            controller,
            objects: ids,
            halted_until_utime: 0,
            body_poses: [Isometry3::identity(); 4],
            posed_for: None,
            jaw_before_rad: jaw,
        })
    }

    pub fn arm_names(&self) -> Vec<&str> {
        self.arms
            .iter()
            .map(|a| a.controller.name.as_str())
            .collect()
    }

    /// The index of arm `name` (layout order).
    pub fn arm_index(&self, name: &str) -> Result<usize, SimError> {
        self.arms
            .iter()
            .position(|a| a.controller.name == name)
            .ok_or_else(|| SimError::UnknownArm {
                name: name.to_owned(),
                known: self.arm_names().join(", "),
            })
    }

    /// Queues a command; it takes effect at the start of the next control period.
    pub fn command(&mut self, arm: &str, command: ArmCommand) -> Result<(), SimError> {
        let i = self.arm_index(arm)?;
        self.pending.push((i, command));
        Ok(())
    }

    /// Sim time (µs since the start).
    pub fn utime(&self) -> i64 {
        self.utime
    }

    pub fn time_s(&self) -> f64 {
        self.utime as f64 * 1e-6
    }

    pub fn options(&self) -> &SimOptions {
        &self.options
    }

    /// The controller of arm `index` (its model, joints, faults so far).
    pub fn arm(&self, index: usize) -> &ArmController {
        &self.arms[index].controller
    }

    /// What arm `index` publishes: operating state, measured/setpoint poses, jaw.
    pub fn arm_state(&self, index: usize) -> ArmState {
        self.arms[index].controller.state()
    }

    pub fn pieces(&self) -> Vec<PieceTruth> {
        self.pieces.truth()
    }

    pub fn pieces_in_bowl(&self) -> usize {
        self.pieces.in_bowl()
    }

    pub fn needles(&self) -> Vec<NeedleTruth> {
        self.needles.truth()
    }

    pub fn throws_completed(&self) -> usize {
        self.needles.throws_completed()
    }

    /// Every throw event so far (entered, tip out, completed, backed out, torn), in order.
    pub fn throw_events(&self) -> &[ThrowEvent] {
        self.needles.events()
    }

    pub fn collisions(&self) -> &[CollisionEpisode] {
        self.tracker.episodes()
    }

    /// Advances one control period.
    pub fn step(&mut self) -> Result<(), SimError> {
        self.step_observed(&mut |_| {})
    }

    /// [`Self::step`], calling `after_stage` as each stage of each physics tick ends (benchmarks time
    /// the stages with it; the sim itself reads no clock).
    pub fn step_observed(&mut self, after_stage: &mut dyn FnMut(Stage)) -> Result<(), SimError> {
        for (i, command) in std::mem::take(&mut self.pending) {
            self.arms[i].controller.command(&command);
        }
        for _ in 0..TICKS_PER_PERIOD {
            for arm in &mut self.arms {
                let halted = self.utime < arm.halted_until_utime;
                arm.jaw_before_rad = arm.controller.jaw_setpoint_rad();
                arm.controller.tick(PHYSICS_DT_S, halted);
            }
            after_stage(Stage::Controllers);
            for i in 0..self.arms.len() {
                self.pose_arm(i)?;
            }
            after_stage(Stage::Kinematics);
            let contacts = self.collision_world.detect()?;
            let started = self
                .tracker
                .update(&self.collision_world, &contacts, self.utime)?;
            if let CollisionResponse::Stop { pause_secs } = self.options.collision_response {
                let until = self.utime + (pause_secs * 1e6).round() as i64;
                for (i, j) in started {
                    self.arms[i].halted_until_utime = until;
                    self.arms[j].halted_until_utime = until;
                }
            }
            after_stage(Stage::Contacts);
            self.dynamics.step(PHYSICS_DT_S)?;
            self.pieces.after_step(&self.dynamics)?;
            self.utime += PHYSICS_DT_UTIME;
            after_stage(Stage::BulletStep);
        }
        Ok(())
    }

    /// FK of arm `i`, its instrument bodies posed, and whatever its jaws carry, grasp or release.
    /// An arm whose joints and jaw have not changed keeps its bodies where they are (same poses, so
    /// the same contacts; no FK, no pose sent to Bullet).
    fn pose_arm(&mut self, i: usize) -> Result<(), SimError> {
        let arm = &mut self.arms[i];
        let links = arm.controller.update_link_frames();
        let world_from_tip = links[6];
        let jaw_now = arm.controller.jaw_setpoint_rad();
        let stop = match self.pieces.update_jaws(
            &mut self.dynamics,
            i,
            &world_from_tip,
            arm.jaw_before_rad,
            jaw_now,
        )? {
            Some(stop) => Some(stop),
            None => self
                .needles
                .update_jaws(i, &world_from_tip, arm.jaw_before_rad, jaw_now),
        };
        arm.controller.set_jaw_stop(stop);
        let pose_key = (
            arm.controller.joints().map(f64::to_bits),
            arm.controller.jaw_rad().to_bits(),
        );
        if arm.posed_for == Some(pose_key) {
            return Ok(());
        }
        arm.body_poses = body_poses(arm.controller.world_from_links(), arm.controller.jaw_rad());
        for (id, pose) in arm.objects.iter().zip(&arm.body_poses) {
            self.collision_world.set_pose(*id, pose)?;
        }
        arm.posed_for = Some(pose_key);
        Ok(())
    }

    /// What the camera sees now: the layout's static things, pieces and needles where they are, and
    /// the instruments (which occlude them).
    pub fn visual_shapes(&self) -> Vec<VisualShape> {
        let mut out = self.static_visuals.clone();
        out.extend(self.pieces.visual_shapes());
        out.extend(self.needles.visual_shapes());
        for arm in &self.arms {
            for (body, pose) in InstrumentBody::ALL.iter().zip(&arm.body_poses) {
                out.push(VisualShape {
                    name: format!("{}/{}", arm.controller.name, body.name()),
                    class: None,
                    world_from_shape: *pose,
                    shape: body.visual_shape(),
                    color_rgb: if *body == InstrumentBody::Shaft {
                        SHAFT_RGB
                    } else {
                        STEEL_RGB
                    },
                });
            }
        }
        out
    }
}
