//! `experiment --resume`: a run stopped after its first trial (SIGKILL) and resumed writes the
//! trials.csv rows (wall times aside), summary.json and report.md of an uninterrupted run; a folder of
//! another experiment, or none, is refused naming what differs.

use std::path::Path;
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

const ARGS: [&str; 8] = [
    "experiment",
    "debridement",
    "--plans",
    "hcsm,case3_parallel",
    "--trials",
    "2",
    "--jobs",
    "1",
];

fn experiment(out: &Path, extra: &[&str]) -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_parsurg"));
    c.args(ARGS).arg("--out").arg(out).args(extra);
    c
}

fn run(out: &Path, extra: &[&str]) -> Output {
    experiment(out, extra).output().unwrap()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// trials.csv's rows without the wall time (the column `wall_time_s`).
fn rows(dir: &Path) -> Vec<String> {
    let mut csv = csv::ReaderBuilder::new()
        .has_headers(false)
        .from_path(dir.join("trials.csv"))
        .unwrap();
    let records: Vec<csv::StringRecord> = csv.records().map(Result::unwrap).collect();
    let wall = records[0].iter().position(|c| c == "wall_time_s").unwrap();
    records
        .iter()
        .map(|r| {
            let mut cells: Vec<&str> = r.iter().collect();
            cells.remove(wall);
            cells.join("\u{1f}")
        })
        .collect()
}

fn read(dir: &Path, name: &str) -> String {
    std::fs::read_to_string(dir.join(name)).unwrap()
}

#[test]
fn a_stopped_run_resumed_writes_the_uninterrupted_runs_results() {
    let dir = tempfile::tempdir().unwrap();
    let (whole, stopped) = (dir.path().join("whole"), dir.path().join("stopped"));
    let o = run(&whole, &[]);
    assert!(o.status.success(), "{}", stderr(&o));
    // 2 plans on 2 layouts, free and again with the report's stop:1 consequences.
    assert_eq!(rows(&whole).len(), 1 + 2 * 2 * 2);

    // Stop a run as soon as its first trial is in trials.csv.
    let mut child = experiment(&stopped, &[])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let deadline = Instant::now() + Duration::from_secs(300);
    loop {
        let done = std::fs::read_to_string(stopped.join("trials.csv"))
            .map(|t| t.lines().count().saturating_sub(1))
            .unwrap_or(0);
        if done >= 1 {
            break;
        }
        assert!(child.try_wait().unwrap().is_none(), "the run ended early");
        assert!(Instant::now() < deadline, "no trial after 300 s");
        std::thread::sleep(Duration::from_millis(20));
    }
    child.kill().unwrap();
    child.wait().unwrap();
    let left = rows(&stopped).len() - 1;
    assert!((1..8).contains(&left), "{left} trials left");
    assert!(stopped.join("experiment.json").is_file());
    assert!(
        !stopped.join("report.md").exists(),
        "stopped before the report"
    );

    // Without --resume the folder is refused; with it, the rest runs.
    let o = run(&stopped, &[]);
    assert!(
        !o.status.success() && stderr(&o).contains("--force"),
        "{}",
        stderr(&o)
    );
    let o = run(&stopped, &["--resume"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        stderr(&o).contains(&format!("{left} of 8 trials already done")),
        "{}",
        stderr(&o)
    );
    assert_eq!(rows(&stopped), rows(&whole), "trials.csv, wall times aside");
    for name in [
        "report.md",
        "summary.json",
        "experiment.json",
        "trials.jsonl",
    ] {
        if name == "trials.jsonl" {
            // Every field but the wall times.
            let strip = |t: String| -> Vec<serde_json::Value> {
                t.lines()
                    .map(|l| {
                        let mut v: serde_json::Value = serde_json::from_str(l).unwrap();
                        v["result"].as_object_mut().unwrap().remove("wall_time_s");
                        v
                    })
                    .collect()
            };
            assert_eq!(strip(read(&stopped, name)), strip(read(&whole, name)));
        } else {
            assert_eq!(read(&stopped, name), read(&whole, name), "{name}");
        }
    }

    // Resuming a finished run runs nothing and writes the same report.
    let o = run(&stopped, &["--resume"]);
    assert!(
        stderr(&o).contains("8 of 8 trials already done"),
        "{}",
        stderr(&o)
    );
    assert_eq!(read(&stopped, "report.md"), read(&whole, "report.md"));
}

#[test]
fn a_resume_into_another_experiments_folder_names_what_differs() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("results");
    std::fs::create_dir(&out).unwrap();
    let o = run(&out, &["--resume"]);
    assert!(
        !o.status.success()
            && stderr(&o).contains("cannot resume")
            && stderr(&o).contains("experiment.json"),
        "{}",
        stderr(&o)
    );
    // A folder made by another experiment (its settings written before the first trial).
    let manifest = serde_json::json!({
        "parsurg_version": env!("CARGO_PKG_VERSION"),
        "suite": "debridement",
        "plans": ["case3_parallel", "hcsm"],
        "trials": 3,
        "seed": 7,
        "collision_response": "none",
        "trial_seeds": "ChaCha20 seed_from_u64(seed), stream 1 (debridement) or 2 (mts), u64 word number `trial`",
    });
    std::fs::write(out.join("experiment.json"), manifest.to_string()).unwrap();
    let o = run(&out, &["--resume"]);
    let said = stderr(&o);
    assert!(!o.status.success(), "{said}");
    assert!(
        said.contains("trials is 3 there, 2 here") && said.contains("seed is 7 there, 1 here"),
        "{said}"
    );
    assert!(!out.join("trials.csv").exists(), "nothing ran");
    let o = run(&out, &["--resume", "--force"]);
    assert!(stderr(&o).contains("cannot be used with"), "{}", stderr(&o));
}
