//! The coordination core against the real sim: predicted swept volumes contain the sim's own
//! instrument bodies along a motion; crossing motions that collide in the sim are separated by the
//! reservations and then do not collide; reservations that can never be granted are a deadlock.

use nalgebra::{Isometry3, Point3, Translation3};
use parsurg::kinematics::{tool_down_rotation, Psm};
use parsurg::skills::coordination::{
    ArmKinematics, ArmStart, Decision, Grant, InstrumentVolume, MotionGoal, PredictedMotion,
    Reservations, MARGIN_M,
};
use parsurg::world::arm::{ArmCommand, ArmController, OperatingState};
use parsurg::world::geometry::{body_poses, InstrumentBody};
use parsurg::world::sim::{CONTROL_PERIOD_UTIME, PHYSICS_DT_S, TICKS_PER_PERIOD};
use parsurg::world::{Layout, SceneConfig, Shape, Sim, SimOptions};

fn layout() -> Layout {
    let models = parsurg::models::models_dir(None);
    SceneConfig::load(&models.join("scenes/debridement.toml"))
        .unwrap()
        .layout(3)
        .unwrap()
}

fn kinematics(layout: &Layout) -> Vec<ArmKinematics> {
    layout
        .arms
        .iter()
        .map(|a| ArmKinematics::new(&a.name, Psm::load(&a.arm_file).unwrap(), a.world_from_rcm))
        .collect()
}

fn down_at(x: f64, y: f64, z: f64) -> Isometry3<f64> {
    Isometry3::from_parts(Translation3::new(x, y, z), tool_down_rotation())
}

/// What the executive knows of arm `i` now (the sim's servo is ideal: measured = setpoint).
fn start_of(sim: &Sim, i: usize) -> ArmStart {
    let arm = sim.arm(i);
    ArmStart {
        joints: *arm.joints(),
        jaw_setpoint_rad: arm.jaw_setpoint_rad(),
        jaw_measured_rad: arm.jaw_rad(),
    }
}

/// Points whose convex hull is the body: both rims of a cylinder, the corners of a box.
fn hull_points(shape: &Shape, pose: &Isometry3<f64>) -> Vec<Point3<f64>> {
    match shape {
        Shape::Cylinder {
            radius_m,
            half_height_m,
        } => (0..64)
            .flat_map(|k| {
                let a = k as f64 / 64.0 * std::f64::consts::TAU;
                [-1.0, 1.0].map(|s| {
                    pose * Point3::new(radius_m * a.cos(), radius_m * a.sin(), s * half_height_m)
                })
            })
            .collect(),
        Shape::Box { half_extents_m: h } => (0..8)
            .map(|k| {
                let s = |bit: usize| if k & bit == 0 { -1.0 } else { 1.0 };
                pose * Point3::new(s(1) * h.x, s(2) * h.y, s(4) * h.z)
            })
            .collect(),
        other => panic!("not an instrument shape: {other:?}"),
    }
}

/// How far `p` is outside every capsule of `v` (≤ 0: inside one).
fn outside_m(v: &InstrumentVolume, p: &Point3<f64>) -> f64 {
    v.capsules
        .iter()
        .map(|c| c.point_distance_m(p))
        .fold(f64::INFINITY, f64::min)
}

/// The sim's own bodies of arm `name` as it shows them (`Sim::visual_shapes` poses the collision
/// bodies).
fn sim_bodies(sim: &Sim, name: &str) -> Vec<(Shape, Isometry3<f64>)> {
    sim.visual_shapes()
        .into_iter()
        .filter(|v| v.name.starts_with(&format!("{name}/")))
        .map(|v| (v.shape, v.world_from_shape))
        .collect()
}

