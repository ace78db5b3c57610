//! A PSM's kinematics over KDL: FK of the tool tip and of every link, the Jacobian, and checked IK.
//! The only user of the cxx bridge; everything here speaks nalgebra.

use nalgebra::{Isometry3, Matrix4, Matrix6, Rotation3, Translation3, UnitQuaternion, Vector3};

use super::closed_form::ClosedForm;
use super::kdl_ffi::ffi;
use super::model::{JointType, PsmModel};

/// Number of arm + tool joints (the jaw is separate).
pub const NUM_JOINTS: usize = 6;
/// Joint positions of one PSM: yaw, pitch (rad), insertion (m), roll, wrist pitch, wrist yaw (rad).
pub type JointPositions = [f64; NUM_JOINTS];
/// DH frames 1..6, then the tool tip.
pub const NUM_LINK_FRAMES: usize = NUM_JOINTS + 1;
/// What [`Psm::link_frames_array`] returns: every link frame of one pose, base (RCM) frame.
pub type LinkFrames = [Isometry3<f64>; NUM_LINK_FRAMES];

/// Goals closer than this to the RCM are refused, as the dVRK does.
pub const MIN_DISTANCE_FROM_RCM_M: f64 = 0.001;
/// An IK answer must reproduce the goal this well.
pub const IK_POSITION_TOLERANCE_M: f64 = 1e-6;
pub const IK_ORIENTATION_TOLERANCE_RAD: f64 = 1e-6;
/// KDL NR_JL's iteration cap and convergence threshold (on each twist component).
const NR_JL_ITERATIONS: u32 = 500;
const NR_JL_EPS: f64 = 1e-10;

/// Why a kinematics request could not be met.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum KinematicsError {
    #[error("KDL refused the chain: {0}")]
    Chain(String),
    #[error("goal is {distance_m:.6} m from the RCM; goals closer than {min_m} m are refused")]
    TooCloseToRcm { distance_m: f64, min_m: f64 },
    #[error("goal pose is not valid: {0}")]
    InvalidGoal(String),
    #[error(
        "goal needs joint {joint} ({name}) beyond its limit: {value:.6} outside [{min:.6}, {max:.6}]"
    )]
    JointLimit {
        joint: usize,
        name: String,
        value: f64,
        min: f64,
        max: f64,
    },
    #[error(
        "goal is unreachable: best solution misses it by {position_error_m:.3e} m and {orientation_error_rad:.3e} rad"
    )]
    Unreachable {
        position_error_m: f64,
        orientation_error_rad: f64,
    },
}

/// Why an arm file could not be made into a [`Psm`]: the files, or KDL's chain.
#[derive(Debug, thiserror::Error)]
pub enum PsmLoadError {
    #[error(transparent)]
    File(#[from] crate::files::FileError),
    #[error(transparent)]
    Kinematics(#[from] KinematicsError),
}

/// A PSM kinematic model ready for FK and IK.
pub struct Psm {
    model: PsmModel,
    chain: cxx::UniquePtr<ffi::KdlChain>,
    /// The closed-form IK seed, when the arm has the shape it solves.
    closed_form: Option<ClosedForm>,
}

impl std::fmt::Debug for Psm {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Psm")
            .field("source", &self.model.source)
            .finish()
    }
}

fn to_pose(iso: &Isometry3<f64>) -> ffi::Pose {
    let m = iso.to_homogeneous();
    let mut out = [0.0; 16];
    for r in 0..4 {
        for c in 0..4 {
            out[r * 4 + c] = m[(r, c)];
        }
    }
    ffi::Pose { m: out }
}

fn from_pose(p: &ffi::Pose) -> Isometry3<f64> {
    let m = Matrix4::from_fn(|r, c| p.m[r * 4 + c]);
    isometry_from_matrix(&m)
}

/// A rigid 4×4 as an isometry (the rotation is re-orthonormalised through a quaternion).
pub fn isometry_from_matrix(m: &Matrix4<f64>) -> Isometry3<f64> {
    let r = Rotation3::from_matrix_unchecked(m.fixed_view::<3, 3>(0, 0).into_owned());
    Isometry3::from_parts(
        Translation3::new(m[(0, 3)], m[(1, 3)], m[(2, 3)]),
        UnitQuaternion::from_rotation_matrix(&r),
    )
}

impl Psm {
    /// Builds the KDL chain for `model`.
    pub fn new(model: PsmModel) -> Result<Self, KinematicsError> {
        if model.joints.len() != NUM_JOINTS {
            return Err(KinematicsError::Chain(format!(
                "a PSM has {NUM_JOINTS} joints, the model has {}",
                model.joints.len()
            )));
        }
        let rows: Vec<ffi::DhJoint> = model
            .joints
            .iter()
            .map(|j| ffi::DhJoint {
                alpha: j.alpha,
                a: j.a,
                theta: j.theta,
                d: j.d,
                prismatic: j.joint_type == JointType::Prismatic,
                offset: j.offset,
                qmin: j.qmin,
                qmax: j.qmax,
            })
            .collect();
        let tip = to_pose(&isometry_from_matrix(&model.tooltip_offset));
        let chain =
            ffi::new_kdl_chain(&rows, &tip).map_err(|e| KinematicsError::Chain(e.to_string()))?;
        let closed_form = match ClosedForm::new(&model) {
            Ok(c) => Some(c),
            Err(why) => {
                tracing::debug!(arm = %model.source.display(), "{why}; IK is iterative");
                None
            }
        };
        Ok(Self {
            model,
            chain,
            closed_form,
        })
    }

