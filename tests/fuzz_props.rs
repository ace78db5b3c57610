//! Property tests over hostile input, seeds fixed: every message decoder, the event-log reader and
//! every file loader (plan, scene, dVRK arm / kinematic / tool JSON, camera, perception) take
//! arbitrary and mutated bytes without a panic, and what they accept is consistent. `PARSURG_FUZZ_CASES=N` runs N cases per property (the default keeps a debug run fast);
//! `scripts/fuzz-long.sh` runs a long one.

use std::path::Path;

use parsurg::bus::{registry, EventLogError, EventLogReader, EventLogWriter};
use proptest::prelude::*;
use proptest::test_runner::{Config, RngAlgorithm, TestRng, TestRunner};

/// Cases per property: `PARSURG_FUZZ_CASES`, else `default`.
fn cases(default: u32) -> u32 {
    std::env::var("PARSURG_FUZZ_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

/// A runner with a fixed seed (per property) and no failure files.
fn runner(seed: u8, default_cases: u32) -> TestRunner {
    let config = Config {
        cases: cases(default_cases),
        failure_persistence: None,
        ..Config::default()
    };
    TestRunner::new_with_rng(
        config,
        TestRng::from_seed(RngAlgorithm::ChaCha, &[seed; 32]),
    )
}

/// Runs a property, printing how many cases passed (the totals the fuzz report quotes).
fn check<S: Strategy>(
    name: &str,
    seed: u8,
    default_cases: u32,
    strategy: S,
    test: impl Fn(S::Value) -> Result<(), TestCaseError>,
) {
    let mut runner = runner(seed, default_cases);
    let n = runner.config().cases;
    if let Err(e) = runner.run(&strategy, test) {
        panic!("{name}: {e}");
    }
    eprintln!("fuzz {name}: {n} cases, 0 panics");
}

/// A sample message with some bytes replaced, some cut or some appended.
fn mutated(sample: Vec<u8>) -> impl Strategy<Value = Vec<u8>> {
    let len = sample.len();
    (
        proptest::collection::vec((0..len.max(1), any::<u8>()), 0..8),
        0..=len,
        proptest::collection::vec(any::<u8>(), 0..16),
    )
        .prop_map(move |(edits, keep, tail)| {
            let mut bytes = sample.clone();
            for (at, b) in edits {
                if at < bytes.len() {
                    bytes[at] = b;
                }
            }
            bytes.truncate(keep);
            bytes.extend(tail);
            bytes
        })
}

#[test]
fn every_decoder_takes_mutated_and_random_bytes_without_a_panic() {
    let mut total = 0;
    for (i, info) in registry::all().iter().enumerate() {
        let sample = (info.sample)();
        let fingerprint = sample[..8].to_vec();
        let strategy = prop_oneof![
            mutated(sample),
            // The right fingerprint, then anything.
            proptest::collection::vec(any::<u8>(), 0..512).prop_map(move |rest| {
                let mut b = fingerprint.clone();
                b.extend(rest);
                b
            }),
        ];
        check(info.type_name, i as u8, 2000, strategy, |bytes| {
            let decoded = (info.decode_json)(&bytes);
            // What decodes re-encodes to a message that decodes to the same value (booleans other
            // than 0 and 1 come back as 1, as lcm-gen's decoders read them).
            if let Ok(value) = decoded {
                let again = (info.reencode)(&bytes).expect("decoded once, decodes again");
                prop_assert_eq!(
                    (info.decode_json)(&again).expect("re-encoded decodes"),
                    value
                );
            }
            Ok(())
        });
        total += cases(2000);
    }
    eprintln!(
        "fuzz decoders: {total} cases over {} types",
        registry::all().len()
    );
}

/// A log file: some well-formed events, with bytes changed, cut, inserted.
fn log_bytes() -> impl Strategy<Value = (Vec<u8>, usize)> {
    let events = proptest::collection::vec(
        (
            any::<i64>(),
            "[a-zA-Z0-9/_.]{1,63}",
            proptest::collection::vec(any::<u8>(), 0..200),
        ),
        0..6,
    );
    (
        events,
        proptest::collection::vec((any::<prop::sample::Index>(), any::<u8>()), 0..6),
        proptest::option::of(any::<prop::sample::Index>()),
        proptest::collection::vec(any::<u8>(), 0..40),
    )
        .prop_map(|(events, edits, cut, junk)| {
            let dir = tempfile::tempdir().unwrap();
            let path = dir.path().join("l.lcmlog");
            let mut w = EventLogWriter::create(&path).unwrap();
            for (utime, channel, data) in &events {
                w.write(*utime, channel, data).unwrap();
            }
            w.close().unwrap();
            let mut bytes = std::fs::read(&path).unwrap();
            let clean = bytes.len();
            for (at, b) in edits {
                if !bytes.is_empty() {
                    let i = at.index(bytes.len());
                    bytes[i] = b;
                }
            }
            if let Some(at) = cut {
                if !bytes.is_empty() {
                    bytes.truncate(at.index(bytes.len()));
                }
            }
            let at = bytes.len() / 2;
            bytes.splice(at..at, junk);
            (bytes, clean)
        })
}

#[test]
fn the_log_reader_takes_damaged_logs_without_a_panic_and_accounts_for_every_byte() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("f.lcmlog");
    check("log reader", 100, 3000, log_bytes(), |(bytes, _)| {
        std::fs::write(&path, &bytes).unwrap();
        let mut covered = 0_u64;
        let mut last_end = 0_u64;
        // A channel that is not UTF-8 is read lossily (as liblcm's readers pass it on), so its length
        // in bytes is no longer the file's.
        let mut exact = true;
        for item in EventLogReader::open(&path).unwrap() {
            match item {
                Ok(e) => {
                    exact &= !e.channel.contains('\u{FFFD}');
                    prop_assert!(!e.channel.is_empty());
                    covered += 28 + e.channel.len() as u64 + e.data.len() as u64;
                }
                Err(EventLogError::Skipped { offset, len, .. }) => {
                    prop_assert!(offset >= last_end && len > 0);
                    last_end = offset + len;
                    covered += len;
                }
                Err(EventLogError::Torn { have, .. }) => covered += have,
                Err(other) => return Err(TestCaseError::fail(other.to_string())),
            }
        }
        // Every byte is in an event, a skipped stretch or the torn tail: nothing silently dropped.
        if exact {
            prop_assert_eq!(covered, bytes.len() as u64);
        }
        Ok(())
    });
}

#[test]
fn the_plan_loader_takes_mutated_plans_without_a_panic() {
    let plans: Vec<String> = ["hcsm", "case1_one_arm", "case3_parallel", "parallel"]
        .iter()
        .map(|p| {
            std::fs::read_to_string(
                Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("models/plans/{p}.scxml")),
            )
            .unwrap()
        })
        .collect();
    let strategy = mutated_text(plans, PLAN_TOKENS);
    check("plan loader", 200, 2000, strategy, |text| {
        match parsurg::exec::load_plan_str(&text, Path::new("m.scxml")) {
            Ok(doc) => {
                // What loads can be drawn.
                let _ = parsurg::exec::export::to_dot(&doc);
                let _ = parsurg::exec::export::to_mermaid(&doc);
            }
            Err(errors) => {
                prop_assert!(!errors.0.is_empty());
                prop_assert!(errors.to_string().starts_with("m.scxml:"));
            }
        }
        Ok(())
    });
}

