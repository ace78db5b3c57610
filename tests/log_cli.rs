//! `parsurg log dump` and `parsurg log export` on whole, damaged and hostile logs: clear errors and
//! exit 1, never a crash; channel filters, summarised stereo frames, and CSV files that Python reads
//! back with pandas.

use std::path::{Path, PathBuf};
use std::process::Output;

use parsurg::bus::{msg, registry, EventLogWriter, LcmMessage};
use serde_json::Value;

use crate::support::parsurg;

fn run(args: &[&str], file: &Path) -> Output {
    parsurg().args(args).arg(file).output().unwrap()
}

fn samples(dir: &Path) -> PathBuf {
    let path = dir.join("samples.lcmlog");
    let out = parsurg()
        .args(["lcm", "samples", "--out"])
        .arg(&path)
        .output()
        .unwrap();
    assert!(out.status.success());
    path
}

fn lines(out: &Output) -> Vec<Value> {
    String::from_utf8(out.stdout.clone())
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap_or_else(|e| panic!("{e}: {l}")))
        .collect()
}

use crate::support::stderr;

/// Issue 17's file: a header claiming 2^31 - 1 data bytes (liblcm's reader died on it: SIGSEGV).
#[test]
fn dump_of_a_log_with_a_lying_data_length_is_a_clear_error_not_a_crash() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("s.lcmlog");
    let mut bytes = Vec::new();
    bytes.extend_from_slice(&0xEDA1_DA01_u32.to_be_bytes());
    bytes.extend_from_slice(&[0; 16]);
    bytes.extend_from_slice(&9_u32.to_be_bytes());
    bytes.extend_from_slice(&0x7FFF_FFFF_u32.to_be_bytes());
    bytes.extend_from_slice(b"sim/clock");
    bytes.extend_from_slice(&[0; 64]);
    std::fs::write(&path, &bytes).unwrap();
    let out = run(&["log", "dump"], &path);
    assert_eq!(
        out.status.code(),
        Some(1),
        "{:?} {}",
        out.status,
        stderr(&out)
    );
    let err = stderr(&out);
    assert!(err.contains("s.lcmlog"), "{err}");
    assert!(err.contains("101 bytes at offset 0"), "{err}");
    assert!(err.contains("data length 2147483647"), "{err}");
    assert!(out.stdout.is_empty());
}

#[test]
fn dump_reports_a_torn_last_event_and_prints_the_whole_ones() {
    let dir = tempfile::tempdir().unwrap();
    let path = samples(dir.path());
    let whole = std::fs::read(&path).unwrap();
    let n = registry::all().len();
    for cut in [1, 2, 3, 20, 40] {
        std::fs::write(&path, &whole[..whole.len() - cut]).unwrap();
        let out = run(&["log", "dump"], &path);
        assert_eq!(out.status.code(), Some(1), "cut {cut}");
        assert_eq!(lines(&out).len(), n - 1, "cut {cut}");
        assert!(stderr(&out).contains("torn"), "cut {cut}: {}", stderr(&out));
    }
    // A log ending 1-3 bytes into the next event's header.
    for extra in 1..=3 {
        let mut bytes = whole.clone();
        bytes.extend_from_slice(&0xEDA1_DA01_u32.to_be_bytes()[..extra]);
        std::fs::write(&path, &bytes).unwrap();
        let out = run(&["log", "dump"], &path);
        assert_eq!(out.status.code(), Some(1), "{extra} header bytes");
        assert_eq!(lines(&out).len(), n, "{extra} header bytes");
        let err = stderr(&out);
        assert!(err.contains(&format!("offset {}", whole.len())), "{err}");
    }
}

