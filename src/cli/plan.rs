//! `parsurg plan check|export|generate`: validate an SCXML plan (errors as `file:line:column:
//! message`), draw it as Graphviz DOT or Mermaid, or print a template's expansion for some arms as
//! plain SCXML; each works on the same expansion the executive runs.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::Context as _;
use clap::{Args, Subcommand, ValueEnum};
use parsurg::exec::{
    check_arms, export, load_expansion, Arm, Document, Expansion, PlanErrors, StateKind, Template,
};

#[derive(Subcommand)]
pub enum PlanCommand {
    /// Check plans against the SCXML subset and the parsurg vocabulary; exit 1 on any error
    Check {
        /// Plans: names under models/plans/ (e.g. hcsm) or .scxml files
        #[arg(required = true, value_name = "NAME|FILE")]
        files: Vec<PathBuf>,
        /// Also check the plans against this scene (a name under models/scenes/, e.g. debridement, or
        /// a .toml file): every arm a plan names must be one of the scene's; templates are expanded
        /// for the scene's arms
        #[arg(long, value_name = "NAME|FILE")]
        scene: Option<String>,
        #[command(flatten)]
        arms: ArmsArg,
    },
    /// Draw a plan on stdout (e.g. `| dot -Tpng -o hcsm.png`)
    Export {
        /// The plan: a name under models/plans/ (e.g. hcsm) or an .scxml file
        #[arg(value_name = "NAME|FILE")]
        file: PathBuf,
        #[arg(long, value_enum, default_value = "dot")]
        format: Format,
        #[command(flatten)]
        arms: ArmsArg,
    },
    /// Print a plan template expanded for some arms as plain W3C SCXML (with parsurg's action
    /// elements); exit 1, printing nothing, if the expansion does not check
    Generate {
        /// The plan: a name under models/plans/ (e.g. hcsm) or an .scxml file
        #[arg(value_name = "TEMPLATE")]
        file: PathBuf,
        #[command(flatten)]
        arms: ArmsArg,
    },
    /// Print the schedule `ps:schedule` solves for one layout (assignment, each arm's order, the bowl
    /// sequence, predicted times and the lower bound), from the trial's first rendered and perceived
    /// frame, without running the trial
    Schedule {
        /// The task: debridement
        task: String,
        /// Another scene for the task: a name under models/scenes/ or a .toml file
        #[arg(long, value_name = "NAME|FILE")]
        scene: Option<PathBuf>,
        /// The trial's seed (it gives the layout)
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Print the schedule as one JSON object (the only output there is)
        #[arg(long)]
        json: bool,
    },
}

/// The trial `plan schedule` runs: the first look, the schedule, the end.
const SCHEDULE_ONLY_PLAN: &str = r#"<?xml version="1.0" encoding="UTF-8"?>
<scxml xmlns="http://www.w3.org/2005/07/scxml" xmlns:ps="https://parsurg.dev/scxml"
       version="1.0" datamodel="null" name="schedule_only" ps:task="debridement" initial="task">
  <state id="task" initial="survey">
    <transition event="look.fault schedule.fault" target="failed"/>
    <state id="survey">
      <onentry><ps:look/></onentry>
      <transition event="look.done" target="schedule"/>
    </state>
    <state id="schedule">
      <onentry><ps:schedule arms="{arms}"/></onentry>
      <transition event="schedule.done" target="done"/>
    </state>
  </state>
  <final id="done"/>
  <final id="failed"/>
</scxml>
"#;

