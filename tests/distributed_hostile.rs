//! A trial over udpm between processes (logger, sim, executive, perception) while another program on
//! the bus sends junk bytes on every channel, forged `sim/clock` ticks of another run and old ticks of
//! this one, acks and summaries of another run, malformed `sim/trial` messages and a flood of
//! `ECM/capture` requests: the trial ends with the clean run's summary, its clock never standing still
//! (a bound in what the trial does, not in wall time, which a loaded machine stretches), and the
//! sim names what it ignored.

use std::collections::BTreeMap;
use std::sync::atomic::{AtomicBool, AtomicI64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use parsurg::bus::{msg, registry, Lcm, LcmMessage};

use crate::distributed::{in_process, private_url, start_trial, stderr, stdout, Procs};

/// Every channel of a trial with two arms.
const CHANNELS: &[&str] = &[
    "sim/clock",
    "sim/ack",
    "sim/trial",
    "sim/collision",
    "sim/ground_truth",
    "ECM/capture",
    "ECM/stereo",
    "perception/detections",
    "exec/event",
    "PSM1/move_cp",
    "PSM1/servo_cp",
    "PSM1/move_jp",
    "PSM2/servo_jp",
    "PSM2/jaw/move_jp",
    "PSM1/measured_js",
    "PSM1/measured_cp",
    "PSM2/setpoint_cp",
    "PSM2/jaw/measured_js",
    "PSM1/operating_state",
];

/// One round of hostile traffic.
const ROUND: Duration = Duration::from_millis(4);

/// What the hostile program sent, by kind.
type Sent = BTreeMap<&'static str, u64>;

/// xorshift64: junk that is the same every run.
struct Junk(u64);

impl Junk {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        self.0
    }

    fn bytes(&mut self, max_len: u64) -> Vec<u8> {
        let n = self.next() % (max_len + 1);
        (0..n).map(|_| self.next() as u8).collect()
    }
}

/// The latest real tick heard (index, sim time, run id), from the first join tick's run.
struct Heard {
    run_id: AtomicI64,
    tick: AtomicI64,
    utime: AtomicI64,
}

impl Heard {
    fn new() -> Self {
        Self {
            run_id: AtomicI64::new(0),
            tick: AtomicI64::new(-1),
            utime: AtomicI64::new(0),
        }
    }
}

/// How long the trial's clock may stand still (wall time) before the test calls it stalled: a
/// trial's longest wait between two ticks is a peer's deadline (a few seconds on a loaded machine);
/// a trial stalled by forged traffic never moves again.
const STALL: Duration = Duration::from_secs(60);

