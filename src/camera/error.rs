//! Errors of the camera layer: model files (`ecm.toml`, `perception.toml`), images and OpenCV calls.
//! Every file error names the file and the field; every image error names the image.

use std::path::PathBuf;

use crate::files::FileError;

/// What can go wrong while loading camera files, reading images or running perception.
#[derive(Debug, thiserror::Error)]
pub enum CameraError {
    /// A camera or perception file that cannot be used (file, line, column, field).
    #[error(transparent)]
    File(#[from] FileError),
    #[error(
        "{path}: cannot read as an image (missing, not an image, or a format OpenCV cannot decode)"
    )]
    UnreadableImage { path: PathBuf },
    #[error("{path}: {what}; parsurg reads 8-bit colour images (OpenCV's BGR) only")]
    NotBgr8 { path: PathBuf, what: String },
    #[error("{path}: the image is {width}×{height} pixels, more than {max} on a side: refused from its header, before decoding")]
    ImageTooLarge {
        path: PathBuf,
        width: u64,
        height: u64,
        max: u32,
    },
    #[error("{path}: cannot write image")]
    UnwritableImage { path: PathBuf },
    #[error("image pair of different sizes: left {left_width}×{left_height}, right {right_width}×{right_height}")]
    PairSizeMismatch {
        left_width: i32,
        left_height: i32,
        right_width: i32,
        right_height: i32,
    },
    #[error("image is {width}×{height} with {channels} channel(s), but the camera model is {expected_width}×{expected_height} BGR")]
    ImageShape {
        width: i32,
        height: i32,
        channels: i32,
        expected_width: u32,
        expected_height: u32,
    },
    #[error("OpenCV: {0}")]
    OpenCv(#[from] opencv::Error),
}
