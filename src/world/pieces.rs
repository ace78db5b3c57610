//! The debridement world's dynamic part: tissue pieces as Bullet rigid bodies, grasped when jaws close
//! on them, carried kinematically, dropped, and counted as removed once at rest inside the bowl.

use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};

use super::bullet::{BodyId, BulletError, ConvexShape, DynamicsWorld, Material};
use super::geometry::{contact_jaw_rad, JAW_HALF_WIDTH_M, JAW_LENGTH_M};
use super::layout::{Bowl, Piece};
use super::visual::{Shape, VisualShape};

/// Soft-tissue density ≈ 1060 kg/m³ (IT'IS tissue database, muscle); sets a piece's mass from its size.
pub const TISSUE_DENSITY_KG_M3: f64 = 1060.0;
/// Tissue on tissue: no bounce, high friction. Chosen (no source measures cut tissue pieces).
pub const TISSUE_MATERIAL: Material = Material {
    friction: 0.8,
    restitution: 0.0,
};
/// The bowl: a smooth plastic cup. Chosen.
pub const BOWL_MATERIAL: Material = Material {
    friction: 0.5,
    restitution: 0.0,
};
/// The bowl's wall and bottom thickness (m). Chosen: 1 mm, a thin cup.
pub const BOWL_WALL_M: f64 = 0.001;
/// Wall segments of the bowl's collision compound (a 24-gon, within 1 % of the circle's radius).
pub const BOWL_SEGMENTS: usize = 24;
/// A piece is at rest when, over [`REST_TICKS`] consecutive physics ticks, no point of it moved faster
/// than this on average (its centre's displacement plus its turn times its half-diagonal, over the
/// window)... Chosen: 5 mm/s, well below a dropped piece's ~1 m/s. The displacement over the window,
/// not the instantaneous velocity: a piece lying on another piece gets single-tick spins from the
/// contact solver of up to ~3 rad/s (15 mm/s at its corners) that move no point of it more than a few
/// micrometres, and under an instantaneous bound such a piece never had 100 quiet ticks in a row.
pub const REST_SPEED_M_S: f64 = 0.005;
/// ...over this many consecutive physics ticks (0.1 s at 1 kHz).
pub const REST_TICKS: u32 = 100;
/// Jaws holding a piece let go once opened this far beyond the angle at which they grip it (rad).
pub const RELEASE_MARGIN_RAD: f64 = 0.05;

/// Where a piece is, as the ground truth tells it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case", tag = "state", content = "arm")]
pub enum PieceState {
    /// Lying, sliding or falling under Bullet dynamics.
    Free,
    /// Held between the jaws of arm `index` (order of the layout's arms).
    Grasped(usize),
    /// Came to rest inside the bowl: removed, for as long as it stays inside (still under dynamics).
    InBowl,
}

/// Ground truth of one piece.
#[derive(Debug, Clone, PartialEq)]
pub struct PieceTruth {
    pub id: usize,
    pub color: String,
    pub world_from_piece: Isometry3<f64>,
    pub state: PieceState,
}

#[derive(Debug)]
struct PieceBody {
    layout: Piece,
    body: BodyId,
    state: PieceState,
    world_from_piece: Isometry3<f64>,
    tip_from_piece: Isometry3<f64>,
    grip_jaw_rad: f64,
    /// Whether it has lain still long enough to count as at rest.
    rest: RestWindow,
}

/// The rest rule of one piece ([`REST_SPEED_M_S`] over [`REST_TICKS`]): fed the piece's pose after
/// every dynamics tick, it says when no point of the piece has moved, since the window began, more
/// than the rest speed allows over a window. Displacement from the window's start, not speed from
/// tick to tick: the contact solver's single-tick spins of a piece lying on another (up to ~3 rad/s,
/// a few micrometres of motion) must not keep a piece that goes nowhere from ever resting.
#[derive(Debug, Clone, PartialEq)]
pub struct RestWindow {
    /// Ticks since `since` during which the piece stayed within the bound of it.
    still_ticks: u32,
    /// Where the piece was when the current window began.
    since: Isometry3<f64>,
}

impl RestWindow {
    /// A window not yet begun (the next pose observed begins it).
    pub fn new(at: Isometry3<f64>) -> Self {
        Self {
            still_ticks: 0,
            since: at,
        }
    }

