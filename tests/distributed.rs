//! Distributed co-simulation: sim, executive, perception and logger as separate processes over udpm
//! (private ports, ttl=0) give the in-process run's summary and messages; faults end trials cleanly.

use crate::support::python;

use std::collections::BTreeMap;
use std::path::Path;
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

use parsurg::bus::{msg, EventLogReader, Lcm, LcmMessage};

/// A udpm URL on a free port (never LCM's 7667), this host only, with room for stereo frames.
pub(crate) fn private_url() -> String {
    let port = std::net::UdpSocket::bind("0.0.0.0:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    format!("udpm://239.255.76.67:{port}?ttl=0&recv_buf_size=4194304")
}

use crate::support::parsurg;

/// Child processes, killed if the test fails before they end.
#[derive(Default)]
pub(crate) struct Procs(Vec<Child>);

impl Procs {
    pub(crate) fn spawn(&mut self, args: &[&str]) -> usize {
        let child = parsurg()
            .args(args)
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .expect("parsurg starts");
        self.0.push(child);
        self.0.len() - 1
    }

    pub(crate) fn signal(&self, k: usize, signal: i32) {
        // SAFETY: signalling our own child process.
        unsafe { libc::kill(self.0[k].id() as i32, signal) };
    }

    /// Waits for one process (at most `limit`) and takes its output.
    pub(crate) fn wait(&mut self, k: usize, limit: Duration) -> Output {
        let deadline = Instant::now() + limit;
        while self.0[k].try_wait().unwrap().is_none() {
            assert!(
                Instant::now() < deadline,
                "process {k} still running after {limit:?}"
            );
            std::thread::sleep(Duration::from_millis(20));
        }
        self.take_output(k)
    }

    /// Waits for one process (at most `limit`) while `progress` (e.g. the last tick heard) keeps
    /// changing: a value that stays the same for `still_for` while the process runs is a stall.
    pub(crate) fn wait_progressing(
        &mut self,
        k: usize,
        limit: Duration,
        still_for: Duration,
        progress: impl Fn() -> i64,
    ) -> Output {
        let deadline = Instant::now() + limit;
        let (mut last, mut changed) = (progress(), Instant::now());
        while self.0[k].try_wait().unwrap().is_none() {
            let now = Instant::now();
            let seen = progress();
            if seen != last {
                (last, changed) = (seen, now);
            }
            assert!(
                now.duration_since(changed) < still_for,
                "process {k} stalled: its progress stood at {last} for {still_for:?}"
            );
            assert!(now < deadline, "process {k} still running after {limit:?}");
            std::thread::sleep(Duration::from_millis(20));
        }
        self.take_output(k)
    }

    fn take_output(&mut self, k: usize) -> Output {
        let child = std::mem::replace(&mut self.0[k], parsurg().arg("--version").spawn().unwrap());
        child.wait_with_output().unwrap()
    }
}

impl Drop for Procs {
    fn drop(&mut self) {
        for child in &mut self.0 {
            let _ = child.kill();
            let _ = child.wait();
        }
    }
}

/// The logger, sim, executive and perception of one trial on `url`; the logger is a lockstep peer.
pub(crate) fn start_trial(
    procs: &mut Procs,
    url: &str,
    seed: &str,
    log: &Path,
    sim_extra: &[&str],
) -> usize {
    let logger = procs.spawn(&[
        "log",
        "record",
        "--url",
        url,
        "--ack-as",
        "logger",
        "--out",
        &log.display().to_string(),
    ]);
    let mut sim_args = vec![
        "sim",
        "--scene",
        "debridement",
        "--seed",
        seed,
        "--url",
        url,
        "--plan",
        "hcsm",
        "--peers",
        "exec,perception,logger",
    ];
    sim_args.extend_from_slice(sim_extra);
    let sim = procs.spawn(&sim_args);
    procs.spawn(&[
        "exec",
        "debridement",
        "--plan",
        "hcsm",
        "--seed",
        seed,
        "--url",
        url,
    ]);
    procs.spawn(&[
        "perceive",
        "--live",
        "--url",
        url,
        "--scene",
        "debridement",
        "--seed",
        seed,
    ]);
    assert_eq!(logger, sim - 1);
    sim
}

pub(crate) fn in_process(seed: &str, log: Option<&Path>) -> String {
    let mut cmd = parsurg();
    cmd.args([
        "run",
        "debridement",
        "--plan",
        "hcsm",
        "--seed",
        seed,
        "--json",
    ]);
    if let Some(log) = log {
        cmd.arg("--log").arg(log);
    }
    let out = cmd.output().unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).unwrap()
}

