//! The three multi-throw suturing plans end to end (sim, renderer, OpenCV perception, executive):
//! each completes every throw on seeds 1–20 without a collision; Cases A and B move one arm at a time,
//! the parallel plan moves both at once (paper IV-B).

use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;

use parsurg::experiment::TrialResult;
use parsurg::trial::{run_in_process, TrialConfig};

const SEEDS: std::ops::RangeInclusive<u64> = 1..=20;
/// Trials run on this many threads (each its own `memq://` bus): the CI machine has two cores.
const THREADS: usize = 2;

fn config(plan: &str, seed: u64) -> TrialConfig {
    let models = parsurg::models::models_dir(None);
    TrialConfig::in_process(
        models.join("scenes/mts.toml"),
        models.join("plans").join(format!("{plan}.scxml")),
        seed,
        models,
    )
}

/// Every (plan, seed) trial, run on a few threads; results in (plan, seed) order.
fn run_all(plans: &[&str]) -> Vec<TrialResult> {
    let jobs: Vec<(&str, u64)> = plans
        .iter()
        .flat_map(|p| SEEDS.map(move |s| (*p, s)))
        .collect();
    let next = AtomicUsize::new(0);
    let results = Mutex::new(Vec::new());
    std::thread::scope(|scope| {
        for _ in 0..THREADS {
            scope.spawn(|| loop {
                let k = next.fetch_add(1, Ordering::SeqCst);
                let Some((plan, seed)) = jobs.get(k) else {
                    break;
                };
                let summary = run_in_process(&config(plan, *seed))
                    .unwrap_or_else(|e| panic!("{plan} seed {seed}: {e}"));
                results.lock().unwrap().push((k, summary));
            });
        }
    });
    let mut results = results.into_inner().unwrap();
    results.sort_by_key(|(k, _)| *k);
    results.into_iter().map(|(_, s)| s).collect()
}

#[test]
fn every_mts_plan_completes_every_throw_without_collisions() {
    let plans = ["caseA_single", "caseB_two_arm", "parallel"];
    let summaries = run_all(&plans);
    assert_eq!(summaries.len(), plans.len() * SEEDS.count());
    for s in &summaries {
        let what = format!("{} seed {}: {s:?}", s.plan, s.seed);
        assert!(s.success, "{what}");
        assert_eq!(s.failure, None, "{what}");
        assert_eq!(s.throws_total, 6, "{what}");
        assert_eq!(s.throws_completed, s.throws_total, "{what}");
        // The paper: collisions in MTS "are eliminated by the design of the subtask execution model".
        assert_eq!(s.collisions, 0, "{what}");
        match s.plan.as_str() {
            // The FSMs: one arm moves at a time.
            "caseA_single" | "caseB_two_arm" => {
                assert!(s.max_concurrent_moving_arms <= 1, "{what}")
            }
            // Two FSMs at once, one per arm.
            _ => assert_eq!(s.max_concurrent_moving_arms, 2, "{what}"),
        }
    }
    // The shape of the paper's Fig. 9: the parallel plan is the fastest, Case B the slowest.
    let median = |plan: &str| {
        let mut t: Vec<f64> = summaries
            .iter()
            .filter(|s| s.plan == plan)
            .map(|s| s.completion_time_s)
            .collect();
        t.sort_by(f64::total_cmp);
        t[t.len() / 2]
    };
    let (a, b, p) = (
        median("caseA_single"),
        median("caseB_two_arm"),
        median("parallel"),
    );
    assert!(p < a && a < b, "medians: A {a} s, B {b} s, parallel {p} s");
}
