//! `parsurg experiment debridement|mts|paper`: paired randomized trials of every plan, in parallel or as
//! one shard, into a results folder with `trials.csv`, `summary.json`, `report.md` and Figs. 7–9.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::Context as _;
use clap::Args;
use parsurg::experiment::{
    comparison_table, consequence_table, other_plans_in, plan_table, run_experiment_resumable,
    CollisionResponse, ExperimentConfig, ExperimentOutcome, Shard, Suite, TrialRunner,
};

#[derive(Args)]
pub struct ExperimentArgs {
    /// Which subtasks to run
    #[arg(value_enum)]
    suite: Suite,
    /// Randomized layouts per subtask; every plan runs on each (paired trials)
    #[arg(long, default_value_t = 20)]
    trials: u32,
    /// Experiment seed; trial seeds follow from it and the trial index
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Results folder: new or empty (a folder holding files is refused unless --force)
    #[arg(long, value_name = "DIR", default_value = "results")]
    out: PathBuf,
    /// Write into a --out folder that already holds files (those of the same name are replaced)
    #[arg(long, conflicts_with = "resume")]
    force: bool,
    /// Go on with a stopped run in --out: keep the trials it finished (in its trials.csv), run the
    /// rest, write the whole report; refused if the folder holds another experiment's settings
    #[arg(long)]
    resume: bool,
    /// Only these plans (comma-separated): names (parsurg's plans and the others in models/plans/) or
    /// plan files by path, e.g. hcsm,case3_parallel,my_plans/try.scxml; a file's name in the tables is
    /// its <scxml name>, else its file stem (also when the name is a shipped plan's, as in a copy of
    /// one). Default: parsurg's plans of the suite and the other plans
    /// in models/plans/ written for its subtasks (ps:task)
    #[arg(long, value_delimiter = ',', value_name = "PLAN|FILE,..")]
    plans: Option<Vec<String>>,
    /// Trials run at once (default: one per core); results do not depend on it
    #[arg(long, value_name = "N")]
    jobs: Option<usize>,
    /// Run only slice i of n (1 ≤ i ≤ n) of the trials; combine the folders with `parsurg report merge`
    #[arg(long, value_name = "i/n")]
    shard: Option<Shard>,
    /// What a collision does to the arms: `none` (counted only, as in the paper) or `stop:SECONDS`
    #[arg(long, value_name = "none|stop:SECONDS", default_value = "none")]
    collision_response: CollisionResponse,
    /// The debridement plans also run on the same layouts with this collision response, for the
    /// report's table of collisions with consequences; `off`: not
    #[arg(long, value_name = "stop:SECONDS|none|off", default_value = "stop:1")]
    consequences: String,
    /// Run a subtask's trials in another scene (comma-separated, one per subtask): a name under
    /// models/scenes/ or a .toml file, e.g. debridement3 or debridement3,mts3 for the three-arm
    /// scenes; each is matched to its subtask by its [scene] task. Default: models/scenes/TASK.toml
    #[arg(long, value_delimiter = ',', value_name = "NAME|FILE,..")]
    scene: Vec<String>,
}

impl ExperimentArgs {
    fn config(&self, models: &Path) -> anyhow::Result<ExperimentConfig> {
        let suite = self.suite;
        let mut config = ExperimentConfig::new(suite, self.trials, self.seed)?;
        let plans_dir = models.join("plans");
        config = match &self.plans {
            Some(plans) => config.with_plan_args(&plans_dir, plans)?,
            None => config.with_plan_files(other_plans_in(suite, &plans_dir)?)?,
        };
        config.consequences =
            match self.consequences.as_str() {
                "off" => None,
                text => Some(text.parse::<CollisionResponse>().map_err(|e| {
                    anyhow::anyhow!("--consequences: {e} (or `off` for no such run)")
                })?),
            };
        if let Some(jobs) = self.jobs {
            anyhow::ensure!(jobs > 0, "--jobs must be at least 1");
            config.jobs = jobs;
        }
        config.shard = self.shard;
        config.collision_response = self.collision_response;
        for name in &self.scene {
            let file = super::scene::scene_file(models, name)?;
            let scene = parsurg::world::SceneConfig::load(&file)
                .with_context(|| format!("--scene `{name}`"))?;
            config = config.with_scene(scene.scene.task, file)?;
        }
        Ok(config)
    }
}

