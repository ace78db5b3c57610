//! Swept-volume prediction: what an arm's instrument will occupy while a commanded motion runs,
//! computed with the very functions the sim's arm controller runs (`world::motion`'s KDL IK seeded
//! from the start joints and time-synchronised dVRK trapezoid, `world::geometry`'s body poses).

use nalgebra::{Isometry3, Point3};

use super::capsule::Capsule;
use crate::arm_api::{CONTROL_PERIOD_UTIME, PHYSICS_DT_S, TICKS_PER_PERIOD};
use crate::kinematics::{JointPositions, Psm};
use crate::world::geometry::{
    body_poses, CLEVIS_LENGTH_M, CLEVIS_RADIUS_M, JAW_HALF_THICKNESS_M, JAW_HALF_WIDTH_M,
    JAW_LENGTH_M, SHAFT_LENGTH_M, SHAFT_RADIUS_M,
};
use crate::world::motion::{
    cartesian_goal_joints, check_joint_limits, jaw_move_trajectory, joint_move_trajectory,
    MotionError,
};
use crate::world::trajectory::JointTrajectory;

/// Capsules per instrument: the shaft in two halves (its far end, outside the patient, moves fastest
/// and would fatten a single capsule along its whole length), the clevis, the two jaws.
pub const CAPSULES: usize = 5;
/// Which of the sim's bodies ([`crate::world::geometry::InstrumentBody`]) each capsule contains.
pub const CAPSULE_NAMES: [&str; CAPSULES] = [
    "shaft (proximal half)",
    "shaft (distal half)",
    "clevis",
    "jaw_left",
    "jaw_right",
];

/// One time sample of an instrument: capsules that contain the sim's shaft, clevis and jaw bodies, plus
/// a bounding sphere per capsule for the quick test.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct InstrumentVolume {
    pub capsules: [Capsule; CAPSULES],
    spheres: [(Point3<f64>, f64); CAPSULES],
    /// A sphere around the wrist and jaws (capsules 2–4), tested first against the other arm.
    distal: (Point3<f64>, f64),
}

/// The shaft's capsules; the rest are the wrist and jaws.
const SHAFT: std::ops::Range<usize> = 0..2;
const DISTAL: std::ops::Range<usize> = 2..CAPSULES;

/// The jaw openings (rad) the jaws may be at: one value when known, a range while a jaw move runs
/// (the jaws may stop on a grasped piece anywhere between the setpoint and where they started).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JawRange {
    pub lo_rad: f64,
    pub hi_rad: f64,
}

impl JawRange {
    pub fn exact(jaw_rad: f64) -> Self {
        Self {
            lo_rad: jaw_rad,
            hi_rad: jaw_rad,
        }
    }

    pub fn between(a_rad: f64, b_rad: f64) -> Self {
        Self {
            lo_rad: a_rad.min(b_rad),
            hi_rad: a_rad.max(b_rad),
        }
    }
}

/// The capsules around the bodies posed by `world::geometry::body_poses` for world-frame link frames
/// `world_from_links` and jaws anywhere in `jaw`.
pub fn capsules_from_links(
    world_from_links: &[Isometry3<f64>],
    jaw: JawRange,
) -> [Capsule; CAPSULES] {
    let mid = (jaw.lo_rad + jaw.hi_rad) / 2.0;
    let [shaft, clevis, jaw_l, jaw_r] = body_poses(world_from_links, mid);
    let along = |pose: &Isometry3<f64>, z: f64| pose * Point3::new(0.0, 0.0, z);
    let h = SHAFT_LENGTH_M / 2.0;
    let c = CLEVIS_LENGTH_M / 2.0;
    let l = JAW_LENGTH_M / 2.0;
    // A box of half extents (w, t, l) lies within √(w² + t²) of its long axis.
    let jaw_radius = JAW_HALF_WIDTH_M.hypot(JAW_HALF_THICKNESS_M);
    // Each jaw turns by half the opening about the pivot: over the range it turns ±(hi−lo)/4
    // about the mid angle, moving a point ρ from the pivot axis by at most 2ρ·sin((hi−lo)/8); no
    // point of the jaw box is farther than √((2t)² + L²) from that axis.
    let rho = (2.0 * JAW_HALF_THICKNESS_M).hypot(JAW_LENGTH_M);
    let jaw_sweep = 2.0 * rho * ((jaw.hi_rad - jaw.lo_rad) / 8.0).sin();
    [
        Capsule::new(along(&shaft, -h), along(&shaft, 0.0), SHAFT_RADIUS_M),
        Capsule::new(along(&shaft, 0.0), along(&shaft, h), SHAFT_RADIUS_M),
        Capsule::new(along(&clevis, -c), along(&clevis, c), CLEVIS_RADIUS_M),
        Capsule::new(along(&jaw_l, -l), along(&jaw_l, l), jaw_radius + jaw_sweep),
        Capsule::new(along(&jaw_r, -l), along(&jaw_r, l), jaw_radius + jaw_sweep),
    ]
}

