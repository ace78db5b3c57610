//! Render → perceive on the real scenes: 20 seeds of debridement and of suturing, each object matched to
//! the layout's ground truth; instruments occlude; bare tissue gives nothing.

use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use parsurg::camera::{
    Detection, Perception, PerceptionConfig, Renderer, StereoCamera, StereoFrame,
};
use parsurg::world::{Layout, SceneConfig, Shape, Sim, SimOptions, VisualShape};

const SEEDS: u64 = 20;
/// The bounds on the 3D error of unoccluded objects.
const MEAN_ERROR_M: f64 = 0.0005;
const MAX_ERROR_M: f64 = 0.002;

use crate::support::models;

fn layout(scene: &str, seed: u64) -> Layout {
    let config = SceneConfig::load(&models().join("scenes").join(format!("{scene}.toml"))).unwrap();
    config.layout(seed).unwrap()
}

fn camera(layout: &Layout) -> StereoCamera {
    StereoCamera::load(&models().join("ecm.toml"))
        .unwrap()
        .with_world_from_camera(layout.world_from_camera)
}

fn perception(layout: &Layout) -> Perception {
    let config = PerceptionConfig::load(&models().join("perception.toml"))
        .unwrap()
        .for_task(layout.task);
    Perception::new(camera(layout), config).unwrap()
}

/// The point of an object that its colour blob's centroid stands for: the centre of what the camera sees
/// of it — the top face of a piece, the centre of a mark, the centroid of the needle's wire, and for the
/// bowl the centre of its rim (the blob's outer contour is the rim: the red interior fills it).
fn reference_point(v: &VisualShape) -> Point3<f64> {
    let local = match v.shape {
        Shape::Box { half_extents_m } => Point3::new(0.0, 0.0, half_extents_m.z),
        Shape::Cylinder { half_height_m, .. } => Point3::new(0.0, 0.0, half_height_m),
        Shape::Bowl { height_m, .. } => Point3::new(0.0, 0.0, height_m),
        Shape::Arc {
            major_radius_m,
            sweep_rad,
            ..
        } => {
            // Centroid of a circular arc from angle 0 to `sweep`: r sin(s/2)/(s/2) along the bisector.
            let half = sweep_rad / 2.0;
            let d = major_radius_m * half.sin() / half;
            Point3::new(d * half.cos(), d * half.sin(), 0.0)
        }
        _ => Point3::origin(),
    };
    v.world_from_shape * local
}

/// Fraction of an object's pixels that the full scene's frames show, worst eye (1 = unoccluded).
fn visible_fraction(
    renderer: &mut Renderer,
    full: &StereoFrame,
    shapes: &[VisualShape],
    index: usize,
) -> f64 {
    let alone = renderer.render(&shapes[index..=index]);
    let i = index as u32;
    let left = full.left.visible_pixels(i) as f64 / alone.left.visible_pixels(0).max(1) as f64;
    let right = full.right.visible_pixels(i) as f64 / alone.right.visible_pixels(0).max(1) as f64;
    if alone.left.visible_pixels(0) == 0 {
        return 0.0;
    }
    left.min(right)
}

struct Errors {
    errors_m: Vec<f64>,
}

/// Renders a shape list, perceives it and checks every unoccluded classed object is found where it is.
fn check_scene(layout: &Layout, shapes: &[VisualShape], errors: &mut Errors) {
    let mut renderer = Renderer::new(camera(layout));
    let frames = renderer.render(shapes);
    let detections = perception(layout).detect_frames(&frames).unwrap();
    let mut used = vec![false; detections.len()];
    for (index, v) in shapes.iter().enumerate() {
        let Some(class) = &v.class else { continue };
        let visible = visible_fraction(&mut renderer, &frames, shapes, index);
        let nearest = detections
            .iter()
            .enumerate()
            .filter(|(j, d)| &d.label == class && !used[*j])
            .map(|(j, d)| (j, (d.position_world_m - reference_point(v)).norm()))
            .min_by(|a, b| a.1.total_cmp(&b.1));
        if visible >= 0.999 {
            let (j, error) = nearest
                .unwrap_or_else(|| panic!("seed {}: {} ({class}) not found", layout.seed, v.name));
            used[j] = true;
            errors.errors_m.push(error);
        } else if let Some((j, error)) = nearest {
            // Partly hidden: either not reported, or reported on the object give or take the largest
            // error allowed for a whole one (never elsewhere).
            if error < half_footprint_m(v) + MAX_ERROR_M {
                used[j] = true;
            }
        }
    }
    for (d, used) in detections.iter().zip(&used) {
        assert!(
            used,
            "seed {}: detection matches no object: {d:?}",
            layout.seed
        );
    }
}

/// Half the largest horizontal extent of an object: a report closer than this to its reference point is
/// on the object.
fn half_footprint_m(v: &VisualShape) -> f64 {
    match v.shape {
        Shape::Box { half_extents_m: h } => h.xy().norm(),
        Shape::Cylinder { radius_m, .. }
        | Shape::Sphere { radius_m }
        | Shape::Disc { radius_m } => radius_m,
        Shape::Bowl { top_radius_m, .. } => top_radius_m,
        Shape::Arc { major_radius_m, .. } => major_radius_m,
    }
}

