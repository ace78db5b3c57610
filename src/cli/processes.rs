//! `parsurg run … --processes`: the trial's four components as OS processes of their own (logger,
//! sim, executive, perception) on a private udpm:// bus; the sim's summary is the run's.

use std::io::{BufRead, BufReader, Read};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use anyhow::Context as _;
use parsurg::experiment::TrialResult;
use parsurg::trial::TrialConfig;

/// One `ECM/stereo` message at the endoscope's 640×480 (models/ecm.toml): two packed BGR images of
/// 921,600 bytes each, plus a few dozen bytes of header — about 1.84 MB.
pub const STEREO_FRAME_BYTES: usize = 2 * 640 * 480 * 3;
/// The udpm receive buffer: two stereo frames and a tick's small messages (every process on the group
/// receives every frame, subscribed or not). The kernel caps it at `net.core.rmem_max`.
pub const RECV_BUF_BYTES: usize = 4 * 1024 * 1024;
/// How long the executive and perception may take to leave after the sim has ended.
const PEER_EXIT: Duration = Duration::from_secs(10);

/// A udpm URL no other program uses: LCM's group on a free port, `ttl=0` (this host only), and a
/// receive buffer big enough for stereo frames.
pub fn private_udpm_url() -> anyhow::Result<String> {
    let port = std::net::UdpSocket::bind("0.0.0.0:0")
        .and_then(|s| s.local_addr())
        .context("finding a free UDP port")?
        .port();
    Ok(format!(
        "udpm://239.255.76.67:{port}?ttl=0&recv_buf_size={RECV_BUF_BYTES}"
    ))
}

/// Warns when the kernel would shrink the receive buffer below a stereo frame.
fn check_rmem_max() {
    let Ok(text) = std::fs::read_to_string("/proc/sys/net/core/rmem_max") else {
        return;
    };
    if let Ok(max) = text.trim().parse::<usize>() {
        if max < 2 * STEREO_FRAME_BYTES {
            eprintln!(
                "parsurg run: warning: net.core.rmem_max is {max} bytes, below two stereo frames \
                 ({} bytes): frames may be dropped; fix: sudo sysctl -w net.core.rmem_max={RECV_BUF_BYTES}",
                2 * STEREO_FRAME_BYTES
            );
        }
    }
}

pub fn run_processes(
    ctx: &super::Context,
    task: &str,
    plan: &str,
    config: &TrialConfig,
) -> anyhow::Result<TrialResult> {
    let url = if config.url.starts_with("memq://") {
        private_udpm_url()?
    } else {
        config.url.clone()
    };
    if url.starts_with("udpm://") {
        check_rmem_max();
    }
    let exe = std::env::current_exe().context("finding the parsurg executable")?;
    let lockstep = ctx.lockstep.to_string();
    let parsurg = |args: &[&str]| {
        let mut c = Command::new(&exe);
        c.arg("--models").arg(&ctx.models);
        c.args(["--lockstep", &lockstep]).args(args);
        c
    };
    let temp_log = std::env::temp_dir().join(format!("parsurg-run-{}.lcmlog", std::process::id()));
    let log = config.log.clone().unwrap_or_else(|| temp_log.clone());
    let (seed, scene) = (config.seed.to_string(), config.scene.display().to_string());

    let mut logger = parsurg(&[
        "log", "record", "--url", &url, "--ack-as", "logger", "--out",
    ])
    .arg(&log)
    .stderr(Stdio::piped())
    .spawn()
    .context("starting the logger")?;
    wait_until_recording(&mut logger)?;
    let mut children = Vec::new();
    let run = (|| {
        let mut sim = parsurg(&[
            "sim",
            "--scene",
            &scene,
            "--seed",
            &seed,
            "--url",
            &url,
            "--peers",
            "exec,perception,logger",
            "--plan",
            plan,
        ]);
        sim.arg("--collision-response")
            .arg(config.collision_response.to_string())
            .stdout(Stdio::piped());
        if config.realtime {
            sim.arg("--realtime");
        }
        if let Some(hz) = config.frame_rate_hz {
            sim.arg("--frame-rate-hz").arg(hz.to_string());
        }
        let mut sim = sim.spawn().context("starting the sim")?;
        let exec = parsurg(&[
            "exec", task, "--plan", plan, "--seed", &seed, "--scene", &scene, "--url", &url,
        ])
        .spawn()
        .context("starting the executive")?;
        children.push(exec);
        let perception = parsurg(&[
            "perceive", "--live", "--url", &url, "--scene", &scene, "--seed", &seed,
        ])
        .spawn()
        .context("starting perception")?;
        children.push(perception);
        let mut out = String::new();
        sim.stdout
            .take()
            .context("the sim's stdout")?
            .read_to_string(&mut out)
            .context("reading the sim's summary")?;
        let status = sim.wait().context("waiting for the sim")?;
        let line = out.lines().last().unwrap_or_default();
        serde_json::from_str::<TrialResult>(line)
            .with_context(|| format!("the sim ({status}) printed no summary (its error is above)"))
    })();
    let deadline = Instant::now() + PEER_EXIT;
    for child in &mut children {
        while matches!(child.try_wait(), Ok(None)) && Instant::now() < deadline {
            std::thread::sleep(Duration::from_millis(20));
        }
        let _ = child.kill();
        let _ = child.wait();
    }
    stop(&mut logger);
    if config.log.is_none() {
        let _ = std::fs::remove_file(&temp_log);
    }
    run
}

/// Reads the logger's stderr until it says it is recording (then passes the rest through).
fn wait_until_recording(logger: &mut Child) -> anyhow::Result<()> {
    let stderr = logger.stderr.take().context("the logger's stderr")?;
    let mut lines = BufReader::new(stderr).lines();
    for line in lines.by_ref() {
        let line = line.context("reading the logger's stderr")?;
        eprintln!("{line}");
        if line.contains("recording") {
            std::thread::spawn(move || {
                for line in lines.map_while(Result::ok) {
                    eprintln!("{line}");
                }
            });
            return Ok(());
        }
    }
    let status = logger.wait()?;
    anyhow::bail!("the logger ended before recording ({status})")
}

/// Ctrl-C to the logger (it flushes and closes its log), then waits for it.
fn stop(logger: &mut Child) {
    if let Ok(pid) = i32::try_from(logger.id()) {
        // SAFETY: signalling a child we started and have not yet reaped.
        unsafe { libc::kill(pid, libc::SIGINT) };
    }
    let _ = logger.wait();
}
