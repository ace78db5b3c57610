//! One throw of a multi-throw suture: entry and exit points on the tissue, and the circle of needle
//! radius through both in their vertical plane, along which a semicircular needle passes (pure geometry).

use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};

/// Entry and exit points of one throw, world frame (m). `id` counts from 1 along the wound.
#[derive(Debug, Clone, PartialEq)]
pub struct Throw {
    pub id: usize,
    pub entry: Point3<f64>,
    pub exit: Point3<f64>,
}

/// Why no needle circle fits a throw.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ThrowError {
    #[error("throw {id}: entry and exit are {distance_m:.4} m apart; a needle of radius {radius_m} m needs more than 0 and less than its diameter")]
    BiteDoesNotFit {
        id: usize,
        distance_m: f64,
        radius_m: f64,
    },
    #[error("throw {id}: entry and exit are one above the other; no vertical plane holds a throw")]
    Vertical { id: usize },
}

/// The circle a needle of a given radius follows through one throw.
///
/// Circle frame: origin at the centre, x along the chord entry → exit, y up (in the vertical plane),
/// z the circle's normal. The centre lies *above* the chord, so the arc below the surface is the short
/// one (less than a half circle): the only one a semicircular needle can span from entry to exit.
///
/// Needle frame (also [`crate::world::Shape::Arc`]): the needle lies on its circle in its xy plane from
/// the tail (angle 0, on +x) counter-clockwise to the tip (angle π). On the throw, *progress* p is how far
/// (rad) the tip has travelled from the entry point: 0 tip at entry, [`ThrowArc::tip_out_rad`] tip at
/// exit, [`ThrowArc::drawn_out_rad`] tail past the exit (the needle is out of the tissue).
#[derive(Debug, Clone, PartialEq)]
pub struct ThrowArc {
    pub world_from_circle: Isometry3<f64>,
    pub radius_m: f64,
    /// Angle of the entry and exit points in the circle frame (rad); entry < exit.
    pub entry_angle_rad: f64,
    pub exit_angle_rad: f64,
}

impl Throw {
    /// The circle of radius `radius_m` through entry and exit, in their vertical plane.
    pub fn arc(&self, radius_m: f64) -> Result<ThrowArc, ThrowError> {
        let chord = self.exit - self.entry;
        let d = chord.norm();
        if !(d > 0.0 && d < 2.0 * radius_m) {
            return Err(ThrowError::BiteDoesNotFit {
                id: self.id,
                distance_m: d,
                radius_m,
            });
        }
        let u = chord / d;
        let normal = u.cross(&Vector3::z());
        if normal.norm() < 1e-9 {
            return Err(ThrowError::Vertical { id: self.id });
        }
        let z = normal.normalize();
        let y = z.cross(&u);
        let half = d / 2.0;
        let h = (radius_m * radius_m - half * half).sqrt();
        let centre = self.entry + u * half + y * h;
        let rotation = UnitQuaternion::from_basis_unchecked(&[u, y, z]);
        Ok(ThrowArc {
            world_from_circle: Isometry3::from_parts(Translation3::from(centre.coords), rotation),
            radius_m,
            entry_angle_rad: (-h).atan2(-half),
            exit_angle_rad: (-h).atan2(half),
        })
    }
}

impl ThrowArc {
    /// Angle the tissue spans on the circle: progress at which the tip reaches the exit.
    pub fn tip_out_rad(&self) -> f64 {
        self.exit_angle_rad - self.entry_angle_rad
    }

    /// Progress at which the tail leaves the exit: the throw is drawn fully out.
    pub fn drawn_out_rad(&self) -> f64 {
        std::f64::consts::PI + self.tip_out_rad()
    }

    /// The needle's pose with its tip `progress_rad` past the entry, on this circle.
    pub fn needle_pose(&self, progress_rad: f64) -> Isometry3<f64> {
        let tail_angle = self.entry_angle_rad + progress_rad - std::f64::consts::PI;
        self.world_from_circle * UnitQuaternion::from_axis_angle(&Vector3::z_axis(), tail_angle)
    }