#[test]
fn predicted_volumes_contain_the_sims_bodies_at_every_control_period() {
    let layout = layout();
    let arms = kinematics(&layout);
    let mut sim = Sim::new(&layout, SimOptions::default()).unwrap();
    let goals = [
        MotionGoal::MoveCp(down_at(0.01, -0.02, 0.015)),
        MotionGoal::JawMoveJp(0.9),
        MotionGoal::MoveCp(down_at(-0.01, 0.02, 0.04)),
        MotionGoal::MoveJp([0.3, -0.2, 0.1, 0.5, 0.2, -0.1]),
    ];
    let mut periods = 0;
    for goal in goals {
        let predicted = arms[0].predict(&start_of(&sim, 0), &goal, "m").unwrap();
        let start = sim.utime();
        sim.command(
            "PSM1",
            match goal {
                MotionGoal::MoveCp(g) => ArmCommand::MoveCp(g),
                MotionGoal::MoveJp(q) => ArmCommand::MoveJp(q),
                MotionGoal::JawMoveJp(j) => ArmCommand::JawMoveJp(j),
            },
        )
        .unwrap();
        loop {
            sim.step().unwrap();
            periods += 1;
            let k = ((sim.utime() - start) / CONTROL_PERIOD_UTIME) as usize;
            let v = predicted.samples.get(k).unwrap_or(&predicted.end_hold);
            for (shape, pose) in sim_bodies(&sim, "PSM1") {
                for p in hull_points(&shape, &pose) {
                    let out = outside_m(v, &p);
                    assert!(out <= 1e-9, "t {} µs: {p} {out} m outside", sim.utime());
                }
            }
            // Not a loose bound: the capsules are the bodies' own axes (the same poses) and no
            // fatter than a few mm.
            let links = sim.arm(0).world_from_links();
            let exact = InstrumentVolume::from_links(
                links,
                parsurg::skills::coordination::JawRange::exact(sim.arm(0).jaw_rad()),
            );
            for (i, (c, e)) in v.capsules.iter().zip(&exact.capsules).enumerate() {
                let off = (c.a - e.a).norm().max((c.b - e.b).norm());
                // The jaws' capsules stand at the middle of the openings a jaw move may be at.
                let jaw_move = matches!(goal, MotionGoal::JawMoveJp(_)) && i >= 3;
                assert!(
                    off < 1e-9 || jaw_move,
                    "t {} µs capsule {i}: {off} m off",
                    sim.utime()
                );
                assert!(c.radius_m - e.radius_m < 0.004, "{c:?}");
            }
            if sim.arm_state(0).operating_state != OperatingState::Busy {
                break;
            }
        }
        assert_eq!(sim.arm_state(0).fault, None);
        assert_eq!(
            (sim.utime() - start) as f64 * 1e-6,
            predicted.window_utime() as f64 * 1e-6,
            "the motion lasts the predicted periods"
        );
        assert_eq!(*sim.arm(0).joints(), predicted.end.joints);
    }
    assert!(periods > 100, "{periods}");
}

#[test]
fn each_sample_covers_the_half_period_around_it_tick_by_tick() {
    // The sim's own controller, ticked at its 1 ms physics rate: every tick's bodies lie inside the
    // sample nearest in time.
    let layout = layout();
    let arms = kinematics(&layout);
    let placement = &layout.arms[0];
    let q0 = [0.0, 0.0, 0.08, 0.0, 0.0, 0.0];
    let mut arm = ArmController::new(
        "PSM1",
        Psm::load(&placement.arm_file).unwrap(),
        placement.world_from_rcm,
        q0,
        0.0,
        TICKS_PER_PERIOD,
    );
    let from = ArmStart {
        joints: q0,
        jaw_setpoint_rad: 0.0,
        jaw_measured_rad: 0.0,
    };
    let goal = down_at(-0.02, 0.03, 0.01);
    let predicted = arms[0]
        .predict(&from, &MotionGoal::MoveCp(goal), "m")
        .unwrap();
    arm.command(&ArmCommand::MoveCp(goal));
    let mut worst: f64 = f64::NEG_INFINITY;
    for tick in 1..=(predicted.samples.len() as u64 * TICKS_PER_PERIOD) {
        arm.tick(PHYSICS_DT_S, false);
        let k = ((tick + TICKS_PER_PERIOD / 2) / TICKS_PER_PERIOD) as usize;
        let v = predicted.samples.get(k).unwrap_or(&predicted.end_hold);
        let jaw = arm.jaw_rad();
        let poses = body_poses(arm.update_link_frames(), jaw);
        for (body, pose) in InstrumentBody::ALL.iter().zip(&poses) {
            for p in hull_points(&body.visual_shape(), pose) {
                worst = worst.max(outside_m(v, &p));
            }
        }
    }
    assert!(worst <= 1e-9, "a body is {worst} m outside its sample");
}

