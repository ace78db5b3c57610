//! `parsurg exec debridement|mts --plan NAME --seed N --url URL`: the executive as a process of its
//! own, a lockstep peer of `parsurg sim` on the bus; ends with the trial (`sim/trial`).

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context as _;
use clap::Args;
use parsurg::trial::peer::{run_exec_peer, PeerEnd};
use parsurg::trial::setup::TrialSetup;

#[derive(Args)]
pub struct ExecArgs {
    /// The task: debridement or mts (its scene is models/scenes/TASK.toml unless --scene says otherwise)
    task: String,
    /// A plan name under models/plans/ (e.g. hcsm, case1_one_arm) or a path to an .scxml file
    #[arg(long)]
    plan: String,
    /// The trial's seed (the sim's): the layout the skills plan in, and their random draws
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Another scene for the task: a name under models/scenes/ or a .toml file
    #[arg(long, value_name = "NAME|FILE")]
    scene: Option<PathBuf>,
    /// The LCM URL of the sim's bus (udpm://… or tcpq://…)
    #[arg(long)]
    url: String,
    /// Give up after this many seconds without a message from the sim
    #[arg(long, default_value_t = 60.0, value_name = "S")]
    sim_timeout_s: f64,
    /// The trial's run id (hex, as warnings print it): follow only this run's ticks, acks and summary,
    /// not the first join tick heard (`parsurg sim --run-id` gives the sim the same; `run --processes`
    /// sets both). Without it, traffic of another run heard before the sim's first tick can capture it
    #[arg(long, value_name = "HEX", value_parser = parsurg::trial::run_filter::parse_run_id)]
    run_id: Option<i64>,
}

pub fn run(ctx: &super::Context, args: ExecArgs) -> anyhow::Result<ExitCode> {
    if args.task != "debridement" && args.task != "mts" {
        anyhow::bail!("unknown task `{}`: expected debridement or mts", args.task);
    }
    parsurg::trial::interrupt::install().map_err(anyhow::Error::msg)?;
    let scene = super::scene::trial_scene_file(&ctx.models, &args.task, args.scene.as_deref())?;
    let plan = super::run::plan_file(&ctx.models, &args.plan)?;
    let setup = TrialSetup::load(&scene, args.seed, Some(&plan))?;
    let sim_timeout = super::sim::seconds("--sim-timeout-s", args.sim_timeout_s)?;
    match run_exec_peer(
        &setup,
        args.seed,
        &args.url,
        sim_timeout,
        ctx.lockstep,
        args.run_id,
    )
    .context("the executive")?
    {
        PeerEnd::TrialOver(summary) => {
            eprintln!(
                "parsurg exec: the trial is over ({})",
                if summary.success { "success" } else { "failed" }
            );
            Ok(ExitCode::SUCCESS)
        }
        PeerEnd::Interrupted => Ok(ExitCode::from(130)),
    }
}
