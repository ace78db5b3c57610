//! Tessellation of the world's primitive shapes into triangle meshes (shape frame, metres, f32),
//! with per-vertex normals for shading; done once per distinct shape and cached by the renderer.

use std::f64::consts::TAU;

use crate::world::Shape;

/// Segments around a full circle (cylinders, discs, bowls, the needle's sweep per full turn).
const CIRCLE_SEGMENTS: usize = 32;
/// Segments around the needle's tube (its minor circle).
const TUBE_SEGMENTS: usize = 8;
/// Latitude bands of a sphere (longitude uses `CIRCLE_SEGMENTS`).
const SPHERE_BANDS: usize = 12;
/// Flat and ruled surfaces are cut into cells no longer than this, so per-vertex (Gouraud) shading follows
/// the headlight's fall-off across a large tissue face; at 12 cm the interpolation error is < 1 grey level.
const MAX_CELL_M: f64 = 0.01;
/// At most this many cells along one side (a 30 cm box side gets 30 mm cells).
const MAX_CELLS: usize = 24;

/// A triangle mesh in its shape's frame.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Mesh {
    pub positions: Vec<[f32; 3]>,
    pub normals: Vec<[f32; 3]>,
    pub triangles: Vec<[u32; 3]>,
}

impl Mesh {
    fn vertex(&mut self, p: [f64; 3], n: [f64; 3]) -> u32 {
        let index = self.positions.len() as u32;
        let len = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt().max(1e-12);
        self.positions.push(p.map(|c| c as f32));
        self.normals.push(n.map(|c| (c / len) as f32));
        index
    }

    /// A quad a-b-c-d as two triangles.
    fn quad(&mut self, a: u32, b: u32, c: u32, d: u32) {
        self.triangles.push([a, b, c]);
        self.triangles.push([a, c, d]);
    }

    /// One face of a box of half extents `h`: the face normal to `axis` on the `sign` side, as a grid of
    /// cells no larger than `MAX_CELL_M` (so that per-vertex shading stays smooth on large faces).
    fn box_face(&mut self, h: [f64; 3], axis: usize, sign: f64) {
        let (u, v) = ((axis + 1) % 3, (axis + 2) % 3);
        let (nu, nv) = (cells(2.0 * h[u]), cells(2.0 * h[v]));
        let mut normal = [0.0; 3];
        normal[axis] = sign;
        let first = self.positions.len() as u32;
        for j in 0..=nv {
            for i in 0..=nu {
                let mut p = [0.0; 3];
                p[axis] = sign * h[axis];
                p[u] = h[u] * (2.0 * i as f64 / nu as f64 - 1.0);
                p[v] = h[v] * (2.0 * j as f64 / nv as f64 - 1.0);
                self.vertex(p, normal);
            }
        }
        let row = nu as u32 + 1;
        for j in 0..nv as u32 {
            for i in 0..nu as u32 {
                let a = first + j * row + i;
                self.quad(a, a + 1, a + row + 1, a + row);
            }
        }
    }

    /// A flat disc of `radius` at height `z` with normal `±z`: a centre fan and rings of `MAX_CELL_M`.
    fn disc(&mut self, radius: f64, z: f64, normal_z: f64) {
        let centre = self.vertex([0.0, 0.0, z], [0.0, 0.0, normal_z]);
        let rings = cells(radius);
        let ring_first = |ring: usize| centre + 1 + (ring * CIRCLE_SEGMENTS) as u32;
        for ring in 1..=rings {
            let r = radius * ring as f64 / rings as f64;
            for i in 0..CIRCLE_SEGMENTS {
                let a = TAU * i as f64 / CIRCLE_SEGMENTS as f64;
                self.vertex([r * a.cos(), r * a.sin(), z], [0.0, 0.0, normal_z]);
            }
        }
        for i in 0..CIRCLE_SEGMENTS as u32 {
            let next = (i + 1) % CIRCLE_SEGMENTS as u32;
            self.triangles
                .push([centre, ring_first(0) + i, ring_first(0) + next]);
            for ring in 1..rings {
                let (inner, outer) = (ring_first(ring - 1), ring_first(ring));
                self.quad(inner + i, outer + i, outer + next, inner + next);
            }
        }
    }

