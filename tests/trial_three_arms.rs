//! Whole trials with three PSMs (sim, renderer, OpenCV perception, executive over memq://) in the
//! three-arm scenes, with the shipped plans expanded for the scene's three arms: every piece in the bowl or
//! every throw done, three arms moving at once, and `coordinated` without a collision. A few seeds
//! here; `parsurg experiment debridement --scene debridement3` runs the twenty.

use std::path::PathBuf;

use parsurg::experiment::TrialResult;
use parsurg::trial::{run_in_process, TrialConfig};

const SEEDS: std::ops::RangeInclusive<u64> = 1..=2;
/// Threads the seeds run on (CI has two cores; cargo runs tests side by side too).
const THREADS: u64 = 2;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn trial(scene: &str, plan: &str, seed: u64) -> TrialResult {
    let config = TrialConfig::in_process(
        root().join(format!("models/scenes/{scene}.toml")),
        root().join(format!("models/plans/{plan}.scxml")),
        seed,
        root().join("models"),
    );
    run_in_process(&config).unwrap_or_else(|e| panic!("{plan} seed {seed}: {e}"))
}

#[test]
fn three_arms_put_every_piece_in_the_bowl() {
    for plan in ["case3_parallel", "hcsm", "coordinated"] {
        let results =
            crate::support::on_seeds(SEEDS, THREADS, |seed| trial("debridement3", plan, seed));
        for r in results {
            assert!(r.success, "{plan} seed {}: {:?}", r.seed, r.failure);
            assert_eq!((r.pieces_in_bowl, r.pieces_total), (12, 12), "{plan}");
            assert_eq!(r.max_concurrent_moving_arms, 3, "{plan} seed {}", r.seed);
            if plan == "coordinated" {
                assert_eq!(r.collisions, 0, "{plan} seed {}", r.seed);
            }
        }
    }
}

#[test]
fn three_arms_complete_every_throw_each_with_its_needle() {
    let results = crate::support::on_seeds(SEEDS, THREADS, |seed| trial("mts3", "parallel", seed));
    for r in results {
        assert!(r.success, "seed {}: {:?}", r.seed, r.failure);
        assert_eq!((r.throws_completed, r.throws_total), (6, 6));
        assert_eq!(r.max_concurrent_moving_arms, 3, "seed {}", r.seed);
    }
}

/// Arms that look in the same tick share one `ECM/capture`: the sim takes one per peer per tick, and
/// the executive no longer asks for more (three-arm MTS seed 1 has two arms look at 1.53 s).
#[test]
fn arms_looking_in_the_same_tick_ask_for_one_capture() {
    let out = crate::support::parsurg()
        .args([
            "run", "mts", "--scene", "mts3", "--plan", "parallel", "--seed", "1", "--json",
        ])
        .output()
        .unwrap();
    let said = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{said}");
    assert!(
        !said.contains("captures past one per peer per tick"),
        "{said}"
    );
}
