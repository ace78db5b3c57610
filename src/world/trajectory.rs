//! Time-synchronised trapezoidal joint trajectories, as the dVRK's `move_jp`/`move_cp` run them: every
//! joint starts and stops together, the slowest joint sets the duration under its velocity/acceleration limits.

/// One joint's trapezoidal (or triangular) velocity profile from 0 to `distance` in `duration_s`.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Profile {
    start: f64,
    /// Signed travel.
    distance: f64,
    cruise_velocity: f64,
    acceleration: f64,
}

impl Profile {
    fn position(&self, t: f64, duration_s: f64) -> f64 {
        let d = self.distance.abs();
        if d == 0.0 || self.cruise_velocity == 0.0 {
            return self.start;
        }
        let (v, a) = (self.cruise_velocity, self.acceleration);
        let t_acc = v / a;
        let s = if t <= 0.0 {
            0.0
        } else if t >= duration_s {
            d
        } else if t < t_acc {
            0.5 * a * t * t
        } else if t <= duration_s - t_acc {
            0.5 * a * t_acc * t_acc + v * (t - t_acc)
        } else {
            let r = duration_s - t;
            d - 0.5 * a * r * r
        };
        self.start + self.distance.signum() * s.min(d)
    }
}

/// Shortest time to travel `distance` (≥ 0) from rest to rest under `velocity` and `acceleration`.
pub fn minimum_duration_s(distance: f64, velocity: f64, acceleration: f64) -> f64 {
    if distance <= 0.0 {
        return 0.0;
    }
    if distance >= velocity * velocity / acceleration {
        distance / velocity + velocity / acceleration
    } else {
        2.0 * (distance / acceleration).sqrt()
    }
}

/// A rest-to-rest move of several joints that all take the same time.
#[derive(Debug, Clone, PartialEq)]
pub struct JointTrajectory {
    profiles: Vec<Profile>,
    goal: Vec<f64>,
    duration_s: f64,
}

/// Why a trajectory cannot be planned.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TrajectoryError {
    #[error("start has {start} joints, goal {goal}, limits {velocity}/{acceleration}")]
    Sizes {
        start: usize,
        goal: usize,
        velocity: usize,
        acceleration: usize,
    },
    #[error("joint {joint}: {what} must be finite{positive}, got {value}")]
    Value {
        joint: usize,
        what: &'static str,
        positive: &'static str,
        value: f64,
    },
}

impl JointTrajectory {
    /// Plans `start → goal` under per-joint velocity and acceleration limits (all positive).
    pub fn plan(
        start: &[f64],
        goal: &[f64],
        velocity: &[f64],
        acceleration: &[f64],
    ) -> Result<Self, TrajectoryError> {
        let n = start.len();
        if goal.len() != n || velocity.len() != n || acceleration.len() != n {
            return Err(TrajectoryError::Sizes {
                start: n,
                goal: goal.len(),
                velocity: velocity.len(),
                acceleration: acceleration.len(),
            });
        }
        for j in 0..n {
            let checks = [
                ("start", start[j], false),
                ("goal", goal[j], false),
                ("velocity limit", velocity[j], true),
                ("acceleration limit", acceleration[j], true),
            ];
            for (what, value, positive) in checks {
                if !value.is_finite() || (positive && value <= 0.0) {
                    return Err(TrajectoryError::Value {
                        joint: j + 1,
                        what,
                        positive: if positive { " and positive" } else { "" },
                        value,
                    });
                }
            }
        }
        let duration_s = (0..n)
            .map(|j| minimum_duration_s((goal[j] - start[j]).abs(), velocity[j], acceleration[j]))
            .fold(0.0, f64::max);
        let profiles = (0..n)
            .map(|j| {
                let distance = goal[j] - start[j];
                let a = acceleration[j];
                // Keep the acceleration, lower the cruise velocity so that the move lasts `duration_s`:
                // d = v (T − v/a)  ⇒  v = (aT − √(a²T² − 4ad)) / 2.
                let disc = (a * a * duration_s * duration_s - 4.0 * a * distance.abs()).max(0.0);
                let cruise_velocity = if distance == 0.0 {
                    0.0
                } else {
                    ((a * duration_s - disc.sqrt()) / 2.0).min(velocity[j])
                };
                Profile {
                    start: start[j],
                    distance,
                    cruise_velocity,
                    acceleration: a,
                }
            })
            .collect();
        Ok(Self {
            profiles,
            goal: goal.to_vec(),
            duration_s,
        })
    }

    pub fn duration_s(&self) -> f64 {
        self.duration_s
    }

    pub fn goal(&self) -> &[f64] {
        &self.goal
    }

    /// Joint positions `t_s` after the start (the goal exactly once `t_s ≥ duration`).
    pub fn position_at(&self, t_s: f64, out: &mut [f64]) {
        if t_s >= self.duration_s {
            out.copy_from_slice(&self.goal);
            return;
        }
        for (o, p) in out.iter_mut().zip(&self.profiles) {
            *o = p.position(t_s, self.duration_s);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const V: [f64; 2] = [1.5, 0.2];
    const A: [f64; 2] = [1.5, 0.2];

    #[test]
    fn minimum_durations_follow_the_trapezoid_and_triangle_formulas() {
        // Trapezoid: d ≥ v²/a: T = d/v + v/a.
        assert!((minimum_duration_s(2.0, 1.0, 1.0) - 3.0).abs() < 1e-12);
        // Triangle: T = 2√(d/a).
        assert!((minimum_duration_s(0.25, 1.0, 1.0) - 1.0).abs() < 1e-12);
        assert_eq!(minimum_duration_s(0.0, 1.0, 1.0), 0.0);
    }

    #[test]
    fn joints_start_and_end_together_and_respect_limits() {
        let tr = JointTrajectory::plan(&[0.0, 0.1], &[1.0, 0.101], &V, &A).unwrap();
        let t_expected = minimum_duration_s(1.0, V[0], A[0]);
        assert!((tr.duration_s() - t_expected).abs() < 1e-12);
        let mut prev = [0.0, 0.1];
        let mut prev_v = [0.0, 0.0];
        let dt = 1e-3;
        let steps = (tr.duration_s() / dt).ceil() as usize + 2;
        for k in 1..=steps {
            let mut q = [0.0; 2];
            tr.position_at(k as f64 * dt, &mut q);
            for j in 0..2 {
                let v = (q[j] - prev[j]) / dt;
                assert!(v.abs() <= V[j] * (1.0 + 1e-9), "joint {j} speed {v}");
                assert!(
                    ((v - prev_v[j]) / dt).abs() <= A[j] * 1.01 + 1e-6,
                    "joint {j} accel"
                );
                prev_v[j] = v;
            }
            prev = q;
        }
        assert_eq!(prev, [1.0, 0.101]);
        // The slow joint is half-way at half time (symmetric profile).
        let mut mid = [0.0; 2];
        tr.position_at(tr.duration_s() / 2.0, &mut mid);
        assert!((mid[1] - 0.1005).abs() < 1e-9);
        assert!((mid[0] - 0.5).abs() < 1e-9);
    }

    #[test]
    fn bad_limits_are_refused() {
        assert!(JointTrajectory::plan(&[0.0], &[1.0], &[0.0], &[1.0]).is_err());
        assert!(JointTrajectory::plan(&[0.0], &[f64::NAN], &[1.0], &[1.0]).is_err());
        assert!(JointTrajectory::plan(&[0.0], &[1.0, 2.0], &[1.0], &[1.0]).is_err());
    }
}
