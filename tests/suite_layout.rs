//! The test binaries' layout: `Cargo.toml` turns off test autodiscovery and lists one binary per area
//! (`tests/suites/*.rs`), so a test file that no suite names would silently never run. This fails then.

use std::collections::BTreeMap;
use std::path::Path;

fn repo() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

/// Every `tests/NAME.rs` with the suites that include it (`#[path = "../NAME.rs"]`).
fn inclusions() -> BTreeMap<String, Vec<String>> {
    let mut found: BTreeMap<String, Vec<String>> = BTreeMap::new();
    for entry in std::fs::read_dir(repo().join("tests")).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_some_and(|e| e == "rs") {
            found.insert(
                path.file_stem().unwrap().to_string_lossy().into(),
                Vec::new(),
            );
        }
    }
    for entry in std::fs::read_dir(repo().join("tests/suites")).unwrap() {
        let path = entry.unwrap().path();
        let suite = path.file_stem().unwrap().to_string_lossy().to_string();
        for line in std::fs::read_to_string(&path).unwrap().lines() {
            if let Some(rest) = line.trim().strip_prefix("#[path = \"../") {
                let name = rest.trim_end_matches(".rs\"]").to_string();
                if name.starts_with("support/") {
                    continue; // the shared helpers: every suite includes them
                }
                found.entry(name).or_default().push(suite.clone());
            }
        }
    }
    found
}

#[test]
fn every_test_file_is_in_exactly_one_test_binary() {
    let wrong: Vec<_> = inclusions()
        .into_iter()
        .filter(|(_, suites)| suites.len() != 1)
        .collect();
    assert!(
        wrong.is_empty(),
        "each tests/*.rs must be a module of exactly one tests/suites/*.rs (add it there): {wrong:?}"
    );
}

#[test]
fn every_suite_is_a_test_binary_in_cargo_toml() {
    let manifest = std::fs::read_to_string(repo().join("Cargo.toml")).unwrap();
    assert!(manifest.contains("autotests = false"));
    for entry in std::fs::read_dir(repo().join("tests/suites")).unwrap() {
        let path = entry.unwrap().path();
        let rel = format!(
            "path = \"tests/suites/{}\"",
            path.file_name().unwrap().to_string_lossy()
        );
        assert!(
            manifest.contains(&rel),
            "Cargo.toml has no [[test]] with {rel}"
        );
    }
}
