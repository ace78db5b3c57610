//! A semicircular suture needle in a kinematic tissue (the paper's simplified MTS, not soft tissue): held
//! by jaws, entering a throw at its entry point, moving only along the throw's circle, held still when let go.

use nalgebra::{Isometry3, Point3};

use super::layout::NeedleLayout;
use super::scene::SuturingConfig;
use super::throw::{wrap_near, Throw, ThrowArc};

/// Where a needle is in its life. Advances only through [`Needle::grasp`], [`Needle::release`] and
/// [`Needle::update`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum NeedleStatus {
    /// Lying where it was let go, out of the tissue (kinematic: it does not fall).
    Free,
    /// In jaws, out of the tissue.
    Grasped,
    /// In jaws, tip in the tissue of `throw` (an index into the throws given to `update`), not yet out.
    Inserting { throw: usize },
    /// In jaws, tip out of the exit point of `throw`.
    Through { throw: usize },
    /// Let go while in the tissue of `throw`: the tissue holds it still.
    ReleasedInTissue { throw: usize },
    /// In jaws, just drawn fully out of `throw` (the throw is complete); behaves as `Grasped`.
    DrawnOut { throw: usize },
}

/// What an update did to a throw (`throw` is an index into the throws given to `update`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ThrowEvent {
    /// The tip met the entry point on the throw's circle and went in.
    Entered { throw: usize },
    /// The tip came out of the exit point.
    TipOut { throw: usize },
    /// The tail left the exit point: the needle went entry → exit and was drawn fully out.
    Completed { throw: usize },
    /// Pulled back out of the entry point the way it came in.
    BackedOut { throw: usize },
    /// Moved off its circle by more than the tolerance: the needle tore out of the tissue, still in the jaws.
    Torn { throw: usize, off_circle_m: f64 },
}

/// The geometry and tolerances a needle lives by.
#[derive(Debug, Clone, PartialEq)]
pub struct NeedleRules {
    pub radius_m: f64,
    /// How close the tip must be to an entry point to go in.
    pub entry_tolerance_m: f64,
    /// How far tip and tail may stray from the throw's circle in the tissue before it tears.
    pub circle_tolerance_m: f64,
    /// How close closing jaws must be to the exposed needle to grasp it.
    pub grasp_tolerance_m: f64,
    /// Jaw length beyond the tool-tip frame's origin, along its z (the part that can hold the needle).
    pub jaw_length_m: f64,
}

impl NeedleRules {
    pub fn new(radius_m: f64, s: &SuturingConfig) -> Self {
        Self {
            radius_m,
            entry_tolerance_m: s.entry_tolerance_m,
            circle_tolerance_m: s.circle_tolerance_m,
            grasp_tolerance_m: s.grasp_tolerance_m,
            jaw_length_m: s.jaw_length_m,
        }
    }
}

#[derive(Debug, Clone, PartialEq)]
struct InTissue {
    throw: usize,
    arc: ThrowArc,
    progress_rad: f64,
}

/// One needle's state. Needle frame as in [`ThrowArc`]: tail at angle 0 on +x, tip at π about +z.
#[derive(Debug, Clone, PartialEq)]
pub struct Needle {
    rules: NeedleRules,
    world_from_needle: Isometry3<f64>,
    jaw_from_needle: Option<Isometry3<f64>>,
    tissue: Option<InTissue>,
    last_completed: Option<usize>,
}

impl Needle {
    /// A needle lying free at `world_from_needle`.
    pub fn free(world_from_needle: Isometry3<f64>, rules: NeedleRules) -> Self {
        Self {
            rules,
            world_from_needle,
            jaw_from_needle: None,
            tissue: None,
            last_completed: None,
        }
    }

    /// A needle held by jaws at `world_from_jaw` with the grasp `jaw_from_needle`.
    pub fn held(
        world_from_jaw: &Isometry3<f64>,
        jaw_from_needle: Isometry3<f64>,
        rules: NeedleRules,
    ) -> Self {
        Self {
            world_from_needle: world_from_jaw * jaw_from_needle,
            jaw_from_needle: Some(jaw_from_needle),
            ..Self::free(Isometry3::identity(), rules)
        }
    }

    pub fn rules(&self) -> &NeedleRules {
        &self.rules
    }

    pub fn world_from_needle(&self) -> Isometry3<f64> {
        self.world_from_needle
    }

