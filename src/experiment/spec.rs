//! What one trial is asked to do ([`TrialSpec`]) and how its seed follows from the experiment's seed,
//! so that every plan meets the same randomized layouts (paired trials, Sec. IV of the paper).

use rand::{RngCore, SeedableRng};
use rand_chacha::ChaCha20Rng;
use serde::{Deserialize, Serialize};

use super::Task;

pub use crate::world::collision::CollisionResponse;

/// One trial to run: which subtask, which plan, which randomized layout.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrialSpec {
    pub task: Task,
    /// Plan name, e.g. `hcsm` (see [`super::PLANS`]).
    pub plan: String,
    /// The plan's SCXML file when it is not parsurg's own (`None`: `models/plans/PLAN.scxml`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub plan_file: Option<std::path::PathBuf>,
    /// Index of the randomized layout, `0..trials`; the same index means the same layout for every plan.
    pub trial: u32,
    /// The seed of the trial's one RNG (tissue positions, wound rotation…), from [`trial_seed`].
    pub seed: u64,
    pub collision_response: CollisionResponse,
    /// The scene file when it is not `models/scenes/TASK.toml` (`experiment --scene`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub scene_file: Option<std::path::PathBuf>,
}

/// The seed of trial `trial` of `task` in an experiment seeded with `experiment_seed`.
///
/// It is the `trial`-th 64-bit word of ChaCha20 keyed by `experiment_seed` (`seed_from_u64`) on the
/// task's own stream. It does not depend on the plan (paired trials), on `--jobs`, on `--shard`, nor on
/// which other subtasks or plans the experiment holds: `experiment debridement --seed S` and
/// `experiment paper --seed S` run the same debridement layouts.
pub fn trial_seed(experiment_seed: u64, task: Task, trial: u32) -> u64 {
    let mut rng = ChaCha20Rng::seed_from_u64(experiment_seed);
    rng.set_stream(seed_stream(task));
    // One u64 is two 32-bit words of the key stream.
    rng.set_word_pos(u128::from(trial) * 2);
    rng.next_u64()
}

/// A number unique to the subtask, used as the ChaCha stream of its trial seeds.
fn seed_stream(task: Task) -> u64 {
    match task {
        Task::Debridement => 1,
        Task::Mts => 2,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn trial_seeds_are_the_stream_words_in_order() {
        let mut rng = ChaCha20Rng::seed_from_u64(7);
        rng.set_stream(seed_stream(Task::Mts));
        let in_order: Vec<u64> = (0..5).map(|_| rng.next_u64()).collect();
        let by_index: Vec<u64> = (0..5).map(|i| trial_seed(7, Task::Mts, i)).collect();
        assert_eq!(in_order, by_index);
    }

    #[test]
    fn trial_seeds_differ_across_trials_tasks_and_experiment_seeds() {
        let a = trial_seed(1, Task::Debridement, 0);
        assert_ne!(a, trial_seed(1, Task::Debridement, 1));
        assert_ne!(a, trial_seed(1, Task::Mts, 0));
        assert_ne!(a, trial_seed(2, Task::Debridement, 0));
        assert_eq!(a, trial_seed(1, Task::Debridement, 0));
    }
}
