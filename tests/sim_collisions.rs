//! Arm-arm collision episodes from Bullet contacts between the instruments' bodies: one per contact
//! episode, none while the arms stay apart, a new one only after separating, and the `stop` response.

use nalgebra::{Isometry3, Translation3};
use parsurg::kinematics::tool_down_rotation;
use parsurg::world::arm::{ArmCommand, OperatingState};
use parsurg::world::collision::CollisionResponse;
use parsurg::world::{Layout, SceneConfig, Sim, SimOptions};

fn layout() -> Layout {
    let models = parsurg::models::models_dir(None);
    SceneConfig::load(&models.join("scenes/debridement.toml"))
        .unwrap()
        .layout(3)
        .unwrap()
}

fn down_at(x: f64, y: f64, z: f64) -> ArmCommand {
    ArmCommand::MoveCp(Isometry3::from_parts(
        Translation3::new(x, y, z),
        tool_down_rotation(),
    ))
}

/// Both arms get their command at once; steps until neither is busy.
fn both(sim: &mut Sim, psm1: ArmCommand, psm2: ArmCommand) {
    sim.command("PSM1", psm1).unwrap();
    sim.command("PSM2", psm2).unwrap();
    sim.step().unwrap();
    while (0..2).any(|i| sim.arm_state(i).operating_state == OperatingState::Busy) {
        sim.step().unwrap();
    }
    for i in 0..2 {
        assert_eq!(sim.arm_state(i).fault, None);
    }
}

fn hold(sim: &mut Sim, seconds: f64) {
    for _ in 0..(seconds * 100.0) as usize {
        sim.step().unwrap();
    }
}

#[test]
fn both_tool_tips_driven_to_one_point_make_exactly_one_episode() {
    let mut sim = Sim::new(&layout(), SimOptions::default()).unwrap();
    both(
        &mut sim,
        down_at(0.0, -0.01, 0.02),
        down_at(0.0, -0.01, 0.02),
    );
    hold(&mut sim, 0.5);
    let episodes = sim.collisions();
    assert_eq!(episodes.len(), 1, "{episodes:?}");
    let e = &episodes[0];
    assert_eq!(e.arms, ["PSM1".to_string(), "PSM2".to_string()]);
    assert!(e.max_depth_m > 0.0);
    // It happened near the meeting point, on the way there.
    assert!(
        (e.point.coords - nalgebra::Vector3::new(0.0, -0.01, 0.02)).norm() < 0.03,
        "{:?}",
        e.point
    );
}

#[test]
fn arms_kept_apart_never_collide() {
    let mut sim = Sim::new(&layout(), SimOptions::default()).unwrap();
    both(
        &mut sim,
        down_at(0.03, -0.01, 0.02),
        down_at(-0.03, -0.01, 0.02),
    );
    both(
        &mut sim,
        down_at(0.015, 0.02, 0.011),
        down_at(-0.015, -0.02, 0.011),
    );
    both(
        &mut sim,
        down_at(0.012, -0.02, 0.03),
        down_at(-0.012, 0.02, 0.03),
    );
    hold(&mut sim, 0.2);
    assert!(sim.collisions().is_empty(), "{:?}", sim.collisions());
}

#[test]
fn a_second_episode_starts_only_after_the_arms_separate() {
    let mut sim = Sim::new(&layout(), SimOptions::default()).unwrap();
    both(
        &mut sim,
        down_at(0.0, -0.01, 0.02),
        down_at(0.0, -0.01, 0.02),
    );
    // Apart by centimetres, then together again.
    both(
        &mut sim,
        down_at(0.02, -0.01, 0.02),
        down_at(-0.02, -0.01, 0.02),
    );
    assert_eq!(sim.collisions().len(), 1);
    both(
        &mut sim,
        down_at(0.0, -0.01, 0.02),
        down_at(0.0, -0.01, 0.02),
    );
    assert_eq!(sim.collisions().len(), 2, "{:?}", sim.collisions());
}

#[test]
fn the_stop_response_halts_both_arms() {
    let options = SimOptions {
        collision_response: CollisionResponse::Stop { pause_secs: 0.5 },
        ..SimOptions::default()
    };
    let mut sim = Sim::new(&layout(), options).unwrap();
    sim.command("PSM1", down_at(0.0, -0.01, 0.02)).unwrap();
    sim.command("PSM2", down_at(0.0, -0.01, 0.02)).unwrap();
    while sim.collisions().is_empty() {
        sim.step().unwrap();
        assert!(sim.time_s() < 5.0, "no collision");
    }
    let joints = [sim.arm_state(0).measured_js, sim.arm_state(1).measured_js];
    hold(&mut sim, 0.4);
    assert_eq!(
        [sim.arm_state(0).measured_js, sim.arm_state(1).measured_js],
        joints
    );
    hold(&mut sim, 0.2);
    assert_ne!(
        sim.arm_state(0).measured_js,
        joints[0],
        "moves again after the stop"
    );
}
