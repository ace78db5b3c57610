//! The perception component's computation: OpenCV HSV perception (`camera::Perception`) on the BGR
//! images of an `ECM/stereo` message.

use opencv::core::{Mat, Vec3b};

use super::perception_node::Perceive;
use std::path::Path;

use crate::camera::{CameraError, PerceptionConfig, StereoCamera};
use crate::world::Layout;
use crate::world::Task;

/// `camera::Perception` for one task's classes.
pub struct OpenCvPerception {
    inner: crate::camera::Perception,
}

impl OpenCvPerception {
    pub fn new(
        camera: StereoCamera,
        config: PerceptionConfig,
        task: Task,
    ) -> Result<Self, CameraError> {
        let inner = crate::camera::Perception::new(camera, config.for_task(task))?;
        Ok(Self { inner })
    }
}

impl Perceive for OpenCvPerception {
    fn perceive(
        &mut self,
        width: u32,
        height: u32,
        left: &[u8],
        right: &[u8],
    ) -> Result<Vec<crate::camera::Detection>, CameraError> {
        // Views of the message's bytes, not copies.
        let mat =
            |bytes| Mat::new_rows_cols_with_bytes::<Vec3b>(height as i32, width as i32, bytes);
        let (l, r) = (mat(left)?, mat(right)?);
        self.inner.detect(&l, &r)
    }
}

/// OpenCV perception with `models/ecm.toml`'s camera (placed by the layout) and `models/perception.toml`.
pub fn opencv_perception(models: &Path, layout: &Layout) -> Result<OpenCvPerception, CameraError> {
    let camera = crate::camera::StereoCamera::load(&models.join("ecm.toml"))?
        .with_world_from_camera(layout.world_from_camera);
    let cfg = crate::camera::PerceptionConfig::load(
        &crate::camera::PerceptionConfig::default_path(models),
    )?;
    OpenCvPerception::new(camera, cfg, layout.task)
}
