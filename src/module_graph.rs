//! The layering, checked over the sources (test only): the `use crate::…` / `crate::…` paths and
//! `super::…` imports of every file under `src/` make a graph of top-level modules and one of the
//! wiring's files (`src/trial/`); neither may have a cycle, and the skills may not mention the bus or
//! LCM.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// Every `.rs` file under `dir`, with its path relative to `src/`.
fn sources(src: &Path, dir: &Path, out: &mut Vec<(PathBuf, String)>) {
    let mut entries: Vec<_> = std::fs::read_dir(dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .map(|e| e.unwrap().path())
        .collect();
    entries.sort();
    for path in entries {
        if path.is_dir() {
            sources(src, &path, out);
        } else if path.extension().is_some_and(|x| x == "rs") {
            let text = std::fs::read_to_string(&path).unwrap();
            out.push((path.strip_prefix(src).unwrap().to_path_buf(), text));
        }
    }
}

/// The source text without `//` comments and without `#[cfg(test)]` modules (tests may reach across
/// layers to build their fixtures).
fn code(text: &str) -> String {
    let text = match text.find("#[cfg(test)]\nmod tests") {
        Some(k) => &text[..k],
        None => text,
    };
    text.lines()
        .map(|l| match l.find("//") {
            Some(k) => &l[..k],
            None => l,
        })
        .collect::<Vec<_>>()
        .join("\n")
}

/// The identifiers that follow `prefix` in `code` (`crate::bus::msg` → `bus`).
fn names_after<'a>(code: &'a str, prefix: &str) -> Vec<&'a str> {
    let mut out = Vec::new();
    let mut rest = code;
    while let Some(k) = rest.find(prefix) {
        let before = rest[..k].chars().next_back();
        rest = &rest[k + prefix.len()..];
        if before.is_some_and(|c| c.is_alphanumeric() || c == '_') {
            continue;
        }
        let end = rest
            .find(|c: char| !(c.is_alphanumeric() || c == '_'))
            .unwrap_or(rest.len());
        out.push(&rest[..end]);
    }
    out
}

/// A cycle in `graph`, if any (as the path that closes it).
fn cycle(graph: &BTreeMap<String, BTreeSet<String>>) -> Option<Vec<String>> {
    fn visit(
        node: &str,
        graph: &BTreeMap<String, BTreeSet<String>>,
        path: &mut Vec<String>,
        done: &mut BTreeSet<String>,
    ) -> Option<Vec<String>> {
        if let Some(k) = path.iter().position(|n| n == node) {
            let mut c = path[k..].to_vec();
            c.push(node.to_owned());
            return Some(c);
        }
        if done.contains(node) {
            return None;
        }
        path.push(node.to_owned());
        for next in graph.get(node).into_iter().flatten() {
            if let Some(c) = visit(next, graph, path, done) {
                return Some(c);
            }
        }
        path.pop();
        done.insert(node.to_owned());
        None
    }
    let mut done = BTreeSet::new();
    graph
        .keys()
        .find_map(|n| visit(n, graph, &mut Vec::new(), &mut done))
}

struct Graphs {
    top: BTreeMap<String, BTreeSet<String>>,
    wiring: BTreeMap<String, BTreeSet<String>>,
}

/// The module graphs of the sources in `files` (paths relative to `src/`).
fn graphs(files: &[(PathBuf, String)]) -> Graphs {
    let top_of = |p: &Path| -> String {
        let first = p.components().next().unwrap().as_os_str().to_string_lossy();
        first.trim_end_matches(".rs").to_owned()
    };
    let tops: BTreeSet<String> = files.iter().map(|(p, _)| top_of(p)).collect();
    let wiring_files: BTreeSet<String> = files
        .iter()
        .filter(|(p, _)| p.starts_with("trial") && p.components().count() == 2)
        .map(|(p, _)| p.file_stem().unwrap().to_string_lossy().into_owned())
        .filter(|stem| stem != "mod")
        .collect();
    let mut g = Graphs {
        top: BTreeMap::new(),
        wiring: BTreeMap::new(),
    };
    for (path, text) in files {
        let code = code(text);
        let from = top_of(path);
        if from == "lib" || from == "main" || from == "cli" || from == "module_graph" {
            continue;
        }
        let edges = g.top.entry(from.clone()).or_default();
        for to in names_after(&code, "crate::") {
            if to != from && tops.contains(to) {
                edges.insert(to.to_owned());
            }
        }
        if from == "trial" && path.components().count() == 2 {
            let me = path.file_stem().unwrap().to_string_lossy().into_owned();
            let mut targets: Vec<&str> = names_after(&code, "super::");
            for t in names_after(&code, "crate::trial::") {
                targets.push(t);
            }
            // `use super::{a, b::C}`: the names inside the braces.
            let mut rest = code.as_str();
            while let Some(k) = rest.find("super::{") {
                rest = &rest[k + "super::{".len()..];
                let end = rest.find("};").unwrap_or(rest.len());
                for part in rest[..end].split(',') {
                    targets.push(part.trim().split("::").next().unwrap_or("").trim());
                }
            }
            let edges = g.wiring.entry(me.clone()).or_default();
            for t in targets {
                if t != me && wiring_files.contains(t) {
                    edges.insert(t.to_owned());
                }
            }
        }
    }
    g
}

fn src_files() -> Vec<(PathBuf, String)> {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut files = Vec::new();
    sources(&src, &src, &mut files);
    files
}

#[test]
fn no_cycle_between_top_level_modules_nor_among_the_wiring_files() {
    let g = graphs(&src_files());
    assert!(g.top.contains_key("skills") && g.top.contains_key("trial"));
    assert_eq!(cycle(&g.top), None, "top-level modules: {:#?}", g.top);
    assert!(g.wiring.len() > 5, "{:?}", g.wiring.keys());
    assert_eq!(cycle(&g.wiring), None, "trial/: {:#?}", g.wiring);
}

#[test]
fn the_skills_mention_neither_the_bus_nor_lcm_nor_the_sims_internals() {
    for (path, text) in src_files() {
        if !path.starts_with("skills") {
            continue;
        }
        let lower = text.to_lowercase();
        for banned in [
            "crate::bus",
            "lcm",
            "world::arm",
            "world::sim",
            "simoptions",
        ] {
            assert!(
                !lower.contains(banned),
                "{} mentions `{banned}`",
                path.display()
            );
        }
    }
}

#[test]
fn a_cyclic_import_is_found() {
    let file = |p: &str, t: &str| (PathBuf::from(p), t.to_owned());
    let files = [
        file("trial/run.rs", "use super::lockstep::Lockstep;"),
        file("trial/lockstep.rs", "use super::{inbox, run::TrialError};"),
        file("trial/inbox.rs", "use crate::bus::Lcm;"),
        file("bus/mod.rs", "use crate::world::Sim;"),
        file(
            "world/mod.rs",
            "// use crate::bus::msg;\nuse crate::kinematics::Psm;",
        ),
        file("kinematics/mod.rs", ""),
    ];
    let g = graphs(&files);
    assert_eq!(
        cycle(&g.wiring),
        Some(vec!["lockstep".into(), "run".into(), "lockstep".into()])
    );
    assert_eq!(cycle(&g.top), None, "a commented-out import is no edge");
    let mut files = files.to_vec();
    files[5].1 = "fn f() { crate::bus::x(); }".into();
    assert_eq!(
        cycle(&graphs(&files).top),
        Some(vec![
            "bus".into(),
            "world".into(),
            "kinematics".into(),
            "bus".into()
        ])
    );
}
