//! `parsurg sim` as a user runs it: the JSON summary's shape, byte-identical reruns, a throw completed
//! by a script of small `move_cp` steps along the needle's circle, and script errors that name the line.

use std::io::Write;
use std::process::{Command, Output};

use nalgebra::Isometry3;
use parsurg::world::layout::jaw_from_needle;
use parsurg::world::SceneConfig;

use crate::support::parsurg_output as parsurg;

fn script_file(lines: &[String]) -> tempfile::NamedTempFile {
    let mut f = tempfile::Builder::new()
        .suffix(".jsonl")
        .tempfile()
        .unwrap();
    for l in lines {
        writeln!(f, "{l}").unwrap();
    }
    f
}

fn run_sim(scene: &str, seed: u64, script: &tempfile::NamedTempFile) -> Output {
    let seed = seed.to_string();
    parsurg(&[
        "sim",
        "--scene",
        scene,
        "--seed",
        &seed,
        "--script",
        script.path().to_str().unwrap(),
        "--json",
    ])
}

fn move_cp(at_s: f64, arm: &str, pose: &Isometry3<f64>) -> String {
    let p = pose.translation.vector;
    let r = pose.rotation.to_rotation_matrix();
    let m = r.matrix();
    let rows: Vec<f64> = (0..9).map(|i| m[(i / 3, i % 3)]).collect();
    serde_json::json!({"at_s": at_s, "arm": arm, "move_cp": {"position": [p.x, p.y, p.z], "rotation": rows}})
        .to_string()
}

