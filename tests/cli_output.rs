//! Every command that prints, with its standard output closed (a pipe whose reader has gone, as
//! `| head` leaves it) and full (`> /dev/full`): a closed pipe ends the command quietly with exit 0,
//! a full disk is an error naming standard output (exit 1); never a panic.

use std::os::fd::{FromRawFd, OwnedFd};
use std::path::Path;
use std::process::{Output, Stdio};

use crate::support::parsurg;

use crate::support::repo;

/// The write end of a pipe whose read end is already closed: every write fails with EPIPE.
fn closed_pipe() -> Stdio {
    let mut fds = [0; 2];
    // SAFETY: pipe(2) fills two new descriptors, each owned once below.
    assert_eq!(unsafe { libc::pipe(fds.as_mut_ptr()) }, 0);
    // SAFETY: fresh descriptors from pipe(2), not owned elsewhere.
    let (read, write) = unsafe { (OwnedFd::from_raw_fd(fds[0]), OwnedFd::from_raw_fd(fds[1])) };
    drop(read);
    Stdio::from(write)
}

fn dev_full() -> Stdio {
    Stdio::from(
        std::fs::OpenOptions::new()
            .write(true)
            .open("/dev/full")
            .unwrap(),
    )
}

fn with_stdout(args: &[&str], stdout: Stdio, stdin: &str) -> Output {
    use std::io::Write;
    let mut child = parsurg()
        .args(args)
        .stdout(stdout)
        .stdin(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut input = child.stdin.take().unwrap();
    let _ = input.write_all(stdin.as_bytes());
    drop(input);
    child.wait_with_output().unwrap()
}

/// The commands that print, with what they read on stdin.
fn printing_commands(dir: &Path) -> Vec<(Vec<String>, &'static str)> {
    let samples = dir.join("samples.lcmlog");
    let made = parsurg()
        .args(["lcm", "samples", "--out"])
        .arg(&samples)
        .output()
        .unwrap();
    assert!(made.status.success());
    let s = |v: &[&str]| v.iter().map(|s| s.to_string()).collect::<Vec<_>>();
    let hcsm = repo("models/plans/hcsm.scxml");
    let hcsm = hcsm.to_str().unwrap();
    let samples = samples.to_str().unwrap().to_owned();
    let headers = dir.join("headers");
    vec![
        (
            s(&["scene", "--scene", "debridement", "--seed", "1", "--json"]),
            "",
        ),
        (s(&["plan", "check", hcsm]), ""),
        (s(&["plan", "export", hcsm]), ""),
        (s(&["plan", "export", "--format", "mermaid", hcsm]), ""),
        (s(&["log", "dump", &samples]), ""),
        (
            s(&["lcm", "cpp-headers", "--out", headers.to_str().unwrap()]),
            "",
        ),
        (s(&["kin", "fk"]), "0,0,0.12,0,0,0\n0,0,0.1,0,0,0\n"),
    ]
}

#[test]
fn a_closed_stdout_ends_every_printing_command_quietly_with_exit_0() {
    let dir = tempfile::tempdir().unwrap();
    for (args, stdin) in printing_commands(dir.path()) {
        let args: Vec<&str> = args.iter().map(String::as_str).collect();
        let out = with_stdout(&args, closed_pipe(), stdin);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(0), "{args:?}: {stderr}");
        assert!(!stderr.contains("panicked"), "{args:?}: {stderr}");
        assert!(!stderr.contains("error"), "{args:?}: {stderr}");
    }
}

#[test]
fn a_full_stdout_is_an_error_naming_it_for_every_printing_command() {
    let dir = tempfile::tempdir().unwrap();
    for (args, stdin) in printing_commands(dir.path()) {
        let args: Vec<&str> = args.iter().map(String::as_str).collect();
        let out = with_stdout(&args, dev_full(), stdin);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{args:?}: {stderr}");
        assert!(!stderr.contains("panicked"), "{args:?}: {stderr}");
        assert!(
            stderr.contains("cannot write to standard output: No space left on device"),
            "{args:?}: {stderr}"
        );
    }
}

#[test]
fn kin_refuses_non_finite_and_wrong_length_seeds_naming_the_flag() {
    for (seed, want) in [
        ("nan,0,0,0,0,0", "--seed value 1 is `NaN`"),
        ("0,0,inf,0,0,0", "--seed value 3 is `inf`"),
        (
            "0,0,0.1",
            "--seed takes 6 comma-separated joint values, got 3",
        ),
    ] {
        let out = with_stdout(
            &["kin", "ik", "--seed", seed],
            Stdio::piped(),
            "0,0,-0.1,1,0,0,0,1,0,0,0,1\n",
        );
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{seed}");
        assert!(stderr.contains(want), "{seed}: {stderr}");
        assert!(
            out.stdout.is_empty(),
            "{seed}: nothing computed from a bad seed"
        );
    }
    // Lines on stdin: each bad value named, processing goes on.
    let out = with_stdout(
        &["kin", "fk"],
        Stdio::piped(),
        "nan,0,0.1,0,0,0\n0,0,0.1,0\n",
    );
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert_eq!(out.status.code(), Some(1));
    assert!(
        stdout.contains("line 1: value 1 `nan` is not a finite number"),
        "{stdout}"
    );
    assert!(
        stdout.contains("line 2: expected 6 comma-separated values, got 4"),
        "{stdout}"
    );
}
