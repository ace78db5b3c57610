//! PSM kinematics against an independent modified-DH implementation (nalgebra, written from the
//! table in models/SOURCES.md, not from the bridge), IK round trips, IK refusals, and model-file errors.

use std::path::{Path, PathBuf};

use nalgebra::{Isometry3, Matrix4, Translation3, UnitQuaternion, Vector3};
use parsurg::files::FileError;
use parsurg::kinematics::{JointPositions, KinematicsError, Psm, PsmModel};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn models() -> PathBuf {
    parsurg::models::models_dir(None)
}

/// Real dVRK configuration files, unmodified, in the repository (`tests/data/dvrk/README.md`: source,
/// commit and licence).
fn dvrk_data() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/dvrk")
}

fn psm1() -> Psm {
    Psm::load(&parsurg::models::arm_file(&models(), "PSM1")).expect("PSM1 loads")
}

/// Modified DH (Craig): T = RotX(α) · TransX(a) · RotZ(θ) · TransZ(d), θ or d = q + offset.
/// The rows are typed in from models/SOURCES.md's table, independently of the JSON files and of KDL.
fn reference_fk(q: &JointPositions) -> Matrix4<f64> {
    *reference_link_frames(q).last().expect("seven frames")
}

/// DH frames 1..6 and the tool tip by the same independent product, keeping each partial product.
fn reference_link_frames(q: &JointPositions) -> Vec<Matrix4<f64>> {
    // (alpha, a, theta, d, prismatic, offset); the dVRK files write π/2 as 1.5708, and so do we
    #[allow(clippy::approx_constant)]
    let half_pi = 1.5708;
    let rows = [
        (half_pi, 0.0, 0.0, 0.0, false, half_pi),
        (-half_pi, 0.0, 0.0, 0.0, false, -half_pi),
        (half_pi, 0.0, 0.0, 0.0, true, -0.4318),
        (0.0, 0.0, 0.0, 0.4162, false, 0.0),
        (-half_pi, 0.0, 0.0, 0.0, false, -half_pi),
        (-half_pi, 0.0091, 0.0, 0.0, false, -half_pi),
    ];
    let rotation = |axis: nalgebra::Unit<Vector3<f64>>, angle: f64| {
        UnitQuaternion::from_axis_angle(&axis, angle).to_homogeneous()
    };
    let trans = |x: f64, y: f64, z: f64| Translation3::new(x, y, z).to_homogeneous();
    let mut t: Matrix4<f64> = Matrix4::identity();
    let mut frames = Vec::new();
    for (i, &(alpha, a, theta, d, prismatic, offset)) in rows.iter().enumerate() {
        let (theta, d) = if prismatic {
            (theta, d + q[i] + offset)
        } else {
            (theta + q[i] + offset, d)
        };
        t = t
            * rotation(Vector3::x_axis(), alpha)
            * trans(a, 0.0, 0.0)
            * rotation(Vector3::z_axis(), theta)
            * trans(0.0, 0.0, d);
        frames.push(t);
    }
    #[rustfmt::skip]
    let tooltip: Matrix4<f64> = Matrix4::new(
        0.0, -1.0, 0.0, 0.0,
        0.0, 0.0, 1.0, 0.0,
        -1.0, 0.0, 0.0, 0.0,
        0.0, 0.0, 0.0, 1.0,
    );
    frames.push(t * tooltip);
    frames
}

fn random_q(psm: &Psm, rng: &mut impl Rng) -> JointPositions {
    let (lo, hi) = psm.limits();
    std::array::from_fn(|i| rng.gen_range(lo[i]..=hi[i]))
}

/// Joints well inside the limits and with the tip well away from the RCM: poses IK must reach.
fn reachable_q(psm: &Psm, rng: &mut impl Rng) -> JointPositions {
    let (lo, hi) = psm.limits();
    std::array::from_fn(|i| {
        if i == 2 {
            rng.gen_range(0.06..hi[i] - 0.01)
        } else {
            rng.gen_range(0.9 * lo[i]..0.9 * hi[i])
        }
    })
}