    /// A surface of revolution about z between two rings (radius, z), in steps of at most `MAX_CELL_M`
    /// along the generating line, with outward slant normals.
    fn band(&mut self, (r0, z0): (f64, f64), (r1, z1): (f64, f64)) {
        // Normal of the generating line (dr, dz) rotated by −90° in the (r, z) plane: (dz, −dr).
        let (nr, nz) = (z1 - z0, -(r1 - r0));
        let steps = cells((r1 - r0).hypot(z1 - z0));
        let first = self.positions.len() as u32;
        for k in 0..=steps {
            let t = k as f64 / steps as f64;
            let (r, z) = (r0 + t * (r1 - r0), z0 + t * (z1 - z0));
            for i in 0..CIRCLE_SEGMENTS {
                let a = TAU * i as f64 / CIRCLE_SEGMENTS as f64;
                let (c, s) = (a.cos(), a.sin());
                self.vertex([r * c, r * s, z], [nr * c, nr * s, nz]);
            }
        }
        let ring = CIRCLE_SEGMENTS as u32;
        for k in 0..steps as u32 {
            for i in 0..ring {
                let next = (i + 1) % ring;
                let (a, b) = (first + k * ring, first + (k + 1) * ring);
                self.quad(a + i, a + next, b + next, b + i);
            }
        }
    }
}

/// Cells along a length so that each is at most `MAX_CELL_M` (at least 1, at most `MAX_CELLS`).
fn cells(length_m: f64) -> usize {
    ((length_m / MAX_CELL_M).ceil() as usize).clamp(1, MAX_CELLS)
}

/// The triangle mesh of a shape, in the shape's frame.
pub fn tessellate(shape: &Shape) -> Mesh {
    let mut mesh = Mesh::default();
    match *shape {
        Shape::Box { half_extents_m: h } => {
            for axis in 0..3 {
                for sign in [-1.0, 1.0] {
                    mesh.box_face([h.x, h.y, h.z], axis, sign);
                }
            }
        }
        Shape::Cylinder {
            radius_m,
            half_height_m,
        } => {
            mesh.band((radius_m, -half_height_m), (radius_m, half_height_m));
            mesh.disc(radius_m, half_height_m, 1.0);
            mesh.disc(radius_m, -half_height_m, -1.0);
        }
        Shape::Sphere { radius_m } => {
            let first = mesh.positions.len() as u32;
            for band in 0..=SPHERE_BANDS {
                let polar = std::f64::consts::PI * band as f64 / SPHERE_BANDS as f64;
                for i in 0..=CIRCLE_SEGMENTS {
                    let a = TAU * i as f64 / CIRCLE_SEGMENTS as f64;
                    let n = [polar.sin() * a.cos(), polar.sin() * a.sin(), polar.cos()];
                    mesh.vertex(n.map(|c| c * radius_m), n);
                }
            }
            let row = CIRCLE_SEGMENTS as u32 + 1;
            for band in 0..SPHERE_BANDS as u32 {
                for i in 0..CIRCLE_SEGMENTS as u32 {
                    let a = first + band * row + i;
                    mesh.quad(a, a + row, a + row + 1, a + 1);
                }
            }
        }
        Shape::Bowl {
            bottom_radius_m,
            top_radius_m,
            height_m,
        } => {
            mesh.disc(bottom_radius_m, 0.0, 1.0);
            mesh.band((bottom_radius_m, 0.0), (top_radius_m, height_m));
        }
        Shape::Arc {
            major_radius_m,
            minor_radius_m,
            sweep_rad,
        } => arc(&mut mesh, major_radius_m, minor_radius_m, sweep_rad),
        Shape::Disc { radius_m } => mesh.disc(radius_m, 0.0, 1.0),
    }
    mesh
}

/// A tube of radius `minor` along an arc of radius `major` in the xy plane, from +x sweeping `sweep`
/// counter-clockwise, closed by flat end caps.
fn arc(mesh: &mut Mesh, major: f64, minor: f64, sweep: f64) {
    let steps = ((CIRCLE_SEGMENTS as f64 * sweep.abs() / TAU).ceil() as usize).max(2);
    let ring = |mesh: &mut Mesh, t: f64| {
        let (c, s) = (t.cos(), t.sin());
        let first = mesh.positions.len() as u32;
        for j in 0..TUBE_SEGMENTS {
            let b = TAU * j as f64 / TUBE_SEGMENTS as f64;
            // Tube normal: radial (c, s, 0) and z mixed by the minor angle.
            let n = [b.cos() * c, b.cos() * s, b.sin()];
            let p = [
                (major + minor * b.cos()) * c,
                (major + minor * b.cos()) * s,
                minor * b.sin(),
            ];
            mesh.vertex(p, n);
        }
        first
    };
    let mut previous = ring(mesh, 0.0);
    let start_ring = previous;
    for i in 1..=steps {
        let current = ring(mesh, sweep * i as f64 / steps as f64);
        for j in 0..TUBE_SEGMENTS as u32 {
            let next = (j + 1) % TUBE_SEGMENTS as u32;
            mesh.quad(previous + j, current + j, current + next, previous + next);
        }
        previous = current;
    }
    // End caps: fans over the first and last rings, facing along the arc's tangent.
    for (ring_start, t, sign) in [(start_ring, 0.0_f64, -1.0), (previous, sweep, 1.0)] {
        let tangent = [-t.sin() * sign, t.cos() * sign, 0.0];
        let centre = mesh.vertex([major * t.cos(), major * t.sin(), 0.0], tangent);
        let cap_first = mesh.positions.len() as u32;
        for j in 0..TUBE_SEGMENTS as u32 {
            let p = mesh.positions[(ring_start + j) as usize].map(f64::from);
            mesh.vertex(p, tangent);
        }
        for j in 0..TUBE_SEGMENTS as u32 {
            let next = (j + 1) % TUBE_SEGMENTS as u32;
            mesh.triangles
                .push([centre, cap_first + j, cap_first + next]);
        }
    }
}

