//! The reader against hand-made files: whole logs, junk, stray sync words, torn tails, lying lengths.

use super::*;

fn write_log(path: &Path, events: &[(i64, &str, &[u8])]) {
    let mut w = EventLogWriter::create(path).unwrap();
    for (utime, channel, data) in events {
        w.write(*utime, channel, data).unwrap();
    }
    w.close().unwrap();
}

fn read_all(path: &Path) -> Vec<Result<LogEvent, EventLogError>> {
    EventLogReader::open(path).unwrap().collect()
}

fn event_bytes(eventnum: i64, utime: i64, channel: &str, data: &[u8]) -> Vec<u8> {
    let mut v = header(eventnum, utime, channel.len() as i32, data.len() as i32).to_vec();
    v.extend_from_slice(channel.as_bytes());
    v.extend_from_slice(data);
    v
}

#[test]
fn events_round_trip() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("a.lcmlog");
    let big = vec![7u8; 100_000];
    write_log(
        &path,
        &[
            (10, "PSM1/measured_js", &[1, 2, 3]),
            (20, "sim/clock", &[]),
            (-5, "x", &big),
        ],
    );
    let events: Vec<LogEvent> = read_all(&path)
        .into_iter()
        .collect::<Result<_, _>>()
        .unwrap();
    assert_eq!(events.len(), 3);
    assert_eq!(
        (
            events[0].eventnum,
            events[0].utime,
            events[0].channel.as_str()
        ),
        (0, 10, "PSM1/measured_js")
    );
    assert_eq!(events[0].data, [1, 2, 3]);
    assert_eq!((events[1].eventnum, events[1].data.len()), (1, 0));
    assert_eq!((events[2].utime, &events[2].data), (-5, &big));
}

#[test]
fn an_empty_file_has_no_events_and_a_missing_one_is_named() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("e.lcmlog");
    std::fs::write(&path, b"").unwrap();
    assert!(read_all(&path).is_empty());
    let err = EventLogReader::open("/nonexistent/x.lcmlog").err().unwrap();
    assert!(err.to_string().contains("/nonexistent/x.lcmlog"), "{err}");
}

/// The file that crashed liblcm's reader (issue 17's one-liner, 101 bytes): a data length of 2^31 - 1
/// after 9 channel bytes.
#[test]
fn a_data_length_past_the_cap_is_skipped_not_allocated() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("s.lcmlog");
    let mut bytes = header(0, 0, 9, 0x7FFF_FFFF).to_vec();
    bytes.extend_from_slice(b"sim/clock");
    bytes.extend_from_slice(&[0; 64]);
    assert_eq!(bytes.len(), 101);
    std::fs::write(&path, &bytes).unwrap();
    let items = read_all(&path);
    assert_eq!(items.len(), 1, "{items:?}");
    match &items[0] {
        Err(
            e @ EventLogError::Skipped {
                offset: 0,
                len: 101,
                resumed_at: None,
                reason,
                ..
            },
        ) => {
            assert!(reason.contains("data length 2147483647"), "{reason}");
            assert!(e.to_string().contains("s.lcmlog"), "{e}");
        }
        other => panic!("{other:?}"),
    }
}

#[test]
fn channel_lengths_outside_lcms_limit_are_skipped() {
    for bad in [0, -1, 64, 1000] {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("c.lcmlog");
        let mut bytes = header(0, 0, bad, 0).to_vec();
        bytes.extend_from_slice(&[b'a'; 70]);
        let good_at = bytes.len() as u64;
        bytes.extend(event_bytes(1, 5, "ok", &[1]));
        std::fs::write(&path, &bytes).unwrap();
        let items = read_all(&path);
        assert_eq!(items.len(), 2, "{bad}: {items:?}");
        assert!(
            matches!(&items[0], Err(EventLogError::Skipped { offset: 0, len, resumed_at: Some(at), reason, .. })
                if *len == good_at && *at == good_at && reason.contains("channel length")),
            "{bad}: {:?}",
            items[0]
        );
        assert_eq!(items[1].as_ref().unwrap().channel, "ok");
    }
}

fn skips(items: &[Result<LogEvent, EventLogError>]) -> Vec<(u64, u64)> {
    items
        .iter()
        .filter_map(|i| match i {
            Err(EventLogError::Skipped { offset, len, .. }) => Some((*offset, *len)),
            _ => None,
        })
        .collect()
}

fn channels(items: &[Result<LogEvent, EventLogError>]) -> Vec<&str> {
    items
        .iter()
        .filter_map(|i| i.as_ref().ok())
        .map(|e| e.channel.as_str())
        .collect()
}

