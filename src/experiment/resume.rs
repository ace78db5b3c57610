//! An experiment that can be resumed (`parsurg experiment --resume`). The run writes `experiment.json`
//! before its first trial and appends each trial's row to `trials.csv` and its record to
//! `trials.jsonl` as the trial ends, so a run that is stopped (Ctrl-C, a lost machine, a time limit)
//! leaves the trials it finished. Resuming checks that the folder holds the same experiment (every
//! setting of `experiment.json`; the first difference refuses it, named), takes the trials found in
//! both files, runs the others, and writes the folder an uninterrupted run writes (the trials in
//! canonical order, the same report); only the wall times differ.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::{Mutex, PoisonError};
use std::time::Instant;

use super::output::{write_outputs, ExperimentOutcome, Timing};
use super::runner::run_specs;
use super::trials::{CsvRow, CSV_COLUMNS};
use super::{
    ExperimentConfig, ExperimentError, Manifest, TrialRecord, TrialRunner, EXPERIMENT_JSON,
    TRIALS_CSV, TRIALS_JSONL,
};

/// Runs the trials of `config` into `out_dir` as [`super::run_experiment`] does, writing each trial
/// as it ends; with `resume`, first takes the trials a stopped run of the same experiment left there.
pub fn run_experiment_resumable(
    runner: &dyn TrialRunner,
    config: &ExperimentConfig,
    out_dir: &Path,
    resume: bool,
) -> Result<ExperimentOutcome, ExperimentError> {
    let started = Instant::now();
    let specs = config.specs_to_run();
    let done = if resume {
        check_manifest(out_dir, &config.manifest())?;
        done_records(out_dir, config)?
    } else {
        Vec::new()
    };
    if resume {
        eprintln!(
            "parsurg experiment: resuming `{}`: {} of {} trials already done",
            out_dir.display(),
            done.len(),
            specs.len()
        );
    }
    std::fs::create_dir_all(out_dir)
        .map_err(|e| ExperimentError::io("creating folder", out_dir, e))?;
    if !resume {
        super::trial_timelines::remove_stale(out_dir)?;
    }
    let manifest_path = out_dir.join(EXPERIMENT_JSON);
    let text = serde_json::to_string_pretty(&config.manifest())
        .map_err(|e| ExperimentError::io("writing", &manifest_path, e.into()))?;
    std::fs::write(&manifest_path, text + "\n")
        .map_err(|e| ExperimentError::io("writing", &manifest_path, e))?;
    let appender = Mutex::new(Appender::create(out_dir, &done)?);
    // Each spec's record, by its place in the canonical order.
    let place = |record: &TrialRecord| {
        specs.iter().position(|s| {
            s.task == record.result.task
                && s.plan == record.result.plan
                && s.trial == record.trial
                && s.collision_response == record.collision_response
        })
    };
    let mut slots: Vec<Option<TrialRecord>> = vec![None; specs.len()];
    for record in done {
        if let Some(k) = place(&record) {
            slots[k] = Some(record);
        }
    }
    let todo: Vec<_> = specs
        .iter()
        .zip(&slots)
        .filter(|(_, slot)| slot.is_none())
        .map(|(s, _)| s.clone())
        .collect();
    let ran = run_specs(runner, config, &todo, Some(out_dir), &|record| {
        appender
            .lock()
            .unwrap_or_else(PoisonError::into_inner)
            .append(record)
    })?;
    for record in ran {
        if let Some(k) = place(&record) {
            slots[k] = Some(record);
        }
    }
    let records: Vec<TrialRecord> = slots.into_iter().flatten().collect();
    let timing = Timing::of_run(config.jobs, &records, started.elapsed());
    write_outputs(out_dir, config, records, timing)
}

