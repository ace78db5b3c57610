//! The stereo renderer: draws the world's [`VisualShape`] list for both eyes of a [`StereoCamera`] with a
//! z-buffer and Lambert shading under a light at each eye (an endoscope carries its light at the lens).

use std::collections::BTreeMap;

use nalgebra::{Isometry3, Point3, Vector3};

use super::frame::Frame;
use super::mesh::{shape_key, tessellate, Mesh};
use super::model::{Eye, StereoCamera};
use super::raster::{draw_triangle, DepthTest, EyeVertex};
use super::still::{DrawKey, Layer, StillLayer};
use super::undo::Undo;
use crate::world::{Shape, VisualShape};

/// Share of a surface's colour lit by ambient light; the rest is Lambert (|n·l|, two-sided).
const AMBIENT: f32 = 0.25;
/// What the camera sees where the scene has nothing: near-black, colourless.
pub const BACKGROUND_BGR: [u8; 3] = [16, 16, 16];
/// Marks (`Shape::Disc`) lie on surfaces; they are drawn this much nearer to the eye along each pixel's
/// ray (same pixels, only the depth test changes) so that they never z-fight the surface under them.
const DECAL_OFFSET_M: f32 = 1e-4;

/// A left/right pair of rendered frames.
#[derive(Debug, Clone, PartialEq)]
pub struct StereoFrame {
    pub left: Frame,
    pub right: Frame,
}

/// A tessellated shape: its mesh, and whether the mesh is closed (then back faces are skipped).
#[derive(Debug)]
struct CachedMesh {
    mesh: Mesh,
    closed: bool,
    /// Per triangle, an outward normal in the shape frame (for back-face culling).
    face_normals: Vec<Vector3<f32>>,
}

/// Renders shape lists for one camera; meshes are tessellated once per distinct shape and kept, and so
/// is each eye's frame of the shapes that have not moved (`still::StillLayer`): a render draws only
/// the rest over it, saving what they overwrite, and the next render puts that back first. Every
/// frame equals a full render of the list in order, bit for bit.
#[derive(Debug)]
pub struct Renderer {
    painter: Painter,
    still: StillLayer,
    /// Per eye, what the last render's moving shapes overwrote in the layer's frame.
    undo: [Undo; 2],
}

/// The camera, the meshes and the drawing of shapes into an eye's frame.
#[derive(Debug)]
struct Painter {
    camera: StereoCamera,
    meshes: BTreeMap<(u8, [u64; 3]), CachedMesh>,
    scratch: Vec<EyeVertex>,
}

impl Renderer {
    pub fn new(camera: StereoCamera) -> Self {
        Renderer {
            painter: Painter {
                camera,
                meshes: BTreeMap::new(),
                scratch: Vec::new(),
            },
            still: StillLayer::default(),
            undo: Default::default(),
        }
    }

    pub fn camera(&self) -> &StereoCamera {
        &self.painter.camera
    }

    /// Renders both eyes into new frames.
    pub fn render(&mut self, shapes: &[VisualShape]) -> StereoFrame {
        self.render_view(shapes).clone()
    }

    /// Renders both eyes into `out`, reusing its buffers.
    pub fn render_into(&mut self, shapes: &[VisualShape], out: &mut StereoFrame) {
        let view = self.render_view(shapes);
        out.left.copy_from(&view.left);
        out.right.copy_from(&view.right);
    }

    /// Renders both eyes into the renderer's own frames, valid until the next render: the still layer
    /// (redrawn first if one of its shapes changed), then the other shapes over it.
    pub fn render_view(&mut self, shapes: &[VisualShape]) -> &StereoFrame {
        let keys: Vec<DrawKey> = shapes.iter().map(DrawKey::of).collect();
        let Renderer {
            painter,
            still,
            undo,
        } = self;
        let [left_undo, right_undo] = undo;
        left_undo.restore(&mut still.frames.left);
        right_undo.restore(&mut still.frames.right);
        let layer = still.update(&keys);
        let members = &still.members;
        let eyes = [
            (Eye::Left, &mut still.frames.left, left_undo),
            (Eye::Right, &mut still.frames.right, right_undo),
        ];
        for (eye, frame, undo) in eyes {
            if layer != Layer::Reuse {
                painter.clear(frame);
                let still_shapes = shapes.iter().enumerate().filter(|(i, _)| members[*i]);
                painter.draw(eye, still_shapes, frame, &mut DepthTest::InOrder);
            }
            undo.reset(frame.height as usize);
            let moving = shapes.iter().enumerate().filter(|(i, _)| !members[*i]);
            if layer == Layer::Empty {
                // Every shape, in list order, over cleared frames: nothing to undo (the next
                // render clears them again or draws a layer into them).
                painter.draw(eye, moving, frame, &mut DepthTest::InOrder);
            } else {
                painter.draw(eye, moving, frame, &mut DepthTest::OutOfOrder(undo));
            }
        }
        &still.frames
    }

