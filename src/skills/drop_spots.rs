//! Where over the bowl an arm opens its jaws: spots spread over the bowl's floor, taken in turn, so
//! dropped pieces lie side by side instead of stacking into one tower at the midpoint.

use nalgebra::Vector2;

/// The drop spots of one bowl, as offsets (xy, m) from its perceived midpoint.
///
/// The paper (IV-A) drops "above the midpoint of the bowl". Dropped there one after another, the
/// sim's pieces (rigid boxes carried with the same orientation) land exactly on each other: four
/// 3 mm pieces make a 12 mm tower as high as the rim, and the fifth topples it over the rim. A lab
/// filling a small basket spreads its drops instead: the first spot is the midpoint, then a ring of
/// spots as far out as a piece at any yaw still lies wholly on the floor, as many as fit side by side
/// on that ring; then the sequence starts again on top of the first layer.
#[derive(Debug, Clone, PartialEq)]
pub struct DropSpots {
    ring_radius_m: f64,
    ring_count: usize,
    piece_radius_m: f64,
}

impl DropSpots {
    /// Spots for a bowl floor of radius `floor_radius_m` and pieces whose footprint (at any yaw) fits in
    /// a circle of radius `piece_radius_m` (half the footprint's diagonal). A floor too small for a
    /// ring gives the midpoint only.
    pub fn new(floor_radius_m: f64, piece_radius_m: f64) -> Self {
        let ring_radius_m = floor_radius_m - piece_radius_m;
        // Neighbours on the ring at least a footprint's diameter apart (chord 2 r sin(π/n) ≥ 2 p).
        let ring_count = if ring_radius_m > piece_radius_m && piece_radius_m > 0.0 {
            (std::f64::consts::PI / (piece_radius_m / ring_radius_m).asin()).floor() as usize
        } else {
            0
        };
        Self {
            ring_radius_m: ring_radius_m.max(0.0),
            ring_count,
            piece_radius_m: piece_radius_m.max(0.0),
        }
    }

    /// Spots in one layer: the midpoint and the ring.
    pub fn per_layer(&self) -> usize {
        1 + self.ring_count
    }

    /// The offset of the `k`-th drop of a trial (0 first). Consecutive ring spots are taken about
    /// two-fifths of a turn apart, so two arms dropping one right after the other do not aim at
    /// neighbouring spots.
    pub fn offset(&self, k: usize) -> Vector2<f64> {
        let j = k % self.per_layer();
        if j == 0 {
            return Vector2::zeros();
        }
        let n = self.ring_count;
        let step = stride(n);
        let slot = ((j - 1) * step) % n;
        let angle = std::f64::consts::TAU * slot as f64 / n as f64;
        Vector2::new(angle.cos(), angle.sin()) * self.ring_radius_m
    }
}

impl DropSpots {
    /// The `k`-th drop of an arm that keeps to its own side of the bowl, `side` (xy) pointing from
    /// the bowl's midpoint towards that side: two spots on the ring, as close to `side` as two pieces
    /// lying side by side allow (at ±asin(piece radius / ring radius) about it), taken in turn.
    /// The midpoint if the floor has no ring or `side` is zero.
    pub fn offset_on_side(&self, k: usize, side: Vector2<f64>) -> Vector2<f64> {
        if self.ring_count == 0 || side.norm() < 1e-12 {
            return Vector2::zeros();
        }
        let axis = side.y.atan2(side.x);
        let half = self.half_spacing_rad();
        let angle = if k % 2 == 0 { axis + half } else { axis - half };
        Vector2::new(angle.cos(), angle.sin()) * self.ring_radius_m
    }

    /// Half the angle between two neighbouring pieces on the ring that just do not overlap.
    fn half_spacing_rad(&self) -> f64 {
        let n = self.ring_count as f64;
        // ring_count = floor(pi / asin(p / r)), so pi / n >= asin(p / r): the ring's own spacing
        // is at least the least one; the least one is used.
        let least = (self.piece_radius_m / self.ring_radius_m)
            .clamp(0.0, 1.0)
            .asin();
        least.min(std::f64::consts::PI / n)
    }
}

/// The largest stride below n/2 that visits every slot of a ring of `n` (coprime with n); 1 for n < 5.
fn stride(n: usize) -> usize {
    (1..=n / 2)
        .rev()
        .find(|s| gcd(*s, n) == 1)
        .unwrap_or(1)
        .max(1)
}

fn gcd(a: usize, b: usize) -> usize {
    if b == 0 {
        a
    } else {
        gcd(b, a % b)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The debridement scene: a 10 mm floor, 5 x 5 mm pieces.
    fn scene() -> DropSpots {
        DropSpots::new(0.010, 0.0025 * 2f64.sqrt())
    }

    #[test]
    fn a_layer_is_the_midpoint_and_five_spots_around_it() {
        let s = scene();
        assert_eq!(s.per_layer(), 6);
        assert_eq!(s.offset(0), Vector2::zeros());
        assert_eq!(s.offset(6), Vector2::zeros());
        assert_eq!(s.offset(1), s.offset(7));
    }

    #[test]
    fn every_piece_lies_on_the_floor_and_ring_pieces_do_not_touch() {
        let s = scene();
        let p = 0.0025 * 2f64.sqrt();
        let ring: Vec<_> = (1..s.per_layer()).map(|k| s.offset(k)).collect();
        for (a, o) in ring.iter().enumerate() {
            assert!(o.norm() + p <= 0.010 + 1e-12, "{o}");
            for b in ring.iter().skip(a + 1) {
                assert!((o - b).norm() >= 2.0 * p, "{o} {b}");
            }
        }
    }

    #[test]
    fn consecutive_ring_spots_are_not_neighbours() {
        let s = scene();
        let neighbour = 2.0 * s.ring_radius_m * (std::f64::consts::PI / 5.0).sin();
        for k in 1..s.per_layer() - 1 {
            assert!((s.offset(k) - s.offset(k + 1)).norm() > neighbour + 1e-9);
        }
    }

    #[test]
    fn a_small_floor_has_only_the_midpoint() {
        let s = DropSpots::new(0.004, 0.0035);
        assert_eq!(s.per_layer(), 1);
        assert_eq!(s.offset(3), Vector2::zeros());
    }

    #[test]
    fn own_side_spots_lie_on_the_floor_apart_and_on_their_side() {
        let s = scene();
        let p = 0.0025 * 2f64.sqrt();
        let right = Vector2::new(1.0, 0.0);
        let left = -right;
        let mine: Vec<_> = (0..4).map(|k| s.offset_on_side(k, right)).collect();
        let theirs: Vec<_> = (0..4).map(|k| s.offset_on_side(k, left)).collect();
        // Two spots in turn, each wholly on the floor, the pair not overlapping.
        assert_eq!(mine[0], mine[2]);
        assert_eq!(mine[1], mine[3]);
        assert!((mine[0] - mine[1]).norm() >= 2.0 * p - 1e-12);
        for o in mine.iter().chain(&theirs) {
            assert!(o.norm() + p <= 0.010 + 1e-12, "{o}");
        }
        // On the arm's own half, and farther from the other side's spots than the ring's neighbours.
        let neighbour = 2.0 * s.ring_radius_m * (std::f64::consts::PI / 5.0).sin();
        for (a, b) in mine.iter().zip(&theirs) {
            assert!(a.x > 0.0 && b.x < 0.0, "{a} {b}");
            assert!((a - b).norm() > neighbour, "{a} {b}");
        }
        assert_eq!(s.offset_on_side(0, Vector2::zeros()), Vector2::zeros());
    }
}
