use nalgebra::{Isometry3, Translation3};
use parsurg::kinematics::tool_down_rotation;
use parsurg::world::arm::ArmCommand;
use parsurg::world::{SceneConfig, Sim, SimOptions};
fn main() {
    let scene = SceneConfig::load(std::path::Path::new("models/scenes/debridement.toml")).unwrap();
    let layout = scene.layout(1).unwrap();
    let mut sim = Sim::new(&layout, SimOptions::default()).unwrap();
    let target = layout
        .pieces
        .iter()
        .map(|p| p.position())
        .collect::<Vec<_>>();
    for (k, p) in target.iter().enumerate() {
        println!("piece {k} {:?}", p);
    }
    let k: usize = std::env::args().nth(1).unwrap().parse().unwrap();
    let p = target[k];
    let go = |sim: &mut Sim, cmd: ArmCommand| {
        sim.command("PSM1", cmd).unwrap();
        for _ in 0..150 {
            sim.step().unwrap();
        }
    };
    go(&mut sim, ArmCommand::JawMoveJp(1.0));
    if let Some(first) = std::env::args().nth(2) {
        let f: usize = first.parse().unwrap();
        let q = target[f];
        go(
            &mut sim,
            ArmCommand::MoveCp(Isometry3::from_parts(
                Translation3::new(q.x, q.y, 0.04),
                tool_down_rotation(),
            )),
        );
        go(
            &mut sim,
            ArmCommand::MoveCp(Isometry3::from_parts(
                Translation3::new(q.x, q.y, 0.011),
                tool_down_rotation(),
            )),
        );
        go(&mut sim, ArmCommand::JawMoveJp(0.0));
        println!("first jaw {}", sim.arm_state(0).jaw_measured_rad);
        go(
            &mut sim,
            ArmCommand::MoveCp(Isometry3::from_parts(
                Translation3::new(q.x, q.y, 0.04),
                tool_down_rotation(),
            )),
        );
        go(
            &mut sim,
            ArmCommand::MoveCp(Isometry3::from_parts(
                Translation3::new(0.0, 0.024, 0.04),
                tool_down_rotation(),
            )),
        );
        go(&mut sim, ArmCommand::JawMoveJp(1.0));
        println!("in bowl {}", sim.pieces_in_bowl());
    }
    go(
        &mut sim,
        ArmCommand::MoveCp(Isometry3::from_parts(
            Translation3::new(p.x, p.y, 0.04),
            tool_down_rotation(),
        )),
    );
    go(
        &mut sim,
        ArmCommand::MoveCp(Isometry3::from_parts(
            Translation3::new(p.x, p.y, 0.011),
            tool_down_rotation(),
        )),
    );
    let s = sim.arm_state(0);
    println!(
        "tip {:?} state {:?} fault {:?}",
        s.measured_cp.translation.vector, s.operating_state, s.fault
    );
    let tip = s.measured_cp;
    for t in &sim.pieces() {
        let c = tip.inverse_transform_point(&t.world_from_piece.translation.vector.into());
        if c.coords.norm() < 0.02 {
            println!(
                "piece {} in tip frame {:?} rot {:?}",
                t.id,
                c,
                t.world_from_piece.rotation.euler_angles()
            );
        }
    }
    go(&mut sim, ArmCommand::JawMoveJp(0.0));
    let s = sim.arm_state(0);
    println!("jaw {} state {:?}", s.jaw_measured_rad, s.operating_state);
    for t in sim.pieces() {
        println!(
            "{} {:?} {:?}",
            t.id, t.state, t.world_from_piece.translation.vector
        );
    }
}
