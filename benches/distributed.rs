//! Lockstep overhead of separate processes: one whole debridement HCSM trial (seed 1, 22.7 s of sim
//! time) in one process over memq:// against four processes over a private udpm:// bus, both logged;
//! each with sleeping peers (the default) and with an ack every tick (`--lockstep every-tick`).
//! `PARSURG_BENCH_BEFORE=/path/to/parsurg` also times another build the same way (its defaults, no
//! `--lockstep`), so a before and an after come from one sitting.

use std::ffi::OsString;
use std::process::Command;
use std::time::Duration;

use criterion::{criterion_group, criterion_main, Criterion};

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
    // A trial takes seconds: ten of each is what criterion allows at least.
    group
        .sample_size(10)
        .warm_up_time(Duration::from_secs(1))
        .measurement_time(Duration::from_secs(30));
    let this = OsString::from(env!("CARGO_BIN_EXE_parsurg"));
    let mut builds = vec![("", this, true)];
    if let Some(before) = std::env::var_os("PARSURG_BENCH_BEFORE") {
        builds.push(("before/", before, false));
    }
    for (prefix, binary, modes) in &builds {
        let lockstep: &[(&str, &[&str])] = if *modes {
            &[("", &[]), ("_every_tick", &["--lockstep", "every-tick"])]
        } else {
            &[("", &[])]
        };
        for (suffix, global) in lockstep {
            group.bench_function(format!("{prefix}memq_one_process{suffix}"), |b| {
                b.iter(|| trial(binary, global, &log, &[]))
            });
            group.bench_function(format!("{prefix}udpm_four_processes{suffix}"), |b| {
                b.iter(|| trial(binary, global, &log, &["--processes"]))
            });
        }
    }
    group.finish();
}

criterion_group!(benches, whole_trial);
criterion_main!(benches);
