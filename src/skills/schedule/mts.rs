//! Balanced throw blocks for multi-throw suturing: where to split the throws into contiguous blocks
//! (one per arm, in the order the arms stand along the wound, all worked in the same direction: the
//! paper's III-B safety argument) so that the predicted makespan is least.
//!
//! The arms work independently (no shared resource in the parallel plan), so the makespan of a split
//! is the longest of the arms' block times, and an arm's block time depends only on its block (it
//! starts from where it stands, and each throw from where the one before left it: sequence-dependent,
//! which the block times carry). With `m` arms and `n` throws there are C(n + m − 1, m − 1) splits
//! (7 for 6 throws and 2 arms, 28 for 3 arms): every one is tried, so the split returned is exactly
//! the best of the model's.

use serde::Serialize;

/// The predicted times of every block an arm may take: `block_s[j][a][l]` is how long the `j`-th arm
/// along the wound takes for throws `a .. a + l` (0-based, in the wound's order), starting from where
/// it stands now (`block_s[j][a][0]` is 0). A row shorter than `n − a + 1` means the arm cannot do the
/// longer blocks from `a` (a motion it would refuse).
#[derive(Debug, Clone, PartialEq)]
pub struct SplitInstance {
    pub throws: usize,
    pub block_s: Vec<Vec<Vec<f64>>>,
}

/// A split: arm `j` (along the wound) takes throws `bounds[j] .. bounds[j + 1]`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Split {
    /// `m + 1` boundaries, from 0 to `n`, non-decreasing.
    pub bounds: Vec<usize>,
    /// Each arm's predicted block time (s).
    pub arm_s: Vec<f64>,
    /// The longest of them (s).
    pub makespan_s: f64,
    /// The least makespan of every other split the arms can do (s): how much the choice matters.
    pub runner_up_s: Option<f64>,
    /// Splits tried (every one).
    pub tried: u64,
}

/// Why no split can be chosen.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum SplitError {
    #[error("no arm to split the throws among")]
    NoArm,
    #[error("arm {arm} along the wound: {rows} block rows for {throws} throws")]
    BadTable {
        arm: usize,
        rows: usize,
        throws: usize,
    },
    /// Every split gives some arm a block it cannot do.
    #[error("no split of the {throws} throws into {arms} contiguous blocks can be done")]
    Infeasible { arms: usize, throws: usize },
}

impl SplitInstance {
    /// The time of arm `j` for throws `a .. b`, if it can do them.
    pub fn block(&self, j: usize, a: usize, b: usize) -> Option<f64> {
        self.block_s.get(j)?.get(a)?.get(b.checked_sub(a)?).copied()
    }

    /// The makespan of a split, if every arm can do its block.
    pub fn makespan(&self, bounds: &[usize]) -> Option<f64> {
        bounds
            .windows(2)
            .enumerate()
            .map(|(j, w)| self.block(j, w[0], w[1]))
            .try_fold(0.0_f64, |m, t| Some(m.max(t?)))
    }

    fn check(&self) -> Result<(), SplitError> {
        if self.block_s.is_empty() {
            return Err(SplitError::NoArm);
        }
        for (arm, rows) in self.block_s.iter().enumerate() {
            if rows.len() != self.throws + 1 {
                return Err(SplitError::BadTable {
                    arm,
                    rows: rows.len(),
                    throws: self.throws,
                });
            }
        }
        Ok(())
    }
}

/// The even split the paper's plan takes (blocks of ⌈n / m⌉, the last shorter): `ps:assign`'s.
pub fn even_bounds(throws: usize, arms: usize) -> Vec<usize> {
    let block = throws.div_ceil(arms.max(1));
    (0..=arms).map(|k| (k * block).min(throws)).collect()
}

