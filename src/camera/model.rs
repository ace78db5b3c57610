//! The endoscope's stereo camera model (`models/ecm.toml`): per-eye pinhole intrinsics, the baseline and
//! the left eye's pose; a rectified pair in OpenCV's camera frame (x right, y down, z forward).

use std::path::Path;

use nalgebra::{
    Isometry3, Matrix3, Matrix3x4, Matrix4, Point2, Point3, Rotation3, Translation3,
    UnitQuaternion, Vector3,
};
use serde::Deserialize;

use super::CameraError;
use crate::files::FileError;

/// Largest image side accepted from a file (a sanity bound, not a limit of the renderer).
pub(crate) const MAX_SIDE_PX: u32 = 8192;

/// One of the two eyes of the stereo pair.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Eye {
    Left,
    Right,
}

/// Pinhole intrinsics of one eye (pixels; pixel (0, 0) is the centre of the top-left pixel).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Intrinsics {
    pub width: u32,
    pub height: u32,
    pub fx: f64,
    pub fy: f64,
    pub cx: f64,
    pub cy: f64,
}

impl Intrinsics {
    /// The 3×3 camera matrix K.
    pub fn k(&self) -> Matrix3<f64> {
        Matrix3::new(self.fx, 0.0, self.cx, 0.0, self.fy, self.cy, 0.0, 0.0, 1.0)
    }
}

/// A rectified stereo pair: both eyes share `eye`; the right eye is `baseline_m` along the left's +x.
#[derive(Debug, Clone, PartialEq)]
pub struct StereoCamera {
    pub eye: Intrinsics,
    pub baseline_m: f64,
    /// Pose of the left eye in the world.
    pub world_from_camera: Isometry3<f64>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct EcmFile {
    width: u32,
    height: u32,
    fx: f64,
    fy: f64,
    cx: f64,
    cy: f64,
    baseline_m: f64,
    world_from_camera: Vec<f64>,
}

impl StereoCamera {
    /// Loads a camera file; errors name the file and the field.
    pub fn load(path: &Path) -> Result<Self, CameraError> {
        let text = crate::files::read_text(path)?;
        Self::from_toml(&text, path)
    }

    /// Parses camera-file text; `path` is only used in error messages.
    pub fn from_toml(text: &str, path: &Path) -> Result<Self, CameraError> {
        let file: EcmFile = serde_path_to_error::deserialize(toml::Deserializer::new(text))
            .map_err(|e| FileError::toml(path, text, e))?;
        let invalid = |field: &str, value: String, message: &str| {
            CameraError::from(FileError::invalid(path, field, value, message))
        };
        for (field, side) in [("width", file.width), ("height", file.height)] {
            if side == 0 || side > MAX_SIDE_PX {
                return Err(invalid(
                    field,
                    side.to_string(),
                    &format!("must be 1..={MAX_SIDE_PX} pixels"),
                ));
            }
        }
        for (field, value) in [
            ("fx", file.fx),
            ("fy", file.fy),
            ("baseline_m", file.baseline_m),
        ] {
            if !(value.is_finite() && value > 0.0) {
                return Err(invalid(field, value.to_string(), "must be finite and > 0"));
            }
        }
        // The principal point is where the optical axis meets the image: on it, between the centres of
        // the first and last pixels (a point outside puts every triangulated position far off).
        for (field, value, side) in [("cx", file.cx, file.width), ("cy", file.cy, file.height)] {
            let last = f64::from(side - 1);
            if !(value.is_finite() && (0.0..=last).contains(&value)) {
                let message = format!("must be a pixel position in the image, 0..={last}");
                return Err(invalid(field, value.to_string(), &message));
            }
        }
        let world_from_camera =
            isometry_from_row_major(&file.world_from_camera).map_err(|message| {
                invalid(
                    "world_from_camera",
                    format!("{:?}", file.world_from_camera),
                    &message.to_string(),
                )
            })?;
        Ok(StereoCamera {
            eye: Intrinsics {
                width: file.width,
                height: file.height,
                fx: file.fx,
                fy: file.fy,
                cx: file.cx,
                cy: file.cy,
            },
            baseline_m: file.baseline_m,
            world_from_camera,
        })
    }

