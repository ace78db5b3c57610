//! The endoscope: a stereo camera model, a software renderer of the world's visual shapes for both eyes,
//! and HSV perception with OpenCV that turns a frame pair into 3D detections.

mod error;
mod frame;
mod mesh;
mod model;
mod raster;
mod render;

pub use error::CameraError;
pub use frame::{Frame, BACKGROUND};
pub use mesh::{tessellate, Mesh};
pub use model::{isometry_from_row_major, Eye, Intrinsics, StereoCamera};
pub use render::{Renderer, StereoFrame, BACKGROUND_BGR};