    /// Forget the window (the piece was let go, or knocked out of the bowl).
    pub fn restart(&mut self) {
        self.still_ticks = 0;
    }

    /// The piece's pose after a tick (`half_diagonal_m`: half its box's diagonal, how far its
    /// corners are from its centre). True once it has stayed within the bound for [`REST_TICKS`].
    pub fn observe(&mut self, pose: &Isometry3<f64>, half_diagonal_m: f64) -> bool {
        if self.still_ticks == 0 {
            self.since = *pose;
        }
        let since = &self.since;
        let moved_m = (pose.translation.vector - since.translation.vector).norm()
            + (since.rotation.inverse() * pose.rotation).angle() * half_diagonal_m;
        let window_m = REST_SPEED_M_S * f64::from(REST_TICKS) * super::sim::PHYSICS_DT_S;
        if moved_m <= window_m {
            self.still_ticks += 1;
        } else {
            self.since = *pose;
            self.still_ticks = 0;
        }
        self.still_ticks >= REST_TICKS
    }
}

/// All pieces and the bowl.
#[derive(Debug)]
pub struct Pieces {
    pieces: Vec<PieceBody>,
    bowl: Option<Bowl>,
}

/// Half-width of a box (half extents `h`, posed by `rotation`) along the unit direction `dir`.
fn support(h: &Vector3<f64>, rotation: &UnitQuaternion<f64>, dir: &Vector3<f64>) -> f64 {
    let local = rotation.inverse_transform_vector(dir);
    local.x.abs() * h.x + local.y.abs() * h.y + local.z.abs() * h.z
}

/// The bowl as convex parts in its own frame (origin: centre of its bottom, z up).
pub fn bowl_parts(bowl: &Bowl) -> Vec<(ConvexShape, Isometry3<f64>)> {
    let t = BOWL_WALL_M;
    let mut parts = vec![(
        ConvexShape::Cylinder {
            radius_m: bowl.bottom_radius_m + t,
            half_height_m: t / 2.0,
        },
        Isometry3::translation(0.0, 0.0, -t / 2.0),
    )];
    let (r0, r1, h) = (bowl.bottom_radius_m, bowl.top_radius_m, bowl.height_m);
    let slant = ((r1 - r0).powi(2) + h * h).sqrt();
    let tilt = (r1 - r0).atan2(h);
    let r_mid = (r0 + r1) / 2.0 + t / 2.0;
    // Segments overlap a little so that no gap opens between them.
    let half_width = (std::f64::consts::PI * r_mid / BOWL_SEGMENTS as f64) * 1.1;
    for k in 0..BOWL_SEGMENTS {
        let yaw = std::f64::consts::TAU * k as f64 / BOWL_SEGMENTS as f64;
        let pose = Isometry3::from_parts(
            Translation3::new(r_mid * yaw.cos(), r_mid * yaw.sin(), h / 2.0),
            UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw)
                * UnitQuaternion::from_axis_angle(&Vector3::y_axis(), tilt),
        );
        parts.push((
            ConvexShape::Box {
                half_extents_m: Vector3::new(t / 2.0, half_width, slant / 2.0),
            },
            pose,
        ));
    }
    parts
}

impl Pieces {
    /// Adds the pieces (dynamic) and the bowl (static compound) to `world`.
    pub fn new(
        world: &mut DynamicsWorld,
        pieces: &[Piece],
        bowl: Option<&Bowl>,
    ) -> Result<Self, BulletError> {
        if let Some(b) = bowl {
            let at = Isometry3::translation(b.position.x, b.position.y, b.position.z);
            world.add_static_compound(&bowl_parts(b), &at, BOWL_MATERIAL)?;
        }
        let mut out = Vec::with_capacity(pieces.len());
        for p in pieces {
            let shape = ConvexShape::Box {
                half_extents_m: p.size_m / 2.0,
            };
            let mass_kg = p.size_m.x * p.size_m.y * p.size_m.z * TISSUE_DENSITY_KG_M3;
            let body = world.add_dynamic(&shape, &p.world_from_piece, mass_kg, TISSUE_MATERIAL)?;
            out.push(PieceBody {
                layout: p.clone(),
                body,
                state: PieceState::Free,
                world_from_piece: p.world_from_piece,
                tip_from_piece: Isometry3::identity(),
                grip_jaw_rad: 0.0,
                rest: RestWindow::new(p.world_from_piece),
            });
        }
        Ok(Self {
            pieces: out,
            bowl: bowl.cloned(),
        })
    }