/// The split of least predicted makespan, every split tried. Of equal makespans, the one nearest the
/// even split (sum of boundary moves), then the first in lexicographic order: deterministic.
pub fn best_split(inst: &SplitInstance) -> Result<Split, SplitError> {
    inst.check()?;
    let m = inst.block_s.len();
    let n = inst.throws;
    let even = even_bounds(n, m);
    let mut bounds = vec![0; m + 1];
    bounds[m] = n;
    let mut best: Option<(f64, usize, Vec<usize>)> = None;
    let mut runner_up: Option<f64> = None;
    let mut tried = 0;
    // Inner boundaries 1..m-1, non-decreasing, enumerated like an odometer.
    loop {
        tried += 1;
        if let Some(makespan) = inst.makespan(&bounds) {
            let moved: usize = bounds.iter().zip(&even).map(|(b, e)| b.abs_diff(*e)).sum();
            let better = match &best {
                None => true,
                Some((bm, bmoved, _)) => makespan < *bm || (makespan == *bm && moved < *bmoved),
            };
            if better {
                if let Some((old, ..)) = best.replace((makespan, moved, bounds.clone())) {
                    runner_up = Some(runner_up.map_or(old, |r| r.min(old)));
                }
            } else {
                runner_up = Some(runner_up.map_or(makespan, |r| r.min(makespan)));
            }
        }
        // The next tuple: raise the last inner boundary that can rise, reset those after it.
        let Some(k) = (1..m).rev().find(|&k| bounds[k] < n) else {
            break;
        };
        bounds[k] += 1;
        for later in k + 1..m {
            bounds[later] = bounds[k];
        }
    }
    let (makespan_s, _, bounds) = best.ok_or(SplitError::Infeasible { arms: m, throws: n })?;
    let arm_s = bounds
        .windows(2)
        .enumerate()
        .map(|(j, w)| inst.block(j, w[0], w[1]).unwrap_or(f64::INFINITY))
        .collect();
    Ok(Split {
        bounds,
        arm_s,
        makespan_s,
        runner_up_s: runner_up,
        tried,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// Block tables from per-arm throw times (block time: the sum), a throw time per (arm, start of
    /// block, throw) so that blocks are sequence-dependent: the first throw of a block costs extra by
    /// how far it is from the arm's end.
    fn table(throw_s: &[Vec<f64>], travel_s: &[f64]) -> SplitInstance {
        let n = throw_s[0].len();
        let block_s = throw_s
            .iter()
            .zip(travel_s)
            .enumerate()
            .map(|(j, (t, travel))| {
                (0..=n)
                    .map(|a| {
                        let mut row = vec![0.0];
                        let mut sum = if a < n {
                            travel * (a as f64 - j as f64 * n as f64 / 2.0).abs()
                        } else {
                            0.0
                        };
                        for x in &t[a..] {
                            sum += x;
                            row.push(sum);
                        }
                        row
                    })
                    .collect()
            })
            .collect();
        SplitInstance { throws: n, block_s }
    }

    /// Every assignment of the throws to arms, kept when it is contiguous blocks in the arms' order
    /// (a non-decreasing arm index along the wound): an enumeration independent of the odometer's.
    fn brute_force(inst: &SplitInstance) -> Option<f64> {
        let m = inst.block_s.len();
        let n = inst.throws;
        let mut best: Option<f64> = None;
        for code in 0..m.pow(n as u32) {
            let labels: Vec<usize> = (0..n).map(|k| code / m.pow(k as u32) % m).collect();
            if labels.windows(2).any(|w| w[0] > w[1]) {
                continue;
            }
            let mut bounds = vec![0; m + 1];
            for j in 0..m {
                bounds[j + 1] = bounds[j] + labels.iter().filter(|&&l| l == j).count();
            }
            if let Some(t) = inst.makespan(&bounds) {
                best = Some(best.map_or(t, |b: f64| b.min(t)));
            }
        }
        best
    }

    #[test]
    fn equal_arms_take_equal_blocks_and_a_slower_arm_fewer_throws() {
        let even = table(&[vec![4.0; 6], vec![4.0; 6]], &[0.0, 0.0]);
        let s = best_split(&even).unwrap();
        assert_eq!(s.bounds, vec![0, 3, 6]);
        assert_eq!(s.makespan_s, 12.0);
        assert_eq!(s.runner_up_s, Some(16.0));
        assert_eq!(s.tried, 7);
        // The second arm twice as slow: 4 throws for the first (16 s), 2 for the second (16 s).
        let slow = table(&[vec![4.0; 6], vec![8.0; 6]], &[0.0, 0.0]);
        let s = best_split(&slow).unwrap();
        assert_eq!(s.bounds, vec![0, 4, 6]);
        assert_eq!(s.arm_s, vec![16.0, 16.0]);
        // Three arms, six throws: 28 splits.
        let three = table(&[vec![4.0; 6], vec![4.0; 6], vec![4.0; 6]], &[0.0; 3]);
        let s = best_split(&three).unwrap();
        assert_eq!(s.bounds, vec![0, 2, 4, 6]);
        assert_eq!(s.tried, 28);
    }

    #[test]
    fn blocks_an_arm_cannot_do_are_never_chosen_and_none_left_is_an_error() {
        let mut inst = table(&[vec![4.0; 4], vec![4.0; 4]], &[0.0, 0.0]);
        // The second arm cannot start at throw 2 (0-based): nothing from there.
        inst.block_s[1][2].truncate(1);
        let s = best_split(&inst).unwrap();
        assert_ne!(s.bounds[1], 2, "{s:?}");
        assert!(s.makespan_s.is_finite());
        for a in 0..=4 {
            inst.block_s[1][a].truncate(1);
            inst.block_s[0][a].truncate(1);
        }
        // Only the empty blocks are left: no split does every throw.
        let err = best_split(&inst).unwrap_err();
        assert_eq!(err, SplitError::Infeasible { arms: 2, throws: 4 });
        let bad = SplitInstance {
            throws: 3,
            block_s: vec![vec![vec![0.0]]],
        };
        assert!(matches!(best_split(&bad), Err(SplitError::BadTable { .. })));
    }

    #[test]
    fn the_even_bounds_are_assigns() {
        assert_eq!(even_bounds(6, 2), vec![0, 3, 6]);
        assert_eq!(even_bounds(6, 3), vec![0, 2, 4, 6]);
        assert_eq!(even_bounds(7, 2), vec![0, 4, 7]);
        assert_eq!(even_bounds(2, 3), vec![0, 1, 2, 2]);
    }

    proptest! {
        /// On random sequence-dependent instances the chosen split's makespan is the exhaustive
        /// optimum, its blocks are contiguous, in the arms' order and cover every throw once.
        #[test]
        fn the_chosen_split_is_the_exhaustive_optimum(
            arms in 1usize..=3,
            throws in 1usize..=7,
            times in proptest::collection::vec(1.0f64..10.0, 21),
            travel in proptest::collection::vec(0.0f64..3.0, 3),
        ) {
            let throw_s: Vec<Vec<f64>> =
                (0..arms).map(|j| times[j * 7..j * 7 + throws].to_vec()).collect();
            let inst = table(&throw_s, &travel[..arms]);
            let s = best_split(&inst).unwrap();
            prop_assert_eq!(Some(s.makespan_s), brute_force(&inst));
            prop_assert_eq!(s.bounds.len(), arms + 1);
            prop_assert_eq!(s.bounds[0], 0);
            prop_assert_eq!(s.bounds[arms], throws);
            prop_assert!(s.bounds.windows(2).all(|w| w[0] <= w[1]));
            prop_assert_eq!(inst.makespan(&s.bounds), Some(s.makespan_s));
            if let Some(r) = s.runner_up_s {
                prop_assert!(r >= s.makespan_s);
            }
        }
    }
}
