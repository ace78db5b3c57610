//! The liblcm transport against the real liblcm: memq, udpm (private port, ttl=0), tcpq (Java's hub from
//! lcm.jar), file://; subscription patterns, unsubscribe, panicking and re-entrant handlers, diagnoses.

use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use parsurg::bus::{EventLogReader, Lcm, TransportError};

/// A port the OS says is free now (never LCM's default 7667): tests that share a test binary each get
/// their own, so they never hear one another.
fn free_port() -> u16 {
    std::net::UdpSocket::bind("127.0.0.1:0")
        .and_then(|s| s.local_addr())
        .map(|a| a.port())
        .expect("a free UDP port")
}

/// A udpm URL on a free port (never LCM's default 7667), this host only. `_offset` is kept so each
/// call site stays readable as "the test's first/second bus".
fn private_udpm(_offset: u16, options: &str) -> String {
    let port = free_port();
    format!("udpm://239.255.76.67:{port}?ttl=0{options}")
}

type Log = Arc<Mutex<Vec<(String, Vec<u8>)>>>;

fn recorder(bus: &Lcm, pattern: &str) -> Log {
    let log: Log = Arc::default();
    let sink = Arc::clone(&log);
    bus.subscribe(pattern, move |m| {
        sink.lock()
            .unwrap()
            .push((m.channel.to_owned(), m.data.to_vec()))
    })
    .unwrap();
    log
}

/// Handles until `done` holds or 5 s pass (a guard against a hang, not a timing check).
fn handle_until(bus: &Lcm, done: impl Fn() -> bool) {
    let deadline = Instant::now() + Duration::from_secs(5);
    while !done() && Instant::now() < deadline {
        bus.handle_timeout(Duration::from_millis(50)).unwrap();
    }
}

#[test]
fn memq_delivers_by_whole_channel_regex() {
    let bus = Lcm::new("memq://").unwrap();
    let measured = recorder(&bus, "PSM[0-9]/measured_js");
    let all = recorder(&bus, ".*");
    bus.publish("PSM1/measured_js", b"one").unwrap();
    bus.publish("PSM2/measured_js", b"two").unwrap();
    bus.publish("PSM1/measured_js_extra", b"no").unwrap(); // the pattern must match the whole name
    bus.publish("sim/clock", b"").unwrap();
    assert_eq!(bus.handle_pending().unwrap(), 4);
    let measured = measured.lock().unwrap();
    assert_eq!(
        *measured,
        [
            ("PSM1/measured_js".into(), b"one".to_vec()),
            ("PSM2/measured_js".into(), b"two".to_vec())
        ]
    );
    assert_eq!(all.lock().unwrap().len(), 4);
    assert!(
        !bus.handle_timeout(Duration::ZERO).unwrap(),
        "queue is empty"
    );
    assert!(bus.fileno().is_some());
}

#[test]
fn unsubscribe_stops_delivery_even_from_inside_the_handler() {
    let bus = Arc::new(Lcm::new("memq://").unwrap());
    let seen = Arc::new(AtomicUsize::new(0));
    let (weak, count) = (Arc::downgrade(&bus), Arc::clone(&seen));
    let id = Arc::new(Mutex::new(None));
    let my_id = Arc::clone(&id);
    let sub = bus
        .subscribe("once", move |_| {
            count.fetch_add(1, Ordering::SeqCst);
            let bus = weak.upgrade().unwrap();
            bus.unsubscribe(my_id.lock().unwrap().take().unwrap())
                .unwrap();
        })
        .unwrap();
    *id.lock().unwrap() = Some(sub);
    for _ in 0..3 {
        bus.publish("once", b"x").unwrap();
    }
    bus.handle_pending().unwrap();
    assert_eq!(seen.load(Ordering::SeqCst), 1);
    assert!(bus.subscriptions().is_empty());
    assert!(matches!(
        bus.unsubscribe(sub),
        Err(TransportError::UnknownSubscription { .. })
    ));

    let other = recorder(&bus, "twice");
    let ids = bus.subscriptions();
    assert_eq!(ids, ["twice"]);
    bus.publish("twice", b"a").unwrap();
    bus.handle_pending().unwrap();
    assert_eq!(other.lock().unwrap().len(), 1);
}

