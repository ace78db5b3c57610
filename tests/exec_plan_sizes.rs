//! Plans of any size: 10,000 to 100,000 states load, check and draw (no stack a file can exhaust,
//! no quadratic check); nesting past the stated limit is a clear error at load, never an abort. No
//! timing is asserted here: `cargo bench --bench exec -- plan_check` measures.

mod plan_gen;

use std::path::Path;
use std::process::Output;
use std::sync::Arc;

use parsurg::exec::fake_skills::{run_fake, FakeScript};
use parsurg::exec::loader::MAX_NESTING;
use parsurg::exec::{export, load_plan_str, Status};

use crate::support::parsurg;

fn plan_cli(dir: &Path, name: &str, text: &str, args: &[&str]) -> Output {
    let path = dir.join(name);
    std::fs::write(&path, text).unwrap();
    parsurg()
        .args(["plan"])
        .args(args)
        .arg(&path)
        .output()
        .unwrap()
}

#[test]
fn flat_plans_of_10k_50k_and_100k_states_check_and_export() {
    let dir = tempfile::tempdir().unwrap();
    for n in [10_000, 50_000, 100_000] {
        let text = plan_gen::flat_chain(n);
        let out = plan_cli(dir.path(), "flat.scxml", &text, &["check"]);
        let stdout = String::from_utf8_lossy(&out.stdout);
        assert!(
            out.status.success(),
            "{n}: {:?} {}",
            out.status,
            String::from_utf8_lossy(&out.stderr)
        );
        assert!(
            stdout.contains(&format!("ok ({} states", n + 1)),
            "{stdout}"
        );
        for format in ["dot", "mermaid"] {
            let out = plan_cli(
                dir.path(),
                "flat.scxml",
                &text,
                &["export", "--format", format],
            );
            assert!(out.status.success(), "{n} {format}: {:?}", out.status);
            let drawn = String::from_utf8_lossy(&out.stdout);
            assert!(drawn.contains(&format!("s{}", n - 1)), "{n} {format}");
        }
    }
}

#[test]
fn a_flat_plan_of_10k_states_runs_to_its_end() {
    let doc = load_plan_str(&plan_gen::flat_chain(10_000), Path::new("flat.scxml")).unwrap();
    let run = run_fake(Arc::new(doc), FakeScript::default(), i64::MAX);
    assert!(run.error.is_none(), "{:?}", run.error);
    assert_eq!(
        *run.status(),
        Status::Finished {
            state: "done".into()
        }
    );
}

#[test]
fn nesting_up_to_the_limit_loads_draws_and_runs() {
    let depth = MAX_NESTING - 4;
    let doc = load_plan_str(&plan_gen::nested(depth), Path::new("deep.scxml")).unwrap();
    assert_eq!(
        doc.states.len(),
        depth + 3,
        "root, the levels, leaf and done"
    );
    assert!(export::to_dot(&doc).contains("leaf"));
    assert!(export::to_mermaid(&doc).contains("leaf"));
    let run = run_fake(Arc::new(doc), FakeScript::default(), i64::MAX);
    assert!(run.error.is_none(), "{:?}", run.error);
    assert_eq!(
        *run.status(),
        Status::Finished {
            state: "done".into()
        }
    );
}

#[test]
fn nesting_past_the_limit_is_an_error_at_load_naming_the_element() {
    let err =
        load_plan_str(&plan_gen::nested(MAX_NESTING - 3), Path::new("deep.scxml")).unwrap_err();
    let text = err.to_string();
    assert!(text.starts_with("deep.scxml:"), "{text}");
    assert!(
        text.contains(&format!("at most {MAX_NESTING} deep")),
        "{text}"
    );
    let dir = tempfile::tempdir().unwrap();
    for n in [10_000, 50_000, 100_000] {
        let text = plan_gen::nested(n);
        for args in [&["check"][..], &["export"][..]] {
            let out = plan_cli(dir.path(), "nested.scxml", &text, args);
            assert_eq!(out.status.code(), Some(1), "{n} {args:?}: {:?}", out.status);
            let stderr = String::from_utf8_lossy(&out.stderr);
            assert!(stderr.contains("nested.scxml:"), "{stderr}");
            assert!(
                stderr.contains(&format!("at most {MAX_NESTING} deep")),
                "{stderr}"
            );
        }
    }
}

#[test]
fn a_guard_nested_past_its_limit_is_an_error_not_an_abort() {
    let ok = plan_gen::deep_guard_plan(parsurg::exec::guard::MAX_GUARD_NESTING);
    assert!(load_plan_str(&ok, Path::new("g.scxml")).is_ok());
    let dir = tempfile::tempdir().unwrap();
    let out = plan_cli(
        dir.path(),
        "g.scxml",
        &plan_gen::deep_guard_plan(200_000),
        &["check"],
    );
    assert_eq!(out.status.code(), Some(1), "{:?}", out.status);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("g.scxml:") && stderr.contains("more than 64 deep"),
        "{stderr}"
    );
}

const PSM9_PLAN: &str = r#"<scxml xmlns="http://www.w3.org/2005/07/scxml" xmlns:ps="https://parsurg.dev/scxml" version="1.0" datamodel="null" ps:task="debridement">
<state id="a"><onentry><ps:jaw arm="PSM9" to="open"/></onentry>
  <transition event="PSM9.opened" target="done"/></state>
<final id="done"/>
</scxml>
"#;

#[test]
fn plan_check_with_a_scene_refuses_arms_the_scene_lacks_naming_them() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("psm9.scxml");
    std::fs::write(&path, PSM9_PLAN).unwrap();
    let plain = parsurg()
        .args(["plan", "check"])
        .arg(&path)
        .output()
        .unwrap();
    assert!(
        plain.status.success(),
        "without a scene the plan is well formed"
    );
    let out = parsurg()
        .args(["plan", "check", "--scene", "debridement"])
        .arg(&path)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("psm9.scxml:2:")
            && stderr.contains("arm `PSM9` is not in scene `debridement` (its arms: PSM1, PSM2)"),
        "{stderr}"
    );
    let hcsm = Path::new(env!("CARGO_MANIFEST_DIR")).join("models/plans/hcsm.scxml");
    let ok = parsurg()
        .args(["plan", "check", "--scene", "debridement"])
        .arg(&hcsm)
        .output()
        .unwrap();
    assert!(
        ok.status.success(),
        "{}",
        String::from_utf8_lossy(&ok.stderr)
    );
}

#[test]
fn run_refuses_a_plan_naming_an_arm_the_scene_lacks_before_the_first_tick() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("psm9.scxml");
    std::fs::write(&path, PSM9_PLAN).unwrap();
    let out = parsurg()
        .args(["run", "debridement", "--seed", "1", "--plan"])
        .arg(&path)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("arm `PSM9` is not in scene `debridement`"),
        "{stderr}"
    );
    assert!(out.stdout.is_empty(), "no summary: no trial ran");
}
