//! A 2-trial `paper` experiment end to end through the real runner, writers, report, plots and merge,
//! driven by a TEST DOUBLE runner that derives made-up results from the trial seed. It tests the
//! machinery (files, determinism across --jobs, shard merging, the CLI), not the science.

use std::path::{Path, PathBuf};

use parsurg::experiment::trials::read_csv;
use parsurg::experiment::{
    merge_results, run_experiment, CollisionResponse, ExperimentConfig, ProgressMode, Shard, Suite,
    Summary, Task, TrialRecord, TrialResult, TrialRunner, TrialSpec, TRIALS_JSONL,
};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// TEST DOUBLE: invents a result from the seed (shared by all plans of a trial, so pairs correlate)
/// and the plan name; with `stop:S` each collision adds S seconds. Not a simulation; the numbers mean
/// nothing.
pub struct SeededTestDouble;

impl TrialRunner for SeededTestDouble {
    fn run(&self, spec: &TrialSpec) -> TrialResult {
        let mut layout = ChaCha8Rng::seed_from_u64(spec.seed);
        let difficulty: f64 = layout.gen_range(0.0..1.0);
        let plan_salt = spec
            .plan
            .bytes()
            .fold(0_u64, |h, b| h.wrapping_mul(31).wrapping_add(u64::from(b)));
        let mut noise = ChaCha8Rng::seed_from_u64(spec.seed ^ plan_salt);
        let (base_s, collision_rate, arms) = match spec.plan.as_str() {
            "case1_one_arm" => (20.0, 0.0, 1),
            "case2_sequential" => (21.0, 0.0, 1),
            "case3_parallel" => (10.0, 3.0, 2),
            "hcsm" => (11.0, 0.4, 2),
            "caseA_single" => (107.0, 0.0, 1),
            "caseB_two_arm" => (119.0, 0.0, 1),
            _ => (63.0, 0.0, 2),
        };
        // Vary the time each trial takes so that threads finish out of order.
        std::thread::sleep(std::time::Duration::from_millis(noise.gen_range(0..4)));
        let mut completion_time_s = base_s * (1.0 + 0.2 * difficulty) + noise.gen_range(0.0..1.0);
        let collisions =
            (collision_rate * (0.5 + difficulty) + noise.gen_range(0.0..1.0)).floor() as u32;
        if let CollisionResponse::Stop { pause_secs } = spec.collision_response {
            completion_time_s += pause_secs * f64::from(collisions);
        }
        let (pieces, throws) = match spec.task {
            Task::Debridement => (6, 0),
            Task::Mts => (0, 6),
        };
        // One made-up failure, to run the failure path.
        let failed = spec.plan == "case3_parallel" && spec.trial == 1;
        TrialResult {
            task: spec.task,
            plan: spec.plan.clone(),
            seed: spec.seed,
            success: !failed,
            completion_time_s,
            collisions,
            pieces_in_bowl: if failed { pieces - 1 } else { pieces },
            pieces_total: pieces,
            throws_completed: throws,
            throws_total: throws,
            max_concurrent_moving_arms: arms,
            failure: failed.then(|| "test double: piece dropped outside the bowl".to_owned()),
            wall_time_s: None,
            sim_time_s: completion_time_s + 0.5,
            predicted_completion_time_s: None,
            lower_bound_s: None,
            schedule: None,
        }
    }
}

fn config(jobs: usize, shard: Option<Shard>) -> ExperimentConfig {
    let mut c = ExperimentConfig::new(Suite::Paper, 2, 42).unwrap();
    c.jobs = jobs;
    c.shard = shard;
    c.progress = ProgressMode::Quiet;
    c
}

const FIGURES: [&str; 3] = [
    "fig7_debridement_completion_time",
    "fig8_debridement_collisions",
    "fig9_mts_completion_time",
];

/// Files that must be byte-identical between runs of the same experiment (no wall time in them).
fn deterministic_files() -> Vec<String> {
    let mut names: Vec<String> = ["experiment.json", "summary.json", "report.md"]
        .map(String::from)
        .to_vec();
    for f in FIGURES {
        names.push(format!("{f}.png"));
        names.push(format!("{f}.svg"));
    }
    names
}