    /// The camera as a camera file (the format `load` reads), e.g. to record the placement of a render.
    pub fn to_toml(&self) -> String {
        let k = &self.eye;
        let m = self.world_from_camera.to_homogeneous();
        let rows: Vec<String> = (0..4)
            .map(|r| {
                format!(
                    "  {:?}, {:?}, {:?}, {:?},",
                    m[(r, 0)],
                    m[(r, 1)],
                    m[(r, 2)],
                    m[(r, 3)]
                )
            })
            .collect();
        format!(
            "# Camera model of a render (format: models/ecm.toml).\nwidth = {}\nheight = {}\nfx = {:?}\nfy = {:?}\n\
             cx = {:?}\ncy = {:?}\nbaseline_m = {:?}\nworld_from_camera = [\n{}\n]\n",
            k.width, k.height, k.fx, k.fy, k.cx, k.cy, self.baseline_m, rows.join("\n")
        )
    }

    /// The same camera placed elsewhere (a scene's camera placement overrides the file's).
    pub fn with_world_from_camera(mut self, world_from_camera: Isometry3<f64>) -> Self {
        self.world_from_camera = world_from_camera;
        self
    }

    /// Pose of an eye relative to the left eye's frame (the camera frame).
    pub fn camera_from_eye(&self, eye: Eye) -> Isometry3<f64> {
        match eye {
            Eye::Left => Isometry3::identity(),
            Eye::Right => Isometry3::translation(self.baseline_m, 0.0, 0.0),
        }
    }

    /// Pose of an eye in the world.
    pub fn world_from_eye(&self, eye: Eye) -> Isometry3<f64> {
        self.world_from_camera * self.camera_from_eye(eye)
    }

    /// The 3×4 projection matrix of an eye, mapping homogeneous points of the camera (left-eye) frame to
    /// homogeneous pixels: `K [I | 0]` for the left eye and `K [I | −b e_x]` for the right.
    pub fn projection_matrix(&self, eye: Eye) -> Matrix3x4<f64> {
        let eye_from_camera = self.camera_from_eye(eye).inverse().to_homogeneous();
        self.eye.k() * eye_from_camera.fixed_view::<3, 4>(0, 0)
    }

    /// Pixel of a point given in the camera (left-eye) frame, or `None` behind the eye.
    pub fn project(&self, eye: Eye, p_camera: &Point3<f64>) -> Option<Point2<f64>> {
        let p = self.camera_from_eye(eye).inverse_transform_point(p_camera);
        if p.z <= 0.0 {
            return None;
        }
        Some(Point2::new(
            self.eye.fx * p.x / p.z + self.eye.cx,
            self.eye.fy * p.y / p.z + self.eye.cy,
        ))
    }

    /// Pixel of a world point in an eye, or `None` behind the eye.
    pub fn project_world(&self, eye: Eye, p_world: &Point3<f64>) -> Option<Point2<f64>> {
        self.project(
            eye,
            &self.world_from_camera.inverse_transform_point(p_world),
        )
    }

    /// Disparity in pixels of a point at depth `z_m` in front of the pair.
    pub fn disparity_px(&self, z_m: f64) -> f64 {
        self.eye.fx * self.baseline_m / z_m
    }
}

/// Why 16 values are not a rigid transform.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum NotRigid {
    #[error("needs 16 values (4×4 row-major), got {0}")]
    Count(usize),
    #[error("values must be finite")]
    NotFinite,
    #[error("last row must be [0, 0, 0, 1], got {0:?}")]
    LastRow([f64; 4]),
    #[error("rotation part must be orthonormal with determinant +1 (tolerance 1e-6)")]
    NotARotation,
}

