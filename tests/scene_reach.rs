//! The arms of every scene (the two-arm `debridement` and `mts`, the three-arm `debridement3` and
//! `mts3`) reach what they serve, checked with the KDL IK (`Psm::ik`): every piece (and
//! the corners of the randomisation area), the bowl and every throw's entry and exit points with the tool
//! pointing down, at grasp and clearance height, for every tissue rotation; and the needles' start poses.

use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use parsurg::kinematics::{tool_down_rotation, JointPositions, Psm};
use parsurg::world::{ArmPlacement, Layout, SceneConfig};

const START: JointPositions = [0.0, 0.0, 0.12, 0.0, 0.0, 0.0];

fn scene(name: &str) -> SceneConfig {
    let file = parsurg::models::models_dir(None)
        .join("scenes")
        .join(format!("{name}.toml"));
    SceneConfig::load(&file).unwrap()
}

fn arms(layout: &Layout) -> Vec<(ArmPlacement, Psm)> {
    layout
        .arms
        .iter()
        .map(|a| (a.clone(), Psm::load(&a.arm_file).unwrap()))
        .collect()
}

/// IK for the tool tip at `p` (world) pointing straight down, trying a few turns about the vertical.
fn reach_tool_down(
    arm: &ArmPlacement,
    psm: &Psm,
    p: Point3<f64>,
) -> Result<JointPositions, String> {
    let mut last = String::new();
    for yaw_deg in [0.0_f64, 45.0, -45.0, 90.0, -90.0, 180.0] {
        let rotation = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw_deg.to_radians())
            * tool_down_rotation();
        let world_goal = Isometry3::from_parts(Translation3::from(p.coords), rotation);
        match psm.ik(&(arm.world_from_rcm.inverse() * world_goal), &START) {
            Ok(q) => return Ok(q),
            Err(e) => last = e.to_string(),
        }
    }
    Err(format!("{} cannot reach {p:?} tool down: {last}", arm.name))
}

fn check_all(layout: &Layout, points: &[Point3<f64>]) {
    let surface = layout.surfaces[0].world_from_surface.translation.z;
    for (arm, psm) in arms(layout) {
        for p in points {
            for h in [layout.reach.grasp_height_m, layout.reach.clearance_height_m] {
                let goal = Point3::new(p.x, p.y, surface + h);
                if let Err(e) = reach_tool_down(&arm, &psm, goal) {
                    panic!("{}: {e}", layout.scene);
                }
            }
        }
    }
}

fn every_arm_reaches_every_piece_and_the_whole_area_and_the_bowl(name: &str) {
    let config = scene(name);
    let p = config.pieces.clone().unwrap();
    let mut points = Vec::new();
    for sx in [-1.0, 0.0, 1.0] {
        for sy in [-1.0, 0.0, 1.0] {
            points.push(Point3::new(
                p.area_centre_m[0] + sx * p.area_half_extent_m[0],
                p.area_centre_m[1] + sy * p.area_half_extent_m[1],
                0.0,
            ));
        }
    }
    for seed in 0..3 {
        let layout = config.layout(seed).unwrap();
        points.extend(layout.pieces.iter().map(|p| p.position()));
    }
    let layout = config.layout(0).unwrap();
    let bowl = layout.bowl.clone().unwrap();
    points.push(bowl.position);
    check_all(&layout, &points);
    // Above the bowl's rim, where pieces are released.
    for (arm, psm) in arms(&layout) {
        let above_rim =
            bowl.position + Vector3::z() * (bowl.height_m + layout.reach.grasp_height_m);
        reach_tool_down(&arm, &psm, above_rim).unwrap();
    }
}

#[test]
fn both_arms_reach_every_piece_and_the_whole_area_and_the_bowl() {
    every_arm_reaches_every_piece_and_the_whole_area_and_the_bowl("debridement");
}

#[test]
fn three_arms_reach_every_piece_and_the_whole_area_and_the_bowl() {
    every_arm_reaches_every_piece_and_the_whole_area_and_the_bowl("debridement3");
}

