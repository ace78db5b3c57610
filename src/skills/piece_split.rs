//! The paper's split of the pieces among the arms (IV-A): "evenly assigned to each arm" by "how close"
//! they are, for any number of arms.
//!
//! Evenly: each arm gets `n / k` pieces, the first `n % k` arms one more. By how close: of all such
//! splits, the one with the least sum of (xy) distances from each piece to the tool tip of the arm it
//! goes to. With two arms that split is the sort by the difference of the two distances, first half to
//! the first arm (the sum is `Σ d₂ + Σ_{first arm's} (d₁ − d₂)`, least for the pieces of least
//! `d₁ − d₂`); with more, it is an assignment problem, solved exactly (Hungarian method).

use nalgebra::Point3;

/// The xy distance between two points.
pub fn xy_distance(a: &Point3<f64>, b: &Point3<f64>) -> f64 {
    ((a.x - b.x).powi(2) + (a.y - b.y).powi(2)).sqrt()
}

/// How many pieces each of `arms` arms gets: `n / arms`, the first `n % arms` one more.
pub fn shares(n: usize, arms: usize) -> Vec<usize> {
    if arms == 0 {
        return Vec::new();
    }
    (0..arms)
        .map(|k| n / arms + usize::from(k < n % arms))
        .collect()
}

/// Splits `pieces` among the arms whose tool tips are `tips`, evenly by how close (module docs).
/// Group `k` is arm `k`'s, its pieces in their order in `pieces`.
pub fn split_evenly_by_distance(
    mut pieces: Vec<Point3<f64>>,
    tips: &[Point3<f64>],
) -> Vec<Vec<Point3<f64>>> {
    let mut groups: Vec<Vec<Point3<f64>>> = vec![Vec::new(); tips.len()];
    match tips.len() {
        0 => {}
        1 => groups[0] = pieces,
        2 => {
            pieces.sort_by(|a, b| {
                let ka = xy_distance(a, &tips[0]) - xy_distance(a, &tips[1]);
                let kb = xy_distance(b, &tips[0]) - xy_distance(b, &tips[1]);
                ka.total_cmp(&kb)
                    .then(a.x.total_cmp(&b.x))
                    .then(a.y.total_cmp(&b.y))
            });
            let half = pieces.len().div_ceil(2);
            groups[1] = pieces.split_off(half);
            groups[0] = pieces;
        }
        _ => {
            // One column per place in an arm's share; the cost of a piece in a column is its distance
            // to that arm's tip.
            let owner: Vec<usize> = shares(pieces.len(), tips.len())
                .into_iter()
                .enumerate()
                .flat_map(|(k, n)| std::iter::repeat_n(k, n))
                .collect();
            let cost: Vec<Vec<f64>> = pieces
                .iter()
                .map(|p| owner.iter().map(|&k| xy_distance(p, &tips[k])).collect())
                .collect();
            for (piece, column) in pieces.into_iter().zip(min_cost_assignment(&cost)) {
                groups[owner[column]].push(piece);
            }
        }
    }
    groups
}

/// The column of each row in the assignment of least total cost of a square matrix (the Hungarian
/// method with potentials, O(n³)). Deterministic: the same matrix gives the same assignment.
fn min_cost_assignment(cost: &[Vec<f64>]) -> Vec<usize> {
    let n = cost.len();
    // 1-based, column 0 a sentinel; `row_of[j]` is the row assigned to column j.
    let mut u = vec![0.0_f64; n + 1];
    let mut v = vec![0.0_f64; n + 1];
    let mut row_of = vec![0_usize; n + 1];
    let mut way = vec![0_usize; n + 1];
    for i in 1..=n {
        row_of[0] = i;
        let mut j0 = 0;
        let mut min_to = vec![f64::INFINITY; n + 1];
        let mut used = vec![false; n + 1];
        loop {
            used[j0] = true;
            let i0 = row_of[j0];
            let mut delta = f64::INFINITY;
            let mut j1 = 0;
            for j in 1..=n {
                if used[j] {
                    continue;
                }
                let reduced = cost[i0 - 1][j - 1] - u[i0] - v[j];
                if reduced < min_to[j] {
                    min_to[j] = reduced;
                    way[j] = j0;
                }
                if min_to[j] < delta {
                    delta = min_to[j];
                    j1 = j;
                }
            }
            for j in 0..=n {
                if used[j] {
                    u[row_of[j]] += delta;
                    v[j] -= delta;
                } else {
                    min_to[j] -= delta;
                }
            }
            j0 = j1;
            if row_of[j0] == 0 {
                break;
            }
        }
        loop {
            let j1 = way[j0];
            row_of[j0] = row_of[j1];
            j0 = j1;
            if j0 == 0 {
                break;
            }
        }
    }
    let mut column_of = vec![0; n];
    for j in 1..=n {
        column_of[row_of[j] - 1] = j - 1;
    }
    column_of
}

