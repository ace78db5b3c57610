//! Closed-form IK of an RCM arm with a pitch/yaw wrist (the dVRK PSM), used to seed KDL's solver.
//!
//! Pieper's method on the reversed chain (Hwang et al., "Efficiently calibrating cable-driven surgical
//! robots with RGBD fiducial sensing and recurrent neural networks", arXiv 2012.12844): the RCM seen
//! from the wrist-yaw frame depends only on the insertion and the two wrist joints, so those come first
//! from the RCM's position in that frame; the rotation left after removing the wrist gives yaw, pitch
//! and roll. Derived here for any modified-DH table of that shape — the constants come from the loaded
//! model (its DH rows and `tooltip_offset`), not from a particular tool:
//!
//! - joints R R P R R R; yaw, pitch and insertion axes meet at the RCM (a₁ = a₂ = a₃ = 0, d₁ = d₂ = 0);
//! - roll turns about the insertion axis (α₄ = 0, a₄ = 0);
//! - the wrist-pitch axis crosses the roll axis (a₅ = 0, d₅ = 0), the wrist-yaw axis sits a₆ ≠ 0 from
//!   it; α₂, α₃, α₅, α₆ are within 10⁻³ of ±90° (their exact values are used, not ±90°).
//!
//! With D the RCM-to-wrist-pitch distance along the shaft and v the RCM in frame 6 (shifted by d₆):
//! v_z = D(s₅s₆ cos θ₅ − c₅c₆) and |v|² = D² + a₆² + 2a₆D s₅ sin θ₅ (sᵢ, cᵢ = sin, cos αᵢ). With
//! c₅c₆ = 0 this is a quadratic in D², solved exactly; c₅c₆ (10⁻¹¹ for the dVRK files' 1.5708) is
//! taken in by Newton steps on the same equation. θ₅ follows from the two equations, θ₆ from v's
//! heading, and yaw, pitch and roll from the remaining rotation by Davenport's decomposition about the
//! axes z, RotX(α₂)z and RotX(α₂ + α₃)z, exact for any α₂, α₃. The answers are checked against the joint
//! limits; roll (and any revolute joint) takes the 2π turn nearest the current joints inside its limits.

use nalgebra::{Isometry3, Matrix3, Rotation3, Unit, Vector3};

use super::model::{JointType, PsmModel};
use super::psm::{isometry_from_matrix, JointPositions, NUM_JOINTS};

/// Lengths the shape needs to be zero, to this (m).
const ZERO_LENGTH_M: f64 = 1e-9;
/// Angles the shape needs to be zero (α₄), to this (rad).
const ZERO_ANGLE_RAD: f64 = 1e-9;
/// |cos α| at most this for the axes the shape needs perpendicular.
const PERPENDICULAR_COS: f64 = 1e-3;
/// A candidate this far outside a limit (rounding) is clamped onto it instead of dropped.
const LIMIT_SLACK: f64 = 1e-9;

/// Why an arm model is not of the shape the closed form solves.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("no closed-form IK: {0}")]
pub(crate) struct NotRcmWristShape(String);

/// The closed form for one arm model: its constants, taken from the model at load.
#[derive(Debug, Clone)]
pub(crate) struct ClosedForm {
    /// θᵢ = qᵢ + `theta_of_q[i]` for the revolute joints (DH θ plus the dVRK offset).
    theta_of_q: [f64; NUM_JOINTS],
    /// RCM to wrist-pitch distance D = q₃ + `d_of_q3` (insertion's d + offset, plus the shaft d₄).
    d_of_q3: f64,
    /// The insertion row's constant θ, which turns with roll.
    theta3: f64,
    rot_x1: Matrix3<f64>,
    /// α₂, α₃ as the axes of the yaw/pitch/roll decomposition.
    pitch_axis: Unit<Vector3<f64>>,
    roll_axis: Unit<Vector3<f64>>,
    rot_x23: Matrix3<f64>,
    rot_x5: Matrix3<f64>,
    rot_x6: Matrix3<f64>,
    s5: f64,
    c5: f64,
    s6: f64,
    c6: f64,
    a6: f64,
    d6: f64,
    /// Frame 6 → tool tip (`tooltip_offset`), inverted.
    six_from_tip_inv: Isometry3<f64>,
    lo: JointPositions,
    hi: JointPositions,
}

fn rot_x(a: f64) -> Matrix3<f64> {
    *Rotation3::from_axis_angle(&Vector3::x_axis(), a).matrix()
}

fn rot_z(a: f64) -> Matrix3<f64> {
    *Rotation3::from_axis_angle(&Vector3::z_axis(), a).matrix()
}

