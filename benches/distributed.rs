//! Lockstep overhead of separate processes: one whole debridement HCSM trial (seed 1, 22.7 s of sim
//! time) in one process over memq:// against four processes over a private udpm:// bus, both logged;
//! each with sleeping peers (the default) and with an ack every tick (`--lockstep every-tick`).
//! `PARSURG_BENCH_BEFORE=/path/to/parsurg` also times another build the same way (its defaults, no
//! `--lockstep`), so a before and an after come from one sitting.

use std::ffi::OsString;
use std::process::Command;
use std::time::Duration;

use criterion::{criterion_group, criterion_main, Criterion, SamplingMode};

/// One `parsurg run` of the trial with `binary`, `global` arguments and `extra` run arguments; checks
/// it succeeded.
fn trial(binary: &OsString, global: &[&str], log: &std::path::Path, extra: &[&str]) {
    let out = Command::new(binary)
        .args(global)
        .args([
            "run",
            "debridement",
            "--plan",
            "hcsm",
            "--seed",
            "1",
            "--json",
            "--log",
        ])
        .arg(log)
        .args(extra)
        .output()
        .expect("parsurg runs");
    assert!(
        out.status.success() && String::from_utf8_lossy(&out.stdout).contains("\"success\":true"),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

fn whole_trial(c: &mut Criterion) {
    let dir = tempfile::tempdir().unwrap();
    let log = dir.path().join("trial.lcmlog");
    let mut group = c.benchmark_group("whole_trial_debridement_hcsm");
    // A trial takes seconds: ten of each, one trial per sample (`--measurement-time` says how long
    // criterion aims for; it takes the ten samples anyway).
    group
        .sample_size(10)
        .sampling_mode(SamplingMode::Flat)
        .warm_up_time(Duration::from_secs(1));
    let this = OsString::from(env!("CARGO_BIN_EXE_parsurg"));
    let before = std::env::var_os("PARSURG_BENCH_BEFORE");
    // The variants of one deployment one after the other, so that they share the machine's load.
    for (deployment, run_args) in [
        ("memq_one_process", &[][..]),
        ("udpm_four_processes", &["--processes"][..]),
    ] {
        let mut variants: Vec<(String, &OsString, &[&str])> = Vec::new();
        if let Some(before) = &before {
            variants.push((format!("before/{deployment}"), before, &[]));
        }
        variants.push((
            format!("{deployment}_every_tick"),
            &this,
            &["--lockstep", "every-tick"],
        ));
        variants.push((deployment.to_owned(), &this, &[]));
        for (name, binary, global) in variants {
            group.bench_function(name, |b| b.iter(|| trial(binary, global, &log, run_args)));
        }
    }
    group.finish();
}

criterion_group!(benches, whole_trial);
criterion_main!(benches);
