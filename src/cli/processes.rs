//! `parsurg run … --processes`: the trial's four components as OS processes of their own on a private
//! udpm:// bus — the sim in this one, the logger, the executive and perception in three it starts
//! (`parsurg-peer`, the peers' lean binary, when it is installed beside `parsurg`); the sim's summary
//! is the run's.

use std::io::{BufRead, BufReader};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use anyhow::Context as _;
use parsurg::experiment::TrialResult;
use parsurg::trial::lockstep::RemotePeers;
use parsurg::trial::sim_server::{serve, SimServerConfig};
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

/// Runs the trial with the sim in this process and the logger, the executive and perception as
/// three processes it starts on `config.url` (a private udpm URL for `memq://`); returns the sim's
/// summary once the logger has closed the log.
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
    let peer_exe = peer_executable(&exe);
    let lockstep = ctx.lockstep.to_string();
    let parsurg = |args: &[&str]| {
        let mut c = Command::new(&peer_exe);
        c.arg("--models").arg(&ctx.models);
        c.args(["--lockstep", &lockstep]).args(args);
        c
    };
    let temp_log = std::env::temp_dir().join(format!("parsurg-run-{}.lcmlog", std::process::id()));
    let log = config.log.clone().unwrap_or_else(|| temp_log.clone());
    let (seed, scene) = (config.seed.to_string(), config.scene.display().to_string());
    // One run id for the four: each peer follows only it, so ticks of another run on the bus (heard
    // before the sim's first) cannot take a peer away from this trial.
    let run_id = parsurg::trial::run_filter::new_run_id();
    let run_id_hex = parsurg::trial::run_filter::format_run_id(run_id);

    // All three start at once (each takes a few hundred ms to load its libraries and models); the
    // sim's join handshake waits for each.
    let mut logger = parsurg(&[
        "log",
        "record",
        "--url",
        &url,
        "--ack-as",
        "logger",
        "--run-id",
        &run_id_hex,
        "--out",
    ])
    .arg(&log)
    .stderr(Stdio::piped())
    .spawn()
    .context("starting the logger")?;
    let mut children = Vec::new();
    let run = (|| {
        let exec = parsurg(&[
            "exec",
            task,
            "--plan",
            plan,
            "--seed",
            &seed,
            "--scene",
            &scene,
            "--url",
            &url,
            "--run-id",
            &run_id_hex,
        ])
        .spawn()
        .context("starting the executive")?;
        children.push(exec);
        let perception = parsurg(&[
            "perceive",
            "--live",
            "--url",
            &url,
            "--scene",
            &scene,
            "--seed",
            &seed,
            "--run-id",
            &run_id_hex,
        ])
        .spawn()
        .context("starting perception")?;
        children.push(perception);
        wait_until_recording(&mut logger)?;
        let sim = SimServerConfig {
            scene: config.scene.clone(),
            seed: config.seed,
            plan: Some(config.plan.clone()),
            url: url.clone(),
            peers: ["executive", "perception", "logger"]
                .into_iter()
                .map(String::from)
                .collect(),
            collision_response: config.collision_response,
            log: None,
            realtime: config.realtime,
            models: ctx.models.clone(),
            remote: RemotePeers::default(),
            frame_rate_hz: config.frame_rate_hz,
            run_id: Some(run_id),
        };
        serve(&sim).context("the sim")
    })();
    let deadline = Instant::now() + PEER_EXIT;
    for child in children.iter_mut().chain([&mut logger]) {
        // They leave on `sim/trial`; the logger once it has closed the log.
        while matches!(child.try_wait(), Ok(None)) && Instant::now() < deadline {
            std::thread::sleep(Duration::from_millis(5));
        }
    }
    for child in &mut children {
        let _ = child.kill();
        let _ = child.wait();
    }
    stop(&mut logger);
    if config.log.is_none() {
        let _ = std::fs::remove_file(&temp_log);
    }
    run
}

/// The binary the peers run: `parsurg-peer` beside `exe` (the same subcommands without OpenCV's
/// codecs, so it starts in milliseconds rather than a quarter of a second), else `exe` itself.
fn peer_executable(exe: &std::path::Path) -> std::path::PathBuf {
    let peer = exe.with_file_name(format!("parsurg-peer{}", std::env::consts::EXE_SUFFIX));
    if peer.is_file() {
        peer
    } else {
        exe.to_owned()
    }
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

/// Ctrl-C to the logger if it is still running (it flushes and closes its log), then waits for it.
fn stop(logger: &mut Child) {
    if matches!(logger.try_wait(), Ok(None)) {
        if let Ok(pid) = i32::try_from(logger.id()) {
            // SAFETY: signalling a child we started and have not yet reaped.
            unsafe { libc::kill(pid, libc::SIGINT) };
        }
    }
    let _ = logger.wait();
}
