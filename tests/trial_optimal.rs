//! The scheduled plan in real trials (sim, renderer, OpenCV perception, executive over memq://):
//! `optimal` puts every piece in the bowl without a collision on two and three arms, reports its
//! schedule's predicted completion time and lower bound, and the bound is never above the
//! completion time the trial achieved.

use std::path::PathBuf;

use parsurg::experiment::TrialResult;
use parsurg::trial::{run_in_process, TrialConfig};
use parsurg::world::collision::CollisionResponse;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn trial(scene: &str, seed: u64) -> TrialResult {
    run_in_process(&TrialConfig {
        scene: root().join(format!("models/scenes/{scene}.toml")),
        plan: root().join("models/plans/optimal.scxml"),
        seed,
        collision_response: CollisionResponse::None,
        url: "memq://".into(),
        log: None,
        realtime: false,
        frame_rate_hz: None,
        lockstep: Default::default(),
        models: root().join("models"),
    })
    .unwrap_or_else(|e| panic!("{scene} seed {seed}: {e}"))
}

#[test]
fn the_optimal_plan_succeeds_without_collisions_and_its_bound_holds() {
    let trials: Vec<TrialResult> = crate::support::on_seeds(1..=4, 2, |seed| {
        trial(
            if seed == 4 {
                "debridement3"
            } else {
                "debridement"
            },
            seed,
        )
    });
    for t in &trials {
        assert!(t.success, "seed {}: {:?}", t.seed, t.failure);
        assert_eq!(t.collisions, 0, "seed {}", t.seed);
        let predicted = t.predicted_completion_time_s.expect("a prediction");
        let bound = t.lower_bound_s.expect("a bound");
        assert!(bound <= predicted + 1e-9, "seed {}", t.seed);
        assert!(
            bound <= t.completion_time_s,
            "seed {}: bound {bound} above the achieved {}",
            t.seed,
            t.completion_time_s
        );
        let json = serde_json::to_value(t).unwrap();
        assert!(json["predicted_completion_time_s"].is_f64());
        assert!(json["lower_bound_s"].is_f64());
        assert!(json.get("schedule").is_none());
    }
}
