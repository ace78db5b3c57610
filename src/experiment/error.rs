//! The experiment layer's one error type: bad configuration, unreadable or inconsistent result folders,
//! and output that could not be written. Every variant names the file, field or value at fault.

use std::path::PathBuf;

/// Errors of `parsurg experiment` and `parsurg report merge`.
#[derive(Debug, thiserror::Error)]
pub enum ExperimentError {
    /// A command-line or configuration value that cannot be used.
    #[error("invalid {field} `{value}`: {reason}")]
    InvalidConfig {
        field: &'static str,
        value: String,
        reason: String,
    },
    /// A file could not be read or written.
    #[error("{action} `{}`: {source}", path.display())]
    Io {
        action: &'static str,
        path: PathBuf,
        source: std::io::Error,
    },
    /// A result file that does not parse or does not fit the experiment it claims to belong to.
    #[error("`{}`: {message}", path.display())]
    BadResultFile { path: PathBuf, message: String },
    /// The shard folders given to `report merge` do not add up to one experiment.
    #[error("cannot merge: {0}")]
    Merge(String),
    /// `experiment --resume` into a folder it cannot resume (none there, or another experiment's).
    #[error("cannot resume: {0}")]
    Resume(String),
    /// A trial runner returned a result for another trial than it was asked for.
    #[error("trial runner answered {task} `{plan}` trial {trial} with {message}")]
    RunnerContract {
        task: String,
        plan: String,
        trial: u32,
        message: String,
    },
    /// A plot could not be drawn.
    #[error("plot `{}`: {message}", path.display())]
    Plot { path: PathBuf, message: String },
}

impl ExperimentError {
    pub(crate) fn io(
        action: &'static str,
        path: impl Into<PathBuf>,
        source: std::io::Error,
    ) -> Self {
        Self::Io {
            action,
            path: path.into(),
            source,
        }
    }

    pub(crate) fn config(
        field: &'static str,
        value: impl ToString,
        reason: impl Into<String>,
    ) -> Self {
        Self::InvalidConfig {
            field,
            value: value.to_string(),
            reason: reason.into(),
        }
    }
}