/// A log's messages by channel (acks by channel and peer), in order, each with its event time (sim
/// time), without the join handshake and the logger's own acks (which a one-process run has no logger
/// to send), and with the run id (random, one per trial) of clocks, acks and the summary set to 0,
/// after checking that each log has one run id throughout. liblcm's self-test traffic must not be in
/// the log at all.
fn messages(path: &Path) -> BTreeMap<String, Vec<(i64, Vec<u8>)>> {
    let mut by_channel: BTreeMap<String, Vec<(i64, Vec<u8>)>> = BTreeMap::new();
    let mut run_ids = std::collections::BTreeSet::new();
    for event in EventLogReader::open(path).unwrap() {
        let event = event.unwrap();
        let mut key = event.channel.clone();
        let mut data = event.data;
        match event.channel.as_str() {
            "LCM_SELF_TEST" => panic!("{}: liblcm's self test was logged", path.display()),
            "sim/clock" => {
                let mut tick = msg::ClockTick::decode(&data).unwrap();
                run_ids.insert(std::mem::take(&mut tick.run_id));
                if tick.tick < 0 {
                    continue;
                }
                data = tick.encode();
            }
            "sim/ack" => {
                let mut ack = msg::ClockAck::decode(&data).unwrap();
                run_ids.insert(std::mem::take(&mut ack.run_id));
                if ack.tick < 0 || ack.peer == "logger" {
                    continue;
                }
                key = format!("sim/ack {}", ack.peer);
                data = ack.encode();
            }
            "sim/trial" => {
                let mut summary = msg::TrialSummary::decode(&data).unwrap();
                run_ids.insert(std::mem::take(&mut summary.run_id));
                data = summary.encode();
            }
            _ => {}
        }
        by_channel.entry(key).or_default().push((event.utime, data));
    }
    assert_eq!(run_ids.len(), 1, "{}: run ids {run_ids:x?}", path.display());
    assert!(!run_ids.contains(&0), "{}: no run id", path.display());
    by_channel
}

pub(crate) use crate::support::{stderr, stdout};

#[test]
fn four_processes_give_the_in_process_summary_and_messages() {
    let dir = tempfile::tempdir().unwrap();
    let (one, four) = (
        dir.path().join("one.lcmlog"),
        dir.path().join("four.lcmlog"),
    );
    let expected = in_process("1", Some(&one));
    let url = private_url();
    let mut procs = Procs::default();
    let sim = start_trial(&mut procs, &url, "1", &four, &[]);
    let out = procs.wait(sim, Duration::from_secs(60));
    assert!(out.status.success(), "{}", stderr(&out));
    assert_eq!(stdout(&out), expected, "the same summary JSON");
    for k in [sim + 1, sim + 2] {
        let peer = procs.wait(k, Duration::from_secs(10));
        assert!(peer.status.success(), "peer {k}: {}", stderr(&peer));
    }
    procs.signal(sim - 1, libc::SIGINT);
    assert!(procs
        .wait(sim - 1, Duration::from_secs(10))
        .status
        .success());
    let (a, b) = (messages(&one), messages(&four));
    assert!(a["ECM/stereo"].len() > 3, "frames were sent");
    assert_eq!(a.keys().collect::<Vec<_>>(), b.keys().collect::<Vec<_>>());
    assert_same_messages(&a, &b);
}

