//! The report's timelines: the experiment logs one trial per plan (the first, with the experiment's
//! collision response), draws its timeline as `timeline_PLAN.png` beside `report.md`, and keeps what
//! each arm did with its time in `timeline_PLAN.json`, which the report quotes under the picture.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::timeline::{SpanKind, Timeline, TimelineError};
use super::timeline_plot::{draw_timeline, PlotError};
use super::ExperimentError;

/// Why a logged trial's timeline was not drawn (the runner warns and goes on).
#[derive(Debug, thiserror::Error)]
pub enum DrawFromLogError {
    #[error(transparent)]
    Read(#[from] TimelineError),
    #[error(transparent)]
    Draw(#[from] PlotError),
    #[error(transparent)]
    Json(#[from] serde_json::Error),
    #[error("{}: {source}", path.display())]
    Write {
        path: PathBuf,
        source: std::io::Error,
    },
}

/// The trial of each plan whose timeline the report shows.
pub const TIMELINE_TRIAL: u32 = 0;

/// What one arm did over the logged trial, s.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LaneTotals {
    pub arm: String,
    pub moving_s: f64,
    pub other_actions_s: f64,
    /// No action under way (neither a motion nor another action).
    pub idle_s: f64,
    /// Queued for a resource (the bowl lock), until granted.
    pub waiting_s: f64,
    pub holding_s: f64,
    pub collisions: usize,
}

/// `timeline_PLAN.json`: the logged trial of a plan and its per arm totals.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TimelineFacts {
    pub plan: String,
    pub trial: u32,
    pub seed: u64,
    /// The end of the run (its `run.*` event), sim time, s.
    pub end_s: f64,
    pub outcome: Option<String>,
    pub collisions: usize,
    pub lanes: Vec<LaneTotals>,
    /// The picture, beside this file.
    pub png: String,
}

impl TimelineFacts {
    fn of(timeline: &Timeline, trial: u32, seed: u64, png: String) -> Self {
        let end = timeline.end_s();
        Self {
            plan: timeline.plan.clone(),
            trial,
            seed,
            end_s: end,
            outcome: timeline.outcome.clone(),
            collisions: timeline.collisions.len(),
            lanes: timeline
                .lanes
                .iter()
                .map(|lane| LaneTotals {
                    arm: lane.arm.clone(),
                    moving_s: lane.total_of(&[SpanKind::Motion]),
                    other_actions_s: lane.total_of(&[SpanKind::Action]),
                    idle_s: end - lane.total_of(&[SpanKind::Motion, SpanKind::Action]),
                    waiting_s: lane.total_of(&[SpanKind::Wait]),
                    holding_s: lane.total_of(&[SpanKind::Hold]),
                    collisions: timeline
                        .collisions
                        .iter()
                        .filter(|c| c.arms.contains(&lane.arm))
                        .count(),
                })
                .collect(),
            png,
        }
    }
}

pub fn png_name(plan: &str) -> String {
    format!("timeline_{plan}.png")
}

fn json_name(plan: &str) -> String {
    format!("timeline_{plan}.json")
}

/// Where the logged trial of `plan` writes its event log while it runs (removed once drawn).
pub fn log_path(dir: &Path, plan: &str) -> PathBuf {
    dir.join(format!(".timeline_{plan}.lcmlog"))
}

/// Draws the timeline of the trial logged in `log` (`plan`'s trial `trial`) into `dir`:
/// `timeline_PLAN.png` and `timeline_PLAN.json`. The log is removed afterwards.
pub fn draw_from_log(
    dir: &Path,
    plan: &str,
    trial: u32,
    seed: u64,
    log: &Path,
) -> Result<TimelineFacts, DrawFromLogError> {
    let timeline = Timeline::from_log(log);
    let _ = std::fs::remove_file(log);
    let mut timeline = timeline?;
    // The table's name (a plan file's SCXML name), whatever the log calls it.
    timeline.plan = plan.to_owned();
    let png = png_name(plan);
    draw_timeline(&timeline, &dir.join(&png))?;
    let facts = TimelineFacts::of(&timeline, trial, seed, png);
    let path = dir.join(json_name(plan));
    let mut text = serde_json::to_string_pretty(&facts)?;
    text.push('\n');
    std::fs::write(&path, text).map_err(|source| DrawFromLogError::Write { path, source })?;
    Ok(facts)
}

/// The timelines of `plans` found in `dir`, in the order of `plans`.
pub fn read_timelines(dir: &Path, plans: &[String]) -> Result<Vec<TimelineFacts>, ExperimentError> {
    let mut out = Vec::new();
    for plan in plans {
        let path = dir.join(json_name(plan));
        let text = match std::fs::read_to_string(&path) {
            Ok(t) => t,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => continue,
            Err(e) => return Err(ExperimentError::io("reading", path, e)),
        };
        let facts: TimelineFacts =
            serde_json::from_str(&text).map_err(|e| ExperimentError::BadResultFile {
                path: path.clone(),
                message: e.to_string(),
            })?;
        if dir.join(&facts.png).is_file() {
            out.push(facts);
        }
    }
    Ok(out)
}

/// Removes what an earlier run left (`timeline_*.png|json` and unfinished logs), so no picture of
/// another run passes for this one's.
pub fn remove_stale(dir: &Path) -> Result<(), ExperimentError> {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return Ok(());
    };
    for entry in entries.filter_map(|e| e.ok()) {
        let name = entry.file_name().to_string_lossy().into_owned();
        let ours = (name.starts_with("timeline_")
            && (name.ends_with(".png") || name.ends_with(".json")))
            || (name.starts_with(".timeline_") && name.ends_with(".lcmlog"));
        if ours {
            std::fs::remove_file(entry.path())
                .map_err(|e| ExperimentError::io("removing stale", entry.path(), e))?;
        }
    }
    Ok(())
}

