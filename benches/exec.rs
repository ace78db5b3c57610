//! The statechart engine's cost: a whole HCSM debridement trial (8 pieces) and a parallel MTS trial
//! (6 throws) driven by the engine's test double, so only the interpreter's work is measured.

use std::path::Path;
use std::sync::Arc;

use criterion::{criterion_group, criterion_main, Criterion};
use parsurg::exec::fake_skills::{run_fake, FakeScript};
use parsurg::exec::load_plan;

fn plan(name: &str) -> Arc<parsurg::exec::Document> {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("models/plans")
        .join(format!("{name}.scxml"));
    Arc::new(load_plan(&path).expect("plan loads"))
}

fn bench_trials(c: &mut Criterion) {
    let hcsm = plan("hcsm");
    c.bench_function("exec_hcsm_trial_8_pieces", |b| {
        b.iter(|| {
            let script = FakeScript {
                pieces_total: 8,
                jitter_ms: 300,
                seed: 3,
                ..Default::default()
            };
            run_fake(hcsm.clone(), script, i64::MAX)
        })
    });
    let mts = plan("parallel");
    c.bench_function("exec_mts_parallel_trial_6_throws", |b| {
        b.iter(|| {
            let script = FakeScript {
                pieces_total: 0,
                throws_total: 6,
                jitter_ms: 300,
                seed: 3,
                ..Default::default()
            };
            run_fake(mts.clone(), script, i64::MAX)
        })
    });
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("models/plans/hcsm.scxml");
    c.bench_function("exec_load_hcsm", |b| {
        b.iter(|| load_plan(&path).expect("plan loads"))
    });
}

#[path = "../tests/plan_gen/mod.rs"]
mod plan_gen;

/// `plan check`'s work (parse, check, resolve) on generated flat plans; near-linear in the states.
fn bench_plan_sizes(c: &mut Criterion) {
    let mut group = c.benchmark_group("plan_check");
    group.sample_size(10);
    for n in [10_000, 50_000, 100_000] {
        let text = plan_gen::flat_chain(n);
        group.bench_function(format!("flat_{n}_states"), |b| {
            b.iter(|| parsurg::exec::load_plan_str(&text, Path::new("flat.scxml")).expect("loads"))
        });
    }
    group.finish();
}

criterion_group!(benches, bench_trials, bench_plan_sizes);
criterion_main!(benches);