#[test]
fn fk_matches_independent_modified_dh_on_2000_random_joint_vectors() {
    let psm = psm1();
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let mut worst = 0.0f64;
    for _ in 0..2000 {
        let q = random_q(&psm, &mut rng);
        let ours = psm.fk(&q).to_homogeneous();
        let reference = reference_fk(&q);
        let position_error =
            (ours.fixed_view::<3, 1>(0, 3) - reference.fixed_view::<3, 1>(0, 3)).norm();
        let rotation_error =
            (ours.fixed_view::<3, 3>(0, 0) - reference.fixed_view::<3, 3>(0, 0)).norm();
        worst = worst.max(position_error);
        assert!(
            position_error <= 1e-9,
            "q = {q:?}: position differs by {position_error} m"
        );
        assert!(
            rotation_error <= 1e-9,
            "q = {q:?}: rotation differs by {rotation_error}"
        );
    }
    eprintln!("worst FK position disagreement: {worst:e} m");
}

#[test]
fn home_pose_tip_is_113_5_mm_below_the_rcm_pointing_down() {
    let psm = psm1();
    let tip = psm.fk(&[0.0, 0.0, 0.12, 0.0, 0.0, 0.0]);
    let p = tip.translation.vector;
    assert!(
        (p - Vector3::new(0.0, 0.0, -0.1135)).norm() < 1e-5,
        "tip at {p:?}"
    );
    let tool_z = tip.rotation * Vector3::z();
    assert!(
        (tool_z - Vector3::new(0.0, 0.0, -1.0)).norm() < 1e-4,
        "tool z = {tool_z:?}"
    );
    let down = parsurg::kinematics::tool_down_rotation();
    assert!(tip.rotation.angle_to(&down) < 1e-4);
}

#[test]
fn link_frames_end_at_the_tool_tip_and_the_shaft_passes_through_the_rcm() {
    let psm = psm1();
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    for _ in 0..200 {
        let q = reachable_q(&psm, &mut rng);
        let frames = psm.link_frames(&q);
        assert_eq!(frames.len(), 7, "six DH frames and the tool tip");
        let tip = psm.fk(&q);
        assert!((frames[6].translation.vector - tip.translation.vector).norm() < 1e-12);
        // Frames 1 and 2 sit on the RCM; the wrist (frame 4) lies on the shaft axis (frame 3's z),
        // which passes through the RCM.
        assert!(frames[0].translation.vector.norm() < 1e-12);
        assert!(frames[1].translation.vector.norm() < 1e-12);
        let shaft = frames[2].rotation * Vector3::z();
        let to_wrist = frames[3].translation.vector;
        assert!(
            to_wrist.cross(&shaft).norm() < 1e-9,
            "wrist off the shaft axis"
        );
    }
}

#[test]
fn every_link_frame_matches_the_independent_dh_product_and_the_tip_is_fk_bit_for_bit() {
    let psm = psm1();
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    for _ in 0..500 {
        let q = random_q(&psm, &mut rng);
        let frames = psm.link_frames_array(&q);
        for (k, (got, want)) in frames.iter().zip(reference_link_frames(&q)).enumerate() {
            let err = (got.to_homogeneous() - want).abs().max();
            assert!(err < 1e-9, "frame {} of {q:?} off by {err:e}", k + 1);
        }
        // The sim publishes the cached last frame as measured_cp: it must be fk's exact bits.
        let tip = psm.fk(&q);
        assert_eq!(frames[6].translation.vector, tip.translation.vector);
        assert_eq!(frames[6].rotation.coords, tip.rotation.coords);
        assert_eq!(psm.link_frames(&q), frames.to_vec());
    }
}

