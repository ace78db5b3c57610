//! Which plans an experiment runs: the paper's (and parsurg's readings of them, [`super::PLANS`]) by
//! name, other plans under `models/plans/` by name, and a user's plan files by path (`--plans
//! hcsm,my_plans/try.scxml`). A plan file is loaded and checked (it parses, it is written for one of
//! the suite's subtasks, its name is free) before any trial runs.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::{plan_info, ExperimentError, PlanInfo, Suite, Task, TaskPlans};

/// A plan that is not one of [`super::PLANS`]: its name in the tables (the SCXML `name`, else the file
/// stem), its subtask (`ps:task`) and its file.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlanFile {
    pub name: String,
    pub task: Task,
    pub file: PathBuf,
}

/// A plan of an experiment, as the summary and the report name it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RunPlan {
    pub name: String,
    pub task: Task,
    /// The label of tables and plots: the paper's words for its plans, the name for the others.
    pub label: String,
    /// Whether the other plans are compared against this one.
    pub baseline: bool,
    /// The SCXML file of a plan that is not one of parsurg's (`None`: `models/plans/NAME.scxml`).
    pub file: Option<PathBuf>,
}

impl RunPlan {
    pub fn builtin(p: &PlanInfo) -> Self {
        Self {
            name: p.name.to_owned(),
            task: p.task,
            label: p.label.to_owned(),
            baseline: p.baseline,
            file: None,
        }
    }

    pub fn from_file(p: &PlanFile) -> Self {
        Self {
            name: p.name.clone(),
            task: p.task,
            label: p.name.clone(),
            baseline: false,
            file: Some(p.file.clone()),
        }
    }
}

/// The label a plan name has in tables: the paper's words for its plans, else the name itself.
pub fn plan_label(name: &str) -> String {
    plan_info(name).map_or_else(|| name.to_owned(), |p| p.label.to_owned())
}

/// Whether a `--plans` item names a file rather than a plan.
fn is_path(arg: &str) -> bool {
    let p = Path::new(arg);
    p.extension().is_some() || arg.contains('/') || arg.contains(std::path::MAIN_SEPARATOR)
}

/// A plan name usable in tables and file names (`timeline_NAME.png`).
fn valid_name(name: &str) -> bool {
    !name.is_empty()
        && name
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-')
}

/// Loads and checks the plan file `file` (given on the command line as `arg`) for `suite`.
pub fn load_plan_file(suite: Suite, arg: &str, file: &Path) -> Result<PlanFile, ExperimentError> {
    let doc = crate::exec::load_plan(file).map_err(|e| {
        ExperimentError::config("plan", arg, format!("the plan file does not load: {e}"))
    })?;
    let shown = file.display();
    let Some(task_text) = doc.task.as_deref() else {
        return Err(ExperimentError::config(
            "plan",
            arg,
            format!(
                "`{shown}` does not say its subtask: add ps:task=\"debridement\" or ps:task=\"mts\" to \
                 its <scxml> element"
            ),
        ));
    };
    let task: Task = task_text
        .parse()
        .map_err(|e| ExperimentError::config("plan", arg, format!("`{shown}`: ps:task: {e}")))?;
    if !suite.tasks().contains(&task) {
        return Err(ExperimentError::config(
            "plan",
            arg,
            format!(
                "`{shown}` is a {task} plan (ps:task); `experiment {suite}` runs {} plans",
                suite
                    .tasks()
                    .iter()
                    .map(|t| t.as_str())
                    .collect::<Vec<_>>()
                    .join(" and ")
            ),
        ));
    }
    let name = doc
        .name
        .clone()
        .filter(|n| !n.trim().is_empty())
        .or_else(|| file.file_stem().map(|s| s.to_string_lossy().into_owned()))
        .unwrap_or_default();
    if !valid_name(&name) {
        return Err(ExperimentError::config(
            "plan",
            arg,
            format!(
                "`{shown}`: its name `{name}` (the <scxml> name, else the file stem) names it in tables \
                 and files, so it may hold only letters, digits, `_` and `-`"
            ),
        ));
    }
    Ok(PlanFile {
        name,
        task,
        file: file.to_owned(),
    })
}

/// The same file, as far as the file system can tell.
fn same_file(a: &Path, b: &Path) -> bool {
    match (a.canonicalize(), b.canonicalize()) {
        (Ok(a), Ok(b)) => a == b,
        _ => false,
    }
}

/// What `--plans` asked for: parsurg's plans by name, and plan files (other plans of `plans_dir` by
/// name, or any file by path), in the order given; every name once.
pub fn resolve_plan_args<S: AsRef<str>>(
    suite: Suite,
    plans_dir: Option<&Path>,
    args: &[S],
) -> Result<(Vec<&'static PlanInfo>, Vec<PlanFile>), ExperimentError> {
    let allowed: Vec<&'static PlanInfo> = suite.tasks().iter().flat_map(|t| t.plans()).collect();
    if args.is_empty() {
        return Err(ExperimentError::config(
            "plans",
            "",
            "name at least one plan",
        ));
    }
    let mut builtin: Vec<&'static PlanInfo> = Vec::new();
    let mut files: Vec<PlanFile> = Vec::new();
    for arg in args {
        let arg = arg.as_ref().trim();
        match plan_arg(suite, plans_dir, &allowed, arg)? {
            PlanArg::Builtin(p) => {
                if !builtin.contains(&p) {
                    builtin.push(p);
                }
            }
            PlanArg::File(plan) => add_plan_file(&mut files, plan, arg)?,
        }
    }
    // The paper's order for parsurg's plans.
    builtin.sort_by_key(|p| allowed.iter().position(|a| a == p));
    Ok((builtin, files))
}

