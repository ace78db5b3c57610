//! `parsurg sim --scene debridement|mts --seed N --script FILE.jsonl [--duration-s T] --json`: runs the
//! sim under an open-loop scripted executive and prints the run's summary as one JSON line.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context as _;
use clap::Args;
use parsurg::world::script::{load_script, run_script};
use parsurg::world::{SceneConfig, Sim, SimOptions};

#[derive(Args)]
pub struct SimArgs {
    /// A scene name under models/scenes/ (debridement, mts) or a path to a .toml scene file
    #[arg(long)]
    scene: String,
    /// Trial seed: picks the random layout
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// JSON lines of timed commands: {"at_s":..,"arm":"PSM1","move_cp"|"move_jp"|"jaw":..}
    #[arg(long, value_name = "FILE.jsonl")]
    script: PathBuf,
    /// Stop after this much sim time (default: the scene's timeout_s)
    #[arg(long, value_name = "T")]
    duration_s: Option<f64>,
    /// Print JSON (the only output format)
    #[arg(long)]
    json: bool,
}

pub fn run(ctx: &super::Context, args: SimArgs) -> anyhow::Result<ExitCode> {
    let file = super::scene::scene_file(&ctx.models, &args.scene);
    let layout = SceneConfig::load(&file)?
        .layout(args.seed)
        .with_context(|| format!("laying out seed {}", args.seed))?;
    let mut sim = Sim::new(&layout, SimOptions::default())?;
    let script = load_script(&args.script, &sim.arm_names())?;
    let duration_s = args.duration_s.unwrap_or(layout.timeout_s);
    if !(duration_s.is_finite() && duration_s >= 0.0) {
        anyhow::bail!("--duration-s must be a non-negative number of seconds, got {duration_s}");
    }
    let summary = run_script(&mut sim, &script, duration_s)?;
    // JSON is the only format; --json is accepted for the command line the issue spells out.
    let _ = args.json;
    println!("{}", serde_json::to_string(&summary)?);
    Ok(ExitCode::SUCCESS)
}
