//! The shipped plans expanded for three arms (and the hand-written three-arm fixtures of
//! tests/fixtures/plans3, each a two-arm plan with a PSM3 region) against the
//! engine's test double: each names exactly the arms of its three-arm scene, runs to `done` with every
//! piece or throw done by three arms moving at once, and the HCSM's bowl goes first come first served
//! among three, a tie to the arm nearest the bowl.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use parsurg::exec::fake_skills::{run_fake, FakeRun, FakeScript};
use parsurg::exec::{
    check_arms, load_plan, load_plan_for, max_concurrent_moving_arms, Arm, Document, Status,
    TraceStep,
};
use parsurg::world::SceneConfig;

const DEBRIDEMENT: [&str; 6] = [
    "case3_parallel",
    "hcsm",
    "coordinated",
    "case3_parallel_3arms",
    "hcsm_3arms",
    "coordinated_3arms",
];
const LIMIT_UTIME: i64 = 3_600 * 1_000_000;

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

fn fixture(name: &str) -> PathBuf {
    root().join(format!("tests/fixtures/plans3/{name}.scxml"))
}

/// A fixture by its name, else a shipped plan expanded for PSM1, PSM2, PSM3.
fn load(name: &str) -> Arc<Document> {
    let doc = if fixture(name).is_file() {
        load_plan(&fixture(name))
    } else {
        let arms = ["PSM1", "PSM2", "PSM3"].map(arm);
        load_plan_for(&root().join(format!("models/plans/{name}.scxml")), &arms)
    };
    Arc::new(doc.unwrap_or_else(|e| panic!("{name}: {e}")))
}

fn arm(name: &str) -> Arm {
    name.parse().unwrap()
}

fn three_arms(distances_m: [f64; 3]) -> std::collections::BTreeMap<Arm, f64> {
    ["PSM1", "PSM2", "PSM3"]
        .into_iter()
        .map(arm)
        .zip(distances_m)
        .collect()
}

fn run(name: &str, script: FakeScript) -> FakeRun {
    let r = run_fake(load(name), script, LIMIT_UTIME);
    assert!(r.error.is_none(), "{name}: {:?}", r.error);
    assert!(!r.timed_out, "{name}: {:?}", r.interpreter.active_states());
    assert_eq!(
        *r.status(),
        Status::Finished {
            state: "done".into()
        },
        "{name}: {:?}",
        r.skills.faults
    );
    r
}

#[test]
fn the_fixtures_name_the_arms_of_the_three_arm_scenes() {
    for (scene, plans) in [
        ("debridement3", DEBRIDEMENT.to_vec()),
        ("mts3", vec!["parallel", "parallel_3arms"]),
    ] {
        let config =
            SceneConfig::load(&root().join(format!("models/scenes/{scene}.toml"))).unwrap();
        let arms: Vec<&str> = config.arms.keys().map(String::as_str).collect();
        assert_eq!(arms, ["PSM1", "PSM2", "PSM3"]);
        for plan in plans {
            let doc = load(plan);
            check_arms(&doc, scene, &arms).unwrap_or_else(|e| panic!("{plan}: {e}"));
            // And the two-arm scene lacks PSM3: the check can fail.
            assert!(check_arms(&doc, "debridement", &["PSM1", "PSM2"]).is_err());
        }
    }
}

#[test]
fn three_arms_share_the_pieces_and_the_throws_and_move_at_once() {
    // The double cannot coordinate motions: coordinated_3arms runs on the sim (tests/trial_three_arms.rs).
    for name in [
        "case3_parallel",
        "hcsm",
        "case3_parallel_3arms",
        "hcsm_3arms",
    ] {
        for seed in 0..4 {
            let script = FakeScript {
                pieces_total: 12,
                jitter_ms: 300,
                seed,
                bowl_distance_m: three_arms([0.05, 0.05, 0.05]),
                ..Default::default()
            };
            let r = run(name, script);
            assert_eq!(r.skills.pieces_delivered(), 12, "{name} seed {seed}");
            assert_eq!(
                max_concurrent_moving_arms(r.interpreter.trace()),
                3,
                "{name} seed {seed}"
            );
        }
    }
    for seed in 0..4 {
        let script = FakeScript {
            pieces_total: 0,
            throws_total: 6,
            jitter_ms: 300,
            seed,
            bowl_distance_m: three_arms([0.05, 0.05, 0.05]),
            ..Default::default()
        };
        let r = run("parallel", script);
        assert_eq!(r.skills.throws_done(), 6, "seed {seed}");
        assert_eq!(max_concurrent_moving_arms(r.interpreter.trace()), 3);
    }
}

/// Replays the bowl lock's trace: a grant goes to a free bowl's asker at once or, at a release, to
/// the arm that has waited longest.
fn assert_first_come_first_served(r: &FakeRun, what: &str) -> Vec<String> {
    let mut queue: Vec<Arm> = Vec::new();
    let mut holder: Option<Arm> = None;
    let mut grants = Vec::new();
    for e in r.interpreter.trace() {
        match &e.step {
            TraceStep::LockQueued { arm, .. } => queue.push(*arm),
            TraceStep::LockGranted { arm, .. } => {
                assert!(holder.is_none(), "{what}: {arm} granted a held bowl");
                if let Some(k) = queue.iter().position(|a| a == arm) {
                    assert_eq!(k, 0, "{what}: {arm} overtook {:?} in the queue", queue[0]);
                    queue.remove(0);
                }
                holder = Some(*arm);
                grants.push(arm.to_string());
            }
            TraceStep::LockReleased { arm, .. } => {
                if holder == Some(*arm) {
                    holder = None;
                } else {
                    queue.retain(|a| a != arm);
                }
            }
            _ => {}
        }
    }
    grants
}

#[test]
fn the_hcsm_bowl_goes_first_come_first_served_among_three_and_a_tie_to_the_nearest() {
    for seed in 0..6 {
        let script = FakeScript {
            pieces_total: 12,
            jitter_ms: 300,
            seed,
            bowl_distance_m: three_arms([0.05, 0.05, 0.05]),
            ..Default::default()
        };
        let r = run("hcsm", script);
        let grants = assert_first_come_first_served(&r, &format!("seed {seed}"));
        assert_eq!(grants.len(), 12, "seed {seed}: one grant per piece");
        let arms: BTreeSet<&str> = grants.iter().map(String::as_str).collect();
        assert_eq!(arms.len(), 3, "seed {seed}: every arm uses the bowl");
    }
    // No jitter: all three close their jaws in the same instant; the nearest goes first.
    for (distances, nearest) in [
        ([0.08, 0.05, 0.06], "PSM2"),
        ([0.06, 0.08, 0.05], "PSM3"),
        ([0.05, 0.06, 0.08], "PSM1"),
    ] {
        let script = FakeScript {
            pieces_total: 6,
            jitter_ms: 0,
            seed: 1,
            bowl_distance_m: three_arms(distances),
            ..Default::default()
        };
        let r = run("hcsm", script);
        let grants = assert_first_come_first_served(&r, nearest);
        assert_eq!(grants[0], nearest, "{distances:?}");
        assert_eq!(r.skills.pieces_delivered(), 6);
    }
}
