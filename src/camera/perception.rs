//! The perception component (the paper, section IV-A): BGR → HSV, per-class bounds, morphology, contours,
//! moments → centroids, left/right association on epipolar rows, `triangulatePoints` → 3D detections.

use nalgebra::{Point2, Point3};
use opencv::core::{self, Mat, Point, Scalar, Size, Vector};
use opencv::prelude::*;
use opencv::{calib3d, imgproc};

use super::classify::HsvClassifier;
use super::image_io::frame_mat;
use super::model::{Eye, StereoCamera};
use super::perception_config::PerceptionConfig;
use super::render::StereoFrame;
use super::CameraError;

/// What perception reads: an OpenCV image, owned (`Mat`) or borrowed (a view of a rendered frame).
pub trait Image: MatTraitConst + core::ToInputArray {}
impl<T: MatTraitConst + core::ToInputArray> Image for T {}

/// One object found in both eyes.
#[derive(Debug, Clone, PartialEq)]
pub struct Detection {
    /// The class label from the perception file.
    pub label: String,
    /// Triangulated position in the camera (left-eye) frame, metres.
    pub position_camera_m: Point3<f64>,
    /// The same position in the world frame, metres.
    pub position_world_m: Point3<f64>,
    /// Blob centroid in the left image (u right, v down; pixel centres at integers).
    pub left_px: Point2<f64>,
    /// Blob centroid in the right image.
    pub right_px: Point2<f64>,
    /// Contour area of the left blob, pixels.
    pub area_px: f64,
}

/// A class-coloured region of one image.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Blob {
    pub centroid_px: Point2<f64>,
    pub area_px: f64,
}

/// HSV + stereo perception for one camera; holds its OpenCV scratch images between calls.
pub struct Perception {
    camera: StereoCamera,
    config: PerceptionConfig,
    projection_left: Mat,
    projection_right: Mat,
    morphology: Morphology,
    hsv: Mat,
    mask: Mat,
    range_mask: Mat,
    scratch: Mat,
    /// A class region's mask and morphology scratch (with the classifier).
    mask_bytes: Vec<u8>,
    scratch_bytes: Vec<u8>,
    /// Every pixel's classes in one pass; `None` (`cvtColor` and one `inRange` per range over the
    /// whole image) past its range count.
    pub(super) classifier: Option<HsvClassifier>,
}

impl Perception {
    pub fn new(camera: StereoCamera, config: PerceptionConfig) -> Result<Self, CameraError> {
        let projection = |eye| -> Result<Mat, CameraError> {
            let p = camera.projection_matrix(eye);
            let rows: Vec<[f64; 4]> = (0..3)
                .map(|r| [p[(r, 0)], p[(r, 1)], p[(r, 2)], p[(r, 3)]])
                .collect();
            Ok(Mat::from_slice_2d(&rows)?)
        };
        let kernel = |k: i32| {
            imgproc::get_structuring_element(
                imgproc::MORPH_ELLIPSE,
                Size::new(k, k),
                Point::new(-1, -1),
            )
        };
        Ok(Perception {
            projection_left: projection(Eye::Left)?,
            projection_right: projection(Eye::Right)?,
            morphology: Morphology {
                open_kernel_px: config.mask.open_kernel_px,
                close_kernel_px: config.mask.close_kernel_px,
                open_kernel: kernel(config.mask.open_kernel_px)?,
                close_kernel: kernel(config.mask.close_kernel_px)?,
            },
            hsv: Mat::default(),
            mask: Mat::default(),
            range_mask: Mat::default(),
            scratch: Mat::default(),
            mask_bytes: Vec::new(),
            scratch_bytes: Vec::new(),
            classifier: HsvClassifier::new(&config)?,
            camera,
            config,
        })
    }

    pub fn camera(&self) -> &StereoCamera {
        &self.camera
    }

    pub fn config(&self) -> &PerceptionConfig {
        &self.config
    }

    /// Detections in a rendered frame pair (no copy: the frames' buffers are viewed as OpenCV images).
    pub fn detect_frames(&mut self, frames: &StereoFrame) -> Result<Vec<Detection>, CameraError> {
        let (left, right) = (frame_mat(&frames.left)?, frame_mat(&frames.right)?);
        self.detect(&left, &right)
    }