    /// The piece held by arm `arm`, if any.
    pub fn held_by(&self, arm: usize) -> Option<usize> {
        self.pieces
            .iter()
            .position(|p| p.state == PieceState::Grasped(arm))
    }

    /// One physics tick of arm `arm`'s jaws: carry, release or grasp. Returns the jaw angle below which
    /// a held piece stops the jaws (`None`: nothing held).
    pub fn update_jaws(
        &mut self,
        world: &mut DynamicsWorld,
        arm: usize,
        world_from_tip: &Isometry3<f64>,
        jaw_before_rad: f64,
        jaw_now_rad: f64,
    ) -> Result<Option<f64>, BulletError> {
        if let Some(i) = self.held_by(arm) {
            let p = &mut self.pieces[i];
            if jaw_now_rad > p.grip_jaw_rad + RELEASE_MARGIN_RAD {
                world.set_kinematic(p.body, false)?;
                p.state = PieceState::Free;
                p.rest.restart();
                return Ok(None);
            }
            p.world_from_piece = world_from_tip * p.tip_from_piece;
            world.set_pose(p.body, &p.world_from_piece)?;
            return Ok(Some(p.grip_jaw_rad));
        }
        if jaw_now_rad >= jaw_before_rad {
            return Ok(None);
        }
        let x = world_from_tip.rotation * Vector3::x();
        let y = world_from_tip.rotation * Vector3::y();
        for p in self
            .pieces
            .iter_mut()
            .filter(|p| p.state == PieceState::Free)
        {
            let h = p.layout.size_m / 2.0;
            let c = world_from_tip
                .inverse_transform_point(&Point3::from(p.world_from_piece.translation.vector));
            let rot = &p.world_from_piece.rotation;
            let half_across = support(&h, rot, &y);
            let half_along_axis = support(&h, rot, &x);
            // Between the jaws: centre within their length, overlapping their width, straddling
            // their mid-plane.
            let between = c.z > 0.0
                && c.z <= JAW_LENGTH_M
                && c.x.abs() <= JAW_HALF_WIDTH_M + half_along_axis
                && c.y.abs() < half_across;
            if !between {
                continue;
            }
            // The jaws were open wider than the piece before this tick and have now closed onto it.
            // (A tick moves the jaw by up to ~0.02 rad, so the test must be a crossing of the grip
            // angle: testing the first jaw's touch angle before and the grip after missed grasps
            // whenever a tick's jaw step fell between the two.)
            let grip = contact_jaw_rad(half_across, c.z);
            if jaw_before_rad > grip && jaw_now_rad <= grip {
                // The closing jaws centre the piece between them.
                let mut tip_from_piece = world_from_tip.inverse() * p.world_from_piece;
                tip_from_piece.translation.vector.y = 0.0;
                p.tip_from_piece = tip_from_piece;
                p.grip_jaw_rad = grip;
                p.state = PieceState::Grasped(arm);
                p.world_from_piece = world_from_tip * tip_from_piece;
                world.set_kinematic(p.body, true)?;
                world.set_pose(p.body, &p.world_from_piece)?;
                return Ok(Some(grip));
            }
        }
        Ok(None)
    }

    /// After a dynamics step: read back free pieces, and mark those at rest inside the bowl.
    pub fn after_step(&mut self, world: &DynamicsWorld) -> Result<(), BulletError> {
        for p in &mut self.pieces {
            if matches!(p.state, PieceState::Grasped(_)) {
                continue;
            }
            let s = world.body_state(p.body)?;
            p.world_from_piece = s.world_from_body;
            let here = Point3::from(p.world_from_piece.translation.vector);
            if p.state == PieceState::InBowl {
                // Knocked out of the cup (by a piece falling onto it): no longer removed.
                if self.bowl.as_ref().is_some_and(|b| !inside_bowl(b, &here)) {
                    p.state = PieceState::Free;
                    p.rest.restart();
                }
                continue;
            }
            let half_diagonal_m = p.layout.size_m.norm() / 2.0;
            if p.rest.observe(&p.world_from_piece, half_diagonal_m) {
                if let Some(b) = &self.bowl {
                    if inside_bowl(b, &here) {
                        p.state = PieceState::InBowl;
                    }
                }
            }
        }
        Ok(())
    }

