//! Command-line front end: argument parsing (clap) and dispatch; one file per subcommand.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};

#[macro_use]
mod output;

pub(crate) mod exec;
mod experiment;
mod kin;
mod lcm;
pub(crate) mod log;
mod log_dump;
mod log_export;
mod log_timeline;
mod log_video;
mod named;
pub(crate) mod perceive;
mod plan;
mod processes;
mod progress;
mod render;
mod report;
mod run;
mod scene;
mod sim;
mod spy;

#[derive(Parser)]
#[command(
    name = "parsurg",
    version,
    about = "Parallel execution models for autonomous robotic surgery on simulated dVRK PSMs",
    after_help = "Output: a command whose standard output is closed (`| head`) stops quietly with \
                  exit status 0; any other write error (a full disk) is an error, exit status 1."
)]
pub struct Cli {
    /// The models folder (default: $PARSURG_MODELS, else the source tree's models/)
    #[arg(long, global = true, value_name = "DIR")]
    models: Option<PathBuf>,
    /// How lockstep peers (executive, perception, `log record --ack-as`) keep step with the sim:
    /// `sleep` — each says with its ack what it waits for (an arm's motion to end, a frame, a sim
    /// time) and the sim runs control periods without a round trip until that is due; `every-tick`
    /// — each acknowledges every control period. The same results either way
    #[arg(long, global = true, value_name = "MODE", default_value = "sleep")]
    lockstep: parsurg::trial::wake::LockstepMode,
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// PSM kinematics over stdin: forward (joints → tool tip) or inverse (pose → joints)
    #[command(subcommand)]
    Kin(kin::KinCommand),
    /// A scene's layout for one seed, as ground truth JSON (world frame, metres)
    Scene(scene::SceneArgs),
    /// Execution-model plans (SCXML): check them, or draw them as DOT or Mermaid
    #[command(subcommand)]
    Plan(plan::PlanCommand),
    /// One trial: sim, perception, executive and logger in one process; prints the summary
    Run(run::RunArgs),
    /// Run the sim under a scripted executive (JSON lines of timed commands), or as the lockstep
    /// server of a trial whose peers are other processes (--url, --peers); print a JSON summary
    Sim(sim::SimArgs),
    /// The executive as its own process: a lockstep peer of `parsurg sim` over LCM
    Exec(exec::ExecArgs),
    /// Render the endoscope's stereo view of a scene: left.png, right.png, depth.png, camera.toml
    Render(render::RenderArgs),
    /// HSV perception on a stereo image pair: detections as JSON (metres)
    Perceive(perceive::PerceiveArgs),
    /// Paired randomized trials of every execution model: statistics, report.md, Figs. 7–9
    Experiment(experiment::ExperimentArgs),
    /// Results folders: merge shards into one report
    #[command(subcommand)]
    Report(report::ReportCommand),
    /// LCM event logs: record a live bus (like lcm-logger), dump a log as JSON lines
    #[command(subcommand)]
    Log(log::LogCommand),
    /// LCM helpers: a sample of every message type, C++ headers and Python modules, a stand-in echo arm
    #[command(subcommand)]
    Lcm(lcm::LcmCommand),
    /// lcm-spy with every parsurg message type known
    Spy(spy::SpyArgs),
}

/// Shared context for subcommands.
pub struct Context {
    pub models: PathBuf,
    pub lockstep: parsurg::trial::wake::LockstepMode,
}

pub fn main() -> ExitCode {
    init_tracing();
    let cli = Cli::parse();
    let ctx = context(cli.models.as_deref(), cli.lockstep);
    let result = match cli.command {
        Command::Kin(cmd) => kin::run(&ctx, cmd),
        Command::Scene(args) => scene::run(&ctx, args),
        Command::Render(args) => render::run(&ctx, args),
        Command::Perceive(args) => perceive::run(&ctx, args),
        Command::Plan(cmd) => plan::run(&ctx, cmd),
        Command::Run(args) => run::run(&ctx, args),
        Command::Sim(args) => sim::run(&ctx, args),
        Command::Exec(args) => exec::run(&ctx, args),
        Command::Experiment(args) => experiment::run(&ctx, args),
        Command::Report(cmd) => report::run(&ctx, cmd),
        Command::Log(cmd) => log::run(&ctx, cmd),
        Command::Lcm(cmd) => lcm::run(cmd),
        Command::Spy(args) => spy::run(args),
    };
    exit_code(result)
}

/// Warnings (or `PARSURG_LOG`'s filter) on stderr, for every binary.
pub(crate) fn init_tracing() {
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_env("PARSURG_LOG")
                .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("warn")),
        )
        .with_writer(std::io::stderr)
        // Colours only for a terminal: WARN lines redirected to a file or a pipe stay plain text.
        .with_ansi(std::io::IsTerminal::is_terminal(&std::io::stderr()))
        .init();
}

/// The subcommands' context from the global options.
pub(crate) fn context(
    models: Option<&std::path::Path>,
    lockstep: parsurg::trial::wake::LockstepMode,
) -> Context {
    if let Some(dir) = models {
        // One models folder for everything this process and its children load (scene files look
        // for their arm files there too), before any thread starts.
        std::env::set_var("PARSURG_MODELS", dir);
    }
    Context {
        models: parsurg::models::models_dir(models),
        lockstep,
    }
}

/// The process's exit status for a command's result (its error on stderr).
pub(crate) fn exit_code(result: anyhow::Result<ExitCode>) -> ExitCode {
    match result {
        Ok(code) => code,
        // A closed pipe (`| head`) is the reader's choice, not a failure: quiet, exit 0.
        Err(e) if e.is::<output::StdoutClosed>() => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("parsurg: error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
