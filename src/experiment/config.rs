//! An experiment's settings ([`ExperimentConfig`]), the trials they stand for in their one canonical
//! order, the `--shard i/n` slice of them, and `experiment.json`, the record of the settings in a folder.

use std::collections::BTreeMap;
use std::fmt;
use std::path::PathBuf;
use std::str::FromStr;

use serde::{Deserialize, Serialize};

use super::plan_set::{resolve_plan_args, PlanFile, RunPlan};
use super::{
    trial_seed, CollisionResponse, ExperimentError, Suite, Task, TaskPlans, TrialSpec,
    BEYOND_THE_PAPER,
};

/// The collision response the debridement plans also run with by default, on the same layouts, for
/// the report's table of collisions with consequences: each collision halts both arms 1 s.
pub const CONSEQUENCES: CollisionResponse = CollisionResponse::Stop { pause_secs: 1.0 };

/// `--shard i/n`: the `i`-th of `n` slices of the trials, `1 ≤ i ≤ n`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shard {
    pub index: u32,
    pub count: u32,
}

impl Shard {
    /// Whether the trial at `position` of the canonical order belongs to this shard (round robin, so
    /// every shard gets a like share of every plan).
    pub fn holds(self, position: usize) -> bool {
        position % self.count as usize == (self.index - 1) as usize
    }
}

impl fmt::Display for Shard {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

impl FromStr for Shard {
    type Err = ExperimentError;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let bad = |reason: &str| ExperimentError::config("shard", s, reason);
        let (i, n) = s
            .split_once('/')
            .ok_or_else(|| bad("expected i/n, e.g. 2/4"))?;
        let index: u32 = i
            .trim()
            .parse()
            .map_err(|_| bad("i must be a whole number"))?;
        let count: u32 = n
            .trim()
            .parse()
            .map_err(|_| bad("n must be a whole number"))?;
        if count == 0 || index == 0 || index > count {
            return Err(bad("need 1 ≤ i ≤ n"));
        }
        Ok(Shard { index, count })
    }
}

/// How the runner shows progress.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum ProgressMode {
    /// A bar with ETA when stderr is a terminal, else plain lines.
    #[default]
    Auto,
    Bar,
    Lines,
    Quiet,
}

/// What `parsurg experiment` was asked to run.
#[derive(Debug, Clone, PartialEq)]
pub struct ExperimentConfig {
    pub suite: Suite,
    /// Plan names, each of one of the suite's subtasks: parsurg's in the paper's order, then the
    /// plan files'.
    pub plans: Vec<String>,
    /// The plans of `plans` that are not parsurg's own: where their files are and their subtasks.
    pub plan_files: Vec<PlanFile>,
    /// Randomized layouts per subtask (the paper: 20).
    pub trials: u32,
    /// The experiment seed (`--seed`), from which every trial seed follows ([`trial_seed`]).
    pub seed: u64,
    /// Trials run at once (`--jobs`); does not change any result.
    pub jobs: usize,
    pub shard: Option<Shard>,
    pub collision_response: CollisionResponse,
    /// The debridement plans also run with this collision response on the same layouts (paired), for
    /// the report's table of collisions with consequences; `None`: not ([`CONSEQUENCES`] by default).
    pub consequences: Option<CollisionResponse>,
    /// The scene file of a subtask when it is not `models/scenes/TASK.toml` (`--scene`), e.g. a
    /// three-arm scene.
    pub scenes: BTreeMap<Task, PathBuf>,
    pub progress: ProgressMode,
}

impl ExperimentConfig {
    /// All the suite's plans, no shard, no collision response, one job per core.
    pub fn new(suite: Suite, trials: u32, seed: u64) -> Result<Self, ExperimentError> {
        if trials == 0 {
            return Err(ExperimentError::config(
                "trials",
                trials,
                "need at least one trial",
            ));
        }
        // `experiment paper` is the paper's comparison: plans beyond it run when named or per subtask.
        let plans = suite
            .tasks()
            .iter()
            .flat_map(|t| t.plans())
            .filter(|p| suite != Suite::Paper || !BEYOND_THE_PAPER.contains(&p.name))
            .map(|p| p.name.to_owned())
            .collect();
        Ok(Self {
            suite,
            plans,
            plan_files: Vec::new(),
            trials,
            seed,
            jobs: std::thread::available_parallelism().map_or(1, |n| n.get()),
            shard: None,
            collision_response: CollisionResponse::None,
            consequences: Some(CONSEQUENCES),
            scenes: BTreeMap::new(),
            progress: ProgressMode::Auto,
        })
    }