    /// Loads an arm file and builds its chain.
    pub fn load(arm_file: &std::path::Path) -> Result<Self, PsmLoadError> {
        Ok(Self::new(PsmModel::load(arm_file)?)?)
    }

    pub fn model(&self) -> &PsmModel {
        &self.model
    }

    /// Lower and upper joint limits.
    pub fn limits(&self) -> (JointPositions, JointPositions) {
        let mut lo = [0.0; NUM_JOINTS];
        let mut hi = [0.0; NUM_JOINTS];
        for (i, j) in self.model.joints.iter().enumerate() {
            lo[i] = j.qmin;
            hi[i] = j.qmax;
        }
        (lo, hi)
    }

    /// Tool-tip pose in the arm's base (RCM) frame: the dVRK's `measured_cp` with an identity base frame.
    pub fn fk(&self, q: &JointPositions) -> Isometry3<f64> {
        from_pose(&self.chain.fk(q).expect("chain has NUM_JOINTS joints"))
    }

    /// DH frames 1..6 after their joints, then the tool tip, all in the base (RCM) frame.
    pub fn link_frames(&self, q: &JointPositions) -> Vec<Isometry3<f64>> {
        self.link_frames_array(q).to_vec()
    }

    /// [`Self::link_frames`] without allocating: one pass down the KDL chain (the sim's per-tick call).
    /// The last frame is bit for bit [`Self::fk`].
    pub fn link_frames_array(&self, q: &JointPositions) -> LinkFrames {
        let mut poses = [ffi::Pose { m: [0.0; 16] }; NUM_LINK_FRAMES];
        self.chain
            .link_frames_into(q, &mut poses)
            .expect("chain has NUM_JOINTS joints and NUM_LINK_FRAMES frames");
        poses.map(|p| from_pose(&p))
    }

    /// Geometric Jacobian at the tool tip, in the base frame (rows: vx vy vz wx wy wz).
    pub fn jacobian(&self, q: &JointPositions) -> Matrix6<f64> {
        let j = self.chain.jacobian(q).expect("chain has NUM_JOINTS joints");
        Matrix6::from_row_slice(&j)
    }