/// The shipped file `relative` (under the checkout).
fn shipped(relative: &str) -> String {
    std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join(relative)).unwrap()
}

/// One of `texts` with one to three stretches cut and replaced by a few characters of `tokens`
/// (a regex), or by one of the values that break numeric code (`nan`, `1e999`, `-0`, ...).
fn mutated_text(texts: Vec<String>, tokens: &'static str) -> impl Strategy<Value = String> {
    let insert = prop_oneof![
        3 => proptest::string::string_regex(tokens).unwrap(),
        1 => prop::sample::select(vec![
            "nan", "inf", "-inf", "1e999", "-1e999", "-0", "0", "1e-320", "99999", "-1",
            "18446744073709551616", "[]", "{}", "\"\"", "[[]]", "true", "\u{e9}", "\"PSM9\"",
        ])
        .prop_map(str::to_owned),
    ];
    (
        prop::sample::select(texts),
        proptest::collection::vec((any::<prop::sample::Index>(), 0..40_usize, insert), 1..4),
    )
        .prop_map(|(text, edits)| {
            let mut text = text.into_bytes();
            for (at, cut, insert) in edits {
                let i = at.index(text.len());
                let end = (i + cut).min(text.len());
                text.splice(i..end, insert.into_bytes());
            }
            String::from_utf8_lossy(&text).into_owned()
        })
}