    /// Detections in a BGR image pair (`CV_8UC3`, both of the camera model's size).
    pub fn detect<I: Image>(&mut self, left: &I, right: &I) -> Result<Vec<Detection>, CameraError> {
        let (ls, rs) = (left.size()?, right.size()?);
        if ls != rs {
            return Err(CameraError::PairSizeMismatch {
                left_width: ls.width,
                left_height: ls.height,
                right_width: rs.width,
                right_height: rs.height,
            });
        }
        let k = self.camera.eye;
        for image in [left, right] {
            if image.cols() != k.width as i32
                || image.rows() != k.height as i32
                || image.typ() != core::CV_8UC3
            {
                return Err(CameraError::ImageShape {
                    width: image.cols(),
                    height: image.rows(),
                    channels: image.channels(),
                    expected_width: k.width,
                    expected_height: k.height,
                });
            }
        }
        let left_blobs = self.blobs(left)?;
        let right_blobs = self.blobs(right)?;
        let mut pairs = Vec::new();
        for (class, (l, r)) in left_blobs.iter().zip(&right_blobs).enumerate() {
            pairs.extend(self.associate(l, r).into_iter().map(|(a, b)| (class, a, b)));
        }
        let points = self.triangulate(&pairs)?;
        let world_from_camera = self.camera.world_from_camera;
        let mut detections: Vec<(usize, Detection)> = pairs
            .iter()
            .zip(points)
            .map(|(&(class, l, r), p)| {
                let detection = Detection {
                    label: self.config.classes[class].label.clone(),
                    position_camera_m: p,
                    position_world_m: world_from_camera * p,
                    left_px: l.centroid_px,
                    right_px: r.centroid_px,
                    area_px: l.area_px,
                };
                (class, detection)
            })
            .collect();
        // Deterministic order: class as listed in the file, then image rows top to bottom, then columns.
        detections.sort_by(|(ca, a), (cb, b)| {
            ca.cmp(cb)
                .then(a.left_px.y.total_cmp(&b.left_px.y))
                .then(a.left_px.x.total_cmp(&b.left_px.x))
        });
        Ok(detections.into_iter().map(|(_, d)| d).collect())
    }

    /// Blobs of each class (in the file's class order) in one BGR image. Blobs touching the image border
    /// are dropped: part of the object is out of view, so their centroid is not the object's.
    pub fn blobs(&mut self, bgr: &impl Image) -> Result<Vec<Vec<Blob>>, CameraError> {
        let (width, height) = (bgr.cols(), bgr.rows());
        match &mut self.classifier {
            Some(classifier) => classifier.classify(bgr)?,
            None => imgproc::cvt_color(bgr, &mut self.hsv, imgproc::COLOR_BGR2HSV, 0)?,
        }
        // Beyond this from a class's pixels, its mask stays 0 through opening and closing and no
        // neighbourhood of the morphology reaches past the region processed (both are kernel-wide).
        let margin = self.config.mask.open_kernel_px.max(1)
            + 2 * self.config.mask.close_kernel_px.max(1)
            + 2;
        let mut out = Vec::with_capacity(self.config.classes.len());
        for (index, class) in self.config.classes.iter().enumerate() {
            let contours = match &self.classifier {
                Some(classifier) => match classifier.region(index, margin, width, height) {
                    Some(region) => {
                        // The region's mask and scratch in buffers kept between calls (OpenCV
                        // would allocate a new image per region size).
                        classifier.mask_into(index, region, &mut self.mask_bytes);
                        self.scratch_bytes.resize(self.mask_bytes.len(), 0);
                        let (rows, cols) = (region.height, region.width);
                        let view = Mat::new_rows_cols_with_data_mut::<u8>;
                        let mut mask = view(rows, cols, &mut self.mask_bytes)?;
                        let mut scratch = view(rows, cols, &mut self.scratch_bytes)?;
                        let offset = Point::new(region.x, region.y);
                        self.morphology.contours(&mut mask, &mut scratch, offset)?
                    }
                    None => {
                        out.push(Vec::new());
                        continue;
                    }
                },
                None => {
                    in_range_full(
                        &self.hsv,
                        &class.ranges,
                        [&mut self.mask, &mut self.range_mask, &mut self.scratch],
                    )?;
                    let origin = Point::new(0, 0);
                    self.morphology
                        .contours(&mut self.mask, &mut self.scratch, origin)?
                }
            };
            let mut blobs = Vec::new();
            for contour in contours.iter() {
                let rect = imgproc::bounding_rect(&contour)?;
                if rect.x <= 0
                    || rect.y <= 0
                    || rect.x + rect.width >= width
                    || rect.y + rect.height >= height
                {
                    continue;
                }
                let m = imgproc::moments(&contour, false)?;
                if m.m00 < class.min_area_px || m.m00 <= 0.0 {
                    continue;
                }
                blobs.push(Blob {
                    centroid_px: Point2::new(m.m10 / m.m00, m.m01 / m.m00),
                    area_px: m.m00,
                });
            }
            out.push(blobs);
        }
        Ok(out)
    }