/// The same messages, with the same sim-time stamps, on every channel.
fn assert_same_messages(
    a: &BTreeMap<String, Vec<(i64, Vec<u8>)>>,
    b: &BTreeMap<String, Vec<(i64, Vec<u8>)>>,
) {
    assert_eq!(a.keys().collect::<Vec<_>>(), b.keys().collect::<Vec<_>>());
    for (channel, sent) in a {
        let got = &b[channel];
        assert_eq!(sent.len(), got.len(), "channel {channel}: message counts");
        for (k, ((ta, da), (tb, db))) in sent.iter().zip(got).enumerate() {
            assert!(da == db, "channel {channel}: message {k} differs");
            assert_eq!(ta, tb, "channel {channel}: event time of message {k}");
        }
    }
}

#[test]
fn run_processes_prints_the_in_process_json() {
    // A debridement trial that fails (pieces left) and an MTS trial (looks for throw marks).
    for args in [
        ["debridement", "--plan", "hcsm", "--seed", "2"],
        ["mts", "--plan", "parallel", "--seed", "3"],
    ] {
        let one = parsurg()
            .arg("run")
            .args(args)
            .arg("--json")
            .output()
            .unwrap();
        assert!(one.status.success(), "{}", stderr(&one));
        let four = parsurg()
            .arg("run")
            .args(args)
            .args(["--json", "--processes"])
            .output()
            .unwrap();
        assert!(four.status.success(), "{}", stderr(&four));
        assert_eq!(stdout(&four), stdout(&one), "{args:?}");
    }
}

#[test]
fn the_log_of_a_processes_run_dumps_cleanly_and_matches_the_in_process_log_in_sim_time() {
    let dir = tempfile::tempdir().unwrap();
    let (one, four) = (
        dir.path().join("one.lcmlog"),
        dir.path().join("four.lcmlog"),
    );
    let args = [
        "run",
        "debridement",
        "--plan",
        "hcsm",
        "--seed",
        "4",
        "--json",
    ];
    for (log, extra) in [(&one, &[][..]), (&four, &["--processes"][..])] {
        let out = parsurg()
            .args(args)
            .args(extra)
            .arg("--log")
            .arg(log)
            .output()
            .unwrap();
        assert!(out.status.success(), "{}", stderr(&out));
    }
    let dump = parsurg()
        .arg("log")
        .arg("dump")
        .arg(&four)
        .output()
        .unwrap();
    assert!(dump.status.success(), "log dump: {}", stderr(&dump));
    let (a, b) = (messages(&one), messages(&four));
    assert!(a["sim/clock"].len() > 100, "a whole trial");
    assert_same_messages(&a, &b);
}

/// Waits until the bus carries `sim/clock` of tick `tick` or later.
fn wait_for_tick(url: &str, tick: i64) {
    let bus = Lcm::new(url).unwrap();
    let seen = std::sync::Arc::new(std::sync::atomic::AtomicI64::new(-1));
    let store = seen.clone();
    bus.subscribe("sim/clock", move |m| {
        if let Ok(t) = msg::ClockTick::decode(m.data) {
            store.fetch_max(t.tick, std::sync::atomic::Ordering::SeqCst);
        }
    })
    .unwrap();
    let deadline = Instant::now() + Duration::from_secs(60);
    while seen.load(std::sync::atomic::Ordering::SeqCst) < tick {
        assert!(Instant::now() < deadline, "tick {tick} never came");
        bus.handle_timeout(Duration::from_millis(50)).unwrap();
    }
}

#[test]
fn a_killed_peer_ends_the_trial_naming_it_and_the_next_trial_runs() {
    let dir = tempfile::tempdir().unwrap();
    let url = private_url();
    let mut procs = Procs::default();
    let sim = start_trial(
        &mut procs,
        &url,
        "1",
        &dir.path().join("a.lcmlog"),
        &["--peer-timeout-s", "1.5", "--retry-s", "0.3"],
    );
    wait_for_tick(&url, 200);
    let perception = sim + 2;
    procs.signal(perception, libc::SIGKILL);
    let killed_at = Instant::now();
    let out = procs.wait(sim, Duration::from_secs(20));
    assert!(
        killed_at.elapsed() < Duration::from_secs(10),
        "ended {:?} after the kill",
        killed_at.elapsed()
    );
    let summary: serde_json::Value = serde_json::from_str(&stdout(&out)).unwrap();
    assert_eq!(summary["success"], false, "{summary}");
    let failure = summary["failure"].as_str().unwrap();
    assert!(
        failure.contains("peer `perception` missed its deadline"),
        "{failure}"
    );
    // The executive heard sim/trial and left on its own.
    assert!(procs
        .wait(sim + 1, Duration::from_secs(10))
        .status
        .success());
    procs.signal(sim - 1, libc::SIGINT);
    procs.wait(sim - 1, Duration::from_secs(10));

    let sim = start_trial(&mut procs, &url, "1", &dir.path().join("b.lcmlog"), &[]);
    let out = procs.wait(sim, Duration::from_secs(60));
    assert_eq!(stdout(&out), in_process("1", None), "{}", stderr(&out));
}

