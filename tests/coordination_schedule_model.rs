//! The schedule's task model against the sim's own arm controller: the periods the model's timing
//! gives each move of a piece's cycle are the ones the controller runs, and it ends at the same
//! joints. (Here, not beside the model: the skills do not name the sim's internals.)

use parsurg::arm_api::{
    start_joints, ArmCommand, OperatingState, HOME_JOINTS, PHYSICS_DT_S, TICKS_PER_PERIOD,
};
use parsurg::kinematics::Psm;
use parsurg::skills::coordination::{ArmKinematics, ArmStart, MotionGoal};
use parsurg::skills::sim_skills::{pose_at_height, SkillParams, JAW_CLOSED_RAD, JAW_OPEN_RAD};
use parsurg::world::arm::ArmController;
use parsurg::world::SceneConfig;

#[test]
fn the_predicted_periods_are_the_controllers() {
    let models = parsurg::models::models_dir(None);
    let config = SceneConfig::load(&models.join("scenes/debridement.toml")).unwrap();
    let layout = config.layout(1).unwrap();
    let params = SkillParams::from_scene(&config, &layout);
    let a = &layout.arms[0];
    let psm = Psm::load(&a.arm_file).unwrap();
    let q0 = start_joints(
        &psm,
        &a.world_from_rcm,
        a.world_from_home.as_ref(),
        &HOME_JOINTS,
    )
    .unwrap();
    let kin = ArmKinematics::new(&a.name, Psm::load(&a.arm_file).unwrap(), a.world_from_rcm);
    let mut controller =
        ArmController::new(&a.name, psm, a.world_from_rcm, q0, 0.0, TICKS_PER_PERIOD);
    let mut at = ArmStart {
        joints: q0,
        jaw_setpoint_rad: 0.0,
        jaw_measured_rad: 0.0,
    };
    let p = layout.pieces[0].position();
    let goals = [
        MotionGoal::JawMoveJp(JAW_OPEN_RAD),
        MotionGoal::MoveCp(pose_at_height(0.0, &p, params.clearance_height_m)),
        MotionGoal::MoveCp(pose_at_height(0.0, &p, params.grasp_height_m)),
        MotionGoal::JawMoveJp(JAW_CLOSED_RAD),
        MotionGoal::MoveCp(pose_at_height(0.0, &p, params.clearance_height_m)),
    ];
    for goal in goals {
        let t = kin.timing(&at, &goal, "test").unwrap();
        controller.command(&match goal {
            MotionGoal::MoveCp(g) => ArmCommand::MoveCp(g),
            MotionGoal::JawMoveJp(r) => ArmCommand::JawMoveJp(r),
            MotionGoal::MoveJp(q) => ArmCommand::MoveJp(q),
        });
        let mut ticks = 0u64;
        while controller.operating_state() == OperatingState::Busy {
            controller.tick(PHYSICS_DT_S, false);
            ticks += 1;
            assert!(ticks < 100_000);
        }
        assert_eq!(ticks.div_ceil(TICKS_PER_PERIOD), t.periods, "{goal:?}");
        let q = controller.joints();
        for (i, (a, b)) in q.iter().zip(&t.end.joints).enumerate() {
            assert!((a - b).abs() < 1e-9, "{goal:?}: joint {i}");
        }
        at = t.end;
    }
}