    /// Renders one eye in full (without the still layer); `shape_index` in the frame refers to
    /// positions in `shapes`.
    pub fn render_eye(&mut self, eye: Eye, shapes: &[VisualShape], frame: &mut Frame) {
        self.painter.clear(frame);
        let all = shapes.iter().enumerate();
        self.painter.draw(eye, all, frame, &mut DepthTest::InOrder);
    }

    /// How many shapes of the last render came from the still layer (the rest were drawn).
    pub fn still_shapes(&self) -> usize {
        self.still.len()
    }
}

impl Painter {
    fn clear(&self, frame: &mut Frame) {
        let k = self.camera.eye;
        frame.clear_to(k.width, k.height, BACKGROUND_BGR);
    }

    /// Draws `(position in the list, shape)` pairs, positions increasing, into an eye's frame.
    fn draw<'a>(
        &mut self,
        eye: Eye,
        shapes: impl Iterator<Item = (usize, &'a VisualShape)>,
        frame: &mut Frame,
        test: &mut DepthTest<'_>,
    ) {
        let k = self.camera.eye;
        let eye_from_world = self.camera.world_from_eye(eye).inverse();
        for (index, visual) in shapes {
            let cached = self
                .meshes
                .entry(shape_key(&visual.shape))
                .or_insert_with(|| cache(&visual.shape));
            let eye_from_shape: Isometry3<f32> = (eye_from_world * visual.world_from_shape).cast();
            let decal = matches!(visual.shape, Shape::Disc { .. });
            self.scratch.clear();
            self.scratch
                .extend(
                    cached
                        .mesh
                        .positions
                        .iter()
                        .zip(&cached.mesh.normals)
                        .map(|(p, n)| {
                            let mut p = eye_from_shape.transform_point(&Point3::from(*p));
                            let n = eye_from_shape.transform_vector(&Vector3::from(*n));
                            let distance = p.coords.norm();
                            let lambert = if distance > 0.0 {
                                (n.dot(&p.coords) / distance).abs()
                            } else {
                                1.0
                            };
                            if decal && distance > DECAL_OFFSET_M {
                                p.coords *= 1.0 - DECAL_OFFSET_M / distance;
                            }
                            EyeVertex {
                                p: [p.x, p.y, p.z],
                                intensity: AMBIENT + (1.0 - AMBIENT) * lambert,
                            }
                        }),
                );
            let [r, g, b] = visual.color_rgb.map(f32::from);
            let albedo_bgr = [b, g, r];
            for (t, face_normal) in cached.mesh.triangles.iter().zip(&cached.face_normals) {
                let tri = t.map(|i| self.scratch[i as usize]);
                if cached.closed {
                    // Back face: its outward normal points away from the eye.
                    let n = eye_from_shape.transform_vector(face_normal);
                    if n.dot(&Vector3::from(tri[0].p)) >= 0.0 {
                        continue;
                    }
                }
                draw_triangle(frame, &k, &tri, albedo_bgr, index as u32, test);
            }
        }
    }
}

