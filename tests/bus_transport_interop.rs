//! Event logs against the real other side: a log written by parsurg read by Java (lcm.jar's Log +
//! lcm-gen's Java classes) and by Python (PyPI lcm's EventLog + lcm-gen's Python); logs written by
//! Debian's lcm-logger, and replayed by lcm-logplayer into `parsurg log record`, read by parsurg.

use crate::support::python;

use crate::support::transport as common;

use std::collections::BTreeMap;
use std::path::Path;
use std::process::Command;
use std::time::{Duration, Instant};

use common::{parsurg, private_udpm, repo_file, run_ok, Spawned};
use parsurg::bus::{lcm_tools, registry, EventLogReader, EventLogWriter, Lcm};
use serde_json::Value;

fn samples_log(dir: &Path) -> std::path::PathBuf {
    let path = dir.join("samples.lcmlog");
    run_ok(parsurg().args(["lcm", "samples", "--out"]).arg(&path));
    path
}

fn dump(path: &Path) -> (bool, Vec<Value>) {
    let output = parsurg().args(["log", "dump"]).arg(path).output().unwrap();
    let lines = String::from_utf8(output.stdout).unwrap();
    let values = lines
        .lines()
        .map(|l| serde_json::from_str(l).unwrap_or_else(|e| panic!("{e}: {l}")))
        .collect();
    (output.status.success(), values)
}

/// "decoded N" from a checker's output, after checking every "OK CHANNEL TYPE" line names its own type.
fn decoded_count(output: &str) -> usize {
    let mut n = 0;
    for line in output.lines() {
        if let Some(count) = line.strip_prefix("decoded ") {
            assert_eq!(count.parse::<usize>().unwrap(), n, "{output}");
            return n;
        }
        // Other lines are lcm.jar's own notes (its type database's "Found N LCM types", class-discovery
        // warnings) or failures (UNKNOWN, MISMATCH), which make "decoded N" disagree below.
        let Some(decoded) = line.strip_prefix("OK ") else {
            continue;
        };
        let (channel, type_name) = decoded.split_once(' ').unwrap();
        assert_eq!(
            channel, type_name,
            "samples are on channels named after their type:\n{output}"
        );
        n += 1;
    }
    panic!("no `decoded N` line:\n{output}");
}

#[test]
fn samples_log_dumps_every_type_with_its_fields() {
    let dir = tempfile::tempdir().unwrap();
    let (ok, lines) = dump(&samples_log(dir.path()));
    assert!(ok, "every sample decodes");
    let names: Vec<&str> = lines.iter().map(|l| l["type"].as_str().unwrap()).collect();
    let expected: Vec<&str> = registry::all().iter().map(|t| t.type_name).collect();
    assert_eq!(names, expected);
    for line in &lines {
        assert_eq!(line["channel"], line["type"]);
        assert!(line["utime"].is_i64());
        let fields = line["fields"].as_object().unwrap();
        assert!(!fields.is_empty(), "{line}");
    }
}

#[test]
fn dump_reports_unknown_fingerprints_and_bad_messages_as_such() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("mixed.lcmlog");
    let info = &registry::all()[0];
    let good = (info.sample)();
    let mut log = EventLogWriter::create(&path).unwrap();
    log.write(1, "good", &good).unwrap();
    log.write(2, "foreign", &0x1122_3344_5566_7788_u64.to_be_bytes())
        .unwrap();
    log.write(3, "truncated", &good[..9]).unwrap();
    log.write(4, "tiny", &[1, 2]).unwrap();
    log.close().unwrap();
    let (ok, lines) = dump(&path);
    assert!(!ok, "exit status 1 when an event is not decoded");
    assert_eq!(lines.len(), 4);
    assert_eq!(lines[0]["type"], info.type_name);
    assert!(lines[0]["fields"].is_object());
    assert_eq!(lines[1]["type"], Value::Null);
    assert_eq!(lines[1]["fingerprint"], "0x1122334455667788");
    assert!(lines[1]["error"]
        .as_str()
        .unwrap()
        .contains("unknown fingerprint"));
    assert_eq!(
        lines[2]["type"], info.type_name,
        "known fingerprint, bad body: named, with the error"
    );
    assert!(
        lines[2]["error"].as_str().unwrap().contains("truncated"),
        "{}",
        lines[2]
    );
    assert!(
        lines[3]["error"].as_str().unwrap().contains("too short"),
        "{}",
        lines[3]
    );
    assert!(
        lines.iter().skip(1).all(|l| l.get("fields").is_none()),
        "nothing guessed"
    );
}

