//! Writes a results folder. Files that depend only on the trials (`experiment.json`, `summary.json`,
//! `report.md`, figures) never hold a wall-clock time; those go to `trials.csv` and `timing.json` only.

use std::path::{Path, PathBuf};
use std::time::Duration;

use serde::{Deserialize, Serialize};

use super::plots::{draw_figures, FIGURES};
use super::summary::Summary;
use super::trial_timelines::read_timelines;
use super::trials::{write_csv, write_jsonl};
use super::{report, ExperimentConfig, ExperimentError, TrialRecord};

/// File names inside a results folder.
pub const EXPERIMENT_JSON: &str = "experiment.json";
pub const TRIALS_CSV: &str = "trials.csv";
pub const TRIALS_JSONL: &str = "trials.jsonl";
pub const SUMMARY_JSON: &str = "summary.json";
pub const REPORT_MD: &str = "report.md";
pub const TIMING_JSON: &str = "timing.json";

/// `timing.json`: how long the run took on this machine (not reproducible, so kept apart).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Timing {
    /// Trials run at once; for a merge, the largest of the shards'.
    pub jobs: usize,
    pub trials: usize,
    /// Elapsed wall time of the run, s; for a merge, the sum over the shards.
    pub wall_time_s: f64,
    /// Sum of the trials' own wall times, s.
    pub trial_wall_time_s: f64,
    /// Sim time simulated over all trials, s.
    pub sim_time_s: f64,
    /// `sim_time_s / wall_time_s`.
    pub real_time_factor: f64,
    /// How many shard folders were merged (1 for a direct run).
    pub parts: usize,
}

impl Timing {
    pub(crate) fn of_run(jobs: usize, records: &[TrialRecord], elapsed: Duration) -> Self {
        let wall_time_s = elapsed.as_secs_f64();
        let sim_time_s: f64 = records.iter().map(|r| r.result.sim_time_s).sum();
        Self {
            jobs,
            trials: records.len(),
            wall_time_s,
            trial_wall_time_s: records
                .iter()
                .map(|r| r.result.wall_time_s.unwrap_or(0.0))
                .sum(),
            sim_time_s,
            real_time_factor: if wall_time_s > 0.0 {
                sim_time_s / wall_time_s
            } else {
                0.0
            },
            parts: 1,
        }
    }

    pub(crate) fn combined(parts: &[Timing]) -> Self {
        let wall_time_s: f64 = parts.iter().map(|t| t.wall_time_s).sum();
        let sim_time_s: f64 = parts.iter().map(|t| t.sim_time_s).sum();
        Self {
            jobs: parts.iter().map(|t| t.jobs).max().unwrap_or(0),
            trials: parts.iter().map(|t| t.trials).sum(),
            wall_time_s,
            trial_wall_time_s: parts.iter().map(|t| t.trial_wall_time_s).sum(),
            sim_time_s,
            real_time_factor: if wall_time_s > 0.0 {
                sim_time_s / wall_time_s
            } else {
                0.0
            },
            parts: parts.iter().map(|t| t.parts).sum(),
        }
    }
}

/// What a run or a merge produced.
#[derive(Debug, Clone)]
pub struct ExperimentOutcome {
    /// The trial records, in canonical order.
    pub records: Vec<TrialRecord>,
    /// `None` for a shard (its report comes from `report merge`).
    pub summary: Option<Summary>,
    pub timing: Timing,
    /// The files written.
    pub files: Vec<PathBuf>,
}

fn write_json<T: Serialize>(path: &Path, value: &T) -> Result<(), ExperimentError> {
    let mut text = serde_json::to_string_pretty(value)
        .map_err(|e| ExperimentError::io("writing", path, e.into()))?;
    text.push('\n');
    std::fs::write(path, text).map_err(|e| ExperimentError::io("writing", path, e))
}

/// Writes `records` (canonical order) as the results folder `dir` of `config`.
pub(crate) fn write_outputs(
    dir: &Path,
    config: &ExperimentConfig,
    records: Vec<TrialRecord>,
    timing: Timing,
) -> Result<ExperimentOutcome, ExperimentError> {
    std::fs::create_dir_all(dir).map_err(|e| ExperimentError::io("creating folder", dir, e))?;
    let mut files = Vec::new();
    let mut put = |name: &str| {
        let path = dir.join(name);
        files.push(path.clone());
        path
    };
    write_json(&put(EXPERIMENT_JSON), &config.manifest())?;
    write_csv(&put(TRIALS_CSV), &records)?;
    write_jsonl(&put(TRIALS_JSONL), &records)?;
    write_json(&put(TIMING_JSON), &timing)?;
    // Whatever an earlier run left must not pass for this run's report.
    let mut stale: Vec<PathBuf> = [SUMMARY_JSON, REPORT_MD]
        .iter()
        .map(|n| dir.join(n))
        .collect();
    for fig in FIGURES {
        stale.push(dir.join(format!("{}.png", fig.file_stem)));
        stale.push(dir.join(format!("{}.svg", fig.file_stem)));
    }
    for path in stale {
        match std::fs::remove_file(&path) {
            Ok(()) => {}
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
            Err(e) => return Err(ExperimentError::io("removing stale", path, e)),
        }
    }
    let summary = if config.shard.is_none() {
        let summary = Summary::compute(config, &records);
        write_json(&put(SUMMARY_JSON), &summary)?;
        let report_path = put(REPORT_MD);
        let timelines = read_timelines(dir, &config.plans)?;
        std::fs::write(&report_path, report::render(&summary, &timelines))
            .map_err(|e| ExperimentError::io("writing", &report_path, e))?;
        files.extend(draw_figures(&summary, &records, dir)?);
        Some(summary)
    } else {
        None
    };
    Ok(ExperimentOutcome {
        records,
        summary,
        timing,
        files,
    })
}
