//! Live monitoring without a display: while a `--realtime` trial runs in separate processes, a Java
//! subscriber on the jars `parsurg spy` runs lcm-spy with (lcm.jar, jchart2d, the lcm-gen types jar)
//! decodes every channel of the live traffic, with lcm-spy's own type database.

use crate::support::transport as common;

use std::collections::BTreeSet;
use std::process::Command;
use std::time::{Duration, Instant};

use common::{parsurg, Spawned};
use parsurg::bus::{msg, Lcm};

/// One 640×480 stereo pair's pixels (two BGR images).
const STEREO_FRAME_BYTES: u64 = 2 * 640 * 480 * 3;

#[test]
fn a_realtime_trial_decodes_on_every_channel_with_the_spy_jar() {
    let jar = common::types_jar();
    let dir = tempfile::tempdir().unwrap();
    let class_path = common::compile_lcm_check(&jar, dir.path());
    let port = std::net::UdpSocket::bind("0.0.0.0:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let url = format!("udpm://239.255.76.67:{port}?ttl=0&recv_buf_size=4194304");
    let args = |extra: &[&str]| {
        let mut all = extra.to_vec();
        all.extend_from_slice(&["--url", &url]);
        all.iter().map(|s| s.to_string()).collect::<Vec<_>>()
    };
    let mut sim = Spawned::new(
        parsurg().args(args(&[
            "sim",
            "--scene",
            "debridement",
            "--seed",
            "1",
            "--plan",
            "hcsm",
            "--realtime",
            "--peers",
            "exec,perception",
        ])),
        false,
    );
    let _exec = Spawned::new(
        parsurg().args(args(&[
            "exec",
            "debridement",
            "--plan",
            "hcsm",
            "--seed",
            "1",
        ])),
        true,
    );
    let _perception = Spawned::new(
        parsurg().args(args(&[
            "perceive",
            "--live",
            "--scene",
            "debridement",
            "--seed",
            "1",
        ])),
        true,
    );
    // Start the decoder once every process is up (liblcm's start-up self test is not parsurg's).
    let bus = std::sync::Arc::new(Lcm::new(&url).unwrap());
    let ticks = parsurg::bus::Inbox::<msg::ClockTick>::new(bus.clone(), "sim/clock").unwrap();
    let deadline = Instant::now() + Duration::from_secs(30);
    while !ticks.drain().iter().any(|t| t.message.tick >= 0) {
        assert!(Instant::now() < deadline, "the trial did not start");
        bus.handle_timeout(Duration::from_millis(20)).unwrap();
    }

    // Java's LCM (lcm-spy's) cannot raise its socket buffer: it gets net.core.rmem_default, and a
    // stereo pair (1.8 MB in 29 fragments) arrives whole only if that holds it.
    let rmem_default: u64 = std::fs::read_to_string("/proc/sys/net/core/rmem_default")
        .ok()
        .and_then(|s| s.trim().parse().ok())
        .unwrap_or(0);
    let frames_fit = rmem_default >= 2 * STEREO_FRAME_BYTES;
    let mut channels: BTreeSet<String> = [
        "sim/clock",
        "sim/ack",
        "sim/ground_truth",
        "exec/event",
        "ECM/capture",
        "perception/detections",
        "PSM1/move_cp",
        "PSM1/jaw/move_jp",
    ]
    .into_iter()
    .map(String::from)
    .collect();
    for arm in ["PSM1", "PSM2"] {
        for verb in [
            "measured_js",
            "measured_cp",
            "setpoint_cp",
            "jaw/measured_js",
            "operating_state",
        ] {
            channels.insert(format!("{arm}/{verb}"));
        }
    }
    // Types: clock tick and ack, poses, exec event, capture, detections, Cartesian and joint command,
    // joint and Cartesian state, operating state (+ the stereo frame when it fits).
    let mut wanted = 11;
    if frames_fit {
        channels.insert("ECM/stereo".into());
        wanted += 1;
    }
    // Wait for every channel, not only for `wanted` types: a type heard on one channel (joint
    // states) does not mean its other channels (the jaw's move_jp) were heard yet.
    let all: Vec<&str> = channels.iter().map(String::as_str).collect();
    let out = Command::new("java")
        .args([
            "-cp",
            &class_path,
            "LcmCheck",
            "live",
            &url,
            &wanted.to_string(),
            &all.join(","),
        ])
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{text}");
    assert!(text.contains(&format!("decoded {wanted}")), "{text}");
    let decoded: BTreeSet<String> = text
        .lines()
        .filter_map(|l| l.strip_prefix("OK "))
        .filter_map(|l| l.split_whitespace().next())
        .map(String::from)
        .collect();
    // Every message lcm-spy heard decoded (LcmCheck fails on any other); every channel of the trial
    // so far is among them.
    let missing: Vec<_> = channels.difference(&decoded).collect();
    assert!(missing.is_empty(), "not decoded live: {missing:?}\n{text}");
    let status = sim.interrupt();
    assert_eq!(status.code(), Some(130));
}
