//! `parsurg sim --scene debridement|mts --seed N --script FILE.jsonl [--duration-s T] --json`: the sim
//! under an open-loop scripted executive; or, with `--url URL --peers exec,perception [--plan NAME]`,
//! the lockstep server that runs a trial with peers in other processes. Both print one JSON summary.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

use anyhow::Context as _;
use clap::Args;
use parsurg::trial::lockstep::RemotePeers;
use parsurg::trial::sim_server::{peer_name, serve, SimServerConfig};
use parsurg::world::collision::CollisionResponse;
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
    /// JSON lines of timed commands, each {"at_s":S,"arm":"PSM1"} with one of "move_cp":{"position":[x,y,z]}
    /// (world m; optional "rotation":[9 row-major], default tool down), "move_jp":[6 joints] or "jaw":RAD;
    /// example: models/scripts/debridement_example.jsonl
    #[arg(
        long,
        value_name = "FILE.jsonl",
        required_unless_present = "peers",
        conflicts_with = "peers"
    )]
    script: Option<PathBuf>,
    /// Stop after this much sim time (default: the scene's timeout_s)
    #[arg(long, value_name = "T", requires = "script")]
    duration_s: Option<f64>,
    /// Print JSON (the only output format)
    #[arg(long)]
    json: bool,
    /// Lockstep server: the peers (comma separated) that acknowledge every tick; `exec` names the
    /// executive (`parsurg exec`), `perception` `parsurg perceive --live`
    #[arg(long, value_delimiter = ',', requires = "url")]
    peers: Vec<String>,
    /// Lockstep server: the LCM URL (udpm://… or tcpq://…)
    #[arg(long)]
    url: Option<String>,
    /// Lockstep server: the plan the executive runs (a name under models/plans/ or a file); its name goes
    /// in the summary (default: the name the executive's exec/event messages carry)
    #[arg(long)]
    plan: Option<String>,
    /// Lockstep server: write every message heard to this LCM event log (stamped with sim time)
    #[arg(long, value_name = "FILE")]
    log: Option<PathBuf>,
    /// Lockstep server: pace the sim to the wall clock (for watching in lcm-spy)
    #[arg(long)]
    realtime: bool,
    /// Lockstep server: also stream stereo pairs on ECM/stereo at this rate (Hz), besides captures
    #[arg(long, value_name = "HZ")]
    frame_rate_hz: Option<f64>,
    /// Lockstep server: none, or stop:SECONDS
    #[arg(long, default_value = "none")]
    collision_response: CollisionResponse,
    /// Lockstep server: seconds a peer has to acknowledge a tick before the trial ends without it
    #[arg(long, default_value_t = 10.0, value_name = "S")]
    peer_timeout_s: f64,
    /// Lockstep server: seconds of silence before a tick is published again
    #[arg(long, default_value_t = 1.0, value_name = "S")]
    retry_s: f64,
    /// Lockstep server: seconds the peers have to join
    #[arg(long, default_value_t = 30.0, value_name = "S")]
    join_timeout_s: f64,
    /// Lockstep server: the trial's run id (hex; default: a fresh random one), for peers started with
    /// the same `--run-id`, which then follow only this run
    #[arg(long, value_name = "HEX", value_parser = parsurg::trial::run_filter::parse_run_id, requires = "peers")]
    run_id: Option<i64>,
}

pub fn run(ctx: &super::Context, args: SimArgs) -> anyhow::Result<ExitCode> {
    let file = super::scene::scene_file(&ctx.models, &args.scene)?;
    if !args.peers.is_empty() {
        return serve_trial(ctx, file, &args);
    }
    let script_file = args.script.as_ref().context("--script is required")?;
    let layout = SceneConfig::load(&file)?
        .layout(args.seed)
        .with_context(|| format!("laying out seed {}", args.seed))?;
    let mut sim = Sim::new(&layout, SimOptions::default())?;
    let script = load_script(script_file, &sim.arm_names())?;
    let duration_s = args.duration_s.unwrap_or(layout.timeout_s);
    if !(duration_s.is_finite() && duration_s >= 0.0) {
        anyhow::bail!("--duration-s must be a non-negative number of seconds, got {duration_s}");
    }
    let summary = run_script(&mut sim, &script, duration_s)?;
    // JSON is the only format; --json is accepted for the command line the issue spells out.
    let _ = args.json;
    outln!("{}", serde_json::to_string(&summary)?)?;
    Ok(ExitCode::SUCCESS)
}

/// Seconds from the command line as a duration, or an error naming the option.
pub fn seconds(option: &str, value: f64) -> anyhow::Result<Duration> {
    Duration::try_from_secs_f64(value)
        .ok()
        .filter(|d| !d.is_zero())
        .with_context(|| format!("{option} must be a positive number of seconds, got {value}"))
}

fn serve_trial(ctx: &super::Context, scene: PathBuf, args: &SimArgs) -> anyhow::Result<ExitCode> {
    parsurg::trial::interrupt::install().map_err(anyhow::Error::msg)?;
    let config = SimServerConfig {
        scene,
        seed: args.seed,
        plan: args
            .plan
            .as_deref()
            .map(|p| super::run::plan_file(&ctx.models, p))
            .transpose()?,
        url: args.url.clone().context("--url is required with --peers")?,
        peers: args.peers.iter().map(|p| peer_name(p)).collect(),
        collision_response: args.collision_response,
        log: args.log.clone(),
        realtime: args.realtime,
        models: ctx.models.clone(),
        frame_rate_hz: args.frame_rate_hz,
        run_id: args.run_id,
        remote: RemotePeers {
            join_timeout: seconds("--join-timeout-s", args.join_timeout_s)?,
            retry: seconds("--retry-s", args.retry_s)?,
            peer_timeout: seconds("--peer-timeout-s", args.peer_timeout_s)?,
        },
    };
    let summary = {
        let _progress = args
            .realtime
            .then(|| super::progress::Progress::start("parsurg sim"));
        serve(&config).context("serving the trial")?
    };
    outln!("{}", serde_json::to_string(&summary)?)?;
    if parsurg::trial::interrupt::requested() {
        return Ok(ExitCode::from(130));
    }
    Ok(ExitCode::SUCCESS)
}
