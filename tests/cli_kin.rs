//! `parsurg kin fk|ik` as a script uses it: batch over stdin, JSON lines out, errors per line.

use std::io::Write;
use std::process::{Command, Stdio};

fn kin(args: &[&str], input: &str) -> (i32, Vec<serde_json::Value>) {
    let mut child = Command::new(env!("CARGO_BIN_EXE_parsurg"))
        .arg("kin")
        .args(args)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .spawn()
        .expect("parsurg runs");
    child
        .stdin
        .take()
        .unwrap()
        .write_all(input.as_bytes())
        .unwrap();
    let out = child.wait_with_output().unwrap();
    let lines = String::from_utf8(out.stdout)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).expect("every output line is JSON"))
        .collect();
    (out.status.code().unwrap(), lines)
}

fn floats(v: &serde_json::Value) -> Vec<f64> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect()
}

#[test]
fn fk_home_is_113_5_mm_below_the_rcm_pointing_down() {
    let (code, lines) = kin(&["fk", "--arm", "PSM1"], "0,0,0.12,0,0,0\n");
    assert_eq!(code, 0);
    let p = floats(&lines[0]["position"]);
    assert!(
        p[0].abs() < 1e-5 && p[1].abs() < 1e-5 && (p[2] + 0.1135).abs() < 1e-5,
        "{p:?}"
    );
    let r = floats(&lines[0]["rotation"]);
    assert_eq!(r.len(), 9);
    // third column of the rotation = tool z axis = straight down
    assert!(
        (r[8] + 1.0).abs() < 1e-6 && r[2].abs() < 1e-4 && r[5].abs() < 1e-4,
        "{r:?}"
    );
}

#[test]
fn a_bad_line_reports_an_error_and_processing_goes_on_with_exit_status_1() {
    let input = "0,0,0.12,0,0,0\n1,2,3\n0,0,9,0,0,0\n0,0,0.1,x,0,0\n0.1,0,0.1,0,0,0\n";
    let (code, lines) = kin(&["fk"], input);
    assert_eq!(code, 1);
    assert_eq!(lines.len(), 5);
    assert!(lines[0].get("position").is_some());
    assert!(lines[1]["error"].as_str().unwrap().contains("expected 6"));
    assert!(lines[2]["error"].as_str().unwrap().contains("insertion"));
    assert!(lines[3]["error"].as_str().unwrap().contains("`x`"));
    assert!(lines[4].get("position").is_some());
}

#[test]
fn ik_inverts_fk_line_by_line_and_reports_unreachable_goals() {
    let joints = ["0.3,-0.2,0.15,0.5,0.3,-0.2", "-0.4,0.3,0.1,-1.0,-0.5,0.6"];
    let (_, fk) = kin(&["fk"], &(joints.join("\n") + "\n"));
    let mut input = String::new();
    for line in &fk {
        let mut v = floats(&line["position"]);
        v.extend(floats(&line["rotation"]));
        let text: Vec<String> = v.iter().map(|x| format!("{x:.17}")).collect();
        input += &(text.join(",") + "\n");
    }
    input += "0,0,-0.5,0,1,0,1,0,0,0,0,-1\n"; // beyond the insertion
    input += "0,0,-0.1,1,1,0,0,1,0,0,0,1\n"; // not a rotation
    let (code, ik) = kin(
        &[
            "ik",
            "--arm",
            "PSM1",
            "--seed",
            "0.25,-0.15,0.14,0.45,0.25,-0.15",
        ],
        &input,
    );
    assert_eq!(code, 1);
    for (line, expected) in ik.iter().zip(joints) {
        let q = floats(&line["q"]);
        let e: Vec<f64> = expected.split(',').map(|s| s.parse().unwrap()).collect();
        for (a, b) in q.iter().zip(&e) {
            assert!((a - b).abs() < 1e-5, "{q:?} vs {e:?}");
        }
    }
    assert!(
        ik[2]["error"].as_str().unwrap().contains("joint 3"),
        "{}",
        ik[2]
    );
    assert!(
        ik[3]["error"].as_str().unwrap().contains("orthonormal"),
        "{}",
        ik[3]
    );
}

#[test]
fn model_flag_reads_a_real_dvrk_arm_file_and_a_missing_one_is_a_clear_error() {
    let dvrk_arm = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data/dvrk/arm/PSM_KIN_SIMULATED_LARGE_NEEDLE_DRIVER_400006.json");
    let (code, lines) = kin(
        &["fk", "--model", dvrk_arm.to_str().unwrap()],
        "0,0,0.12,0,0,0\n",
    );
    assert_eq!(code, 0);
    assert!((floats(&lines[0]["position"])[2] + 0.1135).abs() < 1e-5);

    let out = Command::new(env!("CARGO_BIN_EXE_parsurg"))
        .args(["kin", "fk", "--model", "/nonexistent/PSM9.json"])
        .stdin(Stdio::null())
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stderr).contains("/nonexistent/PSM9.json"));
}
