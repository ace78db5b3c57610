//! Helpers of the transport and distributed tests: private udpm URLs, child processes that are killed
//! when the test ends, waiting for a line of their output, and the Java LCM tools' jar.

use std::io::{BufRead, BufReader, Read};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use parsurg::bus::lcm_tools;

pub use super::{parsurg, repo as repo_file};

/// A udpm URL on a port the OS says is free now (never LCM's default 7667; tests sharing a test binary
/// each get their own), with ttl=0 (this host only) and a receive buffer raised for large messages.
/// `_offset` keeps each call site readable as "the test's first/second bus".
pub fn private_udpm(_offset: u16) -> String {
    let port = std::net::UdpSocket::bind("127.0.0.1:0")
        .and_then(|s| s.local_addr())
        .map(|a| a.port())
        .expect("a free UDP port");
    format!("udpm://239.255.76.67:{port}?ttl=0&recv_buf_size=4194304")
}

/// Runs a command to completion; panics with its output if it fails.
pub fn run_ok(command: &mut Command) -> String {
    let output = command
        .output()
        .unwrap_or_else(|e| panic!("cannot run {command:?}: {e}"));
    assert!(
        output.status.success(),
        "{command:?} failed ({}):\n{}\n{}",
        output.status,
        String::from_utf8_lossy(&output.stdout),
        String::from_utf8_lossy(&output.stderr)
    );
    String::from_utf8(output.stdout).expect("UTF-8 output")
}

/// A child process killed (SIGKILL) when dropped, with its stdout or stderr lines readable.
pub struct Spawned {
    pub child: Child,
    lines: mpsc::Receiver<String>,
    pub seen: Vec<String>,
}

impl Spawned {
    /// Spawns `command`, reading the lines of its stderr (`from_stderr`) or stdout.
    pub fn new(command: &mut Command, from_stderr: bool) -> Self {
        if from_stderr {
            command.stderr(Stdio::piped());
        } else {
            command.stdout(Stdio::piped());
        }
        let mut child = command
            .spawn()
            .unwrap_or_else(|e| panic!("cannot spawn {command:?}: {e}"));
        let stream: Box<dyn Read + Send> = if from_stderr {
            Box::new(child.stderr.take().unwrap())
        } else {
            Box::new(child.stdout.take().unwrap())
        };
        let (tx, lines) = mpsc::channel();
        std::thread::spawn(move || {
            for line in BufReader::new(stream).lines().map_while(Result::ok) {
                if tx.send(line).is_err() {
                    break;
                }
            }
        });
        Self {
            child,
            lines,
            seen: Vec::new(),
        }
    }

    /// Waits (at most 30 s, a guard against a hang) for a line containing `needle`.
    pub fn wait_for(&mut self, needle: &str) -> String {
        let deadline = Instant::now() + Duration::from_secs(30);
        loop {
            let left = deadline.saturating_duration_since(Instant::now());
            match self.lines.recv_timeout(left) {
                Ok(line) => {
                    self.seen.push(line.clone());
                    if line.contains(needle) {
                        return line;
                    }
                }
                Err(_) => panic!("no line with `{needle}`; saw:\n{}", self.seen.join("\n")),
            }
        }
    }

    /// Every remaining line, after the process closed its stream.
    pub fn rest(&mut self) -> Vec<String> {
        while let Ok(line) = self.lines.recv_timeout(Duration::from_secs(30)) {
            self.seen.push(line);
        }
        self.seen.clone()
    }

    /// Sends SIGINT (what Ctrl-C sends) and waits for the exit.
    pub fn interrupt(&mut self) -> std::process::ExitStatus {
        // SAFETY: plain kill(2) on our own child's pid.
        unsafe { libc::kill(self.child.id() as i32, libc::SIGINT) };
        self.child.wait().unwrap()
    }
}

impl Drop for Spawned {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// Compiles `tests/bus_transport/LcmCheck.java` against lcm.jar and the types jar into `out`; returns the
/// class path that runs it (the same jars lcm-spy runs with).
pub fn compile_lcm_check(types_jar: &Path, out: &Path) -> String {
    // The class path lcm-spy runs with (its type database also loads the spy classes, which need jchart2d).
    let class_path = format!(
        "{}:{}:{}",
        lcm_tools::LCM_JAR,
        lcm_tools::JCHART2D_JAR,
        types_jar.display()
    );
    run_ok(
        Command::new("javac")
            .args(["-nowarn", "-cp", &class_path, "-d"])
            .arg(out)
            .arg(repo_file("tests/bus_transport/LcmCheck.java")),
    );
    format!("{class_path}:{}", out.display())
}

/// The parsurg types jar, built (or reused from target/) the way `parsurg spy` does.
pub fn types_jar() -> PathBuf {
    let out = run_ok(parsurg().args(["spy", "--print-jar"]));
    PathBuf::from(out.trim())
}
