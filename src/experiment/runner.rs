//! Runs an experiment's trials in parallel over `--jobs` threads (rayon), with a progress bar or plain
//! progress lines, and returns the records in canonical order whatever the number of threads.

use std::io::IsTerminal;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::Path;
use std::time::{Duration, Instant};

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use rayon::prelude::*;

use super::output::{write_outputs, ExperimentOutcome, Timing};
use super::trial_timelines::{self, TIMELINE_TRIAL};
use super::{
    CollisionResponse, ExperimentConfig, ExperimentError, ProgressMode, TrialRecord, TrialResult,
    TrialRunner, TrialSpec,
};

/// Runs the trials of `config` (its shard's slice, if any) and writes the results folder `out_dir`:
/// `experiment.json`, `trials.csv`, `trials.jsonl`, `timing.json`, and for a whole experiment also
/// `summary.json`, `report.md` and the figures. This is the one entry point the integration calls.
pub fn run_experiment(
    runner: &dyn TrialRunner,
    config: &ExperimentConfig,
    out_dir: &Path,
) -> Result<ExperimentOutcome, ExperimentError> {
    let started = Instant::now();
    std::fs::create_dir_all(out_dir)
        .map_err(|e| ExperimentError::io("creating folder", out_dir, e))?;
    trial_timelines::remove_stale(out_dir)?;
    let records = run_specs(runner, config, Some(out_dir))?;
    let timing = Timing::of_run(config.jobs, &records, started.elapsed());
    write_outputs(out_dir, config, records, timing)
}

/// Runs the trials of `config` (its shard's slice, if any) and returns them in canonical order.
pub fn run_trials(
    runner: &dyn TrialRunner,
    config: &ExperimentConfig,
) -> Result<Vec<TrialRecord>, ExperimentError> {
    run_specs(runner, config, None)
}

/// As [`run_trials`]; with `timelines_dir`, the first trial of each plan (with the experiment's
/// collision response) is logged and its timeline drawn there.
fn run_specs(
    runner: &dyn TrialRunner,
    config: &ExperimentConfig,
    timelines_dir: Option<&Path>,
) -> Result<Vec<TrialRecord>, ExperimentError> {
    if config.jobs == 0 {
        return Err(ExperimentError::config("jobs", 0, "need at least one job"));
    }
    let specs = config.specs_to_run();
    let progress = Progress::new(config.progress, specs.len());
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(config.jobs)
        .thread_name(|i| format!("parsurg-trial-{i}"))
        .build()
        .map_err(|e| ExperimentError::config("jobs", config.jobs, e.to_string()))?;
    // `collect` on an indexed parallel iterator keeps the input order, whatever thread ran what.
    let records: Result<Vec<TrialRecord>, ExperimentError> = pool.install(|| {
        specs
            .par_iter()
            .map(|spec| {
                let timeline_dir = timelines_dir.filter(|_| {
                    spec.trial == TIMELINE_TRIAL
                        && spec.collision_response == config.collision_response
                });
                run_one(runner, spec, &progress, timeline_dir)
            })
            .collect()
    });
    progress.finish();
    records
}

fn run_one(
    runner: &dyn TrialRunner,
    spec: &TrialSpec,
    progress: &Progress,
    timeline_dir: Option<&Path>,
) -> Result<TrialRecord, ExperimentError> {
    let started = Instant::now();
    let log = timeline_dir.map(|dir| trial_timelines::log_path(dir, &spec.plan));
    let mut logged = false;
    let attempt = || match &log {
        Some(log) => match runner.run_logged(spec, log) {
            Some(result) => {
                logged = true;
                result
            }
            None => runner.run(spec),
        },
        None => runner.run(spec),
    };
    let mut result = catch_unwind(AssertUnwindSafe(attempt)).unwrap_or_else(|panic| {
        let message = panic
            .downcast_ref::<&str>()
            .map(|s| (*s).to_owned())
            .or_else(|| panic.downcast_ref::<String>().cloned())
            .unwrap_or_else(|| "unknown panic".to_owned());
        tracing::error!(task = %spec.task, plan = %spec.plan, trial = spec.trial, %message, "trial runner panicked");
        TrialResult::failed(spec, format!("trial runner panicked: {message}"))
    });
    result.wall_time_s = Some(started.elapsed().as_secs_f64());
    result.check_answers(spec)?;
    if let (Some(dir), Some(log), true) = (timeline_dir, &log, logged) {
        // A trial whose log holds no timeline (it failed before the plan ran) gets no picture.
        if let Err(message) =
            trial_timelines::draw_from_log(dir, &spec.plan, spec.trial, spec.seed, log)
        {
            tracing::warn!(plan = %spec.plan, trial = spec.trial, %message, "no timeline drawn");
        }
    }
    let record = TrialRecord {
        trial: spec.trial,
        result,
        collision_response: spec.collision_response,
    };
    progress.done(&record);
    Ok(record)
}

/// Progress output: an indicatif bar, plain lines on stderr, or nothing.
struct Progress {
    bar: Option<ProgressBar>,
    lines: bool,
    total: usize,
    done: std::sync::atomic::AtomicUsize,
}

impl Progress {
    fn new(mode: ProgressMode, total: usize) -> Self {
        let terminal = std::io::stderr().is_terminal();
        let (bar, lines) = match mode {
            ProgressMode::Quiet => (false, false),
            ProgressMode::Bar => (true, false),
            ProgressMode::Lines => (false, true),
            ProgressMode::Auto => (terminal, !terminal),
        };
        let bar = bar.then(|| {
            let bar =
                ProgressBar::with_draw_target(Some(total as u64), ProgressDrawTarget::stderr());
            let style = ProgressStyle::with_template(
                "{elapsed_precise} [{wide_bar:.cyan/blue}] {pos}/{len} trials · ETA {eta} · {msg}",
            )
            .expect("valid progress template")
            .progress_chars("=> ");
            bar.set_style(style);
            bar.enable_steady_tick(Duration::from_millis(200));
            bar
        });
        Self {
            bar,
            lines,
            total,
            done: std::sync::atomic::AtomicUsize::new(0),
        }
    }

    fn done(&self, record: &TrialRecord) {
        let r = &record.result;
        let n = self.done.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
        let outcome = if r.success {
            format!("done in {:.2} s sim", r.completion_time_s)
        } else {
            format!(
                "FAILED ({})",
                r.failure.as_deref().unwrap_or("no reason given")
            )
        };
        let response = match record.collision_response {
            CollisionResponse::None => String::new(),
            other => format!(" ({other})"),
        };
        let line = format!(
            "{} {}{response} trial {}: {outcome}, {} collisions ({:.1} s wall)",
            r.task,
            r.plan,
            record.trial,
            r.collisions,
            r.wall_time_s.unwrap_or(0.0)
        );
        if let Some(bar) = &self.bar {
            bar.set_message(line);
            bar.inc(1);
        } else if self.lines {
            eprintln!("[{n}/{}] {line}", self.total);
        }
    }

    fn finish(&self) {
        if let Some(bar) = &self.bar {
            bar.finish_with_message("all trials done");
        }
    }
}
