//! Lockstep overhead of separate processes: one whole debridement HCSM trial (seed 1, 23.5 s of sim
//! time) in one process over memq:// against four processes over a private udpm:// bus, both logged.

use std::process::Command;
use std::time::Duration;

use criterion::{criterion_group, criterion_main, Criterion};

/// One `parsurg run` of the trial, with `extra` arguments; checks it succeeded.
fn trial(log: &std::path::Path, extra: &[&str]) {
    let out = Command::new(env!("CARGO_BIN_EXE_parsurg"))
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
    // A trial takes seconds: ten of each is what criterion allows at least.
    group
        .sample_size(10)
        .warm_up_time(Duration::from_secs(1))
        .measurement_time(Duration::from_secs(30));
    group.bench_function("memq_one_process", |b| b.iter(|| trial(&log, &[])));
    group.bench_function("udpm_four_processes", |b| {
        b.iter(|| trial(&log, &["--processes"]))
    });
    group.finish();
}

criterion_group!(benches, whole_trial);
criterion_main!(benches);