#[test]
fn a_panicking_handler_is_reported_and_disabled_and_the_bus_goes_on() {
    let bus = Lcm::new("memq://").unwrap();
    bus.subscribe("cmd", |m| {
        if m.data == b"bad" {
            panic!("cannot parse {:?}", m.data);
        }
    })
    .unwrap();
    let healthy = recorder(&bus, "cmd");
    bus.publish("cmd", b"bad").unwrap();
    bus.publish("cmd", b"good").unwrap();
    match bus.handle_timeout(Duration::from_secs(1)) {
        Err(TransportError::HandlerPanicked {
            pattern,
            channel,
            message,
        }) => {
            assert_eq!((pattern.as_str(), channel.as_str()), ("cmd", "cmd"));
            assert!(message.contains("cannot parse"), "{message}");
        }
        other => panic!("expected HandlerPanicked, got {other:?}"),
    }
    assert_eq!(
        bus.handle_pending().unwrap(),
        1,
        "the second message is handled, the panicked handler skipped"
    );
    assert_eq!(
        healthy.lock().unwrap().len(),
        2,
        "the other handler saw both"
    );
}

#[test]
fn handle_from_inside_a_handler_is_refused_not_deadlocked() {
    let bus = Arc::new(Lcm::new("memq://").unwrap());
    let weak = Arc::downgrade(&bus);
    let outcome = Arc::new(Mutex::new(None));
    let out = Arc::clone(&outcome);
    bus.subscribe("a", move |_| {
        let bus = weak.upgrade().unwrap();
        *out.lock().unwrap() = Some(
            bus.handle_timeout(Duration::ZERO)
                .map_err(|e| e.to_string()),
        );
    })
    .unwrap();
    bus.publish("a", b"").unwrap();
    bus.handle_pending().unwrap();
    let outcome = outcome.lock().unwrap().clone().unwrap();
    assert!(outcome.unwrap_err().contains("inside a message handler"));
}

#[test]
fn publishing_from_other_threads_while_one_thread_handles() {
    let bus = Arc::new(Lcm::new("memq://").unwrap());
    let log = recorder(&bus, "t/.*");
    let publishers: Vec<_> = (0..4)
        .map(|i| {
            let bus = Arc::clone(&bus);
            std::thread::spawn(move || {
                for k in 0..50u8 {
                    bus.publish(&format!("t/{i}"), &[k]).unwrap();
                }
            })
        })
        .collect();
    for p in publishers {
        p.join().unwrap();
    }
    handle_until(&bus, || log.lock().unwrap().len() == 200);
    let log = log.lock().unwrap();
    assert_eq!(log.len(), 200);
    for i in 0..4 {
        let mine: Vec<u8> = log
            .iter()
            .filter(|(c, _)| *c == format!("t/{i}"))
            .map(|(_, d)| d[0])
            .collect();
        assert_eq!(
            mine,
            (0..50).collect::<Vec<u8>>(),
            "per-publisher order is kept"
        );
    }
}

#[test]
fn bad_channels_and_patterns_are_typed_errors() {
    let bus = Lcm::new("memq://").unwrap();
    let long = "c".repeat(64);
    for channel in ["", long.as_str(), "a\0b"] {
        assert!(
            matches!(
                bus.publish(channel, b""),
                Err(TransportError::BadChannel { .. })
            ),
            "{channel:?}"
        );
    }
    assert!(bus.publish(&"c".repeat(63), b"").is_ok());
    let err = bus.subscribe("PSM1/(", |_| {}).unwrap_err();
    assert!(matches!(err, TransportError::BadPattern { .. }), "{err}");
}

#[test]
fn udpm_hears_its_own_messages_including_a_megabyte_frame() {
    // Frames over 64 KB are fragmented; the receive buffer is raised so none is dropped.
    let bus = Lcm::new(&private_udpm(0, "&recv_buf_size=4194304")).unwrap();
    let log = recorder(&bus, "ECM/.*");
    let frame: Vec<u8> = (0..1_000_000u32).map(|i| (i % 251) as u8).collect();
    bus.publish("ECM/capture", b"go").unwrap();
    bus.publish("ECM/stereo", &frame).unwrap();
    handle_until(&bus, || log.lock().unwrap().len() == 2);
    let log = log.lock().unwrap();
    assert_eq!(log[0], ("ECM/capture".to_owned(), b"go".to_vec()));
    assert_eq!(log[1].0, "ECM/stereo");
    assert!(log[1].1 == frame, "1 MB frame arrives intact");
    assert!(bus.fileno().is_some());
}