#[cfg(test)]
mod tests {
    use super::*;

    fn p(x: f64, y: f64) -> Point3<f64> {
        Point3::new(x, y, 0.0)
    }

    /// The least total distance over every even split, by brute force (small cases only).
    fn brute_force(pieces: &[Point3<f64>], tips: &[Point3<f64>]) -> f64 {
        let share = shares(pieces.len(), tips.len());
        fn go(
            i: usize,
            left: &mut Vec<usize>,
            pieces: &[Point3<f64>],
            tips: &[Point3<f64>],
        ) -> f64 {
            if i == pieces.len() {
                return 0.0;
            }
            let mut best = f64::INFINITY;
            for k in 0..tips.len() {
                if left[k] > 0 {
                    left[k] -= 1;
                    let c = xy_distance(&pieces[i], &tips[k]) + go(i + 1, left, pieces, tips);
                    left[k] += 1;
                    best = best.min(c);
                }
            }
            best
        }
        go(0, &mut share.clone(), pieces, tips)
    }

    fn total(groups: &[Vec<Point3<f64>>], tips: &[Point3<f64>]) -> f64 {
        groups
            .iter()
            .zip(tips)
            .map(|(g, t)| g.iter().map(|q| xy_distance(q, t)).sum::<f64>())
            .sum()
    }

    #[test]
    fn shares_are_even_and_the_first_arms_take_the_rest() {
        assert_eq!(shares(12, 3), [4, 4, 4]);
        assert_eq!(shares(8, 2), [4, 4]);
        assert_eq!(shares(7, 3), [3, 2, 2]);
        assert_eq!(shares(2, 3), [1, 1, 0]);
        assert!(shares(5, 0).is_empty());
    }

    #[test]
    fn three_arms_get_their_own_corner_pieces() {
        let tips = [p(0.06, 0.0), p(-0.06, 0.0), p(0.0, -0.06)];
        let pieces = vec![
            p(-0.03, 0.0),
            p(0.0, -0.03),
            p(0.03, 0.0),
            p(-0.04, 0.01),
            p(0.01, -0.04),
            p(0.04, 0.01),
        ];
        let g = split_evenly_by_distance(pieces, &tips);
        assert_eq!(g[0], [p(0.03, 0.0), p(0.04, 0.01)]);
        assert_eq!(g[1], [p(-0.03, 0.0), p(-0.04, 0.01)]);
        assert_eq!(g[2], [p(0.0, -0.03), p(0.01, -0.04)]);
    }

    #[test]
    fn the_split_has_the_least_total_distance_of_all_even_splits() {
        // A fixed pseudo-random set: a linear congruential sequence, no RNG needed.
        let mut s: u64 = 12345;
        let mut next = || {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (s >> 11) as f64 / (1u64 << 53) as f64 * 0.08 - 0.04
        };
        for case in 0..20 {
            let arms = 2 + case % 3;
            let tips: Vec<_> = (0..arms).map(|_| p(next(), next())).collect();
            let pieces: Vec<_> = (0..(6 + case % 4)).map(|_| p(next(), next())).collect();
            let groups = split_evenly_by_distance(pieces.clone(), &tips);
            let sizes: Vec<usize> = groups.iter().map(Vec::len).collect();
            assert_eq!(sizes, shares(pieces.len(), arms), "case {case}");
            let best = brute_force(&pieces, &tips);
            assert!(
                (total(&groups, &tips) - best).abs() < 1e-12,
                "case {case}: {} against the least {best}",
                total(&groups, &tips)
            );
        }
    }
}