#[test]
fn java_reads_a_parsurg_log_with_lcm_jar_and_lcm_gen_classes() {
    let dir = tempfile::tempdir().unwrap();
    let log = samples_log(dir.path());
    let class_path = common::compile_lcm_check(&common::types_jar(), dir.path());
    let output = run_ok(
        Command::new("java")
            .args(["-cp", &class_path, "LcmCheck", "log"])
            .arg(&log),
    );
    assert_eq!(decoded_count(&output), registry::all().len(), "{output}");
}

#[test]
fn python_reads_a_parsurg_log_with_pypi_lcm_and_lcm_gen_modules() {
    let dir = tempfile::tempdir().unwrap();
    let log = samples_log(dir.path());
    let pydir = dir.path().join("py");
    lcm_tools::python_modules(&lcm_tools::lcm_types_dir(), &pydir).unwrap();
    let output = run_ok(
        python::python()
            .arg(repo_file("tests/bus_transport/log_read.py"))
            .arg(&log)
            .arg(&pydir),
    );
    assert_eq!(decoded_count(&output), registry::all().len(), "{output}");
}

/// Events of a log being written by another process (its unflushed tail ignored), by channel.
fn events_so_far(path: &Path) -> BTreeMap<String, Vec<u8>> {
    let Ok(reader) = EventLogReader::open(path) else {
        return BTreeMap::new();
    };
    reader
        .map_while(Result::ok)
        .map(|e| (e.channel, e.data))
        .collect()
}

fn publish_samples(bus: &Lcm) {
    for info in registry::all() {
        bus.publish(info.type_name, &(info.sample)()).unwrap();
    }
}

#[test]
fn parsurg_dumps_what_debians_lcm_logger_recorded() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("lcm-logger.lcmlog");
    let url = private_udpm(0);
    let mut logger = Spawned::new(
        Command::new("/usr/bin/lcm-logger")
            .arg("-f")
            .arg(format!("--lcm-url={url}"))
            .arg(&path),
        false,
    );
    let bus = Lcm::new(&url).unwrap();
    // lcm-logger flushes every 100 ms: publish until everything shows in its file (10 s guard).
    let deadline = Instant::now() + Duration::from_secs(10);
    let wanted = registry::all().len();
    loop {
        bus.publish("probe/foreign", &[0xab; 12]).unwrap();
        publish_samples(&bus);
        std::thread::sleep(Duration::from_millis(150));
        let seen = events_so_far(&path);
        if seen.keys().filter(|c| c.starts_with("parsurg.")).count() == wanted
            || Instant::now() > deadline
        {
            break;
        }
    }
    assert!(logger.interrupt().success());
    let (ok, lines) = dump(&path);
    assert!(!ok, "the foreign probe messages are not parsurg's");
    let mut decoded = std::collections::BTreeSet::new();
    for line in &lines {
        let channel = line["channel"].as_str().unwrap();
        if channel == "probe/foreign" {
            assert!(
                line["error"]
                    .as_str()
                    .unwrap()
                    .contains("unknown fingerprint"),
                "{line}"
            );
        } else {
            assert_eq!(line["type"].as_str(), Some(channel), "{line}");
            assert!(line["fields"].is_object(), "{line}");
            decoded.insert(channel.to_owned());
        }
    }
    assert_eq!(
        decoded.len(),
        wanted,
        "every type recorded by lcm-logger decodes"
    );
}

#[test]
fn parsurg_records_an_lcm_logplayer_replay_and_closes_on_ctrl_c() {
    let dir = tempfile::tempdir().unwrap();
    let samples = samples_log(dir.path());
    let recorded = dir.path().join("recorded.lcmlog");
    let url = private_udpm(1);
    let mut recorder = Spawned::new(
        parsurg()
            .args([
                "log",
                "record",
                "--url",
                &url,
                "--channels",
                "parsurg\\..*",
                "--out",
            ])
            .arg(&recorded),
        true,
    );
    recorder.wait_for("recording");
    let other = Lcm::new(&url).unwrap();
    other
        .publish("not/recorded", b"filtered out by --channels")
        .unwrap();
    run_ok(
        Command::new("/usr/bin/lcm-logplayer")
            .args(["-s", "20", "-l", &url])
            .arg(&samples),
    );
    let wanted = registry::all().len();
    let deadline = Instant::now() + Duration::from_secs(10);
    while events_so_far(&recorded).len() < wanted && Instant::now() < deadline {
        std::thread::sleep(Duration::from_millis(100));
    }
    assert!(recorder.interrupt().success(), "{:?}", recorder.rest());
    let summary = recorder.rest().join("\n");
    assert!(summary.contains(&format!("{wanted} events")), "{summary}");
    let got: BTreeMap<String, Vec<u8>> = EventLogReader::open(&recorded)
        .unwrap()
        .map(|e| e.map(|e| (e.channel, e.data)))
        .collect::<Result<_, _>>()
        .unwrap();
    let sent: BTreeMap<String, Vec<u8>> = EventLogReader::open(&samples)
        .unwrap()
        .map(|e| e.map(|e| (e.channel, e.data)))
        .collect::<Result<_, _>>()
        .unwrap();
    assert_eq!(
        got, sent,
        "every replayed message recorded byte for byte, nothing else"
    );
}

