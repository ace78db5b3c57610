//! The renderer's still layer: each eye's frame of the shapes that have not moved between renders,
//! kept so that a render draws only what moves (instruments, carried pieces, needles) over it.
//!
//! Exactness: a pixel of a frame drawn in list order keeps the nearest fragment, ties going to the
//! shape earliest in the list (`raster::DepthTest`), and a fragment's values depend only on its
//! triangle and the camera. So the frame of the still shapes, with the others drawn over it under
//! `DepthTest::OutOfOrder`, is the full render bit for bit — provided the layer's shapes are still the
//! very shapes at the same list positions. [`StillLayer::update`] checks that on every render by the
//! bits of each shape's pose, geometry and colour, and redraws the layer when one differs.

use super::mesh::shape_key;
use super::render::StereoFrame;
use super::Frame;
use crate::world::VisualShape;

/// Everything of a shape that its pixels depend on, as bits: its pose (translation, unit quaternion),
/// its geometry and its colour (names and classes are not drawn).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct DrawKey {
    pose_bits: [u64; 7],
    shape: (u8, [u64; 3]),
    color_rgb: [u8; 3],
}

impl DrawKey {
    pub(crate) fn of(visual: &VisualShape) -> Self {
        let t = visual.world_from_shape.translation.vector;
        let q = visual.world_from_shape.rotation.coords;
        DrawKey {
            pose_bits: [t.x, t.y, t.z, q.x, q.y, q.z, q.w].map(f64::to_bits),
            shape: shape_key(&visual.shape),
            color_rgb: visual.color_rgb,
        }
    }
}

/// The still layer and what the renderer has seen move.
#[derive(Debug)]
pub(crate) struct StillLayer {
    /// The shapes of the last render, by list position.
    previous: Vec<DrawKey>,
    /// Per list position: the shape there differed between two renders. Such a position never joins
    /// the layer again, so a shape that moves now and then costs one redraw, not one per move.
    moved: Vec<bool>,
    /// The shapes drawn into `frames`, in list order, with their list positions.
    drawn: Vec<(usize, DrawKey)>,
    /// Per list position of the current render: its shape is in the layer.
    pub(crate) members: Vec<bool>,
    /// The layer's frames (cleared when `drawn` is empty); between renders, with the last render's
    /// moving shapes drawn over them, which the renderer undoes first.
    pub(crate) frames: StereoFrame,
}

impl Default for StillLayer {
    fn default() -> Self {
        let empty = || Frame::new(0, 0, [0; 3]);
        StillLayer {
            previous: Vec::new(),
            moved: Vec::new(),
            drawn: Vec::new(),
            members: Vec::new(),
            frames: StereoFrame {
                left: empty(),
                right: empty(),
            },
        }
    }
}

/// What a render must do with the layer.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Layer {
    /// Its frames hold the members as they are now.
    Reuse,
    /// The members changed: draw them into cleared frames.
    Redraw,
    /// No member: the frames are cleared.
    Empty,
}

impl StillLayer {
    /// Takes in the shapes of a render (their keys, in list order) and says what to do with the layer;
    /// `members` then marks the shapes it holds (the rest are to be drawn over it).
    pub(crate) fn update(&mut self, keys: &[DrawKey]) -> Layer {
        if self.moved.len() < keys.len() {
            self.moved.resize(keys.len(), false);
        }
        for (key, (last, moved)) in keys.iter().zip(self.previous.iter().zip(&mut self.moved)) {
            if last != key {
                *moved = true;
            }
        }
        let valid =
            !self.drawn.is_empty() && self.drawn.iter().all(|(i, k)| keys.get(*i) == Some(k));
        let layer = if valid {
            Layer::Reuse
        } else {
            // Seen unchanged at least once (a position new in this render waits for the next).
            let seen = self.previous.len().min(keys.len());
            self.drawn = (0..seen)
                .filter(|&i| !self.moved[i])
                .map(|i| (i, keys[i]))
                .collect();
            if self.drawn.is_empty() {
                Layer::Empty
            } else {
                Layer::Redraw
            }
        };
        self.members.clear();
        self.members.resize(keys.len(), false);
        for &(i, _) in &self.drawn {
            self.members[i] = true;
        }
        self.previous.clear();
        self.previous.extend_from_slice(keys);
        layer
    }

    /// How many shapes the layer holds.
    pub(crate) fn len(&self) -> usize {
        self.drawn.len()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::world::Shape;
    use nalgebra::{Isometry3, Translation3};

    fn key(x: f64) -> DrawKey {
        DrawKey::of(&VisualShape {
            name: "s".into(),
            class: None,
            world_from_shape: Isometry3::from_parts(
                Translation3::new(x, 0.0, 0.0),
                Default::default(),
            ),
            shape: Shape::Sphere { radius_m: 0.001 },
            color_rgb: [1, 2, 3],
        })
    }

    #[test]
    fn a_shape_joins_once_still_and_leaves_for_good_when_it_moves() {
        let mut layer = StillLayer::default();
        // First render: nothing is known to be still.
        assert_eq!(layer.update(&[key(0.0), key(1.0), key(7.0)]), Layer::Empty);
        // The second shape moved, the others did not.
        assert_eq!(layer.update(&[key(0.0), key(2.0), key(7.0)]), Layer::Redraw);
        assert_eq!(layer.members, [true, false, true]);
        assert_eq!(layer.update(&[key(0.0), key(3.0), key(7.0)]), Layer::Reuse);
        // The second stops: it stays out (it moved once); a fourth shape appears: out until seen again.
        let four = [key(0.0), key(3.0), key(7.0), key(9.0)];
        assert_eq!(layer.update(&four), Layer::Reuse);
        assert_eq!(layer.members, [true, false, true, false]);
        // The first moves: the layer is redrawn with what was seen and never moved.
        let moved = [key(5.0), key(3.0), key(7.0), key(9.0)];
        assert_eq!(layer.update(&moved), Layer::Redraw);
        assert_eq!(layer.members, [false, false, true, true]);
        assert_eq!(layer.len(), 2);
        // -0.0 and 0.0 are different bits, so a different pose.
        assert_ne!(key(0.0), key(-0.0));
        // The list shrinks under a member: nothing left that never moved.
        assert_eq!(layer.update(&[key(5.0)]), Layer::Empty);
        assert_eq!(layer.len(), 0);
    }
}