/// Refuses a folder without `experiment.json`, or with another experiment's, naming the differences.
fn check_manifest(dir: &Path, wanted: &Manifest) -> Result<(), ExperimentError> {
    let path = dir.join(EXPERIMENT_JSON);
    let text = std::fs::read_to_string(&path).map_err(|e| {
        ExperimentError::Resume(format!(
            "`{}`: {e} (a folder `parsurg experiment` wrote holds it)",
            path.display()
        ))
    })?;
    let found: Manifest =
        serde_json::from_str(&text).map_err(|e| ExperimentError::BadResultFile {
            path: path.clone(),
            message: e.to_string(),
        })?;
    let shard = |m: &Manifest| m.shard.clone().unwrap_or_else(|| "none".into());
    let fields = [
        (
            "parsurg_version",
            found.parsurg_version.clone(),
            wanted.parsurg_version.clone(),
        ),
        ("suite", found.suite.to_string(), wanted.suite.to_string()),
        ("plans", found.plans.join(","), wanted.plans.join(",")),
        (
            "trials",
            found.trials.to_string(),
            wanted.trials.to_string(),
        ),
        ("seed", found.seed.to_string(), wanted.seed.to_string()),
        (
            "collision_response",
            found.collision_response.to_string(),
            wanted.collision_response.to_string(),
        ),
        (
            "trial_seeds",
            found.trial_seeds.clone(),
            wanted.trial_seeds.clone(),
        ),
        ("shard", shard(&found), shard(wanted)),
        ("scenes", found.scenes_text(), wanted.scenes_text()),
    ];
    let differ: Vec<String> = fields
        .iter()
        .filter(|(_, a, b)| a != b)
        .map(|(f, a, b)| format!("{f} is {a} there, {b} here"))
        .collect();
    if differ.is_empty() {
        return Ok(());
    }
    Err(ExperimentError::Resume(format!(
        "`{}` was made by another experiment: {}; resume with its settings, or use a new --out",
        path.display(),
        differ.join("; ")
    )))
}

/// The lines of a file written line by line, without a last line the writer did not finish.
fn whole_lines(path: &Path) -> Result<Vec<String>, ExperimentError> {
    let text = match std::fs::read_to_string(path) {
        Ok(text) => text,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Vec::new()),
        Err(e) => return Err(ExperimentError::io("reading", path, e)),
    };
    let mut lines: Vec<String> = text.split_inclusive('\n').map(str::to_owned).collect();
    if lines.last().is_some_and(|l| !l.ends_with('\n')) {
        lines.pop();
    }
    Ok(lines)
}

fn bad(path: &Path, message: String) -> ExperimentError {
    ExperimentError::BadResultFile {
        path: path.to_owned(),
        message,
    }
}

/// The trials of this experiment found in both `trials.csv` and `trials.jsonl` (whose records hold
/// every field the report needs), each checked against its spec's seed.
fn done_records(
    dir: &Path,
    config: &ExperimentConfig,
) -> Result<Vec<TrialRecord>, ExperimentError> {
    let csv_path = dir.join(TRIALS_CSV);
    let csv_text: String = whole_lines(&csv_path)?.concat();
    let mut rows = csv::Reader::from_reader(csv_text.as_bytes());
    if !csv_text.is_empty() {
        let header = rows.headers().map_err(|e| bad(&csv_path, e.to_string()))?;
        if header.iter().ne(CSV_COLUMNS) {
            return Err(bad(
                &csv_path,
                format!("header is not `{}`", CSV_COLUMNS.join(",")),
            ));
        }
    }
    let mut in_csv = Vec::new();
    for (i, row) in rows.deserialize::<CsvRow>().enumerate() {
        let row = row.map_err(|e| bad(&csv_path, format!("row {}: {e}", i + 1)))?;
        in_csv.push((
            row.task,
            row.plan,
            row.trial,
            row.seed,
            row.collision_response,
        ));
    }
    let jsonl_path = dir.join(TRIALS_JSONL);
    let specs = config.specs_to_run();
    let mut done: Vec<TrialRecord> = Vec::new();
    for (i, line) in whole_lines(&jsonl_path)?.iter().enumerate() {
        if line.trim().is_empty() {
            continue;
        }
        let record: TrialRecord = serde_json::from_str(line)
            .map_err(|e| bad(&jsonl_path, format!("line {}: {e}", i + 1)))?;
        let r = &record.result;
        let Some(spec) = specs.iter().find(|s| {
            s.task == r.task
                && s.plan == r.plan
                && s.trial == record.trial
                && s.collision_response == record.collision_response
        }) else {
            return Err(bad(
                &jsonl_path,
                format!(
                    "line {}: {} `{}` trial {} is not part of this experiment",
                    i + 1,
                    r.task,
                    r.plan,
                    record.trial
                ),
            ));
        };
        if r.seed != spec.seed {
            return Err(bad(
                &jsonl_path,
                format!(
                    "line {}: {} `{}` trial {} has seed {}, this experiment's is {}",
                    i + 1,
                    r.task,
                    r.plan,
                    record.trial,
                    r.seed,
                    spec.seed
                ),
            ));
        }
        let listed = in_csv.contains(&(
            r.task,
            r.plan.clone(),
            record.trial,
            r.seed,
            record.collision_response,
        ));
        let twice = done.iter().any(|d| {
            d.result.task == r.task
                && d.result.plan == r.plan
                && d.trial == record.trial
                && d.collision_response == record.collision_response
        });
        if listed && !twice {
            done.push(record);
        }
    }
    Ok(done)
}

