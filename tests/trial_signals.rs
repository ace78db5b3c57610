//! A trial stopped by a signal says which one: Ctrl-C (SIGINT) or `kill` (SIGTERM), in its summary.

use std::process::{Command, Stdio};
use std::time::Duration;

fn stopped_by(signal: i32) -> serde_json::Value {
    let child = Command::new(env!("CARGO_BIN_EXE_parsurg"))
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
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_secs(3));
    // SAFETY: kill(2) on our own child's pid.
    unsafe { libc::kill(child.id() as i32, signal) };
    let out = child.wait_with_output().unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    serde_json::from_str(stdout.trim())
        .unwrap_or_else(|e| panic!("{e}: {stdout}\n{}", String::from_utf8_lossy(&out.stderr)))
}

#[test]
fn sigterm_and_sigint_are_named_in_the_trials_failure() {
    for (signal, name) in [(libc::SIGTERM, "SIGTERM"), (libc::SIGINT, "SIGINT")] {
        let summary = stopped_by(signal);
        let failure = summary["failure"].as_str().unwrap_or_default();
        assert!(
            failure.starts_with(&format!("interrupted ({name}) at tick")),
            "{name}: {summary}"
        );
        assert_eq!(summary["success"], false);
    }
}
