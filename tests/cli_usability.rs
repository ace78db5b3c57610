//! The command line's small courtesies: `perceive` takes the camera beside its images and says which,
//! `spy` without a display says how to get one and caches its jar outside the source tree, unknown
//! plan and scene names list the known ones, no ANSI colours off a terminal, `run --realtime` shows
//! progress, and `log record --ack-as` leaves with the trial.

use std::io::Read as _;
use std::path::Path;
use std::process::{Command, Output, Stdio};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use parsurg::bus::{msg, EventLogReader, Lcm, LcmMessage};

use crate::support::parsurg;

use crate::support::stderr;

use crate::support::stdout;

fn run_ok(cmd: &mut Command) -> Output {
    let out = cmd.output().unwrap();
    assert!(out.status.success(), "{cmd:?}: {}", stderr(&out));
    out
}

fn render(dir: &Path) {
    run_ok(
        parsurg()
            .args(["render", "--scene", "debridement", "--seed", "3", "--out"])
            .arg(dir),
    );
}

fn perceive(left: &Path, right: &Path, extra: &[&str]) -> Output {
    run_ok(
        parsurg()
            .arg("perceive")
            .arg("--left")
            .arg(left)
            .arg("--right")
            .arg(right)
            .args(["--task", "debridement", "--json"])
            .args(extra),
    )
}

#[test]
fn perceive_uses_the_camera_beside_its_images_and_says_which() {
    let dir = tempfile::tempdir().unwrap();
    let frames = dir.path().join("frames");
    render(&frames);
    let (left, right) = (frames.join("left.png"), frames.join("right.png"));
    let camera = frames.join("camera.toml");

    let explicit = perceive(&left, &right, &["--camera", camera.to_str().unwrap()]);
    let beside = perceive(&left, &right, &[]);
    assert_eq!(stdout(&beside), stdout(&explicit), "the same detections");
    assert!(
        stderr(&beside).contains(&format!("parsurg perceive: camera {}", camera.display())),
        "{}",
        stderr(&beside)
    );

    // Without a camera.toml beside them: the models folder's, and said so.
    let bare = dir.path().join("bare");
    std::fs::create_dir(&bare).unwrap();
    for f in ["left.png", "right.png"] {
        std::fs::copy(frames.join(f), bare.join(f)).unwrap();
    }
    let fallback = perceive(&bare.join("left.png"), &bare.join("right.png"), &[]);
    let said = stderr(&fallback);
    assert!(
        said.contains("parsurg perceive: camera ") && said.trim_end().ends_with("ecm.toml"),
        "{said}"
    );
    assert_ne!(
        stdout(&fallback),
        stdout(&beside),
        "the scene's placement of the camera is not models/ecm.toml's"
    );
}

#[test]
fn spy_without_a_display_says_how_to_get_one() {
    let out = parsurg()
        .args(["spy", "--url", "udpm://239.255.76.67:7699?ttl=0"])
        .env_remove("DISPLAY")
        .output()
        .unwrap();
    let said = stderr(&out);
    assert_eq!(out.status.code(), Some(1), "{said}");
    assert!(
        said.contains("DISPLAY is not set") && said.contains("xvfb-run -a parsurg spy"),
        "{said}"
    );
    assert!(!said.contains("Exception"), "no Java stack trace: {said}");
}

#[test]
fn spy_builds_its_jar_in_the_cache_folder_not_the_source_tree() {
    let cache = tempfile::tempdir().unwrap();
    let out = run_ok(
        parsurg()
            .args(["spy", "--print-jar"])
            .env("XDG_CACHE_HOME", cache.path()),
    );
    let jar = std::path::PathBuf::from(stdout(&out).trim());
    assert!(jar.is_file(), "{}", jar.display());
    assert!(
        jar.starts_with(cache.path().join("parsurg")),
        "{} is not under $XDG_CACHE_HOME/parsurg",
        jar.display()
    );
    assert!(!jar.starts_with(env!("CARGO_MANIFEST_DIR")));
}

#[test]
fn unknown_plan_and_scene_names_list_the_known_ones() {
    let out_dir = tempfile::tempdir().unwrap();
    let out_dir = out_dir.path().join("results");
    let out_arg = out_dir.to_str().unwrap();
    let cases: [&[&str]; 5] = [
        &["run", "debridement", "--plan", "nosuch", "--seed", "1"],
        &["run", "debridement", "--plan", "hcsm", "--scene", "nosuch"],
        &["scene", "--scene", "nosuch", "--json"],
        &[
            "experiment",
            "debridement",
            "--scene",
            "nosuch",
            "--out",
            out_arg,
        ],
        &["exec", "mts", "--plan", "nosuch", "--url", "memq://"],
    ];
    for args in cases {
        let out = parsurg().args(args).output().unwrap();
        let said = stderr(&out);
        assert_eq!(out.status.code(), Some(1), "{args:?}: {said}");
        if said.contains("unknown plan") {
            assert!(said.contains("unknown plan `nosuch`"), "{said}");
            for plan in [
                "case1_one_arm",
                "case3_parallel",
                "caseA_single",
                "hcsm",
                "parallel",
            ] {
                assert!(said.contains(plan), "{args:?} does not list {plan}: {said}");
            }
        } else {
            assert!(said.contains("unknown scene `nosuch`"), "{args:?}: {said}");
            assert!(
                said.contains("debridement, debridement3, mts, mts3"),
                "{args:?}: {said}"
            );
        }
    }
    // The experiment refused its --scene before writing anything.
    assert!(!out_dir.exists());
}

