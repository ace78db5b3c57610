//! Debridement HCSM seed 195 used to end with 7 of 8 pieces in the bowl every time: its eighth drop
//! lands on a piece already in the bowl, and the contact solver's single-tick spins of the stacked
//! piece (a few micrometres of motion) broke every 0.1 s rest window measured by instantaneous speed.
//! A real trial (sim, Bullet, OpenCV perception, executive) now ends with all eight in the bowl.

use std::path::Path;

use parsurg::trial::{run_in_process, TrialConfig};
use parsurg::world::collision::CollisionResponse;

#[test]
fn hcsm_seed_195_puts_every_piece_in_the_bowl_including_the_stacked_one() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let config = TrialConfig {
        scene: root.join("models/scenes/debridement.toml"),
        plan: root.join("models/plans/hcsm.scxml"),
        seed: 195,
        collision_response: CollisionResponse::None,
        url: "memq://".into(),
        log: None,
        realtime: false,
        models: root.join("models"),
        frame_rate_hz: None,
        lockstep: Default::default(),
    };
    let summary = run_in_process(&config).unwrap();
    assert_eq!(
        (summary.pieces_in_bowl, summary.pieces_total),
        (8, 8),
        "{:?}",
        summary.failure
    );
    assert!(summary.success);
}