    /// Joints that put the tool tip at `goal` (base frame), starting from `seed` (usually the current
    /// joints). When the arm has the RCM + pitch/yaw wrist shape, the closed form's answer inside the
    /// limits nearest the seed (roll on the 2π turn nearest the seed's, as the dVRK does) seeds KDL's
    /// joint-limited Newton–Raphson, which checks and refines it; otherwise, or when that fails, the
    /// iterative path of [`Self::ik_iterative`]. The answer is checked against the goal and the limits.
    pub fn ik(
        &self,
        goal: &Isometry3<f64>,
        seed: &JointPositions,
    ) -> Result<JointPositions, KinematicsError> {
        self.validate_goal(goal)?;
        let seed = self.clamped(seed);
        if let Some(start) = self.closed_form_seed(goal, &seed) {
            if let Some(q) = self.refine(goal, &start) {
                return self.checked(q);
            }
        }
        self.iterative(goal, &seed)
    }

    /// IK by KDL's solvers alone: joint-limited Newton–Raphson from the seed; then Levenberg–Marquardt
    /// from the seed and from a few fixed starts, each refined by NR_JL. What [`Self::ik`] falls back
    /// to, kept callable to compare with.
    pub fn ik_iterative(
        &self,
        goal: &Isometry3<f64>,
        seed: &JointPositions,
    ) -> Result<JointPositions, KinematicsError> {
        self.validate_goal(goal)?;
        self.iterative(goal, &self.clamped(seed))
    }

    /// Whether this arm's IK starts from the closed form (the arm has the RCM + pitch/yaw wrist shape).
    pub fn has_closed_form_ik(&self) -> bool {
        self.closed_form.is_some()
    }

    /// Finite, and not closer to the RCM than the dVRK accepts.
    fn validate_goal(&self, goal: &Isometry3<f64>) -> Result<(), KinematicsError> {
        let p = goal.translation.vector;
        if !p.iter().all(|v| v.is_finite()) || !goal.rotation.coords.iter().all(|v| v.is_finite()) {
            return Err(KinematicsError::InvalidGoal("non-finite value".into()));
        }
        if p.norm() < MIN_DISTANCE_FROM_RCM_M {
            return Err(KinematicsError::TooCloseToRcm {
                distance_m: p.norm(),
                min_m: MIN_DISTANCE_FROM_RCM_M,
            });
        }
        Ok(())
    }

    fn clamped(&self, q: &[f64]) -> JointPositions {
        let (lo, hi) = self.limits();
        std::array::from_fn(|i| q[i].clamp(lo[i], hi[i]))
    }

    /// The closed form's answer inside the limits nearest `seed`, if the arm has one and the goal too.
    fn closed_form_seed(
        &self,
        goal: &Isometry3<f64>,
        seed: &JointPositions,
    ) -> Option<JointPositions> {
        self.closed_form.as_ref()?.solve(goal, seed)
    }

    /// KDL's NR_JL from `start`; its answer if it reaches the goal.
    fn refine(&self, goal: &Isometry3<f64>, start: &JointPositions) -> Option<JointPositions> {
        let out = self
            .chain
            .ik_nr_jl(&to_pose(goal), start, NR_JL_ITERATIONS, NR_JL_EPS)
            .ok()?;
        let q = self.clamped(&out.q);
        self.reaches(&q, goal).then_some(q)
    }

    /// Whether FK(q) is on `goal` within the IK tolerances.
    fn reaches(&self, q: &JointPositions, goal: &Isometry3<f64>) -> bool {
        let (pe, oe) = self.pose_error(q, goal);
        pe <= IK_POSITION_TOLERANCE_M && oe <= IK_ORIENTATION_TOLERANCE_RAD
    }