/// A script whose only command is refused by the arm (far out of reach): the sim logs a WARN.
fn refused_script(dir: &Path) -> std::path::PathBuf {
    let script = dir.join("refused.jsonl");
    std::fs::write(
        &script,
        "{\"at_s\":0.0,\"arm\":\"PSM1\",\"move_cp\":{\"position\":[5.0,5.0,5.0]}}\n",
    )
    .unwrap();
    script
}

#[test]
fn warnings_carry_no_ansi_colours_when_stderr_is_not_a_terminal() {
    let dir = tempfile::tempdir().unwrap();
    let out = run_ok(
        parsurg()
            .args([
                "sim",
                "--scene",
                "debridement",
                "--seed",
                "1",
                "--duration-s",
                "0.1",
            ])
            .arg("--script")
            .arg(refused_script(dir.path())),
    );
    let said = stderr(&out);
    assert!(said.contains("WARN"), "the refusal is logged: {said}");
    assert!(!said.contains('\u{1b}'), "ANSI escape in {said:?}");
}

#[test]
fn run_realtime_shows_the_sim_time_as_it_goes() {
    // The debridement scene with a 2.5 s limit: the trial ends at the limit, 2.5 s of wall time.
    let dir = tempfile::tempdir().unwrap();
    let scenes = Path::new(env!("CARGO_MANIFEST_DIR")).join("models/scenes");
    let text = std::fs::read_to_string(scenes.join("debridement.toml")).unwrap();
    assert!(text.contains("timeout_s = 120.0"));
    let short = dir.path().join("short.toml");
    let text = text.replace("timeout_s = 120.0", "timeout_s = 2.5");
    // The arm files are named relative to the scene file: keep them reachable from the copy.
    let text = text.replace("\"../dvrk/", &format!("\"{}/../dvrk/", scenes.display()));
    std::fs::write(&short, text).unwrap();
    let out = run_ok(
        parsurg()
            .args([
                "run",
                "debridement",
                "--plan",
                "hcsm",
                "--seed",
                "1",
                "--realtime",
                "--json",
            ])
            .arg("--scene")
            .arg(&short),
    );
    let said = stderr(&out);
    let shown: Vec<&str> = said
        .lines()
        .filter(|l| l.starts_with("parsurg run: sim time "))
        .collect();
    assert!(shown.len() >= 2, "progress lines: {said}");
    assert!(
        shown
            .iter()
            .any(|l| l.starts_with("parsurg run: sim time 1.")),
        "{shown:?}"
    );
    let summary: serde_json::Value = serde_json::from_str(&stdout(&out)).unwrap();
    assert_eq!(summary["success"], false, "{summary}");
}

#[test]
fn log_record_as_a_lockstep_peer_ends_with_the_trial() {
    let dir = tempfile::tempdir().unwrap();
    let log = dir.path().join("trial.lcmlog");
    let port = std::net::UdpSocket::bind("0.0.0.0:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let url = format!("udpm://239.255.76.67:{port}?ttl=0&recv_buf_size=4194304");
    let mut recorder = parsurg()
        .args([
            "log", "record", "--url", &url, "--ack-as", "logger", "--out",
        ])
        .arg(&log)
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // This test is the sim: publish the join tick until the recorder acknowledges it.
    let bus = Lcm::new(&url).unwrap();
    let acks: Arc<Mutex<Vec<msg::ClockAck>>> = Arc::default();
    let heard = Arc::clone(&acks);
    bus.subscribe("sim/ack", move |m| {
        heard
            .lock()
            .unwrap()
            .push(msg::ClockAck::decode(m.data).unwrap());
    })
    .unwrap();
    let tick = msg::ClockTick {
        utime: 0,
        tick: -1,
        period_us: 10_000,
        real_time: false,
        run_id: 42,
    };
    let deadline = Instant::now() + Duration::from_secs(20);
    loop {
        assert!(Instant::now() < deadline, "the recorder never acknowledged");
        bus.publish("sim/clock", &tick.encode()).unwrap();
        std::thread::sleep(Duration::from_millis(100));
        bus.handle_pending().unwrap();
        if acks
            .lock()
            .unwrap()
            .iter()
            .any(|ack| ack.peer == "logger" && ack.tick == -1)
        {
            break;
        }
    }
    // The summary of the run the recorder joined (42) ends it.
    let summary = msg::TrialSummary {
        run_id: tick.run_id,
        ..Default::default()
    };
    bus.publish("sim/trial", &summary.encode()).unwrap();
    let deadline = Instant::now() + Duration::from_secs(10);
    let status = loop {
        if let Some(status) = recorder.try_wait().unwrap() {
            break status;
        }
        assert!(
            Instant::now() < deadline,
            "the recorder is still running 10 s after sim/trial"
        );
        std::thread::sleep(Duration::from_millis(50));
    };
    let mut said = String::new();
    recorder
        .stderr
        .take()
        .unwrap()
        .read_to_string(&mut said)
        .unwrap();
    assert!(status.success(), "{said}");
    let channels: Vec<String> = EventLogReader::open(&log)
        .unwrap()
        .map(|e| e.unwrap().channel)
        .collect();
    assert!(channels.contains(&"sim/clock".to_owned()), "{channels:?}");
    assert_eq!(
        channels.last().map(String::as_str),
        Some("sim/trial"),
        "{channels:?}"
    );
}
