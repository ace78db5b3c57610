//! What one trial is asked to do ([`TrialSpec`]) and how its seed follows from the experiment's seed,
//! so that every plan meets the same randomized layouts (paired trials, Sec. IV of the paper).

use std::fmt;
use std::str::FromStr;

use rand::{RngCore, SeedableRng};
use rand_chacha::ChaCha20Rng;
use serde::{Deserialize, Serialize};

use super::{ExperimentError, Task};

/// What the sim does when two arms collide.
///
/// The paper could only count collisions, with no consequence on the arms' motion (Sec. V-A); `none`
/// reproduces that. `stop:SECONDS` halts both arms for that long at each new collision.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum CollisionResponse {
    /// Count the collision and carry on (the paper's simulator).
    #[default]
    None,
    /// Hold both arms still for `pause_secs` of sim time after each collision.
    Stop { pause_secs: f64 },
}

impl fmt::Display for CollisionResponse {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            CollisionResponse::None => f.write_str("none"),
            CollisionResponse::Stop { pause_secs } => write!(f, "stop:{pause_secs}"),
        }
    }
}

impl FromStr for CollisionResponse {
    type Err = ExperimentError;

    /// Parses `none` or `stop:SECONDS` (SECONDS finite and ≥ 0).
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let bad = |reason: &str| ExperimentError::config("collision response", s, reason);
        if s == "none" {
            return Ok(CollisionResponse::None);
        }
        let Some(secs) = s.strip_prefix("stop:") else {
            return Err(bad("expected `none` or `stop:SECONDS`"));
        };
        let pause_secs: f64 = secs
            .parse()
            .map_err(|_| bad("SECONDS after `stop:` must be a number"))?;
        if !pause_secs.is_finite() || pause_secs < 0.0 {
            return Err(bad("SECONDS must be finite and not negative"));
        }
        Ok(CollisionResponse::Stop { pause_secs })
    }
}

impl Serialize for CollisionResponse {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.collect_str(self)
    }
}

impl<'de> Deserialize<'de> for CollisionResponse {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let text = String::deserialize(d)?;
        text.parse().map_err(serde::de::Error::custom)
    }
}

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
}

/// The seed of trial `trial` of `task` in an experiment seeded with `experiment_seed`.
///
/// It is the `trial`-th 64-bit word of ChaCha20 keyed by `experiment_seed` (`seed_from_u64`) on the
/// task's own stream. It does not depend on the plan (paired trials), on `--jobs`, on `--shard`, nor on
/// which other subtasks or plans the experiment holds: `experiment debridement --seed S` and
/// `experiment paper --seed S` run the same debridement layouts.
pub fn trial_seed(experiment_seed: u64, task: Task, trial: u32) -> u64 {
    let mut rng = ChaCha20Rng::seed_from_u64(experiment_seed);
    rng.set_stream(task.seed_stream());
    // One u64 is two 32-bit words of the key stream.
    rng.set_word_pos(u128::from(trial) * 2);
    rng.next_u64()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn collision_response_parses_and_prints() {
        assert_eq!(
            "none".parse::<CollisionResponse>().unwrap(),
            CollisionResponse::None
        );
        let stop = "stop:2.5".parse::<CollisionResponse>().unwrap();
        assert_eq!(stop, CollisionResponse::Stop { pause_secs: 2.5 });
        assert_eq!(stop.to_string(), "stop:2.5");
        for bad in ["stop", "stop:", "stop:-1", "stop:inf", "halt:1", ""] {
            let err = bad.parse::<CollisionResponse>().unwrap_err().to_string();
            assert!(err.contains("collision response"), "{bad}: {err}");
        }
    }

    #[test]
    fn trial_seeds_are_the_stream_words_in_order() {
        let mut rng = ChaCha20Rng::seed_from_u64(7);
        rng.set_stream(Task::Mts.seed_stream());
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
