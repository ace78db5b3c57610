//! What the endoscope can see: the world as a list of coloured primitive shapes with world poses.
//! The sim produces it every frame; the renderer (`camera`) draws it. Plain values, no physics.

use nalgebra::{Isometry3, Vector3};

/// A primitive shape in its own frame (metres). Axes of symmetry are the shape frame's z.
#[derive(Debug, Clone, PartialEq)]
pub enum Shape {
    /// A box centred on the origin.
    Box { half_extents_m: Vector3<f64> },
    /// A solid cylinder along z, centred on the origin.
    Cylinder { radius_m: f64, half_height_m: f64 },
    /// A sphere centred on the origin.
    Sphere { radius_m: f64 },
    /// An open-top bowl: a flat bottom disc at z = 0 and a conical wall up to z = `height_m`.
    Bowl {
        bottom_radius_m: f64,
        top_radius_m: f64,
        height_m: f64,
    },
    /// A tube bent along an arc of a circle in the shape's xy plane, centred on the origin, starting on
    /// +x and sweeping `sweep_rad` counter-clockwise about z (a suture needle is a half circle: π).
    Arc {
        major_radius_m: f64,
        minor_radius_m: f64,
        sweep_rad: f64,
    },
    /// A flat disc in the xy plane (marks drawn on tissue), facing +z.
    Disc { radius_m: f64 },
}

/// One thing the camera sees.
#[derive(Debug, Clone, PartialEq)]
pub struct VisualShape {
    /// Stable name, e.g. `piece3`, `bowl`, `PSM1/shaft`, `throw2/entry`.
    pub name: String,
    /// Perception class it belongs to (`piece_green`, `bowl`, `needle`, `throw_mark`), or `None` for
    /// things perception should not report (tissue surface, instruments).
    pub class: Option<String>,
    pub world_from_shape: Isometry3<f64>,
    pub shape: Shape,
    /// Diffuse colour, sRGB.
    pub color_rgb: [u8; 3],
}
