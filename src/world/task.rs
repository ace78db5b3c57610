//! The surgical subtask a scene, a plan, a trial or an experiment is for: one type for every layer,
//! spelled `debridement` / `mts` in scene files, JSON, CSV and on the command line.

use std::fmt;
use std::str::FromStr;

use serde::{Deserialize, Serialize};

/// A surgical subtask of the paper.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Task {
    /// Coupled-motion subtask: pick tissue pieces, drop them into the bowl (Sec. IV-A).
    Debridement,
    /// Decoupled-motion subtask: multi-throw suturing (Sec. IV-B).
    Mts,
}

impl Task {
    /// Both subtasks, debridement first (the order of every output).
    pub const ALL: [Task; 2] = [Task::Debridement, Task::Mts];

    /// The spelling in files, JSON and command lines.
    pub fn as_str(self) -> &'static str {
        match self {
            Task::Debridement => "debridement",
            Task::Mts => "mts",
        }
    }
}

impl fmt::Display for Task {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

/// A task name that is neither `debridement` nor `mts`.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("invalid task `{0}`: expected `debridement` or `mts`")]
pub struct UnknownTask(pub String);

impl FromStr for Task {
    type Err = UnknownTask;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Task::ALL
            .into_iter()
            .find(|t| t.as_str() == s)
            .ok_or_else(|| UnknownTask(s.to_owned()))
    }
}

/// The command line's spellings (`--task debridement|mts`), without per-value help.
impl clap::ValueEnum for Task {
    fn value_variants<'a>() -> &'a [Self] {
        &Task::ALL
    }

    fn to_possible_value(&self) -> Option<clap::builder::PossibleValue> {
        Some(clap::builder::PossibleValue::new(self.as_str()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn task_names_round_trip() {
        for t in Task::ALL {
            assert_eq!(t.as_str().parse::<Task>().unwrap(), t);
            assert_eq!(serde_json::to_string(&t).unwrap(), format!("\"{t}\""));
        }
        let err = "suturing".parse::<Task>().unwrap_err().to_string();
        assert_eq!(
            err,
            "invalid task `suturing`: expected `debridement` or `mts`"
        );
    }
}