/// PSM1 picks piece 2 of seed 1 and drops it in the bowl while PSM2 drives into the workspace centre.
fn debridement_script() -> Vec<String> {
    let models = parsurg::models::models_dir(None);
    let layout = SceneConfig::load(&models.join("scenes/debridement.toml"))
        .unwrap()
        .layout(1)
        .unwrap();
    let p = layout.pieces[2].position();
    let b = layout.bowl.unwrap().position;
    let down = |x: f64, y: f64, z: f64| format!(r#"{{"move_cp":{{"position":[{x},{y},{z}]}}}}"#);
    let line =
        |at: f64, arm: &str, body: String| format!(r#"{{"at_s":{at},"arm":"{arm}",{}"#, &body[1..]);
    vec![
        line(0.0, "PSM1", r#"{"jaw":0.8}"#.into()),
        line(0.0, "PSM1", down(p.x, p.y, 0.04)),
        line(0.0, "PSM1", down(p.x, p.y, 0.011)),
        line(0.0, "PSM1", r#"{"jaw":0.0}"#.into()),
        line(0.0, "PSM1", down(p.x, p.y, 0.04)),
        line(0.0, "PSM1", down(b.x, b.y, 0.04)),
        line(0.0, "PSM1", r#"{"jaw":0.8}"#.into()),
        // A last, late command gives the dropped piece time to settle before the run ends.
        line(6.0, "PSM1", r#"{"jaw":0.0}"#.into()),
        line(0.5, "PSM2", down(0.0, -0.01, 0.02)),
        line(2.0, "PSM2", r#"{"move_jp":[0,0,0.08,0,0,0]}"#.into()),
    ]
}

#[test]
fn the_summary_has_the_contracted_shape_and_counts() {
    let f = script_file(&debridement_script());
    let out = run_sim("debridement", 1, &f);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    for key in [
        "sim_time_s",
        "collisions",
        "pieces_in_bowl",
        "throws_completed",
        "arms",
    ] {
        assert!(v.get(key).is_some(), "missing {key}: {v}");
    }
    assert_eq!(v["pieces_in_bowl"], 1, "{v}");
    assert_eq!(v["throws_completed"], 0);
    assert!(v["sim_time_s"].as_f64().unwrap() >= 6.0);
    let psm1 = &v["arms"]["PSM1"];
    assert_eq!(psm1["position"].as_array().unwrap().len(), 3);
    assert_eq!(psm1["faults"].as_array().unwrap().len(), 0);
    assert!(v["arms"]["PSM2"].is_object());
}

#[test]
fn the_same_seed_and_script_give_byte_identical_summaries() {
    let f = script_file(&debridement_script());
    let a = run_sim("debridement", 1, &f);
    let b = run_sim("debridement", 1, &f);
    assert!(a.status.success());
    assert_eq!(a.stdout, b.stdout);
    assert!(!a.stdout.is_empty());
}

#[test]
fn a_throw_scripted_as_small_moves_along_the_needle_circle_completes() {
    let models = parsurg::models::models_dir(None);
    let layout = SceneConfig::load(&models.join("scenes/mts.toml"))
        .unwrap()
        .layout(2)
        .unwrap();
    let needle = &layout.needles[0];
    let arc = layout.throws[0].arc(needle.radius_m).unwrap();
    let grasp = needle.jaw_from_needle;
    let half_turn = Isometry3::rotation(nalgebra::Vector3::z() * std::f64::consts::PI);
    let regrasp = half_turn * jaw_from_needle(needle.radius_m, 165.0, 0.007, -1.0);
    let out = arc.tip_out_rad() + 0.6;
    let mut lines = Vec::new();
    let steps = |from: f64, to: f64| {
        let n = ((to - from) / 0.04).ceil() as usize;
        (0..=n).map(move |k| from + (to - from) * k as f64 / n as f64)
    };
    for p in steps(-0.3, out) {
        lines.push(move_cp(
            0.0,
            "PSM1",
            &(arc.needle_pose(p) * grasp.inverse()),
        ));
    }
    lines.push(r#"{"at_s":0,"arm":"PSM1","jaw":0.6}"#.to_string());
    lines.push(move_cp(
        0.0,
        "PSM1",
        &(arc.needle_pose(out) * regrasp.inverse()),
    ));
    lines.push(r#"{"at_s":0,"arm":"PSM1","jaw":0.0}"#.to_string());
    for p in steps(out, arc.drawn_out_rad() + 0.1) {
        lines.push(move_cp(
            0.0,
            "PSM1",
            &(arc.needle_pose(p) * regrasp.inverse()),
        ));
    }
    let f = script_file(&lines);
    let out = run_sim("mts", 2, &f);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["throws_completed"], 1, "{v}");
    assert_eq!(
        v["arms"]["PSM1"]["faults"].as_array().unwrap().len(),
        0,
        "{v}"
    );
}

#[test]
fn a_script_error_exits_1_naming_the_line() {
    let cases = [
        (r#"{"at_s":0,"arm":"PSM7","jaw":0.5}"#, "PSM7"),
        (
            r#"{"at_s":0,"arm":"PSM1","jaw":0.5,"move_jp":[0,0,0.1,0,0,0]}"#,
            "exactly one",
        ),
        (
            r#"{"at_s":0,"arm":"PSM1","move_cp":{"position":[0,0,0.02],"rotation":[1,0,0,0,1,0,0,0,2]}}"#,
            "rotation",
        ),
        (r#"{"at_s":-1,"arm":"PSM1","jaw":0.5}"#, "at_s"),
        (r#"{"at_s":0,"arm":"PSM1","jaw":0.5"#, "EOF"),
    ];
    for (bad, needle) in cases {
        let f = script_file(&[
            r#"{"at_s":0,"arm":"PSM1","jaw":0.5}"#.into(),
            String::new(),
            bad.into(),
        ]);
        let out = run_sim("debridement", 0, &f);
        assert_eq!(out.status.code(), Some(1), "{bad}");
        let err = String::from_utf8_lossy(&out.stderr);
        let at = format!("{}:3:", f.path().display());
        assert!(err.contains(&at) && err.contains(needle), "{bad}: {err}");
        assert!(out.stdout.is_empty());
    }
}

/// The documented example script (README "Scripted arms") runs without a fault and leaves each arm
/// where its last command sent it.
#[test]
fn the_example_script_in_models_runs_as_documented() {
    let script = parsurg::models::models_dir(None).join("scripts/debridement_example.jsonl");
    let out = Command::new(env!("CARGO_BIN_EXE_parsurg"))
        .args([
            "sim",
            "--scene",
            "debridement",
            "--seed",
            "1",
            "--json",
            "--script",
        ])
        .arg(&script)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    for (arm, goal) in [("PSM1", [0.06, 0.0, 0.07]), ("PSM2", [-0.02, -0.01, 0.03])] {
        assert_eq!(v["arms"][arm]["faults"].as_array().unwrap().len(), 0, "{v}");
        let p: Vec<f64> = v["arms"][arm]["position"]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_f64().unwrap())
            .collect();
        for k in 0..3 {
            assert!((p[k] - goal[k]).abs() < 1e-4, "{arm}: {p:?} vs {goal:?}");
        }
    }
}