impl InstrumentVolume {
    /// The capsules around the bodies posed by `world::geometry::body_poses` for world-frame link
    /// frames `world_from_links` and jaws anywhere in `jaw`.
    pub fn from_links(world_from_links: &[Isometry3<f64>], jaw: JawRange) -> Self {
        Self::from_capsules(capsules_from_links(world_from_links, jaw))
    }

    pub fn from_capsules(capsules: [Capsule; CAPSULES]) -> Self {
        let spheres = capsules.map(|c| c.bounding_sphere());
        let centre = Point3::from(
            DISTAL
                .map(|i| spheres[i].0.coords)
                .sum::<nalgebra::Vector3<f64>>()
                / DISTAL.len() as f64,
        );
        let radius = DISTAL
            .map(|i| (spheres[i].0 - centre).norm() + spheres[i].1)
            .fold(0.0, f64::max);
        Self {
            capsules,
            spheres,
            distal: (centre, radius),
        }
    }

    /// Whether every capsule of `self` is at least `margin_m` from every capsule of `other`. Exact;
    /// bounding spheres only skip pairs that are certainly clear (the wrist-and-jaws sphere first, so
    /// that two instruments far apart at the tips cost the shaft pairs and a few point tests).
    pub fn clear_of(&self, other: &InstrumentVolume, margin_m: f64) -> bool {
        let pair_clear = |i: usize, j: usize| {
            let ((sa, ra), (sb, rb)) = (self.spheres[i], other.spheres[j]);
            let reach = ra + rb + margin_m;
            (sa - sb).norm_squared() >= reach * reach
                || self.capsules[i].distance_m(&other.capsules[j]) >= margin_m
        };
        // A sphere clear of a capsule by the margin: nothing inside it can touch.
        let sphere_clear = |(c, r): (Point3<f64>, f64), capsule: &Capsule| {
            capsule.point_distance_m(&c) - r >= margin_m
        };
        for i in SHAFT {
            for j in SHAFT {
                if !pair_clear(i, j) {
                    return false;
                }
            }
        }
        for j in SHAFT {
            if !sphere_clear(self.distal, &other.capsules[j])
                && !DISTAL.clone().all(|i| pair_clear(i, j))
            {
                return false;
            }
        }
        for i in SHAFT {
            if !sphere_clear(other.distal, &self.capsules[i])
                && !DISTAL.clone().all(|j| pair_clear(i, j))
            {
                return false;
            }
        }
        let (ca, ra) = self.distal;
        let (cb, rb) = other.distal;
        let reach = ra + rb + margin_m;
        (ca - cb).norm_squared() >= reach * reach
            || DISTAL
                .clone()
                .all(|i| DISTAL.clone().all(|j| pair_clear(i, j)))
    }

    /// The smallest surface distance between any capsule of `self` and any of `other`.
    pub fn distance_m(&self, other: &InstrumentVolume) -> f64 {
        let mut best = f64::INFINITY;
        for ca in &self.capsules {
            for cb in &other.capsules {
                best = best.min(ca.distance_m(cb));
            }
        }
        best
    }
}

/// Where an arm is when a motion would start: joints (the controller's seed for IK), the jaw setpoint
/// (where a jaw move starts) and the measured jaw (above the setpoint while the jaws grip a piece).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ArmStart {
    pub joints: JointPositions,
    pub jaw_setpoint_rad: f64,
    pub jaw_measured_rad: f64,
}

/// A motion command as the executive sends it (CRTK names; poses are world-frame tool-tip goals).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum MotionGoal {
    MoveCp(Isometry3<f64>),
    MoveJp(JointPositions),
    JawMoveJp(f64),
}