    /// A point of the circle at `angle_rad` (circle frame), in the world.
    pub fn point(&self, angle_rad: f64) -> Point3<f64> {
        self.world_from_circle
            * Point3::new(
                self.radius_m * angle_rad.cos(),
                self.radius_m * angle_rad.sin(),
                0.0,
            )
    }

    /// Whether a circle angle lies inside the tissue (between entry and exit, below the surface).
    pub fn is_inside_tissue(&self, angle_rad: f64) -> bool {
        let a = wrap_near(
            angle_rad,
            0.5 * (self.entry_angle_rad + self.exit_angle_rad),
        );
        a > self.entry_angle_rad && a < self.exit_angle_rad
    }

    /// Projects a needle pose onto this circle: the progress nearest `near_rad`, and how far the
    /// needle's tip and tail are from where they would be on the circle at that progress (m).
    pub fn project(&self, world_from_needle: &Isometry3<f64>, near_rad: f64) -> (f64, f64) {
        let circle_from_needle = self.world_from_circle.inverse() * world_from_needle;
        let x = circle_from_needle.rotation * Vector3::x();
        let tail_angle = x.y.atan2(x.x);
        let progress = wrap_near(
            tail_angle - self.entry_angle_rad + std::f64::consts::PI,
            near_rad,
        );
        let on_circle = self.needle_pose(progress);
        let off = [0.0, std::f64::consts::PI]
            .iter()
            .map(|s| {
                let local = Point3::new(self.radius_m * s.cos(), self.radius_m * s.sin(), 0.0);
                (world_from_needle * local - on_circle * local).norm()
            })
            .fold(0.0, f64::max);
        (progress, off)
    }
}

/// `angle` shifted by whole turns to lie within half a turn of `near`.
pub fn wrap_near(angle: f64, near: f64) -> f64 {
    let tau = std::f64::consts::TAU;
    angle - tau * ((angle - near) / tau).round()
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    fn throw() -> Throw {
        Throw {
            id: 1,
            entry: Point3::new(0.01, -0.007, 0.0),
            exit: Point3::new(0.01, 0.007, 0.0),
        }
    }

    #[test]
    fn circle_passes_through_entry_and_exit_and_dips_below() {
        let arc = throw().arc(0.01018).unwrap();
        let t = throw();
        assert!((arc.point(arc.entry_angle_rad) - t.entry).norm() < 1e-12);
        assert!((arc.point(arc.exit_angle_rad) - t.exit).norm() < 1e-12);
        let bottom = arc.point(0.5 * (arc.entry_angle_rad + arc.exit_angle_rad));
        assert!(bottom.z < -0.002, "deepest point {bottom:?}");
        assert!(arc.tip_out_rad() > 0.0 && arc.tip_out_rad() < PI);
    }

    #[test]
    fn needle_tip_follows_progress() {
        let arc = throw().arc(0.01018).unwrap();
        let tip = |p: f64| arc.needle_pose(p) * Point3::new(-0.01018, 0.0, 0.0);
        assert!((tip(0.0) - throw().entry).norm() < 1e-12);
        assert!((tip(arc.tip_out_rad()) - throw().exit).norm() < 1e-12);
        let tail = arc.needle_pose(arc.drawn_out_rad()) * Point3::new(0.01018, 0.0, 0.0);
        assert!((tail - throw().exit).norm() < 1e-12);
    }

    #[test]
    fn projection_recovers_progress_and_measures_offset() {
        let arc = throw().arc(0.01018).unwrap();
        let (p, off) = arc.project(&arc.needle_pose(0.7), 0.5);
        assert!((p - 0.7).abs() < 1e-12 && off < 1e-12);
        let shifted = Translation3::new(0.0, 0.0, 0.002) * arc.needle_pose(0.7);
        let (_, off) = arc.project(&shifted, 0.7);
        assert!((off - 0.002).abs() < 1e-9, "offset {off}");
    }

    #[test]
    fn a_bite_wider_than_the_needle_is_refused() {
        assert!(matches!(
            throw().arc(0.006),
            Err(ThrowError::BiteDoesNotFit { .. })
        ));
    }
}