/// `trials.csv` without its wall_time_s column, and `trials.jsonl` records without their wall time.
fn without_wall_times(dir: &Path) -> (Vec<String>, Vec<TrialRecord>) {
    let csv = std::fs::read_to_string(dir.join("trials.csv")).unwrap();
    let wall = csv
        .lines()
        .next()
        .unwrap()
        .split(',')
        .position(|c| c == "wall_time_s")
        .expect("a wall_time_s column");
    // No test double's failure reason holds a comma.
    let rows = csv
        .lines()
        .map(|l| {
            let mut cells: Vec<&str> = l.split(',').collect();
            cells.remove(wall);
            cells.join(",")
        })
        .collect();
    let mut records = parsurg::experiment::trials::read_jsonl(&dir.join(TRIALS_JSONL)).unwrap();
    for r in &mut records {
        r.result.wall_time_s = None;
    }
    (rows, records)
}

fn assert_same_results(a: &Path, b: &Path) {
    for name in deterministic_files() {
        let (x, y) = (
            std::fs::read(a.join(&name)).unwrap(),
            std::fs::read(b.join(&name)).unwrap(),
        );
        if x != y {
            // Name the first differing line of a text file, to make a failure readable.
            let line = String::from_utf8_lossy(&x)
                .lines()
                .zip(String::from_utf8_lossy(&y).lines())
                .find(|(l, r)| l != r)
                .map(|(l, r)| format!("\n  {l}\n  {r}"))
                .unwrap_or_default();
            panic!(
                "{name} differs between {} and {}{line}",
                a.display(),
                b.display()
            );
        }
    }
    assert_eq!(without_wall_times(a), without_wall_times(b));
}

fn png_size(path: &Path) -> (u32, u32) {
    let bytes = std::fs::read(path).unwrap();
    assert_eq!(
        &bytes[..8],
        b"\x89PNG\r\n\x1a\n",
        "{} is a PNG",
        path.display()
    );
    let be = |i: usize| u32::from_be_bytes(bytes[i..i + 4].try_into().unwrap());
    (be(16), be(20))
}

#[test]
fn two_trial_paper_experiment_writes_well_formed_files() {
    let dir = tempfile::tempdir().unwrap();
    let outcome = run_experiment(&SeededTestDouble, &config(2, None), dir.path()).unwrap();
    // Eight plans, and the five debridement plans again with `stop:1`.
    assert_eq!(outcome.records.len(), (8 + 5) * 2);

    let rows = read_csv(&dir.path().join("trials.csv")).unwrap();
    assert_eq!(rows.len(), 26);
    assert!(rows.iter().all(|r| r.wall_time_s > 0.0));
    // Paired: both trials of every plan of a subtask share their seeds.
    for task in [Task::Debridement, Task::Mts] {
        for trial in 0..2 {
            let seeds: Vec<u64> = rows
                .iter()
                .filter(|r| r.task == task && r.trial == trial)
                .map(|r| r.seed)
                .collect();
            assert!(
                seeds.windows(2).all(|w| w[0] == w[1]),
                "{task} trial {trial}: {seeds:?}"
            );
        }
    }
    let failed: Vec<_> = rows
        .iter()
        .filter(|r| !r.success && r.collision_response == CollisionResponse::None)
        .collect();
    assert_eq!(failed.len(), 1);
    assert_eq!(
        failed[0].failure_reason,
        "test double: piece dropped outside the bowl"
    );

    let summary: Summary =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("summary.json")).unwrap())
            .unwrap();
    assert_eq!(summary.tasks.len(), 2);
    let deb = summary.task(Task::Debridement).unwrap();
    assert_eq!(deb.plans.len(), 5);
    assert_eq!(deb.plan("case3_parallel").unwrap().successes, 1);
    // II, III, both HCSMs against I; III, both HCSMs against II; both HCSMs against III, and hcsm
    // against hcsm_clear; B, parallel against A; parallel against B.
    assert_eq!(deb.comparisons.len(), 10);
    assert_eq!(summary.task(Task::Mts).unwrap().comparisons.len(), 3);
    let hcsm_vs_1 = deb.comparison("hcsm", "case1_one_arm").unwrap();
    assert_eq!(hcsm_vs_1.completion_time_s.pairs, 2);
    assert!(hcsm_vs_1.completion_time_s.percent_change.unwrap() < 0.0);

    let report = std::fs::read_to_string(dir.path().join("report.md")).unwrap();
    for needle in [
        "## Debridement",
        "## Multi-throw suturing",
        "HCSM (proposed)",
        "Against the baselines",
        "The paper's figures beside ours",
        "## Fidelity to the paper",
        "judged statements agree",
        "t(0.975, n−1)",
        "exact p-value",
        "fig7_debridement_completion_time.png",
    ] {
        assert!(report.contains(needle), "report.md lacks `{needle}`");
    }
    for f in FIGURES {
        assert_eq!(png_size(&dir.path().join(format!("{f}.png"))), (1100, 640));
        let svg = std::fs::read_to_string(dir.path().join(format!("{f}.svg"))).unwrap();
        assert!(
            svg.starts_with("<svg") && svg.trim_end().ends_with("</svg>"),
            "{f}.svg"
        );
        assert!(
            svg.contains("Execution model"),
            "{f}.svg has its axis label"
        );
    }
    let timing: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("timing.json")).unwrap())
            .unwrap();
    assert_eq!(timing["trials"], 26);
}

