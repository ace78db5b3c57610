//! `parsurg run debridement|mts --plan NAME|FILE --seed N [--log FILE.lcmlog] [--realtime] [--url URL]
//! --json`: one trial with sim, perception, executive and logger in one process over LCM.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context as _;
use clap::Args;
use parsurg::trial::{self, TrialConfig};
use parsurg::world::collision::CollisionResponse;

#[derive(Args)]
pub struct RunArgs {
    /// The task: debridement or mts (its scene is models/scenes/TASK.toml unless --scene says otherwise)
    task: String,
    /// A plan name under models/plans/ (e.g. hcsm, case1_one_arm, parallel) or a path to an .scxml file
    #[arg(long)]
    plan: String,
    /// The trial's seed: it gives the layout and every random draw
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Another scene for the task: a name under models/scenes/ or a .toml file
    #[arg(long, value_name = "NAME|FILE")]
    scene: Option<PathBuf>,
    /// Also write every message of the trial to this LCM event log
    #[arg(long, value_name = "FILE")]
    log: Option<PathBuf>,
    /// Pace the sim to the wall clock (for watching in lcm-spy)
    #[arg(long)]
    realtime: bool,
    /// The LCM URL the components talk over
    #[arg(long, default_value = "memq://")]
    url: String,
    /// What an arm-arm collision does: none, or stop:SECONDS (both arms halt that long)
    #[arg(long, default_value = "none")]
    collision_response: CollisionResponse,
    /// Also stream stereo pairs on ECM/stereo at this rate (Hz), besides the captures the executive
    /// asks for (e.g. to watch or log the endoscope's video)
    #[arg(long, value_name = "HZ")]
    frame_rate_hz: Option<f64>,
    /// Also write a video of the trial (MP4, see `parsurg log video`): the endoscope streams stereo
    /// pairs at --frame-rate-hz (default 5) into the log (a temporary one without --log), made into
    /// the video after the trial; the trial's result is the same as without
    #[arg(long, value_name = "FILE.mp4")]
    video: Option<PathBuf>,
    /// Print the summary as one JSON object
    #[arg(long)]
    json: bool,
    /// Run sim, executive, perception and logger as four OS processes on a private udpm:// bus
    /// (or on --url, if it is not memq://), and print the sim's summary
    #[arg(long)]
    processes: bool,
}

/// A plan argument as a file: a path if it names one, else models/plans/NAME.scxml.
pub fn plan_file(models: &std::path::Path, plan: &str) -> anyhow::Result<PathBuf> {
    let as_path = PathBuf::from(plan);
    let is_path = as_path.extension().is_some() || as_path.is_file();
    super::named::named_file(models, "plans", "scxml", "plan", plan, is_path)
}

pub fn run(ctx: &super::Context, args: RunArgs) -> anyhow::Result<ExitCode> {
    if args.task != "debridement" && args.task != "mts" {
        anyhow::bail!("unknown task `{}`: expected debridement or mts", args.task);
    }
    let scene = super::scene::trial_scene_file(&ctx.models, &args.task, args.scene.as_deref())?;
    // --video: frames streamed for the video only, logged (into a temporary log unless --log).
    const VIDEO_FRAME_RATE_HZ: f64 = 5.0;
    let video_log = args.video.as_ref().map(|_| {
        args.log.clone().unwrap_or_else(|| {
            std::env::temp_dir().join(format!("parsurg-video-{}.lcmlog", std::process::id()))
        })
    });
    let frame_rate_hz = match &args.video {
        Some(_) => Some(args.frame_rate_hz.unwrap_or(VIDEO_FRAME_RATE_HZ)),
        None => args.frame_rate_hz,
    };
    let config = TrialConfig {
        scene,
        plan: plan_file(&ctx.models, &args.plan)?,
        seed: args.seed,
        collision_response: args.collision_response,
        url: args.url.clone(),
        log: video_log.clone().or_else(|| args.log.clone()),
        realtime: args.realtime,
        models: ctx.models.clone(),
        frame_rate_hz,
        lockstep: ctx.lockstep,
    };
    trial::interrupt::install().map_err(anyhow::Error::msg)?;
    let summary = {
        let _progress = args
            .realtime
            .then(|| super::progress::Progress::start("parsurg run"));
        if args.processes {
            super::processes::run_processes(ctx, &args.task, &args.plan, &config)?
        } else {
            trial::run_in_process(&config).context("running the trial")?
        }
    };
    if let (Some(video), Some(log), Some(hz)) = (&args.video, &video_log, frame_rate_hz) {
        let made = super::log_video::video(log, video, hz);
        if args.log.is_none() {
            let _ = std::fs::remove_file(log);
        }
        let frames = made.with_context(|| format!("making the video {}", video.display()))?;
        eprintln!(
            "parsurg run: {frames} frames at {hz} fps into {}",
            video.display()
        );
    }
    print_summary(&summary, args.json)?;
    if trial::interrupt::requested() {
        return Ok(ExitCode::from(130));
    }
    Ok(ExitCode::SUCCESS)
}

fn print_summary(summary: &parsurg::experiment::TrialResult, json: bool) -> anyhow::Result<()> {
    if json {
        outln!("{}", serde_json::to_string(&summary)?)?;
    } else {
        outln!(
            "{} {} seed {}: {} in {:.2} s sim time, {} collisions, pieces {}/{}, throws {}/{}{}",
            summary.task,
            summary.plan,
            summary.seed,
            if summary.success { "success" } else { "FAILED" },
            summary.completion_time_s,
            summary.collisions,
            summary.pieces_in_bowl,
            summary.pieces_total,
            summary.throws_completed,
            summary.throws_total,
            summary
                .failure
                .as_ref()
                .map(|f| format!(" ({f})"))
                .unwrap_or_default()
        )?;
    }
    Ok(())
}