fn rot_about(axis: &Unit<Vector3<f64>>, a: f64) -> Matrix3<f64> {
    *Rotation3::from_axis_angle(axis, a).matrix()
}

/// The angle that turns `from` onto `to` about `axis` (both seen perpendicular to it).
fn angle_about(axis: &Vector3<f64>, from: &Vector3<f64>, to: &Vector3<f64>) -> f64 {
    let f = from - axis * axis.dot(from);
    let t = to - axis * axis.dot(to);
    axis.dot(&f.cross(&t)).atan2(f.dot(&t))
}

impl ClosedForm {
    /// The closed form of `model`, or why its chain is not of the RCM + pitch/yaw wrist shape.
    pub(crate) fn new(model: &PsmModel) -> Result<Self, NotRcmWristShape> {
        let no = |why: String| Err(NotRcmWristShape(why));
        let j = &model.joints;
        if j.len() != NUM_JOINTS {
            return no(format!("{} joints, not {NUM_JOINTS}", j.len()));
        }
        for (i, row) in j.iter().enumerate() {
            let want = if i == 2 {
                JointType::Prismatic
            } else {
                JointType::Revolute
            };
            if row.joint_type != want {
                return no(format!("joint {} ({}) is not {want:?}", i + 1, row.name));
            }
        }
        let zero_lengths = [
            ("A of joint 1", j[0].a),
            ("D of joint 1", j[0].d),
            ("A of joint 2", j[1].a),
            ("D of joint 2", j[1].d),
            ("A of joint 3", j[2].a),
            ("A of joint 4", j[3].a),
            ("A of joint 5", j[4].a),
            ("D of joint 5", j[4].d),
        ];
        for (what, v) in zero_lengths {
            if v.abs() > ZERO_LENGTH_M {
                return no(format!("{what} is {v}, not 0"));
            }
        }
        if j[3].alpha.abs() > ZERO_ANGLE_RAD {
            return no(format!("alpha of joint 4 is {}, not 0", j[3].alpha));
        }
        for i in [1, 2, 4, 5] {
            if j[i].alpha.cos().abs() > PERPENDICULAR_COS {
                return no(format!(
                    "alpha of joint {} is {}, not ±π/2",
                    i + 1,
                    j[i].alpha
                ));
            }
        }
        if j[5].a.abs() < 1e-6 {
            return no(format!("A of joint 6 is {}: the wrist axes meet", j[5].a));
        }
        let theta_of_q = std::array::from_fn(|i| j[i].theta + j[i].offset);
        let roll_axis_alpha = j[1].alpha + j[2].alpha;
        Ok(Self {
            theta_of_q,
            d_of_q3: j[2].d + j[2].offset + j[3].d,
            theta3: j[2].theta,
            rot_x1: rot_x(j[0].alpha),
            pitch_axis: Unit::new_normalize(rot_x(j[1].alpha) * Vector3::z()),
            roll_axis: Unit::new_normalize(rot_x(roll_axis_alpha) * Vector3::z()),
            rot_x23: rot_x(roll_axis_alpha),
            rot_x5: rot_x(j[4].alpha),
            rot_x6: rot_x(j[5].alpha),
            s5: j[4].alpha.sin(),
            c5: j[4].alpha.cos(),
            s6: j[5].alpha.sin(),
            c6: j[5].alpha.cos(),
            a6: j[5].a,
            d6: j[5].d,
            six_from_tip_inv: isometry_from_matrix(&model.tooltip_offset).inverse(),
            lo: std::array::from_fn(|i| j[i].qmin),
            hi: std::array::from_fn(|i| j[i].qmax),
        })
    }

    /// The joints inside the limits that put the tip at `goal` (RCM frame), nearest `current`; `None`
    /// when no exact answer lies inside the limits.
    pub(crate) fn solve(
        &self,
        goal: &Isometry3<f64>,
        current: &JointPositions,
    ) -> Option<JointPositions> {
        let mut best: Option<(f64, JointPositions)> = None;
        self.for_each_solution(goal, |q| {
            if let Some(q) = self.inside_limits(q, current) {
                let distance: f64 = (0..NUM_JOINTS).map(|i| (q[i] - current[i]).powi(2)).sum();
                if best.as_ref().is_none_or(|b| distance < b.0) {
                    best = Some((distance, q));
                }
            }
        });
        best.map(|b| b.1)
    }