#[test]
fn results_do_not_depend_on_jobs() {
    let (one, two) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
    run_experiment(&SeededTestDouble, &config(1, None), one.path()).unwrap();
    run_experiment(&SeededTestDouble, &config(2, None), two.path()).unwrap();
    assert_same_results(one.path(), two.path());
}

#[test]
fn merged_shards_equal_an_unsharded_run() {
    let root = tempfile::tempdir().unwrap();
    let whole = root.path().join("whole");
    run_experiment(&SeededTestDouble, &config(2, None), &whole).unwrap();
    let shards: Vec<PathBuf> = (1..=3)
        .map(|i| {
            let dir = root.path().join(format!("shard{i}"));
            let outcome = run_experiment(
                &SeededTestDouble,
                &config(1, Some(Shard { index: i, count: 3 })),
                &dir,
            )
            .unwrap();
            assert!(outcome.summary.is_none());
            assert!(
                !dir.join("report.md").exists(),
                "a shard folder has no partial report"
            );
            dir
        })
        .collect();
    let merged = root.path().join("merged");
    let outcome = merge_results(&shards, &merged).unwrap();
    assert_eq!(outcome.timing.parts, 3);
    assert_same_results(&whole, &merged);

    let err = merge_results(&shards[..2], &root.path().join("partial"))
        .unwrap_err()
        .to_string();
    assert!(err.contains("missing"), "{err}");
    let twice = [
        shards[0].clone(),
        shards[0].clone(),
        shards[1].clone(),
        shards[2].clone(),
    ];
    let err = merge_results(&twice, &root.path().join("dup"))
        .unwrap_err()
        .to_string();
    assert!(err.contains("in both"), "{err}");
    let other = root.path().join("other-seed");
    let mut c = config(1, Some(Shard { index: 1, count: 3 }));
    c.seed = 43;
    run_experiment(&SeededTestDouble, &c, &other).unwrap();
    let err = merge_results(&[shards[0].clone(), other], &root.path().join("mixed"))
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("different experiments") && err.contains("seed"),
        "{err}"
    );
}

/// A runner that answers with another trial's seed breaks the contract: the experiment stops.
struct WrongSeed;

impl TrialRunner for WrongSeed {
    fn run(&self, spec: &TrialSpec) -> TrialResult {
        let mut r = TrialResult::failed(spec, "n/a");
        r.seed = spec.seed.wrapping_add(1);
        r
    }
}

#[test]
fn a_runner_answering_the_wrong_trial_is_an_error() {
    let dir = tempfile::tempdir().unwrap();
    let err = run_experiment(&WrongSeed, &config(1, None), dir.path())
        .unwrap_err()
        .to_string();
    assert!(err.contains("trial runner answered"), "{err}");
}