    pub fn tip(&self) -> Point3<f64> {
        self.world_from_needle * Point3::new(-self.rules.radius_m, 0.0, 0.0)
    }

    pub fn tail(&self) -> Point3<f64> {
        self.world_from_needle * Point3::new(self.rules.radius_m, 0.0, 0.0)
    }

    /// How the jaws hold it, if they do.
    pub fn jaw_from_needle(&self) -> Option<Isometry3<f64>> {
        self.jaw_from_needle
    }

    /// Progress of the tip along its throw's circle (rad past the entry point), while in tissue.
    pub fn progress_rad(&self) -> Option<f64> {
        self.tissue.as_ref().map(|t| t.progress_rad)
    }

    pub fn status(&self) -> NeedleStatus {
        match (&self.tissue, self.jaw_from_needle.is_some()) {
            (Some(t), false) => NeedleStatus::ReleasedInTissue { throw: t.throw },
            (Some(t), true) if t.progress_rad >= t.arc.tip_out_rad() => {
                NeedleStatus::Through { throw: t.throw }
            }
            (Some(t), true) => NeedleStatus::Inserting { throw: t.throw },
            (None, false) => NeedleStatus::Free,
            (None, true) => match self.last_completed {
                Some(throw) => NeedleStatus::DrawnOut { throw },
                None => NeedleStatus::Grasped,
            },
        }
    }

    /// Distance (m) from the jaws at `world_from_jaw` (the segment from the tool-tip origin along z for
    /// the jaw length) to the part of the needle outside the tissue; infinite if none is exposed.
    pub fn grasp_distance(&self, world_from_jaw: &Isometry3<f64>) -> f64 {
        const SAMPLES: usize = 11;
        let needle_from_world = self.world_from_needle.inverse();
        let r = self.rules.radius_m;
        let mut best = f64::INFINITY;
        for i in 0..SAMPLES {
            let along = self.rules.jaw_length_m * i as f64 / (SAMPLES - 1) as f64;
            let q = needle_from_world * (world_from_jaw * Point3::new(0.0, 0.0, along));
            let s = q.y.atan2(q.x);
            // Nearest point of the half circle [0, π]: the in-plane angle, or the nearer end.
            let s = if (0.0..=std::f64::consts::PI).contains(&s) {
                s
            } else if s < -std::f64::consts::FRAC_PI_2 {
                std::f64::consts::PI
            } else {
                0.0
            };
            if let Some(t) = &self.tissue {
                let tail_angle = t.arc.entry_angle_rad + t.progress_rad - std::f64::consts::PI;
                if t.arc.is_inside_tissue(tail_angle + s) {
                    continue;
                }
            }
            let on_needle = Point3::new(r * s.cos(), r * s.sin(), 0.0);
            best = best.min((q - on_needle).norm());
        }
        best
    }

    /// Jaws closing at `world_from_jaw`: grasps the needle if they are within the grasp tolerance of its
    /// exposed part. Returns whether it is now held by these jaws.
    pub fn grasp(&mut self, world_from_jaw: &Isometry3<f64>) -> bool {
        if self.grasp_distance(world_from_jaw) > self.rules.grasp_tolerance_m {
            return false;
        }
        self.jaw_from_needle = Some(world_from_jaw.inverse() * self.world_from_needle);
        true
    }

    /// The jaws open: in tissue the needle stays where it is, held by the tissue; out of it, it lies free.
    pub fn release(&mut self) {
        self.jaw_from_needle = None;
    }

    /// One tick. `world_from_jaw` is the pose of the jaws holding the needle (`None` when no jaw holds it,
    /// which releases it). Returns what happened to a throw, if anything.
    pub fn update(
        &mut self,
        world_from_jaw: Option<&Isometry3<f64>>,
        throws: &[Throw],
    ) -> Option<ThrowEvent> {
        let (Some(jaw), Some(grasp)) = (world_from_jaw, self.jaw_from_needle) else {
            self.release();
            return None;
        };
        let carried = jaw * grasp;
        match self.tissue.take() {
            None => {
                self.world_from_needle = carried;
                self.try_enter(throws)
            }
            Some(t) => self.move_in_tissue(t, carried),
        }
    }