/// Why a motion cannot be predicted: the arm would refuse the command (and fault).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("arm {arm}, motion `{label}`: {reason}")]
pub struct PredictError {
    pub arm: String,
    pub label: String,
    pub reason: String,
}

/// A predicted motion, relative to its start: the instrument's volume at every control period from
/// the start (sample k at k · [`CONTROL_PERIOD_UTIME`]), each fattened to contain the bodies over
/// the half-period on either side, and where the arm then stands.
#[derive(Debug, Clone, PartialEq)]
pub struct PredictedMotion {
    pub arm: String,
    pub label: String,
    /// Sample 0 is the start; the last sample is at the goal.
    pub samples: Vec<InstrumentVolume>,
    /// The arm standing where it started (while it waits to start).
    pub start_hold: InstrumentVolume,
    /// The arm standing at the goal once the motion ended.
    pub end_hold: InstrumentVolume,
    pub end: ArmStart,
    pub duration_s: f64,
}

impl PredictedMotion {
    /// Length of the window the samples cover (µs): the last sample is at the goal.
    pub fn window_utime(&self) -> i64 {
        (self.samples.len() as i64 - 1) * CONTROL_PERIOD_UTIME
    }
}

/// A motion's joint trapezoid, jaw trapezoid (one of the two) and duration (s).
type Trapezoids = (Option<JointTrajectory>, Option<JointTrajectory>, f64);

/// A motion's timing without its volumes ([`ArmKinematics::timing`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MotionTiming {
    /// The trapezoid's duration (s).
    pub duration_s: f64,
    /// Control periods until the arm stands at the goal (the duration rounded up).
    pub periods: u64,
    /// Where the arm then stands.
    pub end: ArmStart,
}

/// One arm as the coordination sees it: its dVRK model (for the same FK/IK as the sim) and where
/// its RCM stands in the world.
#[derive(Debug)]
pub struct ArmKinematics {
    pub name: String,
    psm: Psm,
    world_from_rcm: Isometry3<f64>,
}

impl ArmKinematics {
    pub fn new(name: impl Into<String>, psm: Psm, world_from_rcm: Isometry3<f64>) -> Self {
        Self {
            name: name.into(),
            psm,
            world_from_rcm,
        }
    }

    pub fn psm(&self) -> &Psm {
        &self.psm
    }

    /// The instrument's volume at joints `q`, jaws within `jaw`.
    pub fn volume_at(&self, q: &JointPositions, jaw: JawRange) -> InstrumentVolume {
        InstrumentVolume::from_capsules(self.capsules_at(q, jaw))
    }

    fn capsules_at(&self, q: &JointPositions, jaw: JawRange) -> [Capsule; CAPSULES] {
        let links = self
            .psm
            .link_frames_array(q)
            .map(|l| self.world_from_rcm * l);
        capsules_from_links(&links, jaw)
    }

    /// The arm standing still at `at` (its measured jaw).
    pub fn hold(&self, at: &ArmStart) -> InstrumentVolume {
        self.volume_at(&at.joints, JawRange::exact(at.jaw_measured_rad))
    }

    /// The joint and jaw trapezoids `goal` runs from `from` (the controller's warm-started IK and
    /// the dVRK trapezoid) and its duration (s).
    fn trapezoids(
        &self,
        from: &ArmStart,
        goal: &MotionGoal,
        label: &str,
    ) -> Result<Trapezoids, PredictError> {
        let error = |reason: MotionError| PredictError {
            arm: self.name.clone(),
            label: label.to_owned(),
            reason: reason.to_string(),
        };
        let (arm, jaw) = match goal {
            MotionGoal::MoveCp(world_from_goal) => {
                let q = cartesian_goal_joints(
                    &self.psm,
                    &self.world_from_rcm,
                    &from.joints,
                    world_from_goal,
                )
                .map_err(error)?;
                let trajectory = joint_move_trajectory(&self.psm, &from.joints, &q);
                (Some(trajectory.map_err(error)?), None)
            }
            MotionGoal::MoveJp(q) => {
                check_joint_limits(&self.psm, q).map_err(error)?;
                let trajectory = joint_move_trajectory(&self.psm, &from.joints, q);
                (Some(trajectory.map_err(error)?), None)
            }
            MotionGoal::JawMoveJp(rad) => {
                let trajectory = jaw_move_trajectory(&self.psm, from.jaw_setpoint_rad, *rad);
                (None, Some(trajectory.map_err(error)?))
            }
        };
        let duration_s = arm
            .as_ref()
            .or(jaw.as_ref())
            .map_or(0.0, |t| t.duration_s());
        Ok((arm, jaw, duration_s))
    }

