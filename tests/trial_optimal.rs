//! The scheduled plan in real trials (sim, renderer, OpenCV perception, executive over memq://):
//! `optimal` puts every piece in the bowl without a collision, and reports its schedule's predicted
//! completion time (close to the achieved one) and lower bound.

use parsurg::experiment::TrialResult;

fn trials(scene: &str) -> Vec<TrialResult> {
    crate::support::on_seeds(1..=3, 2, |seed| {
        crate::support::run_shipped(scene, "optimal", seed)
    })
}

/// A success without a collision, whose prediction is within `max_error` of the achieved time and
/// whose bound is below it.
fn assert_follows_its_schedule(t: &TrialResult, max_error: f64) {
    assert!(t.success, "seed {}: {:?}", t.seed, t.failure);
    assert_eq!(t.collisions, 0, "seed {}", t.seed);
    let predicted = t.predicted_completion_time_s.expect("a prediction");
    let bound = t.lower_bound_s.expect("a bound");
    // The bound is the search's (at least the conflict-free problem's optimum, where the node
    // budget ends the search): below the schedule's prediction.
    assert!(bound <= predicted + 1e-9, "seed {}", t.seed);
    let error = (predicted - t.completion_time_s).abs() / t.completion_time_s;
    assert!(
        error < max_error,
        "seed {}: predicted {predicted} s, achieved {} s",
        t.seed,
        t.completion_time_s
    );
}

#[test]
fn the_optimal_plan_succeeds_without_collisions_and_predicts_its_time() {
    for t in &trials("debridement") {
        // `experiment` over 20 trials of seeds 1 and 2: medians 0.0 %, worst 2.0 %.
        assert_follows_its_schedule(t, 0.03);
        let json = serde_json::to_value(t).unwrap();
        assert!(json["predicted_completion_time_s"].is_f64());
        assert!(json["lower_bound_s"].is_f64());
        assert!(json.get("schedule").is_none());
    }
}

#[test]
fn three_arms_follow_their_schedule_without_collisions() {
    for t in &trials("debridement3") {
        // Seeds 1-3: 5.4 %, 2.7 %, 0.0 % (every wait kept clear, each motion started at its
        // time); before waits were kept clear, the trials ran 5-20 % longer than predicted.
        // `experiment` over 20 trials of seeds 1 and 2: medians 1.7 % and 2.0 %, worst 7.9 %.
        assert_follows_its_schedule(t, 0.06);
    }
}
