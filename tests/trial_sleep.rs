//! Sleeping lockstep peers change nothing but the acks: a trial whose executive and perception sleep
//! until they are needed gives the summary and, on every channel but `sim/ack`, the log (every
//! message, its order and sim-time stamp) of the same trial acked every tick — in one process and as
//! four processes — and a peer that dies asleep still ends the trial, naming it, in bounded time.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};

use parsurg::bus::{msg, EventLogReader, LcmMessage};
use parsurg::trial::exec_node::WAKE_MISSES;
use parsurg::trial::wake::LockstepMode;
use parsurg::trial::{run_in_process, TrialConfig};
use parsurg::world::collision::CollisionResponse;

use crate::distributed::{private_url, start_trial, Procs};
use crate::support::{models, parsurg, stderr, stdout};

fn config(task: &str, plan: &str, seed: u64, log: &Path, lockstep: LockstepMode) -> TrialConfig {
    TrialConfig {
        scene: models().join(format!("scenes/{task}.toml")),
        plan: models().join(format!("plans/{plan}.scxml")),
        seed,
        collision_response: CollisionResponse::None,
        url: "memq://".into(),
        log: Some(log.to_owned()),
        realtime: false,
        frame_rate_hz: None,
        lockstep,
        models: models(),
    }
}

/// One logged event: channel, sim-time stamp, bytes (run ids set to 0).
type Event = (String, i64, Vec<u8>);

/// Acks by peer: (tick, wake kind).
type Acks = BTreeMap<String, Vec<(i64, i8)>>;

/// A log's events with the run id (random, one per trial) of clocks and the summary set to 0, the
/// join handshake left out, and the acks apart.
fn read_log(path: &Path) -> (Vec<Event>, Acks) {
    let (mut events, mut acks) = (Vec::new(), Acks::new());
    for event in EventLogReader::open(path).unwrap() {
        let event = event.unwrap();
        let mut data = event.data;
        match event.channel.as_str() {
            "sim/ack" => {
                let ack = msg::ClockAck::decode(&data).unwrap();
                if ack.tick >= 0 {
                    acks.entry(ack.peer).or_default().push((ack.tick, ack.wake));
                }
                continue;
            }
            "sim/clock" => {
                let mut tick = msg::ClockTick::decode(&data).unwrap();
                if tick.tick < 0 {
                    continue;
                }
                tick.run_id = 0;
                data = tick.encode();
            }
            "sim/trial" => {
                let mut summary = msg::TrialSummary::decode(&data).unwrap();
                summary.run_id = 0;
                data = summary.encode();
            }
            _ => {}
        }
        events.push((event.channel, event.utime, data));
    }
    (events, acks)
}

/// The first event that differs, if any.
fn first_difference(a: &[Event], b: &[Event]) -> Option<String> {
    let k = a.iter().zip(b).position(|(x, y)| x != y);
    match k {
        Some(k) => Some(format!(
            "event {k}: {} at {} µs against {} at {} µs",
            a[k].0, a[k].1, b[k].0, b[k].1
        )),
        None if a.len() != b.len() => Some(format!("{} events against {}", a.len(), b.len())),
        None => None,
    }
}

/// Events per channel in order (a four-process log interleaves senders by arrival, so only each
/// channel's own order is the same).
fn by_channel(events: &[Event]) -> BTreeMap<&str, Vec<(i64, &[u8])>> {
    let mut out: BTreeMap<&str, Vec<(i64, &[u8])>> = BTreeMap::new();
    for (channel, utime, data) in events {
        out.entry(channel).or_default().push((*utime, data));
    }
    out
}

#[test]
fn sleeping_peers_give_every_tick_results_and_messages_in_one_process() {
    let dir = tempfile::tempdir().unwrap();
    // Debridement with both arms at once, one arm, coordinated (the motion gate holds and
    // releases commands) and optimal (commands held for their schedule's time: the executive
    // sleeps until then); MTS streams a servo_cp setpoint every period.
    for (task, plan, seed) in [
        ("debridement", "hcsm", 1),
        ("debridement", "case1_one_arm", 3),
        ("debridement", "coordinated", 2),
        ("debridement", "optimal", 3),
        ("mts", "parallel", 1),
    ] {
        let what = format!("{task} {plan} seed {seed}");
        let logs = [
            dir.path().join("every.lcmlog"),
            dir.path().join("sleep.lcmlog"),
        ];
        let misses_before = WAKE_MISSES.load(Ordering::SeqCst);
        let every =
            run_in_process(&config(task, plan, seed, &logs[0], LockstepMode::EveryTick)).unwrap();
        assert_eq!(
            WAKE_MISSES.load(Ordering::SeqCst),
            misses_before,
            "{what}: acking every tick, the executive acted at a tick its wake did not cover"
        );
        let sleep =
            run_in_process(&config(task, plan, seed, &logs[1], LockstepMode::Sleep)).unwrap();
        assert!(every.success, "{what}: {every:?}");
        assert_eq!(
            serde_json::to_string(&every).unwrap(),
            serde_json::to_string(&sleep).unwrap(),
            "{what}: the summary"
        );
        let ((a, every_acks), (b, sleep_acks)) = (read_log(&logs[0]), read_log(&logs[1]));
        assert_eq!(
            first_difference(&a, &b),
            None,
            "{what}: the log without acks"
        );
        let ticks = a.iter().filter(|e| e.0 == "sim/clock").count();
        for peer in ["executive", "perception"] {
            assert_eq!(
                every_acks[peer].len(),
                ticks,
                "{what}: {peer} acks every tick"
            );
            assert!(every_acks[peer].iter().all(|&(_, wake)| wake == 0));
            let slept = sleep_acks[peer].len();
            assert!(
                slept < ticks / 2 && slept > ticks / 100,
                "{what}: {peer} acked {slept} of {ticks} ticks asleep"
            );
        }
    }
}