    /// Every exact answer whose insertion and wrist joints can lie inside their limits (the rest is
    /// for [`Self::inside_limits`]), revolute joints in (−π, π] around their DH zero.
    pub(crate) fn for_each_solution(
        &self,
        goal: &Isometry3<f64>,
        mut found: impl FnMut(JointPositions),
    ) {
        let base_from_six = goal * self.six_from_tip_inv;
        let r06 = *base_from_six.rotation.to_rotation_matrix().matrix();
        // The RCM (base origin) in frame 6, moved by d₆ along z₆.
        let v =
            -(r06.transpose() * base_from_six.translation.vector) + Vector3::new(0.0, 0.0, self.d6);
        for d in self.insertion_roots(&v) {
            let (theta5, theta6) = self.wrist(&v, d);
            let t = &self.theta_of_q;
            if !self.may_fit(2, d - self.d_of_q3)
                || !self.may_fit(4, theta5 - t[4])
                || !self.may_fit(5, theta6 - t[5])
            {
                continue;
            }
            let r46 = self.rot_x5 * rot_z(theta5) * self.rot_x6 * rot_z(theta6);
            let r04 = r06 * r46.transpose();
            let n = self.rot_x1.transpose() * r04 * self.rot_x23.transpose();
            for (theta1, theta2, theta4) in self.yaw_pitch_roll(&n) {
                found([
                    theta1 - t[0],
                    theta2 - t[1],
                    d - self.d_of_q3,
                    theta4 - self.theta3 - t[3],
                    theta5 - t[4],
                    theta6 - t[5],
                ]);
            }
        }
    }

    /// The RCM-to-wrist-pitch distances D (both signs) that satisfy the two position equations.
    fn insertion_roots(&self, v: &Vector3<f64>) -> impl Iterator<Item = f64> {
        let (k, c, a6) = (self.s5 * self.s6, self.c5 * self.c6, self.a6);
        let q = v.norm_squared() - a6 * a6;
        let sigma = 4.0 * a6 * a6 * self.s5 * self.s5;
        let vz = v.z;
        // F(D) = ((v_z + cD)/k)² + (Q − D²)²/σ − D², with Q = |v|² − a₆².
        let f = move |d: f64| ((vz + c * d) / k).powi(2) + (q - d * d).powi(2) / sigma - d * d;
        let df = move |d: f64| {
            2.0 * c * (vz + c * d) / (k * k) - 4.0 * d * (q - d * d) / sigma - 2.0 * d
        };
        // With c = 0: E² − bE + e = 0 in E = D².
        let b = 2.0 * q + sigma;
        let e = q * q + sigma * (vz / k).powi(2);
        let disc = (b * b - 4.0 * e).max(0.0);
        let root = disc.sqrt();
        let small = if b + root > 0.0 {
            2.0 * e / (b + root)
        } else {
            0.0
        };
        let large = 0.5 * (b + root);
        [small, large]
            .into_iter()
            .filter(|e| *e > 0.0)
            .flat_map(|e| [e.sqrt(), -e.sqrt()])
            .map(move |mut d| {
                for _ in 0..4 {
                    let slope = df(d);
                    if slope.abs() < 1e-300 {
                        break;
                    }
                    let step = f(d) / slope;
                    d -= step;
                    if step.abs() <= 1e-16 * d.abs() {
                        break;
                    }
                }
                d
            })
            .filter(|d| d.abs() > ZERO_LENGTH_M)
    }

    /// Wrist pitch θ₅ and yaw θ₆ (DH angles) for insertion distance `d`.
    fn wrist(&self, v: &Vector3<f64>, d: f64) -> (f64, f64) {
        let (a6, s5, c5, s6, c6) = (self.a6, self.s5, self.c5, self.s6, self.c6);
        let sin5 = (v.norm_squared() - a6 * a6 - d * d) / (2.0 * a6 * s5 * d);
        let cos5 = (v.z / d + c5 * c6) / (s5 * s6);
        let theta5 = sin5.atan2(cos5);
        let (sin5, cos5) = theta5.sin_cos();
        // The RCM in frame 5, then in frame 6 before its joint turns it about z₆.
        let p5 = Vector3::new(-d * s5 * sin5, -d * s5 * cos5, -d * c5);
        let u = Vector3::new(p5.x - a6, p5.y * c6 + p5.z * s6, -p5.y * s6 + p5.z * c6);
        let theta6 = u.y.atan2(u.x) - v.y.atan2(v.x);
        (theta5, wrap(theta6))
    }