/// Runs both arms' motions in the sim, each applied at its start (µs), until all have ended.
fn run(sim: &mut Sim, schedule: &[(&str, i64, ArmCommand)]) {
    let last = schedule.iter().map(|s| s.1).max().unwrap();
    loop {
        for (arm, start, command) in schedule {
            if sim.utime() == *start {
                sim.command(arm, command.clone()).unwrap();
            }
        }
        sim.step().unwrap();
        let busy = (0..2).any(|i| sim.arm_state(i).operating_state == OperatingState::Busy);
        if sim.utime() > last && !busy {
            break;
        }
        assert!(sim.time_s() < 20.0);
    }
    for i in 0..2 {
        assert_eq!(sim.arm_state(i).fault, None);
    }
}

fn granted(d: Decision) -> Grant {
    match d {
        Decision::Granted(g) => g,
        Decision::Blocked(b) => panic!("blocked: {b:?}"),
    }
}

/// PSM1 goes to the middle and back to its side; PSM2 goes to the middle.
fn crossing() -> (Vec<ArmKinematics>, [Isometry3<f64>; 3]) {
    let layout = layout();
    (
        kinematics(&layout),
        [
            down_at(0.0, -0.01, 0.02),
            down_at(0.035, -0.01, 0.03),
            down_at(0.0, -0.01, 0.02),
        ],
    )
}

