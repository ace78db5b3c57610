//! The arms of both scenes reach what they serve, checked with the KDL IK (`Psm::ik`): every piece (and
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

#[test]
fn both_arms_reach_every_piece_and_the_whole_area_and_the_bowl() {
    let config = scene("debridement");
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
fn both_arms_reach_every_throw_at_every_tissue_rotation() {
    let config = scene("mts");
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
fn needle_holders_reach_their_start_poses() {
    let layout = scene("mts").layout(0).unwrap();
    for n in &layout.needles {
        let arm = layout.arm(&n.held_by).unwrap();
        let psm = Psm::load(&arm.arm_file).unwrap();
        let goal = arm.world_from_rcm.inverse() * n.world_from_jaw();
        psm.ik(&goal, &START).unwrap_or_else(|e| {
            panic!("{} cannot hold needle {} at its start: {e}", arm.name, n.id)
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
