//! Perception on images our renderer did not make: discs drawn with OpenCV's own `circle` (anti-aliased,
//! sub-pixel centres) at the projections of known 3D points, so the pipeline is not only tested against
//! itself.

use std::path::Path;

use nalgebra::Point3;
use opencv::core::{Mat, Point, Scalar, CV_8UC3};
use opencv::imgproc;
use parsurg::camera::{Eye, Perception, PerceptionConfig, StereoCamera};

/// Fixed-point bits for sub-pixel centres in OpenCV's drawing functions.
const SHIFT: i32 = 8;

fn camera() -> StereoCamera {
    let models = Path::new(env!("CARGO_MANIFEST_DIR")).join("models");
    StereoCamera::load(&models.join("ecm.toml")).unwrap()
}

/// Draws a flat-on disc of `radius_m` at camera-frame `p` in one eye (BGR colour).
fn draw(
    image: &mut Mat,
    cam: &StereoCamera,
    eye: Eye,
    p: &Point3<f64>,
    radius_m: f64,
    bgr: [f64; 3],
) {
    let px = cam.project(eye, p).unwrap();
    let scale = f64::from(1 << SHIFT);
    let centre = Point::new((px.x * scale).round() as i32, (px.y * scale).round() as i32);
    let radius = (cam.eye.fx * radius_m / p.z * scale).round() as i32;
    let colour = Scalar::new(bgr[0], bgr[1], bgr[2], 0.0);
    imgproc::circle(
        image,
        centre,
        radius,
        colour,
        imgproc::FILLED,
        imgproc::LINE_AA,
        SHIFT,
    )
    .unwrap();
}

#[test]
fn opencv_drawn_discs_are_located_in_3d() {
    let cam = camera();
    // Tissue-coloured background (sRGB (225, 170, 160) as BGR), as the scenes' tissue.
    let background = Scalar::new(160.0, 170.0, 225.0, 0.0);
    let mut left = Mat::new_rows_cols_with_default(480, 640, CV_8UC3, background).unwrap();
    let mut right = left.clone();
    // Objects at 10–15 cm, spread over the view: (label, camera-frame centre, radius, BGR).
    let objects = [
        (
            "piece_yellow",
            Point3::new(-0.02, -0.015, 0.12),
            0.003,
            [40.0, 200.0, 230.0],
        ),
        (
            "piece_purple",
            Point3::new(0.025, 0.01, 0.14),
            0.003,
            [190.0, 60.0, 140.0],
        ),
        (
            "piece_green",
            Point3::new(0.0, 0.02, 0.10),
            0.0025,
            [70.0, 170.0, 40.0],
        ),
        (
            "piece_blue",
            Point3::new(-0.03, 0.02, 0.15),
            0.003,
            [210.0, 90.0, 40.0],
        ),
        (
            "bowl",
            Point3::new(0.01, -0.02, 0.13),
            0.011,
            [30.0, 30.0, 200.0],
        ),
    ];
    for (_, p, r, bgr) in &objects {
        draw(&mut left, &cam, Eye::Left, p, *r, *bgr);
        draw(&mut right, &cam, Eye::Right, p, *r, *bgr);
    }
    let models = Path::new(env!("CARGO_MANIFEST_DIR")).join("models");
    let config = PerceptionConfig::load(&models.join("perception.toml"))
        .unwrap()
        .for_task(parsurg::world::Task::Debridement);
    let detections = Perception::new(cam.clone(), config)
        .unwrap()
        .detect(&left, &right)
        .unwrap();
    assert_eq!(detections.len(), objects.len(), "{detections:?}");
    let mut errors = Vec::new();
    for (label, p, _, _) in &objects {
        let d = detections
            .iter()
            .find(|d| d.label == *label)
            .unwrap_or_else(|| panic!("{label} not found"));
        let error = (d.position_camera_m - p).norm();
        errors.push(error);
        // World = camera pose applied to the camera-frame point.
        assert!((d.position_world_m - cam.world_from_camera * d.position_camera_m).norm() < 1e-12);
        assert!(error < 0.0005, "{label}: {error} m off at {p:?}");
    }
    eprintln!(
        "OpenCV-drawn discs: max 3D error {:.3} mm",
        errors.iter().cloned().fold(0.0, f64::max) * 1e3
    );
}

#[test]
fn blank_and_saturated_grey_images_give_nothing() {
    let cam = camera();
    let models = Path::new(env!("CARGO_MANIFEST_DIR")).join("models");
    let config = PerceptionConfig::load(&models.join("perception.toml")).unwrap();
    let mut perception = Perception::new(cam, config).unwrap();
    for grey in [0.0, 128.0, 255.0] {
        let image = Mat::new_rows_cols_with_default(480, 640, CV_8UC3, Scalar::all(grey)).unwrap();
        assert!(perception.detect(&image, &image).unwrap().is_empty());
    }
}
