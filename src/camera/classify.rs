//! One-pass HSV classification for perception: every pixel's classes at once from three lookup tables
//! (one per channel, a bit per HSV range), with each class's bounding box, so that the masks,
//! morphology and contours of a class only cover the part of the image where it is, plus a margin.
//!
//! Only candidate pixels are converted to HSV (by OpenCV's `cvtColor`, gathered into one row): OpenCV
//! gives a pixel's S and V from its largest and smallest of B, G, R alone, so a table over those two,
//! filled at construction by converting every such pair with `cvtColor`, tells which pixels some range
//! could hold; the others (the tissue, the grey instruments) are in no range. The result is the same
//! as one `inRange` per range over the whole converted image: the bounds are inclusive on each channel,
//! and outside a class's box (widened by more than the morphology reaches) its mask is 0.

use opencv::core::{Mat, Point, Rect, Vec3b};
use opencv::imgproc;
use opencv::prelude::*;

use super::perception::Image;
use super::perception_config::{HsvRange, PerceptionConfig};
use super::CameraError;

/// At most this many HSV ranges over all classes (a bit each).
const MAX_RANGES: usize = 32;
/// Bytes (16 pixels) per block of the coarse test that passes over most of an image.
const BLOCK_BYTES: usize = 48;

/// Pixel bounds, inclusive.
#[derive(Debug, Clone, Copy, PartialEq)]
struct PixelBox {
    x_min: i32,
    y_min: i32,
    x_max: i32,
    y_max: i32,
}

impl PixelBox {
    fn add(b: &mut Option<PixelBox>, x: i32, y: i32) {
        let b = b.get_or_insert(PixelBox {
            x_min: x,
            y_min: y,
            x_max: x,
            y_max: y,
        });
        b.x_min = b.x_min.min(x);
        b.x_max = b.x_max.max(x);
        b.y_min = b.y_min.min(y);
        b.y_max = b.y_max.max(y);
    }
}

/// The lookup tables and the last image's classified pixels and class boxes.
#[derive(Debug)]
pub(crate) struct HsvClassifier {
    hue: [u32; 256],
    saturation: [u32; 256],
    value: [u32; 256],
    /// Per class, the bits of its ranges.
    class_bits: Vec<u32>,
    /// Indexed by `max(B, G, R) << 8 | min(B, G, R)`: whether some range holds the S and V that
    /// `cvtColor` gives such a pixel.
    candidate: Box<[bool; 1 << 16]>,
    /// A necessary condition for a candidate, cheap enough for every pixel (`coarse`).
    coarse: Coarse,
    /// The last image's candidate pixels: their positions (x, y) and BGR bytes, then HSV.
    positions: Vec<Point>,
    gathered: Vec<u8>,
    hsv: Mat,
    /// The last image's pixels inside some range: position and the ranges' bits.
    hits: Vec<(Point, u32)>,
    boxes: Vec<Option<PixelBox>>,
}