/// What one `--plans` argument names: one of parsurg's plans, or a plan file (`F`: its path, then
/// the loaded file).
enum PlanArg<F> {
    Builtin(&'static PlanInfo),
    File(F),
}

/// One argument's plan, its file loaded; a file that is one of parsurg's own (`models/plans/hcsm.scxml`
/// by its path) is that plan, and a copy of one goes by its file stem.
fn plan_arg(
    suite: Suite,
    plans_dir: Option<&Path>,
    allowed: &[&'static PlanInfo],
    arg: &str,
) -> Result<PlanArg<PlanFile>, ExperimentError> {
    let file = match locate(suite, plans_dir, allowed, arg)? {
        PlanArg::Builtin(p) => return Ok(PlanArg::Builtin(p)),
        PlanArg::File(file) => file,
    };
    let mut plan = load_plan_file(suite, arg, &file)?;
    if let Some(p) = plan_info(&plan.name) {
        // `models/plans/hcsm.scxml` given by its path is parsurg's hcsm.
        let own = plans_dir.map(|d| d.join(format!("{}.scxml", p.name)));
        if own.is_some_and(|own| same_file(&file, &own)) {
            return Ok(PlanArg::Builtin(p));
        }
        // A copy of a shipped plan keeps its <scxml name>: the file stem names it instead.
        let stem = file
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default();
        if !valid_name(&stem) || plan_info(&stem).is_some() {
            return Err(ExperimentError::config(
                "plan",
                arg,
                format!(
                    "`{}` is named `{}` (its <scxml name> and file stem), the name of parsurg's \
                     plan; give it another <scxml name>",
                    file.display(),
                    plan.name
                ),
            ));
        }
        plan.name = stem;
    }
    Ok(PlanArg::File(plan))
}

/// Where one argument's plan is: a path as given, one of parsurg's plans (of the suite's subtasks)
/// by name, or another plan of `plans_dir` by name.
fn locate(
    suite: Suite,
    plans_dir: Option<&Path>,
    allowed: &[&'static PlanInfo],
    arg: &str,
) -> Result<PlanArg<PathBuf>, ExperimentError> {
    let allowed_names = || {
        allowed
            .iter()
            .map(|p| p.name)
            .collect::<Vec<_>>()
            .join(", ")
    };
    if is_path(arg) {
        return Ok(PlanArg::File(PathBuf::from(arg)));
    }
    if let Some(p) = plan_info(arg) {
        if !allowed.contains(&p) {
            return Err(ExperimentError::config(
                "plan",
                arg,
                format!(
                    "a {} plan; `experiment {suite}` runs {}",
                    p.task,
                    allowed_names()
                ),
            ));
        }
        return Ok(PlanArg::Builtin(p));
    }
    match plans_dir.map(|d| d.join(format!("{arg}.scxml"))) {
        Some(file) if file.is_file() => Ok(PlanArg::File(file)),
        _ => Err(ExperimentError::config(
            "plan",
            arg,
            format!(
                "no such plan; `experiment {suite}` runs {}{}, or a plan file given by its \
                 path (e.g. my_plans/try.scxml)",
                allowed_names(),
                plans_dir.map_or_else(String::new, |d| format!(
                    ", the other plans in `{}`",
                    d.display()
                ))
            ),
        )),
    }
}

/// Adds `plan` to `files` once; another file of the same name is an error.
fn add_plan_file(
    files: &mut Vec<PlanFile>,
    plan: PlanFile,
    arg: &str,
) -> Result<(), ExperimentError> {
    if let Some(other) = files.iter().find(|f| f.name == plan.name) {
        if same_file(&other.file, &plan.file) {
            return Ok(());
        }
        return Err(ExperimentError::config(
            "plan",
            arg,
            format!(
                "`{}` and `{}` are both named `{}`; give one another <scxml name>",
                other.file.display(),
                plan.file.display(),
                plan.name
            ),
        ));
    }
    files.push(plan);
    Ok(())
}

/// The plan files in `plans_dir` that are not parsurg's own plans and are written for one of the
/// suite's subtasks, sorted by name: the plans an experiment runs besides the paper's when `--plans`
/// does not say. A file there that does not load is an error naming it.
pub fn other_plans_in(suite: Suite, plans_dir: &Path) -> Result<Vec<PlanFile>, ExperimentError> {
    let Ok(entries) = std::fs::read_dir(plans_dir) else {
        return Ok(Vec::new());
    };
    let mut paths: Vec<PathBuf> = entries
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "scxml"))
        .filter(|p| {
            p.file_stem()
                .is_some_and(|s| plan_info(&s.to_string_lossy()).is_none())
        })
        .collect();
    paths.sort();
    let mut out = Vec::new();
    for path in paths {
        let doc = crate::exec::load_plan(&path).map_err(|e| {
            ExperimentError::config(
                "plan",
                path.display(),
                format!("a plan in the models folder does not load: {e}"),
            )
        })?;
        let Some(task) = doc.task.as_deref().and_then(|t| t.parse::<Task>().ok()) else {
            continue;
        };
        if !suite.tasks().contains(&task) {
            continue;
        }
        let arg = path.display().to_string();
        let plan = load_plan_file(suite, &arg, &path)?;
        if plan_info(&plan.name).is_some() || out.iter().any(|p: &PlanFile| p.name == plan.name) {
            return Err(ExperimentError::config(
                "plan",
                arg,
                format!("its name `{}` is taken by another plan", plan.name),
            ));
        }
        out.push(plan);
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    const PLAN: &str = r#"<scxml xmlns="http://www.w3.org/2005/07/scxml" xmlns:ps="https://parsurg.dev/scxml"
        version="1.0" datamodel="null" NAME ps:task="TASK" initial="a">
      <state id="a"><transition target="done"/></state>
      <final id="done"/>
    </scxml>"#;

    fn write(dir: &Path, file: &str, name: Option<&str>, task: &str) -> PathBuf {
        let text = PLAN
            .replace(
                "NAME",
                &name.map_or(String::new(), |n| format!("name=\"{n}\"")),
            )
            .replace("TASK", task);
        let path = dir.join(file);
        std::fs::write(&path, text).unwrap();
        path
    }

    #[test]
    fn names_and_files_resolve_in_the_papers_order_then_as_given() {
        let dir = tempfile::tempdir().unwrap();
        let mine = write(dir.path(), "try.scxml", Some("my_try"), "debridement");
        let stem = write(dir.path(), "stemmed.scxml", None, "debridement");
        let args = [
            "hcsm".to_owned(),
            mine.display().to_string(),
            "case1_one_arm".to_owned(),
            stem.display().to_string(),
        ];
        let (builtin, files) =
            resolve_plan_args(Suite::Debridement, Some(dir.path()), &args).unwrap();
        assert_eq!(
            builtin.iter().map(|p| p.name).collect::<Vec<_>>(),
            ["case1_one_arm", "hcsm"]
        );
        let names: Vec<&str> = files.iter().map(|f| f.name.as_str()).collect();
        assert_eq!(names, ["my_try", "stemmed"]);
        assert_eq!(files[0].task, Task::Debridement);
    }

    #[test]
    fn bad_plan_files_are_refused_naming_them() {
        let dir = tempfile::tempdir().unwrap();
        let mts = write(dir.path(), "mts_plan.scxml", Some("stitch"), "mts");
        std::fs::create_dir(dir.path().join("mine")).unwrap();
        let taken = write(
            &dir.path().join("mine"),
            "hcsm.scxml",
            Some("hcsm"),
            "debridement",
        );
        let spaced = write(dir.path(), "spaced.scxml", Some("my plan"), "debridement");
        let missing = dir.path().join("nope.scxml");
        for (arg, needle) in [
            (mts.display().to_string(), "is a mts plan"),
            (taken.display().to_string(), "the name of parsurg's plan"),
            (spaced.display().to_string(), "only letters"),
            (missing.display().to_string(), "cannot read the plan"),
            ("nosuch".to_owned(), "no such plan"),
            ("parallel".to_owned(), "a mts plan"),
        ] {
            let err = resolve_plan_args(Suite::Debridement, Some(dir.path()), &[arg.as_str()])
                .unwrap_err()
                .to_string();
            assert!(err.contains(&arg) && err.contains(needle), "{arg}: {err}");
        }
    }

    #[test]
    fn a_copy_of_a_shipped_plan_is_named_by_its_file_stem() {
        let dir = tempfile::tempdir().unwrap();
        let copy = write(dir.path(), "my_hcsm.scxml", Some("hcsm"), "debridement");
        let args = ["hcsm".to_owned(), copy.display().to_string()];
        let (builtin, files) =
            resolve_plan_args(Suite::Debridement, Some(dir.path()), &args).unwrap();
        assert_eq!(builtin.len(), 1);
        assert_eq!(files[0].name, "my_hcsm");
    }

    #[test]
    fn other_plans_of_the_suite_are_found_in_the_folder() {
        let dir = tempfile::tempdir().unwrap();
        write(dir.path(), "zeta.scxml", Some("zeta"), "debridement");
        write(dir.path(), "stitch.scxml", Some("stitch"), "mts");
        write(dir.path(), "hcsm.scxml", Some("hcsm"), "debridement");
        let found = other_plans_in(Suite::Debridement, dir.path()).unwrap();
        assert_eq!(
            found.iter().map(|p| p.name.as_str()).collect::<Vec<_>>(),
            ["zeta"]
        );
        assert_eq!(other_plans_in(Suite::Paper, dir.path()).unwrap().len(), 2);
    }
}
