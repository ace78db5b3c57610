//! The balanced MTS plan in real trials (sim, renderer, OpenCV perception, executive over memq://):
//! `parallel_balanced` completes every throw (on two arms without a collision) and reports its
//! split's predicted completion time, close to the achieved one; the even plan reports none.

use parsurg::experiment::TrialResult;

fn trial(scene: &str, plan: &str, seed: u64) -> TrialResult {
    crate::support::run_shipped(scene, plan, seed)
}

#[test]
fn the_balanced_plan_completes_every_throw_and_predicts_its_time() {
    for scene in ["mts", "mts3"] {
        let trials = crate::support::on_seeds(1..=3, 2, |seed| {
            (
                trial(scene, "parallel_balanced", seed),
                trial(scene, "parallel", seed),
            )
        });
        for (t, even) in &trials {
            assert!(t.success, "{scene} seed {}: {:?}", t.seed, t.failure);
            assert_eq!(
                t.throws_completed, t.throws_total,
                "{scene} seed {}",
                t.seed
            );
            // Two arms stay apart; mts3's PSM1 and PSM3 stand side by side and touch now and then
            // under either split (`experiment`: 0.55-0.65 collisions per trial, the same with both).
            if scene == "mts" {
                assert_eq!(t.collisions, 0, "seed {}", t.seed);
            }
            let predicted = t.predicted_completion_time_s.expect("a prediction");
            let error = (predicted - t.completion_time_s).abs() / t.completion_time_s;
            // The prediction is the trial's to the control period (seeds 1-3 of both scenes: 0);
            // it was 1.7-1.8 % long when the model counted a lockstep round trip per command.
            assert!(
                error < 0.01,
                "{scene} seed {}: predicted {predicted} s, achieved {} s",
                t.seed,
                t.completion_time_s
            );
            let json = serde_json::to_value(t).unwrap();
            assert!(json["predicted_completion_time_s"].is_f64());
            assert!(json.get("lower_bound_s").is_none());
            // The even plan predicts nothing; on these symmetric layouts the balanced split is the
            // even one, so the trial is the same.
            assert!(even.predicted_completion_time_s.is_none());
            assert!(serde_json::to_value(even)
                .unwrap()
                .get("predicted_completion_time_s")
                .is_none());
            assert!(
                even.success,
                "{scene} seed {}: {:?}",
                even.seed, even.failure
            );
        }
    }
}
