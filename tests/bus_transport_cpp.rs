//! Lab C++ against parsurg over LCM: `parsurg lcm cpp-headers` writes lcm-gen's C++ headers, g++ builds
//! cpp/examples/move_and_read.cpp with them and liblcm, and it drives `parsurg lcm echo` on a private udpm port.

use crate::support::transport as common;

use std::process::Command;

use common::{parsurg, private_udpm, repo_file, run_ok, Spawned};

#[test]
fn cpp_example_sends_move_jp_and_reads_measured_js_from_parsurg() {
    let dir = tempfile::tempdir().unwrap();
    let include = dir.path().join("lcm-cpp");
    let listed = run_ok(
        parsurg()
            .args(["lcm", "cpp-headers", "--out"])
            .arg(&include),
    );
    for header in [
        "parsurg/joint_command_t.hpp",
        "parsurg/joint_state_t.hpp",
        "parsurg/stereo_frame_t.hpp",
    ] {
        assert!(
            include.join(header).is_file(),
            "{header} missing; listed:\n{listed}"
        );
    }
    let binary = dir.path().join("move_and_read");
    run_ok(
        Command::new("g++")
            .args(["-std=c++11", "-Wall", "-Werror", "-I"])
            .arg(&include)
            .arg(repo_file("cpp/examples/move_and_read.cpp"))
            .args(["-llcm", "-o"])
            .arg(&binary),
    );

    let url = private_udpm(0);
    let mut echo = Spawned::new(
        parsurg().args(["lcm", "echo", "--count", "1", "--url", &url]),
        true,
    );
    echo.wait_for("answering");
    let out = run_ok(Command::new(&binary).arg(&url));
    assert!(
        out.starts_with(
            "PSM1/measured_js utime=0 joints=6 yaw=0.100000 pitch=-0.200000 insertion=0.120000"
        ),
        "{out}"
    );
    assert!(echo.child.wait().unwrap().success());
    assert!(echo.rest().join("\n").contains("answered 1 commands"));
}