/// `plan schedule`: a trial of [`SCHEDULE_ONLY_PLAN`] (the same first frame, perception and skills
/// as a trial of `optimal`), its schedule printed.
fn schedule(
    ctx: &super::Context,
    task: &str,
    scene: Option<&Path>,
    seed: u64,
) -> anyhow::Result<ExitCode> {
    if task != "debridement" {
        anyhow::bail!("plan schedule: unknown task `{task}` (schedules are for debridement)");
    }
    let scene = super::scene::trial_scene_file(&ctx.models, task, scene)?;
    // Removed when it drops, whatever the trial does.
    let dir = tempfile::Builder::new()
        .prefix("parsurg-schedule-")
        .tempdir()
        .context("creating a folder for the schedule's plan")?;
    let plan = dir.path().join("schedule_only.scxml");
    std::fs::write(&plan, SCHEDULE_ONLY_PLAN)
        .with_context(|| format!("writing {}", plan.display()))?;
    let config = parsurg::trial::TrialConfig {
        scene,
        plan,
        seed,
        collision_response: parsurg::world::collision::CollisionResponse::None,
        url: "memq://".into(),
        log: None,
        realtime: false,
        models: ctx.models.clone(),
        frame_rate_hz: None,
        lockstep: ctx.lockstep,
    };
    let result = parsurg::trial::run_in_process(&config).context("running the first look")?;
    let Some(report) = result.schedule else {
        anyhow::bail!(
            "no schedule for seed {seed}: {}",
            result
                .failure
                .unwrap_or_else(|| "the schedule failed".into())
        );
    };
    outln!("{}", serde_json::to_string(&report)?)?;
    Ok(ExitCode::SUCCESS)
}

#[derive(Args)]
pub struct ArmsArg {
    /// The arms to expand a template for, in order, e.g. PSM1,PSM2,PSM3 (default: the arms of the
    /// plan's task's scene, models/scenes/TASK.toml)
    #[arg(long, value_name = "ARM,ARM,…", value_delimiter = ',')]
    arms: Option<Vec<Arm>>,
}

#[derive(Clone, Copy, ValueEnum)]
pub enum Format {
    Dot,
    Mermaid,
}

/// A scene's name and its arms.
fn scene_arms_at(path: &Path, scene: &str) -> anyhow::Result<(String, Vec<String>)> {
    let config = parsurg::world::scene::SceneConfig::load(path)?;
    let name = path
        .file_stem()
        .map_or_else(|| scene.to_owned(), |s| s.to_string_lossy().into_owned());
    Ok((name, config.arms.keys().cloned().collect()))
}

/// The scene's name and its arms, for `--scene`.
fn scene_arms(ctx: &super::Context, scene: &str) -> anyhow::Result<(String, Vec<String>)> {
    let path = super::scene::scene_file(&ctx.models, scene)?;
    scene_arms_at(&path, scene)
}

fn parse_arms(names: &[String], what: &str) -> anyhow::Result<Vec<Arm>> {
    names
        .iter()
        .map(|n| n.parse::<Arm>().with_context(|| format!("{what}'s arms")))
        .collect()
}

/// What a plan's template is expanded for: `--arms`, else the `--scene`'s arms, else those of the
/// scene named after the plan's task (`ps:task`). A plain plan needs none.
fn arms_for(
    ctx: &super::Context,
    template: &Template,
    given: &Option<Vec<Arm>>,
    scene: Option<&(String, Vec<String>)>,
) -> anyhow::Result<Vec<Arm>> {
    if let Some(arms) = given {
        let twice = arms
            .iter()
            .enumerate()
            .find(|(i, a)| arms[..*i].contains(a));
        if let Some((_, arm)) = twice {
            anyhow::bail!("--arms names {arm} twice");
        }
        return Ok(arms.clone());
    }
    if let Some((name, arms)) = scene {
        return parse_arms(arms, &format!("scene `{name}`"));
    }
    if !template.is_template() {
        return Ok(Vec::new());
    }
    let Some(task) = template.task() else {
        anyhow::bail!(
            "{}: a template without ps:task has no default scene: give --arms (e.g. --arms PSM1,PSM2)",
            template.file().display()
        );
    };
    let path = ctx.models.join("scenes").join(format!("{task}.toml"));
    let (name, arms) = scene_arms_at(&path, task)
        .with_context(|| format!("the arms of the `{task}` scene, {}", path.display()))?;
    parse_arms(&arms, &format!("scene `{name}`"))
}

/// A plan file expanded and loaded: the expansion and the document, or the plan's errors.
type Loaded = Result<(Expansion, Document), PlanErrors>;