    /// Pairs left and right blobs of one class: same row (within `max_row_diff_px`), disparity within the
    /// depth range, areas within `max_area_ratio` of each other; cheapest pairs first (row difference in
    /// units of the tolerance plus the log area ratio), each blob used once. Ties go to the earlier blobs, so the result is deterministic.
    fn associate(&self, left: &[Blob], right: &[Blob]) -> Vec<(Blob, Blob)> {
        let s = &self.config.stereo;
        let disparity_max = self.camera.disparity_px(s.min_depth_m);
        let disparity_min = self.camera.disparity_px(s.max_depth_m);
        let row_scale = s.max_row_diff_px.max(1e-3);
        let mut candidates = Vec::new();
        for (i, l) in left.iter().enumerate() {
            for (j, r) in right.iter().enumerate() {
                let row_diff = (l.centroid_px.y - r.centroid_px.y).abs();
                let disparity = l.centroid_px.x - r.centroid_px.x;
                let area_ratio = (l.area_px / r.area_px).max(r.area_px / l.area_px);
                if row_diff <= s.max_row_diff_px
                    && (disparity_min..=disparity_max).contains(&disparity)
                    && area_ratio <= s.max_area_ratio
                {
                    let cost = row_diff / row_scale + area_ratio.ln();
                    candidates.push((cost, i, j));
                }
            }
        }
        candidates.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)).then(a.2.cmp(&b.2)));
        let (mut left_used, mut right_used) = (vec![false; left.len()], vec![false; right.len()]);
        let mut pairs = Vec::new();
        for (_, i, j) in candidates {
            if !left_used[i] && !right_used[j] {
                left_used[i] = true;
                right_used[j] = true;
                pairs.push((left[i], right[j]));
            }
        }
        pairs
    }

    /// `cv::triangulatePoints` with the pair's projection matrices → points in the camera frame.
    fn triangulate(&self, pairs: &[(usize, Blob, Blob)]) -> Result<Vec<Point3<f64>>, CameraError> {
        if pairs.is_empty() {
            return Ok(Vec::new());
        }
        let row =
            |f: &dyn Fn(&(usize, Blob, Blob)) -> f64| pairs.iter().map(f).collect::<Vec<f64>>();
        let left = Mat::from_slice_2d(&[row(&|p| p.1.centroid_px.x), row(&|p| p.1.centroid_px.y)])?;
        let right =
            Mat::from_slice_2d(&[row(&|p| p.2.centroid_px.x), row(&|p| p.2.centroid_px.y)])?;
        let mut homogeneous = Mat::default();
        calib3d::triangulate_points(
            &self.projection_left,
            &self.projection_right,
            &left,
            &right,
            &mut homogeneous,
        )?;
        let mut points = Vec::with_capacity(pairs.len());
        for n in 0..pairs.len() as i32 {
            let h = |r: i32| -> Result<f64, CameraError> { Ok(*homogeneous.at_2d::<f64>(r, n)?) };
            let w = h(3)?;
            points.push(Point3::new(h(0)? / w, h(1)? / w, h(2)? / w));
        }
        Ok(points)
    }
}

/// A class mask's opening and closing (elliptic kernels), then its outer contours.
struct Morphology {
    open_kernel_px: i32,
    close_kernel_px: i32,
    open_kernel: Mat,
    close_kernel: Mat,
}

impl Morphology {
    /// Opens and closes `mask` (using `scratch`; the result may end in either), then finds its outer
    /// contours, shifted by `offset` (the mask's place in the image).
    fn contours<M>(
        &self,
        mask: &mut M,
        scratch: &mut M,
        offset: Point,
    ) -> Result<Vector<Vector<Point>>, CameraError>
    where
        M: core::ToInputArray + core::ToOutputArray,
    {
        let border = imgproc::morphology_default_border_value()?;
        let anchor = Point::new(-1, -1);
        for (op, kernel, size) in [
            (imgproc::MORPH_OPEN, &self.open_kernel, self.open_kernel_px),
            (
                imgproc::MORPH_CLOSE,
                &self.close_kernel,
                self.close_kernel_px,
            ),
        ] {
            if size > 1 {
                imgproc::morphology_ex(
                    &*mask,
                    &mut *scratch,
                    op,
                    kernel,
                    anchor,
                    1,
                    core::BORDER_CONSTANT,
                    border,
                )?;
                std::mem::swap(mask, scratch);
            }
        }
        let mut contours = Vector::<Vector<Point>>::new();
        imgproc::find_contours(
            &*mask,
            &mut contours,
            imgproc::RETR_EXTERNAL,
            imgproc::CHAIN_APPROX_SIMPLE,
            offset,
        )?;
        Ok(contours)
    }
}

/// A class's mask over the whole HSV image by one `inRange` per range, into the first of `mats` (the
/// other two are scratch).
fn in_range_full(
    hsv: &Mat,
    ranges: &[super::perception_config::HsvRange],
    mats: [&mut Mat; 3],
) -> Result<(), CameraError> {
    let [mask, range_mask, scratch] = mats;
    for (i, range) in ranges.iter().enumerate() {
        let bound = |b: [u8; 3]| Scalar::new(b[0].into(), b[1].into(), b[2].into(), 0.0);
        let (lower, upper) = (bound(range.lower), bound(range.upper));
        if i == 0 {
            core::in_range(hsv, &lower, &upper, mask)?;
        } else {
            core::in_range(hsv, &lower, &upper, range_mask)?;
            core::bitwise_or(&*mask, &*range_mask, scratch, &core::no_array())?;
            std::mem::swap(mask, scratch);
        }
    }
    Ok(())
}
