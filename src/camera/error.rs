//! Errors of the camera layer: model files (`ecm.toml`, `perception.toml`), images and OpenCV calls.
//! Every file error names the file and the field; every image error names the image.

use std::path::PathBuf;

/// What can go wrong while loading camera files, reading images or running perception.
#[derive(Debug, thiserror::Error)]
pub enum CameraError {
    #[error("{path}: cannot read: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{path}: field `{field}`: {message}")]
    Parse {
        path: PathBuf,
        field: String,
        message: String,
    },
    #[error("{path}: field `{field}` = {value}: {message}")]
    Invalid {
        path: PathBuf,
        field: String,
        value: String,
        message: String,
    },
    #[error(
        "{path}: cannot read as an image (missing, not an image, or a format OpenCV cannot decode)"
    )]
    UnreadableImage { path: PathBuf },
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

impl CameraError {
    /// A parse error from `toml` + `serde_path_to_error`, naming the deepest field reached.
    pub(crate) fn parse(
        path: &std::path::Path,
        err: serde_path_to_error::Error<toml::de::Error>,
    ) -> Self {
        let field = err.path().to_string();
        let inner = err.into_inner();
        // toml's message already says e.g. "missing field `fx`"; keep its first line only.
        let message = inner.message().lines().next().unwrap_or("").to_owned();
        CameraError::Parse {
            path: path.to_owned(),
            field: if field == "." {
                "(top level)".to_owned()
            } else {
                field
            },
            message,
        }
    }
}