    fn try_enter(&mut self, throws: &[Throw]) -> Option<ThrowEvent> {
        let tip = self.tip();
        for (index, throw) in throws.iter().enumerate() {
            if (tip - throw.entry).norm() > self.rules.entry_tolerance_m {
                continue;
            }
            let Ok(arc) = throw.arc(self.rules.radius_m) else {
                continue;
            };
            let (progress, off) = arc.project(&self.world_from_needle, 0.0);
            if off > self.rules.circle_tolerance_m || progress < 0.0 {
                continue;
            }
            self.world_from_needle = arc.needle_pose(progress);
            self.last_completed = None;
            self.tissue = Some(InTissue {
                throw: index,
                arc,
                progress_rad: progress,
            });
            return Some(ThrowEvent::Entered { throw: index });
        }
        None
    }

    fn move_in_tissue(&mut self, mut t: InTissue, carried: Isometry3<f64>) -> Option<ThrowEvent> {
        let (progress, off) = t.arc.project(&carried, t.progress_rad);
        let throw = t.throw;
        if off > self.rules.circle_tolerance_m {
            self.world_from_needle = carried;
            return Some(ThrowEvent::Torn {
                throw,
                off_circle_m: off,
            });
        }
        if progress < 0.0 {
            self.world_from_needle = carried;
            return Some(ThrowEvent::BackedOut { throw });
        }
        if progress >= t.arc.drawn_out_rad() {
            self.world_from_needle = carried;
            self.last_completed = Some(throw);
            return Some(ThrowEvent::Completed { throw });
        }
        let was_out = t.progress_rad >= t.arc.tip_out_rad();
        t.progress_rad = wrap_near(progress, t.progress_rad);
        self.world_from_needle = t.arc.needle_pose(t.progress_rad);
        let now_out = t.progress_rad >= t.arc.tip_out_rad();
        self.tissue = Some(t);
        (now_out && !was_out).then_some(ThrowEvent::TipOut { throw })
    }
}