    /// How long `goal` started from `from` runs and where it leaves the arm: the same IK and
    /// trapezoid as [`Self::predict`], without the swept volumes (for the schedule's task model).
    pub fn timing(
        &self,
        from: &ArmStart,
        goal: &MotionGoal,
        label: &str,
    ) -> Result<MotionTiming, PredictError> {
        let (arm, jaw, duration_s) = self.trapezoids(from, goal, label)?;
        let periods = periods_of(duration_s);
        Ok(MotionTiming {
            duration_s,
            periods,
            end: end_of(from, &arm, &jaw, periods),
        })
    }

    /// Predicts `goal` started from `from`, sampled once per control period, as the sim's controller
    /// runs it: the joint goal by the same warm-started IK, the same trapezoids, evaluated at the
    /// same tick counts (a command applied at a period's start is `k` ticks in after `k` ticks).
    pub fn predict(
        &self,
        from: &ArmStart,
        goal: &MotionGoal,
        label: &str,
    ) -> Result<PredictedMotion, PredictError> {
        let (arm, jaw, duration_s) = self.trapezoids(from, goal, label)?;
        let periods = periods_of(duration_s);
        let mut q = from.joints;
        let mut jaw_sp = [from.jaw_setpoint_rad];
        let jaw_at = |sp: f64| match &jaw {
            // While a jaw move runs the jaws are between the setpoint and where they were measured.
            Some(_) => JawRange::between(sp, from.jaw_measured_rad),
            None => JawRange::exact(from.jaw_measured_rad),
        };
        let mut raw = Vec::with_capacity(periods as usize + 1);
        for k in 0..=periods {
            let t_s = (k * TICKS_PER_PERIOD) as f64 * PHYSICS_DT_S;
            if let Some(tr) = &arm {
                tr.position_at(t_s, &mut q);
            }
            if let Some(tr) = &jaw {
                tr.position_at(t_s, &mut jaw_sp);
            }
            raw.push(self.capsules_at(&q, jaw_at(jaw_sp[0])));
        }
        // Sample k stands for the half-period on either side: a body is rigid, so every point of a
        // capsule's segment moves by at most what its two ends move, and over half a period an end
        // moves half its chord to the neighbouring sample (plus a second-order term a·Δ²/8, below
        // 0.02 mm under the move limits, inside the margin).
        let samples = (0..raw.len())
            .map(|k| {
                let mut by = [0.0_f64; CAPSULES];
                for (i, b) in by.iter_mut().enumerate() {
                    for n in [k.wrapping_sub(1), k + 1] {
                        if let Some(e) = raw.get(n) {
                            let c = &raw[k][i];
                            let chord = (e[i].a - c.a).norm().max((e[i].b - c.b).norm());
                            *b = (*b).max(chord / 2.0);
                        }
                    }
                }
                let mut capsules = raw[k];
                for (c, by) in capsules.iter_mut().zip(&by) {
                    *c = c.inflated(*by);
                }
                InstrumentVolume::from_capsules(capsules)
            })
            .collect();
        let end = end_of(from, &arm, &jaw, periods);
        Ok(PredictedMotion {
            arm: self.name.clone(),
            label: label.to_owned(),
            start_hold: self.hold(from),
            end_hold: self.volume_at(&end.joints, jaw_at(end.jaw_setpoint_rad)),
            samples,
            end,
            duration_s,
        })
    }
}

/// Control periods until a motion of `duration_s` stands at its goal (the duration rounded up to
/// the period grid the sim applies commands on).
fn periods_of(duration_s: f64) -> u64 {
    let period_s = TICKS_PER_PERIOD as f64 * PHYSICS_DT_S;
    (duration_s / period_s).ceil().max(0.0) as u64
}

