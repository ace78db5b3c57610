//! Capsules (a segment swept by a sphere) and the exact distance between two of them: the shape the
//! coordination check keeps apart. A capsule around each of the sim's instrument bodies contains it.

use nalgebra::{Point3, Vector3};

/// All points within `radius_m` of the segment `a`–`b` (world frame, metres).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Capsule {
    pub a: Point3<f64>,
    pub b: Point3<f64>,
    pub radius_m: f64,
}

impl Capsule {
    pub fn new(a: Point3<f64>, b: Point3<f64>, radius_m: f64) -> Self {
        Self { a, b, radius_m }
    }

    /// The same capsule, `by_m` fatter.
    pub fn inflated(&self, by_m: f64) -> Self {
        Self {
            radius_m: self.radius_m + by_m,
            ..*self
        }
    }

    /// Centre and radius of a sphere that contains the capsule (a cheap first test).
    pub fn bounding_sphere(&self) -> (Point3<f64>, f64) {
        let centre = nalgebra::center(&self.a, &self.b);
        (centre, (self.b - self.a).norm() / 2.0 + self.radius_m)
    }

    /// Distance between the surfaces (negative when they overlap).
    pub fn distance_m(&self, other: &Capsule) -> f64 {
        segment_distance_m(&self.a, &self.b, &other.a, &other.b) - self.radius_m - other.radius_m
    }

    /// Distance from `p` to the capsule's surface (negative inside).
    pub fn point_distance_m(&self, p: &Point3<f64>) -> f64 {
        let ab = self.b - self.a;
        let len2 = ab.norm_squared();
        let t = if len2 > 0.0 {
            ((p - self.a).dot(&ab) / len2).clamp(0.0, 1.0)
        } else {
            0.0
        };
        (p - (self.a + ab * t)).norm() - self.radius_m
    }
}

/// Shortest distance between segments `p1`–`q1` and `p2`–`q2` (Ericson, *Real-Time Collision
/// Detection*, §5.1.9: closest points of two segments, degenerate segments included).
pub fn segment_distance_m(
    p1: &Point3<f64>,
    q1: &Point3<f64>,
    p2: &Point3<f64>,
    q2: &Point3<f64>,
) -> f64 {
    const EPS: f64 = 1e-18;
    let d1: Vector3<f64> = q1 - p1;
    let d2: Vector3<f64> = q2 - p2;
    let r: Vector3<f64> = p1 - p2;
    let a = d1.norm_squared();
    let e = d2.norm_squared();
    let f = d2.dot(&r);
    let (s, t);
    if a <= EPS && e <= EPS {
        return r.norm();
    }
    if a <= EPS {
        s = 0.0;
        t = (f / e).clamp(0.0, 1.0);
    } else {
        let c = d1.dot(&r);
        if e <= EPS {
            t = 0.0;
            s = (-c / a).clamp(0.0, 1.0);
        } else {
            let b = d1.dot(&d2);
            let denom = a * e - b * b;
            let s0 = if denom > EPS * a * e {
                ((b * f - c * e) / denom).clamp(0.0, 1.0)
            } else {
                0.0
            };
            let t0 = (b * s0 + f) / e;
            if t0 < 0.0 {
                t = 0.0;
                s = (-c / a).clamp(0.0, 1.0);
            } else if t0 > 1.0 {
                t = 1.0;
                s = ((b - c) / a).clamp(0.0, 1.0);
            } else {
                t = t0;
                s = s0;
            }
        }
    }
    ((p1 + d1 * s) - (p2 + d2 * t)).norm()
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn p(x: f64, y: f64, z: f64) -> Point3<f64> {
        Point3::new(x, y, z)
    }

    /// Distance by dense sampling of both segments (an upper bound within the step's error).
    fn brute(p1: &Point3<f64>, q1: &Point3<f64>, p2: &Point3<f64>, q2: &Point3<f64>) -> f64 {
        let n = 400;
        let mut best = f64::INFINITY;
        for i in 0..=n {
            let a = p1 + (q1 - p1) * (i as f64 / n as f64);
            let ab = q2 - p2;
            let t = if ab.norm_squared() > 0.0 {
                ((a - p2).dot(&ab) / ab.norm_squared()).clamp(0.0, 1.0)
            } else {
                0.0
            };
            best = best.min((a - (p2 + ab * t)).norm());
        }
        best
    }

    #[test]
    fn crossing_parallel_and_degenerate_segments() {
        // Crossing at right angles 2 apart in z.
        let d = segment_distance_m(
            &p(-1.0, 0.0, 0.0),
            &p(1.0, 0.0, 0.0),
            &p(0.0, -1.0, 2.0),
            &p(0.0, 1.0, 2.0),
        );
        assert!((d - 2.0).abs() < 1e-12);
        // Parallel, overlapping in x, 0.5 apart.
        let d = segment_distance_m(
            &p(0.0, 0.0, 0.0),
            &p(1.0, 0.0, 0.0),
            &p(0.5, 0.5, 0.0),
            &p(2.0, 0.5, 0.0),
        );
        assert!((d - 0.5).abs() < 1e-12);
        // Collinear, end to end 1 apart.
        let d = segment_distance_m(
            &p(0.0, 0.0, 0.0),
            &p(1.0, 0.0, 0.0),
            &p(2.0, 0.0, 0.0),
            &p(3.0, 0.0, 0.0),
        );
        assert!((d - 1.0).abs() < 1e-12);
        // A point and a segment.
        let d = segment_distance_m(
            &p(0.0, 3.0, 0.0),
            &p(0.0, 3.0, 0.0),
            &p(-1.0, 0.0, 0.0),
            &p(1.0, 0.0, 0.0),
        );
        assert!((d - 3.0).abs() < 1e-12);
    }

    #[test]
    fn capsule_distance_subtracts_the_radii() {
        let a = Capsule::new(p(0.0, 0.0, 0.0), p(1.0, 0.0, 0.0), 0.1);
        let b = Capsule::new(p(0.5, 0.0, 1.0), p(0.5, 0.0, 2.0), 0.2);
        assert!((a.distance_m(&b) - 0.7).abs() < 1e-12);
        assert!((a.inflated(0.3).distance_m(&b) - 0.4).abs() < 1e-12);
        assert!((a.point_distance_m(&p(2.0, 0.0, 0.0)) - 0.9).abs() < 1e-12);
        let (c, r) = a.bounding_sphere();
        assert!((c - p(0.5, 0.0, 0.0)).norm() < 1e-12 && (r - 0.6).abs() < 1e-12);
    }

    proptest! {
        #[test]
        fn segment_distance_matches_dense_sampling(
            c in prop::array::uniform12(-1.0f64..1.0),
        ) {
            let (p1, q1) = (p(c[0], c[1], c[2]), p(c[3], c[4], c[5]));
            let (p2, q2) = (p(c[6], c[7], c[8]), p(c[9], c[10], c[11]));
            let exact = segment_distance_m(&p1, &q1, &p2, &q2);
            let sampled = brute(&p1, &q1, &p2, &q2);
            // Exact is never above the sampled distance, and at most one sampling step below it.
            prop_assert!(exact <= sampled + 1e-12, "{exact} > {sampled}");
            prop_assert!(sampled - exact <= (q1 - p1).norm() / 400.0 + 1e-9, "{exact} vs {sampled}");
            let swapped = segment_distance_m(&p2, &q2, &p1, &q1);
            prop_assert!((exact - swapped).abs() < 1e-9);
        }
    }
}