    /// Runs `task`'s trials in the scene `file` (a scene of that subtask) instead of
    /// `models/scenes/TASK.toml`.
    pub fn with_scene(mut self, task: Task, file: PathBuf) -> Result<Self, ExperimentError> {
        if !self.suite.tasks().contains(&task) {
            return Err(ExperimentError::config(
                "scene",
                file.display(),
                format!(
                    "a {task} scene; `experiment {}` runs no {task} trials",
                    self.suite
                ),
            ));
        }
        if let Some(other) = self.scenes.get(&task) {
            return Err(ExperimentError::config(
                "scene",
                file.display(),
                format!(
                    "a second {task} scene (`{}` is one already); give one scene per subtask",
                    other.display()
                ),
            ));
        }
        self.scenes.insert(task, file);
        Ok(self)
    }

    /// Keeps only the named plans (`--plans a,b`), which must be parsurg's plans of the suite's
    /// subtasks (plan files: [`Self::with_plan_args`]).
    pub fn with_plans<S: AsRef<str>>(self, names: &[S]) -> Result<Self, ExperimentError> {
        self.resolve(None, names)
    }

    /// Runs what `--plans` names: parsurg's plans by name, other plans of `plans_dir` by name, plan
    /// files by path. Each plan file is loaded and checked now, before any trial runs.
    pub fn with_plan_args<S: AsRef<str>>(
        self,
        plans_dir: &std::path::Path,
        args: &[S],
    ) -> Result<Self, ExperimentError> {
        self.resolve(Some(plans_dir), args)
    }

    fn resolve<S: AsRef<str>>(
        mut self,
        plans_dir: Option<&std::path::Path>,
        args: &[S],
    ) -> Result<Self, ExperimentError> {
        let (builtin, files) = resolve_plan_args(self.suite, plans_dir, args)?;
        self.plans = builtin.iter().map(|p| p.name.to_owned()).collect();
        self.plans.extend(files.iter().map(|f| f.name.clone()));
        self.plan_files = files;
        Ok(self)
    }

    /// Adds plan files to the plans run (after those already there), e.g. the other plans of the
    /// models folder ([`super::plan_set::other_plans_in`]).
    pub fn with_plan_files(mut self, files: Vec<PlanFile>) -> Result<Self, ExperimentError> {
        for f in files {
            if self.plans.contains(&f.name) {
                return Err(ExperimentError::config(
                    "plan",
                    f.file.display(),
                    format!("its name `{}` is taken by another plan", f.name),
                ));
            }
            if !self.suite.tasks().contains(&f.task) {
                return Err(ExperimentError::config(
                    "plan",
                    f.file.display(),
                    format!("a {} plan; `experiment {}` runs none", f.task, self.suite),
                ));
            }
            self.plans.push(f.name.clone());
            self.plan_files.push(f);
        }
        Ok(self)
    }

    /// The collision response of the extra paired run of `task`'s plans, if there is one.
    pub fn consequences_of(&self, task: Task) -> Option<CollisionResponse> {
        self.consequences
            .filter(|c| task == Task::Debridement && *c != self.collision_response)
    }

    /// The subtasks with at least one plan selected.
    pub fn tasks(&self) -> Vec<Task> {
        self.suite
            .tasks()
            .iter()
            .copied()
            .filter(|t| !self.plans_of(*t).is_empty())
            .collect()
    }

    /// The selected plans of `task`: parsurg's in the paper's order, then the plan files'.
    pub fn plans_of(&self, task: Task) -> Vec<RunPlan> {
        let mut plans: Vec<RunPlan> = task
            .plans()
            .filter(|p| self.plans.iter().any(|n| n == p.name))
            .map(RunPlan::builtin)
            .collect();
        plans.extend(
            self.plan_files
                .iter()
                .filter(|f| f.task == task)
                .map(RunPlan::from_file),
        );
        plans
    }

