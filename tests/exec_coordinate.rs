//! `<ps:coordinate>` in the plan language: checked by `parsurg plan check` (a plan whose arms can
//! finish standing in the bowl where the other still goes is a deadlock naming arms and motions),
//! drawn by `plan export`, and refused by skills that cannot coordinate.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::Arc;

use parsurg::exec::fake_skills::{run_fake, FakeScript};
use parsurg::exec::{load_plan, load_plan_str, ExecError};

fn plan_path(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("models/plans/{name}.scxml"))
}

/// Case III's regions with coordination where an arm can finish at the bowl, but finished arms
/// do not make way (`coordinated` without `make_way`).
fn finishing_in_the_bowl() -> String {
    let text = std::fs::read_to_string(plan_path("coordinated")).unwrap();
    let stays = text.replace(r#" make_way="home""#, "");
    assert_ne!(stays, text);
    stays
}

#[test]
fn plan_check_reports_arms_that_can_finish_in_the_bowl_as_a_deadlock() {
    let bin = env!("CARGO_BIN_EXE_parsurg");
    let dir = tempfile::tempdir().unwrap();
    let bad = dir.path().join("stays.scxml");
    std::fs::write(&bad, finishing_in_the_bowl()).unwrap();
    let out = Command::new(bin)
        .args(["plan", "check"])
        .arg(&bad)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    let stderr = String::from_utf8_lossy(&out.stderr);
    let lines: Vec<&str> = stderr.lines().collect();
    assert_eq!(lines.len(), 2, "{stderr}");
    assert!(
        lines[0].starts_with(&format!("{}:", bad.display()))
            && lines[0].contains(
                "deadlock: coordinated PSM1 can finish standing at `above_bowl_own_side` (its last move, in state \
                 `PSM1_to_bowl`) where coordinated PSM2 moves (`move PSM2 above_bowl_own_side` in state `PSM2_to_bowl`)"
            ),
        "{stderr}"
    );
    assert!(lines[1].contains("coordinated PSM2 can finish"), "{stderr}");
    // Without <ps:coordinate> the same plan is Case III: no reservation, nothing to deadlock.
    let free = finishing_in_the_bowl().replace(
        r#"<ps:coordinate arms="{arms}" yield="clear_of_bowl"/>"#,
        "",
    );
    load_plan_str(&free, Path::new("free.scxml")).unwrap();

    let out = Command::new(bin)
        .args(["plan", "check"])
        .arg(plan_path("coordinated"))
        .output()
        .unwrap();
    assert!(out.status.success(), "{out:?}");
}

#[test]
fn coordination_is_drawn_and_refused_by_skills_that_cannot_coordinate() {
    let out = Command::new(env!("CARGO_BIN_EXE_parsurg"))
        .args(["plan", "export", "--format", "mermaid"])
        .arg(plan_path("coordinated"))
        .output()
        .unwrap();
    assert!(out.status.success());
    assert!(String::from_utf8_lossy(&out.stdout).contains("coordinate PSM1 PSM2"));

    let doc = Arc::new(load_plan(&plan_path("coordinated")).unwrap());
    let run = run_fake(doc, FakeScript::default(), 3_600_000_000);
    let err = run.error;
    match err {
        Some(ExecError::Coordinate { state, source }) => {
            assert_eq!(state, "arms");
            assert!(source.message.contains("cannot coordinate"), "{source}");
        }
        other => panic!("{other:?}"),
    }
}
