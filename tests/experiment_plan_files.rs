//! `--plans` takes plan files as well as names: a user's plan runs on the same paired layouts under
//! its SCXML name; a missing file or a plan written for the other subtask is refused, naming it,
//! before any trial runs.

use std::path::{Path, PathBuf};

use parsurg::experiment::trials::read_csv;

use crate::support::parsurg_output as parsurg;

fn repo_plan(name: &str) -> String {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("models/plans")
        .join(format!("{name}.scxml"));
    std::fs::read_to_string(path).unwrap()
}

/// `name`'s plan from the repository, renamed `new_name`, written to `dir/my_plans/FILE`.
fn renamed_copy(dir: &Path, name: &str, new_name: &str, file: &str) -> PathBuf {
    let text = repo_plan(name).replacen(
        &format!("name=\"{name}\""),
        &format!("name=\"{new_name}\""),
        1,
    );
    assert!(text.contains(&format!("name=\"{new_name}\"")));
    let folder = dir.join("my_plans");
    std::fs::create_dir_all(&folder).unwrap();
    let path = folder.join(file);
    std::fs::write(&path, text).unwrap();
    path
}

#[test]
fn a_plan_file_runs_on_the_same_layouts_under_its_name() {
    let root = tempfile::tempdir().unwrap();
    let mine = renamed_copy(root.path(), "case1_one_arm", "my_try", "try.scxml");
    let out = root.path().join("results");
    let plans = format!("case1_one_arm,{}", mine.display());
    let o = parsurg(&[
        "experiment",
        "debridement",
        "--plans",
        &plans,
        "--trials",
        "1",
        "--consequences",
        "off",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let rows = read_csv(&out.join("trials.csv")).unwrap();
    let names: Vec<&str> = rows.iter().map(|r| r.plan.as_str()).collect();
    assert_eq!(names, ["case1_one_arm", "my_try"]);
    // The same plan on the same layout: the same trial.
    assert_eq!(rows[0].seed, rows[1].seed);
    assert!(rows[1].success, "{:?}", rows[1]);
    assert_eq!(rows[0].completion_time_s, rows[1].completion_time_s);

    let report = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(report.contains("| my_try |"), "{report}");
    assert!(
        report.contains("Not plans of the paper (no figures to set beside): my_try."),
        "{report}"
    );
    assert!(out.join("timeline_my_try.png").is_file());
    let manifest = std::fs::read_to_string(out.join("experiment.json")).unwrap();
    assert!(manifest.contains("try.scxml"), "{manifest}");
}

#[test]
fn a_wrong_task_or_missing_plan_file_is_refused_naming_it_before_any_trial() {
    let root = tempfile::tempdir().unwrap();
    let mts = renamed_copy(root.path(), "parallel", "stitching", "stitch.scxml");
    let missing = root.path().join("my_plans/nowhere.scxml");
    for (plan, needle) in [
        (mts.display().to_string(), "is a mts plan"),
        (missing.display().to_string(), "cannot read the plan"),
        ("hcsm,no_such_plan".to_owned(), "no such plan"),
    ] {
        let out = root.path().join("results");
        let o = parsurg(&[
            "experiment",
            "debridement",
            "--plans",
            &plan,
            "--trials",
            "1",
            "--out",
            out.to_str().unwrap(),
        ]);
        let stderr = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success(), "{plan}: accepted");
        let named = plan.rsplit(',').next().unwrap();
        assert!(
            stderr.contains(named) && stderr.contains(needle),
            "{plan}: {stderr}"
        );
        assert!(!out.exists(), "{plan}: nothing written before the check");
    }
}