/// `trials.csv` and `trials.jsonl` of a running experiment, a trial appended to each as it ends.
struct Appender {
    csv: (PathBuf, std::fs::File),
    jsonl: (PathBuf, std::fs::File),
}

impl Appender {
    /// Starts both files afresh with the trials already `done` (dropping whatever a stopped run left
    /// half written).
    fn create(dir: &Path, done: &[TrialRecord]) -> Result<Self, ExperimentError> {
        let open = |name: &str| {
            let path = dir.join(name);
            std::fs::File::create(&path)
                .map(|f| (path.clone(), f))
                .map_err(|e| ExperimentError::io("writing", path, e))
        };
        let mut appender = Self {
            csv: open(TRIALS_CSV)?,
            jsonl: open(TRIALS_JSONL)?,
        };
        let header = csv_line(|w| w.write_record(CSV_COLUMNS), &appender.csv.0)?;
        write_all(&mut appender.csv, &header)?;
        for record in done {
            appender.append(record)?;
        }
        Ok(appender)
    }

    fn append(&mut self, record: &TrialRecord) -> Result<(), ExperimentError> {
        let row = csv_line(|w| w.serialize(CsvRow::from(record)), &self.csv.0)?;
        write_all(&mut self.csv, &row)?;
        let mut line = serde_json::to_vec(record)
            .map_err(|e| ExperimentError::io("writing", &self.jsonl.0, e.into()))?;
        line.push(b'\n');
        write_all(&mut self.jsonl, &line)
    }
}

/// One CSV line, as `trials::write_csv` writes it.
fn csv_line(
    put: impl FnOnce(&mut csv::Writer<Vec<u8>>) -> csv::Result<()>,
    path: &Path,
) -> Result<Vec<u8>, ExperimentError> {
    let err = |e: csv::Error| ExperimentError::io("writing", path, std::io::Error::other(e));
    let mut w = csv::WriterBuilder::new()
        .has_headers(false)
        .from_writer(Vec::new());
    put(&mut w).map_err(err)?;
    w.into_inner()
        .map_err(|e| ExperimentError::io("writing", path, std::io::Error::other(e.to_string())))
}

fn write_all(file: &mut (PathBuf, std::fs::File), bytes: &[u8]) -> Result<(), ExperimentError> {
    file.1
        .write_all(bytes)
        .and_then(|()| file.1.flush())
        .map_err(|e| ExperimentError::io("writing", &file.0, e))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::experiment::{ExperimentConfig, Suite, Task};

    #[test]
    fn a_folder_run_in_another_scene_is_refused() {
        let dir = tempfile::tempdir().unwrap();
        let three = ExperimentConfig::new(Suite::Debridement, 2, 1)
            .unwrap()
            .with_scene(Task::Debridement, "scenes/debridement3.toml".into())
            .unwrap();
        let json = serde_json::to_string(&three.manifest()).unwrap();
        std::fs::write(dir.path().join(EXPERIMENT_JSON), json).unwrap();
        check_manifest(dir.path(), &three.manifest()).unwrap();
        let two = ExperimentConfig::new(Suite::Debridement, 2, 1).unwrap();
        let err = check_manifest(dir.path(), &two.manifest())
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("scenes is debridement=scenes/debridement3.toml there, default here"),
            "{err}"
        );
    }
}