#[test]
fn dump_skips_junk_naming_its_offset_and_goes_on() {
    let dir = tempfile::tempdir().unwrap();
    let path = samples(dir.path());
    let whole = std::fs::read(&path).unwrap();
    // Junk inserted right after the first event (its end found by its lengths).
    let len = |at: usize| u32::from_be_bytes(whole[at..at + 4].try_into().unwrap()) as usize;
    let first_end = 28 + len(20) + len(24);
    let mut bytes = whole[..first_end].to_vec();
    bytes.extend_from_slice(&[0xAB; 333]);
    bytes.extend_from_slice(&whole[first_end..]);
    std::fs::write(&path, &bytes).unwrap();
    let out = run(&["log", "dump"], &path);
    assert_eq!(out.status.code(), Some(1));
    assert_eq!(lines(&out).len(), registry::all().len(), "no event lost");
    let err = stderr(&out);
    assert!(
        err.contains(&format!("333 bytes at offset {first_end}")),
        "{err}"
    );
}

#[test]
fn dump_filters_channels_and_summarises_stereo_frames_unless_asked() {
    let dir = tempfile::tempdir().unwrap();
    let path = samples(dir.path());
    let out = run(
        &[
            "log",
            "dump",
            "--channels",
            "parsurg\\.(stereo_frame|clock_tick)_t",
        ],
        &path,
    );
    assert!(out.status.success(), "{}", stderr(&out));
    let got = lines(&out);
    let channels: Vec<&str> = got.iter().map(|l| l["channel"].as_str().unwrap()).collect();
    assert_eq!(channels, ["parsurg.clock_tick_t", "parsurg.stereo_frame_t"]);
    let frame = msg::StereoFrame::decode(&(registry::by_name("parsurg.stereo_frame_t")
        .unwrap()
        .sample)())
    .unwrap();
    let left = &got[1]["fields"]["left"];
    assert_eq!(left["data"]["bytes"], frame.left.data.len());
    assert_eq!(
        left["data"]["crc32"],
        format!("{:#010x}", crc32fast::hash(&frame.left.data))
    );
    assert_eq!(left["width"], frame.left.width);
    // Not a prefix match: the whole name.
    let out = run(&["log", "dump", "--channels", "parsurg"], &path);
    assert!(out.status.success() && out.stdout.is_empty());
    let out = run(
        &["log", "dump", "--frames", "--channels", ".*stereo.*"],
        &path,
    );
    let full = lines(&out);
    assert_eq!(
        full[0]["fields"]["left"]["data"].as_array().unwrap().len(),
        frame.left.data.len()
    );
    let bad = run(&["log", "dump", "--channels", "("], &path);
    assert_eq!(bad.status.code(), Some(1));
    assert!(stderr(&bad).contains("--channels `(`"), "{}", stderr(&bad));
}

/// Reads every CSV of an export with pandas (the test venv's, scripts/requirements-test.txt):
/// {channel: [{column: text}]} as JSON.
const READ_BACK: &str = r#"
import json, pathlib, sys
import pandas
out = pathlib.Path(sys.argv[1])
result = {"reader": "pandas " + pandas.__version__, "channels": {}}
index = pandas.read_csv(out / "channels.csv", dtype=str, keep_default_na=False).to_dict("records")
for entry in index:
    frame = pandas.read_csv(out / entry["file"], dtype=str, keep_default_na=False)
    rows = frame.to_dict("records")
    columns = list(frame.columns)
    assert len(rows) == int(entry["rows"]), entry
    result["channels"][entry["channel"]] = {"type": entry["type"], "columns": columns, "rows": rows}
print(json.dumps(result))
"#;

/// The documented flattening, done independently: dots into structs, `_i` into arrays.
fn flatten(name: &str, v: &Value, out: &mut Vec<(String, Value)>) {
    match v {
        Value::Object(m) => m
            .iter()
            .for_each(|(k, v)| flatten(&format!("{name}.{k}"), v, out)),
        Value::Array(a) => a
            .iter()
            .enumerate()
            .for_each(|(i, v)| flatten(&format!("{name}_{i}"), v, out)),
        other => out.push((name.to_owned(), other.clone())),
    }
}