/// Copies the timeline files of `plans` from a shard folder `from` into `to`.
pub fn copy_timelines(from: &Path, to: &Path, plans: &[String]) -> Result<(), ExperimentError> {
    for plan in plans {
        for name in [png_name(plan), json_name(plan)] {
            let src = from.join(&name);
            if src.is_file() {
                std::fs::copy(&src, to.join(&name))
                    .map_err(|e| ExperimentError::io("copying", &src, e))?;
            }
        }
    }
    Ok(())
}

/// The report's section: each picture, and what each arm did with its time.
pub fn section(timelines: &[TimelineFacts]) -> String {
    let mut s = String::new();
    if timelines.is_empty() {
        return s;
    }
    s.push_str("## Timelines\n\n");
    s.push_str(
        "One trial per plan, logged and drawn (`parsurg log timeline` draws any trial's log): one lane \
         per arm, sim time on the x axis; in each lane the arm's states, its actions (motions blue, \
         others grey; gaps are where the arm idles), its waits for a resource (orange) and holds of one \
         (green); a red line is a collision.\n\n",
    );
    for t in timelines {
        let _ = writeln!(
            s,
            "### {} (trial {}, seed {})\n\n![timeline of {}, trial {}]({})\n",
            t.plan, t.trial, t.seed, t.plan, t.trial, t.png
        );
        let _ = writeln!(
            s,
            "Run end {:.2} s ({}), {} collision(s).\n",
            t.end_s,
            t.outcome.as_deref().unwrap_or("no run event"),
            t.collisions
        );
        s.push_str("| Arm | Moving (s) | Other actions (s) | Idle (s) | Waiting for a resource (s) | Holding one (s) | Collisions |\n");
        s.push_str("|---|---:|---:|---:|---:|---:|---:|\n");
        for l in &t.lanes {
            let _ = writeln!(
                s,
                "| {} | {:.2} | {:.2} | {:.2} ({:.0} %) | {:.2} | {:.2} | {} |",
                l.arm,
                l.moving_s,
                l.other_actions_s,
                l.idle_s,
                100.0 * l.idle_s / t.end_s.max(1e-9),
                l.waiting_s,
                l.holding_s,
                l.collisions
            );
        }
        s.push('\n');
    }
    s
}