fn summary(errors: &Errors) -> (f64, f64) {
    let n = errors.errors_m.len() as f64;
    let mean = errors.errors_m.iter().sum::<f64>() / n;
    let max = errors.errors_m.iter().cloned().fold(0.0, f64::max);
    (mean, max)
}

fn run_scene(scene: &str) -> Errors {
    let mut errors = Errors {
        errors_m: Vec::new(),
    };
    for seed in 0..SEEDS {
        let layout = layout(scene, seed);
        let sim = Sim::new(&layout, SimOptions::default()).unwrap();
        check_scene(&layout, &sim.visual_shapes(), &mut errors);
    }
    errors
}

fn scene_objects_are_found_within_half_a_millimetre(scene: &str, what: &str) {
    let errors = run_scene(scene);
    let (mean, max) = summary(&errors);
    eprintln!(
        "{scene}: {} objects, mean 3D error {:.3} mm, max {:.3} mm",
        errors.errors_m.len(),
        mean * 1e3,
        max * 1e3
    );
    // Not vacuous: at the start the needles and instruments hide a few marks, the rest must be there.
    assert!(
        errors.errors_m.len() as u64 >= SEEDS * 6,
        "{scene}: too few unoccluded {what}: {}",
        errors.errors_m.len()
    );
    assert!(
        mean <= MEAN_ERROR_M && max <= MAX_ERROR_M,
        "{scene}: mean {mean} max {max}"
    );
}

#[test]
fn debridement_pieces_and_bowl_are_found_within_half_a_millimetre() {
    scene_objects_are_found_within_half_a_millimetre("debridement", "pieces");
}

#[test]
fn suturing_marks_and_needles_are_found_within_half_a_millimetre() {
    scene_objects_are_found_within_half_a_millimetre("mts", "marks");
}

#[test]
fn three_arm_scenes_objects_are_found_within_half_a_millimetre() {
    scene_objects_are_found_within_half_a_millimetre("debridement3", "pieces");
    scene_objects_are_found_within_half_a_millimetre("mts3", "marks");
}

#[test]
fn bare_tissue_gives_no_detection() {
    for scene in ["debridement", "mts"] {
        let layout = layout(scene, 0);
        let sim = Sim::new(&layout, SimOptions::default()).unwrap();
        let bare: Vec<VisualShape> = sim
            .visual_shapes()
            .into_iter()
            .filter(|v| v.class.is_none())
            .collect();
        let frames = Renderer::new(camera(&layout)).render(&bare);
        let detections = perception(&layout).detect_frames(&frames).unwrap();
        assert!(detections.is_empty(), "{scene}: {detections:?}");
    }
}

/// An 8 mm instrument shaft (shaft radius ≈ 4.2 mm, src/world/geometry.rs) lying across a piece, 8 mm above the surface.
fn shaft_over(piece: &VisualShape, offset_y_m: f64) -> VisualShape {
    let at = piece.world_from_shape.translation.vector + Vector3::new(0.0, offset_y_m, 0.008);
    VisualShape {
        name: "PSM1/shaft".into(),
        class: None,
        world_from_shape: Isometry3::from_parts(
            Translation3::from(at),
            UnitQuaternion::from_axis_angle(&Vector3::y_axis(), std::f64::consts::FRAC_PI_2),
        ),
        shape: Shape::Cylinder {
            radius_m: 0.0042,
            half_height_m: 0.03,
        },
        color_rgb: [45, 45, 50],
    }
}

#[test]
fn piece_under_an_instrument_is_missing_not_misplaced() {
    let layout = layout("debridement", 3);
    let shapes = layout.visual_shapes();
    let (index, piece) = shapes
        .iter()
        .enumerate()
        .find(|(_, v)| v.name.starts_with("piece"))
        .unwrap();
    let label = piece.class.clone().unwrap();
    let truth = reference_point(piece);
    let mut renderer = Renderer::new(camera(&layout));
    let mut perception = perception(&layout);
    // The shaft slides across the piece: fully hidden in the middle of the sweep.
    let mut hidden_once = false;
    for step in -8..=8 {
        let offset = f64::from(step) * 0.001;
        let mut scene = shapes.clone();
        scene.push(shaft_over(piece, offset));
        let frames = renderer.render(&scene);
        let seen =
            frames.left.visible_pixels(index as u32) + frames.right.visible_pixels(index as u32);
        let near: Vec<Detection> = perception
            .detect_frames(&frames)
            .unwrap()
            .into_iter()
            .filter(|d| d.label == label && (d.position_world_m - truth).norm() < 0.02)
            .collect();
        if seen == 0 {
            hidden_once = true;
            assert!(near.is_empty(), "hidden piece reported: {near:?}");
        }
        for d in &near {
            let error = (d.position_world_m - truth).norm();
            assert!(
                error < half_footprint_m(piece),
                "offset {offset}: piece reported {error} m from where it is"
            );
        }
    }
    assert!(hidden_once, "the sweep never hid the piece");
}
