//! The plans in models/plans: each loads and checks, runs to `done` against the engine's test
//! double (FakeSkills, not the sim) for several scripted worlds, and keeps its model's promises
//! (FSMs never move two arms at once; hcsm_clear never has two arms in the bowl area). Malformed
//! plans give file:line:column errors.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::Arc;

use parsurg::exec::fake_skills::{run_fake, FakeRun, FakeScript};
use parsurg::exec::{
    load_plan, load_plan_str, max_concurrent_moving_arms, Arm, Document, Status, TraceStep,
};

const DEBRIDEMENT: [&str; 5] = [
    "case1_one_arm",
    "case2_sequential",
    "case3_parallel",
    "hcsm",
    "hcsm_clear",
];
const MTS: [&str; 4] = [
    "caseA_single",
    "caseB_two_arm",
    "parallel",
    "parallel_balanced",
];
const FSM_PLANS: [&str; 4] = [
    "case1_one_arm",
    "case2_sequential",
    "caseA_single",
    "caseB_two_arm",
];
const LIMIT_UTIME: i64 = 3_600 * 1_000_000;

fn plan_path(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("models/plans")
        .join(format!("{name}.scxml"))
}

fn load(name: &str) -> Arc<Document> {
    Arc::new(load_plan(&plan_path(name)).unwrap_or_else(|e| panic!("{e}")))
}

fn run(name: &str, script: FakeScript) -> FakeRun {
    let run = run_fake(load(name), script, LIMIT_UTIME);
    assert!(run.error.is_none(), "{name}: {:?}", run.error);
    assert!(
        !run.timed_out,
        "{name}: timed out in {:?}",
        run.interpreter.active_states()
    );
    run
}

fn debridement(pieces: u32, seed: u64) -> FakeScript {
    FakeScript {
        pieces_total: pieces,
        jitter_ms: 300,
        seed,
        ..Default::default()
    }
}

fn mts(throws: u32, seed: u64) -> FakeScript {
    FakeScript {
        pieces_total: 0,
        throws_total: throws,
        jitter_ms: 300,
        seed,
        ..Default::default()
    }
}

#[test]
fn the_plans_are_there_and_load() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("models/plans");
    let found: BTreeSet<String> = std::fs::read_dir(&dir)
        .unwrap()
        .filter_map(|e| {
            let p = e.unwrap().path();
            (p.extension()? == "scxml")
                .then(|| p.file_stem().unwrap().to_string_lossy().into_owned())
        })
        .collect();
    // `coordinated` and `optimal` need skills that coordinate motions (tests/exec_coordinate.rs,
    // tests/trial_coordinated.rs, tests/trial_optimal.rs).
    let expected: BTreeSet<String> = DEBRIDEMENT
        .iter()
        .chain(&MTS)
        .chain(&["coordinated", "optimal"])
        .map(|s| s.to_string())
        .collect();
    assert_eq!(found, expected);
    for name in DEBRIDEMENT {
        assert_eq!(load(name).task.as_deref(), Some("debridement"), "{name}");
    }
    for name in MTS {
        assert_eq!(load(name).task.as_deref(), Some("mts"), "{name}");
    }
}

#[test]
fn debridement_plans_put_every_piece_in_the_bowl() {
    for name in DEBRIDEMENT {
        for (pieces, seed) in [(2, 1), (4, 2), (6, 3), (8, 4), (6, 5)] {
            let r = run(name, debridement(pieces, seed));
            assert_eq!(
                *r.status(),
                Status::Finished {
                    state: "done".into()
                },
                "{name} seed {seed}: {:?}",
                r.skills.faults
            );
            assert_eq!(r.skills.pieces_delivered(), pieces, "{name} seed {seed}");
        }
    }
}

#[test]
fn mts_plans_complete_every_throw() {
    for name in MTS {
        for (throws, seed) in [(2, 1), (4, 2), (6, 3), (6, 4)] {
            let r = run(name, mts(throws, seed));
            assert_eq!(
                *r.status(),
                Status::Finished {
                    state: "done".into()
                },
                "{name} seed {seed}: {:?}",
                r.skills.faults
            );
            assert_eq!(r.skills.throws_done(), throws, "{name} seed {seed}");
        }
    }
}

#[test]
fn fsm_plans_never_move_two_arms_at_once_and_parallel_plans_do() {
    for (name, seed) in DEBRIDEMENT
        .iter()
        .chain(&MTS)
        .flat_map(|n| (0..5).map(move |s| (n, s)))
    {
        let script = if DEBRIDEMENT.contains(name) {
            debridement(6, seed)
        } else {
            mts(6, seed)
        };
        let r = run(name, script);
        let max = max_concurrent_moving_arms(r.interpreter.trace());
        if FSM_PLANS.contains(name) {
            assert_eq!(max, 1, "{name} seed {seed}: an FSM moves one arm at a time");
        } else {
            assert_eq!(
                max, 2,
                "{name} seed {seed}: a parallel plan should move both arms at once"
            );
        }
    }
}