use crate::support::parsurg_output as parsurg;

#[test]
fn cli_runs_real_trials_and_merges_real_folders() {
    let root = tempfile::tempdir().unwrap();
    let out = root.path().join("results");
    // Two real in-process trials (sim, OpenCV perception, executive) of one plan.
    let o = parsurg(&[
        "experiment",
        "debridement",
        "--plans",
        "case1_one_arm",
        "--trials",
        "2",
        "--out",
        out.to_str().unwrap(),
    ]);
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{stderr}");
    let csv = std::fs::read_to_string(out.join("trials.csv")).unwrap();
    assert_eq!(
        csv.lines().count(),
        5,
        "a header and two trials, free and with `stop:1`: {csv}"
    );
    for response in ["none", "stop:1"] {
        let n = csv
            .lines()
            .filter(|l| l.ends_with(&format!(",{response}")))
            .count();
        assert_eq!(n, 2, "two trials with {response}: {csv}");
    }
    assert!(
        csv.lines()
            .skip(1)
            .all(|l| l.starts_with("debridement,case1_one_arm,")),
        "{csv}"
    );
    for file in ["summary.json", "report.md"] {
        assert!(out.join(file).is_file(), "{file} missing");
    }

    for (args, needle) in [
        (
            &["experiment", "mts", "--plans", "hcsm"][..],
            "a debridement plan",
        ),
        (&["experiment", "paper", "--shard", "0/2"][..], "1 ≤ i ≤ n"),
        (
            &["experiment", "paper", "--collision-response", "stop:-1"][..],
            "not negative",
        ),
        (
            &["experiment", "paper", "--trials", "0"][..],
            "at least one trial",
        ),
    ] {
        let o = parsurg(args);
        let stderr = String::from_utf8_lossy(&o.stderr);
        assert!(
            !o.status.success() && stderr.contains(needle),
            "{args:?}: {stderr}"
        );
    }

    let shards: Vec<PathBuf> = (1..=2)
        .map(|i| {
            let dir = root.path().join(format!("s{i}"));
            run_experiment(
                &SeededTestDouble,
                &config(1, Some(Shard { index: i, count: 2 })),
                &dir,
            )
            .unwrap();
            dir
        })
        .collect();
    let merged = root.path().join("merged");
    let o = parsurg(&[
        "report",
        "merge",
        shards[0].to_str().unwrap(),
        shards[1].to_str().unwrap(),
        "--out",
        merged.to_str().unwrap(),
    ]);
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(
        stdout.contains("HCSM (proposed)") && stdout.contains("real-time factor"),
        "{stdout}"
    );
    assert!(merged.join("report.md").exists());
}

/// Every file report.md names (a word ending in a file extension) is one the run wrote or one in the
/// repository: a user who has only the results and the clone can follow each reference.
#[test]
fn report_cites_only_files_in_the_results_or_the_repository() {
    let dir = tempfile::tempdir().unwrap();
    run_experiment(&SeededTestDouble, &config(1, None), dir.path()).unwrap();
    let report = std::fs::read_to_string(dir.path().join("report.md")).unwrap();
    let repo = Path::new(env!("CARGO_MANIFEST_DIR"));
    const EXTENSIONS: [&str; 10] = [
        ".md", ".png", ".svg", ".csv", ".json", ".jsonl", ".toml", ".scxml", ".rs", ".lcm",
    ];
    let mut cited = Vec::new();
    for word in report.split(|c: char| !(c.is_ascii_alphanumeric() || "_./-".contains(c))) {
        let word = word.trim_end_matches('.');
        if EXTENSIONS
            .iter()
            .any(|e| word.ends_with(e) && word.len() > e.len())
        {
            cited.push(word.to_owned());
        }
    }
    assert!(
        cited.iter().any(|w| w.ends_with(".png")),
        "the report names its figures: {cited:?}"
    );
    let missing: Vec<_> = cited
        .iter()
        .filter(|w| !dir.path().join(w).exists() && !repo.join(w).exists())
        .collect();
    assert!(
        missing.is_empty(),
        "report.md names files neither in the results nor in the repository: {missing:?}"
    );
}