#[test]
fn jacobian_matches_finite_differences_of_fk() {
    let psm = psm1();
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    for _ in 0..100 {
        let q = reachable_q(&psm, &mut rng);
        let j = psm.jacobian(&q);
        let p0 = psm.fk(&q).translation.vector;
        for k in 0..6 {
            let mut dq = q;
            dq[k] += 1e-7;
            let dp = (psm.fk(&dq).translation.vector - p0) / 1e-7;
            let col = j.fixed_view::<3, 1>(0, k);
            assert!((dp - col).norm() < 1e-5, "column {k}: {dp:?} vs {col:?}");
        }
    }
}

#[test]
fn ik_round_trips_2000_random_reachable_poses_from_warm_and_cold_seeds() {
    let psm = psm1();
    let (lo, hi) = psm.limits();
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    let home = [0.0, 0.0, 0.12, 0.0, 0.0, 0.0];
    for n in 0..2000 {
        let q = reachable_q(&psm, &mut rng);
        let goal = psm.fk(&q);
        let seed = if n % 2 == 0 {
            std::array::from_fn(|i| (q[i] + rng.gen_range(-0.05..0.05)).clamp(lo[i], hi[i]))
        } else {
            home
        };
        let answer = psm
            .ik(&goal, &seed)
            .unwrap_or_else(|e| panic!("pose {n} from q = {q:?}: {e}"));
        for i in 0..6 {
            assert!(
                answer[i] >= lo[i] && answer[i] <= hi[i],
                "joint {} out of limits",
                i + 1
            );
        }
        let (pe, oe) = psm.pose_error(&answer, &goal);
        assert!(
            pe <= 1e-6 && oe <= 1e-6,
            "pose {n}: errors {pe} m, {oe} rad"
        );
    }
}

#[test]
fn ik_refuses_goals_near_the_rcm_and_out_of_reach() {
    let psm = psm1();
    let seed = [0.0, 0.0, 0.12, 0.0, 0.0, 0.0];
    let down = parsurg::kinematics::tool_down_rotation();
    let near = Isometry3::from_parts(Translation3::new(0.0, 0.0, -0.0005), down);
    assert!(matches!(
        psm.ik(&near, &seed),
        Err(KinematicsError::TooCloseToRcm { .. })
    ));

    // 0.5 m below the RCM needs more than the 240 mm insertion.
    let deep = Isometry3::from_parts(Translation3::new(0.0, 0.0, -0.5), down);
    match psm.ik(&deep, &seed) {
        Err(KinematicsError::JointLimit { joint: 3, .. }) => {}
        other => panic!("expected the insertion limit, got {other:?}"),
    }
    // Level with the RCM, to the side: outer pitch stops at ±53°, so this is out of reach.
    let side = Isometry3::from_parts(Translation3::new(0.0, 0.15, 0.0), down);
    let err = psm
        .ik(&side, &seed)
        .expect_err("level with the RCM is unreachable");
    assert!(
        matches!(
            err,
            KinematicsError::JointLimit { .. } | KinematicsError::Unreachable { .. }
        ),
        "{err:?}"
    );
    // A non-finite goal is an error, not a panic.
    let nan = Isometry3::from_parts(Translation3::new(f64::NAN, 0.0, -0.1), down);
    assert!(matches!(
        psm.ik(&nan, &seed),
        Err(KinematicsError::InvalidGoal(_))
    ));
}

#[test]
fn real_dvrk_files_load_unchanged_and_match_parsurgs_own() {
    let arm = dvrk_data().join("arm/PSM_KIN_SIMULATED_LARGE_NEEDLE_DRIVER_400006.json");
    let theirs = Psm::load(&arm).expect("the dVRK's own arm file loads");
    let ours = psm1();
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    for _ in 0..100 {
        let q = random_q(&ours, &mut rng);
        let a = theirs.fk(&q);
        let b = ours.fk(&q);
        assert!((a.translation.vector - b.translation.vector).norm() < 1e-12);
    }
    assert_eq!(theirs.model().jaw, ours.model().jaw);
}

