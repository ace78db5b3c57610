//! The debridement world end to end: jaws close on a piece and carry it, released over the bowl it comes
//! to rest inside and counts; released elsewhere it does not; jaws closed away from pieces hold nothing.

use nalgebra::{Isometry3, Point3, Translation3};
use parsurg::kinematics::tool_down_rotation;
use parsurg::world::arm::{ArmCommand, OperatingState};
use parsurg::world::pieces::PieceState;
use parsurg::world::{Layout, SceneConfig, Sim, SimOptions};

fn layout(seed: u64) -> Layout {
    let models = parsurg::models::models_dir(None);
    SceneConfig::load(&models.join("scenes/debridement.toml"))
        .unwrap()
        .layout(seed)
        .unwrap()
}

fn down_at(p: &Point3<f64>, z: f64) -> ArmCommand {
    ArmCommand::MoveCp(Isometry3::from_parts(
        Translation3::new(p.x, p.y, z),
        tool_down_rotation(),
    ))
}

/// Sends `command` to arm 0 (PSM1) and steps until it is no longer busy; panics on a fault.
fn run(sim: &mut Sim, command: ArmCommand) {
    sim.command("PSM1", command).unwrap();
    sim.step().unwrap();
    while sim.arm_state(0).operating_state == OperatingState::Busy {
        sim.step().unwrap();
    }
    assert_eq!(sim.arm_state(0).fault, None);
}

fn settle(sim: &mut Sim, seconds: f64) {
    for _ in 0..(seconds * 100.0) as usize {
        sim.step().unwrap();
    }
}

/// PSM1 picks piece `id` the way the paper does (above it, down, close the jaws, up) and drops it
/// from the clearance height above `drop_at`. Returns the sim after the piece had time to settle.
fn pick_and_drop(id: usize, drop_at: Point3<f64>) -> (Sim, Layout) {
    let layout = layout(1);
    let mut sim = Sim::new(&layout, SimOptions::default()).unwrap();
    let reach = layout.reach.clone();
    let p = layout.pieces[id].position();
    run(&mut sim, ArmCommand::JawMoveJp(0.8));
    run(&mut sim, down_at(&p, reach.clearance_height_m));
    run(&mut sim, down_at(&p, reach.grasp_height_m));
    run(&mut sim, ArmCommand::JawMoveJp(0.0));
    assert_eq!(sim.pieces()[id].state, PieceState::Grasped(0));
    // The jaws stop on the piece.
    assert!(sim.arm_state(0).jaw_measured_rad > 0.3);
    run(&mut sim, down_at(&p, reach.clearance_height_m));
    run(&mut sim, down_at(&drop_at, reach.clearance_height_m));
    // Carried: the piece hangs between the jaws, ~9.5 mm below the tool tip.
    let carried = sim.pieces()[id].world_from_piece.translation.vector;
    let tip = sim.arm_state(0).measured_cp.translation.vector;
    assert!(
        (carried.xy() - tip.xy()).norm() < 1e-3,
        "{carried} vs {tip}"
    );
    assert!(tip.z - carried.z > 0.005 && tip.z - carried.z < 0.010);
    run(&mut sim, ArmCommand::JawMoveJp(0.8));
    settle(&mut sim, 1.0);
    (sim, layout)
}

#[test]
fn a_piece_released_over_the_bowl_comes_to_rest_inside_it() {
    let bowl = layout(1).bowl.unwrap();
    let (sim, _) = pick_and_drop(2, bowl.position);
    assert_eq!(sim.pieces()[2].state, PieceState::InBowl);
    assert_eq!(sim.pieces_in_bowl(), 1);
    let p = sim.pieces()[2].world_from_piece.translation.vector;
    assert!((p.xy() - bowl.position.coords.xy()).norm() < bowl.bottom_radius_m);
    assert!(p.z < bowl.height_m);
}

#[test]
fn a_piece_released_elsewhere_falls_to_the_tissue_and_does_not_count() {
    let drop_at = Point3::new(0.03, 0.03, 0.0);
    let (sim, _) = pick_and_drop(2, drop_at);
    assert_eq!(sim.pieces()[2].state, PieceState::Free);
    assert_eq!(sim.pieces_in_bowl(), 0);
    let p = sim.pieces()[2].world_from_piece.translation.vector;
    assert!(
        (p.xy() - drop_at.coords.xy()).norm() < 0.005,
        "landed at {p}"
    );
    assert!(
        p.z > 0.0 && p.z < 0.004,
        "rests on the surface: z = {}",
        p.z
    );
}

#[test]
fn closing_the_jaws_away_from_any_piece_grasps_nothing() {
    let layout = layout(1);
    let mut sim = Sim::new(&layout, SimOptions::default()).unwrap();
    let reach = layout.reach.clone();
    // 8 mm beside piece 2: outside the jaws.
    let p = layout.pieces[2].position() + nalgebra::Vector3::new(0.008, 0.0, 0.0);
    run(&mut sim, ArmCommand::JawMoveJp(0.8));
    run(&mut sim, down_at(&p, reach.grasp_height_m));
    run(&mut sim, ArmCommand::JawMoveJp(0.0));
    assert!(sim.pieces().iter().all(|p| p.state == PieceState::Free));
    assert_eq!(sim.arm_state(0).jaw_measured_rad, 0.0);
    // And lifting leaves every piece where the layout put it.
    run(&mut sim, down_at(&p, reach.clearance_height_m));
    for (truth, start) in sim.pieces().iter().zip(&layout.pieces) {
        let moved = (truth.world_from_piece.translation.vector
            - start.world_from_piece.translation.vector)
            .norm();
        assert!(moved < 2e-4, "piece {} moved {moved} m", truth.id);
    }
}

#[test]
fn jaws_closed_before_reaching_a_piece_do_not_grasp_it() {
    let layout = layout(1);
    let mut sim = Sim::new(&layout, SimOptions::default()).unwrap();
    let p = layout.pieces[2].position();
    // Jaws stay closed (the start state) while the tool comes down onto the piece.
    run(&mut sim, down_at(&p, layout.reach.clearance_height_m));
    run(&mut sim, down_at(&p, layout.reach.grasp_height_m));
    run(&mut sim, ArmCommand::JawMoveJp(0.0));
    assert_eq!(sim.pieces()[2].state, PieceState::Free);
}
