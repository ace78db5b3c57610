//! `parsurg report merge DIR..`: combines the shard folders of one experiment into the results folder an
//! unsharded run would have written (same report, summary and figures).

use std::path::PathBuf;
use std::process::ExitCode;

use clap::Subcommand;
use parsurg::experiment::merge_results;

#[derive(Subcommand)]
pub enum ReportCommand {
    /// Combines shard folders (`parsurg experiment --shard i/n`) into one results folder with the report
    Merge {
        /// The shard folders (all shards of one experiment)
        #[arg(required = true, value_name = "DIR")]
        dirs: Vec<PathBuf>,
        /// Where to write the merged results
        #[arg(long, value_name = "DIR", default_value = "merged")]
        out: PathBuf,
    },
}

pub fn run(_ctx: &super::Context, cmd: ReportCommand) -> anyhow::Result<ExitCode> {
    match cmd {
        ReportCommand::Merge { dirs, out } => {
            let outcome = merge_results(&dirs, &out)?;
            super::experiment::print_outcome(&outcome, &out)?;
            Ok(ExitCode::SUCCESS)
        }
    }
}
