//! One trial's layout of a scene: where the arms, tissue, pieces, bowl, throws, needles and camera are,
//! drawn deterministically from a seed (rand_chacha): random piece positions, random tissue rotation.

use std::path::PathBuf;

use nalgebra::{Isometry3, Matrix3, Point3, Rotation3, Translation3, UnitQuaternion, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::scene::{NeedleConfig, ReachConfig, SceneConfig, SuturingConfig, Task};
use super::throw::Throw;
use crate::files::FileError;

/// Attempts at placing one piece before the layout gives up (the load-time density check makes this
/// practically unreachable).
const MAX_PLACEMENT_ATTEMPTS: usize = 100_000;

/// A PSM and where its RCM is.
#[derive(Debug, Clone, PartialEq)]
pub struct ArmPlacement {
    pub name: String,
    pub arm_file: PathBuf,
    pub world_from_rcm: Isometry3<f64>,
    /// The scene's home of the tool tip (tool pointing down), if it gives one.
    pub world_from_home: Option<Isometry3<f64>>,
}

/// A tissue surface: a box whose top face (z = 0 of `world_from_surface`, z up) is the surface.
#[derive(Debug, Clone, PartialEq)]
pub struct Surface {
    pub name: String,
    pub world_from_surface: Isometry3<f64>,
    pub extent_m: [f64; 2],
    pub thickness_m: f64,
    pub color_rgb: [u8; 3],
}

/// A piece of damaged tissue, a box lying on the surface.
#[derive(Debug, Clone, PartialEq)]
pub struct Piece {
    pub id: usize,
    pub color: String,
    pub rgb: [u8; 3],
    pub size_m: Vector3<f64>,
    /// Pose of the box's centre.
    pub world_from_piece: Isometry3<f64>,
}

impl Piece {
    pub fn position(&self) -> Point3<f64> {
        Point3::from(self.world_from_piece.translation.vector)
    }
}

/// The open-top bowl; `position` is the centre of its bottom, on the surface.
#[derive(Debug, Clone, PartialEq)]
pub struct Bowl {
    pub position: Point3<f64>,
    pub bottom_radius_m: f64,
    pub top_radius_m: f64,
    pub height_m: f64,
    pub color_rgb: [u8; 3],
}

/// The straight wound, a line on the surface from `start` to `end`.
#[derive(Debug, Clone, PartialEq)]
pub struct Wound {
    pub start: Point3<f64>,
    pub end: Point3<f64>,
    pub width_m: f64,
    pub color_rgb: [u8; 3],
}

/// A needle at the start of a trial.
#[derive(Debug, Clone, PartialEq)]
pub struct NeedleLayout {
    pub id: usize,
    pub radius_m: f64,
    pub wire_radius_m: f64,
    pub color_rgb: [u8; 3],
    /// Needle frame: see [`crate::world::ThrowArc`] (tail at angle 0 on +x, tip at π).
    pub world_from_needle: Isometry3<f64>,
    /// The arm holding it at the start, and how its jaws hold it.
    pub held_by: String,
    pub jaw_from_needle: Isometry3<f64>,
}

impl NeedleLayout {
    /// Where the holding arm's tool tip (the dVRK's tool-tip frame, on the jaw pivot) starts.
    pub fn world_from_jaw(&self) -> Isometry3<f64> {
        self.world_from_needle * self.jaw_from_needle.inverse()
    }

    pub fn tip(&self) -> Point3<f64> {
        self.world_from_needle * Point3::new(-self.radius_m, 0.0, 0.0)
    }

    pub fn tail(&self) -> Point3<f64> {
        self.world_from_needle * Point3::new(self.radius_m, 0.0, 0.0)
    }
}

/// Everything a trial starts from.
#[derive(Debug, Clone, PartialEq)]
pub struct Layout {
    pub scene: String,
    pub task: Task,
    pub seed: u64,
    /// Sorted by name.
    pub arms: Vec<ArmPlacement>,
    pub surfaces: Vec<Surface>,
    /// How far this layout turned the tissue about the vertical (rad).
    pub tissue_rotation_rad: f64,
    pub pieces: Vec<Piece>,
    pub bowl: Option<Bowl>,
    pub wound: Option<Wound>,
    pub throws: Vec<Throw>,
    pub throw_mark_radius_m: f64,
    pub throw_mark_rgb: [u8; 3],
    pub needles: Vec<NeedleLayout>,
    pub suturing: Option<SuturingConfig>,
    /// Left eye, OpenCV convention (z forward, x right, y down in the image).
    pub world_from_camera: Isometry3<f64>,
    pub reach: ReachConfig,
    pub timeout_s: f64,
}

fn rotation_from_columns(x: Vector3<f64>, y: Vector3<f64>, z: Vector3<f64>) -> UnitQuaternion<f64> {
    let m = Matrix3::from_columns(&[x, y, z]);
    UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(m))
}

