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
}
