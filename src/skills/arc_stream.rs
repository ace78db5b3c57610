//! Streaming a held needle along its throw's circle: one `servo_cp` setpoint per control period, timed
//! so that no joint exceeds the dVRK's `move_cp` velocity and acceleration limits (models/SOURCES.md).

use nalgebra::Isometry3;

use crate::kinematics::{JointPositions, KinematicsError, Psm, NUM_JOINTS};
use crate::world::trajectory::{JointTrajectory, TrajectoryError};
use crate::world::ThrowArc;

/// Progress step (rad) at which the path's joint rates are sampled. Chosen: 0.02 rad (0.2 mm of
/// needle), fine against the ~3 rad of a throw.
pub const SAMPLE_STEP_RAD: f64 = 0.02;
/// A setpoint may move a joint at most this many times its velocity limit × period: more is an IK
/// branch flip (the roll by a whole turn, the wrist by half), never a smooth path. Chosen: 2.
pub const MAX_STEP_FACTOR: f64 = 2.0;

/// The jaws carrying a needle (held by `jaw_from_needle`) along `arc` from `from_rad` to `to_rad` of
/// progress (the tip's angle past the entry point, [`ThrowArc`]).
#[derive(Debug, Clone, PartialEq)]
pub struct ArcPath {
    pub arc: ThrowArc,
    pub jaw_from_needle: Isometry3<f64>,
    pub from_rad: f64,
    pub to_rad: f64,
}

impl ArcPath {
    /// The tool tip (jaw) pose, world frame, with the needle at `progress_rad`.
    pub fn jaw_pose(&self, progress_rad: f64) -> Isometry3<f64> {
        self.arc.needle_pose(progress_rad) * self.jaw_from_needle.inverse()
    }
}

/// The setpoints of one stream and the joints the arm ends at.
#[derive(Debug, Clone, PartialEq)]
pub struct ArcStream {
    /// One world-frame tool-tip goal per control period; the last one is the path's end.
    pub setpoints: Vec<Isometry3<f64>>,
    /// Progress of each setpoint (rad).
    pub progress_rad: Vec<f64>,
    /// Joints after each setpoint, each solved from the one before (as the arm's servo does).
    pub joints: Vec<JointPositions>,
}

/// Why a needle cannot be streamed along a path.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ArcStreamError {
    /// IK found no joints for a pose.
    #[error("unreachable goal: {0}")]
    Unreachable(#[source] KinematicsError),
    /// IK found no joints for the pose at this progress along the path.
    #[error("at progress {progress_rad:.3} rad: unreachable goal: {source}")]
    UnreachableAt {
        progress_rad: f64,
        #[source]
        source: KinematicsError,
    },
    /// Between two setpoints joint `joint` (from 1) would jump by `jump` (rad or m): an IK branch flip.
    #[error("at progress {progress_rad:.3} rad joint {joint} ({name}) would jump {jump:.3} (an IK branch flip)")]
    BranchFlip {
        progress_rad: f64,
        joint: usize,
        name: String,
        jump: f64,
    },
    /// The progress profile cannot be planned.
    #[error(transparent)]
    Trajectory(#[from] TrajectoryError),
}

/// An arm as the streaming needs it: kinematics and placement.
pub struct StreamArm<'a> {
    pub psm: &'a Psm,
    pub world_from_rcm: &'a Isometry3<f64>,
    pub period_s: f64,
}

