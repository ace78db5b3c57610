//! The throws of a wound as perception sees them: blue entry/exit marks gathered over looks, paired
//! across the wound into throws and ordered along it from one end (the paper's Fig. 6, III-B).

use nalgebra::{Matrix2, Point3, Vector2, Vector3};

use super::view::Detection;
use crate::world::Throw;

/// Perception's label for an entry or exit mark (models/perception.toml).
pub const MARK_LABEL: &str = "throw_mark";
/// Two sightings this close (m) are one mark. Chosen: 3 mm, well below the scene's 12–16 mm spacing
/// of throws (models/SOURCES.md) and its 14 mm bite, far above the sub-millimetre spread of one mark's sightings.
pub const SAME_MARK_M: f64 = 0.003;
/// An entry and an exit mark are one throw if they lie this close (m) along the wound. Chosen: 5 mm,
/// a third of the 14 mm spacing: marks of one throw lie straight across the wound from each other.
pub const SAME_THROW_ALONG_M: f64 = 0.005;

/// Fewer than two throw marks seen: no wound to pair them across.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("perception has seen {seen} throw mark(s); a wound needs at least two")]
pub struct TooFewMarks {
    pub seen: usize,
}

/// One mark: where it was seen most whole (the largest blob; an instrument over a mark hides part of
/// it and shifts the centroid of what is left).
#[derive(Debug, Clone, PartialEq)]
struct Mark {
    position: Point3<f64>,
    area_px: f64,
}

/// One throw along the wound: its marks, where seen (an instrument may hide one of them).
#[derive(Debug, Clone, PartialEq)]
pub struct ThrowSlot {
    /// Position along the wound (m) from the marks' centroid, growing away from the first end.
    pub along_m: f64,
    pub entry: Option<Point3<f64>>,
    pub exit: Option<Point3<f64>>,
}

impl ThrowSlot {
    /// The throw, if both marks were seen (`id` counts from 1 at the first end).
    pub fn throw(&self, id: usize) -> Option<Throw> {
        Some(Throw {
            id,
            entry: self.entry?,
            exit: self.exit?,
        })
    }
}

/// Every mark seen so far (the tissue does not move during a trial).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ThrowMarks {
    marks: Vec<Mark>,
    /// The camera's (left eye's) position and the tissue surface's height, if known: marks are
    /// drawn on the surface, so each is put where the eye's ray through it meets the surface.
    surface: Option<(Point3<f64>, f64)>,
}

impl ThrowMarks {
    /// Marks on a surface at `surface_height_m`, seen from an eye at `eye_world`. Stereo places a
    /// mark well along the image plane but only to ~1 mm in depth (a tenth of a pixel of disparity at
    /// 14 cm, the camera of models/SOURCES.md); the error lies along the eye's ray, which the surface cuts exactly.
    pub fn on_surface(eye_world: Point3<f64>, surface_height_m: f64) -> Self {
        Self {
            marks: Vec::new(),
            surface: Some((eye_world, surface_height_m)),
        }
    }

    fn place(&self, seen: &Point3<f64>) -> Point3<f64> {
        match self.surface {
            Some((eye, z)) if (seen.z - eye.z).abs() > 1e-9 => {
                let t = (z - eye.z) / (seen.z - eye.z);
                eye + (seen - eye) * t
            }
            _ => *seen,
        }
    }

    /// Takes in the marks of one set of detections.
    pub fn add(&mut self, detections: &[Detection]) {
        for d in detections.iter().filter(|d| d.label == MARK_LABEL) {
            let seen = Mark {
                position: self.place(&d.position_world),
                area_px: d.area_px,
            };
            match self
                .marks
                .iter_mut()
                .find(|m| (m.position - seen.position).norm() < SAME_MARK_M)
            {
                Some(m) if seen.area_px >= m.area_px => *m = seen,
                Some(_) => {}
                None => self.marks.push(seen),
            }
        }
    }

    pub fn len(&self) -> usize {
        self.marks.len()
    }