    /// Every trial of the experiment in canonical order: subtask, then the collision response (the
    /// experiment's, then that of [`Self::consequences_of`]), then plan (paper order), then trial.
    pub fn all_specs(&self) -> Vec<TrialSpec> {
        let mut specs = Vec::new();
        for task in self.tasks() {
            let responses =
                std::iter::once(self.collision_response).chain(self.consequences_of(task));
            for collision_response in responses {
                for plan in self.plans_of(task) {
                    for trial in 0..self.trials {
                        specs.push(TrialSpec {
                            task,
                            plan: plan.name.clone(),
                            plan_file: plan.file.clone(),
                            trial,
                            seed: trial_seed(self.seed, task, trial),
                            collision_response,
                            scene_file: self.scenes.get(&task).cloned(),
                        });
                    }
                }
            }
        }
        specs
    }

    /// The trials this run executes: all of them, or the shard's slice, in canonical order.
    pub fn specs_to_run(&self) -> Vec<TrialSpec> {
        let all = self.all_specs();
        match self.shard {
            None => all,
            Some(shard) => all
                .into_iter()
                .enumerate()
                .filter(|(k, _)| shard.holds(*k))
                .map(|(_, s)| s)
                .collect(),
        }
    }

    /// What `experiment.json` records (everything that decides the results; not `--jobs`).
    pub fn manifest(&self) -> Manifest {
        Manifest {
            parsurg_version: env!("CARGO_PKG_VERSION").to_owned(),
            suite: self.suite,
            plans: self.plans.clone(),
            plan_files: self.plan_files.clone(),
            trials: self.trials,
            seed: self.seed,
            collision_response: self.collision_response,
            consequences: self.consequences,
            scenes: self.scenes.clone(),
            trial_seeds: SEED_DERIVATION.to_owned(),
            shard: self.shard.map(|s| s.to_string()),
        }
    }
}

const SEED_DERIVATION: &str =
    "ChaCha20 seed_from_u64(seed), stream 1 (debridement) or 2 (mts), u64 word number `trial`";

/// `experiment.json`: the settings of the run whose results are in the folder.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Manifest {
    pub parsurg_version: String,
    pub suite: Suite,
    pub plans: Vec<String>,
    /// The plans of `plans` that are not parsurg's own (a user's plan files).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub plan_files: Vec<PlanFile>,
    pub trials: u32,
    pub seed: u64,
    pub collision_response: CollisionResponse,
    /// The collision response of the debridement plans' extra paired run (absent: none was run).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub consequences: Option<CollisionResponse>,
    /// The scene files that are not `models/scenes/TASK.toml`, by subtask (absent: none).
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub scenes: BTreeMap<Task, PathBuf>,
    /// How trial seeds follow from `seed` (so a reader can re-derive them).
    pub trial_seeds: String,
    /// `i/n` for one shard's folder; absent for a whole experiment.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub shard: Option<String>,
}

impl Manifest {
    /// The scenes other than the subtasks' own, as `task=FILE` joined by commas (`default`: none).
    pub fn scenes_text(&self) -> String {
        if self.scenes.is_empty() {
            return "default".into();
        }
        self.scenes
            .iter()
            .map(|(task, file)| format!("{task}={}", file.display()))
            .collect::<Vec<_>>()
            .join(",")
    }

