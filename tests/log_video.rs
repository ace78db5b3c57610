//! Seeing a trial: `parsurg run … --video` (its result unchanged), `parsurg log video` and
//! `parsurg log frames`, read back with OpenCV (VideoCapture, imread).

use std::path::Path;
use std::process::{Command, Output};

use opencv::core::{Mat, Rect, Vec3b};
use opencv::prelude::*;
use opencv::{imgcodecs, videoio};
use parsurg::bus::{msg, EventLogReader, LcmMessage};

use crate::support::parsurg;

fn run_ok(cmd: &mut Command) -> Output {
    let out = cmd.output().unwrap();
    assert!(
        out.status.success(),
        "{cmd:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

const TRIAL: [&str; 6] = ["debridement", "--plan", "hcsm", "--seed", "1", "--json"];

/// Every frame of a video file, as OpenCV decodes it.
fn video_frames(path: &Path) -> Vec<Mat> {
    let mut capture =
        videoio::VideoCapture::from_file(path.to_str().unwrap(), videoio::CAP_ANY).unwrap();
    assert!(capture.is_opened().unwrap(), "{} opens", path.display());
    let mut frames = Vec::new();
    loop {
        let mut frame = Mat::default();
        if !capture.read(&mut frame).unwrap() || frame.empty() {
            break;
        }
        frames.push(frame);
    }
    frames
}

/// Pixels of `frame` in `rect` whose every channel is at least `min`.
fn bright_pixels(frame: &Mat, rect: Rect, min: u8) -> usize {
    let mut n = 0;
    for y in rect.y..rect.y + rect.height {
        for x in rect.x..rect.x + rect.width {
            let p = frame.at_2d::<Vec3b>(y, x).unwrap();
            n += usize::from(p.0.iter().all(|c| *c >= min));
        }
    }
    n
}

#[test]
fn run_video_writes_an_overlaid_video_and_leaves_the_result_unchanged() {
    let dir = tempfile::tempdir().unwrap();
    let video = dir.path().join("trial.mp4");
    let plain = run_ok(parsurg().arg("run").args(TRIAL));
    let filmed = run_ok(parsurg().arg("run").args(TRIAL).arg("--video").arg(&video));
    assert_eq!(
        String::from_utf8_lossy(&filmed.stdout),
        String::from_utf8_lossy(&plain.stdout),
        "the same summary with --video"
    );
    let said = String::from_utf8_lossy(&filmed.stderr);
    let count: usize = said
        .lines()
        .find_map(|l| l.strip_prefix("parsurg run: "))
        .and_then(|l| l.split(' ').next())
        .and_then(|n| n.parse().ok())
        .unwrap_or_else(|| panic!("no frame count in {said}"));
    let summary: serde_json::Value = serde_json::from_slice(&plain.stdout).unwrap();
    let sim_time_s = summary["sim_time_s"].as_f64().unwrap();
    // 5 frames per second of sim time, from the first streamed pair to the last tick.
    assert!(
        (count as f64 - 5.0 * sim_time_s).abs() <= 15.0,
        "{count} frames for {sim_time_s} s"
    );
    let frames = video_frames(&video);
    assert_eq!(frames.len(), count);
    let middle = &frames[count / 2];
    assert_eq!((middle.cols(), middle.rows()), (640, 480));
    // The overlay's white text (sim time, top left) over the tissue, which has no white.
    let text = bright_pixels(middle, Rect::new(10, 5, 120, 20), 200);
    let tissue = bright_pixels(middle, Rect::new(250, 200, 120, 20), 200);
    assert!(text > 20 && tissue == 0, "text {text}, tissue {tissue}");
    // For a person to look at.
    let look = Path::new(env!("CARGO_TARGET_TMPDIR")).join("run_video_middle_frame.png");
    imgcodecs::imwrite(look.to_str().unwrap(), middle, &opencv::core::Vector::new()).unwrap();
}

#[test]
fn log_frames_writes_every_logged_stereo_pair_as_lossless_pngs() {
    let dir = tempfile::tempdir().unwrap();
    let log = dir.path().join("trial.lcmlog");
    run_ok(
        parsurg()
            .arg("run")
            .args(TRIAL)
            .args(["--frame-rate-hz", "1", "--log"])
            .arg(&log),
    );
    let pairs: Vec<msg::StereoFrame> = EventLogReader::open(&log)
        .unwrap()
        .map(Result::unwrap)
        .filter(|e| e.channel == "ECM/stereo")
        .map(|e| msg::StereoFrame::decode(&e.data).unwrap())
        .collect();
    assert!(pairs.len() > 20, "{} pairs", pairs.len());
    let out = dir.path().join("frames");
    run_ok(
        parsurg()
            .args(["log", "frames"])
            .arg(&log)
            .arg("--out")
            .arg(&out),
    );
    let mut names: Vec<String> = std::fs::read_dir(&out)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    assert_eq!(names.len(), 2 * pairs.len());
    for (k, pair) in pairs.iter().enumerate().step_by(7) {
        for (which, eye) in [("left", &pair.left), ("right", &pair.right)] {
            let name = format!("{:05}_t{:.3}s_{which}.png", k + 1, pair.utime as f64 * 1e-6);
            let image =
                imgcodecs::imread(out.join(&name).to_str().unwrap(), imgcodecs::IMREAD_COLOR)
                    .unwrap();
            assert_eq!(image.data_bytes().unwrap(), &eye.data[..], "{name}");
        }
    }

    // The same log as a video at 2 fps.
    let video = dir.path().join("trial.mp4");
    let made = run_ok(
        parsurg()
            .args(["log", "video"])
            .arg(&log)
            .args(["--fps", "2", "--out"])
            .arg(&video),
    );
    let said = String::from_utf8_lossy(&made.stderr);
    assert!(said.contains("frames at 2 fps"), "{said}");
    assert!(video_frames(&video).len() > 40);
}

#[test]
fn a_log_without_stereo_pairs_makes_no_video_and_says_why() {
    let dir = tempfile::tempdir().unwrap();
    let log = dir.path().join("samples.lcmlog");
    run_ok(parsurg().args(["lcm", "samples", "--out"]).arg(&log));
    let out = parsurg()
        .args(["log", "video"])
        .arg(&log)
        .arg("--out")
        .arg(dir.path().join("none.mp4"))
        .output()
        .unwrap();
    let said = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{said}");
    assert!(
        said.contains("holds no ECM/stereo pair") && said.contains("--frame-rate-hz"),
        "{said}"
    );
}
