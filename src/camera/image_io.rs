//! Frames to and from image files with OpenCV's codecs: BGR PNGs for the eyes, and 16-bit PNG depth maps
//! in millimetres (0 = nothing seen), the format depth cameras' tools (e.g. OpenCV's rgbd) read.

use std::path::Path;

use opencv::boxed_ref::BoxedRef;
use opencv::core::{self, Mat, Vec3b, Vector, CV_8UC3};
use opencv::imgcodecs;
use opencv::prelude::*;

use super::model::MAX_SIDE_PX;
use super::{CameraError, Frame};

/// Reads an image file as 8-bit BGR; a missing or undecodable file is an error naming it, and so is
/// an image of another kind (greyscale, 16-bit, with alpha: named). A PNG's size is read from its
/// header first, and one larger than the camera files' bound on a side is refused before decoding
/// (a small compressed file can claim gigabytes of pixels). Other formats are decoded by OpenCV
/// (within its own limit of 2³⁰ pixels) and then checked.
pub fn read_bgr(path: &Path) -> Result<Mat, CameraError> {
    let unreadable = || CameraError::UnreadableImage {
        path: path.to_owned(),
    };
    let name = path.to_str().ok_or_else(unreadable)?;
    if !path.is_file() {
        return Err(unreadable());
    }
    let not_bgr8 = |what: String| CameraError::NotBgr8 {
        path: path.to_owned(),
        what,
    };
    let mut head = [0_u8; 26];
    let n = std::fs::File::open(path)
        .and_then(|mut f| read_up_to(&mut f, &mut head))
        .map_err(|_| unreadable())?;
    if let Some(png) = PngHeader::parse(&head[..n]) {
        let max = u64::from(MAX_SIDE_PX);
        if png.width > max || png.height > max {
            return Err(CameraError::ImageTooLarge {
                path: path.to_owned(),
                width: png.width,
                height: png.height,
                max: MAX_SIDE_PX,
            });
        }
        if (png.bit_depth, png.colour_type) != (8, PNG_RGB) {
            return Err(not_bgr8(png.describe()));
        }
    }
    let image = imgcodecs::imread(name, imgcodecs::IMREAD_UNCHANGED).map_err(|_| unreadable())?;
    if image.empty() {
        return Err(unreadable());
    }
    if image.typ() != CV_8UC3 {
        let bits = match image.depth() {
            core::CV_8U | core::CV_8S => 8,
            core::CV_16U | core::CV_16S | core::CV_16F => 16,
            _ => 32,
        };
        let kind = match image.channels() {
            1 => "greyscale".to_owned(),
            2 => "greyscale with alpha".to_owned(),
            4 => "colour with alpha (BGRA)".to_owned(),
            3 => "colour".to_owned(),
            c => format!("{c}-channel"),
        };
        return Err(not_bgr8(format!("a {bits}-bit {kind} image")));
    }
    Ok(image)
}

/// Reads as much of `buf` as the file has.
fn read_up_to(file: &mut std::fs::File, buf: &mut [u8]) -> std::io::Result<usize> {
    use std::io::Read;
    let mut n = 0;
    while n < buf.len() {
        match file.read(&mut buf[n..])? {
            0 => break,
            k => n += k,
        }
    }
    Ok(n)
}

/// PNG colour type 2: truecolour (OpenCV decodes it to BGR).
const PNG_RGB: u8 = 2;

/// What a PNG's IHDR chunk says (PNG spec 11.2.2), read without decoding.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct PngHeader {
    width: u64,
    height: u64,
    bit_depth: u8,
    colour_type: u8,
}

impl PngHeader {
    /// The header, if `head` (the file's first 26 bytes) starts a PNG.
    fn parse(head: &[u8]) -> Option<Self> {
        const SIGNATURE: [u8; 8] = [0x89, b'P', b'N', b'G', b'\r', b'\n', 0x1a, b'\n'];
        if head.len() < 26 || head[..8] != SIGNATURE || &head[12..16] != b"IHDR" {
            return None;
        }
        let be = |at: usize| u64::from(u32::from_be_bytes(head[at..at + 4].try_into().unwrap()));
        Some(Self {
            width: be(16),
            height: be(20),
            bit_depth: head[24],
            colour_type: head[25],
        })
    }

    /// "a 16-bit greyscale PNG", "an 8-bit RGBA PNG", …
    fn describe(&self) -> String {
        let kind = match self.colour_type {
            0 => "greyscale",
            2 => "colour",
            3 => "palette",
            4 => "greyscale with alpha",
            6 => "colour with alpha (RGBA)",
            _ => "unknown colour type",
        };
        let article = if self.bit_depth == 8 { "an" } else { "a" };
        format!("{article} {}-bit {kind} PNG", self.bit_depth)
    }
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
    fn images_that_are_not_8_bit_bgr_are_refused_naming_what_they_are() {
        let dir = tempfile::tempdir().unwrap();
        let frame = Frame::new(8, 6, [1, 2, 3]);
        let depth = dir.path().join("depth.png");
        write_depth_mm_png(&depth, &frame).unwrap();
        let grey = dir.path().join("grey.png");
        let g =
            Mat::new_rows_cols_with_default(6, 8, core::CV_8UC1, core::Scalar::all(9.0)).unwrap();
        write(&grey, &g).unwrap();
        let bgra = dir.path().join("bgra.png");
        let a =
            Mat::new_rows_cols_with_default(6, 8, core::CV_8UC4, core::Scalar::all(9.0)).unwrap();
        write(&bgra, &a).unwrap();
        let grey16_tiff = dir.path().join("grey16.tiff");
        let t =
            Mat::new_rows_cols_with_default(6, 8, core::CV_16UC1, core::Scalar::all(9.0)).unwrap();
        write(&grey16_tiff, &t).unwrap();
        for (file, what) in [
            (&depth, "a 16-bit greyscale PNG"),
            (&grey, "an 8-bit greyscale PNG"),
            (&bgra, "an 8-bit colour with alpha (RGBA) PNG"),
            (&grey16_tiff, "a 16-bit greyscale image"),
        ] {
            let e = read_bgr(file).unwrap_err().to_string();
            assert!(e.contains(what) && e.contains("8-bit colour"), "{e}");
        }
    }

    #[test]
    fn a_png_claiming_more_pixels_than_the_bound_is_refused_from_its_header() {
        let dir = tempfile::tempdir().unwrap();
        // A real PNG one pixel wider than the bound (small to write and to compress).
        let wide = dir.path().join("wide.png");
        let w = Mat::new_rows_cols_with_default(
            1,
            MAX_SIDE_PX as i32 + 1,
            CV_8UC3,
            core::Scalar::all(0.0),
        )
        .unwrap();
        write(&wide, &w).unwrap();
        // A header claiming 100000 × 100000 (30 GB of BGR) and no pixel data: never decoded.
        let bomb = dir.path().join("bomb.png");
        let mut bytes = std::fs::read(&wide).unwrap()[..33].to_vec();
        bytes[16..20].copy_from_slice(&100_000_u32.to_be_bytes());
        bytes[20..24].copy_from_slice(&100_000_u32.to_be_bytes());
        std::fs::write(&bomb, &bytes).unwrap();
        for (file, size) in [(&wide, "8193×1"), (&bomb, "100000×100000")] {
            let e = read_bgr(file).unwrap_err();
            assert!(matches!(e, CameraError::ImageTooLarge { .. }), "{e}");
            assert!(e.to_string().contains(size), "{e}");
        }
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
