//! `parsurg log timeline`: real trials' logs drawn as one lane per arm (PNG and SVG), the lanes and
//! collisions read back from the same log, and bad input as clear errors.

use std::path::Path;
use std::process::Command;

use parsurg::bus::{msg, EventLogReader, LcmMessage};
use parsurg::experiment::timeline::{SpanKind, Timeline};

fn parsurg(args: &[&str]) -> (bool, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_parsurg"))
        .args(args)
        .output()
        .expect("parsurg runs");
    (
        out.status.success(),
        String::from_utf8(out.stdout).unwrap(),
        String::from_utf8(out.stderr).unwrap(),
    )
}

/// Runs one trial with an event log; returns the arms its executive named and its collisions.
fn trial(plan: &str, seed: &str, log: &Path) -> (Vec<String>, usize) {
    let (ok, _, stderr) = parsurg(&[
        "run",
        "debridement",
        "--plan",
        plan,
        "--seed",
        seed,
        "--log",
        log.to_str().unwrap(),
    ]);
    assert!(ok, "{stderr}");
    let mut arms = std::collections::BTreeSet::new();
    let mut collisions = 0;
    for e in EventLogReader::open(log).unwrap() {
        let e = e.unwrap();
        match e.channel.as_str() {
            "exec/event" => {
                let m = msg::ExecEvent::decode(&e.data).unwrap();
                if !m.arm.is_empty() {
                    arms.insert(m.arm);
                }
            }
            "sim/collision" => collisions += 1,
            _ => {}
        }
    }
    (arms.into_iter().collect(), collisions)
}

fn png_size(path: &Path) -> (u32, u32) {
    let bytes = std::fs::read(path).unwrap();
    assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n", "not a PNG");
    assert_eq!(&bytes[12..16], b"IHDR");
    let be = |i: usize| u32::from_be_bytes(bytes[i..i + 4].try_into().unwrap());
    (be(16), be(20))
}

#[test]
fn a_trial_with_collisions_draws_one_lane_per_arm_with_its_collisions() {
    let dir = tempfile::tempdir().unwrap();
    let log = dir.path().join("case3.lcmlog");
    let (arms, collisions) = trial("case3_parallel", "2", &log);
    assert_eq!(arms, ["PSM1", "PSM2"]);
    assert!(collisions > 0, "this layout's parallel FSMs collide");

    let t = Timeline::from_log(&log).unwrap();
    let lanes: Vec<&str> = t.lanes.iter().map(|l| l.arm.as_str()).collect();
    assert_eq!(lanes, arms);
    assert_eq!(t.plan, "case3_parallel");
    assert_eq!(t.outcome.as_deref(), Some("run.finished"));
    assert_eq!(t.collisions.len(), collisions);
    assert!(
        t.collisions.iter().all(|c| c.arms.len() == 2),
        "{:?}",
        t.collisions
    );
    for lane in &t.lanes {
        assert!(lane.of(SpanKind::Motion).count() > 10);
        assert!(lane
            .spans
            .iter()
            .all(|s| s.closed && s.end_utime >= s.start_utime));
        assert!(lane.total_of(&[SpanKind::Motion]) <= t.end_s());
    }

    let png = dir.path().join("t.png");
    let (ok, stdout, stderr) = parsurg(&[
        "log",
        "timeline",
        log.to_str().unwrap(),
        "--out",
        png.to_str().unwrap(),
    ]);
    assert!(ok, "{stderr}");
    let (w, h) = png_size(&png);
    // 150 px of frame and 120 px per lane.
    assert_eq!((w, h), (1600, 150 + 120 * arms.len() as u32));
    for arm in &arms {
        assert!(stdout.contains(&format!("  {arm}: moving ")), "{stdout}");
    }
    assert!(
        stdout.contains(&format!("{collisions} collision(s) ->")),
        "{stdout}"
    );
}

#[test]
fn a_trial_with_a_bowl_lock_shows_waits_and_holds_in_a_well_formed_svg() {
    let dir = tempfile::tempdir().unwrap();
    let log = dir.path().join("hcsm.lcmlog");
    let (arms, _) = trial("hcsm", "1", &log);
    let t = Timeline::from_log(&log).unwrap();
    assert_eq!(t.lanes.len(), arms.len());
    let holds: usize = t.lanes.iter().map(|l| l.of(SpanKind::Hold).count()).sum();
    let waits: f64 = t.lanes.iter().map(|l| l.total_of(&[SpanKind::Wait])).sum();
    assert!(holds >= 4, "every drop holds the bowl: {holds}");
    assert!(waits > 0.0, "one arm waits for the bowl");

    let svg = dir.path().join("t.svg");
    let (ok, _, stderr) = parsurg(&[
        "log",
        "timeline",
        log.to_str().unwrap(),
        "--out",
        svg.to_str().unwrap(),
    ]);
    assert!(ok, "{stderr}");
    let text = std::fs::read_to_string(&svg).unwrap();
    let doc = roxmltree::Document::parse(&text).expect("well-formed SVG");
    let texts: Vec<&str> = doc
        .descendants()
        .filter(|n| n.has_tag_name("text"))
        .filter_map(|n| n.text().map(str::trim))
        .collect();
    for arm in &arms {
        assert_eq!(
            texts.iter().filter(|t| **t == arm.as_str()).count(),
            1,
            "one lane named {arm}"
        );
    }
    assert!(
        texts.iter().any(|t| t.contains("hcsm")),
        "the title names the plan"
    );
}

#[test]
fn bad_input_is_a_clear_error() {
    let dir = tempfile::tempdir().unwrap();
    let not_a_log = dir.path().join("x.lcmlog");
    std::fs::write(&not_a_log, b"hello").unwrap();
    let out = dir.path().join("t.png");
    let (ok, _, stderr) = parsurg(&[
        "log",
        "timeline",
        not_a_log.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(!ok);
    assert!(stderr.contains("x.lcmlog"), "{stderr}");

    let log = dir.path().join("t.lcmlog");
    trial("case1_one_arm", "3", &log);
    let jpg = dir.path().join("t.jpg");
    let (ok, _, stderr) = parsurg(&[
        "log",
        "timeline",
        log.to_str().unwrap(),
        "--out",
        jpg.to_str().unwrap(),
    ]);
    assert!(!ok);
    assert!(
        stderr.contains("t.jpg") && stderr.contains(".svg or .png"),
        "{stderr}"
    );
    assert!(!jpg.exists());
}