#[test]
fn crossing_motions_that_collide_in_the_sim_are_delayed_apart() {
    let (arms, [p1_in, p1_out, p2_in]) = crossing();
    let sim_new = || Sim::new(&layout(), SimOptions::default()).unwrap();

    // Predicted from the arms' start, as the executive would before sending anything.
    let sim = sim_new();
    let s1 = start_of(&sim, 0);
    let s2 = start_of(&sim, 1);
    let a1 = arms[0]
        .predict(&s1, &MotionGoal::MoveCp(p1_in), "to middle")
        .unwrap();
    let a2 = arms[0]
        .predict(&a1.end, &MotionGoal::MoveCp(p1_out), "back out")
        .unwrap();
    let b1 = arms[1]
        .predict(&s2, &MotionGoal::MoveCp(p2_in), "to middle")
        .unwrap();

    // Uncoordinated: PSM2 starts with PSM1 and the sim reports a collision.
    let mut naive = sim_new();
    let a2_at = a1.window_utime();
    run(
        &mut naive,
        &[
            ("PSM1", 0, ArmCommand::MoveCp(p1_in)),
            ("PSM1", a2_at, ArmCommand::MoveCp(p1_out)),
            ("PSM2", 0, ArmCommand::MoveCp(p2_in)),
        ],
    );
    assert!(!naive.collisions().is_empty(), "the crossing must collide");

    let mut r = Reservations::new(MARGIN_M);
    r.add_arm("PSM1", arms[0].hold(&s1), "home").unwrap();
    r.add_arm("PSM2", arms[1].hold(&s2), "home").unwrap();
    let g1 = granted(r.request(&a1, 0).unwrap());
    let g2 = granted(r.request(&a2, g1.end_utime).unwrap());
    let g3 = granted(r.request(&b1, 0).unwrap());
    assert_eq!((g1.delay_utime, g2.delay_utime), (0, 0));
    eprintln!(
        "PSM1 in {:?}..{}, out ..{}; PSM2 delayed {} ms; naive collisions {}",
        g1.start_utime,
        g1.end_utime,
        g2.end_utime,
        g3.delay_utime / 1000,
        naive.collisions().len()
    );
    assert!(g3.delay_utime > 0, "PSM2 must wait: {g3:?}");
    assert!(
        g3.start_utime < g2.end_utime,
        "but not for PSM1's whole motion: {g3:?} {g2:?}"
    );

    let mut coordinated = sim_new();
    run(
        &mut coordinated,
        &[
            ("PSM1", g1.start_utime, ArmCommand::MoveCp(p1_in)),
            ("PSM1", g2.start_utime, ArmCommand::MoveCp(p1_out)),
            ("PSM2", g3.start_utime, ArmCommand::MoveCp(p2_in)),
        ],
    );
    assert!(
        coordinated.collisions().is_empty(),
        "{:?}",
        coordinated.collisions()
    );
    // Both got where they were sent.
    let tip = |sim: &Sim, i: usize| sim.arm_state(i).measured_cp.translation.vector;
    assert!((tip(&coordinated, 0) - p1_out.translation.vector).norm() < 1e-6);
    assert!((tip(&coordinated, 1) - p2_in.translation.vector).norm() < 1e-6);
    // The schedule is also clear in the prediction's own terms, with room: a delay one period
    // shorter is not granted.
    let closest = min_distance(
        &[(&a1, g1.start_utime), (&a2, g2.start_utime)],
        &[(&b1, g3.start_utime)],
    );
    eprintln!("closest predicted approach {:.2} mm", closest * 1e3);
    assert!(closest >= MARGIN_M, "{closest}");
    let early = min_distance(
        &[(&a1, g1.start_utime), (&a2, g2.start_utime)],
        &[(&b1, g3.start_utime - CONTROL_PERIOD_UTIME)],
    );
    assert!(early < MARGIN_M, "{early}");
}

/// Least distance between the two arms' predicted volumes over a schedule of motions (each arm's
/// motions in order, holding between and after).
fn min_distance(one: &[(&PredictedMotion, i64)], two: &[(&PredictedMotion, i64)]) -> f64 {
    let at = |plan: &[(&PredictedMotion, i64)], t: i64| -> InstrumentVolume {
        let mut v = plan[0].0.start_hold;
        for (m, s) in plan {
            if t >= *s {
                let k = ((t - s) / CONTROL_PERIOD_UTIME) as usize;
                v = *m.samples.get(k).unwrap_or(&m.end_hold);
            }
        }
        v
    };
    let end = one
        .iter()
        .chain(two)
        .map(|(m, s)| s + m.window_utime())
        .max()
        .unwrap();
    (0..=end / CONTROL_PERIOD_UTIME + 1)
        .map(|k| k * CONTROL_PERIOD_UTIME)
        .map(|t| at(one, t).distance_m(&at(two, t)))
        .fold(f64::INFINITY, f64::min)
}