    /// The configuration that produced this folder (with `jobs` 1 and no progress output).
    pub fn to_config(&self) -> Result<ExperimentConfig, ExperimentError> {
        let builtin: Vec<&String> = self
            .plans
            .iter()
            .filter(|p| !self.plan_files.iter().any(|f| &f.name == *p))
            .collect();
        let mut config = ExperimentConfig::new(self.suite, self.trials, self.seed)?;
        config = if builtin.is_empty() {
            config.plans.clear();
            config
        } else {
            config.with_plans(&builtin)?
        };
        config = config.with_plan_files(self.plan_files.clone())?;
        config.collision_response = self.collision_response;
        config.consequences = self.consequences;
        config.scenes = self.scenes.clone();
        config.shard = self.shard.as_deref().map(str::parse).transpose()?;
        config.jobs = 1;
        config.progress = ProgressMode::Quiet;
        Ok(config)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shard_parses_and_rejects() {
        assert_eq!(
            "2/4".parse::<Shard>().unwrap(),
            Shard { index: 2, count: 4 }
        );
        for bad in ["0/4", "5/4", "1/0", "1", "a/b", "1/2/3"] {
            assert!(bad.parse::<Shard>().is_err(), "{bad}");
        }
    }

    #[test]
    fn shards_partition_the_trials() {
        let mut config = ExperimentConfig::new(Suite::Paper, 3, 9).unwrap();
        let all = config.all_specs();
        // Eight plans, and the five debridement plans again with consequences.
        assert_eq!(all.len(), (8 + 5) * 3);
        let mut seen = Vec::new();
        for i in 1..=4 {
            config.shard = Some(Shard { index: i, count: 4 });
            seen.extend(config.specs_to_run());
        }
        assert_eq!(seen.len(), all.len());
        for spec in &all {
            assert_eq!(seen.iter().filter(|s| *s == spec).count(), 1);
        }
    }

    #[test]
    fn plans_are_checked_against_the_suite() {
        let config = ExperimentConfig::new(Suite::Mts, 2, 1).unwrap();
        let err = config
            .clone()
            .with_plans(&["hcsm"])
            .unwrap_err()
            .to_string();
        assert!(err.contains("a debridement plan"), "{err}");
        assert!(config.clone().with_plans(&["nope"]).is_err());
        let only = config.with_plans(&["parallel", "caseA_single"]).unwrap();
        assert_eq!(only.plans, ["caseA_single", "parallel"]);
    }

    #[test]
    fn paired_trials_share_seeds_across_plans() {
        let config = ExperimentConfig::new(Suite::Debridement, 4, 3).unwrap();
        let specs = config.all_specs();
        for s in &specs {
            assert_eq!(s.seed, trial_seed(3, Task::Debridement, s.trial));
        }
        assert!(ExperimentConfig::new(Suite::Paper, 0, 1).is_err());
    }

    #[test]
    fn a_scene_per_subtask_goes_into_every_trial_and_the_manifest() {
        let three = std::path::PathBuf::from("models/scenes/debridement3.toml");
        let config = ExperimentConfig::new(Suite::Paper, 2, 5)
            .unwrap()
            .with_scene(Task::Debridement, three.clone())
            .unwrap();
        for s in config.all_specs() {
            let want = (s.task == Task::Debridement).then_some(&three);
            assert_eq!(s.scene_file.as_ref(), want, "{s:?}");
        }
        let json = serde_json::to_string(&config.manifest()).unwrap();
        let back: Manifest = serde_json::from_str(&json).unwrap();
        assert_eq!(back.to_config().unwrap().all_specs(), config.all_specs());
        // A second scene for one subtask, or one for a subtask the suite does not run, is refused.
        let err = config
            .with_scene(Task::Debridement, three.clone())
            .unwrap_err()
            .to_string();
        assert!(err.contains("a second debridement scene"), "{err}");
        let mts_only = ExperimentConfig::new(Suite::Mts, 2, 5).unwrap();
        let err = mts_only
            .with_scene(Task::Debridement, three)
            .unwrap_err()
            .to_string();
        assert!(err.contains("runs no debridement trials"), "{err}");
        // Without --scene the manifest has no scenes field at all (older folders read the same).
        let plain = ExperimentConfig::new(Suite::Mts, 2, 5).unwrap().manifest();
        assert!(!serde_json::to_string(&plain).unwrap().contains("scenes"));
    }

    #[test]
    fn manifest_round_trips() {
        let mut config = ExperimentConfig::new(Suite::Paper, 2, 5)
            .unwrap()
            .with_plans(&["hcsm", "parallel"])
            .unwrap();
        config.shard = Some(Shard { index: 1, count: 2 });
        config.collision_response = CollisionResponse::Stop { pause_secs: 1.5 };
        let json = serde_json::to_string(&config.manifest()).unwrap();
        let back: Manifest = serde_json::from_str(&json).unwrap();
        let again = back.to_config().unwrap();
        assert_eq!(again.all_specs(), config.all_specs());
        assert_eq!(again.shard, config.shard);
    }
}
