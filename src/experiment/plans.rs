//! The subtasks and the execution models (plans) compared on each, as in Sec. IV of the paper:
//! debridement Cases I–III and the HCSM; multi-throw suturing (MTS) Cases A, B and the parallel plan.

use std::fmt;
use std::str::FromStr;

use serde::{Deserialize, Serialize};

use super::ExperimentError;

/// A surgical subtask of the paper.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Task {
    /// Coupled-motion subtask: pick tissue pieces, drop them into the bowl (Sec. IV-A).
    Debridement,
    /// Decoupled-motion subtask: multi-throw suturing (Sec. IV-B).
    Mts,
}

/// One execution model of a subtask, as the experiment names it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PlanInfo {
    /// The plan's name (`--plans`, `trials.csv`, `models/plans/`).
    pub name: &'static str,
    pub task: Task,
    /// Short label for plots and tables, in the paper's words.
    pub label: &'static str,
    /// One line on what the plan does (Sec. IV).
    pub description: &'static str,
    /// Whether the paper compares the other plans against this one.
    pub baseline: bool,
}

/// Every plan of the paper, in the order of its figures (Figs. 7–9).
pub const PLANS: [PlanInfo; 8] = [
    PlanInfo {
        name: "case1_one_arm",
        task: Task::Debridement,
        label: "Case I: one arm",
        description: "one arm picks every piece in turn (the baseline)",
        baseline: true,
    },
    PlanInfo {
        name: "case2_sequential",
        task: Task::Debridement,
        label: "Case II: two arms, sequential",
        description: "two arms, half the pieces each, one arm moving at a time",
        baseline: true,
    },
    PlanInfo {
        name: "case3_parallel",
        task: Task::Debridement,
        label: "Case III: two FSMs, no coordination",
        description: "two arms in parallel, each running Case I's FSM, no coordination",
        baseline: false,
    },
    PlanInfo {
        name: "hcsm",
        task: Task::Debridement,
        label: "HCSM (proposed)",
        description:
            "two arms in parallel, coordinated by the hierarchical concurrent state machine",
        baseline: false,
    },
    PlanInfo {
        name: "coordinated",
        task: Task::Debridement,
        label: "Parallel FSMs, motions coordinated",
        description:
            "Case III's two FSMs with every motion reserved in space and time (no bowl lock)",
        baseline: false,
    },
    PlanInfo {
        name: "caseA_single",
        task: Task::Mts,
        label: "Case A: single arm",
        description:
            "one arm inserts, regrasps and pulls the needle for every throw (the baseline)",
        baseline: true,
    },
    PlanInfo {
        name: "caseB_two_arm",
        task: Task::Mts,
        label: "Case B: two arms, traditional",
        description: "one arm inserts, the other pulls, as a surgeon would (sequential FSM)",
        baseline: true,
    },
    PlanInfo {
        name: "parallel",
        task: Task::Mts,
        label: "Parallel plan (proposed)",
        description: "each arm sutures its own half of the wound at the same time",
        baseline: false,
    },
];

/// Plans that are not the paper's (`experiment paper` leaves them out unless `--plans` names them).
pub const BEYOND_THE_PAPER: [&str; 1] = ["coordinated"];

/// Pairs compared besides those against the baselines: the proposed HCSM against the uncoordinated
/// parallel FSMs, the comparison of the paper's collision result (Sec. V-A).
pub const EXTRA_COMPARISONS: [(&str, &str); 1] = [("hcsm", "case3_parallel")];

impl Task {
    /// Both subtasks, debridement first (the order of every output).
    pub const ALL: [Task; 2] = [Task::Debridement, Task::Mts];

    pub fn as_str(self) -> &'static str {
        match self {
            Task::Debridement => "debridement",
            Task::Mts => "mts",
        }
    }

    /// The subtask's plans, in the paper's order.
    pub fn plans(self) -> impl Iterator<Item = &'static PlanInfo> {
        PLANS.iter().filter(move |p| p.task == self)
    }

    /// The plans the paper compares against (debridement: Cases I and II; MTS: Cases A and B).
    pub fn baselines(self) -> impl Iterator<Item = &'static PlanInfo> {
        self.plans().filter(|p| p.baseline)
    }

    /// A number unique to the subtask, used as the ChaCha stream of its trial seeds.
    pub(crate) fn seed_stream(self) -> u64 {
        match self {
            Task::Debridement => 1,
            Task::Mts => 2,
        }
    }
}

impl fmt::Display for Task {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

impl FromStr for Task {
    type Err = ExperimentError;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Task::ALL
            .into_iter()
            .find(|t| t.as_str() == s)
            .ok_or_else(|| ExperimentError::config("task", s, "expected `debridement` or `mts`"))
    }
}

/// The plan called `name`, if parsurg knows it.
pub fn plan_info(name: &str) -> Option<&'static PlanInfo> {
    PLANS.iter().find(|p| p.name == name)
}

/// Which subtasks an experiment covers: `parsurg experiment debridement|mts|paper`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Suite {
    Debridement,
    Mts,
    /// Both subtasks, all seven plans: the paper's whole comparison.
    Paper,
}

impl Suite {
    pub fn tasks(self) -> &'static [Task] {
        match self {
            Suite::Debridement => &[Task::Debridement],
            Suite::Mts => &[Task::Mts],
            Suite::Paper => &Task::ALL,
        }
    }

    pub fn as_str(self) -> &'static str {
        match self {
            Suite::Debridement => "debridement",
            Suite::Mts => "mts",
            Suite::Paper => "paper",
        }
    }
}

impl fmt::Display for Suite {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn plan_sets_are_the_papers() {
        let names = |t: Task| t.plans().map(|p| p.name).collect::<Vec<_>>();
        assert_eq!(
            names(Task::Debridement),
            [
                "case1_one_arm",
                "case2_sequential",
                "case3_parallel",
                "hcsm",
                "coordinated"
            ]
        );
        assert_eq!(
            names(Task::Mts),
            ["caseA_single", "caseB_two_arm", "parallel"]
        );
        let baselines = |t: Task| t.baselines().map(|p| p.name).collect::<Vec<_>>();
        assert_eq!(
            baselines(Task::Debridement),
            ["case1_one_arm", "case2_sequential"]
        );
        assert_eq!(baselines(Task::Mts), ["caseA_single", "caseB_two_arm"]);
    }

    #[test]
    fn task_names_round_trip() {
        for t in Task::ALL {
            assert_eq!(t.as_str().parse::<Task>().unwrap(), t);
        }
        assert!("suturing".parse::<Task>().is_err());
    }
}