#[test]
fn a_lost_tick_is_published_again_and_the_trial_is_unchanged() {
    let dir = tempfile::tempdir().unwrap();
    let url = private_url();
    let log = dir.path().join("sim.lcmlog");
    let mut procs = Procs::default();
    // A fourth peer whose copy of tick 50 is lost: it acknowledges every other tick.
    let probe_url = url.clone();
    let probe = std::thread::spawn(move || {
        let bus = Lcm::new(&probe_url).unwrap();
        let heard = std::sync::Arc::new(std::sync::Mutex::new(Vec::new()));
        let sink = heard.clone();
        bus.subscribe("sim/clock|sim/trial", move |m| {
            sink.lock()
                .unwrap()
                .push((m.channel.to_owned(), m.data.to_vec()));
        })
        .unwrap();
        let (mut dropped, deadline) = (false, Instant::now() + Duration::from_secs(60));
        while Instant::now() < deadline {
            bus.handle_timeout(Duration::from_millis(50)).unwrap();
            for (channel, data) in heard.lock().unwrap().drain(..) {
                if channel == "sim/trial" {
                    return dropped;
                }
                let tick = msg::ClockTick::decode(&data).unwrap();
                if tick.tick == 50 && !dropped {
                    dropped = true;
                    continue;
                }
                // The wake fields left zero, as a peer that does not say what it waits for (one
                // written before sleeping peers): the sim waits for it at every tick.
                let ack = msg::ClockAck {
                    utime: tick.utime,
                    tick: tick.tick,
                    peer: "probe".into(),
                    run_id: tick.run_id,
                    ..Default::default()
                };
                bus.publish("sim/ack", &ack.encode()).unwrap();
            }
        }
        dropped
    });
    let sim = procs.spawn(&[
        "sim",
        "--scene",
        "debridement",
        "--seed",
        "1",
        "--url",
        &url,
        "--plan",
        "hcsm",
        "--peers",
        "exec,perception,probe",
        "--retry-s",
        "0.3",
        "--log",
        &log.display().to_string(),
    ]);
    procs.spawn(&[
        "exec",
        "debridement",
        "--plan",
        "hcsm",
        "--seed",
        "1",
        "--url",
        &url,
    ]);
    procs.spawn(&[
        "perceive",
        "--live",
        "--url",
        &url,
        "--scene",
        "debridement",
        "--seed",
        "1",
    ]);
    let out = procs.wait(sim, Duration::from_secs(60));
    assert!(probe.join().unwrap(), "the probe dropped tick 50");
    assert_eq!(stdout(&out), in_process("1", None), "{}", stderr(&out));
    assert!(
        stderr(&out).contains("publishing the tick again"),
        "{}",
        stderr(&out)
    );
    let clocks_of_50 = EventLogReader::open(&log)
        .unwrap()
        .map(Result::unwrap)
        .filter(|e| e.channel == "sim/clock")
        .filter(|e| msg::ClockTick::decode(&e.data).unwrap().tick == 50)
        .count();
    assert!(
        clocks_of_50 >= 2,
        "tick 50 was published {clocks_of_50} times"
    );
}