#[test]
fn reservations_that_can_never_be_granted_are_a_deadlock_naming_arms_and_motions() {
    let (arms, [middle, _, _]) = crossing();
    let sim = Sim::new(&layout(), SimOptions::default()).unwrap();
    let (s1, s2) = (start_of(&sim, 0), start_of(&sim, 1));
    let mut r = Reservations::new(MARGIN_M);
    r.add_arm("PSM1", arms[0].hold(&s1), "home").unwrap();
    r.add_arm("PSM2", arms[1].hold(&s2), "home").unwrap();
    // PSM1 parks in the middle and is done; PSM2 is sent to the same place.
    let park = arms[0]
        .predict(&s1, &MotionGoal::MoveCp(middle), "park in middle")
        .unwrap();
    granted(r.request(&park, 0).unwrap());
    r.finish("PSM1").unwrap();
    let b = arms[1]
        .predict(&s2, &MotionGoal::MoveCp(middle), "to middle")
        .unwrap();
    let Decision::Blocked(blocked) = r.request(&b, 0).unwrap() else {
        panic!("PSM2 cannot end inside PSM1's instrument")
    };
    assert_eq!(blocked.by.len(), 1);
    assert_eq!(blocked.by[0].arm, "PSM1");
    let d = r.deadlock().expect("a deadlock");
    assert_eq!(
        d.to_string(),
        "deadlock: PSM2's `to middle` waits for PSM1 (holding after `park in middle`)"
    );

    // A waits-for cycle: each arm is sent where the other stands.
    let mut r = Reservations::new(MARGIN_M);
    r.add_arm("PSM1", arms[0].hold(&s1), "home").unwrap();
    r.add_arm("PSM2", arms[1].hold(&s2), "home").unwrap();
    let (left, right) = (down_at(-0.025, 0.0, 0.02), down_at(0.025, 0.0, 0.02));
    let p1 = arms[0]
        .predict(&s1, &MotionGoal::MoveCp(right), "to right")
        .unwrap();
    let p2 = arms[1]
        .predict(&s2, &MotionGoal::MoveCp(left), "to left")
        .unwrap();
    granted(r.request(&p1, 0).unwrap());
    granted(r.request(&p2, 0).unwrap());
    let swap1 = arms[0]
        .predict(&p1.end, &MotionGoal::MoveCp(left), "swap to left")
        .unwrap();
    let swap2 = arms[1]
        .predict(&p2.end, &MotionGoal::MoveCp(right), "swap to right")
        .unwrap();
    assert!(matches!(
        r.request(&swap1, 0).unwrap(),
        Decision::Blocked(_)
    ));
    assert!(matches!(
        r.request(&swap2, 0).unwrap(),
        Decision::Blocked(_)
    ));
    let d = r.deadlock().expect("a waits-for cycle");
    let text = d.to_string();
    assert!(
        text.contains("PSM1's `swap to left` waits for PSM2 (holding after `to left`)"),
        "{text}"
    );
    assert!(
        text.contains("PSM2's `swap to right` waits for PSM1 (holding after `to right`)"),
        "{text}"
    );
}