#[test]
fn junk_between_events_is_skipped_and_reported_with_its_offset() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("j.lcmlog");
    let first = event_bytes(0, 1, "a", &[1; 40]);
    let junk = vec![0x55u8; 1000];
    let mut bytes = [b"lead".as_slice(), &first, &junk].concat();
    bytes.extend(event_bytes(1, 2, "b", &[2; 40]));
    std::fs::write(&path, &bytes).unwrap();
    let items = read_all(&path);
    assert_eq!(items.len(), 4, "{items:?}");
    assert_eq!(channels(&items), ["a", "b"]);
    let a_end = 4 + first.len() as u64;
    assert_eq!(skips(&items), [(0, 4), (a_end, junk.len() as u64)]);
    assert!(matches!(
        &items[0],
        Err(EventLogError::Skipped {
            resumed_at: Some(4),
            ..
        })
    ));
    let text = items[2].as_ref().unwrap_err().to_string();
    assert!(
        text.contains(&format!("1000 bytes at offset {a_end}")),
        "{text}"
    );
}

#[test]
fn a_stray_sync_word_does_not_swallow_the_event_after_it() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("f.lcmlog");
    let a = event_bytes(0, 1, "a", &[1]);
    let b = event_bytes(1, 2, "b", &[2; 8]);
    // A stray header in junk whose 3 + 60 bytes run over all of `b` into more junk.
    let stray = header(7, 7, 3, 60);
    let mut bytes = [
        a.clone(),
        vec![0x11; 10],
        stray.to_vec(),
        b"zzz".to_vec(),
        b.clone(),
    ]
    .concat();
    let b_at = bytes.len() as u64 - b.len() as u64;
    bytes.extend_from_slice(&[0x22; 80]);
    bytes.extend(event_bytes(2, 3, "c", &[3]));
    std::fs::write(&path, &bytes).unwrap();
    let items = read_all(&path);
    assert_eq!(channels(&items), ["a", "b", "c"], "{items:?}");
    let a_end = a.len() as u64;
    assert_eq!(
        skips(&items),
        [(a_end, b_at - a_end), (b_at + b.len() as u64, 80)]
    );
}

#[test]
fn a_sync_word_across_read_buffers_is_found() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("b.lcmlog");
    for junk_len in [(1 << 16) - 2, (1 << 16) - 1, 1 << 16, 3 * (1 << 16) + 1] {
        let mut bytes = vec![0u8; junk_len];
        bytes.extend(event_bytes(0, 9, "x", &[3; 3]));
        std::fs::write(&path, &bytes).unwrap();
        let items = read_all(&path);
        assert_eq!(items.len(), 2, "{junk_len}");
        assert!(
            matches!(&items[0], Err(EventLogError::Skipped { offset: 0, len, .. }) if *len == junk_len as u64)
        );
        assert_eq!(items[1].as_ref().unwrap().utime, 9);
    }
}

#[test]
fn a_log_ending_inside_the_last_event_is_reported_torn() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("t.lcmlog");
    let first = event_bytes(0, 1, "a", &[1; 40]);
    let second = event_bytes(1, 2, "b", &[2; 40]);
    let whole = [first.clone(), second.clone()].concat();
    for cut in 1..second.len() {
        std::fs::write(&path, &whole[..first.len() + cut]).unwrap();
        let items = read_all(&path);
        assert_eq!(items.len(), 2, "cut {cut}: {items:?}");
        assert_eq!(items[0].as_ref().unwrap().channel, "a", "cut {cut}");
        match &items[1] {
            Err(
                e @ EventLogError::Torn {
                    offset, have, need, ..
                },
            ) => {
                assert_eq!(
                    (*offset, *have),
                    (first.len() as u64, cut as u64),
                    "cut {cut}"
                );
                let whole_need = (cut >= HEADER_LEN as usize).then_some(second.len() as u64);
                assert_eq!(*need, whole_need, "cut {cut}");
                assert!(e.to_string().contains("torn"), "{e}");
            }
            other => panic!("cut {cut}: {other:?}"),
        }
    }
}

#[test]
fn writer_and_reader_agree_on_the_last_possible_lengths() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("m.lcmlog");
    let channel = "c".repeat(MAX_CHANNEL_LEN);
    write_log(
        &path,
        &[
            (i64::MIN, &channel, &[]),
            (i64::MAX, "d", &[0xED, 0xA1, 0xDA, 0x01]),
        ],
    );
    let events: Vec<LogEvent> = read_all(&path)
        .into_iter()
        .collect::<Result<_, _>>()
        .unwrap();
    assert_eq!(events[0].channel, channel);
    assert_eq!(
        (events[1].utime, events[1].data.as_slice()),
        (i64::MAX, [0xED, 0xA1, 0xDA, 0x01].as_slice())
    );
}