/// Every event of a log, as parsurg reads it, failing on any reader report.
fn all_events(path: &Path) -> Vec<parsurg::bus::LogEvent> {
    EventLogReader::open(path)
        .unwrap()
        .collect::<Result<_, _>>()
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

#[test]
fn lcm_logplayer_replays_a_parsurg_log_that_lcm_logger_records_event_for_event() {
    let dir = tempfile::tempdir().unwrap();
    let samples = samples_log(dir.path());
    let recorded = dir.path().join("lcm-logger.lcmlog");
    let url = private_udpm(2);
    let mut logger = Spawned::new(
        Command::new("/usr/bin/lcm-logger")
            .args(["-f", "-c", "parsurg\\..*"])
            .arg(format!("--lcm-url={url}"))
            .arg(&recorded),
        false,
    );
    // lcm-logger subscribes as it starts; give it the time to join the group before the replay.
    std::thread::sleep(Duration::from_millis(500));
    run_ok(
        Command::new("/usr/bin/lcm-logplayer")
            .args(["-s", "20", "-l", &url])
            .arg(&samples),
    );
    let wanted = registry::all().len();
    let deadline = Instant::now() + Duration::from_secs(10);
    while events_so_far(&recorded).len() < wanted && Instant::now() < deadline {
        std::thread::sleep(Duration::from_millis(100));
    }
    assert!(logger.interrupt().success());
    let sent = all_events(&samples);
    let got = all_events(&recorded);
    let pairs = |events: &[parsurg::bus::LogEvent]| -> Vec<(String, Vec<u8>)> {
        events
            .iter()
            .map(|e| (e.channel.clone(), e.data.clone()))
            .collect()
    };
    assert_eq!(
        pairs(&got),
        pairs(&sent),
        "liblcm's player read every event of parsurg's log, in order, byte for byte"
    );
    let numbers: Vec<i64> = got.iter().map(|e| e.eventnum).collect();
    assert_eq!(numbers, (0..wanted as i64).collect::<Vec<_>>());
}

#[test]
fn parsurg_writes_the_same_bytes_as_liblcms_writer() {
    let dir = tempfile::tempdir().unwrap();
    let ours = dir.path().join("ours.lcmlog");
    let theirs = dir.path().join("theirs.lcmlog");
    let events: Vec<(i64, String, Vec<u8>)> = registry::all()
        .iter()
        .enumerate()
        .map(|(i, t)| (i as i64 * 7 - 3, t.type_name.to_owned(), (t.sample)()))
        .chain([
            (i64::MAX, "x".repeat(63), Vec::new()),
            (i64::MIN, "big".to_owned(), vec![0xED; 300_000]),
        ])
        .collect();
    let mut log = EventLogWriter::create(&ours).unwrap();
    let mut script =
        String::from("import lcm, sys\nlog = lcm.EventLog(sys.argv[1], 'w', overwrite=True)\n");
    for (utime, channel, data) in &events {
        log.write(*utime, channel, data).unwrap();
        let hex: String = data.iter().map(|b| format!("{b:02x}")).collect();
        script.push_str(&format!(
            "log.write_event({utime}, {channel:?}, bytes.fromhex('{hex}'))\n"
        ));
    }
    log.close().unwrap();
    script.push_str("log.close()\n");
    let script_path = dir.path().join("write.py");
    std::fs::write(&script_path, script).unwrap();
    // PyPI `lcm` from the project venv (a missing venv is named, with the command that makes it).
    run_ok(python::python().arg(&script_path).arg(&theirs));
    let (a, b) = (
        std::fs::read(&ours).unwrap(),
        std::fs::read(&theirs).unwrap(),
    );
    assert_eq!(a.len(), b.len());
    assert!(a == b, "parsurg's log and liblcm's (PyPI lcm) differ");
}