    /// (θ₁, θ₂, θ₃ + θ₄) with RotZ(θ₁)·Rot(n₂, θ₂)·Rot(n₃, θ₃ + θ₄) = `n`: at most two answers.
    fn yaw_pitch_roll(&self, n: &Matrix3<f64>) -> impl Iterator<Item = (f64, f64, f64)> + '_ {
        let (p, r) = (self.pitch_axis, self.roll_axis);
        let nr = n * r.into_inner();
        // e·Rot(p, θ₂)·r = e·N·r: A cos θ₂ + B sin θ₂ = t − K
        let pr = p.dot(&r);
        let a = r.z - p.z * pr;
        let b = p.cross(&r).z;
        let k = p.z * pr;
        let t = nr.z;
        let gamma = b.atan2(a);
        let delta = ((t - k) / a.hypot(b)).clamp(-1.0, 1.0).acos();
        let n = *n;
        [gamma + delta, gamma - delta]
            .into_iter()
            .map(move |theta2| {
                let r_pitch = rot_about(&p, theta2);
                let w = r_pitch * r.into_inner();
                let theta1 = nr.y.atan2(nr.x) - w.y.atan2(w.x);
                let rest = r_pitch.transpose() * rot_z(theta1).transpose() * n;
                // any direction across the roll axis
                let across = r.cross(&Vector3::x()).normalize();
                let theta4 = angle_about(&r, &across, &(rest * across));
                (wrap(theta1), wrap(theta2), theta4)
            })
    }

    /// Whether joint `i` at `v` (any 2π turn of it, if revolute) is within rounding of its limits.
    fn may_fit(&self, i: usize, v: f64) -> bool {
        let (lo, hi) = (self.lo[i] - LIMIT_SLACK, self.hi[i] + LIMIT_SLACK);
        if i == 2 {
            return v >= lo && v <= hi;
        }
        let lowest_turn = v - ((v - lo) / std::f64::consts::TAU).floor() * std::f64::consts::TAU;
        lowest_turn <= hi
    }

    /// `q` with each revolute joint on the 2π turn inside its limits nearest `current`, and values
    /// within rounding of a limit put on it; `None` if a joint has no turn inside its limits.
    fn inside_limits(
        &self,
        mut q: JointPositions,
        current: &JointPositions,
    ) -> Option<JointPositions> {
        use std::f64::consts::TAU;
        for i in 0..NUM_JOINTS {
            let (lo, hi) = (self.lo[i], self.hi[i]);
            if i != 2 {
                // from a current value inside the limits, the turn wanted is one of these three
                let current = current[i].clamp(lo, hi);
                let nearest = q[i] + ((current - q[i]) / TAU).round() * TAU;
                q[i] = [nearest, nearest - TAU, nearest + TAU]
                    .into_iter()
                    .filter(|v| *v >= lo - LIMIT_SLACK && *v <= hi + LIMIT_SLACK)
                    .min_by(|x, y| (x - current).abs().total_cmp(&(y - current).abs()))?;
            } else if q[i] < lo - LIMIT_SLACK || q[i] > hi + LIMIT_SLACK {
                return None;
            }
            q[i] = q[i].clamp(lo, hi);
        }
        Some(q)
    }
}

