//! A lab's C++ executive (cpp/examples/lab_executive.cpp, lcm-gen's C++ headers, liblcm) runs
//! debridement Case I against `parsurg sim` and `parsurg perceive --live` over udpm.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::OnceLock;
use std::time::{Duration, Instant};

use crate::support::parsurg;

/// The example built as the README says (lcm-gen's headers, liblcm), once for this test binary.
fn lab_executive() -> &'static Path {
    static BUILT: OnceLock<PathBuf> = OnceLock::new();
    BUILT.get_or_init(|| {
        let dir =
            Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("lab-{}", std::process::id()));
        build(&dir)
    })
}

fn build(dir: &Path) -> PathBuf {
    let include = dir.join("lcm-cpp");
    let headers = parsurg()
        .args(["lcm", "cpp-headers", "--out"])
        .arg(&include)
        .output()
        .unwrap();
    assert!(headers.status.success());
    let binary = dir.join("lab_executive");
    let built = Command::new("g++")
        .args(["-std=c++11", "-O1", "-Wall", "-Werror", "-I"])
        .arg(&include)
        .arg(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/cpp/examples/lab_executive.cpp"
        ))
        .args(["-llcm", "-o"])
        .arg(&binary)
        .output()
        .unwrap();
    assert!(
        built.status.success(),
        "{}",
        String::from_utf8_lossy(&built.stderr)
    );
    binary
}

#[test]
fn the_cpp_lab_executive_gives_up_with_a_hint_when_no_sim_answers() {
    let url = free_url();
    let start = Instant::now();
    let out = Command::new(lab_executive())
        .args([url.as_str(), "1"])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    assert!(
        start.elapsed() < Duration::from_secs(20),
        "gave up after {:?}",
        start.elapsed()
    );
    assert!(
        stderr.contains("nothing from the sim on")
            && stderr.contains(&url)
            && stderr.contains("for 1 s")
            && stderr.contains("parsurg sim --peers lab,perception"),
        "{stderr}"
    );
}

fn free_url() -> String {
    let port = std::net::UdpSocket::bind("0.0.0.0:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    format!("udpm://239.255.76.67:{port}?ttl=0&recv_buf_size=4194304")
}

#[test]
fn the_cpp_lab_executive_clears_the_tissue_through_parsurg_sim() {
    let binary = lab_executive();

    let url = free_url();
    let sim = parsurg()
        .args([
            "sim",
            "--scene",
            "debridement",
            "--seed",
            "1",
            "--url",
            &url,
            "--peers",
            "lab,perception",
        ])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut perception = parsurg()
        .args([
            "perceive",
            "--live",
            "--url",
            &url,
            "--scene",
            "debridement",
            "--seed",
            "1",
        ])
        .spawn()
        .unwrap();
    let mut lab = Command::new(binary)
        .arg(&url)
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    let deadline = Instant::now() + Duration::from_secs(120);
    while lab.try_wait().unwrap().is_none() {
        if Instant::now() > deadline {
            let _ = lab.kill();
            let _ = perception.kill();
            panic!("the lab executive did not finish");
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    let lab = lab.wait_with_output().unwrap();
    let sim = sim.wait_with_output().unwrap();
    let _ = perception.wait();
    let lab_out = String::from_utf8_lossy(&lab.stdout);
    assert!(lab.status.success(), "{lab_out}");
    assert!(lab_out.starts_with("success=1"), "{lab_out}");
    // What README.md shows it printing ("Driving parsurg from C++").
    let readme =
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/README.md")).unwrap();
    let (line, shown) = readme
        .lines()
        .enumerate()
        .find_map(|(i, l)| {
            l.starts_with("target/lab_executive \"$URL\"")
                .then(|| l.split_once("# ").map(|(_, s)| (i + 1, s)))
                .flatten()
        })
        .expect("README.md shows the lab executive's output");
    let shown = shown.trim_end_matches(" ...");
    assert!(
        lab_out.starts_with(shown),
        "README.md:{line}: update this line: it shows `{shown}`, the lab executive printed `{}`",
        lab_out.trim_end()
    );
    let summary: serde_json::Value = serde_json::from_slice(&sim.stdout)
        .unwrap_or_else(|e| panic!("{e}: {}", String::from_utf8_lossy(&sim.stderr)));
    assert_eq!(
        summary["plan"], "lab_executive",
        "named by the lab's exec/event"
    );
    assert_eq!(summary["success"], true, "{summary}");
    assert_eq!(
        summary["pieces_in_bowl"], summary["pieces_total"],
        "{summary}"
    );
    assert_eq!(
        summary["max_concurrent_moving_arms"], 1,
        "Case I moves one arm"
    );
}