fn cache(shape: &Shape) -> CachedMesh {
    let mesh = tessellate(shape);
    let closed = !matches!(shape, Shape::Bowl { .. } | Shape::Disc { .. });
    let face_normals = mesh
        .triangles
        .iter()
        .map(|t| {
            let [a, b, c] = t.map(|i| Vector3::from(mesh.positions[i as usize]));
            let n = (b - a).cross(&(c - a));
            let outward: Vector3<f32> = t
                .iter()
                .map(|&i| Vector3::from(mesh.normals[i as usize]))
                .sum();
            if n.dot(&outward) < 0.0 {
                -n
            } else {
                n
            }
        })
        .collect();
    CachedMesh {
        mesh,
        closed,
        face_normals,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::frame::BACKGROUND;
    use nalgebra::Translation3;

    fn camera() -> StereoCamera {
        StereoCamera::load(
            &std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("models/ecm.toml"),
        )
        .unwrap()
    }

    fn shape(name: &str, at: [f64; 3], shape: Shape, color_rgb: [u8; 3]) -> VisualShape {
        VisualShape {
            name: name.to_owned(),
            class: None,
            world_from_shape: Isometry3::from_parts(
                Translation3::new(at[0], at[1], at[2]),
                Default::default(),
            ),
            shape,
            color_rgb,
        }
    }

    fn tissue() -> VisualShape {
        let half = Vector3::new(0.1, 0.1, 0.005);
        shape(
            "tissue",
            [0.0, 0.0, -0.005],
            Shape::Box {
                half_extents_m: half,
            },
            [220, 170, 160],
        )
    }

    #[test]
    fn flat_tissue_fills_the_view_at_the_camera_height() {
        let mut renderer = Renderer::new(camera());
        let frames = renderer.render(&[tissue()]);
        for frame in [&frames.left, &frames.right] {
            assert_eq!(frame.visible_pixels(0), 640 * 480);
            // The tissue top is at z = 0 and the camera 0.12 m above it.
            assert!((frame.depth_m(320, 240) - 0.12).abs() < 1e-6);
            let [b, g, r] = frame.pixel_bgr(320, 240);
            assert!(r > g && g > b && r >= 215, "{:?}", [b, g, r]);
        }
    }

    #[test]
    fn disc_mark_lands_where_the_camera_model_projects_it_in_each_eye() {
        let cam = camera();
        let mut renderer = Renderer::new(cam.clone());
        let at = [0.01, 0.02, 0.0];
        let mark = shape("mark", at, Shape::Disc { radius_m: 0.0015 }, [40, 80, 220]);
        let frames = renderer.render(&[tissue(), mark]);
        for (eye, frame) in [(Eye::Left, &frames.left), (Eye::Right, &frames.right)] {
            let expected = cam.project_world(eye, &Point3::from(at)).unwrap();
            let (mut n, mut su, mut sv) = (0.0, 0.0, 0.0);
            for v in 0..frame.height {
                for u in 0..frame.width {
                    if frame.shape_index[(v * frame.width + u) as usize] == 1 {
                        n += 1.0;
                        su += f64::from(u);
                        sv += f64::from(v);
                    }
                }
            }
            // A 1.5 mm disc at 12 cm is ≈ 10.5 px in radius: ≈ 346 px of area.
            assert!((n - std::f64::consts::PI * 10.5 * 10.5).abs() < 20.0, "{n}");
            assert!((su / n - expected.x).abs() < 0.05 && (sv / n - expected.y).abs() < 0.05);
        }
    }

    /// Both eyes in full, in list order, without the still layer.
    fn full_render(renderer: &mut Renderer, shapes: &[VisualShape]) -> StereoFrame {
        let mut out = StereoFrame {
            left: Frame::new(0, 0, [0; 3]),
            right: Frame::new(0, 0, [0; 3]),
        };
        renderer.render_eye(Eye::Left, shapes, &mut out.left);
        renderer.render_eye(Eye::Right, shapes, &mut out.right);
        out
    }

    #[test]
    fn a_moving_shape_earlier_in_the_list_wins_depth_ties_over_the_still_layer() {
        let cam = camera();
        let mut cached = Renderer::new(cam.clone());
        let mut full = Renderer::new(cam);
        // A moving box, then a still box of other colour at the same place: every pixel of their
        // top faces is a depth tie, which the earlier (moving) one wins in a full render.
        let still = shape(
            "still",
            [0.0, 0.0, 0.002],
            Shape::Box {
                half_extents_m: Vector3::new(0.01, 0.01, 0.002),
            },
            [200, 20, 20],
        );
        let mut moving = still.clone();
        moving.name = "moving".into();
        moving.color_rgb = [20, 200, 20];
        for x in [0.0, 0.003, 0.0, -0.004, 0.0] {
            moving.world_from_shape.translation.x = x;
            let shapes = [tissue(), moving.clone(), still.clone()];
            let frames = cached.render(&shapes);
            assert_eq!(frames, full_render(&mut full, &shapes), "x = {x}");
        }
        assert_eq!(cached.still_shapes(), 2);
        let frames = cached.render(&[tissue(), moving.clone(), still.clone()]);
        assert!(frames.left.visible_pixels(1) > 1000 && frames.left.visible_pixels(2) == 0);
    }

    #[test]
    fn rendering_is_deterministic_and_reuses_buffers() {
        let mut renderer = Renderer::new(camera());
        let needle = shape(
            "needle",
            [0.0, 0.0, 0.001],
            Shape::Arc {
                major_radius_m: 0.01,
                minor_radius_m: 0.0005,
                sweep_rad: std::f64::consts::PI,
            },
            [30, 200, 40],
        );
        let shapes = [tissue(), needle];
        let first = renderer.render(&shapes);
        let mut again = renderer.render(&[]);
        assert!(again.left.shape_index.iter().all(|&s| s == BACKGROUND));
        renderer.render_into(&shapes, &mut again);
        assert_eq!(first, again);
        assert!(first.left.visible_pixels(1) > 300);
    }
}