    pub fn is_empty(&self) -> bool {
        self.marks.is_empty()
    }

    /// Where `point` (xy) lies along the wound, as [`ThrowSlot::along_m`] does: from the marks'
    /// centroid, growing away from the end nearer `first_end`.
    pub fn along_of(
        &self,
        point: &Point3<f64>,
        first_end: &Point3<f64>,
    ) -> Result<f64, TooFewMarks> {
        let (mean, along) = self.wound_axis(first_end)?;
        Ok((point.xy().coords - mean).dot(&along))
    }

    /// The marks' centroid and the wound's direction (their principal axis), pointing away from the
    /// end nearer `first_end`.
    fn wound_axis(
        &self,
        first_end: &Point3<f64>,
    ) -> Result<(Vector2<f64>, Vector2<f64>), TooFewMarks> {
        if self.marks.len() < 2 {
            return Err(TooFewMarks {
                seen: self.marks.len(),
            });
        }
        let n = self.marks.len() as f64;
        let mean = self
            .marks
            .iter()
            .fold(Vector2::zeros(), |s, m| s + m.position.xy().coords)
            / n;
        let mut cov = Matrix2::zeros();
        for m in &self.marks {
            let d = m.position.xy().coords - mean;
            cov += d * d.transpose();
        }
        let eigen = cov.symmetric_eigen();
        let k = if eigen.eigenvalues[0] >= eigen.eigenvalues[1] {
            0
        } else {
            1
        };
        let mut along: Vector2<f64> = eigen.eigenvectors.column(k).into_owned().normalize();
        // Grow away from the first end.
        if along.dot(&(first_end.xy().coords - mean)) > 0.0 {
            along = -along;
        }
        Ok((mean, along))
    }