/// Two arms standing side by side over the bowl, each about to open its jaw into the other: a
/// waits-for cycle of two jaw moves. The yield takes PSM2 out of the way, brings it back to where it
/// stood (joint space) and only then opens its jaw — a piece is dropped where the plan dropped it,
/// never at the yield target.
#[test]
fn a_jaw_move_that_yields_comes_back_before_it_acts() {
    use parsurg::arm_api::ArmCommand as Command;
    use parsurg::skills::coordination::gate::{GatedCommand, MotionGate};

    let layout = layout();
    let arms = kinematics(&layout);
    let sim = Sim::new(&layout, SimOptions::default()).unwrap();
    let home = [start_of(&sim, 0), start_of(&sim, 1)];
    let open = MotionGoal::JawMoveJp(1.0);
    let clashes = |m: &PredictedMotion, other: &InstrumentVolume| {
        m.samples.iter().any(|v| !v.clear_of(other, MARGIN_M))
    };
    // The closest spacing at which the closed instruments stand clear but either opening jaw would
    // meet the other instrument.
    let (e1, e2) = (0..60)
        .find_map(|k| {
            let d = 0.004 + k as f64 * 0.0002;
            let to = |i: usize, x: f64| {
                arms[i]
                    .predict(&home[i], &MotionGoal::MoveCp(down_at(x, 0.022, 0.04)), "in")
                    .unwrap()
                    .end
            };
            let (e1, e2) = (to(0, d / 2.0), to(1, -d / 2.0));
            let (h1, h2) = (arms[0].hold(&e1), arms[1].hold(&e2));
            let o1 = arms[0].predict(&e1, &open, "open").unwrap();
            let o2 = arms[1].predict(&e2, &open, "open").unwrap();
            (h1.clear_of(&h2, MARGIN_M) && clashes(&o1, &h2) && clashes(&o2, &h1))
                .then_some((e1, e2))
        })
        .expect("a spacing where only the opening jaws meet");

    let mut gate = MotionGate::new(MARGIN_M);
    let mut fresh = kinematics(&layout).into_iter();
    gate.add_arm(fresh.next().unwrap(), e1);
    gate.add_arm(fresh.next().unwrap(), e2);
    let measured = |arm: &str| Some(if arm == "PSM1" { e1 } else { e2 });
    let jaw = |arm: &str, id: i64| GatedCommand {
        action_id: id as u64,
        label: format!("jaw {arm} open"),
        command_id: id,
        command: Command::JawMoveJp(1.0),
    };
    gate.submit(0, "PSM1", jaw("PSM1", 1), measured);
    gate.submit(0, "PSM2", jaw("PSM2", 2), measured);
    assert!(gate.take_due().is_empty(), "both jaws must be held");
    assert!(gate.deadlock().is_some(), "a waits-for cycle");
    let away = GatedCommand {
        action_id: 0,
        label: "move PSM2 home".into(),
        command_id: 3,
        command: Command::MoveCp(down_at(-0.045, 0.0, 0.06)),
    };
    assert!(gate.detour(0, "PSM2", away, 4, measured));

    // PSM1, once its jaw is open, goes on to its next piece (as a plan would), which lets PSM2 back.
    let next = GatedCommand {
        action_id: 5,
        label: "move PSM1 above_piece".into(),
        command_id: 5,
        command: Command::MoveCp(down_at(0.03, -0.01, 0.04)),
    };
    let mut sent: Vec<(String, GatedCommand, i64)> = Vec::new();
    let mut t = 0;
    let mut moved_on = false;
    while t < 20_000_000 && sent.len() < 5 {
        gate.tick(t, measured);
        sent.extend(gate.take_due().into_iter().map(|(a, c)| (a, c, t)));
        if !moved_on && sent.iter().any(|(_, c, _)| c.command_id == 1) {
            gate.submit(t, "PSM1", next.clone(), measured);
            moved_on = true;
        }
        t += CONTROL_PERIOD_UTIME;
    }
    let psm2: Vec<_> = sent.iter().filter(|(a, ..)| a == "PSM2").collect();
    let ids: Vec<i64> = psm2.iter().map(|(_, c, _)| c.command_id).collect();
    assert_eq!(ids, [3, 4, 2], "away, back, then the jaw: {sent:?}");
    assert_eq!(
        psm2[1].1.command,
        Command::MoveJp(e2.joints),
        "back to its own joints"
    );
    assert!(psm2[1]
        .1
        .label
        .contains("back to where `jaw PSM2 open` starts"));
    // PSM1 opens while PSM2 is away, before PSM2 is back.
    let psm1_open = sent
        .iter()
        .find(|(a, ..)| a == "PSM1")
        .expect("PSM1's jaw is sent")
        .2;
    assert!(psm1_open < psm2[1].2, "{sent:?}");
}

