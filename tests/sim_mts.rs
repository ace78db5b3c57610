//! The suturing world end to end: PSM1 drives its needle along throw 1's circle (servo_cp, one setpoint
//! per control period) until the tip is out, lets go, regrasps near the tip and draws it out: one throw.

use nalgebra::Isometry3;
use parsurg::world::arm::{ArmCommand, OperatingState};
use parsurg::world::layout::jaw_from_needle;
use parsurg::world::{Layout, NeedleStatus, SceneConfig, Sim, SimOptions, ThrowArc};

fn layout(seed: u64) -> Layout {
    let models = parsurg::models::models_dir(None);
    SceneConfig::load(&models.join("scenes/mts.toml"))
        .unwrap()
        .layout(seed)
        .unwrap()
}

fn run(sim: &mut Sim, command: ArmCommand) {
    sim.command("PSM1", command).unwrap();
    sim.step().unwrap();
    while sim.arm_state(0).operating_state == OperatingState::Busy {
        sim.step().unwrap();
    }
    assert_eq!(sim.arm_state(0).fault, None);
}

/// Streams tool-tip setpoints that carry the needle (held by `grasp`) along `arc` from `from` to `to`.
fn drive(sim: &mut Sim, arc: &ThrowArc, grasp: &Isometry3<f64>, from: f64, to: f64) {
    let steps = ((to - from).abs() / 0.01).ceil() as usize;
    for k in 0..=steps {
        let p = from + (to - from) * k as f64 / steps as f64;
        let tip = arc.needle_pose(p) * grasp.inverse();
        sim.command("PSM1", ArmCommand::ServoCp(tip)).unwrap();
        sim.step().unwrap();
        assert_eq!(sim.arm_state(0).fault, None, "at progress {p}");
    }
    // Let the last setpoint settle.
    sim.step().unwrap();
}

#[test]
fn a_scripted_throw_completes() {
    let layout = layout(1);
    let mut sim = Sim::new(&layout, SimOptions::default()).unwrap();
    let needle = &layout.needles[0];
    assert_eq!(needle.held_by, "PSM1");
    assert_eq!(sim.needles()[0].held_by, Some(0));
    let arc = layout.throws[0].arc(needle.radius_m).unwrap();
    let grasp = needle.jaw_from_needle;

    // Bring the needle onto throw 1's circle, tip just above the entry point.
    run(
        &mut sim,
        ArmCommand::MoveCp(arc.needle_pose(-0.3) * grasp.inverse()),
    );
    assert_eq!(sim.needles()[0].status, NeedleStatus::Grasped);
    let out = arc.tip_out_rad() + 0.6;
    drive(&mut sim, &arc, &grasp, -0.3, out);
    assert_eq!(sim.needles()[0].status, NeedleStatus::Through { throw: 0 });
    assert_eq!(sim.throws_completed(), 0);

    // Let go: the tissue holds the needle still while the arm moves away.
    run(&mut sim, ArmCommand::JawMoveJp(0.6));
    assert_eq!(
        sim.needles()[0].status,
        NeedleStatus::ReleasedInTissue { throw: 0 }
    );
    let held_at = sim.needles()[0].world_from_needle;

    // Regrasp near the tip, on the exit side, and draw the needle out along its circle.
    // Turned half a turn about the jaws' axis (the two jaws are alike), which leaves the roll joint
    // room for the draw-out.
    let half_turn = nalgebra::UnitQuaternion::from_axis_angle(
        &nalgebra::Vector3::z_axis(),
        std::f64::consts::PI,
    );
    let near_tip = Isometry3::from_parts(nalgebra::Translation3::identity(), half_turn)
        * jaw_from_needle(needle.radius_m, 165.0, 0.007, -1.0);
    run(
        &mut sim,
        ArmCommand::MoveCp(arc.needle_pose(out) * near_tip.inverse()),
    );
    assert_eq!(sim.needles()[0].world_from_needle, held_at);
    run(&mut sim, ArmCommand::JawMoveJp(0.0));
    assert_eq!(sim.needles()[0].held_by, Some(0));
    drive(&mut sim, &arc, &near_tip, out, arc.drawn_out_rad() + 0.1);
    assert_eq!(sim.needles()[0].status, NeedleStatus::DrawnOut { throw: 0 });
    assert_eq!(sim.throws_completed(), 1);
}

#[test]
fn a_needle_that_misses_the_entry_point_completes_nothing() {
    let layout = layout(1);
    let mut sim = Sim::new(&layout, SimOptions::default()).unwrap();
    let needle = &layout.needles[0];
    let arc = layout.throws[0].arc(needle.radius_m).unwrap();
    let grasp = needle.jaw_from_needle;
    // The same motion 4 mm to the side of the throw's plane.
    let side = nalgebra::Translation3::from(
        arc.world_from_circle.rotation * nalgebra::Vector3::z() * 0.004,
    );
    let shifted = |p: f64| side * arc.needle_pose(p) * grasp.inverse();
    run(&mut sim, ArmCommand::MoveCp(shifted(-0.3)));
    for k in 0..=200 {
        let p = -0.3 + (arc.drawn_out_rad() + 0.4) * k as f64 / 200.0;
        sim.command("PSM1", ArmCommand::ServoCp(shifted(p)))
            .unwrap();
        sim.step().unwrap();
    }
    assert_eq!(sim.needles()[0].status, NeedleStatus::Grasped);
    assert!(sim.throw_events().is_empty(), "{:?}", sim.throw_events());
    assert_eq!(sim.throws_completed(), 0);
}