/// Sends hostile traffic on `url` until `stop`; every round (each 4 ms of wall time, about 25,000
/// messages a second whatever the sim's pace) a bit of everything.
fn attack(url: &str, stop: &AtomicBool, heard: &Arc<Heard>) -> Sent {
    let bus = Lcm::new(url).unwrap();
    let sink = Arc::clone(heard);
    let forged_run = Arc::new(Mutex::new(0_i64));
    let forged = Arc::clone(&forged_run);
    bus.subscribe("sim/clock", move |m| {
        let Ok(t) = msg::ClockTick::decode(m.data) else {
            return;
        };
        // Our own forged ticks come back too: follow only the real run (the first one heard).
        if t.run_id == *forged.lock().unwrap() {
            return;
        }
        if t.tick >= 0 {
            let _ = sink
                .run_id
                .compare_exchange(0, t.run_id, Ordering::SeqCst, Ordering::SeqCst);
        }
        if t.run_id == sink.run_id.load(Ordering::SeqCst) {
            sink.tick.fetch_max(t.tick, Ordering::SeqCst);
            sink.utime.fetch_max(t.utime, Ordering::SeqCst);
        }
    })
    .unwrap();
    let samples: Vec<Vec<u8>> = registry::all().iter().map(|t| (t.sample)()).collect();
    let mut junk = Junk(0x9e37_79b9_7f4a_7c15);
    let mut sent = Sent::new();
    let mut send = |kind: &'static str, channel: &str, bytes: &[u8]| {
        bus.publish(channel, bytes).unwrap();
        *sent.entry(kind).or_default() += 1;
    };
    while !stop.load(Ordering::SeqCst) {
        let round_start = Instant::now();
        let (run_id, tick, utime) = (
            heard.run_id.load(Ordering::SeqCst),
            heard.tick.load(Ordering::SeqCst),
            heard.utime.load(Ordering::SeqCst),
        );
        let other_run = run_id ^ 0x5a5a_5a5a_5a5a_5a5a;
        *forged_run.lock().unwrap() = other_run;
        for channel in CHANNELS {
            send("junk bytes", channel, &junk.bytes(48));
            // A real type's bytes cut short (a valid fingerprint, then too little).
            let sample = &samples[junk.next() as usize % samples.len()];
            send("truncated messages", channel, &sample[..sample.len() / 2]);
        }
        // Another run's ticks once this one is under way (a peer follows the run of the first join
        // tick it hears; see the README's threat model).
        let under_way = run_id != 0 && tick >= 0;
        for forged_tick in [-1, tick, tick + 1, tick + 50]
            .into_iter()
            .filter(|_| under_way)
        {
            let t = msg::ClockTick {
                utime: forged_tick.max(0) * 10_000,
                tick: forged_tick,
                period_us: 10_000,
                real_time: false,
                run_id: other_run,
            };
            send("ticks of another run", "sim/clock", &t.encode());
        }
        if tick > 3 {
            // This run's old ticks again, out of order.
            let t = msg::ClockTick {
                utime: (tick - 3) * 10_000,
                tick: tick - 3,
                period_us: 10_000,
                real_time: false,
                run_id,
            };
            send("old ticks of this run", "sim/clock", &t.encode());
        }
        for peer in ["executive", "perception", "logger"] {
            let ack = msg::ClockAck {
                utime,
                tick,
                run_id: other_run,
                peer: peer.into(),
                ..Default::default()
            };
            send("acks of another run", "sim/ack", &ack.encode());
        }
        let summary = msg::TrialSummary {
            run_id: other_run,
            failure_reason: "forged".into(),
            ..Default::default()
        };
        send("summaries of another run", "sim/trial", &summary.encode());
        send("malformed sim/trial", "sim/trial", &samples[0]);
        for k in 0..20 {
            let (requester, at) = match k % 3 {
                0 => ("executive", utime),
                1 => ("flooder", utime),
                _ => ("executive", utime - 10_000 * (k + 1)),
            };
            let capture = msg::CaptureRequest {
                utime: at,
                requester: requester.into(),
            };
            send("capture requests", "ECM/capture", &capture.encode());
        }
        // Paced by the wall clock, not by the ticks heard: a sim that runs its periods faster
        // (sleeping peers) must not make the flood heavier.
        let round_end = round_start + ROUND;
        while let Some(left) = round_end.checked_duration_since(Instant::now()) {
            bus.handle_timeout(left).unwrap();
        }
    }
    sent
}