/// A key that identifies a shape exactly (its variant and the bit patterns of its parameters).
pub fn shape_key(shape: &Shape) -> (u8, [u64; 3]) {
    let b = f64::to_bits;
    match *shape {
        Shape::Box { half_extents_m: h } => (0, [b(h.x), b(h.y), b(h.z)]),
        Shape::Cylinder {
            radius_m,
            half_height_m,
        } => (1, [b(radius_m), b(half_height_m), 0]),
        Shape::Sphere { radius_m } => (2, [b(radius_m), 0, 0]),
        Shape::Bowl {
            bottom_radius_m,
            top_radius_m,
            height_m,
        } => (3, [b(bottom_radius_m), b(top_radius_m), b(height_m)]),
        Shape::Arc {
            major_radius_m,
            minor_radius_m,
            sweep_rad,
        } => (4, [b(major_radius_m), b(minor_radius_m), b(sweep_rad)]),
        Shape::Disc { radius_m } => (5, [b(radius_m), 0, 0]),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;

    fn bounds(mesh: &Mesh) -> ([f32; 3], [f32; 3]) {
        let mut lo = [f32::MAX; 3];
        let mut hi = [f32::MIN; 3];
        for p in &mesh.positions {
            for k in 0..3 {
                lo[k] = lo[k].min(p[k]);
                hi[k] = hi[k].max(p[k]);
            }
        }
        (lo, hi)
    }

    #[test]
    fn box_spans_its_half_extents_with_outward_normals() {
        let mesh = tessellate(&Shape::Box {
            half_extents_m: Vector3::new(0.01, 0.02, 0.003),
        });
        // Full surface, no overlaps: the triangle areas add up to 2(ab + bc + ca) of the full sides.
        let area: f32 = mesh
            .triangles
            .iter()
            .map(|t| {
                let [a, b, c] = t.map(|i| Vector3::from(mesh.positions[i as usize]));
                (b - a).cross(&(c - a)).norm() / 2.0
            })
            .sum();
        let (x, y, z) = (0.02, 0.04, 0.006);
        assert!(
            (area - 2.0 * (x * y + y * z + z * x)).abs() < 1e-8,
            "{area}"
        );
        assert_eq!(bounds(&mesh), ([-0.01, -0.02, -0.003], [0.01, 0.02, 0.003]));
        for (p, n) in mesh.positions.iter().zip(&mesh.normals) {
            assert!(p[0] * n[0] + p[1] * n[1] + p[2] * n[2] > 0.0);
        }
    }

    #[test]
    fn needle_arc_is_a_half_circle_of_its_radius() {
        let mesh = tessellate(&Shape::Arc {
            major_radius_m: 0.01,
            minor_radius_m: 0.0005,
            sweep_rad: std::f64::consts::PI,
        });
        let (lo, hi) = bounds(&mesh);
        assert!((hi[0] - 0.0105).abs() < 1e-6 && (lo[0] + 0.0105).abs() < 1e-6);
        assert!(lo[1] > -1e-6 && (hi[1] - 0.0105).abs() < 1e-4);
        for t in &mesh.triangles {
            assert!(t.iter().all(|&i| (i as usize) < mesh.positions.len()));
        }
    }

    #[test]
    fn keys_separate_shapes_that_differ() {
        let a = Shape::Disc { radius_m: 0.001 };
        let b = Shape::Disc { radius_m: 0.0011 };
        let c = Shape::Sphere { radius_m: 0.001 };
        assert_ne!(shape_key(&a), shape_key(&b));
        assert_ne!(shape_key(&a), shape_key(&c));
        assert_eq!(shape_key(&a), shape_key(&a.clone()));
    }
}