/// How jaws hold a needle: the grasp point `grasp_angle_deg` from the tail sits `grasp_depth_m` along the
/// jaw z; the needle's tangent there (towards the tip) is the jaw −x (the jaw pivot axis, across the
/// jaws); the needle's axis is `axis_sign` × jaw z. (Tangent along −x rather than +x puts the tool roll
/// of a throw's start near 0 for both arms, leaving the roll range for the insertion; see
/// tests/scene_needle_reach.rs.)
pub fn jaw_from_needle(
    radius_m: f64,
    grasp_angle_deg: f64,
    grasp_depth_m: f64,
    axis_sign: f64,
) -> Isometry3<f64> {
    let s = grasp_angle_deg.to_radians();
    let tangent = -Vector3::x();
    let axis = Vector3::z() * axis_sign;
    let radial = tangent.cross(&axis);
    let x = radial * s.cos() - tangent * s.sin();
    let y = radial * s.sin() + tangent * s.cos();
    let translation = Vector3::z() * grasp_depth_m - radial * radius_m;
    Isometry3::from_parts(
        Translation3::from(translation),
        rotation_from_columns(x, y, axis),
    )
}

fn needle_layout(id: usize, n: &NeedleConfig) -> NeedleLayout {
    let z = Vector3::from(n.axis).normalize();
    let tail = Vector3::from(n.tail_direction);
    let x = (tail - z * z.dot(&tail)).normalize();
    let y = z.cross(&x);
    NeedleLayout {
        id,
        radius_m: n.radius_m,
        wire_radius_m: n.wire_radius_m,
        color_rgb: n.color_rgb,
        world_from_needle: Isometry3::from_parts(
            Translation3::from(Vector3::from(n.centre_m)),
            rotation_from_columns(x, y, z),
        ),
        held_by: n.held_by.clone(),
        jaw_from_needle: jaw_from_needle(
            n.radius_m,
            n.grasp_angle_deg,
            n.grasp_depth_m,
            n.axis_sign,
        ),
    }
}

fn camera_pose(c: &super::scene::CameraConfig) -> Isometry3<f64> {
    let position = Vector3::from(c.position_m);
    let z = (Vector3::from(c.look_at_m) - position).normalize();
    let up = Vector3::from(c.image_up);
    let y = -(up - z * z.dot(&up)).normalize();
    let x = y.cross(&z);
    Isometry3::from_parts(Translation3::from(position), rotation_from_columns(x, y, z))
}

impl SceneConfig {
    /// The layout of trial `seed`. Random draws, in order: the tissue rotation, then each piece's
    /// position (rejection sampling for the minimum spacing) and yaw.
    pub fn layout(&self, seed: u64) -> Result<Layout, FileError> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let t = &self.tissue;
        // `+ 0.0` turns the -0.0 of a zero range into 0.0.
        let rotation_rad = rng.gen_range(-1.0..=1.0) * t.random_rotation_deg.to_radians() + 0.0;
        let world_from_tissue = Isometry3::from_parts(
            Translation3::new(t.centre_m[0], t.centre_m[1], t.surface_height_m),
            UnitQuaternion::from_axis_angle(&Vector3::z_axis(), rotation_rad),
        );
        let on_tissue = |x: f64, y: f64| world_from_tissue * Point3::new(x, y, 0.0);

        let arms = self.arm_placements();
        let surfaces = vec![Surface {
            name: "tissue".into(),
            world_from_surface: world_from_tissue,
            extent_m: t.extent_m,
            thickness_m: t.thickness_m,
            color_rgb: t.color_rgb,
        }];

        let pieces = self.place_pieces(seed, &mut rng, rotation_rad, &world_from_tissue)?;

        let bowl = self.bowl.as_ref().map(|b| Bowl {
            position: Point3::new(b.position_m[0], b.position_m[1], t.surface_height_m),
            bottom_radius_m: b.bottom_radius_m,
            top_radius_m: b.top_radius_m,
            height_m: b.height_m,
            color_rgb: b.color_rgb,
        });
        let wound = self.wound.as_ref().map(|w| Wound {
            start: on_tissue(w.centre_m[0] - w.length_m / 2.0, w.centre_m[1]),
            end: on_tissue(w.centre_m[0] + w.length_m / 2.0, w.centre_m[1]),
            width_m: w.width_m,
            color_rgb: w.color_rgb,
        });
        let throws = self.throw_layout(&world_from_tissue);
        let needles = self
            .needles
            .iter()
            .enumerate()
            .map(|(i, n)| needle_layout(i, n))
            .collect();

