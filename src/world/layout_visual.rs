//! The static things of a layout as the camera sees them: tissue, wound, pieces at their layout poses,
//! bowl, throw marks and needles, as [`VisualShape`]s (the arms are the sim's to add).

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};

use super::layout::Layout;
use super::visual::{Shape, VisualShape};

/// Marks and the wound are drawn this far above the surface so they do not fight with it in a z-buffer.
const MARK_LIFT_M: f64 = 1e-4;
/// The wound is drawn this thick (m).
const WOUND_THICKNESS_M: f64 = 2e-4;

impl Layout {
    /// Tissue, wound, pieces, bowl, throw marks and needles at their layout poses, in that order.
    pub fn visual_shapes(&self) -> Vec<VisualShape> {
        let mut out = Vec::new();
        for s in &self.surfaces {
            out.push(VisualShape {
                name: s.name.clone(),
                class: None,
                world_from_shape: s.world_from_surface
                    * Translation3::new(0.0, 0.0, -s.thickness_m / 2.0),
                shape: Shape::Box {
                    half_extents_m: Vector3::new(
                        s.extent_m[0] / 2.0,
                        s.extent_m[1] / 2.0,
                        s.thickness_m / 2.0,
                    ),
                },
                color_rgb: s.color_rgb,
            });
        }
        if let Some(w) = &self.wound {
            let along = w.end - w.start;
            let yaw = along.y.atan2(along.x);
            let middle = nalgebra::center(&w.start, &w.end);
            out.push(VisualShape {
                name: "wound".into(),
                class: None,
                world_from_shape: Isometry3::from_parts(
                    Translation3::from(middle.coords + Vector3::z() * MARK_LIFT_M),
                    UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw),
                ),
                shape: Shape::Box {
                    half_extents_m: Vector3::new(
                        along.norm() / 2.0,
                        w.width_m / 2.0,
                        WOUND_THICKNESS_M / 2.0,
                    ),
                },
                color_rgb: w.color_rgb,
            });
        }
        for p in &self.pieces {
            out.push(VisualShape {
                name: format!("piece{}", p.id),
                class: Some(format!("piece_{}", p.color)),
                world_from_shape: p.world_from_piece,
                shape: Shape::Box {
                    half_extents_m: p.size_m / 2.0,
                },
                color_rgb: p.rgb,
            });
        }
        if let Some(b) = &self.bowl {
            out.push(VisualShape {
                name: "bowl".into(),
                class: Some("bowl".into()),
                world_from_shape: Isometry3::from_parts(
                    Translation3::from(b.position.coords),
                    UnitQuaternion::identity(),
                ),
                shape: Shape::Bowl {
                    bottom_radius_m: b.bottom_radius_m,
                    top_radius_m: b.top_radius_m,
                    height_m: b.height_m,
                },
                color_rgb: b.color_rgb,
            });
        }
        for t in &self.throws {
            for (end, point) in [("entry", t.entry), ("exit", t.exit)] {
                out.push(VisualShape {
                    name: format!("throw{}/{end}", t.id),
                    class: Some("throw_mark".into()),
                    world_from_shape: Isometry3::from_parts(
                        Translation3::from(point.coords + Vector3::z() * 2.0 * MARK_LIFT_M),
                        UnitQuaternion::identity(),
                    ),
                    shape: Shape::Disc {
                        radius_m: self.throw_mark_radius_m,
                    },
                    color_rgb: self.throw_mark_rgb,
                });
            }
        }
        for n in &self.needles {
            out.push(needle_shape(
                n.id,
                &n.world_from_needle,
                n.radius_m,
                n.wire_radius_m,
                n.color_rgb,
            ));
        }
        out
    }
}

/// A needle as the camera sees it: a half-circle tube in the needle frame (tail on +x, tip at π).
pub fn needle_shape(
    id: usize,
    world_from_needle: &Isometry3<f64>,
    radius_m: f64,
    wire_radius_m: f64,
    color_rgb: [u8; 3],
) -> VisualShape {
    VisualShape {
        name: format!("needle{id}"),
        class: Some("needle".into()),
        world_from_shape: *world_from_needle,
        shape: Shape::Arc {
            major_radius_m: radius_m,
            minor_radius_m: wire_radius_m,
            sweep_rad: std::f64::consts::PI,
        },
        color_rgb,
    }
}