/// A finished arm standing where another must go makes way: PSM1 has finished in the middle,
/// PSM2's move there is blocked (a deadlock, waiting on a finished arm) until the gate moves PSM1
/// out (`make_way`); then PSM2's move is granted and sent, and in the sim the two do not collide.
#[test]
fn a_finished_arm_makes_way_and_the_waiting_motion_follows() {
    use parsurg::arm_api::ArmCommand as Command;
    use parsurg::skills::coordination::gate::{GateEvent, GatedCommand, MotionGate};

    let (arms, [middle, out, p2_in]) = crossing();
    let mut sim = Sim::new(&layout(), SimOptions::default()).unwrap();
    // PSM1 first goes to the middle (in the sim, uncoordinated: PSM2 stays home).
    run(&mut sim, &[("PSM1", 0, ArmCommand::MoveCp(middle))]);
    let at = [start_of(&sim, 0), start_of(&sim, 1)];

    let mut gate = MotionGate::new(MARGIN_M);
    for (k, a) in arms.into_iter().zip(at) {
        gate.add_arm(k, a);
    }
    let measured = |arm: &str| Some(if arm == "PSM1" { at[0] } else { at[1] });
    gate.finish("PSM1");
    assert!(gate.is_finished("PSM1"));
    let go = GatedCommand {
        action_id: 7,
        label: "move PSM2 above_bowl".into(),
        command_id: 7,
        command: Command::MoveCp(p2_in),
    };
    let t0 = sim.utime();
    gate.submit(t0, "PSM2", go, measured);
    assert!(gate.take_due().is_empty(), "PSM2 must be held");
    let d = gate.deadlock().expect("waiting on a finished arm");
    assert!(
        d.to_string()
            .contains("PSM2's `move PSM2 above_bowl` waits for PSM1"),
        "{d}"
    );
    let away = GatedCommand {
        action_id: 0,
        label: "move PSM1 home".into(),
        command_id: 8,
        command: Command::MoveCp(out),
    };
    // Only a finished arm makes way.
    assert!(!gate.make_way(t0, "PSM2", away.clone(), "x", measured));
    assert!(gate.make_way(t0, "PSM1", away, "PSM2's `move PSM2 above_bowl`", measured));
    assert!(gate.is_finished("PSM1"), "it stays finished");
    let events = gate.take_events();
    assert!(
        events
            .iter()
            .any(|e| matches!(e, GateEvent::Held { arm, reason, .. }
            if arm == "PSM1" && reason.starts_with("makes way for PSM2's"))),
        "{events:?}"
    );

    let mut sent: Vec<(String, i64, i64)> = Vec::new();
    let mut t = t0;
    while t < t0 + 20_000_000 && sent.len() < 2 {
        gate.tick(t, measured);
        sent.extend(
            gate.take_due()
                .into_iter()
                .map(|(a, c)| (a, c.command_id, t)),
        );
        t += CONTROL_PERIOD_UTIME;
    }
    assert_eq!(sent.len(), 2, "{sent:?}");
    assert_eq!((sent[0].0.as_str(), sent[0].1), ("PSM1", 8));
    assert_eq!((sent[1].0.as_str(), sent[1].1), ("PSM2", 7));
    assert!(gate.deadlock().is_none());
    // PSM2 does not wait for the whole of PSM1's move out.
    let out_window = arms_window(&at[0], out);
    assert!(sent[1].2 < sent[0].2 + out_window, "{sent:?} {out_window}");

    let schedule: Vec<(&str, i64, ArmCommand)> = vec![
        ("PSM1", sent[0].2, ArmCommand::MoveCp(out)),
        ("PSM2", sent[1].2, ArmCommand::MoveCp(p2_in)),
    ];
    run(&mut sim, &schedule);
    assert!(sim.collisions().is_empty(), "{:?}", sim.collisions());
}

/// How long PSM1's move from `from` to `to` runs (its predicted window).
fn arms_window(from: &ArmStart, to: Isometry3<f64>) -> i64 {
    kinematics(&layout())[0]
        .predict(from, &MotionGoal::MoveCp(to), "window")
        .unwrap()
        .window_utime()
}