impl NeedleLayout {
    /// This needle at the start of a trial: in its holder's jaws.
    pub fn start_state(&self, suturing: &SuturingConfig) -> Needle {
        Needle::held(
            &self.world_from_jaw(),
            self.jaw_from_needle,
            NeedleRules::new(self.radius_m, suturing),
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::world::layout::jaw_from_needle;
    use nalgebra::{Translation3, Vector3};

    const R: f64 = 0.01018;

    fn rules() -> NeedleRules {
        NeedleRules {
            radius_m: R,
            entry_tolerance_m: 0.0015,
            circle_tolerance_m: 0.001,
            grasp_tolerance_m: 0.002,
            jaw_length_m: 0.010,
        }
    }

    fn throws() -> Vec<Throw> {
        vec![
            Throw {
                id: 1,
                entry: Point3::new(0.02, -0.007, 0.0),
                exit: Point3::new(0.02, 0.007, 0.0),
            },
            Throw {
                id: 2,
                entry: Point3::new(0.006, -0.007, 0.0),
                exit: Point3::new(0.006, 0.007, 0.0),
            },
        ]
    }

    /// Jaws holding the needle `grasp_deg` from the tail, 7 mm along the jaws.
    fn grasp(grasp_deg: f64) -> Isometry3<f64> {
        jaw_from_needle(R, grasp_deg, 0.007, 1.0)
    }

    /// The jaws' pose that puts the needle at `progress` on throw `i`'s circle.
    fn jaw_at(i: usize, progress: f64, grasp: &Isometry3<f64>) -> Isometry3<f64> {
        throws()[i].arc(R).unwrap().needle_pose(progress) * grasp.inverse()
    }

    /// Drives the held needle along throw `i` from `from` to `to` (rad) in small steps.
    fn drive(n: &mut Needle, i: usize, from: f64, to: f64, g: &Isometry3<f64>) -> Vec<ThrowEvent> {
        let steps = ((to - from).abs() / 0.002).ceil() as usize;
        (0..=steps)
            .filter_map(|k| {
                let p = from + (to - from) * k as f64 / steps as f64;
                n.update(Some(&jaw_at(i, p, g)), &throws())
            })
            .collect()
    }

    #[test]
    fn a_scripted_throw_completes() {
        let arc = throws()[1].arc(R).unwrap();
        let near_tail = grasp(25.0);
        let mut n = Needle::held(&jaw_at(1, -0.3, &near_tail), near_tail, rules());
        assert_eq!(n.status(), NeedleStatus::Grasped);
        // Insert until the tip is well out of the exit, with the jaws still clear of the entry.
        let out = arc.tip_out_rad() + 0.6;
        let events = drive(&mut n, 1, -0.3, out, &near_tail);
        assert_eq!(
            events,
            vec![
                ThrowEvent::Entered { throw: 1 },
                ThrowEvent::TipOut { throw: 1 }
            ]
        );
        assert_eq!(n.status(), NeedleStatus::Through { throw: 1 });
        n.release();
        // Regrasp at the exit side, near the tip, and draw the needle out along its circle.
        let near_tip = grasp(165.0);
        assert!(n.grasp(&jaw_at(1, out, &near_tip)));
        let events = drive(&mut n, 1, out, arc.drawn_out_rad() + 0.1, &near_tip);
        assert_eq!(events, vec![ThrowEvent::Completed { throw: 1 }]);
        assert_eq!(n.status(), NeedleStatus::DrawnOut { throw: 1 });
        n.release();
        assert_eq!(n.status(), NeedleStatus::Free);
    }

    #[test]
    fn a_needle_pushed_off_its_circle_does_not_pass_through() {
        let g = grasp(25.0);
        let mut n = Needle::held(&jaw_at(0, -0.2, &g), g, rules());
        assert_eq!(
            drive(&mut n, 0, -0.2, 0.3, &g),
            vec![ThrowEvent::Entered { throw: 0 }]
        );
        // The same motion, 2 mm to the side (along the needle's axis): the tissue lets go.
        let side = Translation3::from(Vector3::x() * 0.002);
        let mut events = Vec::new();
        for k in 0..=600 {
            let p = 0.3 + 2.0 * k as f64 / 600.0;
            let jaw = side * jaw_at(0, p, &g);
            events.extend(n.update(Some(&jaw), &throws()));
        }
        assert!(
            matches!(events[0], ThrowEvent::Torn { throw: 0, off_circle_m } if off_circle_m > 0.001)
        );
        assert_eq!(events.len(), 1, "{events:?}");
        assert_eq!(n.status(), NeedleStatus::Grasped);
    }

    #[test]
    fn a_needle_meeting_the_entry_off_its_circle_does_not_enter() {
        let g = grasp(25.0);
        // Tip at the entry point, but the needle turned 30° about the vertical.
        let arc = throws()[0].arc(R).unwrap();
        let turn = nalgebra::UnitQuaternion::from_axis_angle(&Vector3::z_axis(), 0.5);
        let entry = throws()[0].entry.coords;
        let mut n = Needle::held(&jaw_at(0, -0.2, &g), g, rules());
        for k in 0..=200 {
            let p = -0.2 + 0.6 * k as f64 / 200.0;
            let pose =
                Translation3::from(entry) * turn * Translation3::from(-entry) * arc.needle_pose(p);
            assert_eq!(n.update(Some(&(pose * g.inverse())), &throws()), None);
        }
        assert_eq!(n.status(), NeedleStatus::Grasped);
    }

    #[test]
    fn a_needle_released_in_tissue_stays_still() {
        let g = grasp(25.0);
        let mut n = Needle::held(&jaw_at(0, -0.2, &g), g, rules());
        drive(&mut n, 0, -0.2, 0.5, &g);
        let before = n.world_from_needle();
        n.release();
        assert_eq!(n.status(), NeedleStatus::ReleasedInTissue { throw: 0 });
        let away = Translation3::new(0.0, 0.0, 0.03) * jaw_at(0, 1.0, &g);
        assert_eq!(n.update(Some(&away), &throws()), None);
        assert_eq!(n.update(None, &throws()), None);
        assert_eq!(n.world_from_needle(), before);
        // Jaws closing far from it grasp nothing.
        assert!(!n.grasp(&away));
        assert_eq!(n.status(), NeedleStatus::ReleasedInTissue { throw: 0 });
    }

    #[test]
    fn backing_out_of_the_entry_leaves_the_tissue() {
        let g = grasp(25.0);
        let mut n = Needle::held(&jaw_at(0, -0.2, &g), g, rules());
        drive(&mut n, 0, -0.2, 0.4, &g);
        assert_eq!(
            drive(&mut n, 0, 0.4, -0.2, &g),
            vec![ThrowEvent::BackedOut { throw: 0 }]
        );
        assert_eq!(n.status(), NeedleStatus::Grasped);
    }
}