    /// The throws, ordered along the wound starting at the end nearer `first_end` (xy). The wound's
    /// direction is the marks' principal axis; entries lie on its −y side, exits on its +y side (the
    /// scenes' convention, models/scenes/mts.toml `[throws]`). Errors if fewer than two marks were seen.
    pub fn slots(&self, first_end: &Point3<f64>) -> Result<Vec<ThrowSlot>, TooFewMarks> {
        let (mean, along) = self.wound_axis(first_end)?;
        let across = Vector3::z().cross(&Vector3::new(along.x, along.y, 0.0));
        let mut across = Vector2::new(across.x, across.y);
        if across.y < 0.0 {
            across = -across;
        }
        let mut entries = Vec::new();
        let mut exits = Vec::new();
        for m in &self.marks {
            let d = m.position.xy().coords - mean;
            let s = d.dot(&along);
            if d.dot(&across) < 0.0 {
                entries.push((s, m.position));
            } else {
                exits.push((s, m.position));
            }
        }
        let mut slots: Vec<ThrowSlot> = Vec::new();
        for (s, p) in entries {
            slots.push(ThrowSlot {
                along_m: s,
                entry: Some(p),
                exit: None,
            });
        }
        // Each exit joins the entry straight across from it, if one is free; else it stands alone.
        exits.sort_by(|a, b| a.0.total_cmp(&b.0));
        for (s, p) in exits {
            let best = slots
                .iter()
                .enumerate()
                .filter(|(_, t)| t.exit.is_none() && t.entry.is_some())
                .map(|(i, t)| (i, (t.along_m - s).abs()))
                .filter(|(_, d)| *d < SAME_THROW_ALONG_M)
                .min_by(|a, b| a.1.total_cmp(&b.1));
            match best {
                Some((i, _)) => {
                    let t = &mut slots[i];
                    t.along_m = 0.5 * (t.along_m + s);
                    t.exit = Some(p);
                }
                None => slots.push(ThrowSlot {
                    along_m: s,
                    entry: None,
                    exit: Some(p),
                }),
            }
        }
        slots.sort_by(|a, b| a.along_m.total_cmp(&b.along_m));
        Ok(slots)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn mark(x: f64, y: f64, area_px: f64) -> Detection {
        Detection {
            label: MARK_LABEL.into(),
            position_world: Point3::new(x, y, 0.0),
            area_px,
        }
    }

    /// Six throws 14 mm apart, bite 14 mm, the wound turned by `angle` about the origin.
    fn wound(angle: f64) -> Vec<(Point3<f64>, Point3<f64>)> {
        let (s, c) = angle.sin_cos();
        let turn = |x: f64, y: f64| Point3::new(c * x - s * y, s * x + c * y, 0.0);
        (0..6)
            .map(|k| {
                let x = 0.035 - 0.014 * k as f64;
                (turn(x, -0.007), turn(x, 0.007))
            })
            .collect()
    }

    fn detections(throws: &[(Point3<f64>, Point3<f64>)]) -> Vec<Detection> {
        throws
            .iter()
            .flat_map(|(e, x)| [mark(e.x, e.y, 58.0), mark(x.x, x.y, 58.0)])
            .collect()
    }

    #[test]
    fn marks_pair_across_the_wound_in_order_from_the_first_end() {
        for angle in [-0.26, 0.0, 0.26] {
            let truth = wound(angle);
            let mut marks = ThrowMarks::default();
            marks.add(&detections(&truth));
            let slots = marks.slots(&Point3::new(0.08, 0.0, 0.1)).unwrap();
            assert_eq!(slots.len(), 6);
            for (slot, (entry, exit)) in slots.iter().zip(&truth) {
                assert_eq!(slot.entry, Some(*entry), "angle {angle}");
                assert_eq!(slot.exit, Some(*exit), "angle {angle}");
            }
            // From the other end, the same throws reversed.
            let back = marks.slots(&Point3::new(-0.08, 0.0, 0.1)).unwrap();
            assert_eq!(back[0].entry, Some(truth[5].0));
        }
    }

    #[test]
    fn a_hidden_mark_leaves_its_throw_incomplete_until_seen() {
        let truth = wound(0.1);
        let mut seen = detections(&truth);
        seen.remove(7); // throw 4's exit
        let mut marks = ThrowMarks::default();
        marks.add(&seen);
        let first = Point3::new(0.08, 0.0, 0.1);
        let slots = marks.slots(&first).unwrap();
        assert_eq!(slots.len(), 6);
        assert_eq!(slots[3].exit, None);
        assert!(slots[3].throw(4).is_none());
        // A later look that sees it completes the throw; marks seen before are kept.
        marks.add(&detections(&truth[3..4]));
        let slots = marks.slots(&first).unwrap();
        assert_eq!(slots[3].throw(4).unwrap().exit, truth[3].1);
        assert_eq!(marks.len(), 12);
    }

    #[test]
    fn a_mark_seen_off_the_surface_is_put_on_it_along_the_eye_ray() {
        let eye = Point3::new(0.0, 0.0, 0.14);
        let mut marks = ThrowMarks::on_surface(eye, 0.0);
        let truth = Point3::new(0.035, -0.007, 0.0);
        // 0.9 mm too high, along the ray from the eye.
        let seen = eye + (truth - eye) * (1.0 - 0.0009 / 0.14);
        marks.add(&[Detection {
            label: MARK_LABEL.into(),
            position_world: seen,
            area_px: 58.0,
        }]);
        assert!((marks.marks[0].position - truth).norm() < 1e-12);
    }

    #[test]
    fn the_most_whole_sighting_of_a_mark_wins() {
        let truth = wound(0.0);
        let mut marks = ThrowMarks::default();
        marks.add(&detections(&truth));
        // Half hidden: a smaller blob, its centroid shifted.
        let (e, _) = truth[2];
        marks.add(&[mark(e.x + 0.0004, e.y, 30.0)]);
        let slots = marks.slots(&Point3::new(0.08, 0.0, 0.1)).unwrap();
        assert_eq!(slots[2].entry, Some(e));
        assert_eq!(marks.len(), 12);
        assert!(ThrowMarks::default().slots(&Point3::origin()).is_err());
    }
}