    pub fn in_bowl(&self) -> usize {
        self.pieces
            .iter()
            .filter(|p| p.state == PieceState::InBowl)
            .count()
    }

    /// The pieces where they are now, as the camera sees them.
    pub fn visual_shapes(&self) -> Vec<VisualShape> {
        self.pieces
            .iter()
            .map(|p| VisualShape {
                name: format!("piece{}", p.layout.id),
                class: Some(format!("piece_{}", p.layout.color)),
                world_from_shape: p.world_from_piece,
                shape: Shape::Box {
                    half_extents_m: p.layout.size_m / 2.0,
                },
                color_rgb: p.layout.rgb,
            })
            .collect()
    }

    pub fn truth(&self) -> Vec<PieceTruth> {
        self.pieces
            .iter()
            .map(|p| PieceTruth {
                id: p.layout.id,
                color: p.layout.color.clone(),
                world_from_piece: p.world_from_piece,
                state: p.state,
            })
            .collect()
    }
}

/// Whether a point lies within the bowl's cup (above its bottom, below its rim, inside its wall).
pub fn inside_bowl(bowl: &Bowl, point: &Point3<f64>) -> bool {
    let local = point - bowl.position;
    let z = local.z;
    if z < 0.0 || z > bowl.height_m {
        return false;
    }
    let r = bowl.bottom_radius_m + (bowl.top_radius_m - bowl.bottom_radius_m) * z / bowl.height_m;
    local.xy().norm() < r
}

#[cfg(test)]
mod tests {
    use super::*;

    fn bowl() -> Bowl {
        Bowl {
            position: Point3::new(0.01, 0.02, 0.0),
            bottom_radius_m: 0.009,
            top_radius_m: 0.011,
            height_m: 0.012,
            color_rgb: [200, 30, 30],
        }
    }

    #[test]
    fn inside_means_within_the_cup_below_the_rim() {
        let b = bowl();
        assert!(inside_bowl(&b, &Point3::new(0.01, 0.02, 0.002)));
        // Near the rim the cup is wider than at the bottom.
        assert!(inside_bowl(&b, &Point3::new(0.0205, 0.02, 0.011)));
        assert!(!inside_bowl(&b, &Point3::new(0.0205, 0.02, 0.001)));
        assert!(!inside_bowl(&b, &Point3::new(0.01, 0.02, 0.013)));
        assert!(!inside_bowl(&b, &Point3::new(0.01, 0.02, -0.001)));
    }

    #[test]
    fn the_wall_segments_follow_the_cone_and_close_the_ring() {
        let b = bowl();
        let parts = bowl_parts(&b);
        assert_eq!(parts.len(), BOWL_SEGMENTS + 1);
        for (shape, pose) in &parts[1..] {
            let ConvexShape::Box { half_extents_m: h } = shape else {
                panic!("walls are boxes");
            };
            // The inner face runs from the bottom radius at z = 0 to the top radius at the rim.
            let low = pose * Point3::new(-h.x, 0.0, -h.z);
            let high = pose * Point3::new(-h.x, 0.0, h.z);
            assert!(
                (low.coords.xy().norm() - b.bottom_radius_m).abs() < 1e-4,
                "{low}"
            );
            assert!(
                (high.coords.xy().norm() - b.top_radius_m).abs() < 1e-4,
                "{high}"
            );
            assert!(low.z.abs() < 1e-4 && (high.z - b.height_m).abs() < 1e-4);
            // Neighbours overlap: a segment is wider than the arc it covers.
            let arc = std::f64::consts::TAU * b.top_radius_m / BOWL_SEGMENTS as f64;
            assert!(2.0 * h.y > arc);
        }
    }

    /// Half the diagonal of the debridement scene's pieces (5 × 5 × 3 mm, `models/scenes`).
    const HALF_DIAGONAL_M: f64 = 0.003_841;