/// The trial runner of this build: in-process trials (sim, perception, executive over `memq://`).
fn trial_runner(ctx: &super::Context) -> Option<Box<dyn TrialRunner>> {
    Some(Box::new(parsurg::trial::runner::SimTrialRunner {
        models: ctx.models.clone(),
        lockstep: ctx.lockstep,
    }))
}

/// Checks `--out` before any trial runs: a folder (made if missing) that this process can write
/// into, and empty unless `force`.
fn check_out(out: &Path, force: bool) -> anyhow::Result<()> {
    if out.exists() && !out.is_dir() {
        anyhow::bail!("--out `{}` is not a folder", out.display());
    }
    std::fs::create_dir_all(out)
        .with_context(|| format!("cannot create the --out folder `{}`", out.display()))?;
    let mut held: Vec<String> = std::fs::read_dir(out)
        .with_context(|| format!("cannot read the --out folder `{}`", out.display()))?
        .filter_map(|e| e.ok())
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .collect();
    if !held.is_empty() && !force {
        held.sort();
        let shown = held.iter().take(5).cloned().collect::<Vec<_>>().join(", ");
        let more = if held.len() > 5 { ", …" } else { "" };
        anyhow::bail!(
            "--out `{}` already holds {} files ({shown}{more}): choose a new folder, or pass --force \
             to replace them",
            out.display(),
            held.len()
        );
    }
    let probe = out.join(".parsurg-write-check");
    std::fs::write(&probe, b"")
        .with_context(|| format!("cannot write into the --out folder `{}`", out.display()))?;
    std::fs::remove_file(&probe)
        .with_context(|| format!("cannot write into the --out folder `{}`", out.display()))?;
    Ok(())
}

pub fn run(ctx: &super::Context, args: ExperimentArgs) -> anyhow::Result<ExitCode> {
    let config = args.config(&ctx.models)?;
    check_out(&args.out, args.force || args.resume)?;
    let Some(runner) = trial_runner(ctx) else {
        anyhow::bail!(
            "trials cannot run yet: this build has no trial runner (the sim, perception and executive are \
             not integrated, so there is no `parsurg run`). Nothing was run and nothing was written to `{}`. \
             `parsurg report merge` works on results folders that exist.",
            args.out.display()
        );
    };
    let outcome = run_experiment_resumable(runner.as_ref(), &config, &args.out, args.resume)?;
    print_outcome(&outcome, &args.out)?;
    Ok(ExitCode::SUCCESS)
}

/// Prints the per plan and comparison tables, where the files are, and the timing.
pub fn print_outcome(outcome: &ExperimentOutcome, out: &std::path::Path) -> anyhow::Result<()> {
    match &outcome.summary {
        Some(summary) => {
            for t in &summary.tasks {
                outln!("## {}\n", t.task)?;
                outln!("{}", plan_table(t))?;
                if !t.comparisons.is_empty() {
                    outln!("{}", comparison_table(t))?;
                }
                if let (Some(table), Some(c)) = (consequence_table(t), &t.with_consequences) {
                    outln!("With consequences for collisions (`{}`):\n", c.collision_response)?;
                    outln!("{}", table)?;
                }
            }
            outln!("Report: {}", out.join(parsurg::experiment::REPORT_MD).display())?;
        }
        None => outln!(
            "{} trials of one shard written to {}; combine the shard folders with `parsurg report merge`.",
            outcome.records.len(),
            out.display()
        )?,
    }
    let t = &outcome.timing;
    outln!(
        "Wall time {:.1} s for {} trials ({} jobs{}); sim time {:.1} s; real-time factor {:.1}×",
        t.wall_time_s,
        t.trials,
        t.jobs,
        if t.parts > 1 {
            format!(", sum over {} shards", t.parts)
        } else {
            String::new()
        },
        t.sim_time_s,
        t.real_time_factor
    )?;
    Ok(())
}
