//! The raw per-trial files of a results folder: `trials.csv` (one row per trial, for analysis in any
//! tool) and `trials.jsonl` (every field of each [`TrialRecord`], which `report merge` reads back).

use std::io::{BufRead, BufReader, BufWriter, Write};
use std::path::Path;

use serde::{Deserialize, Serialize};

use super::{CollisionResponse, ExperimentError, Task, TrialRecord};

/// The columns of `trials.csv`, in order (`collision_response` last: files written before it had the
/// first eleven, which [`read_csv`] still reads).
pub const CSV_COLUMNS: [&str; 12] = [
    "task",
    "plan",
    "trial",
    "seed",
    "success",
    "completion_time_s",
    "collisions",
    "pieces_done",
    "throws_done",
    "failure_reason",
    "wall_time_s",
    "collision_response",
];

/// One row of `trials.csv`. `failure_reason` is empty for a successful trial.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CsvRow {
    pub task: Task,
    pub plan: String,
    pub trial: u32,
    pub seed: u64,
    pub success: bool,
    pub completion_time_s: f64,
    pub collisions: u32,
    pub pieces_done: u32,
    pub throws_done: u32,
    pub failure_reason: String,
    pub wall_time_s: f64,
    /// `none` or `stop:SECONDS`: the trial's collision response.
    #[serde(default)]
    pub collision_response: CollisionResponse,
}

impl From<&TrialRecord> for CsvRow {
    fn from(r: &TrialRecord) -> Self {
        let t = &r.result;
        Self {
            task: t.task,
            plan: t.plan.clone(),
            trial: r.trial,
            seed: t.seed,
            success: t.success,
            completion_time_s: t.completion_time_s,
            collisions: t.collisions,
            pieces_done: t.pieces_in_bowl,
            throws_done: t.throws_completed,
            failure_reason: t.failure.clone().unwrap_or_default(),
            wall_time_s: t.wall_time_s.unwrap_or(0.0),
            collision_response: r.collision_response,
        }
    }
}

/// Writes `trials.csv` (header row, then one row per record in the given order).
pub fn write_csv(path: &Path, records: &[TrialRecord]) -> Result<(), ExperimentError> {
    let csv_err = |e: csv::Error| ExperimentError::io("writing", path, std::io::Error::other(e));
    let mut w = csv::WriterBuilder::new()
        .has_headers(false)
        .from_path(path)
        .map_err(csv_err)?;
    // The header is written by hand so that an experiment with no trial still has it.
    w.write_record(CSV_COLUMNS).map_err(csv_err)?;
    for r in records {
        w.serialize(CsvRow::from(r)).map_err(csv_err)?;
    }
    w.flush()
        .map_err(|e| ExperimentError::io("writing", path, e))
}

/// Reads `trials.csv` back (for analysis and tests).
pub fn read_csv(path: &Path) -> Result<Vec<CsvRow>, ExperimentError> {
    let mut r = csv::Reader::from_path(path)
        .map_err(|e| ExperimentError::io("reading", path, std::io::Error::other(e)))?;
    let header = r.headers().map_err(|e| bad(path, e.to_string()))?.clone();
    if header.iter().ne(CSV_COLUMNS) && header.iter().ne(CSV_COLUMNS[..11].iter().copied()) {
        return Err(bad(
            path,
            format!(
                "header is `{}`, expected `{}`",
                header.iter().collect::<Vec<_>>().join(","),
                CSV_COLUMNS.join(",")
            ),
        ));
    }
    r.deserialize()
        .enumerate()
        .map(|(i, row)| row.map_err(|e| bad(path, format!("row {}: {e}", i + 1))))
        .collect()
}

/// Writes `trials.jsonl`: one JSON object `{"trial":..,"result":{..}}` per line.
pub fn write_jsonl(path: &Path, records: &[TrialRecord]) -> Result<(), ExperimentError> {
    let io = |e| ExperimentError::io("writing", path, e);
    let mut w = BufWriter::new(std::fs::File::create(path).map_err(io)?);
    for r in records {
        serde_json::to_writer(&mut w, r).map_err(|e| io(e.into()))?;
        w.write_all(b"\n").map_err(io)?;
    }
    w.flush().map_err(io)
}

/// Reads `trials.jsonl`; an error names the line.
pub fn read_jsonl(path: &Path) -> Result<Vec<TrialRecord>, ExperimentError> {
    let file = std::fs::File::open(path).map_err(|e| ExperimentError::io("reading", path, e))?;
    let mut records = Vec::new();
    for (i, line) in BufReader::new(file).lines().enumerate() {
        let line = line.map_err(|e| ExperimentError::io("reading", path, e))?;
        if line.trim().is_empty() {
            continue;
        }
        let record: TrialRecord =
            serde_json::from_str(&line).map_err(|e| bad(path, format!("line {}: {e}", i + 1)))?;
        records.push(record);
    }
    Ok(records)
}

fn bad(path: &Path, message: String) -> ExperimentError {
    ExperimentError::BadResultFile {
        path: path.to_owned(),
        message,
    }
}
