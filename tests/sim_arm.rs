//! The arm controller against the dVRK's semantics: trapezoid durations (analytic), unreachable goals,
//! Cartesian moves in the world frame, servo setpoints and the jaw.

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use parsurg::kinematics::{tool_down_rotation, Psm};
use parsurg::world::arm::{ArmCommand, ArmController, OperatingState};

const DT: f64 = 0.001;

fn psm() -> Psm {
    let models = parsurg::models::models_dir(None);
    Psm::load(&parsurg::models::arm_file(&models, "PSM1")).unwrap()
}

/// An arm whose RCM is 0.15 m above the world origin, turned 30° about the vertical.
fn arm() -> ArmController {
    let world_from_rcm = Isometry3::from_parts(
        Translation3::new(0.05, -0.02, 0.15),
        UnitQuaternion::from_axis_angle(&Vector3::z_axis(), 30f64.to_radians()),
    );
    ArmController::new(
        "PSM1",
        psm(),
        world_from_rcm,
        [0.0, 0.0, 0.12, 0.0, 0.0, 0.0],
        0.0,
        10,
    )
}

/// Rest-to-rest time of one joint under a trapezoid: d/v + v/a, or 2√(d/a) when it never cruises.
fn trapezoid_s(d: f64, v: f64, a: f64) -> f64 {
    if d >= v * v / a {
        d / v + v / a
    } else {
        2.0 * (d / a).sqrt()
    }
}

/// Ticks until the arm is no longer busy.
fn run_until_idle(arm: &mut ArmController, max_ticks: usize) -> usize {
    for k in 0..max_ticks {
        if arm.operating_state() != OperatingState::Busy {
            return k;
        }
        arm.tick(DT, false);
    }
    panic!("still busy after {max_ticks} ticks");
}

#[test]
fn move_jp_lasts_what_the_trapezoid_profile_says() {
    let mut arm = arm();
    let limits = arm.psm().model().move_limits.clone();
    let goal = [0.5, -0.3, 0.22, 2.0, 0.0, 0.0];
    let start = *arm.joints();
    let expected = (0..6)
        .map(|j| {
            trapezoid_s(
                (goal[j] - start[j]).abs(),
                limits.velocity[j],
                limits.acceleration[j],
            )
        })
        .fold(0.0, f64::max);
    arm.command(&ArmCommand::MoveJp(goal));
    assert_eq!(arm.operating_state(), OperatingState::Busy);
    let ticks = run_until_idle(&mut arm, 10_000);
    let took = ticks as f64 * DT;
    assert!(
        (took - expected).abs() <= DT,
        "took {took} s, trapezoid says {expected} s"
    );
    assert_eq!(*arm.joints(), goal);
}

#[test]
fn joints_move_together_and_stop_together() {
    let mut arm = arm();
    let goal = [0.4, 0.0, 0.2, 0.0, 0.0, 0.0];
    arm.command(&ArmCommand::MoveJp(goal));
    let mut mid = None;
    let ticks = {
        let mut k = 0;
        while arm.operating_state() == OperatingState::Busy {
            arm.tick(DT, false);
            k += 1;
            if k == 300 {
                mid = Some(*arm.joints());
            }
        }
        k
    };
    let mid = mid.unwrap();
    // Both moving joints are part-way at the same time, neither already there.
    assert!(
        mid[0] > 0.0 && mid[0] < 0.4 && mid[2] > 0.12 && mid[2] < 0.2,
        "{mid:?}"
    );
    assert!(ticks > 300);
}

#[test]
fn unreachable_move_cp_faults_and_the_arm_holds_still() {
    let mut arm = arm();
    let before = *arm.joints();
    let far = Isometry3::from_parts(Translation3::new(0.05, -0.02, -0.5), tool_down_rotation());
    arm.command(&ArmCommand::MoveCp(far));
    assert_eq!(arm.operating_state(), OperatingState::Fault);
    let reason = arm.state().fault.unwrap();
    assert!(
        reason.contains("unreachable") || reason.contains("limit"),
        "{reason}"
    );
    for _ in 0..500 {
        arm.tick(DT, false);
    }
    assert_eq!(*arm.joints(), before);
    assert_eq!(arm.faults().len(), 1);
    // The next good command clears the fault.
    arm.command(&ArmCommand::MoveJp([0.1, 0.0, 0.12, 0.0, 0.0, 0.0]));
    assert_eq!(arm.operating_state(), OperatingState::Busy);
}

#[test]
fn move_cp_reaches_a_world_frame_goal() {
    let mut arm = arm();
    let rcm = arm.world_from_rcm().translation.vector;
    let goal = Isometry3::from_parts(
        Translation3::from(rcm + Vector3::new(0.02, 0.01, -0.12)),
        arm.world_from_rcm().rotation * tool_down_rotation(),
    );
    arm.command(&ArmCommand::MoveCp(goal));
    assert_eq!(
        arm.operating_state(),
        OperatingState::Busy,
        "{:?}",
        arm.state().fault
    );
    run_until_idle(&mut arm, 10_000);
    let reached = arm.state().measured_cp;
    assert!((reached.translation.vector - goal.translation.vector).norm() < 1e-6);
    assert!(reached.rotation.angle_to(&goal.rotation) < 1e-6);
}

#[test]
fn servo_jp_reaches_its_setpoint_within_one_control_period() {
    let mut arm = arm();
    let goal = [0.01, 0.005, 0.121, 0.0, 0.0, 0.0];
    arm.command(&ArmCommand::ServoJp(goal));
    assert_eq!(arm.operating_state(), OperatingState::Idle);
    for _ in 0..9 {
        arm.tick(DT, false);
    }
    assert_ne!(*arm.joints(), goal);
    arm.tick(DT, false);
    assert_eq!(*arm.joints(), goal);
}

#[test]
fn jaw_move_lasts_its_trapezoid_and_respects_limits() {
    let mut arm = arm();
    let limits = arm.psm().model().move_limits.clone();
    arm.command(&ArmCommand::JawMoveJp(0.8));
    let ticks = run_until_idle(&mut arm, 10_000);
    let expected = trapezoid_s(0.8, limits.jaw_velocity, limits.jaw_acceleration);
    assert!((ticks as f64 * DT - expected).abs() <= DT);
    assert_eq!(arm.jaw_rad(), 0.8);
    arm.command(&ArmCommand::JawMoveJp(3.0));
    assert_eq!(arm.operating_state(), OperatingState::Fault);
}

#[test]
fn a_halted_arm_does_not_advance() {
    let mut arm = arm();
    arm.command(&ArmCommand::MoveJp([0.3, 0.0, 0.12, 0.0, 0.0, 0.0]));
    for _ in 0..100 {
        arm.tick(DT, true);
    }
    assert_eq!(arm.joints()[0], 0.0);
    assert_eq!(arm.operating_state(), OperatingState::Busy);
}
