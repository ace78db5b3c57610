//! `parsurg-peer`: the lockstep peers that `parsurg run --processes` starts — `exec`, `perceive
//! --live` and `log record --ack-as`, with the same arguments and code as those `parsurg`
//! subcommands — as a binary of their own. It links none of OpenCV's image-file and video codecs
//! (`parsurg render`, perceiving image files, `log video`), whose ~230 shared libraries take about
//! a quarter of a second to load and relocate: most of a peer's start-up, paid by every process.

use std::process::ExitCode;

use clap::{Parser, Subcommand};

// The subcommands' code is the `parsurg` binary's; this binary reaches only the peers' part of it.
#[allow(dead_code)]
#[path = "cli/mod.rs"]
mod cli;

/// The peers of a lockstep trial (see `parsurg exec`, `parsurg perceive --live`, `parsurg log record`)
#[derive(Parser)]
#[command(name = "parsurg-peer", version)]
struct PeerCli {
    /// The models folder (default: $PARSURG_MODELS, else the source tree's models/)
    #[arg(long, global = true, value_name = "DIR")]
    models: Option<std::path::PathBuf>,
    /// sleep or every-tick (see `parsurg --help`)
    #[arg(long, global = true, value_name = "MODE", default_value = "sleep")]
    lockstep: parsurg::trial::wake::LockstepMode,
    #[command(subcommand)]
    command: PeerCommand,
}

#[derive(Subcommand)]
enum PeerCommand {
    /// As `parsurg exec`
    Exec(cli::exec::ExecArgs),
    /// As `parsurg perceive --live` (only --live)
    Perceive(cli::perceive::PerceiveArgs),
    /// As `parsurg log record` (only record)
    #[command(subcommand)]
    Log(cli::log::LogCommand),
}

fn main() -> ExitCode {
    cli::init_tracing();
    let args = PeerCli::parse();
    let ctx = cli::context(args.models.as_deref(), args.lockstep);
    cli::exit_code(match args.command {
        PeerCommand::Exec(a) => cli::exec::run(&ctx, a),
        PeerCommand::Perceive(a) if a.live => cli::perceive::live(&ctx, &a),
        PeerCommand::Perceive(_) => Err(anyhow::anyhow!(
            "parsurg-peer perceives only live (--live); use `parsurg perceive` for image files"
        )),
        PeerCommand::Log(cli::log::LogCommand::Record {
            url,
            out,
            channels,
            ack_as,
            run_id,
        }) => cli::log::run_record(&ctx, url, &out, &channels, ack_as, run_id),
        PeerCommand::Log(_) => Err(anyhow::anyhow!(
            "parsurg-peer only records (`log record`); use `parsurg log` for the rest"
        )),
    })
}
