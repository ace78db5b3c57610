//! The instrument's bodies — shaft, wrist clevis, two jaws of a Large Needle Driver — as convex shapes
//! of real size, posed from the PSM's KDL link frames and the jaw opening.

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};

use super::bullet::ConvexShape;
use super::visual::Shape;

/// Shaft radius of an 8 mm da Vinci instrument (issue 4: ≈ 4.2 mm).
pub const SHAFT_RADIUS_M: f64 = 0.0042;
/// Shaft length: the dVRK tool's DH `d` from the roll joint to the wrist (0.4162 m, PSM.json).
pub const SHAFT_LENGTH_M: f64 = 0.4162;
/// Wrist pitch → yaw distance: the tool's DH `a` (0.0091 m, LARGE_NEEDLE_DRIVER_400006.json).
pub const CLEVIS_LENGTH_M: f64 = 0.0091;
/// The clevis fits inside the 8 mm shaft outline.
pub const CLEVIS_RADIUS_M: f64 = 0.0035;
/// Jaw length beyond the tool-tip (jaw pivot) frame: ≈ 10 mm (models/SOURCES.md; SurRoL's 10.2 mm tip offset).
pub const JAW_LENGTH_M: f64 = 0.010;
/// Jaw width and thickness of a needle driver's jaw (measured off LND drawings, ≈ 3 × 1.2 mm).
pub const JAW_HALF_WIDTH_M: f64 = 0.0015;
pub const JAW_HALF_THICKNESS_M: f64 = 0.0006;

/// The four collision bodies of one instrument.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum InstrumentBody {
    Shaft,
    Clevis,
    JawLeft,
    JawRight,
}

impl InstrumentBody {
    pub const ALL: [InstrumentBody; 4] = [Self::Shaft, Self::Clevis, Self::JawLeft, Self::JawRight];

    pub fn name(self) -> &'static str {
        match self {
            Self::Shaft => "shaft",
            Self::Clevis => "clevis",
            Self::JawLeft => "jaw_left",
            Self::JawRight => "jaw_right",
        }
    }

    /// Its collision shape (in its own frame, axes of symmetry along z).
    pub fn collision_shape(self) -> ConvexShape {
        match self {
            Self::Shaft => ConvexShape::Cylinder {
                radius_m: SHAFT_RADIUS_M,
                half_height_m: SHAFT_LENGTH_M / 2.0,
            },
            Self::Clevis => ConvexShape::Cylinder {
                radius_m: CLEVIS_RADIUS_M,
                half_height_m: CLEVIS_LENGTH_M / 2.0,
            },
            Self::JawLeft | Self::JawRight => ConvexShape::Box {
                half_extents_m: jaw_half_extents(),
            },
        }
    }

    /// The same body for the renderer.
    pub fn visual_shape(self) -> Shape {
        match self {
            Self::Shaft => Shape::Cylinder {
                radius_m: SHAFT_RADIUS_M,
                half_height_m: SHAFT_LENGTH_M / 2.0,
            },
            Self::Clevis => Shape::Cylinder {
                radius_m: CLEVIS_RADIUS_M,
                half_height_m: CLEVIS_LENGTH_M / 2.0,
            },
            Self::JawLeft | Self::JawRight => Shape::Box {
                half_extents_m: jaw_half_extents(),
            },
        }
    }
}

fn jaw_half_extents() -> Vector3<f64> {
    Vector3::new(JAW_HALF_WIDTH_M, JAW_HALF_THICKNESS_M, JAW_LENGTH_M / 2.0)
}

/// Poses (in the frame `links` are expressed in) of the four bodies, in [`InstrumentBody::ALL`] order.
///
/// `links` is `Psm::link_frames`: DH frames 1–6, then the tool tip. Frame 3's z is the shaft axis and
/// its origin the shaft's back end (DH `d` of the roll joint before the wrist); frames 4/5 sit on the
/// wrist-pitch axis; frame 6 on the wrist-yaw axis, which is also the jaws' pivot; the tool tip's x is
/// the jaw axis and its z points along the closed jaws.
pub fn body_poses(links: &[Isometry3<f64>], jaw_rad: f64) -> [Isometry3<f64>; 4] {
    let frame3 = &links[2];
    let frame5 = &links[4];
    let frame6 = &links[5];
    let tip = &links[6];
    let shaft = frame3 * Translation3::new(0.0, 0.0, SHAFT_LENGTH_M / 2.0);
    // Frame 5's x runs from the pitch axis to the yaw axis: the clevis axis.
    let mid = (frame5.translation.vector + frame6.translation.vector) / 2.0;
    let x5 = frame5.rotation * Vector3::x();
    let clevis = Isometry3::from_parts(
        Translation3::from(mid),
        UnitQuaternion::rotation_between(&Vector3::z(), &x5).unwrap_or_else(|| {
            UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI)
        }),
    );
    [
        shaft,
        clevis,
        *tip * jaw_from_tip(jaw_rad, 1.0),
        *tip * jaw_from_tip(jaw_rad, -1.0),
    ]
}