/// Events in a log as Python's `lcm.EventLog` (PyPI lcm) reads them: count and last channel.
fn python_reads(path: &Path) -> (usize, String) {
    let out = python::python()
        .args([
            "-c",
            "import lcm, sys\nn, last = 0, ''\nfor e in lcm.EventLog(sys.argv[1], 'r'):\n    n, last = n + 1, e.channel\nprint(n, last)",
        ])
        .arg(path)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", stderr(&out));
    let text = stdout(&out);
    let (n, last) = text.trim().split_once(' ').unwrap();
    (n.parse().unwrap(), last.to_owned())
}

#[test]
fn ctrl_c_closes_the_logs_of_sim_and_logger_and_the_next_trial_runs() {
    let dir = tempfile::tempdir().unwrap();
    let url = private_url();
    let (sim_log, logger_log) = (
        dir.path().join("sim.lcmlog"),
        dir.path().join("logger.lcmlog"),
    );
    let mut procs = Procs::default();
    let sim_log_arg = sim_log.display().to_string();
    let sim = start_trial(&mut procs, &url, "1", &logger_log, &["--log", &sim_log_arg]);
    wait_for_tick(&url, 300);
    procs.signal(sim, libc::SIGINT);
    let out = procs.wait(sim, Duration::from_secs(20));
    assert_eq!(out.status.code(), Some(130), "{}", stderr(&out));
    let summary: serde_json::Value = serde_json::from_str(&stdout(&out)).unwrap();
    assert!(
        summary["failure"]
            .as_str()
            .unwrap()
            .contains("interrupted (SIGINT)"),
        "{summary}"
    );
    // The peers heard sim/trial and left.
    for k in [sim + 1, sim + 2] {
        assert!(procs.wait(k, Duration::from_secs(10)).status.success());
    }
    procs.signal(sim - 1, libc::SIGINT);
    assert!(procs
        .wait(sim - 1, Duration::from_secs(10))
        .status
        .success());
    for log in [&sim_log, &logger_log] {
        let events: Vec<_> = EventLogReader::open(log)
            .unwrap()
            .map(Result::unwrap)
            .collect();
        assert!(
            events.len() > 300 * 10,
            "{}: {} events",
            log.display(),
            events.len()
        );
        let last = events.last().unwrap();
        // Acks of the interrupted tick may come after the trial's end; the end is there.
        assert!(
            events.iter().any(|e| e.channel == "sim/trial"),
            "{}: the log holds the trial's end",
            log.display()
        );
        assert_eq!(python_reads(log), (events.len(), last.channel.clone()));
        let played = Command::new("/usr/bin/lcm-logplayer")
            .args(["-s", "1000", "-l", "memq://"])
            .arg(log)
            .output()
            .unwrap();
        assert!(
            played.status.success(),
            "lcm-logplayer: {}",
            stderr(&played)
        );
    }
    let sim = start_trial(&mut procs, &url, "1", &dir.path().join("next.lcmlog"), &[]);
    let out = procs.wait(sim, Duration::from_secs(60));
    assert_eq!(stdout(&out), in_process("1", None), "{}", stderr(&out));
}

#[test]
fn ctrl_c_on_the_executive_ends_it_and_the_sim_names_it() {
    let dir = tempfile::tempdir().unwrap();
    let url = private_url();
    let mut procs = Procs::default();
    let sim = start_trial(
        &mut procs,
        &url,
        "1",
        &dir.path().join("a.lcmlog"),
        &["--peer-timeout-s", "1.5", "--retry-s", "0.3"],
    );
    wait_for_tick(&url, 100);
    let exec = sim + 1;
    procs.signal(exec, libc::SIGINT);
    let out = procs.wait(exec, Duration::from_secs(5));
    assert_eq!(out.status.code(), Some(130), "{}", stderr(&out));
    let out = procs.wait(sim, Duration::from_secs(20));
    let summary: serde_json::Value = serde_json::from_str(&stdout(&out)).unwrap();
    assert_eq!(summary["success"], false, "{summary}");
    let failure = summary["failure"].as_str().unwrap();
    assert!(
        failure.contains("peer `executive` missed its deadline"),
        "{failure}"
    );
    assert!(procs
        .wait(sim + 2, Duration::from_secs(10))
        .status
        .success());
}