fn load(
    ctx: &super::Context,
    file: &Path,
    given: &Option<Vec<Arm>>,
    scene: Option<&(String, Vec<String>)>,
) -> anyhow::Result<Loaded> {
    // A plan name as `run --plan` takes it (hcsm, coordinated, …), or a file.
    let file = &super::run::plan_file(&ctx.models, &file.to_string_lossy())?;
    let text = std::fs::read_to_string(file)
        .with_context(|| format!("cannot read the plan {}", file.display()))?;
    let template = match Template::parse(&text, file) {
        Ok(t) => t,
        Err(e) => return Ok(Err(e)),
    };
    let arms = arms_for(ctx, &template, given, scene)?;
    Ok(template
        .expand(&arms)
        .and_then(|ex| load_expansion(&template, &ex).map(|doc| (ex, doc))))
}

fn print_errors(errors: &PlanErrors) {
    for e in &errors.0 {
        eprintln!("{e}");
    }
}

fn arm_list(arms: &[Arm]) -> String {
    arms.iter()
        .map(Arm::to_string)
        .collect::<Vec<_>>()
        .join(",")
}

/// The expansion with a note before its `<scxml>` saying where it comes from.
fn generated(file: &Path, expansion: &Expansion) -> String {
    // `--` may not appear inside an XML comment (nor may it end in `-`): `---` needs two rounds.
    let mut template = file.display().to_string();
    while template.contains("--") {
        template = template.replace("--", "- -");
    }
    let note = format!(
        "<!-- Expanded from the template {template} for {} (`parsurg plan generate`): edit the \
         template, not this file. -->\n",
        arm_list(&expansion.arms)
    );
    let (head, tail) = expansion.text.split_at(expansion.root_start);
    format!("{head}{note}{tail}")
}

pub fn run(ctx: &super::Context, cmd: PlanCommand) -> anyhow::Result<ExitCode> {
    match cmd {
        PlanCommand::Schedule {
            task,
            scene,
            seed,
            json: _,
        } => schedule(ctx, &task, scene.as_deref(), seed),
        PlanCommand::Check { files, scene, arms } => {
            let scene = scene.map(|s| scene_arms(ctx, &s)).transpose()?;
            let mut failed = false;
            for file in files {
                let checked = load(ctx, &file, &arms.arms, scene.as_ref())?.and_then(
                    |(ex, doc)| match &scene {
                        Some((name, arms)) => check_arms(&doc, name, arms).map(|()| (ex, doc)),
                        None => Ok((ex, doc)),
                    },
                );
                match checked {
                    Ok((ex, doc)) => {
                        let count =
                            |k: StateKind| doc.states.iter().filter(|s| s.kind == k).count();
                        let expanded = if ex.is_plain() {
                            String::new()
                        } else {
                            format!(" for {}", arm_list(&ex.arms))
                        };
                        outln!(
                            "{}: ok{expanded} ({} states: {} compound, {} parallel, {} final; {} transitions; {} actions)",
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
                        print_errors(&errors);
                    }
                }
            }
            Ok(if failed {
                ExitCode::FAILURE
            } else {
                ExitCode::SUCCESS
            })
        }
        PlanCommand::Export { file, format, arms } => match load(ctx, &file, &arms.arms, None)? {
            Ok((_, doc)) => {
                let text = match format {
                    Format::Dot => export::to_dot(&doc),
                    Format::Mermaid => export::to_mermaid(&doc),
                };
                out!("{text}")?;
                Ok(ExitCode::SUCCESS)
            }
            Err(errors) => {
                print_errors(&errors);
                Ok(ExitCode::FAILURE)
            }
        },
        PlanCommand::Generate { file, arms } => match load(ctx, &file, &arms.arms, None)? {
            Ok((ex, _)) => {
                out!("{}", generated(&file, &ex))?;
                Ok(ExitCode::SUCCESS)
            }
            Err(errors) => {
                print_errors(&errors);
                Ok(ExitCode::FAILURE)
            }
        },
    }
}
