//! The sim's endoscope: the camera model of `models/ecm.toml`, placed where the scene puts it, rendering
//! the sim's visual shapes (instruments included) into a stereo pair.

use std::path::Path;

use super::sim_node::Endoscope;
use crate::camera::{CameraError, Renderer, StereoCamera};
use crate::world::sim::Sim;
use crate::world::Layout;

/// Renders the sim with parsurg's software rasterizer.
pub struct RenderedEndoscope {
    renderer: Renderer,
}

impl RenderedEndoscope {
    /// The camera of `ecm_file`, at the layout's `world_from_camera`.
    pub fn new(ecm_file: &Path, layout: &Layout) -> Result<Self, CameraError> {
        let camera = StereoCamera::load(ecm_file)?.with_world_from_camera(layout.world_from_camera);
        Ok(Self {
            renderer: Renderer::new(camera),
        })
    }

    pub fn camera(&self) -> &StereoCamera {
        self.renderer.camera()
    }
}

impl Endoscope for RenderedEndoscope {
    fn render(&mut self, sim: &Sim) -> (u32, u32, Vec<u8>, Vec<u8>) {
        // The renderer keeps its frames (depth and shape index too); the message gets the images.
        let frame = self.renderer.render_view(&sim.visual_shapes());
        (
            frame.left.width,
            frame.left.height,
            frame.left.bgr.clone(),
            frame.right.bgr.clone(),
        )
    }
}

/// The sim's endoscope: `models/ecm.toml` where the layout puts the camera.
pub fn rendered_endoscope(
    models: &Path,
    layout: &Layout,
) -> Result<RenderedEndoscope, CameraError> {
    RenderedEndoscope::new(&models.join("ecm.toml"), layout)
}
