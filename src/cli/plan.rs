//! `parsurg plan check|export`: validate an SCXML plan (errors as `file:line:column: message`) or
//! draw it as Graphviz DOT or Mermaid, from the same file the executive runs.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Subcommand, ValueEnum};
use parsurg::exec::{check_arms, export, load_plan, StateKind};

#[derive(Subcommand)]
pub enum PlanCommand {
    /// Check plans against the SCXML subset and the parsurg vocabulary; exit 1 on any error
    Check {
        /// Plan files (e.g. models/plans/hcsm.scxml)
        #[arg(required = true, value_name = "FILE")]
        files: Vec<PathBuf>,
        /// Also check the plans against this scene (a name under models/scenes/, e.g. debridement, or
        /// a .toml file): every arm a plan names must be one of the scene's
        #[arg(long, value_name = "NAME|FILE")]
        scene: Option<String>,
    },
    /// Draw a plan on stdout (e.g. `| dot -Tpng -o hcsm.png`)
    Export {
        #[arg(value_name = "FILE")]
        file: PathBuf,
        #[arg(long, value_enum, default_value = "dot")]
        format: Format,
    },
}

#[derive(Clone, Copy, ValueEnum)]
pub enum Format {
    Dot,
    Mermaid,
}

/// The scene's name and its arms, for `--scene`.
fn scene_arms(ctx: &super::Context, scene: &str) -> anyhow::Result<(String, Vec<String>)> {
    let path = super::scene::scene_file(&ctx.models, scene)?;
    let config = parsurg::world::scene::SceneConfig::load(&path)?;
    let name = path
        .file_stem()
        .map_or_else(|| scene.to_owned(), |s| s.to_string_lossy().into_owned());
    Ok((name, config.arms.keys().cloned().collect()))
}

pub fn run(ctx: &super::Context, cmd: PlanCommand) -> anyhow::Result<ExitCode> {
    match cmd {
        PlanCommand::Check { files, scene } => {
            let scene = scene.map(|s| scene_arms(ctx, &s)).transpose()?;
            let mut failed = false;
            for file in files {
                let checked = load_plan(&file).and_then(|doc| match &scene {
                    Some((name, arms)) => check_arms(&doc, name, arms).map(|()| doc),
                    None => Ok(doc),
                });
                match checked {
                    Ok(doc) => {
                        let count =
                            |k: StateKind| doc.states.iter().filter(|s| s.kind == k).count();
                        outln!(
                            "{}: ok ({} states: {} compound, {} parallel, {} final; {} transitions; {} actions)",
                            file.display(),
                            doc.states.len() - 1,
                            count(StateKind::Compound),
                            count(StateKind::Parallel),
                            count(StateKind::Final),
                            doc.transitions.len(),
                            doc.all_actions().count()
                        )?;
                    }
                    Err(errors) => {
                        failed = true;
                        for e in &errors.0 {
                            eprintln!("{e}");
                        }
                    }
                }
            }
            Ok(if failed {
                ExitCode::FAILURE
            } else {
                ExitCode::SUCCESS
            })
        }
        PlanCommand::Export { file, format } => match load_plan(&file) {
            Ok(doc) => {
                let text = match format {
                    Format::Dot => export::to_dot(&doc),
                    Format::Mermaid => export::to_mermaid(&doc),
                };
                out!("{text}")?;
                Ok(ExitCode::SUCCESS)
            }
            Err(errors) => {
                for e in &errors.0 {
                    eprintln!("{e}");
                }
                Ok(ExitCode::FAILURE)
            }
        },
    }
}