/// The HCSM that lets go of the bowl only clear of it never has two arms in the bowl area; the one
/// that lets go at the drop (Figs. 4-5) lets the next arm in while the first is still over the bowl,
/// as Case III's uncoordinated arms meet there.
#[test]
fn hcsm_clear_never_has_two_arms_in_the_bowl_area_and_hcsm_and_case_three_do() {
    let (mut hcsm_max, mut case3_max) = (0, 0);
    for seed in 0..8 {
        let r = run("hcsm_clear", debridement(6, seed));
        assert_eq!(r.skills.max_in_bowl_area, 1, "hcsm_clear seed {seed}");
        let max_of = |plan| run(plan, debridement(6, seed)).skills.max_in_bowl_area;
        hcsm_max = hcsm_max.max(max_of("hcsm"));
        case3_max = case3_max.max(max_of("case3_parallel"));
    }
    assert_eq!(
        hcsm_max, 2,
        "the next arm comes in at the drop in some trial"
    );
    assert_eq!(
        case3_max, 2,
        "uncoordinated arms should meet at the bowl in some trial"
    );
}

/// The arm granted the bowl first in a run.
fn first_to_bowl(r: &FakeRun) -> String {
    r.interpreter
        .trace()
        .iter()
        .find_map(|e| match &e.step {
            TraceStep::LockGranted { arm, .. } => Some(arm.to_string()),
            _ => None,
        })
        .expect("someone got the bowl")
}

#[test]
fn hcsm_ties_go_to_the_arm_nearer_the_bowl_then_to_the_seeded_rng() {
    // No jitter: both arms close their jaws in the same instant.
    let tie = |seed: u64, psm1_m: f64, psm2_m: f64| FakeScript {
        pieces_total: 4,
        jitter_ms: 0,
        seed,
        bowl_distance_m: [(Arm::PSM1, psm1_m), (Arm::PSM2, psm2_m)].into(),
        ..Default::default()
    };
    assert_eq!(first_to_bowl(&run("hcsm", tie(0, 0.08, 0.05))), "PSM2");
    assert_eq!(first_to_bowl(&run("hcsm", tie(0, 0.05, 0.08))), "PSM1");
    let winners: BTreeSet<String> = (0..16)
        .map(|seed| first_to_bowl(&run("hcsm", tie(seed, 0.05, 0.05))))
        .collect();
    assert_eq!(
        winners.len(),
        2,
        "equal distances: the seeded RNG should pick each arm sometimes"
    );
    for seed in 0..4 {
        let (a, b) = (
            run("hcsm", tie(seed, 0.05, 0.05)),
            run("hcsm", tie(seed, 0.05, 0.05)),
        );
        assert_eq!(
            a.interpreter.trace(),
            b.interpreter.trace(),
            "seed {seed}: same inputs, same trace"
        );
        assert_eq!(a.skills.pieces_delivered(), 4);
    }
}

#[test]
fn missed_grasps_are_retried_and_faults_end_in_failed() {
    for name in DEBRIDEMENT {
        let misses = [(Arm::PSM1, 0), (Arm::PSM2, 1)].into();
        let r = run(
            name,
            FakeScript {
                misses,
                ..debridement(4, 9)
            },
        );
        assert_eq!(
            *r.status(),
            Status::Finished {
                state: "done".into()
            },
            "{name}"
        );
        assert_eq!(r.skills.pieces_delivered(), 4, "{name}");
    }
    for name in DEBRIDEMENT.iter().chain(&MTS) {
        let base = if DEBRIDEMENT.contains(name) {
            debridement(4, 3)
        } else {
            mts(4, 3)
        };
        let r = run(
            name,
            FakeScript {
                fault: Some((Arm::PSM1, 3)),
                ..base
            },
        );
        assert_eq!(
            *r.status(),
            Status::Finished {
                state: "failed".into()
            },
            "{name}"
        );
    }
}

fn errors_of(text: &str) -> Vec<String> {
    match load_plan_str(text, Path::new("bad.scxml")) {
        Ok(_) => panic!("accepted:\n{text}"),
        Err(e) => e.0.iter().map(|e| e.to_string()).collect(),
    }
}

const HEAD: &str =
    r#"<scxml xmlns="http://www.w3.org/2005/07/scxml" xmlns:ps="https://parsurg.dev/scxml">"#;