        Ok(Layout {
            scene: self.scene.name.clone(),
            task: self.scene.task,
            seed,
            arms,
            surfaces,
            tissue_rotation_rad: rotation_rad,
            pieces,
            bowl,
            wound,
            throws,
            throw_mark_radius_m: self.throws.as_ref().map_or(0.0, |t| t.mark_radius_m),
            throw_mark_rgb: self.throws.as_ref().map_or([0, 0, 0], |t| t.mark_color_rgb),
            needles,
            suturing: self.suturing.clone(),
            world_from_camera: camera_pose(&self.camera),
            reach: self.reach.clone(),
            timeout_s: self.scene.timeout_s,
        })
    }

    /// Every arm's placement: RCM pose and arm file, and home pose if the scene gives one.
    fn arm_placements(&self) -> Vec<ArmPlacement> {
        self.arms
            .iter()
            .map(|(name, a)| {
                let [r, p, y] = a.rcm_rpy_deg.map(f64::to_radians);
                ArmPlacement {
                    name: name.clone(),
                    arm_file: self.arm_file(a),
                    world_from_rcm: Isometry3::from_parts(
                        Translation3::from(Vector3::from(a.rcm_position_m)),
                        UnitQuaternion::from_euler_angles(r, p, y),
                    ),
                    world_from_home: a.home_tip_m.map(|t| {
                        Isometry3::from_parts(
                            Translation3::from(Vector3::from(t)),
                            crate::kinematics::tool_down_rotation(),
                        )
                    }),
                }
            })
            .collect()
    }

    /// The pieces, drawn from `rng` in order (position by rejection sampling for the minimum
    /// spacing, then yaw about the tissue's `rotation_rad`).
    fn place_pieces(
        &self,
        seed: u64,
        rng: &mut ChaCha8Rng,
        rotation_rad: f64,
        world_from_tissue: &Isometry3<f64>,
    ) -> Result<Vec<Piece>, FileError> {
        let on_tissue = |x: f64, y: f64| world_from_tissue * Point3::new(x, y, 0.0);
        let mut pieces: Vec<Piece> = Vec::new();
        if let Some(p) = &self.pieces {
            let [cx, cy] = p.area_centre_m;
            let [hx, hy] = p.area_half_extent_m;
            for id in 0..p.count {
                let mut placed = None;
                for _ in 0..MAX_PLACEMENT_ATTEMPTS {
                    let x = cx + rng.gen_range(-1.0..=1.0) * hx;
                    let y = cy + rng.gen_range(-1.0..=1.0) * hy;
                    let centre = on_tissue(x, y) + Vector3::z() * (p.size_m[2] / 2.0);
                    let clear = pieces
                        .iter()
                        .all(|o| (o.position() - centre).xy().norm() >= p.min_spacing_m);
                    if clear {
                        placed = Some(centre);
                        break;
                    }
                }
                let Some(centre) = placed else {
                    return Err(self.invalid(
                        "pieces.count",
                        p.count,
                        format!("seed {seed}: no room for piece {id} at pieces.min_spacing_m"),
                    ));
                };
                let yaw = rotation_rad + rng.gen_range(0.0..std::f64::consts::FRAC_PI_2);
                let color = &p.colors[id % p.colors.len()];
                pieces.push(Piece {
                    id,
                    color: color.name.clone(),
                    rgb: color.rgb,
                    size_m: Vector3::from(p.size_m),
                    world_from_piece: Isometry3::from_parts(
                        Translation3::from(centre.coords),
                        UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw),
                    ),
                });
            }
        }
        Ok(pieces)
    }

    /// The throws, evenly spaced along the wound, entry and exit a bite apart across it.
    fn throw_layout(&self, world_from_tissue: &Isometry3<f64>) -> Vec<Throw> {
        let on_tissue = |x: f64, y: f64| world_from_tissue * Point3::new(x, y, 0.0);
        let mut throws = Vec::new();
        if let (Some(th), Some(w)) = (&self.throws, &self.wound) {
            let middle = (th.count as f64 - 1.0) / 2.0;
            for k in 0..th.count {
                let x = w.centre_m[0] + th.first_at_x_sign * th.spacing_m * (middle - k as f64);
                throws.push(Throw {
                    id: k + 1,
                    entry: on_tissue(x, w.centre_m[1] - th.bite_m / 2.0),
                    exit: on_tissue(x, w.centre_m[1] + th.bite_m / 2.0),
                });
            }
        }
        throws
    }
}

impl Layout {
    /// The placement of the arm called `name`.
    pub fn arm(&self, name: &str) -> Option<&ArmPlacement> {
        self.arms.iter().find(|a| a.name == name)
    }
}
