//! The subtasks and the execution models (plans) compared on each, as in Sec. IV of the paper:
//! debridement Cases I–III and the HCSM; multi-throw suturing (MTS) Cases A, B and the parallel plan.

use std::fmt;

use serde::{Deserialize, Serialize};

pub use crate::world::Task;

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

/// Every plan of the paper, in the order of its figures (Figs. 7–9), the HCSM's second reading, and
/// the plans beyond the paper (BEYOND_THE_PAPER).
pub const PLANS: [PlanInfo; 11] = [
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
        label: "Case III: parallel FSMs, no coordination",
        description:
            "the arms in parallel (two in the paper), each running Case I's FSM, no coordination",
        baseline: false,
    },
    PlanInfo {
        name: "hcsm",
        task: Task::Debridement,
        label: "HCSM (proposed)",
        description:
            "two arms in parallel, coordinated by the hierarchical concurrent state machine; the bowl \
             let go at the drop (Figs. 4-5)",
        baseline: false,
    },
    PlanInfo {
        name: "hcsm_clear",
        task: Task::Debridement,
        label: "HCSM, bowl let go clear of it",
        description: "the HCSM, the bowl let go only after a move clear of it",
        baseline: false,
    },
    PlanInfo {
        name: "coordinated",
        task: Task::Debridement,
        label: "Parallel FSMs, motions coordinated",
        description:
            "Case III's parallel FSMs with every motion reserved in space and time (no bowl lock)",
        baseline: false,
    },
    PlanInfo {
        name: "optimal",
        task: Task::Debridement,
        label: "Optimal schedule, motions coordinated",
        description:
            "the coordinated FSMs following the schedule of least predicted makespan (assignment, \
             order, bowl sequence)",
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
    PlanInfo {
        name: "parallel_balanced",
        task: Task::Mts,
        label: "Parallel plan, balanced blocks",
        description:
            "the parallel plan with the blocks' boundaries of least predicted makespan (contiguous, \
             same direction)",
        baseline: false,
    },
];

/// Plans that are not the paper's (`experiment paper` leaves them out unless `--plans` names them).
pub const BEYOND_THE_PAPER: [&str; 3] = ["coordinated", "optimal", "parallel_balanced"];

/// Pairs compared besides those against the baselines: the proposed HCSM (both readings) against the
/// uncoordinated parallel FSMs, the comparison of the paper's collision result (Sec. V-A), and the two
/// readings against each other; and the motion-coordinated plan against the uncoordinated FSMs it
/// coordinates and against the HCSM, and the scheduled plan against the coordinated one it follows
/// the schedule in, and the balanced MTS blocks against the even ones (rows only when `--plans` runs
/// them).
pub const EXTRA_COMPARISONS: [(&str, &str); 7] = [
    ("hcsm", "case3_parallel"),
    ("hcsm_clear", "case3_parallel"),
    ("hcsm", "hcsm_clear"),
    ("coordinated", "case3_parallel"),
    ("coordinated", "hcsm"),
    ("optimal", "coordinated"),
    ("parallel_balanced", "parallel"),
];

/// The plans of a subtask, as the experiment knows them.
pub trait TaskPlans {
    /// The subtask's plans, in the paper's order.
    fn plans(self) -> impl Iterator<Item = &'static PlanInfo>;
    /// The plans the paper compares against (debridement: Cases I and II; MTS: Cases A and B).
    fn baselines(self) -> impl Iterator<Item = &'static PlanInfo>;
}

impl TaskPlans for Task {
    fn plans(self) -> impl Iterator<Item = &'static PlanInfo> {
        PLANS.iter().filter(move |p| p.task == self)
    }

    fn baselines(self) -> impl Iterator<Item = &'static PlanInfo> {
        self.plans().filter(|p| p.baseline)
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

/// `parsurg experiment SUITE`: the spellings and their help on the command line.
impl clap::ValueEnum for Suite {
    fn value_variants<'a>() -> &'a [Self] {
        &[Suite::Debridement, Suite::Mts, Suite::Paper]
    }

    fn to_possible_value(&self) -> Option<clap::builder::PossibleValue> {
        let help = match self {
            Suite::Debridement => "Debridement: Cases I, II, III and the HCSM (Figs. 7, 8)",
            Suite::Mts => "Multi-throw suturing: Cases A, B and the parallel plan (Fig. 9)",
            Suite::Paper => "Both subtasks, all seven plans (the paper's comparison)",
        };
        Some(clap::builder::PossibleValue::new(self.as_str()).help(help))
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
                "hcsm_clear",
                "coordinated",
                "optimal"
            ]
        );
        assert_eq!(
            names(Task::Mts),
            [
                "caseA_single",
                "caseB_two_arm",
                "parallel",
                "parallel_balanced"
            ]
        );
        let baselines = |t: Task| t.baselines().map(|p| p.name).collect::<Vec<_>>();
        assert_eq!(
            baselines(Task::Debridement),
            ["case1_one_arm", "case2_sequential"]
        );
        assert_eq!(baselines(Task::Mts), ["caseA_single", "caseB_two_arm"]);
    }
}