#[test]
fn malformed_plans_give_file_line_column_errors() {
    let cases: [(&str, &str); 14] = [
        ("\n  <state id=\"a\"><bogus/></state>", "bad.scxml:2:17: unknown element <bogus> in <state>"),
        ("\n  <state id=\"a\" colour=\"red\"/>", "bad.scxml:2:17: unknown attribute `colour` on <state>"),
        ("\n  <state id=\"a\"><transition target=\"nowhere\"/></state>", "bad.scxml:2:37: no state has id `nowhere`"),
        ("\n  <state id=\"a\"><transition cond=\"pieces_lef(PSM1)\" target=\"a\"/></state>", "bad.scxml:2:35: unknown guard `pieces_lef`"),
        ("\n  <state id=\"a\"><transition cond=\"In(b)\" target=\"a\"/></state>", "bad.scxml:2:35: `In(b)`: no state has id `b`"),
        ("\n  <state id=\"a\"><transition event=\"PSM1.arived\" target=\"a\"/></state>", "bad.scxml:2:17: no action, raise, lock or state of this plan raises an event matching `PSM1.arived`"),
        ("\n  <state id=\"a\"><onentry><ps:move arm=\"PSM7x\" to=\"home\"/></onentry></state>", "bad.scxml:2:40: <ps:move> arm: `PSM7x` is not an arm"),
        ("\n  <state id=\"a\"><onentry><ps:move arm=\"PSM1\" to=\"bowl\"/></onentry></state>", "bad.scxml:2:50: <ps:move> to: `bowl` is not one of above_piece"),
        ("\n  <state id=\"a\"><onentry><ps:fly arm=\"PSM1\"/></onentry></state>", "bad.scxml:2:26: unknown action <ps:fly> in <onentry>"),
        ("\n  <state id=\"a\"/>\n  <state id=\"a\"/>", "bad.scxml:3:14: state id `a` is already used at 2:3"),
        ("\n  <state id=\"a\"><onentry><ps:jaw arm=\"PSM1\"/></onentry></state>", "bad.scxml:2:26: <ps:jaw> needs `to`"),
        ("\n  <state id=\"a\"><final id=\"f\"><transition target=\"a\"/></final></state>", "bad.scxml:2:31: unknown element <transition> in <final>"),
        ("\n  <state id=\"a\"><onentry><ps:assign arms=\"PSM1\" split=\"evenly\"/></onentry></state>", "bad.scxml:2:56: <ps:assign> split: `evenly` is not one of even, balanced"),
        ("\n  <state id=\"a\"><onentry><ps:schedule arms=\"PSM1\" split=\"balanced\"/></onentry></state>", "bad.scxml:2:51: unknown attribute `split` on <ps:schedule>"),
    ];
    for (body, expected) in cases {
        let errors = errors_of(&format!("{HEAD}{body}\n</scxml>"));
        assert!(
            errors.iter().any(|e| e.starts_with(expected)),
            "expected `{expected}`, got {errors:#?}"
        );
    }
    let broken = errors_of(
        "<scxml xmlns=\"http://www.w3.org/2005/07/scxml\">\n  <state id=\"a\">\n</scxml>",
    );
    assert!(
        broken[0].starts_with("bad.scxml:3:1: not well-formed XML"),
        "{broken:?}"
    );
    let wrong_ns = errors_of("<scxml><state id=\"a\"/></scxml>");
    assert!(
        wrong_ns[0].contains("the root element must be <scxml xmlns="),
        "{wrong_ns:?}"
    );
}

#[test]
fn plan_check_and_export_on_the_command_line() {
    let bin = env!("CARGO_BIN_EXE_parsurg");
    let files: Vec<PathBuf> = DEBRIDEMENT
        .iter()
        .chain(&MTS)
        .map(|n| plan_path(n))
        .collect();
    let out = Command::new(bin)
        .args(["plan", "check"])
        .args(&files)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert_eq!(
        String::from_utf8_lossy(&out.stdout)
            .lines()
            .filter(|l| l.contains(": ok for PSM1,PSM2 ("))
            .count(),
        files.len()
    );

    let dir = tempfile::tempdir().unwrap();
    let bad = dir.path().join("bad.scxml");
    std::fs::write(
        &bad,
        format!("{HEAD}\n  <state id=\"a\"><transition target=\"b\"/></state>\n</scxml>"),
    )
    .unwrap();
    let out = Command::new(bin)
        .args(["plan", "check"])
        .arg(&bad)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.starts_with(&format!("{}:2:37: no state has id `b`", bad.display())),
        "{stderr}"
    );

    let out = Command::new(bin)
        .args(["plan", "export", "--format", "dot"])
        .arg(plan_path("hcsm"))
        .output()
        .unwrap();
    let dot = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success());
    assert!(dot.starts_with("digraph \"hcsm\" {"), "{dot}");
    for cluster in [
        "cluster_open_jaws",
        "cluster_collecting",
        "cluster_PSM1_picking",
        "cluster_PSM2_dropping",
    ] {
        assert!(dot.contains(cluster), "{cluster}");
    }
    let out = Command::new(bin)
        .args(["plan", "export", "--format", "mermaid"])
        .arg(plan_path("case3_parallel"))
        .output()
        .unwrap();
    let mermaid = String::from_utf8_lossy(&out.stdout);
    assert!(mermaid.starts_with("stateDiagram-v2\n"), "{mermaid}");
    assert!(mermaid.contains("state arms {"), "{mermaid}");
}