/// `a` in (−π, π].
fn wrap(a: f64) -> f64 {
    use std::f64::consts::{PI, TAU};
    let w = a - (a / TAU).round() * TAU;
    if w <= -PI {
        w + TAU
    } else {
        w
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kinematics::Psm;
    use rand::{Rng, SeedableRng};

    fn model() -> PsmModel {
        let file = crate::models::arm_file(&crate::models::models_dir(None), "PSM1");
        PsmModel::load(&file).expect("PSM1 loads")
    }

    fn random_q(psm: &Psm, rng: &mut impl Rng) -> JointPositions {
        let (lo, hi) = psm.limits();
        std::array::from_fn(|i| {
            if i == 2 {
                rng.gen_range(0.02..hi[i])
            } else {
                rng.gen_range(lo[i]..hi[i])
            }
        })
    }

    #[test]
    fn the_dvrk_psm_has_the_shape_and_fk_closed_form_fk_round_trips_exactly() {
        let psm = Psm::new(model()).unwrap();
        let cf = ClosedForm::new(psm.model()).expect("PSM1 is an RCM arm with a pitch/yaw wrist");
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        let (mut worst_joint, mut worst_pose) = (0.0f64, 0.0f64);
        for _ in 0..2000 {
            let q = random_q(&psm, &mut rng);
            let goal = psm.fk(&q);
            // seeded with the answer's own roll, the closed form must give back the same joints
            let got = cf.solve(&goal, &q).expect("an answer inside the limits");
            let joint_error = (0..NUM_JOINTS)
                .map(|i| (got[i] - q[i]).abs())
                .fold(0.0, f64::max);
            let (pe, oe) = psm.pose_error(&got, &goal);
            worst_joint = worst_joint.max(joint_error);
            worst_pose = worst_pose.max(pe).max(oe);
            assert!(joint_error < 1e-9, "{q:?} came back as {got:?}");
            assert!(
                pe < 1e-12 && oe < 1e-12,
                "{q:?}: FK of the answer misses by {pe:e} m, {oe:e} rad"
            );
        }
        eprintln!("worst joint error {worst_joint:e}, worst pose error {worst_pose:e}");
    }

    #[test]
    fn roll_takes_the_turn_nearest_the_current_roll_inside_its_limits() {
        use std::f64::consts::TAU;
        let psm = Psm::new(model()).unwrap();
        let cf = ClosedForm::new(psm.model()).unwrap();
        let (lo, hi) = psm.limits();
        let q = [0.1, -0.2, 0.1, -2.0, 0.3, -0.4];
        let goal = psm.fk(&q);
        let with_roll = |roll: f64| [0.1, -0.2, 0.1, roll, 0.3, -0.4];
        // −2 + 2π is inside ±260°, −2 + 4π and −2 − 2π are not
        assert!(-2.0 + TAU < hi[3] && -2.0 + 2.0 * TAU > hi[3] && -2.0 - TAU < lo[3]);
        for (current, expected) in [
            (4.0, -2.0 + TAU),
            (1.5, -2.0 + TAU),
            (1.0, -2.0),
            (-4.0, -2.0),
        ] {
            let got = cf.solve(&goal, &with_roll(current)).unwrap();
            assert!(
                (got[3] - expected).abs() < 1e-9,
                "from roll {current}: {got:?}"
            );
        }
        // a current roll beyond the limits still gets the turn inside them nearest it
        let got = cf.solve(&goal, &with_roll(100.0)).unwrap();
        assert!((got[3] - (-2.0 + TAU)).abs() < 1e-9, "{got:?}");
    }

    #[test]
    fn a_goal_whose_answer_is_outside_the_limits_has_none() {
        let psm = Psm::new(model()).unwrap();
        let cf = ClosedForm::new(psm.model()).unwrap();
        // wrist pitch past its 80° limit: reachable by the geometry, not by the arm
        let mut m = model();
        m.joints[4].qmax = 3.0;
        let wide = Psm::new(m).unwrap();
        let q = [0.1, -0.2, 0.15, 0.5, 1.6, -0.4];
        let goal = wide.fk(&q);
        assert!(ClosedForm::new(wide.model())
            .unwrap()
            .solve(&goal, &q)
            .is_some());
        assert_eq!(cf.solve(&goal, &q), None);
    }

    #[test]
    fn other_shapes_are_refused_with_the_reason() {
        let mut m = model();
        m.joints[5].a = 0.0;
        let why = ClosedForm::new(&m).unwrap_err().to_string();
        assert!(why.contains("A of joint 6"), "{why}");
        let mut m = model();
        m.joints[4].a = 0.002;
        assert!(ClosedForm::new(&m)
            .unwrap_err()
            .to_string()
            .contains("A of joint 5"));
        let mut m = model();
        m.joints[5].alpha = 0.3;
        assert!(ClosedForm::new(&m)
            .unwrap_err()
            .to_string()
            .contains("alpha of joint 6"));
        let mut m = model();
        m.joints[2].joint_type = JointType::Revolute;
        assert!(ClosedForm::new(&m)
            .unwrap_err()
            .to_string()
            .contains("joint 3"));
    }

    #[test]
    fn a_tool_tip_offset_with_a_translation_and_exact_right_angles_still_round_trip() {
        // the same arm with exact ±π/2 twists and a tip 10 mm beyond the yaw axis along the jaw
        let mut m = model();
        for j in m.joints.iter_mut() {
            j.alpha = (j.alpha / std::f64::consts::FRAC_PI_2).round() * std::f64::consts::FRAC_PI_2;
        }
        m.tooltip_offset[(1, 3)] = 0.0102;
        let psm = Psm::new(m).unwrap();
        let cf = ClosedForm::new(psm.model()).unwrap();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(12);
        for _ in 0..500 {
            let q = random_q(&psm, &mut rng);
            let goal = psm.fk(&q);
            let got = cf.solve(&goal, &q).expect("an answer inside the limits");
            let (pe, oe) = psm.pose_error(&got, &goal);
            assert!(
                pe < 1e-12 && oe < 1e-12,
                "{q:?} → {got:?}: {pe:e} m, {oe:e} rad"
            );
        }
    }
}