    /// KDL's solvers from the (clamped) seed and from fixed starts; the first answer that reaches the
    /// goal, else the error that explains the best miss.
    fn iterative(
        &self,
        goal: &Isometry3<f64>,
        seed: &JointPositions,
    ) -> Result<JointPositions, KinematicsError> {
        let target = to_pose(goal);
        let mut best: Option<(f64, f64, JointPositions)> = None;
        let consider = |q: JointPositions, best: &mut Option<(f64, f64, JointPositions)>| {
            let (pe, oe) = self.pose_error(&q, goal);
            let ok = pe <= IK_POSITION_TOLERANCE_M && oe <= IK_ORIENTATION_TOLERANCE_RAD;
            let score = pe + oe * 0.01;
            if best.as_ref().is_none_or(|b| score < b.0 + b.1 * 0.01) {
                *best = Some((pe, oe, q));
            }
            ok
        };
        for start in &self.iterative_starts(goal, seed) {
            if let Ok(out) = self
                .chain
                .ik_nr_jl(&target, start, NR_JL_ITERATIONS, NR_JL_EPS)
            {
                if consider(self.clamped(&out.q), &mut best) {
                    return self.checked(best.expect("just set").2);
                }
            }
            if let Ok(out) = self.chain.ik_lma(&target, start, 500, 1e-10) {
                let q = self.clamped(&out.q);
                if consider(q, &mut best) {
                    return self.checked(q);
                }
                if let Ok(refined) = self
                    .chain
                    .ik_nr_jl(&target, &q, NR_JL_ITERATIONS, NR_JL_EPS)
                {
                    if consider(self.clamped(&refined.q), &mut best) {
                        return self.checked(best.expect("just set").2);
                    }
                }
            }
        }
        let (pe, oe, q) = best.expect("at least one start was tried");
        Err(self.miss_error(&q, pe, oe))
    }

    /// The seed, then fixed restarts: the tool straight down at mid insertion, and the goal's own
    /// direction.
    fn iterative_starts(
        &self,
        goal: &Isometry3<f64>,
        seed: &JointPositions,
    ) -> [JointPositions; 3] {
        let (lo, hi) = self.limits();
        let p = goal.translation.vector;
        let mid_insertion = 0.5 * (lo[2] + hi[2]);
        let dir = p.normalize();
        let guess_yaw = (-dir.x).atan2(-dir.z);
        let guess_pitch = dir.y.asin();
        [
            *seed,
            self.clamped(&[0.0, 0.0, mid_insertion, 0.0, 0.0, 0.0]),
            self.clamped(&[guess_yaw, guess_pitch, p.norm().min(hi[2]), 0.0, 0.0, 0.0]),
        ]
    }

    /// No start converged: say whether a joint limit is what stops the best try `q`.
    fn miss_error(&self, q: &JointPositions, pe: f64, oe: f64) -> KinematicsError {
        let (lo, hi) = self.limits();
        for i in 0..NUM_JOINTS {
            let span = (hi[i] - lo[i]).max(1e-12);
            if (q[i] - lo[i]).abs() < 1e-6 * span || (q[i] - hi[i]).abs() < 1e-6 * span {
                let j = &self.model.joints[i];
                return KinematicsError::JointLimit {
                    joint: i + 1,
                    name: j.name.clone(),
                    value: q[i],
                    min: lo[i],
                    max: hi[i],
                };
            }
        }
        KinematicsError::Unreachable {
            position_error_m: pe,
            orientation_error_rad: oe,
        }
    }

    fn checked(&self, q: JointPositions) -> Result<JointPositions, KinematicsError> {
        for (i, j) in self.model.joints.iter().enumerate() {
            if q[i] < j.qmin || q[i] > j.qmax {
                return Err(KinematicsError::JointLimit {
                    joint: i + 1,
                    name: j.name.clone(),
                    value: q[i],
                    min: j.qmin,
                    max: j.qmax,
                });
            }
        }
        Ok(q)
    }

    /// Position (m) and orientation (rad) error of FK(q) against `goal`.
    pub fn pose_error(&self, q: &JointPositions, goal: &Isometry3<f64>) -> (f64, f64) {
        let reached = self.fk(q);
        let pe = (reached.translation.vector - goal.translation.vector).norm();
        let oe = reached.rotation.angle_to(&goal.rotation);
        (pe, oe)
    }
}

/// The tool pointing straight down (−z of the frame it is expressed in): the orientation the dVRK's
/// tool tip has in the RCM frame with all joints at zero.
pub fn tool_down_rotation() -> UnitQuaternion<f64> {
    // Columns are the tool frame's x, y, z axes in the base frame.
    let m = nalgebra::Matrix3::from_columns(&[
        Vector3::new(0.0, 1.0, 0.0),
        Vector3::new(1.0, 0.0, 0.0),
        Vector3::new(0.0, 0.0, -1.0),
    ]);
    UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(m))
}
