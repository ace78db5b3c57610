//! One-pass HSV classification for perception: every pixel's classes at once from three lookup tables
//! (one per channel, a bit per HSV range), with each class's bounding box, so that the masks,
//! morphology and contours of a class only cover the part of the image where it is, plus a margin.
//! The result is the same as one `inRange` per range over the whole image: the bounds are inclusive on
//! each channel, and outside a class's box (widened by more than the morphology reaches) its mask is 0.

use opencv::core::{self, Mat, Rect};
use opencv::prelude::*;

use super::perception_config::PerceptionConfig;
use super::CameraError;

/// At most this many HSV ranges over all classes (a bit each).
const MAX_RANGES: usize = 32;

/// Pixel bounds, inclusive.
#[derive(Debug, Clone, Copy, PartialEq)]
struct PixelBox {
    x_min: i32,
    y_min: i32,
    x_max: i32,
    y_max: i32,
}

/// The lookup tables and the last image's per-pixel range bits and class boxes.
#[derive(Debug)]
pub(crate) struct HsvClassifier {
    hue: [u32; 256],
    saturation: [u32; 256],
    value: [u32; 256],
    /// Per class, the bits of its ranges.
    class_bits: Vec<u32>,
    /// Per pixel of the last image, the ranges it is inside.
    bits: Vec<u32>,
    width: i32,
    boxes: Vec<Option<PixelBox>>,
}

impl HsvClassifier {
    /// The tables for `config`'s classes; `None` if they have more ranges than there are bits.
    pub(crate) fn new(config: &PerceptionConfig) -> Option<Self> {
        let ranges: usize = config.classes.iter().map(|c| c.ranges.len()).sum();
        if ranges > MAX_RANGES {
            return None;
        }
        let (mut hue, mut saturation, mut value) = ([0u32; 256], [0u32; 256], [0u32; 256]);
        let mut class_bits = Vec::with_capacity(config.classes.len());
        let mut bit = 0;
        for class in &config.classes {
            let mut mine = 0u32;
            for range in &class.ranges {
                let b = 1u32 << bit;
                bit += 1;
                mine |= b;
                for (table, channel) in [(&mut hue, 0), (&mut saturation, 1), (&mut value, 2)] {
                    for x in range.lower[channel]..=range.upper[channel] {
                        table[usize::from(x)] |= b;
                    }
                }
            }
            class_bits.push(mine);
        }
        Some(Self {
            hue,
            saturation,
            value,
            boxes: vec![None; class_bits.len()],
            class_bits,
            bits: Vec::new(),
            width: 0,
        })
    }

    /// Classifies every pixel of a continuous `CV_8UC3` HSV image.
    pub(crate) fn classify(&mut self, hsv: &Mat) -> Result<(), CameraError> {
        let width = hsv.cols();
        let data = hsv.data_bytes()?;
        self.width = width;
        self.bits.clear();
        self.bits.extend(data.chunks_exact(3).map(|p| {
            self.hue[usize::from(p[0])]
                & self.saturation[usize::from(p[1])]
                & self.value[usize::from(p[2])]
        }));
        self.boxes.iter_mut().for_each(|b| *b = None);
        for (y, row) in self.bits.chunks_exact(width.max(1) as usize).enumerate() {
            let row_bits = row.iter().fold(0, |a, b| a | b);
            if row_bits == 0 {
                continue;
            }
            for (class, mine) in self.class_bits.iter().enumerate() {
                if row_bits & mine == 0 {
                    continue;
                }
                let first = row.iter().position(|b| b & mine != 0).expect("row has it") as i32;
                let last = row.iter().rposition(|b| b & mine != 0).expect("row has it") as i32;
                let y = y as i32;
                let b = self.boxes[class].get_or_insert(PixelBox {
                    x_min: first,
                    y_min: y,
                    x_max: last,
                    y_max: y,
                });
                b.x_min = b.x_min.min(first);
                b.x_max = b.x_max.max(last);
                b.y_max = y;
            }
        }
        Ok(())
    }

    /// The part of the image to process for `class`: its box widened by `margin_px`, inside
    /// `width` × `height`; `None` if no pixel of the last image is of the class.
    pub(crate) fn region(
        &self,
        class: usize,
        margin_px: i32,
        width: i32,
        height: i32,
    ) -> Option<Rect> {
        let b = self.boxes[class]?;
        let (x0, y0) = ((b.x_min - margin_px).max(0), (b.y_min - margin_px).max(0));
        let (x1, y1) = (
            (b.x_max + margin_px).min(width - 1),
            (b.y_max + margin_px).min(height - 1),
        );
        Some(Rect::new(x0, y0, x1 - x0 + 1, y1 - y0 + 1))
    }

    /// `class`'s mask (255 inside any of its ranges, else 0) over `region`, into `out`.
    pub(crate) fn mask_into(
        &self,
        class: usize,
        region: Rect,
        out: &mut Mat,
    ) -> Result<(), CameraError> {
        // SAFETY: `create` allocates `out` as a continuous CV_8UC1 image (or keeps it when it already
        // is one of this size); every byte is written below before it is read.
        unsafe { out.create_rows_cols(region.height, region.width, core::CV_8UC1)? };
        let mine = self.class_bits[class];
        let bytes = out.data_bytes_mut()?;
        let stride = self.width as usize;
        for (r, out_row) in bytes.chunks_exact_mut(region.width as usize).enumerate() {
            let start = (region.y as usize + r) * stride + region.x as usize;
            let row = &self.bits[start..start + region.width as usize];
            for (o, b) in out_row.iter_mut().zip(row) {
                *o = if b & mine != 0 { 255 } else { 0 };
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use crate::camera::{Perception, PerceptionConfig, Renderer, StereoCamera};
    use crate::world::{SceneConfig, Sim, SimOptions};

    /// The one-pass classes give the very blobs of one `inRange` per range over the whole image, on
    /// rendered debridement and suturing scenes (both eyes, several layouts).
    #[test]
    fn one_pass_blobs_equal_whole_image_in_range_blobs_bit_for_bit() {
        let models = crate::models::models_dir(None);
        let mut compared = 0;
        for scene in ["debridement", "mts"] {
            for seed in 0..3 {
                let layout =
                    SceneConfig::load(&models.join("scenes").join(format!("{scene}.toml")))
                        .unwrap()
                        .layout(seed)
                        .unwrap();
                let shapes = Sim::new(&layout, SimOptions::default())
                    .unwrap()
                    .visual_shapes();
                let camera = StereoCamera::load(&models.join("ecm.toml"))
                    .unwrap()
                    .with_world_from_camera(layout.world_from_camera);
                let frames = Renderer::new(camera.clone()).render(&shapes);
                let config = PerceptionConfig::load(&models.join("perception.toml"))
                    .unwrap()
                    .for_task(layout.task);
                let mut one_pass = Perception::new(camera.clone(), config.clone()).unwrap();
                assert!(one_pass.classifier.is_some());
                let mut per_range = Perception::new(camera, config).unwrap();
                per_range.classifier = None;
                for frame in [&frames.left, &frames.right] {
                    let image = crate::camera::frame_mat(frame).unwrap();
                    let a = one_pass.blobs(&image).unwrap();
                    let b = per_range.blobs(&image).unwrap();
                    assert_eq!(a, b, "{scene} seed {seed}");
                    compared += a.iter().map(Vec::len).sum::<usize>();
                }
                assert_eq!(
                    one_pass.detect_frames(&frames).unwrap(),
                    per_range.detect_frames(&frames).unwrap()
                );
            }
        }
        assert!(compared > 20, "only {compared} blobs compared");
    }
}