impl HsvClassifier {
    /// The tables for `config`'s classes; `None` if they have more ranges than there are bits.
    pub(crate) fn new(config: &PerceptionConfig) -> Result<Option<Self>, CameraError> {
        let ranges: Vec<_> = config.classes.iter().flat_map(|c| &c.ranges).collect();
        if ranges.len() > MAX_RANGES {
            return Ok(None);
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
        // Row = max, column = min: the pixel (B, G, R) = (max, min, min), for min <= max.
        let pairs: Vec<Vec3b> = (0..=255u8)
            .flat_map(|max| {
                (0..=255u8).map(move |min| Vec3b::from([max, min.min(max), min.min(max)]))
            })
            .collect();
        let bgr = Mat::new_rows_cols_with_data::<Vec3b>(256, 256, &pairs)?;
        let mut hsv = Mat::default();
        imgproc::cvt_color(&bgr, &mut hsv, imgproc::COLOR_BGR2HSV, 0)?;
        let candidate: Vec<bool> = hsv
            .data_bytes()?
            .chunks_exact(3)
            .enumerate()
            .map(|(i, p)| {
                let (max, min) = (i >> 8, i & 0xff);
                min <= max
                    && ranges.iter().any(|r| {
                        (r.lower[1]..=r.upper[1]).contains(&p[1])
                            && (r.lower[2]..=r.upper[2]).contains(&p[2])
                    })
            })
            .collect();
        let candidate: Box<[bool; 1 << 16]> = candidate
            .into_boxed_slice()
            .try_into()
            .expect("256 x 256 entries");
        let coarse = Coarse::for_candidates(&ranges, &candidate);
        Ok(Some(Self {
            hue,
            saturation,
            value,
            boxes: vec![None; class_bits.len()],
            class_bits,
            candidate,
            coarse,
            positions: Vec::new(),
            gathered: Vec::new(),
            hsv: Mat::default(),
            hits: Vec::new(),
        }))
    }

    /// Classifies every pixel of a `CV_8UC3` BGR image.
    pub(crate) fn classify(&mut self, bgr: &impl Image) -> Result<(), CameraError> {
        if !bgr.is_continuous() {
            return self.classify(&bgr.try_clone()?);
        }
        self.positions.clear();
        self.gathered.clear();
        let row_bytes = 3 * bgr.cols().max(1) as usize;
        for (y, row) in bgr.data_bytes()?.chunks_exact(row_bytes).enumerate() {
            for start in (0..row_bytes).step_by(BLOCK_BYTES) {
                // Each pixel's own bytes are one of the windows the coarse test looks at (past the
                // row's end, bytes of the next row or zeros: a window reaching there only adds a
                // block to the exact test).
                let end = (start + BLOCK_BYTES).min(row_bytes);
                let may_hold = match row.get(start..start + BLOCK_BYTES + 2) {
                    Some(full) => self
                        .coarse
                        .may_hold::<{ BLOCK_BYTES + 2 }>(full.try_into().expect("sized")),
                    None => {
                        let mut padded = [0; BLOCK_BYTES + 2];
                        padded[..row_bytes - start].copy_from_slice(&row[start..]);
                        self.coarse.may_hold(&padded)
                    }
                };
                if !may_hold {
                    continue;
                }
                for (k, p) in row[start..end].chunks_exact(3).enumerate() {
                    let (max, min) = (p[0].max(p[1]).max(p[2]), p[0].min(p[1]).min(p[2]));
                    if self.candidate[usize::from(max) << 8 | usize::from(min)] {
                        self.positions
                            .push(Point::new((start / 3 + k) as i32, y as i32));
                        self.gathered.extend_from_slice(p);
                    }
                }
            }
        }
        self.hits.clear();
        self.boxes.iter_mut().for_each(|b| *b = None);
        if self.positions.is_empty() {
            return Ok(());
        }
        let row =
            Mat::new_rows_cols_with_bytes::<Vec3b>(1, self.positions.len() as i32, &self.gathered)?;
        imgproc::cvt_color(&row, &mut self.hsv, imgproc::COLOR_BGR2HSV, 0)?;
        for (&at, p) in self
            .positions
            .iter()
            .zip(self.hsv.data_bytes()?.chunks_exact(3))
        {
            let bits = self.hue[usize::from(p[0])]
                & self.saturation[usize::from(p[1])]
                & self.value[usize::from(p[2])];
            if bits == 0 {
                continue;
            }
            self.hits.push((at, bits));
            for (class, mine) in self.class_bits.iter().enumerate() {
                if bits & mine != 0 {
                    PixelBox::add(&mut self.boxes[class], at.x, at.y);
                }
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

    /// `class`'s mask (255 inside any of its ranges, else 0) over `region`, row-major into `out`
    /// (resized to the region's area).
    pub(crate) fn mask_into(&self, class: usize, region: Rect, out: &mut Vec<u8>) {
        out.clear();
        out.resize(region.area() as usize, 0);
        let mine = self.class_bits[class];
        for &(at, bits) in &self.hits {
            if bits & mine != 0 && region.contains(at) {
                let (u, v) = ((at.x - region.x) as usize, (at.y - region.y) as usize);
                out[v * region.width as usize + u] = 255;
            }
        }
    }
}

/// A test over three consecutive bytes (`b, g, r` when they are a pixel's): `max >= v_min` and
/// `255 (max - min) >= k max`. OpenCV's S is `255 (max - min) / max` rounded (by a fixed-point
/// reciprocal), so with `k` one below the smallest lower S bound and `v_min` the smallest lower V
/// bound no candidate fails it — which `for_candidates` checks over the whole table. It has no table
/// look-up, so a block's windows are tested together (vectorised); the windows across two pixels
/// only add blocks to the exact test.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Coarse {
    v_min: u8,
    k: u16,
}

impl Coarse {
    fn for_candidates(ranges: &[&HsvRange], candidate: &[bool; 1 << 16]) -> Self {
        let coarse = Coarse {
            v_min: ranges.iter().map(|r| r.lower[2]).min().unwrap_or(0),
            k: ranges
                .iter()
                .map(|r| u16::from(r.lower[1].saturating_sub(1)))
                .min()
                .unwrap_or(0),
        };
        let misses = (0..1usize << 16).any(|i| {
            let (max, min) = ((i >> 8) as u8, i as u8);
            candidate[i] && !coarse.may_hold(&[max, min, min])
        });
        if misses {
            // Never reached with OpenCV's rounding; a test that holds for every pixel stays exact.
            Coarse { v_min: 0, k: 0 }
        } else {
            coarse
        }
    }

    /// Whether a window of three consecutive bytes of `bytes` passes (a fixed size, so that the
    /// loop compiles to a few vector operations).
    #[inline]
    fn may_hold<const N: usize>(&self, bytes: &[u8; N]) -> bool {
        let mut pass = [0u8; N];
        for i in 0..N.saturating_sub(2) {
            let (a, b, c) = (bytes[i], bytes[i + 1], bytes[i + 2]);
            let (max, min) = (a.max(b).max(c), a.min(b).min(c));
            let saturated = 255 * u16::from(max - min) >= self.k * u16::from(max);
            pass[i] = u8::from((max >= self.v_min) & saturated);
        }
        pass.iter().fold(0, |any, &p| any | p) != 0
    }
}

#[cfg(test)]
mod tests {
    use crate::camera::{Perception, PerceptionConfig, Renderer, StereoCamera, StereoFrame};
    use crate::world::arm::{ArmCommand, OperatingState};
    use crate::world::{Layout, SceneConfig, Sim, SimOptions};

    /// Every one of the 2^24 BGR colours, converted with the rest of the image by one `cvtColor` and
    /// looked up in the tables: the classifier (which converts only its candidates, gathered) finds
    /// the very same pixels with the very same range bits — no pixel of some range is left out as
    /// no candidate, nor converted differently in the gathered row.
    #[test]
    fn candidates_and_gathered_conversion_miss_no_pixel_of_any_colour() {
        use super::HsvClassifier;
        use opencv::core::{Mat, Point, Vec3b};
        use opencv::imgproc;
        use opencv::prelude::*;

        let models = crate::models::models_dir(None);
        let config = PerceptionConfig::load(&models.join("perception.toml")).unwrap();
        let mut classifier = HsvClassifier::new(&config).unwrap().unwrap();
        let colours: Vec<Vec3b> = (0..1u32 << 24)
            .map(|i| Vec3b::from([i as u8, (i >> 8) as u8, (i >> 16) as u8]))
            .collect();
        let bgr = Mat::new_rows_cols_with_data::<Vec3b>(4096, 4096, &colours).unwrap();
        let mut hsv = Mat::default();
        imgproc::cvt_color(&bgr, &mut hsv, imgproc::COLOR_BGR2HSV, 0).unwrap();
        let expected: Vec<(Point, u32)> = hsv
            .data_bytes()
            .unwrap()
            .chunks_exact(3)
            .enumerate()
            .map(|(i, p)| {
                let bits = classifier.hue[usize::from(p[0])]
                    & classifier.saturation[usize::from(p[1])]
                    & classifier.value[usize::from(p[2])];
                (Point::new(i as i32 % 4096, i as i32 / 4096), bits)
            })
            .filter(|&(_, bits)| bits != 0)
            .collect();
        classifier.classify(&bgr).unwrap();
        assert!(expected.len() > 100_000, "{}", expected.len());
        assert!(
            classifier.hits == expected,
            "{} hits, {} expected",
            classifier.hits.len(),
            expected.len()
        );
        // Neither the tissue's colour nor grey is a candidate: most of a frame needs no conversion.
        let is_candidate =
            |[b, g, r]: [usize; 3]| classifier.candidate[b.max(g).max(r) << 8 | b.min(g).min(r)];
        assert!(!is_candidate([160, 170, 225]) && !is_candidate([128, 128, 128]));
        // The coarse test is the one derived from the bounds (its fallback passes every pixel).
        assert!(
            classifier.coarse.k >= 99 && classifier.coarse.v_min == 40,
            "{:?}",
            classifier.coarse
        );
    }

    /// Frames of a sim run of `layout` in which both arms swing through the view (and carry their
    /// needles, in suturing): one every 0.5 s from the start.
    fn swinging_frames(layout: &Layout, renderer: &mut Renderer, count: usize) -> Vec<StereoFrame> {
        const SWING: [[f64; 6]; 2] = [
            [0.3, 0.2, 0.10, 0.5, 0.3, -0.3],
            [-0.3, -0.2, 0.12, -0.5, -0.3, 0.3],
        ];
        let mut sim = Sim::new(layout, SimOptions::default()).unwrap();
        let mut next = [0, 1];
        let mut frames = vec![renderer.render(&sim.visual_shapes())];
        for period in 1..count * 50 {
            for (i, n) in next.iter_mut().enumerate() {
                if sim.arm_state(i).operating_state != OperatingState::Busy {
                    let name = sim.arm_names()[i].to_owned();
                    sim.command(&name, ArmCommand::MoveJp(SWING[*n])).unwrap();
                    *n = 1 - *n;
                }
            }
            sim.step().unwrap();
            if period % 50 == 0 {
                frames.push(renderer.render(&sim.visual_shapes()));
            }
        }
        frames
    }

    /// The one-pass classes give the very blobs of one `inRange` per range over the whole image, on
    /// rendered debridement and suturing scenes (both eyes, several layouts, the instruments moving
    /// through the view in one of them).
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
                let camera = StereoCamera::load(&models.join("ecm.toml"))
                    .unwrap()
                    .with_world_from_camera(layout.world_from_camera);
                let mut renderer = Renderer::new(camera.clone());
                let count = if seed == 0 { 8 } else { 1 };
                let config = PerceptionConfig::load(&models.join("perception.toml"))
                    .unwrap()
                    .for_task(layout.task);
                let mut one_pass = Perception::new(camera.clone(), config.clone()).unwrap();
                assert!(one_pass.classifier.is_some());
                let mut per_range = Perception::new(camera, config).unwrap();
                per_range.classifier = None;
                for frames in swinging_frames(&layout, &mut renderer, count) {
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
        }
        assert!(compared > 100, "only {compared} blobs compared");
    }
}
