//! Frames to and from image files with OpenCV's codecs: BGR PNGs for the eyes, and 16-bit PNG depth maps
//! in millimetres (0 = nothing seen), the format depth cameras' tools (e.g. OpenCV's rgbd) read.

use std::path::Path;

use opencv::boxed_ref::BoxedRef;
use opencv::core::{self, Mat, Vec3b, Vector, CV_8UC3};
use opencv::imgcodecs;
use opencv::prelude::*;

use super::{CameraError, Frame};

/// Reads an image file as 8-bit BGR; a missing or undecodable file is an error naming it.
pub fn read_bgr(path: &Path) -> Result<Mat, CameraError> {
    let unreadable = || CameraError::UnreadableImage {
        path: path.to_owned(),
    };
    let name = path.to_str().ok_or_else(unreadable)?;
    if !path.is_file() {
        return Err(unreadable());
    }
    let image = imgcodecs::imread(name, imgcodecs::IMREAD_COLOR).map_err(|_| unreadable())?;
    if image.empty() || image.typ() != CV_8UC3 {
        return Err(unreadable());
    }
    Ok(image)
}

/// Writes a frame's BGR image (PNG when the name ends in `.png`).
pub fn write_bgr(path: &Path, frame: &Frame) -> Result<(), CameraError> {
    write(path, &frame_mat(frame)?)
}

/// A frame's BGR buffer viewed (not copied) as an OpenCV `CV_8UC3` image.
pub fn frame_mat(frame: &Frame) -> Result<BoxedRef<'_, Mat>, CameraError> {
    Ok(Mat::new_rows_cols_with_bytes::<Vec3b>(
        frame.height as i32,
        frame.width as i32,
        &frame.bgr,
    )?)
}

/// Writes a frame's depth map as a 16-bit single-channel PNG of whole millimetres (0 = background).
pub fn write_depth_mm_png(path: &Path, frame: &Frame) -> Result<(), CameraError> {
    let depth = frame.depth_map_mm_u16();
    let image =
        Mat::new_rows_cols_with_data::<u16>(frame.height as i32, frame.width as i32, &depth)?;
    write(path, &image)
}

fn write(path: &Path, image: &impl core::ToInputArray) -> Result<(), CameraError> {
    let unwritable = || CameraError::UnwritableImage {
        path: path.to_owned(),
    };
    let name = path.to_str().ok_or_else(unwritable)?;
    match imgcodecs::imwrite(name, image, &Vector::new()) {
        Ok(true) => Ok(()),
        _ => Err(unwritable()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn png_round_trip_keeps_every_byte() {
        let dir = tempfile::tempdir().unwrap();
        let mut frame = Frame::new(8, 6, [1, 2, 3]);
        frame.bgr[5] = 200;
        frame.inv_depth[7] = 1.0 / 0.123;
        let png = dir.path().join("left.png");
        write_bgr(&png, &frame).unwrap();
        let back = read_bgr(&png).unwrap();
        assert_eq!(back.data_bytes().unwrap(), &frame.bgr[..]);
        let depth = dir.path().join("depth.png");
        write_depth_mm_png(&depth, &frame).unwrap();
        let d = imgcodecs::imread(depth.to_str().unwrap(), imgcodecs::IMREAD_UNCHANGED).unwrap();
        assert_eq!(*d.at_2d::<u16>(0, 7).unwrap(), 123);
        assert_eq!(*d.at_2d::<u16>(0, 6).unwrap(), 0);
    }

    #[test]
    fn unreadable_files_are_named() {
        let dir = tempfile::tempdir().unwrap();
        let missing = dir.path().join("nope.png");
        assert!(read_bgr(&missing)
            .unwrap_err()
            .to_string()
            .contains("nope.png"));
        let junk = dir.path().join("junk.png");
        std::fs::write(&junk, b"not an image").unwrap();
        assert!(read_bgr(&junk)
            .unwrap_err()
            .to_string()
            .contains("junk.png"));
    }
}
