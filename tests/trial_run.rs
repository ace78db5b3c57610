//! `parsurg run`: one in-process trial (sim, OpenCV perception, executive, logger over memq://) as a
//! script sees it — the JSON contract, determinism, the motion pattern of sequential vs parallel plans.

use std::process::Command;

fn run(args: &[&str]) -> (bool, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_parsurg"))
        .arg("run")
        .args(args)
        .output()
        .expect("parsurg runs");
    (
        out.status.success(),
        String::from_utf8(out.stdout).unwrap(),
        String::from_utf8(out.stderr).unwrap(),
    )
}

fn summary(args: &[&str]) -> (String, serde_json::Value) {
    let (ok, stdout, stderr) = run(args);
    assert!(ok, "parsurg run {args:?} failed: {stderr}");
    let value = serde_json::from_str(stdout.trim()).expect("one JSON object");
    (stdout, value)
}

#[test]
fn a_sequential_trial_prints_the_contract_fields_and_moves_one_arm_at_a_time() {
    let (_, s) = summary(&[
        "debridement",
        "--plan",
        "case1_one_arm",
        "--seed",
        "1",
        "--json",
    ]);
    for field in [
        "task",
        "plan",
        "seed",
        "success",
        "completion_time_s",
        "collisions",
        "pieces_in_bowl",
        "pieces_total",
        "throws_completed",
        "throws_total",
        "max_concurrent_moving_arms",
        "failure",
    ] {
        assert!(s.get(field).is_some(), "missing `{field}` in {s}");
    }
    assert_eq!(s["task"], "debridement");
    assert_eq!(s["plan"], "case1_one_arm");
    assert_eq!(s["pieces_total"], 8);
    assert_eq!(s["max_concurrent_moving_arms"], 1, "{s}");
    let in_bowl = s["pieces_in_bowl"].as_u64().unwrap();
    assert!(
        in_bowl >= 6,
        "Case I put only {in_bowl} of 8 pieces in the bowl: {s}"
    );
    let t = s["completion_time_s"].as_f64().unwrap();
    assert!(t > 5.0 && t < 120.0, "{s}");
    // Success is the work done (every piece in the bowl), and a failure says how much was left.
    assert_eq!(s["success"], in_bowl == 8, "{s}");
    if in_bowl < 8 {
        assert_eq!(
            s["failure"],
            format!("the plan finished with {in_bowl} of 8 pieces in the bowl"),
            "{s}"
        );
    }
}

#[test]
fn the_same_seed_gives_byte_identical_summaries_and_the_hcsm_moves_both_arms() {
    let args = ["debridement", "--plan", "hcsm", "--seed", "2", "--json"];
    let (a, s) = summary(&args);
    let (b, _) = summary(&args);
    assert_eq!(a, b);
    assert_eq!(s["max_concurrent_moving_arms"], 2, "{s}");
}

#[test]
fn bad_arguments_are_clear_errors() {
    let (ok, _, err) = run(&["debridement", "--plan", "no_such_plan", "--json"]);
    assert!(!ok && err.contains("no_such_plan"), "{err}");
    let (ok, _, err) = run(&["suturing", "--plan", "hcsm"]);
    assert!(!ok && err.contains("suturing"), "{err}");
    let (ok, _, err) = run(&["mts", "--plan", "hcsm", "--json"]);
    assert!(
        !ok && err.contains("debridement"),
        "a debridement plan on the MTS scene: {err}"
    );
}

#[test]
fn the_log_carries_ground_truth_that_matches_the_scene_layout() {
    use parsurg::bus::{msg, EventLogReader, LcmMessage};
    let dir = tempfile::tempdir().unwrap();
    let log = dir.path().join("trial.lcmlog");
    let log_arg = log.to_str().unwrap();
    summary(&[
        "debridement",
        "--plan",
        "case1_one_arm",
        "--seed",
        "3",
        "--log",
        log_arg,
        "--json",
    ]);
    let scene = Command::new(env!("CARGO_BIN_EXE_parsurg"))
        .args(["scene", "--scene", "debridement", "--seed", "3", "--json"])
        .output()
        .unwrap();
    let scene: serde_json::Value = serde_json::from_slice(&scene.stdout).unwrap();
    let pieces = scene["pieces"].as_array().unwrap();

    let truths: Vec<msg::ObjectPoses> = EventLogReader::open(&log)
        .unwrap()
        .map(|e| e.unwrap())
        .filter(|e| e.channel == "sim/ground_truth")
        .map(|e| msg::ObjectPoses::decode(&e.data).expect("ground truth decodes"))
        .collect();
    assert!(
        truths.len() > 100,
        "only {} ground-truth messages",
        truths.len()
    );
    assert!(truths.windows(2).all(|w| w[0].utime < w[1].utime));
    // At the first tick nothing has moved: every piece is where the layout put it.
    let first = &truths[0];
    assert_eq!(first.num_objects as usize, pieces.len());
    for (piece, (name, pose)) in pieces.iter().zip(first.name.iter().zip(&first.pose)) {
        let id = piece["id"].as_u64().unwrap();
        let color = piece["color"].as_str().unwrap();
        assert_eq!(name, &format!("piece_{id}_{color}"));
        for (k, v) in piece["position"].as_array().unwrap().iter().enumerate() {
            let d = (v.as_f64().unwrap() - pose.position_m[k]).abs();
            assert!(d < 1e-4, "{name} axis {k} is {d} m from the layout");
        }
        assert!(pose.orientation_wxyz[0] >= 0.0, "{name}: w < 0");
    }
}

#[test]
fn a_streamed_endoscope_adds_frames_to_the_log_and_changes_nothing_else() {
    use parsurg::bus::{msg, EventLogReader, LcmMessage};
    let dir = tempfile::tempdir().unwrap();
    let log = dir.path().join("streamed.lcmlog");
    let base = [
        "debridement",
        "--plan",
        "case1_one_arm",
        "--seed",
        "4",
        "--json",
    ];
    let (plain, _) = summary(&base);
    let mut streamed_args = base.to_vec();
    streamed_args.extend(["--frame-rate-hz", "5", "--log", log.to_str().unwrap()]);
    let (streamed, s) = summary(&streamed_args);
    // The executive acts on the frames it asked for; the stream is for watching and logging.
    assert_eq!(plain, streamed);
    let frames: Vec<i64> = EventLogReader::open(&log)
        .unwrap()
        .map(|e| e.unwrap())
        .filter(|e| e.channel == "ECM/stereo")
        .map(|e| msg::StereoFrame::decode(&e.data).unwrap().request_utime)
        .collect();
    let streamed_frames = frames.iter().filter(|&&r| r == -1).count();
    let sim_s = s["sim_time_s"].as_f64().unwrap();
    // 5 Hz over the logged part of the run (the settling after the plan is not logged).
    let expected = s["completion_time_s"].as_f64().unwrap() * 5.0;
    assert!(
        (streamed_frames as f64 - expected).abs() <= 3.0,
        "{streamed_frames} streamed frames in {sim_s} s, expected about {expected}"
    );
    assert!(
        frames.iter().any(|&r| r >= 0),
        "no asked-for frame in the log"
    );
    assert!(matches!(
        run(&["debridement", "--plan", "hcsm", "--frame-rate-hz", "0"]),
        (false, _, ref err) if err.contains("frame rate")
    ));
}
