//! `parsurg spy` headless: under a private Xvfb display, the exact lcm-spy launch opens its window while
//! parsurg publishes every type, and a Java subscriber on the same jars decodes that live traffic.

use crate::support::transport as common;

use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use common::{parsurg, private_udpm, Spawned};
use parsurg::bus::{registry, Lcm};

/// A private X server, killed when dropped.
struct Xvfb {
    child: std::process::Child,
    display: String,
}

impl Xvfb {
    fn start() -> Self {
        // -displayfd 1: Xvfb picks a free display and writes its number on stdout once it is ready.
        let mut child = Command::new("Xvfb")
            .args([
                "-displayfd",
                "1",
                "-screen",
                "0",
                "1280x800x24",
                "-nolisten",
                "tcp",
            ])
            .stdout(Stdio::piped())
            .stderr(Stdio::null())
            .spawn()
            .expect("Xvfb runs (package xvfb, scripts/install-deps.sh)");
        let mut line = String::new();
        std::io::BufRead::read_line(
            &mut std::io::BufReader::new(child.stdout.take().unwrap()),
            &mut line,
        )
        .unwrap();
        let number: u32 = line
            .trim()
            .parse()
            .unwrap_or_else(|_| panic!("Xvfb printed {line:?}, not a display"));
        Self {
            child,
            display: format!(":{number}"),
        }
    }

    /// Names of the windows on the display (`xwininfo -root -tree`).
    fn windows(&self) -> String {
        let out = Command::new("xwininfo")
            .args(["-root", "-tree", "-display", &self.display])
            .output()
            .unwrap();
        String::from_utf8_lossy(&out.stdout).into_owned()
    }
}

impl Drop for Xvfb {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

#[test]
fn spy_opens_under_xvfb_and_live_traffic_decodes_with_its_jar() {
    let jar = common::types_jar();
    let dir = tempfile::tempdir().unwrap();
    let class_path = common::compile_lcm_check(&jar, dir.path());
    let url = private_udpm(0);
    let bus = Lcm::new(&url).unwrap();
    let publish = || {
        for info in registry::all() {
            bus.publish(info.type_name, &(info.sample)()).unwrap();
        }
    };

    let x = Xvfb::start();
    let mut spy = Spawned::new(
        parsurg()
            .args(["spy", "--url", &url])
            .env("DISPLAY", &x.display),
        true,
    );
    spy.wait_for("lcm.spy.Spy"); // parsurg's launch line, just before exec
    let deadline = Instant::now() + Duration::from_secs(30);
    while !x.windows().contains("\"LCM Spy\"") {
        assert!(
            spy.child.try_wait().unwrap().is_none(),
            "lcm-spy exited: {:?}",
            spy.rest()
        );
        assert!(
            Instant::now() < deadline,
            "no LCM Spy window; windows:\n{}",
            x.windows()
        );
        publish();
        std::thread::sleep(Duration::from_millis(200));
    }
    publish();
    std::thread::sleep(Duration::from_millis(500));
    assert!(
        spy.child.try_wait().unwrap().is_none(),
        "lcm-spy still runs with traffic: {:?}",
        spy.rest()
    );

    let wanted = registry::all().len().to_string();
    let mut live = Spawned::new(
        Command::new("java").args(["-cp", &class_path, "LcmCheck", "live", &url, &wanted]),
        false,
    );
    live.wait_for("ready");
    let deadline = Instant::now() + Duration::from_secs(30);
    while live.child.try_wait().unwrap().is_none() && Instant::now() < deadline {
        publish();
        std::thread::sleep(Duration::from_millis(100));
    }
    let status = live.child.wait().unwrap();
    let output = live.rest().join("\n");
    assert!(status.success(), "{output}");
    assert!(output.contains(&format!("decoded {wanted}")), "{output}");
}
