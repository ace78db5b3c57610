//! `parsurg report merge`: combines shard folders (`--shard i/n`) into the results folder that one
//! unsharded run would have written, after checking that they are one experiment, whole, and no more.

use std::path::{Path, PathBuf};

use super::output::{
    write_outputs, ExperimentOutcome, Timing, EXPERIMENT_JSON, TIMING_JSON, TRIALS_JSONL,
};
use super::trial_timelines::{copy_timelines, remove_stale};
use super::trials::read_jsonl;
use super::{ExperimentError, Manifest, TrialRecord, TrialSpec};

fn read_manifest(dir: &Path) -> Result<Manifest, ExperimentError> {
    let path = dir.join(EXPERIMENT_JSON);
    let text =
        std::fs::read_to_string(&path).map_err(|e| ExperimentError::io("reading", &path, e))?;
    serde_json::from_str(&text).map_err(|e| ExperimentError::BadResultFile {
        path,
        message: e.to_string(),
    })
}

fn read_timing(dir: &Path) -> Result<Option<Timing>, ExperimentError> {
    let path = dir.join(TIMING_JSON);
    match std::fs::read_to_string(&path) {
        Ok(text) => {
            serde_json::from_str(&text)
                .map(Some)
                .map_err(|e| ExperimentError::BadResultFile {
                    path,
                    message: e.to_string(),
                })
        }
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(None),
        Err(e) => Err(ExperimentError::io("reading", path, e)),
    }
}

/// The first setting in which two manifests differ, as "field: a vs b".
fn difference(a: &Manifest, b: &Manifest) -> Option<String> {
    let fields = [
        (
            "parsurg_version",
            a.parsurg_version.clone(),
            b.parsurg_version.clone(),
        ),
        ("suite", a.suite.to_string(), b.suite.to_string()),
        ("plans", a.plans.join(","), b.plans.join(",")),
        ("trials", a.trials.to_string(), b.trials.to_string()),
        ("seed", a.seed.to_string(), b.seed.to_string()),
        (
            "collision_response",
            a.collision_response.to_string(),
            b.collision_response.to_string(),
        ),
        ("trial_seeds", a.trial_seeds.clone(), b.trial_seeds.clone()),
        (
            "consequences",
            a.consequences.map_or("none run".into(), |c| c.to_string()),
            b.consequences.map_or("none run".into(), |c| c.to_string()),
        ),
        (
            "plan_files",
            format!("{:?}", a.plan_files),
            format!("{:?}", b.plan_files),
        ),
        ("scenes", a.scenes_text(), b.scenes_text()),
    ];
    fields
        .into_iter()
        .find(|(_, x, y)| x != y)
        .map(|(f, x, y)| format!("{f}: {x} vs {y}"))
}

/// Merges the results folders `dirs` into `out_dir` and writes the full report there.
pub fn merge_results(
    dirs: &[PathBuf],
    out_dir: &Path,
) -> Result<ExperimentOutcome, ExperimentError> {
    let Some(first) = dirs.first() else {
        return Err(ExperimentError::Merge("no results folder given".into()));
    };
    let reference = read_manifest(first)?;
    let mut config = reference.to_config()?;
    config.shard = None;
    let specs = config.all_specs();
    // For each canonical trial, the folder it came from and its record.
    let mut slots: Vec<Option<(PathBuf, TrialRecord)>> = vec![None; specs.len()];
    let mut timings = Vec::new();
    for dir in dirs {
        let manifest = read_manifest(dir)?;
        if let Some(diff) = difference(&reference, &manifest) {
            return Err(ExperimentError::Merge(format!(
                "`{}` and `{}` are different experiments ({diff})",
                first.join(EXPERIMENT_JSON).display(),
                dir.join(EXPERIMENT_JSON).display()
            )));
        }
        place_records(dir, &specs, &mut slots)?;
        if let Some(t) = read_timing(dir)? {
            timings.push(t);
        }
    }
    check_none_missing(&specs, &slots)?;
    let records: Vec<TrialRecord> = slots.into_iter().flatten().map(|(_, r)| r).collect();
    std::fs::create_dir_all(out_dir)
        .map_err(|e| ExperimentError::io("creating folder", out_dir, e))?;
    remove_stale(out_dir)?;
    for dir in dirs {
        copy_timelines(dir, out_dir, &config.plans)?;
    }
    write_outputs(out_dir, &config, records, Timing::combined(&timings))
}

/// Each trial's slot: the results folder its record came from, and the record, once found.
type Slots = [Option<(PathBuf, TrialRecord)>];

/// Puts each trial record of the results folder `dir` into its trial's slot (the experiment's
/// trials in `specs` order); a trial not of this experiment, of another seed, or already given by
/// another folder is an error.
fn place_records(
    dir: &Path,
    specs: &[TrialSpec],
    slots: &mut Slots,
) -> Result<(), ExperimentError> {
    let path = dir.join(TRIALS_JSONL);
    for record in read_jsonl(&path)? {
        let r = &record.result;
        let response = record.collision_response;
        let Some(k) = specs.iter().position(|s| {
            s.task == r.task
                && s.plan == r.plan
                && s.trial == record.trial
                && s.collision_response == response
        }) else {
            return Err(ExperimentError::BadResultFile {
                path,
                message: format!(
                    "{} `{}` trial {} (collision response {response}) is not part of this experiment",
                    r.task, r.plan, record.trial
                ),
            });
        };
        if r.seed != specs[k].seed {
            return Err(ExperimentError::BadResultFile {
                path,
                message: format!(
                    "{} `{}` trial {} has seed {}, the experiment's is {}",
                    r.task, r.plan, record.trial, r.seed, specs[k].seed
                ),
            });
        }
        if let Some((other, _)) = &slots[k] {
            return Err(ExperimentError::Merge(format!(
                "{} `{}` trial {} ({response}) is in both `{}` and `{}`",
                r.task,
                r.plan,
                record.trial,
                other.display(),
                dir.display()
            )));
        }
        slots[k] = Some((dir.to_path_buf(), record));
    }
    Ok(())
}

/// Every trial of the experiment has its record; else how many are missing, naming three.
fn check_none_missing(specs: &[TrialSpec], slots: &Slots) -> Result<(), ExperimentError> {
    let missing: Vec<String> = specs
        .iter()
        .zip(slots)
        .filter(|(_, slot)| slot.is_none())
        .map(|(s, _)| {
            format!(
                "{} `{}` trial {} ({})",
                s.task, s.plan, s.trial, s.collision_response
            )
        })
        .collect();
    if !missing.is_empty() {
        return Err(ExperimentError::Merge(format!(
            "{} of {} trials missing (a shard folder not given?), e.g. {}",
            missing.len(),
            specs.len(),
            missing
                .iter()
                .take(3)
                .cloned()
                .collect::<Vec<_>>()
                .join(", ")
        )));
    }
    Ok(())
}