/// Copies the dVRK share/ folders (files unmodified) and adds an arm file naming the Si kinematics
/// with the given tool.
fn si_arm(dir: &Path, tool: &str) -> PathBuf {
    for sub in ["kinematic", "tool"] {
        std::fs::create_dir_all(dir.join(sub)).unwrap();
        for entry in std::fs::read_dir(dvrk_data().join(sub)).unwrap() {
            let entry = entry.unwrap();
            std::fs::copy(entry.path(), dir.join(sub).join(entry.file_name())).unwrap();
        }
    }
    std::fs::create_dir_all(dir.join("arm")).unwrap();
    let arm = dir.join(format!("arm/PSM_Si_{}.json", tool.replace(':', "_")));
    let text = format!(r#"{{ "kinematic": "kinematic/PSM_Si.json", "tool": "{tool}" }}"#);
    std::fs::write(&arm, text).unwrap();
    arm
}

#[test]
fn si_kinematic_file_gives_different_fk_than_classic() {
    let dir = tempfile::tempdir().unwrap();
    let classic = psm1();
    // Si arm (insertion offset -0.4826) with the Classic 400006 tool (shaft D 0.4162): the tip sits
    // 0.12 - 0.4826 + 0.4162 + 0.0091 below the RCM straight down, 50.8 mm shallower than Classic.
    let si = Psm::load(&si_arm(dir.path(), "LARGE_NEEDLE_DRIVER:400006")).expect("Si loads");
    let q = [0.1, -0.1, 0.12, 0.2, 0.1, -0.1];
    let d = (si.fk(&q).translation.vector - classic.fk(&q).translation.vector).norm();
    assert!(d > 0.05, "Si and Classic tips differ by only {d} m");
    let home = si.fk(&[0.0, 0.0, 0.12, 0.0, 0.0, 0.0]).translation.vector;
    let expected = 0.12 - 0.4826 + 0.4162 + 0.0091;
    assert!((home.z + expected).abs() < 1e-5, "Si home tip {home:?}");
    assert!(
        si.limits().1[0] > classic.limits().1[0],
        "Si yaw range is wider"
    );
    assert!(
        si.limits().1[2] > classic.limits().1[2],
        "Si insertion reaches further"
    );

    // With the S/Si tool 420006 (longer shaft, D 0.4670) the longer shaft cancels the deeper
    // insertion offset: tips agree with Classic to rounding, while the joint limits still differ.
    let si_tool = Psm::load(&si_arm(dir.path(), "LARGE_NEEDLE_DRIVER:420006")).expect("Si loads");
    let d = (si_tool.fk(&q).translation.vector - classic.fk(&q).translation.vector).norm();
    assert!(d < 1e-9, "Si + 420006 vs Classic + 400006: {d} m");
    assert_ne!(si_tool.limits(), classic.limits());
}

fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
    let path = dir.join(name);
    std::fs::create_dir_all(path.parent().unwrap()).unwrap();
    std::fs::write(&path, text).unwrap();
    path
}

/// A model tree whose kinematic file is `kinematic` (tool and arm files valid); returns the arm file.
fn tree_with_kinematic(dir: &Path, kinematic: &str) -> PathBuf {
    let tool = std::fs::read_to_string(models().join("dvrk/tool/LARGE_NEEDLE_DRIVER_400006.json"))
        .unwrap();
    write(dir, "tool/LARGE_NEEDLE_DRIVER_400006.json", &tool);
    write(dir, "kinematic/PSM.json", kinematic);
    write(
        dir,
        "arm/PSM1.json",
        r#"{ "kinematic": "kinematic/PSM.json", "tool": "LARGE_NEEDLE_DRIVER:400006" }"#,
    )
}

fn load_error(kinematic: &str) -> String {
    let dir = tempfile::tempdir().unwrap();
    let arm = tree_with_kinematic(dir.path(), kinematic);
    PsmModel::load(&arm).unwrap_err().to_string()
}