impl StreamArm<'_> {
    /// IK of a world-frame tool-tip goal from `seed`.
    pub fn ik(
        &self,
        goal: &Isometry3<f64>,
        seed: &JointPositions,
    ) -> Result<JointPositions, ArcStreamError> {
        self.psm
            .ik(&(self.world_from_rcm.inverse() * goal), seed)
            .map_err(ArcStreamError::Unreachable)
    }

    /// Plans the stream along `path` from the arm's joints `q0` (at the path's start). The needle's
    /// rate along the circle is the highest at which every joint stays within the dVRK's move limits
    /// (a trapezoid in progress: cruise ω = minᵢ vᵢ / max|dqᵢ/dp|, ramps α = minᵢ aᵢ / max|dqᵢ/dp|).
    /// Errors name the progress at which a pose is out of reach or the IK branch flips.
    pub fn plan(&self, path: &ArcPath, q0: &JointPositions) -> Result<ArcStream, ArcStreamError> {
        let span = path.to_rad - path.from_rad;
        let limits = &self.psm.model().move_limits;
        // Joint rates per radian of progress along the path.
        let samples = ((span.abs() / SAMPLE_STEP_RAD).ceil() as usize).max(1);
        let mut rate = [0.0_f64; NUM_JOINTS];
        let mut q = *q0;
        for k in 1..=samples {
            let p = path.from_rad + span * k as f64 / samples as f64;
            let next = self.ik_at(&path.jaw_pose(p), &q, p)?;
            let dp = span.abs() / samples as f64;
            for i in 0..NUM_JOINTS {
                rate[i] = rate[i].max((next[i] - q[i]).abs() / dp);
            }
            q = next;
        }
        let mut omega = f64::INFINITY;
        let mut alpha = f64::INFINITY;
        for ((r, v), a) in rate.iter().zip(&limits.velocity).zip(&limits.acceleration) {
            if *r > 1e-9 {
                omega = omega.min(v / r);
                alpha = alpha.min(a / r);
            }
        }
        if !omega.is_finite() || !alpha.is_finite() {
            // No joint moves: a path of zero length.
            omega = 1.0;
            alpha = 1.0;
        }
        tracing::trace!(omega, alpha, ?rate, "arc rate");
        let profile = JointTrajectory::plan(&[path.from_rad], &[path.to_rad], &[omega], &[alpha])?;
        let periods = ((profile.duration_s() / self.period_s).ceil() as usize).max(1);
        let mut stream = ArcStream {
            setpoints: Vec::with_capacity(periods),
            progress_rad: Vec::with_capacity(periods),
            joints: Vec::with_capacity(periods),
        };
        let mut q = *q0;
        for k in 1..=periods {
            let mut p = [0.0];
            profile.position_at(k as f64 * self.period_s, &mut p);
            let goal = path.jaw_pose(p[0]);
            let next = self.ik_at(&goal, &q, p[0])?;
            for i in 0..NUM_JOINTS {
                let allowed = MAX_STEP_FACTOR * limits.velocity[i] * self.period_s;
                if (next[i] - q[i]).abs() > allowed {
                    return Err(ArcStreamError::BranchFlip {
                        progress_rad: p[0],
                        joint: i + 1,
                        name: self.psm.model().joints[i].name.clone(),
                        jump: next[i] - q[i],
                    });
                }
            }
            stream.setpoints.push(goal);
            stream.progress_rad.push(p[0]);
            stream.joints.push(next);
            q = next;
        }
        Ok(stream)
    }

    /// IK of the pose at `progress_rad` along a path.
    fn ik_at(
        &self,
        goal: &Isometry3<f64>,
        seed: &JointPositions,
        progress_rad: f64,
    ) -> Result<JointPositions, ArcStreamError> {
        self.psm
            .ik(&(self.world_from_rcm.inverse() * goal), seed)
            .map_err(|source| ArcStreamError::UnreachableAt {
                progress_rad,
                source,
            })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::world::layout::jaw_from_needle;
    use crate::world::{SceneConfig, Throw};
    use nalgebra::Point3;

    const R: f64 = 0.01018;

    fn setup() -> (Psm, Isometry3<f64>, ThrowArc) {
        let scene =
            SceneConfig::load(&crate::models::models_dir(None).join("scenes/mts.toml")).unwrap();
        let layout = scene.layout(0).unwrap();
        let arm = layout.arm("PSM1").unwrap();
        let psm = Psm::load(&arm.arm_file).unwrap();
        let throw = Throw {
            id: 1,
            entry: Point3::new(0.02, -0.007, 0.0),
            exit: Point3::new(0.02, 0.007, 0.0),
        };
        (psm, arm.world_from_rcm, throw.arc(R).unwrap())
    }

    #[test]
    fn a_stream_follows_the_circle_within_the_move_limits() {
        let (psm, world_from_rcm, arc) = setup();
        let path = ArcPath {
            arc: arc.clone(),
            jaw_from_needle: jaw_from_needle(R, 25.0, 0.007, -1.0),
            from_rad: -0.3,
            to_rad: arc.tip_out_rad() + 0.6,
        };
        let arm = StreamArm {
            psm: &psm,
            world_from_rcm: &world_from_rcm,
            period_s: 0.01,
        };
        let q0 = arm
            .ik(&path.jaw_pose(-0.3), &[0.0, 0.0, 0.1, 0.0, 0.0, 0.0])
            .unwrap();
        let stream = arm.plan(&path, &q0).unwrap();
        assert!(
            stream.setpoints.len() > 5,
            "{} periods",
            stream.setpoints.len()
        );
        assert_eq!(*stream.progress_rad.last().unwrap(), path.to_rad);
        // Progress grows monotonically and every setpoint puts the needle on the circle.
        let mut last = path.from_rad;
        for (p, goal) in stream.progress_rad.iter().zip(&stream.setpoints) {
            assert!(*p >= last);
            last = *p;
            let (on, off) = arc.project(&(goal * path.jaw_from_needle), *p);
            assert!((on - p).abs() < 1e-9 && off < 1e-9);
        }
        // No joint moves faster than its dVRK move limit (10 % slack for sampling the path's rate).
        let v = psm.model().move_limits.velocity;
        let mut q = q0;
        for next in &stream.joints {
            for i in 0..NUM_JOINTS {
                assert!((next[i] - q[i]).abs() / 0.01 <= 1.1 * v[i], "joint {i}");
            }
            q = *next;
        }
    }

    #[test]
    fn an_unreachable_path_is_an_error_not_a_panic() {
        let (psm, world_from_rcm, arc) = setup();
        let far = ThrowArc {
            world_from_circle: nalgebra::Translation3::new(0.5, 0.0, 0.0) * arc.world_from_circle,
            ..arc.clone()
        };
        let path = ArcPath {
            arc: far,
            jaw_from_needle: jaw_from_needle(R, 25.0, 0.007, -1.0),
            from_rad: -0.3,
            to_rad: 1.0,
        };
        let arm = StreamArm {
            psm: &psm,
            world_from_rcm: &world_from_rcm,
            period_s: 0.01,
        };
        let err = arm
            .plan(&path, &[0.0, 0.0, 0.1, 0.0, 0.0, 0.0])
            .unwrap_err()
            .to_string();
        assert!(err.contains("unreachable"), "{err}");
    }
}