fn cell_matches(cell: &str, want: &Value) -> bool {
    match want {
        Value::String(s) => cell == s,
        Value::Bool(b) => cell == b.to_string(),
        Value::Number(n) if n.is_f64() => cell.parse::<f64>().ok() == n.as_f64(),
        Value::Number(n) => cell == n.to_string(),
        Value::Null => cell.is_empty(),
        _ => false,
    }
}

#[test]
fn export_writes_one_csv_per_channel_that_python_reads_back_value_for_value() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("mixed.lcmlog");
    // Every sample, and two object_poses_t of different lengths on one channel.
    let mut log = EventLogWriter::create(&path).unwrap();
    for (i, t) in registry::all().iter().enumerate() {
        log.write(i as i64, t.type_name, &(t.sample)()).unwrap();
    }
    let poses = |names: &[&str]| msg::ObjectPoses {
        utime: 5,
        num_objects: names.len() as i32,
        name: names.iter().map(|s| s.to_string()).collect(),
        pose: names
            .iter()
            .map(|_| msg::Pose {
                position_m: [0.1, -0.2, 1e-9],
                orientation_wxyz: [1.0, 0.0, 0.0, 0.0],
            })
            .collect(),
    };
    log.write(100, "sim/ground_truth", &poses(&["needle"]).encode())
        .unwrap();
    log.write(200, "sim/ground_truth", &poses(&["a", "b", "c"]).encode())
        .unwrap();
    log.close().unwrap();
    let out_dir = dir.path().join("csv");
    let out = parsurg()
        .args(["log", "export"])
        .arg(&path)
        .arg("--out")
        .arg(&out_dir)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", stderr(&out));
    let dump = lines(&run(&["log", "dump"], &path));

    let py = crate::support::python::python()
        .arg("-c")
        .arg(READ_BACK)
        .arg(&out_dir)
        .output()
        .unwrap();
    assert!(
        py.status.success(),
        "{}",
        String::from_utf8_lossy(&py.stderr)
    );
    let back: Value = serde_json::from_slice(&py.stdout).unwrap();
    eprintln!("read back with {}", back["reader"]);
    let channels = back["channels"].as_object().unwrap();
    assert_eq!(channels.len(), registry::all().len() + 1);
    let mut seen = std::collections::BTreeMap::<String, usize>::new();
    for line in &dump {
        let channel = line["channel"].as_str().unwrap();
        let table = &channels[channel];
        assert_eq!(table["type"], line["type"]);
        assert_eq!(table["columns"][0], "utime", "{channel}");
        let row_no = seen.entry(channel.to_owned()).or_default();
        let row = &table["rows"][*row_no];
        *row_no += 1;
        assert_eq!(row["utime"], line["utime"].to_string(), "{channel}");
        let mut want = Vec::new();
        for (k, v) in line["fields"].as_object().unwrap() {
            let k = if k == "utime" { "msg_utime" } else { k };
            flatten(k, v, &mut want);
        }
        for (column, value) in &want {
            let cell = row[column]
                .as_str()
                .unwrap_or_else(|| panic!("{channel}: no column {column}"));
            assert!(
                cell_matches(cell, value),
                "{channel} {column}: {cell} against {value}"
            );
        }
    }
    // The shorter row of a variable-length array leaves the extra columns empty.
    let truth = &channels["sim/ground_truth"]["rows"];
    assert_eq!(truth[0]["name_0"], "needle");
    assert_eq!(truth[0]["name_2"], "");
    assert_eq!(truth[1]["name_2"], "c");
    assert_eq!(
        truth[1]["pose_2.position_m_2"]
            .as_str()
            .unwrap()
            .parse::<f64>()
            .unwrap(),
        1e-9
    );
}

#[test]
fn export_refuses_an_out_that_is_a_file() {
    let dir = tempfile::tempdir().unwrap();
    let path = samples(dir.path());
    let out = parsurg()
        .args(["log", "export"])
        .arg(&path)
        .arg("--out")
        .arg(&path)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    assert!(stderr(&out).contains("is not a folder"), "{}", stderr(&out));
}
