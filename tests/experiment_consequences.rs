//! Collisions with consequences: `experiment debridement|paper` also runs every debridement plan with
//! `stop:1` on the same layouts, and the report compares the two runs in one table, one row per plan.

use std::path::Path;

use parsurg::experiment::trials::read_csv;
use parsurg::experiment::{
    run_experiment, CollisionResponse, ExperimentConfig, ProgressMode, Suite, Task,
};

use crate::experiment_e2e::SeededTestDouble;

fn config(suite: Suite, trials: u32) -> ExperimentConfig {
    let mut c = ExperimentConfig::new(suite, trials, 7).unwrap();
    c.jobs = 2;
    c.progress = ProgressMode::Quiet;
    c
}

/// The lines of `report`'s section that starts with `heading`, up to the next heading.
fn section<'a>(report: &'a str, heading: &str) -> Vec<&'a str> {
    let start = report
        .find(heading)
        .unwrap_or_else(|| panic!("no `{heading}` in the report:\n{report}"));
    report[start..]
        .lines()
        .skip(1)
        .take_while(|l| !l.starts_with('#'))
        .collect()
}

#[test]
fn the_stop_table_has_a_row_per_plan_differing_where_collisions_occurred() {
    let dir = tempfile::tempdir().unwrap();
    let outcome = run_experiment(&SeededTestDouble, &config(Suite::Paper, 4), dir.path()).unwrap();
    let summary = outcome.summary.unwrap();
    let deb = summary.task(Task::Debridement).unwrap();
    let with = deb
        .with_consequences
        .as_ref()
        .expect("a run with consequences");
    assert_eq!(
        with.collision_response,
        CollisionResponse::Stop { pause_secs: 1.0 }
    );
    let names = |plans: &[parsurg::experiment::summary::PlanSummary]| {
        plans.iter().map(|p| p.plan.clone()).collect::<Vec<_>>()
    };
    assert_eq!(names(&with.plans), names(&deb.plans));
    let (mut collided, mut clean) = (0, 0);
    for p in &with.plans {
        let free = deb.plan(&p.plan).unwrap();
        let (t_free, t_stop) = (
            free.completion_time_s.mean.unwrap(),
            p.completion_time_s.mean.unwrap(),
        );
        assert_eq!(p.collisions.mean, free.collisions.mean, "{}", p.plan);
        if free.collisions.mean.unwrap() > 0.0 {
            collided += 1;
            assert!(t_stop > t_free, "{}: {t_stop} vs {t_free}", p.plan);
        } else {
            clean += 1;
            assert_eq!(t_stop, t_free, "{}", p.plan);
        }
        let cmp = with.against_free.iter().find(|c| c.plan == p.plan).unwrap();
        assert_eq!(cmp.completion_time_s.pairs, free.successes.min(p.successes));
    }
    assert!(collided > 0 && clean > 0, "{collided} {clean}");
    assert!(
        summary.task(Task::Mts).unwrap().with_consequences.is_none(),
        "MTS has no run with consequences"
    );

    let report = std::fs::read_to_string(dir.path().join("report.md")).unwrap();
    let rows: Vec<&str> = section(&report, "### Collisions with consequences (`stop:1`")
        .into_iter()
        .filter(|l| l.starts_with("| "))
        .collect();
    // Header and one row per plan.
    assert_eq!(rows.len(), 1 + deb.plans.len(), "{rows:#?}");
    for p in &deb.plans {
        assert!(
            rows.iter()
                .any(|r| r.starts_with(&format!("| {} |", p.label))),
            "no row for {}: {rows:#?}",
            p.label
        );
    }
    let trade = section(&report, "### The HCSM's two readings").join("\n");
    assert!(
        trade.contains("`hcsm_clear`") && trade.contains("stop:1"),
        "{trade}"
    );
}

#[test]
fn without_consequences_no_extra_trial_runs() {
    let dir = tempfile::tempdir().unwrap();
    let mut c = config(Suite::Debridement, 2);
    c.consequences = None;
    run_experiment(&SeededTestDouble, &c, dir.path()).unwrap();
    let rows = read_csv(&dir.path().join("trials.csv")).unwrap();
    // The suite's debridement plans, each on the 2 layouts, once (no stop:1 runs).
    assert_eq!(rows.len(), c.plans.len() * 2);
    assert!(c.plans.len() >= 5, "{:?}", c.plans);
    assert!(rows
        .iter()
        .all(|r| r.collision_response == CollisionResponse::None));
    let report = std::fs::read_to_string(dir.path().join("report.md")).unwrap();
    assert!(!report.contains("Collisions with consequences"));
}

use crate::support::parsurg_output as parsurg;

fn is_png(path: &Path) -> bool {
    std::fs::read(path).is_ok_and(|b| b.starts_with(b"\x89PNG\r\n\x1a\n"))
}

/// One real trial of Case III (uncoordinated arms collide), free and with `stop:1`, on the same
/// layout; its timeline drawn beside the report.
#[test]
fn real_case_three_trial_pays_for_its_collisions_and_has_a_timeline() {
    let root = tempfile::tempdir().unwrap();
    let out = root.path().join("results");
    let o = parsurg(&[
        "experiment",
        "debridement",
        "--plans",
        "case3_parallel",
        "--trials",
        "1",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let rows = read_csv(&out.join("trials.csv")).unwrap();
    assert_eq!(rows.len(), 2, "{rows:?}");
    let (free, stop) = (&rows[0], &rows[1]);
    assert_eq!(free.collision_response, CollisionResponse::None);
    assert_eq!(
        stop.collision_response,
        CollisionResponse::Stop { pause_secs: 1.0 }
    );
    assert_eq!(free.seed, stop.seed, "paired: the same layout");
    assert!(
        free.collisions > 0,
        "Case III's arms collide on this layout: {free:?}"
    );
    assert_ne!(
        free.completion_time_s, stop.completion_time_s,
        "collisions halted the arms: {free:?} {stop:?}"
    );
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(
        stdout.contains("With consequences for collisions (`stop:1`)"),
        "{stdout}"
    );

    let png = out.join("timeline_case3_parallel.png");
    assert!(is_png(&png), "{} is a PNG", png.display());
    let report = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(
        report.contains("](timeline_case3_parallel.png)"),
        "the report shows the timeline"
    );
    let lanes = section(&report, "### case3_parallel (trial 0");
    assert!(
        lanes.iter().any(|l| l.starts_with("| PSM1 |"))
            && lanes.iter().any(|l| l.starts_with("| PSM2 |")),
        "{lanes:#?}"
    );
    assert!(
        !std::fs::read_dir(&out).unwrap().any(|e| e
            .unwrap()
            .file_name()
            .to_string_lossy()
            .ends_with(".lcmlog")),
        "the timeline's log is not left behind"
    );
}