/// One jaw in the tool-tip frame: turned by ±jaw/2 about x, its inner face through the pivot.
fn jaw_from_tip(jaw_rad: f64, side: f64) -> Isometry3<f64> {
    let turn = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), side * jaw_rad / 2.0);
    // Rx(+φ) takes z towards −y: the jaw turned by +φ lies on the −y side of the mid-plane.
    Isometry3::from_parts(Translation3::identity(), turn)
        * Translation3::new(0.0, -side * JAW_HALF_THICKNESS_M, JAW_LENGTH_M / 2.0)
}

/// Jaw opening at which the jaws touch something of half-width `half_width_m` (across the jaws) whose
/// centre lies on the mid-plane `depth_m` beyond the pivot.
pub fn contact_jaw_rad(half_width_m: f64, depth_m: f64) -> f64 {
    2.0 * half_width_m.atan2(depth_m.max(1e-6))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kinematics::Psm;

    fn psm() -> Psm {
        Psm::load(&crate::models::arm_file(
            &crate::models::models_dir(None),
            "PSM1",
        ))
        .unwrap()
    }

    #[test]
    fn bodies_line_up_along_the_tool_pointing_down() {
        let psm = psm();
        let q = [0.0, 0.0, 0.12, 0.0, 0.0, 0.0];
        let links = psm.link_frames(&q);
        let poses = body_poses(&links, 0.0);
        let tip = links[6].translation.vector;
        assert!(
            (tip - Vector3::new(0.0, 0.0, -0.1135)).norm() < 1e-4,
            "tip {tip}"
        );
        // Shaft axis vertical, its lower end at the wrist, 9.1 mm above the tip.
        let shaft_axis = poses[0].rotation * Vector3::z();
        assert!((shaft_axis - Vector3::new(0.0, 0.0, -1.0)).norm() < 1e-4);
        let shaft_end = poses[0] * nalgebra::Point3::new(0.0, 0.0, SHAFT_LENGTH_M / 2.0);
        assert!(
            (shaft_end.z - (tip.z + CLEVIS_LENGTH_M)).abs() < 1e-6,
            "{shaft_end}"
        );
        // Closed jaws reach 10 mm below the tip.
        for jaw in &poses[2..] {
            let end = jaw * nalgebra::Point3::new(0.0, 0.0, JAW_LENGTH_M / 2.0);
            assert!((end.z - (tip.z - JAW_LENGTH_M)).abs() < 1e-6, "{end}");
        }
    }

    #[test]
    fn open_jaws_spread_symmetrically() {
        let psm = psm();
        let links = psm.link_frames(&[0.0, 0.0, 0.12, 0.0, 0.0, 0.0]);
        let poses = body_poses(&links, 1.0);
        let tip = links[6];
        let axis = |p: &Isometry3<f64>| tip.inverse_transform_vector(&(p.rotation * Vector3::z()));
        let (l, r) = (axis(&poses[2]), axis(&poses[3]));
        assert!(
            l.y < 0.0 && r.y > 0.0 && (l.y + r.y).abs() < 1e-12,
            "{l} {r}"
        );
        assert!((l.angle(&r) - 1.0).abs() < 1e-9, "opening {}", l.angle(&r));
        assert!(
            l.x.abs() < 1e-12 && r.x.abs() < 1e-12,
            "jaws turn about the tip's x"
        );
    }

    #[test]
    fn contact_angle_grows_with_width() {
        assert!(contact_jaw_rad(0.002, 0.005) < contact_jaw_rad(0.003, 0.005));
        assert!((contact_jaw_rad(0.005, 0.005) - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
    }
}