#[test]
fn malformed_model_files_name_the_file_and_field() {
    let good = std::fs::read_to_string(models().join("dvrk/kinematic/PSM.json")).unwrap();
    assert!(
        good.contains("\"qmin\": -0.925025,") && good.contains("\"qmin\": 0.0, \"qmax\": 0.24")
    );

    let missing = load_error(&good.replacen("\"qmin\": -0.925025,", "", 1));
    assert!(
        missing.contains("kinematic/PSM.json:")
            && missing.contains("DH.joints[1]")
            && missing.contains("qmin"),
        "{missing}"
    );

    let wrong_type = load_error(&good.replacen("\"qmax\": 0.24", "\"qmax\": \"far\"", 1));
    assert!(wrong_type.contains("DH.joints[2].qmax"), "{wrong_type}");

    let bad_json = load_error(&good.replacen("\"joints\": [", "\"joints\": [[", 1));
    assert!(bad_json.contains("kinematic/PSM.json:"), "{bad_json}");

    let bad_value = load_error(&good.replacen(
        "\"qmin\": 0.0, \"qmax\": 0.24",
        "\"qmin\": 0.3, \"qmax\": 0.24",
        1,
    ));
    assert!(bad_value.contains("DH.joints[2].qmin"), "{bad_value}");

    let dir = tempfile::tempdir().unwrap();
    tree_with_kinematic(dir.path(), &good);
    let arm = write(
        dir.path(),
        "arm/PSM2.json",
        r#"{ "kinematic": "kinematic/PSM.json", "tool": "NO_SUCH_TOOL:1" }"#,
    );
    let err = PsmModel::load(&arm).unwrap_err();
    assert!(
        matches!(err, FileError::NotFound { field: "tool", .. }),
        "{err:?}"
    );
    assert!(err.to_string().contains("NO_SUCH_TOOL"));

    let absent = PsmModel::load(Path::new("/nonexistent/arm.json"))
        .unwrap_err()
        .to_string();
    assert!(absent.contains("/nonexistent/arm.json"), "{absent}");
}

/// The shipped PSM1 arm file edited by `edit`, in a tree with valid kinematic and tool files.
fn arm_error(edit: impl Fn(String) -> String) -> String {
    let dir = tempfile::tempdir().unwrap();
    let kinematic = std::fs::read_to_string(models().join("dvrk/kinematic/PSM.json")).unwrap();
    tree_with_kinematic(dir.path(), &kinematic);
    let shipped = std::fs::read_to_string(models().join("dvrk/arm/PSM1.json")).unwrap();
    let edited = edit(shipped.clone());
    assert_ne!(edited, shipped, "the edit must change the file");
    let arm = write(dir.path(), "arm/PSM1.json", &edited);
    PsmModel::load(&arm).unwrap_err().to_string()
}

#[test]
fn move_limits_that_are_not_positive_and_finite_are_refused_naming_the_limit() {
    for (from, to, field) in [
        (
            "[1.5707963, 1.5707963, 0.2,",
            "[1.5707963, 1.5707963, 0.0,",
            "move_limits.velocity[2]",
        ),
        (
            "[1.5707963, 1.5707963, 0.2,",
            "[-1.5707963, 1.5707963, 0.2,",
            "move_limits.velocity[0]",
        ),
        (
            "\"jaw_acceleration\": 12.566371",
            "\"jaw_acceleration\": -1",
            "move_limits.jaw_acceleration",
        ),
    ] {
        let e = arm_error(|t| t.replacen(from, to, 1));
        assert!(
            e.contains("arm/PSM1.json") && e.contains(field) && e.contains("positive, finite"),
            "{e}"
        );
    }
    // A wrong number of joints' limits is named with the field and line.
    let e = arm_error(|t| {
        t.replacen(
            "0.2, 18.849556, 18.849556, 18.849556]",
            "0.2, 18.849556, 18.849556]",
            1,
        )
    });
    assert!(
        e.contains("move_limits.velocity") && e.contains("invalid length 5"),
        "{e}"
    );
    let e = arm_error(|t| {
        t.replacen(
            "0.2, 18.849556, 18.849556, 18.849556]",
            "0.2, 18.849556, 18.849556, 18.849556, 1.0]",
            1,
        )
    });
    assert!(e.contains("move_limits.velocity"), "{e}");
}
