//! The MTS scene's arms can drive their needles along every throw's circle at every tissue rotation:
//! KDL IK solves each jaw pose along the arc (the scene's grasp near the tail for insertion, a regrasp near
//! the tip for drawing out) with small joint steps, and the jaws stay above the tissue.

use nalgebra::{Isometry3, Point3, UnitQuaternion, Vector3};
use parsurg::kinematics::{JointPositions, Psm};
use parsurg::world::{layout::jaw_from_needle, ArmPlacement, SceneConfig, Throw, ThrowArc};

/// Needle progress between checked poses (rad).
const STEP_RAD: f64 = 0.05;
/// Largest joint change allowed between neighbouring poses (rad or m): a smooth path, no branch flips.
const MAX_JOINT_STEP: f64 = 0.5;

struct Segment {
    max_joint_step: f64,
    min_jaw_height_m: f64,
}

/// Solves IK for the jaws holding the needle by `grasp` at each progress in `from..=to` on `arc`,
/// each warm-started from the previous answer.
fn follow(
    psm: &Psm,
    arm: &ArmPlacement,
    arc: &ThrowArc,
    grasp: &Isometry3<f64>,
    (from, to): (f64, f64),
    q: &mut JointPositions,
) -> Result<Segment, String> {
    let mut seg = Segment {
        max_joint_step: 0.0,
        min_jaw_height_m: f64::INFINITY,
    };
    let steps = ((to - from) / STEP_RAD).ceil() as usize;
    for k in 0..=steps {
        let p = from + (to - from) * k as f64 / steps as f64;
        let world_from_jaw = arc.needle_pose(p) * grasp.inverse();
        let goal = arm.world_from_rcm.inverse() * world_from_jaw;
        let answer = psm
            .ik(&goal, q)
            .map_err(|e| format!("{} at progress {p:.2} rad: {e}", arm.name))?;
        if k > 0 {
            let step = (0..6).map(|i| (answer[i] - q[i]).abs()).fold(0.0, f64::max);
            seg.max_joint_step = seg.max_joint_step.max(step);
        }
        for along_m in [0.0, 0.010] {
            let z = (world_from_jaw * Point3::new(0.0, 0.0, along_m)).z;
            seg.min_jaw_height_m = seg.min_jaw_height_m.min(z);
        }
        *q = answer;
    }
    Ok(seg)
}

/// As [`follow`], starting on the roll branch (q4, q4 ± 2π within ±260°) that lets the whole segment
/// through without a branch flip: a regrasp is a free move, so the arm may take any branch. Returns the
/// segment and the roll shift it needed.
fn follow_some_branch(
    psm: &Psm,
    arm: &ArmPlacement,
    arc: &ThrowArc,
    grasp: &Isometry3<f64>,
    range: (f64, f64),
    q: &mut JointPositions,
) -> Result<(Segment, f64), String> {
    let (lo, hi) = psm.limits();
    let goal = arm.world_from_rcm.inverse() * arc.needle_pose(range.0) * grasp.inverse();
    let first = psm.ik(&goal, q).map_err(|e| format!("{}: {e}", arm.name))?;
    let mut tried = Vec::new();
    for shift in [0.0, std::f64::consts::TAU, -std::f64::consts::TAU] {
        // Joint 4 turned by a whole turn: the same pose on another branch.
        let mut start = first;
        start[3] += shift;
        if start[3] < lo[3] || start[3] > hi[3] {
            continue;
        }
        match follow(psm, arm, arc, grasp, range, &mut start) {
            Ok(seg) if seg.max_joint_step <= MAX_JOINT_STEP => {
                *q = start;
                return Ok((seg, shift));
            }
            Ok(seg) => tried.push(format!(
                "roll {:.2}: joint step {:.3}",
                first[3] + shift,
                seg.max_joint_step
            )),
            Err(e) => tried.push(format!("roll {:.2}: {e}", first[3] + shift)),
        }
    }
    Err(tried.join("; "))
}

#[test]
fn serving_arms_drive_their_needles_along_every_throw() {
    let file = parsurg::models::models_dir(None).join("scenes/mts.toml");
    let config = SceneConfig::load(&file).unwrap();
    let layout = config.layout(0).unwrap();
    let limit = config.tissue.random_rotation_deg.to_radians();
    for angle in [-limit, 0.0, limit] {
        let turn =
            UnitQuaternion::from_axis_angle(&Vector3::z_axis(), angle - layout.tissue_rotation_rad);
        for n in &layout.needles {
            let arm = layout.arm(&n.held_by).unwrap();
            let psm = Psm::load(&arm.arm_file).unwrap();
            let needle = &config.needles[n.id];
            let near_tip =
                jaw_from_needle(n.radius_m, 165.0, needle.grasp_depth_m, needle.axis_sign);
            for t in &layout.throws {
                let throw = Throw {
                    id: t.id,
                    entry: Point3::from(turn * t.entry.coords),
                    exit: Point3::from(turn * t.exit.coords),
                };
                let arc = throw.arc(n.radius_m).unwrap();
                let out = arc.tip_out_rad() + 0.6;
                let mut q: JointPositions = [0.0, 0.0, 0.12, 0.0, 0.0, 0.0];
                // Insertion from the arm's IK answer, no branch choice: the tip goes in at the entry and
                // well out of the exit with the jaws still clear of the entry point.
                let drive = follow(&psm, arm, &arc, &n.jaw_from_needle, (-0.2, out), &mut q)
                    .unwrap_or_else(|e| panic!("throw {} at {angle:.2} rad, drive: {e}", t.id));
                // Regrasped near the tip on the exit side, drawn out along the circle.
                let (draw, shift) = follow_some_branch(
                    &psm,
                    arm,
                    &arc,
                    &near_tip,
                    (out, arc.drawn_out_rad()),
                    &mut q,
                )
                .unwrap_or_else(|e| panic!("throw {} at {angle:.2} rad, draw out: {e}", t.id));
                for (what, seg) in [("drive", &drive), ("draw out", &draw)] {
                    println!(
                        "{} throw {} turn {:+.0} deg {what}: max joint step {:.3}, lowest jaw {:.4} m, roll shift {shift:.2}",
                        arm.name, t.id, angle.to_degrees(), seg.max_joint_step, seg.min_jaw_height_m
                    );
                    assert!(seg.min_jaw_height_m > 0.001, "jaws in the tissue");
                }
                assert!(
                    drive.max_joint_step <= MAX_JOINT_STEP,
                    "drive: joint step {}",
                    drive.max_joint_step
                );
            }
        }
    }
}