/// A request blocked for [`PATIENCE_UTIME`] gets priority: PSM1 stands in the middle where PSM2
/// must go, and asks for another motion that would leave it there; before the patience runs out it
/// is granted as asked (PSM2 stays blocked), after it PSM1 first steps aside (its place on its own
/// side), PSM2's motion is granted at once (PSM1's own motion waits for it), and in the sim the two
/// motions do not collide.
#[test]
fn an_arm_that_starves_another_steps_aside_for_it() {
    use parsurg::arm_api::ArmCommand as Command;
    use parsurg::skills::coordination::gate::{
        GateEvent, GatedCommand, MotionGate, PATIENCE_UTIME,
    };

    let (_, [middle, out, p2_in]) = crossing();
    let still_middle = down_at(0.0, -0.012, 0.025);
    let mut sim = Sim::new(&layout(), SimOptions::default()).unwrap();
    run(&mut sim, &[("PSM1", 0, ArmCommand::MoveCp(middle))]);
    let at = [start_of(&sim, 0), start_of(&sim, 1)];
    let measured = |arm: &str| Some(if arm == "PSM1" { at[0] } else { at[1] });
    let t0 = sim.utime();
    let go = GatedCommand {
        action_id: 7,
        label: "move PSM2 above_bowl".into(),
        command_id: 7,
        command: Command::MoveCp(p2_in),
    };
    let next = GatedCommand {
        action_id: 8,
        label: "move PSM1 above_piece".into(),
        command_id: 8,
        command: Command::MoveCp(still_middle),
    };
    let gate_at = |asked: i64| {
        let mut gate = MotionGate::new(MARGIN_M);
        for (k, a) in kinematics(&layout()).into_iter().zip(at) {
            gate.add_arm(k, a);
        }
        gate.set_step_aside(
            "PSM1",
            vec![("move PSM1 clear_of_bowl".into(), Command::MoveCp(out))],
        );
        gate.submit(t0, "PSM2", go.clone(), measured);
        let mut t = t0;
        while t < asked {
            gate.tick(t, measured);
            assert!(gate.take_due().is_empty(), "PSM2 is blocked, PSM1 idle");
            t += CONTROL_PERIOD_UTIME;
        }
        gate.submit(asked, "PSM1", next.clone(), measured);
        gate
    };

    // Not yet patient enough: PSM1 moves as asked, PSM2 still waits.
    let mut early = gate_at(t0 + PATIENCE_UTIME - CONTROL_PERIOD_UTIME);
    let due: Vec<i64> = early.take_due().iter().map(|(_, c)| c.command_id).collect();
    assert_eq!(due, [8]);
    assert!(early.is_blocked(7));

    let asked = t0 + PATIENCE_UTIME;
    let mut gate = gate_at(asked);
    let events = gate.take_events();
    assert!(
        events.iter().any(|e| matches!(e, GateEvent::Held { arm, reason, .. }
            if arm == "PSM1" && reason.starts_with(
                "steps aside: `move PSM1 clear_of_bowl` first, for PSM2's `move PSM2 above_bowl`"))),
        "{events:?}"
    );
    let mut sent: Vec<(String, GatedCommand, i64)> = Vec::new();
    let mut t = asked;
    while t < asked + 5_000_000 {
        gate.tick(t, measured);
        sent.extend(gate.take_due().into_iter().map(|(a, c)| (a, c, t)));
        t += CONTROL_PERIOD_UTIME;
    }
    let order: Vec<(&str, i64)> = sent
        .iter()
        .map(|(a, c, _)| (a.as_str(), c.command_id))
        .collect();
    assert_eq!(order.len(), 2, "{order:?}");
    assert_eq!(order[0].0, "PSM1");
    assert!(
        order[0].1 >= 1 << 48,
        "the aside is the gate's own command: {order:?}"
    );
    assert_eq!(sent[0].1.command, Command::MoveCp(out));
    assert_eq!(order[1], ("PSM2", 7));
    // PSM2 goes without waiting for the whole aside; PSM1's own motion now waits for PSM2 (which
    // stays in the middle here).
    assert!(
        sent[1].2 < sent[0].2 + arms_window(&at[0], out),
        "{order:?}"
    );
    assert!(gate.is_blocked(8));

    let schedule: Vec<(&str, i64, ArmCommand)> = sent
        .iter()
        .map(|(a, c, t)| {
            let Command::MoveCp(pose) = c.command else {
                panic!("{c:?}")
            };
            (a.as_str(), *t, ArmCommand::MoveCp(pose))
        })
        .collect();
    run(&mut sim, &schedule);
    assert!(sim.collisions().is_empty(), "{:?}", sim.collisions());
}
