//! The endoscope: a stereo camera model, a software renderer of the world's visual shapes for both eyes,
//! and HSV perception with OpenCV that turns a frame pair into 3D detections.

mod classify;
mod error;
mod frame;
mod image_io;
mod mesh;
mod model;
mod perception;
mod perception_config;
mod raster;
mod render;
mod still;
mod undo;

pub use error::CameraError;
pub use frame::{Frame, BACKGROUND};
pub use image_io::{frame_mat, read_bgr, write_bgr, write_depth_mm_png};
pub use mesh::{tessellate, Mesh};
pub use model::{isometry_from_row_major, Eye, Intrinsics, NotRigid, StereoCamera};
pub use perception::{Blob, Detection, Image, Perception};
pub use perception_config::{ClassBounds, HsvRange, MaskParams, PerceptionConfig, StereoParams};
pub use render::{Renderer, StereoFrame, BACKGROUND_BGR};