fn every_arm_reaches_every_throw_at_every_tissue_rotation(name: &str) {
    let config = scene(name);
    let limit = config.tissue.random_rotation_deg.to_radians();
    let layout = config.layout(0).unwrap();
    let centre = layout.surfaces[0].world_from_surface.translation.vector;
    let mut points = Vec::new();
    for angle in [-limit, 0.0, limit] {
        let turn =
            UnitQuaternion::from_axis_angle(&Vector3::z_axis(), angle - layout.tissue_rotation_rad);
        for t in &layout.throws {
            for p in [t.entry, t.exit] {
                points.push(Point3::from(turn * (p.coords - centre) + centre));
            }
        }
    }
    check_all(&layout, &points);
}

#[test]
fn both_arms_reach_every_throw_at_every_tissue_rotation() {
    every_arm_reaches_every_throw_at_every_tissue_rotation("mts");
}

#[test]
fn three_arms_reach_every_throw_at_every_tissue_rotation() {
    every_arm_reaches_every_throw_at_every_tissue_rotation("mts3");
}

#[test]
fn needle_holders_reach_their_start_poses() {
    for name in ["mts", "mts3"] {
        needle_holders_reach_their_start_poses_in(name);
    }
}

fn needle_holders_reach_their_start_poses_in(name: &str) {
    let layout = scene(name).layout(0).unwrap();
    // Every arm holds a needle: one per arm, as the parallel plan drives them all at once.
    let holders: Vec<&str> = layout.needles.iter().map(|n| n.held_by.as_str()).collect();
    let arms: Vec<&str> = layout.arms.iter().map(|a| a.name.as_str()).collect();
    assert_eq!(holders, arms, "{name}");
    for n in &layout.needles {
        let arm = layout.arm(&n.held_by).unwrap();
        let psm = Psm::load(&arm.arm_file).unwrap();
        let goal = arm.world_from_rcm.inverse() * n.world_from_jaw();
        psm.ik(&goal, &START).unwrap_or_else(|e| {
            panic!(
                "{name}: {} cannot hold needle {} at its start: {e}",
                arm.name, n.id
            )
        });
    }
}

#[test]
fn a_point_out_of_the_workspace_is_refused() {
    // The check above can fail: 30 cm from the RCMs is beyond the 0.24 m insertion.
    let layout = scene("debridement").layout(0).unwrap();
    for (arm, psm) in arms(&layout) {
        assert!(reach_tool_down(&arm, &psm, Point3::new(0.0, 0.3, 0.0)).is_err());
    }
}

#[test]
fn the_three_arm_scenes_add_psm3_to_the_two_arm_rig() {
    for (two, three) in [("debridement", "debridement3"), ("mts", "mts3")] {
        let (two, three) = (scene(two), scene(three));
        let names: Vec<&String> = three.arms.keys().collect();
        assert_eq!(names, ["PSM1", "PSM2", "PSM3"]);
        for (name, arm) in &two.arms {
            assert_eq!(
                three.arms[name], *arm,
                "{name} placed as in the two-arm scene"
            );
        }
        assert_eq!(three.scene.task, two.scene.task);
    }
    let pieces = scene("debridement3").pieces.unwrap().count;
    assert_eq!(
        pieces % 3,
        0,
        "{pieces} pieces do not split evenly over three arms"
    );
}

#[test]
fn three_arm_homes_stand_apart_and_out_of_the_camera_view() {
    use parsurg::camera::{Eye, StereoCamera};
    let models = parsurg::models::models_dir(None);
    let layout = scene("debridement3").layout(0).unwrap();
    let camera = StereoCamera::load(&models.join("ecm.toml"))
        .unwrap()
        .with_world_from_camera(layout.world_from_camera);
    let homes: Vec<(String, Point3<f64>)> = layout
        .arms
        .iter()
        .map(|a| {
            let home = a.world_from_home.expect("every arm has a home");
            (a.name.clone(), Point3::from(home.translation.vector))
        })
        .collect();
    assert_eq!(homes.len(), 3);
    for (i, (name, p)) in homes.iter().enumerate() {
        for eye in [Eye::Left, Eye::Right] {
            if let Some(px) = camera.project_world(eye, p) {
                let inside = (0.0..640.0).contains(&px.x) && (0.0..480.0).contains(&px.y);
                assert!(!inside, "{name}'s home {p:?} is in view at {px:?}");
            }
        }
        for (other, q) in &homes[i + 1..] {
            let d = (p - q).norm();
            assert!(d > 0.04, "{name}'s and {other}'s homes only {d} m apart");
        }
    }
}