/// Where the trapezoids started from `from` leave the arm after `periods` control periods. After a
/// jaw move the jaws are somewhere between the goal and where they were (a grasped piece stops
/// them): the measured jaw is taken as the setpoint until the jaws are measured again.
fn end_of(
    from: &ArmStart,
    arm: &Option<JointTrajectory>,
    jaw: &Option<JointTrajectory>,
    periods: u64,
) -> ArmStart {
    let t_s = (periods * TICKS_PER_PERIOD) as f64 * PHYSICS_DT_S;
    let mut joints = from.joints;
    let mut jaw_sp = [from.jaw_setpoint_rad];
    if let Some(tr) = arm {
        tr.position_at(t_s, &mut joints);
    }
    if let Some(tr) = jaw {
        tr.position_at(t_s, &mut jaw_sp);
    }
    ArmStart {
        joints,
        jaw_setpoint_rad: jaw_sp[0],
        jaw_measured_rad: if jaw.is_some() {
            jaw_sp[0]
        } else {
            from.jaw_measured_rad
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Translation3, UnitQuaternion, Vector3};
    use rand::{Rng, SeedableRng};

    fn arm(x: f64, yaw: f64) -> ArmKinematics {
        let file = crate::models::arm_file(&crate::models::models_dir(None), "PSM1");
        let rcm = Isometry3::from_parts(
            Translation3::new(x, 0.0, 0.12),
            UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw),
        );
        ArmKinematics::new("PSM", Psm::load(&file).unwrap(), rcm)
    }

    #[test]
    fn the_quick_test_agrees_with_the_exact_distance() {
        // Two arms facing each other, random joints near the workspace: the sphere shortcuts must
        // never change the answer.
        let (a, b) = (arm(0.06, std::f64::consts::PI), arm(-0.06, 0.0));
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let mut q = || {
            [
                rng.gen_range(-0.9..0.9),
                rng.gen_range(-0.9..0.9),
                rng.gen_range(0.06..0.2),
                rng.gen_range(-1.5..1.5),
                rng.gen_range(-1.2..1.2),
                rng.gen_range(-1.2..1.2),
            ]
        };
        let (mut near, mut far) = (0, 0);
        for _ in 0..3000 {
            let (va, vb) = (
                a.volume_at(&q(), JawRange::exact(0.5)),
                b.volume_at(&q(), JawRange::between(0.0, 1.0)),
            );
            let d = va.distance_m(&vb);
            for margin in [0.0, 0.001, 0.01] {
                assert_eq!(
                    va.clear_of(&vb, margin),
                    d >= margin,
                    "d {d} margin {margin}"
                );
            }
            if d < 0.01 {
                near += 1;
            } else {
                far += 1;
            }
        }
        assert!(
            near > 100 && far > 100,
            "both cases tried: {near} near, {far} far"
        );
    }

    #[test]
    fn a_jaw_range_contains_the_jaws_at_every_opening_in_it() {
        let a = arm(0.09, 0.0);
        let q = [0.2, -0.1, 0.12, 0.3, 0.4, -0.2];
        let range = a.volume_at(&q, JawRange::between(0.1, 1.3));
        let links = a.psm.link_frames_array(&q).map(|l| a.world_from_rcm * l);
        for k in 0..=24 {
            let jaw = 0.1 + 1.2 * k as f64 / 24.0;
            let poses = body_poses(&links, jaw);
            for (pose, capsule) in poses[2..].iter().zip(&range.capsules[3..]) {
                for corner in 0..8 {
                    let s = |bit: usize| if corner & bit == 0 { -1.0 } else { 1.0 };
                    let p = pose
                        * Point3::new(
                            s(1) * JAW_HALF_WIDTH_M,
                            s(2) * JAW_HALF_THICKNESS_M,
                            s(4) * JAW_LENGTH_M / 2.0,
                        );
                    assert!(capsule.point_distance_m(&p) <= 1e-12, "jaw {jaw}: {p}");
                }
            }
        }
    }

    #[test]
    fn an_unreachable_goal_is_an_error_naming_arm_and_motion() {
        let a = arm(0.09, 0.0);
        let from = ArmStart {
            joints: [0.0, 0.0, 0.1, 0.0, 0.0, 0.0],
            jaw_setpoint_rad: 0.0,
            jaw_measured_rad: 0.0,
        };
        let far = Isometry3::translation(2.0, 0.0, 0.0);
        let e = a
            .predict(&from, &MotionGoal::MoveCp(far), "to the moon")
            .unwrap_err();
        assert!(
            e.to_string()
                .starts_with("arm PSM, motion `to the moon`: unreachable goal"),
            "{e}"
        );
        let e = a
            .predict(&from, &MotionGoal::JawMoveJp(9.0), "jaw")
            .unwrap_err();
        assert!(e.to_string().contains("jaw goal"), "{e}");
    }
}