#[test]
fn udpm_reaches_a_second_handle_like_another_process() {
    let url = private_udpm(1, "");
    let (sender, receiver) = (Lcm::new(&url).unwrap(), Lcm::new(&url).unwrap());
    let log = recorder(&receiver, "PSM1/move_cp");
    sender.publish("PSM1/move_cp", b"pose").unwrap();
    handle_until(&receiver, || !log.lock().unwrap().is_empty());
    assert_eq!(
        *log.lock().unwrap(),
        [("PSM1/move_cp".to_owned(), b"pose".to_vec())]
    );
}

/// Java's LCM TCP hub (`lcm.lcm.TCPService` in Debian's lcm.jar) on a private port.
struct TcpHub(std::process::Child);

impl TcpHub {
    fn start(port: u16) -> Self {
        let child = std::process::Command::new("java")
            .args([
                "-cp",
                "/usr/share/java/lcm.jar",
                "lcm.lcm.TCPService",
                &port.to_string(),
            ])
            .stdout(std::process::Stdio::null())
            .spawn()
            .expect("java runs (default-jdk-headless, scripts/install-deps.sh)");
        let deadline = Instant::now() + Duration::from_secs(20);
        while std::net::TcpStream::connect(("127.0.0.1", port)).is_err() {
            assert!(
                Instant::now() < deadline,
                "TCPService did not start on port {port}"
            );
            std::thread::sleep(Duration::from_millis(50));
        }
        Self(child)
    }
}

impl Drop for TcpHub {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

#[test]
fn tcpq_through_lcm_jars_hub() {
    let port = free_port();
    let hub = TcpHub::start(port);
    let url = format!("tcpq://127.0.0.1:{port}");
    let (a, b) = (Lcm::new(&url).unwrap(), Lcm::new(&url).unwrap());
    let log = recorder(&b, "sim/.*");
    // The hub learns b's subscription asynchronously: publish until it arrives.
    let deadline = Instant::now() + Duration::from_secs(10);
    while log.lock().unwrap().is_empty() && Instant::now() < deadline {
        a.publish("sim/clock", b"tick").unwrap();
        b.handle_timeout(Duration::from_millis(100)).unwrap();
    }
    assert_eq!(
        log.lock().unwrap().first(),
        Some(&("sim/clock".to_owned(), b"tick".to_vec()))
    );

    // The hub goes away: an error, not liblcm's FD_SET(-1) abort.
    drop(hub);
    let failed = (0..50).any(|_| b.handle_timeout(Duration::from_millis(20)).is_err());
    assert!(failed, "handling without a hub reports an error");
}

#[test]
fn file_provider_writes_a_log_and_replays_it() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("bus.lcmlog");
    {
        let bus = Lcm::new(&format!("file://{}?mode=w", path.display())).unwrap();
        bus.publish("PSM1/measured_js", b"a").unwrap();
        bus.publish("sim/trial", b"bb").unwrap();
    }
    let events: Vec<_> = EventLogReader::open(&path)
        .unwrap()
        .map(Result::unwrap)
        .collect();
    let got: Vec<_> = events
        .iter()
        .map(|e| (e.channel.as_str(), e.data.as_slice()))
        .collect();
    assert_eq!(
        got,
        [("PSM1/measured_js", &b"a"[..]), ("sim/trial", &b"bb"[..])]
    );

    let replay = Lcm::new(&format!("file://{}?speed=0", path.display())).unwrap();
    let log = recorder(&replay, ".*");
    handle_until(&replay, || log.lock().unwrap().len() == 2);
    assert_eq!(
        log.lock().unwrap()[1],
        ("sim/trial".to_owned(), b"bb".to_vec())
    );
}

#[test]
fn failed_creates_say_why_and_how_to_fix() {
    let message = |url: &str| Lcm::new(url).unwrap_err().to_string();
    let m = message("bogus://x");
    assert!(
        m.contains("no provider `bogus`") && m.contains("memq://"),
        "{m}"
    );
    let m = message("not a url");
    assert!(m.contains("not an LCM URL"), "{m}");
    let m = message("file:///nonexistent/parsurg/x.lcmlog");
    assert!(
        m.contains("not a readable file") && m.contains("/nonexistent/parsurg/x.lcmlog"),
        "{m}"
    );
    let m = message("udpm://239.255.76.67:7667?ttl=0&colour=blue"); // refused before liblcm opens 7667
    assert!(m.contains("no option `colour`"), "{m}");
    // Nothing listens on this private port: the fix names lcm.jar's TCP hub.
    let port = free_port();
    let m = message(&format!("tcpq://127.0.0.1:{port}"));
    assert!(
        m.contains("lcm.lcm.TCPService") && m.contains(&port.to_string()),
        "{m}"
    );
}
