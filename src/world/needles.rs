//! The suturing world inside the sim: each layout needle runs `needle::Needle`'s state machine, carried
//! by the jaws that hold it, grasped when jaws close on its exposed part; completed throws are counted.

use nalgebra::Isometry3;

use super::geometry::{contact_jaw_rad, JAW_LENGTH_M};
use super::layout::{Layout, NeedleLayout};
use super::layout_visual::needle_shape;
use super::needle::{Needle, NeedleStatus, ThrowEvent};
use super::pieces::RELEASE_MARGIN_RAD;
use super::throw::Throw;
use super::visual::VisualShape;

/// How an arm holds a needle at the start of a trial.
#[derive(Debug, Clone, PartialEq)]
pub struct StartGrasp {
    pub needle: usize,
    /// Where the arm's tool tip must be for the layout's grasp.
    pub world_from_tip: Isometry3<f64>,
    /// Jaw opening at which the jaws grip the needle's wire.
    pub grip_jaw_rad: f64,
}

/// Ground truth of one needle.
#[derive(Debug, Clone, PartialEq)]
pub struct NeedleTruth {
    pub id: usize,
    pub world_from_needle: Isometry3<f64>,
    pub status: NeedleStatus,
    /// Index of the arm holding it.
    pub held_by: Option<usize>,
}

#[derive(Debug)]
struct Slot {
    layout: NeedleLayout,
    needle: Needle,
    held_by: Option<usize>,
    grip_jaw_rad: f64,
}

/// Every needle, the throws, and which throws are complete.
#[derive(Debug)]
pub struct Needles {
    slots: Vec<Slot>,
    throws: Vec<Throw>,
    completed: Vec<bool>,
    events: Vec<ThrowEvent>,
}

/// Jaws grip a needle's wire at mid-jaw (the closing angle is that of a wire this far along the jaws).
fn grip_jaw_rad(n: &NeedleLayout, depth_m: f64) -> f64 {
    contact_jaw_rad(n.wire_radius_m, depth_m)
}

impl Needles {
    /// The layout's needles in their holders' jaws. Errors name the arm (or needle) at fault.
    pub fn new(layout: &Layout, arm_names: &[String]) -> Result<Self, (String, String)> {
        let mut slots = Vec::with_capacity(layout.needles.len());
        for n in &layout.needles {
            let Some(suturing) = &layout.suturing else {
                return Err((
                    n.held_by.clone(),
                    format!("needle {} needs the scene's [suturing] table", n.id),
                ));
            };
            let Some(arm) = arm_names.iter().position(|a| *a == n.held_by) else {
                return Err((
                    n.held_by.clone(),
                    format!("needle {} is held by an arm the scene does not have", n.id),
                ));
            };
            if slots.iter().any(|s: &Slot| s.held_by == Some(arm)) {
                return Err((n.held_by.clone(), "holds two needles at the start".into()));
            }
            slots.push(Slot {
                layout: n.clone(),
                needle: n.start_state(suturing),
                held_by: Some(arm),
                grip_jaw_rad: grip_jaw_rad(n, n.jaw_from_needle.translation.vector.z),
            });
        }
        Ok(Self {
            slots,
            throws: layout.throws.clone(),
            completed: vec![false; layout.throws.len()],
            events: Vec::new(),
        })
    }

    /// How arm `arm` holds a needle at the start, if it does.
    pub fn start_grasp(&self, arm: usize) -> Option<StartGrasp> {
        self.slots
            .iter()
            .find(|s| s.held_by == Some(arm))
            .map(|s| StartGrasp {
                needle: s.layout.id,
                world_from_tip: s.layout.world_from_jaw(),
                grip_jaw_rad: s.grip_jaw_rad,
            })
    }

    /// One physics tick of arm `arm`'s jaws: carry (through the tissue rules), release, or grasp.
    /// Returns the jaw angle below which a held needle stops the jaws.
    pub fn update_jaws(
        &mut self,
        arm: usize,
        world_from_tip: &Isometry3<f64>,
        jaw_before_rad: f64,
        jaw_now_rad: f64,
    ) -> Option<f64> {
        if let Some(slot) = self.slots.iter_mut().find(|s| s.held_by == Some(arm)) {
            if jaw_now_rad > slot.grip_jaw_rad + RELEASE_MARGIN_RAD {
                slot.needle.release();
                slot.held_by = None;
                return None;
            }
            if let Some(event) = slot.needle.update(Some(world_from_tip), &self.throws) {
                tracing::debug!(arm, ?event, "needle");
                if let ThrowEvent::Completed { throw } = event {
                    self.completed[throw] = true;
                }
                self.events.push(event);
            }
            return Some(slot.grip_jaw_rad);
        }
        if jaw_now_rad >= jaw_before_rad {
            return None;
        }
        for slot in self.slots.iter_mut().filter(|s| s.held_by.is_none()) {
            let grip = grip_jaw_rad(&slot.layout, JAW_LENGTH_M / 2.0);
            if jaw_before_rad > grip && jaw_now_rad <= grip && slot.needle.grasp(world_from_tip) {
                slot.held_by = Some(arm);
                slot.grip_jaw_rad = grip;
                return Some(grip);
            }
        }
        None
    }

    /// Throws drawn fully out at least once.
    pub fn throws_completed(&self) -> usize {
        self.completed.iter().filter(|c| **c).count()
    }

    /// Every throw event so far, in order.
    pub fn events(&self) -> &[ThrowEvent] {
        &self.events
    }

    pub fn truth(&self) -> Vec<NeedleTruth> {
        self.slots
            .iter()
            .map(|s| NeedleTruth {
                id: s.layout.id,
                world_from_needle: s.needle.world_from_needle(),
                status: s.needle.status(),
                held_by: s.held_by,
            })
            .collect()
    }

    pub fn visual_shapes(&self) -> Vec<VisualShape> {
        self.slots
            .iter()
            .map(|s| {
                needle_shape(
                    s.layout.id,
                    &s.needle.world_from_needle(),
                    s.layout.radius_m,
                    s.layout.wire_radius_m,
                    s.layout.color_rgb,
                )
            })
            .collect()
    }
}
