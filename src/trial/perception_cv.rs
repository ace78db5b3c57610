//! The perception component's computation: OpenCV HSV perception (`camera::Perception`) on the BGR
//! images of an `ECM/stereo` message.

use opencv::core::{Mat, Vec3b};
use opencv::prelude::*;

use super::perception_node::{Found, Perceive};
use crate::camera::{PerceptionConfig, StereoCamera};
use crate::world::Task;

/// `camera::Perception` for one task's classes.
pub struct OpenCvPerception {
    inner: crate::camera::Perception,
}

impl OpenCvPerception {
    pub fn new(camera: StereoCamera, config: PerceptionConfig, task: Task) -> Result<Self, String> {
        let inner = crate::camera::Perception::new(camera, config.for_task(task))
            .map_err(|e| e.to_string())?;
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
    ) -> Result<Vec<Found>, String> {
        let mat = |bytes: &[u8]| -> Result<Mat, String> {
            Mat::new_rows_cols_with_bytes::<Vec3b>(height as i32, width as i32, bytes)
                .and_then(|m| m.try_clone())
                .map_err(|e| e.to_string())
        };
        let (l, r) = (mat(left)?, mat(right)?);
        let found = self.inner.detect(&l, &r).map_err(|e| e.to_string())?;
        Ok(found
            .into_iter()
            .map(|d| Found {
                label: d.label,
                position_camera_m: [
                    d.position_camera_m.x,
                    d.position_camera_m.y,
                    d.position_camera_m.z,
                ],
                position_world_m: [
                    d.position_world_m.x,
                    d.position_world_m.y,
                    d.position_world_m.z,
                ],
                left_px: [d.left_px.x, d.left_px.y],
                right_px: [d.right_px.x, d.right_px.y],
                area_px: d.area_px,
            })
            .collect())
    }
}
