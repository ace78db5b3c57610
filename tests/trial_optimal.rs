//! The scheduled plan in real trials (sim, renderer, OpenCV perception, executive over memq://):
//! `optimal` puts every piece in the bowl without a collision, and reports its schedule's predicted
//! completion time (close to the achieved one) and lower bound.

use parsurg::experiment::TrialResult;

fn trial(scene: &str, seed: u64) -> TrialResult {
    crate::support::run_shipped(scene, "optimal", seed)
}

#[test]
fn the_optimal_plan_succeeds_without_collisions_and_predicts_its_time() {
    let trials: Vec<TrialResult> =
        crate::support::on_seeds(1..=3, 2, |seed| trial("debridement", seed));
    for t in &trials {
        assert!(t.success, "seed {}: {:?}", t.seed, t.failure);
        assert_eq!(t.collisions, 0, "seed {}", t.seed);
        let predicted = t.predicted_completion_time_s.expect("a prediction");
        let bound = t.lower_bound_s.expect("a bound");
        // The bound is the search's (at least the conflict-free problem's optimum, where the node
        // budget ends the search): below the schedule's prediction.
        assert!(bound <= predicted + 1e-9, "seed {}", t.seed);
        let error = (predicted - t.completion_time_s).abs() / t.completion_time_s;
        // `experiment` over 20 trials of seeds 1 and 2: medians 0.0 % and 0.0 %, worst 1.2 %.
        assert!(
            error < 0.06,
            "seed {}: predicted {predicted} s, achieved {} s",
            t.seed,
            t.completion_time_s
        );
        let json = serde_json::to_value(t).unwrap();
        assert!(json["predicted_completion_time_s"].is_f64());
        assert!(json["lower_bound_s"].is_f64());
        assert!(json.get("schedule").is_none());
    }
}

#[test]
fn three_arms_follow_their_schedule_without_collisions() {
    let trials: Vec<TrialResult> =
        crate::support::on_seeds(1..=2, 2, |seed| trial("debridement3", seed));
    for t in &trials {
        assert!(t.success, "seed {}: {:?}", t.seed, t.failure);
        assert_eq!(t.collisions, 0, "seed {}", t.seed);
        let predicted = t.predicted_completion_time_s.expect("a prediction");
        let error = (predicted - t.completion_time_s).abs() / t.completion_time_s;
        // Seeds 1 and 2: 3.9 % and 0.3 % (every wait kept clear, each motion started at its
        // time); before waits were kept clear, the trials ran 5-20 % longer than predicted.
        assert!(
            error < 0.06,
            "seed {}: predicted {predicted} s, achieved {} s",
            t.seed,
            t.completion_time_s
        );
    }
}