/// SCXML's punctuation and words, and the guards' operators.
const PLAN_TOKENS: &str = "[<>/=\"a-z!()&|. ]{0,12}";
/// TOML's punctuation, digits and words.
const TOML_TOKENS: &str = "[\\[\\]{}=,.\"'#0-9a-z_ \\-+\n]{0,12}";
/// JSON's (and the dVRK files' comments).
const JSON_TOKENS: &str = "[\\[\\]{}:,.\"0-9a-zA-Z_ \\-+/*\n]{0,12}";

#[test]
fn the_scene_loader_takes_mutated_scenes_without_a_panic() {
    let scenes: Vec<String> = ["debridement", "debridement3", "mts", "mts3"]
        .iter()
        .map(|s| shipped(&format!("models/scenes/{s}.toml")))
        .collect();
    // Named as if beside the shipped scenes, so that arm files resolve as theirs do.
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("models/scenes/mutated.toml");
    check(
        "scene loader",
        201,
        2000,
        mutated_text(scenes, TOML_TOKENS),
        |text| {
            if let Err(e) = parsurg::world::SceneConfig::parse(&text, &path) {
                prop_assert!(e.to_string().contains("mutated.toml"), "{e}");
            }
            Ok(())
        },
    );
}

#[test]
fn the_camera_and_perception_loaders_take_mutated_files_without_a_panic() {
    let camera = vec![shipped("models/ecm.toml")];
    check(
        "camera loader",
        202,
        2000,
        mutated_text(camera, TOML_TOKENS),
        |text| {
            if let Err(e) = parsurg::camera::StereoCamera::from_toml(&text, Path::new("m.toml")) {
                prop_assert!(e.to_string().contains("m.toml"), "{e}");
            }
            Ok(())
        },
    );
    let perception = vec![shipped("models/perception.toml")];
    check(
        "perception loader",
        203,
        2000,
        mutated_text(perception, TOML_TOKENS),
        |text| {
            if let Err(e) = parsurg::camera::PerceptionConfig::from_toml(&text, Path::new("p.toml"))
            {
                prop_assert!(e.to_string().contains("p.toml"), "{e}");
            }
            Ok(())
        },
    );
}

/// The dVRK files as the arm loader finds them: `arm/PSM1.json` naming `kinematic/PSM.json` and
/// `tool/LARGE_NEEDLE_DRIVER_400006.json`; one of the three is mutated per case, and the arm is
/// loaded and its KDL chain built (`Psm::load`).
#[test]
fn the_arm_loader_takes_mutated_dvrk_files_without_a_panic() {
    const FILES: [&str; 3] = [
        "arm/PSM1.json",
        "kinematic/PSM.json",
        "tool/LARGE_NEEDLE_DRIVER_400006.json",
    ];
    let originals: Vec<String> = FILES
        .iter()
        .map(|f| shipped(&format!("models/dvrk/{f}")))
        .collect();
    let dir = tempfile::tempdir().unwrap();
    for sub in ["arm", "kinematic", "tool"] {
        std::fs::create_dir(dir.path().join(sub)).unwrap();
    }
    let to_mutate = originals.clone();
    let strategy = (0..FILES.len()).prop_flat_map(move |which| {
        (
            Just(which),
            mutated_text(vec![to_mutate[which].clone()], JSON_TOKENS),
        )
    });
    let arm_file = dir.path().join(FILES[0]);
    check("arm loader", 204, 2000, strategy, |(which, text)| {
        for (k, file) in FILES.iter().enumerate() {
            let body = if k == which { &text } else { &originals[k] };
            std::fs::write(dir.path().join(file), body).unwrap();
        }
        if let Err(e) = parsurg::kinematics::Psm::load(&arm_file) {
            prop_assert!(e.to_string().contains(".json"), "{e}");
        }
        Ok(())
    });
}
