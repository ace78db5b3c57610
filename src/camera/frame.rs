//! One rendered eye: a BGR image (OpenCV's byte order), its depth buffer and, per pixel, which shape of
//! the drawn list is visible there (ground truth for tests: occlusion, visible area).

/// `shape_index` of a pixel where nothing was drawn.
pub const BACKGROUND: u32 = u32::MAX;

/// A rendered image of `width`×`height` pixels, rows top to bottom.
#[derive(Debug, Clone, PartialEq)]
pub struct Frame {
    pub width: u32,
    pub height: u32,
    /// 3 bytes per pixel, blue-green-red, row-major (OpenCV's `CV_8UC3`).
    pub bgr: Vec<u8>,
    /// Per pixel 1/z in 1/m (perspective-correct, what the z-buffer compares); 0 where nothing was drawn.
    pub(crate) inv_depth: Vec<f32>,
    /// Per pixel the index into the rendered shape list of what is seen there, or [`BACKGROUND`].
    pub shape_index: Vec<u32>,
}

impl Frame {
    /// A frame cleared to the background.
    pub fn new(width: u32, height: u32, background_bgr: [u8; 3]) -> Self {
        let n = width as usize * height as usize;
        let mut frame = Frame {
            width,
            height,
            bgr: vec![0; 3 * n],
            inv_depth: vec![0.0; n],
            shape_index: vec![BACKGROUND; n],
        };
        frame.clear(background_bgr);
        frame
    }

    /// Clears to the background colour, no depth, no shape; resizes if needed.
    pub fn clear_to(&mut self, width: u32, height: u32, background_bgr: [u8; 3]) {
        let n = width as usize * height as usize;
        self.width = width;
        self.height = height;
        self.bgr.resize(3 * n, 0);
        self.inv_depth.resize(n, 0.0);
        self.shape_index.resize(n, BACKGROUND);
        self.clear(background_bgr);
    }

    fn clear(&mut self, background_bgr: [u8; 3]) {
        for px in self.bgr.chunks_exact_mut(3) {
            px.copy_from_slice(&background_bgr);
        }
        self.inv_depth.fill(0.0);
        self.shape_index.fill(BACKGROUND);
    }

    /// Becomes a copy of `other`, reusing the buffers.
    pub fn copy_from(&mut self, other: &Frame) {
        self.width = other.width;
        self.height = other.height;
        self.bgr.clone_from(&other.bgr);
        self.inv_depth.clone_from(&other.inv_depth);
        self.shape_index.clone_from(&other.shape_index);
    }

    fn index(&self, u: u32, v: u32) -> usize {
        v as usize * self.width as usize + u as usize
    }

    /// Depth (z along the optical axis, metres) at a pixel; infinite where nothing was drawn.
    pub fn depth_m(&self, u: u32, v: u32) -> f32 {
        let w = self.inv_depth[self.index(u, v)];
        if w > 0.0 {
            1.0 / w
        } else {
            f32::INFINITY
        }
    }

    /// The whole depth map (metres, row-major; infinite where nothing was drawn).
    pub fn depth_map_m(&self) -> Vec<f32> {
        self.inv_depth
            .iter()
            .map(|&w| if w > 0.0 { 1.0 / w } else { f32::INFINITY })
            .collect()
    }

    /// Depth in whole millimetres for a 16-bit depth image (0 where nothing was drawn or beyond 65.535 m).
    pub fn depth_map_mm_u16(&self) -> Vec<u16> {
        self.inv_depth
            .iter()
            .map(|&w| {
                let mm = if w > 0.0 { 1000.0 / w } else { 0.0 };
                if mm.is_finite() && mm < 65535.5 {
                    mm.round() as u16
                } else {
                    0
                }
            })
            .collect()
    }

    /// The BGR value of a pixel.
    pub fn pixel_bgr(&self, u: u32, v: u32) -> [u8; 3] {
        let i = 3 * self.index(u, v);
        [self.bgr[i], self.bgr[i + 1], self.bgr[i + 2]]
    }

    /// How many pixels show shape `index` of the rendered list.
    pub fn visible_pixels(&self, index: u32) -> usize {
        self.shape_index.iter().filter(|&&s| s == index).count()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cleared_frame_is_background_everywhere() {
        let mut frame = Frame::new(4, 3, [1, 2, 3]);
        assert_eq!(frame.pixel_bgr(3, 2), [1, 2, 3]);
        assert_eq!(frame.depth_m(0, 0), f32::INFINITY);
        assert_eq!(frame.visible_pixels(0), 0);
        frame.inv_depth[5] = 10.0;
        assert_eq!(frame.depth_m(1, 1), 0.1);
        assert_eq!(frame.depth_map_mm_u16()[5], 100);
        frame.clear_to(2, 2, [9, 9, 9]);
        assert_eq!(frame.bgr.len(), 12);
        assert_eq!(frame.depth_map_m(), vec![f32::INFINITY; 4]);
    }
}