/// A rigid transform from 16 row-major values; the rotation must be orthonormal with determinant +1.
pub fn isometry_from_row_major(values: &[f64]) -> Result<Isometry3<f64>, NotRigid> {
    if values.len() != 16 {
        return Err(NotRigid::Count(values.len()));
    }
    if values.iter().any(|v| !v.is_finite()) {
        return Err(NotRigid::NotFinite);
    }
    let m = Matrix4::from_row_slice(values);
    let last_row = [m[(3, 0)], m[(3, 1)], m[(3, 2)], m[(3, 3)]];
    if last_row != [0.0, 0.0, 0.0, 1.0] {
        return Err(NotRigid::LastRow(last_row));
    }
    let r: Matrix3<f64> = m.fixed_view::<3, 3>(0, 0).into_owned();
    let orthonormality = (r.transpose() * r - Matrix3::identity()).abs().max();
    if orthonormality > 1e-6 || r.determinant() < 0.0 {
        return Err(NotRigid::NotARotation);
    }
    let rotation = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(r));
    let translation = Translation3::from(Vector3::new(m[(0, 3)], m[(1, 3)], m[(2, 3)]));
    Ok(Isometry3::from_parts(translation, rotation))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn default_camera() -> StereoCamera {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("models/ecm.toml");
        StereoCamera::load(&path).expect("models/ecm.toml loads")
    }

    #[test]
    fn default_file_matches_design_facts() {
        let cam = default_camera();
        assert_eq!((cam.eye.width, cam.eye.height), (640, 480));
        assert_eq!(cam.eye.fx, 840.0);
        assert_eq!(cam.baseline_m, 0.005);
        // Straight down from 12 cm: the camera's z axis is the world's −z.
        let z_axis = cam.world_from_camera.rotation * Vector3::z();
        assert!((z_axis + Vector3::z()).norm() < 1e-12);
        assert!((cam.world_from_camera.translation.z - 0.12).abs() < 1e-12);
    }

    #[test]
    fn written_camera_file_reads_back_the_same() {
        let cam =
            default_camera().with_world_from_camera(Isometry3::translation(0.01, -0.02, 0.14));
        let back = StereoCamera::from_toml(&cam.to_toml(), Path::new("camera.toml")).unwrap();
        assert_eq!(back, cam);
    }

    #[test]
    fn right_eye_sees_positive_disparity_on_the_same_row() {
        let cam = default_camera();
        let p = Point3::new(0.01, -0.02, 0.12);
        let l = cam.project(Eye::Left, &p).unwrap();
        let r = cam.project(Eye::Right, &p).unwrap();
        assert!((l.y - r.y).abs() < 1e-12);
        assert!((l.x - r.x - cam.disparity_px(0.12)).abs() < 1e-9);
        // The projection matrices say the same.
        for (eye, px) in [(Eye::Left, l), (Eye::Right, r)] {
            let h = cam.projection_matrix(eye) * p.to_homogeneous();
            assert!((h.x / h.z - px.x).abs() < 1e-9 && (h.y / h.z - px.y).abs() < 1e-9);
        }
    }

    #[test]
    fn missing_field_is_named_with_the_file() {
        let text =
            "width = 640\nheight = 480\nfx = 840.0\nfy = 840.0\ncx = 319.5\nbaseline_m = 0.005\n\
                    world_from_camera = [1.0,0,0,0, 0,1,0,0, 0,0,1,0, 0,0,0,1]\n";
        let err = StereoCamera::from_toml(text, Path::new("lab.toml"))
            .unwrap_err()
            .to_string();
        assert!(err.contains("lab.toml") && err.contains("cy"), "{err}");
    }

    #[test]
    fn bad_values_are_named() {
        let good =
            std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("models/ecm.toml"))
                .unwrap();
        let bad_fx = good.replace("fx = 840.0", "fx = -1.0");
        let err = StereoCamera::from_toml(&bad_fx, Path::new("e.toml"))
            .unwrap_err()
            .to_string();
        assert!(err.contains("`fx`") && err.contains("-1"), "{err}");
        for (from, to, field) in [
            ("cx = 319.5", "cx = 99999", "`cx` = 99999"),
            ("cx = 319.5", "cx = -0.5", "`cx` = -0.5"),
            ("cy = 239.5", "cy = 480", "`cy` = 480"),
            ("cy = 239.5", "cy = nan", "`cy` = NaN"),
        ] {
            let err = StereoCamera::from_toml(&good.replace(from, to), Path::new("e.toml"))
                .unwrap_err()
                .to_string();
            assert!(
                err.contains(field) && err.contains("in the image, 0..="),
                "{err}"
            );
        }
        let bad_pose = good.replace("0.0, -1.0,  0.0, 0.0,", "0.0, -2.0,  0.0, 0.0,");
        let err = StereoCamera::from_toml(&bad_pose, Path::new("e.toml"))
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("world_from_camera") && err.contains("orthonormal"),
            "{err}"
        );
    }
}