#[test]
fn junk_forged_and_flooded_traffic_leave_the_trial_as_it_was() {
    let clean = in_process("1", None);
    let dir = tempfile::tempdir().unwrap();
    let url = private_url();
    let stop = Arc::new(AtomicBool::new(false));
    let heard = Arc::new(Heard::new());
    let attacker = {
        let (url, stop, heard) = (url.clone(), Arc::clone(&stop), Arc::clone(&heard));
        std::thread::spawn(move || attack(&url, &stop, &heard))
    };
    // The hostile program is on the bus before the trial starts, and stays until its end.
    std::thread::sleep(Duration::from_millis(300));
    let mut procs = Procs::default();
    let started = Instant::now();
    let sim = start_trial(&mut procs, &url, "1", &dir.path().join("t.lcmlog"), &[]);
    // Bounded in what the trial does, not in wall time (which a loaded machine stretches): the
    // sim's clock must never stand still for `STALL`, and the whole wait is a safety net.
    let out = procs.wait_progressing(sim, Duration::from_secs(900), STALL, || {
        heard.tick.load(Ordering::SeqCst)
    });
    let took = started.elapsed();
    let peers: Vec<_> = [sim + 1, sim + 2]
        .into_iter()
        .map(|k| procs.wait(k, Duration::from_secs(20)))
        .collect();
    let logger = procs.wait(sim - 1, Duration::from_secs(20));
    stop.store(true, Ordering::SeqCst);
    let sent = attacker.join().unwrap();
    eprintln!("hostile traffic sent: {sent:?}; the trial took {took:?}");
    eprintln!("sim: {}", stderr(&out));
    assert!(out.status.success(), "{}", stderr(&out));
    assert_eq!(stdout(&out), clean, "the clean run's summary");
    for (k, peer) in peers.iter().enumerate() {
        assert!(peer.status.success(), "peer {k}: {}", stderr(peer));
    }
    assert!(logger.status.success(), "logger: {}", stderr(&logger));
    for kind in [
        "junk bytes",
        "ticks of another run",
        "old ticks of this run",
        "malformed sim/trial",
        "capture requests",
    ] {
        assert!(
            sent.get(kind).copied().unwrap_or(0) > 100,
            "{kind}: {sent:?}"
        );
    }
    let said = stderr(&out);
    assert!(
        said.contains("messages ignored during the trial")
            && said.contains("that did not decode")
            && said.contains("captures past one per peer per tick")
            && said.contains("captures from a requester that is not a peer")
            && said.contains("of another run"),
        "the sim names what it ignored: {said}"
    );
    assert!(
        said.len() < 200_000,
        "warnings are rate-limited: {} bytes",
        said.len()
    );
    eprintln!(
        "the trial's last tick heard: {}",
        heard.tick.load(Ordering::SeqCst)
    );
}

/// A program already on the bus when `run --processes` starts sends join ticks of another run: the
/// four processes share one run id (`--run-id`), so no peer follows the forged run, and the trial
/// ends with the clean run's summary (without the shared id, a peer that hears a forged join tick
/// first follows that run, never acknowledges the real one, and the sim gives up on it).
#[test]
fn forged_join_ticks_before_the_sim_starts_do_not_capture_the_peers() {
    let clean = in_process("1", None);
    let url = private_url();
    let stop = Arc::new(AtomicBool::new(false));
    let forger = {
        let (url, stop) = (url.clone(), Arc::clone(&stop));
        std::thread::spawn(move || {
            let bus = Lcm::new(&url).unwrap();
            let forged = msg::ClockTick {
                utime: 0,
                tick: -1,
                period_us: 10_000,
                real_time: false,
                run_id: 0x0bad_0bad_0bad_0bad,
            };
            let mut sent = 0_u64;
            while !stop.load(Ordering::SeqCst) {
                bus.publish("sim/clock", &forged.encode()).unwrap();
                sent += 1;
                std::thread::sleep(Duration::from_millis(2));
            }
            sent
        })
    };
    std::thread::sleep(Duration::from_millis(300));
    let out = crate::support::parsurg()
        .args([
            "run",
            "debridement",
            "--plan",
            "hcsm",
            "--seed",
            "1",
            "--processes",
            "--url",
            &url,
            "--json",
        ])
        .output()
        .unwrap();
    stop.store(true, Ordering::SeqCst);
    let sent = forger.join().unwrap();
    assert!(sent > 100, "forged join ticks sent: {sent}");
    assert!(out.status.success(), "{}", stderr(&out));
    assert_eq!(stdout(&out), clean, "the clean run's summary");
}