#[test]
fn four_sleeping_processes_give_the_every_tick_summary_and_messages() {
    let dir = tempfile::tempdir().unwrap();
    let (one, four) = (
        dir.path().join("one.lcmlog"),
        dir.path().join("four.lcmlog"),
    );
    let run = |log: &Path, extra: &[&str]| {
        let out = parsurg()
            .args([
                "run",
                "debridement",
                "--plan",
                "hcsm",
                "--seed",
                "2",
                "--json",
            ])
            .args(extra)
            .arg("--log")
            .arg(log)
            .output()
            .unwrap();
        assert!(out.status.success(), "{}", stderr(&out));
        stdout(&out)
    };
    let every = run(&one, &["--lockstep", "every-tick"]);
    let sleep = run(&four, &["--lockstep", "sleep", "--processes"]);
    assert_eq!(sleep, every, "the summary");
    let ((a, _), (b, acks)) = (read_log(&one), read_log(&four));
    let (a, b) = (by_channel(&a), by_channel(&b));
    assert_eq!(a.keys().collect::<Vec<_>>(), b.keys().collect::<Vec<_>>());
    for (channel, sent) in &a {
        assert!(
            sent == &b[channel],
            "channel {channel}: messages or stamps differ"
        );
    }
    let ticks = a["sim/clock"].len();
    for peer in ["executive", "perception", "logger"] {
        let n = acks.get(peer).map_or(0, Vec::len);
        assert!(n > 0 && n < ticks / 2, "{peer} acked {n} of {ticks} ticks");
    }
}

/// Sim time of the latest `sim/clock` in a log being written (0 if none yet).
fn latest_tick(log: &PathBuf) -> i64 {
    let Ok(reader) = EventLogReader::open(log) else {
        return 0;
    };
    reader
        .map_while(Result::ok)
        .filter(|e| e.channel == "sim/clock")
        .filter_map(|e| msg::ClockTick::decode(&e.data).ok())
        .map(|t| t.tick)
        .max()
        .unwrap_or(0)
}

#[test]
fn an_executive_that_dies_asleep_ends_the_trial_naming_it_in_bounded_time() {
    let dir = tempfile::tempdir().unwrap();
    let url = private_url();
    let log = dir.path().join("t.lcmlog");
    let mut procs = Procs::default();
    let sim = start_trial(
        &mut procs,
        &url,
        "1",
        &log,
        &["--peer-timeout-s", "1.5", "--retry-s", "0.3"],
    );
    // Past the first look, the executive sleeps while the arms move (ticks it does not ack).
    let deadline = Instant::now() + Duration::from_secs(60);
    while latest_tick(&log) < 150 {
        assert!(Instant::now() < deadline, "the trial did not get going");
        std::thread::sleep(Duration::from_millis(20));
    }
    procs.signal(sim + 1, libc::SIGKILL);
    let killed_at = Instant::now();
    let out = procs.wait(sim, Duration::from_secs(30));
    // At most a second of sim time (the longest sleep) and the deadline, on a loaded machine.
    assert!(
        killed_at.elapsed() < Duration::from_secs(10),
        "ended {:?} after the kill",
        killed_at.elapsed()
    );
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
    // It died asleep: the sim ran ticks past the executive's last ack without waiting for it, then
    // waited at a tick that woke it.
    assert!(procs
        .wait(sim - 1, Duration::from_secs(10))
        .status
        .success());
    let waited_at: i64 = failure
        .split("no ack of tick ")
        .nth(1)
        .and_then(|t| t.split_whitespace().next())
        .and_then(|t| t.parse().ok())
        .unwrap_or_else(|| panic!("no tick in {failure}"));
    let (_, acks) = read_log(&log);
    let last_ack = acks["executive"].last().unwrap().0;
    assert!(
        waited_at > last_ack + 1,
        "last executive ack at tick {last_ack}, waited at {waited_at}"
    );
}
