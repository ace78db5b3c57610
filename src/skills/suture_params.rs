//! What the suturing skills know before the first look, all from the scene file: the arms' placement
//! and kinematics, the needles' size and start grasps, the number of throws, the reach heights.

use std::path::PathBuf;

use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};

use crate::exec::{Arm, ArmNameError};
use crate::world::layout::jaw_from_needle;
use crate::world::{Layout, SceneConfig};

/// A scene arm or needle holder whose name is not an arm; `field` is the scene field, when it is
/// not the arm's own table name, and `reason` the arm parser's error.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{}{reason}", field.as_ref().map(|f| format!("{f}: ")).unwrap_or_default())]
pub struct NotAnArm {
    pub field: Option<String>,
    pub reason: ArmNameError,
}

/// One arm's placement (the scene's `[arms.NAME]`: its RCM pose and dVRK arm file).
#[derive(Debug, Clone, PartialEq)]
pub struct SutureArm {
    pub arm: Arm,
    pub world_from_rcm: Isometry3<f64>,
    pub arm_file: PathBuf,
    /// The scene's home pose (`home_tip_m`), if any: the arm's controller solved its start joints
    /// from there.
    pub world_from_home: Option<Isometry3<f64>>,
}

/// One needle (the scene's `[[needles]]`): size, which arm holds it at the start and how.
#[derive(Debug, Clone, PartialEq)]
pub struct SutureNeedle {
    pub held_by: Arm,
    pub radius_m: f64,
    pub grasp: NeedleGrasp,
}

/// How jaws hold a needle: where along it (angle from the tail), how deep in the jaws, which way the
/// needle's axis points along the jaws, and whether the jaws are turned half a turn about their axis
/// (the two jaws are alike, so both hold the needle the same; the roll joint differs by π).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NeedleGrasp {
    pub angle_from_tail_rad: f64,
    pub depth_m: f64,
    pub axis_sign: f64,
    pub half_turn: bool,
}

impl NeedleGrasp {
    /// The needle in the jaws' (tool tip's) frame.
    pub fn jaw_from_needle(&self, radius_m: f64) -> Isometry3<f64> {
        let grasp = jaw_from_needle(
            radius_m,
            self.angle_from_tail_rad.to_degrees(),
            self.depth_m,
            self.axis_sign,
        );
        if self.half_turn {
            let turn = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), std::f64::consts::PI);
            Isometry3::from_parts(Translation3::identity(), turn) * grasp
        } else {
            grasp
        }
    }
}

/// The suturing skills' parameters.
#[derive(Debug, Clone, PartialEq)]
pub struct SutureParams {
    /// `[throws] count`: how many throws the wound takes.
    pub throw_count: usize,
    pub arms: Vec<SutureArm>,
    pub needles: Vec<SutureNeedle>,
    pub surface_height_m: f64,
    pub clearance_height_m: f64,
    /// The endoscope's left eye (`[camera] position_m`), from which perception places what it sees.
    pub eye_world: Point3<f64>,
}

impl SutureParams {
    /// The parameters of an MTS scene (`None` for a scene without throws or needles). `layout` gives
    /// the arms' placement, which the scene file fixes (no random draw moves an arm).
    pub fn from_scene(scene: &SceneConfig, layout: &Layout) -> Result<Option<Self>, NotAnArm> {
        let Some(throws) = &scene.throws else {
            return Ok(None);
        };
        if scene.needles.is_empty() {
            return Ok(None);
        }
        let arms = layout
            .arms
            .iter()
            .map(|a| {
                Ok(SutureArm {
                    arm: a.name.parse().map_err(|reason| NotAnArm {
                        field: None,
                        reason,
                    })?,
                    world_from_rcm: a.world_from_rcm,
                    arm_file: a.arm_file.clone(),
                    world_from_home: a.world_from_home,
                })
            })
            .collect::<Result<Vec<_>, NotAnArm>>()?;
        let needles = scene
            .needles
            .iter()
            .enumerate()
            .map(|(k, n)| {
                Ok(SutureNeedle {
                    held_by: n.held_by.parse().map_err(|reason| NotAnArm {
                        field: Some(format!("needles[{k}].held_by")),
                        reason,
                    })?,
                    radius_m: n.radius_m,
                    grasp: NeedleGrasp {
                        angle_from_tail_rad: n.grasp_angle_deg.to_radians(),
                        depth_m: n.grasp_depth_m,
                        axis_sign: n.axis_sign,
                        half_turn: false,
                    },
                })
            })
            .collect::<Result<Vec<_>, NotAnArm>>()?;
        Ok(Some(Self {
            throw_count: throws.count,
            arms,
            needles,
            surface_height_m: scene.tissue.surface_height_m,
            clearance_height_m: scene.reach.clearance_height_m,
            eye_world: Point3::from(scene.camera.position_m),
        }))
    }
}
