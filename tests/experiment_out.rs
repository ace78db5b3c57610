//! `experiment --out`: a folder holding files is refused unless `--force`, and an `--out` that cannot
//! be a results folder (a file, a path through a file) is refused before the first trial.

use std::process::{Command, Output};

fn experiment(out: &std::path::Path, extra: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_parsurg"))
        .args([
            "experiment",
            "debridement",
            "--plans",
            "case1_one_arm",
            "--trials",
            "1",
            "--jobs",
            "1",
            "--out",
        ])
        .arg(out)
        .args(extra)
        .output()
        .unwrap()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

#[test]
fn a_folder_holding_files_is_refused_unless_forced() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("results");
    std::fs::create_dir(&out).unwrap();
    std::fs::write(out.join("notes.txt"), "mine").unwrap();
    let o = experiment(&out, &[]);
    assert_eq!(o.status.code(), Some(1));
    assert!(
        stderr(&o).contains("already holds 1 files (notes.txt)") && stderr(&o).contains("--force"),
        "{}",
        stderr(&o)
    );
    assert!(!out.join("trials.csv").exists(), "nothing ran");
    assert_eq!(
        std::fs::read_to_string(out.join("notes.txt")).unwrap(),
        "mine"
    );
    let o = experiment(&out, &["--force"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(out.join("trials.csv").is_file());
}

#[test]
fn an_out_that_is_a_file_or_under_one_is_refused_before_any_trial() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("a_file");
    std::fs::write(&file, "x").unwrap();
    let o = experiment(&file, &[]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("is not a folder"), "{}", stderr(&o));
    let o = experiment(&file.join("sub"), &[]);
    assert_eq!(o.status.code(), Some(1));
    assert!(
        stderr(&o).contains("cannot create the --out folder"),
        "{}",
        stderr(&o)
    );
    assert!(stderr(&o).contains("a_file/sub"), "{}", stderr(&o));
    assert!(
        !stderr(&o).contains("trial"),
        "refused before the first trial: {}",
        stderr(&o)
    );
}