    /// Ticks until `poses` first count as at rest (`None`: never).
    fn ticks_to_rest(poses: impl IntoIterator<Item = Isometry3<f64>>) -> Option<usize> {
        let mut rest = RestWindow::new(Isometry3::identity());
        poses
            .into_iter()
            .position(|pose| rest.observe(&pose, HALF_DIAGONAL_M))
            .map(|i| i + 1)
    }

    /// A piece lying on another in the bowl, as the contact solver shakes it (seed 195's eighth
    /// piece): every other tick a spin of 3 rad/s for one tick about a tilted axis, then back, its
    /// centre trembling by a micrometre.
    fn shaken(tick: usize) -> Isometry3<f64> {
        let axis = nalgebra::Unit::new_normalize(Vector3::new(0.3, -0.2, 1.0));
        let turn_rad = if tick % 2 == 1 { 3.0 * PHYSICS_DT } else { 0.0 };
        Isometry3::from_parts(
            Translation3::new(0.01, 0.02, 0.004 + 1e-6 * (tick % 3) as f64),
            UnitQuaternion::from_axis_angle(&axis, turn_rad),
        )
    }

    const PHYSICS_DT: f64 = super::super::sim::PHYSICS_DT_S;

    #[test]
    fn a_piece_the_contact_solver_shakes_in_place_comes_to_rest() {
        // Tick to tick its corners move faster than the rest speed: a rule of instantaneous speed
        // would never see 100 quiet ticks in a row (the cause of seed 195's 7 of 8).
        let corner_speed_m_s = 3.0 * HALF_DIAGONAL_M;
        assert!(corner_speed_m_s > 2.0 * REST_SPEED_M_S);
        assert_eq!(
            ticks_to_rest((0..1000).map(shaken)),
            Some(REST_TICKS as usize)
        );
    }

    #[test]
    fn a_piece_that_creeps_or_jumps_is_not_at_rest() {
        let sliding = |speed_m_s: f64| {
            move |tick: usize| {
                Isometry3::translation(speed_m_s * PHYSICS_DT * tick as f64, 0.0, 0.004)
            }
        };
        // Faster than the rest speed, however steadily: never.
        assert_eq!(
            ticks_to_rest((0..2000).map(sliding(1.2 * REST_SPEED_M_S))),
            None
        );
        // Slower: one window.
        assert_eq!(
            ticks_to_rest((0..2000).map(sliding(0.8 * REST_SPEED_M_S))),
            Some(REST_TICKS as usize)
        );
        // A 1 mm jump half-way through a window ends it; the next begins at the tick after.
        let jump = |tick: usize| {
            let x = if tick < 50 { 0.0 } else { 0.001 };
            Isometry3::translation(x, 0.0, 0.004)
        };
        assert_eq!(
            ticks_to_rest((0..1000).map(jump)),
            Some(51 + REST_TICKS as usize)
        );
        // Turning slowly but steadily (2 rad/s at the corners' 3.8 mm: 7.7 mm/s): never.
        let turning =
            |tick: usize| Isometry3::rotation(Vector3::z() * (2.0 * PHYSICS_DT * tick as f64));
        assert_eq!(ticks_to_rest((0..2000).map(turning)), None);
    }

    #[test]
    fn a_restarted_window_needs_a_whole_window_again() {
        let mut rest = RestWindow::new(Isometry3::identity());
        let still = Isometry3::translation(0.0, 0.0, 0.004);
        assert!((1..REST_TICKS).all(|_| !rest.observe(&still, HALF_DIAGONAL_M)));
        assert!(rest.observe(&still, HALF_DIAGONAL_M));
        rest.restart();
        assert!((1..REST_TICKS).all(|_| !rest.observe(&still, HALF_DIAGONAL_M)));
        assert!(rest.observe(&still, HALF_DIAGONAL_M));
    }

    #[test]
    fn support_of_a_turned_box() {
        let h = Vector3::new(0.0025, 0.0025, 0.0015);
        let turned =
            UnitQuaternion::from_axis_angle(&Vector3::z_axis(), std::f64::consts::FRAC_PI_4);
        let s = support(&h, &turned, &Vector3::x());
        assert!((s - 0.0025 * 2f64.sqrt()).abs() < 1e-12);
        assert!((support(&h, &UnitQuaternion::identity(), &Vector3::z()) - 0.0015).abs() < 1e-12);
    }
}
