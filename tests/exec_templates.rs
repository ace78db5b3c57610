//! The plans in models/plans are templates (`<ps:each-arm>`, placeholders): expanded for PSM1,PSM2
//! each gives the same statechart as the hand-written two-arm file it replaced (kept in
//! tests/data/plans_two_arm/); expanded for three arms the parallel plans load and check (the
//! static deadlock check included) and run to the end against the engine's test double;
//! `parsurg plan generate` prints an expansion that loads as a plain plan.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use parsurg::exec::document::Transition;
use parsurg::exec::fake_skills::{run_fake, FakeScript};
use parsurg::exec::{
    load_plan, load_plan_for, load_plan_str, load_plan_str_for, max_concurrent_moving_arms,
    plan_arms, Arm, Document, Status, TraceStep,
};

use crate::support::parsurg_output;

const PLANS: [&str; 9] = [
    "case1_one_arm",
    "case2_sequential",
    "case3_parallel",
    "hcsm",
    "hcsm_clear",
    "coordinated",
    "caseA_single",
    "caseB_two_arm",
    "parallel",
];
const LIMIT_UTIME: i64 = 3_600 * 1_000_000;

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

fn template(name: &str) -> PathBuf {
    root().join("models/plans").join(format!("{name}.scxml"))
}

fn arms(n: u8) -> Vec<Arm> {
    (1..=n)
        .map(|i| format!("PSM{i}").parse().unwrap())
        .collect()
}

/// Everything the interpreter runs, by state id (positions left out: they are the template's).
fn statechart(doc: &Document) -> Vec<String> {
    let id = |s: usize| doc.states[s].id.clone();
    let transition = |t: &Transition| {
        format!(
            "from {} on {:?} if {:?} = {:?} to {:?} internal {} do {:?}",
            id(t.source),
            t.events,
            t.cond_text,
            t.cond.as_ref().map(|g| format!("{g:?}")),
            t.targets.iter().map(|&s| id(s)).collect::<Vec<_>>(),
            t.internal,
            t.actions
        )
    };
    let mut out = vec![format!("name {:?} task {:?}", doc.name, doc.task)];
    for s in &doc.states {
        out.push(format!(
            "state {} {:?} in {:?} children {:?} initial {:?} entry {:?} exit {:?}",
            s.id,
            s.kind,
            s.parent.map(id),
            s.children.iter().map(|&c| id(c)).collect::<Vec<_>>(),
            s.initial.map(|t| transition(&doc.transitions[t])),
            s.onentry,
            s.onexit
        ));
        for &t in &s.transitions {
            out.push(format!("  {}", transition(&doc.transitions[t])));
        }
    }
    out
}

/// The first difference of two statecharts, if any.
fn difference(a: &[String], b: &[String]) -> Option<String> {
    let at = a.iter().zip(b).position(|(x, y)| x != y);
    match at {
        Some(i) => Some(format!("line {i}:\n  {}\n  {}", a[i], b[i])),
        None if a.len() != b.len() => Some(format!("{} lines against {}", a.len(), b.len())),
        None => None,
    }
}

#[test]
fn no_plan_names_an_arm() {
    for name in PLANS {
        let text = std::fs::read_to_string(template(name)).unwrap();
        assert!(!text.contains("PSM"), "{name} names an arm");
    }
}

#[test]
fn every_template_for_two_arms_is_the_hand_written_two_arm_plan() {
    for name in PLANS {
        let fixture = root()
            .join("tests/data/plans_two_arm")
            .join(format!("{name}.scxml"));
        let old = load_plan(&fixture).unwrap_or_else(|e| panic!("{e}"));
        let new = load_plan_for(&template(name), &arms(2)).unwrap_or_else(|e| panic!("{e}"));
        let (a, b) = (statechart(&old), statechart(&new));
        assert!(a.len() > 20, "{name}: {} lines", a.len());
        if let Some(d) = difference(&a, &b) {
            panic!("{name}: the template for PSM1,PSM2 differs from the two-arm plan at {d}");
        }
    }
}

#[test]
fn the_comparison_sees_a_changed_template() {
    let text = std::fs::read_to_string(template("hcsm")).unwrap();
    let fixture = root().join("tests/data/plans_two_arm/hcsm.scxml");
    let old = statechart(&load_plan(&fixture).unwrap());
    for (from, to, seen) in [
        // The yield waits for the wrong state of the other arm.
        ("In({arm}_holding)", "In({arm}_picking)", "In(PSM2_picking)"),
        // The same fault events in another order.
        (
            "{arms|{arm}.fault} look.fault",
            "look.fault {arms|{arm}.fault}",
            "\"look.fault\", \"PSM1.fault\"",
        ),
    ] {
        let changed = text.replace(from, to);
        assert_ne!(changed, text, "{from}");
        let new = statechart(&load_plan_str(&changed, Path::new("c.scxml")).unwrap());
        let d = difference(&old, &new).expect("the comparison should see the change");
        assert!(d.contains(seen), "{d}");
    }
}

/// The parallel debridement plans and MTS parallel, expanded for three arms: they load and pass
/// the static checks (the coordination deadlock check included), with one region per arm.
#[test]
fn the_parallel_plans_expand_and_check_for_three_arms() {
    for name in [
        "case3_parallel",
        "hcsm",
        "hcsm_clear",
        "coordinated",
        "parallel",
    ] {
        let doc = load_plan_for(&template(name), &arms(3)).unwrap_or_else(|e| panic!("{e}"));
        let named: BTreeSet<Arm> = plan_arms(&doc).into_keys().collect();
        assert_eq!(named, arms(3).into_iter().collect(), "{name}");
        let regions = doc
            .states
            .iter()
            .filter(|s| s.id.starts_with("PSM3"))
            .count();
        assert!(regions > 5, "{name}: {regions} PSM3 states");
    }
    // Every other arm: the coordinated arm goes home while any other arm still has pieces.
    let doc = load_plan_for(&template("coordinated"), &arms(3)).unwrap();
    let conds: Vec<&str> = doc
        .transitions
        .iter()
        .filter_map(|t| t.cond_text.as_deref())
        .filter(|c| c.contains(" or "))
        .collect();
    assert_eq!(
        conds,
        [
            "pieces_left(PSM2) or pieces_left(PSM3)",
            "pieces_left(PSM1) or pieces_left(PSM3)",
            "pieces_left(PSM1) or pieces_left(PSM2)"
        ]
    );
}

#[test]
fn the_deadlock_check_sees_three_arms() {
    // "Some other arm finished" lets an arm stand for good at the bowl while the third still
    // moves there: a deadlock for three arms (for two it is the plan itself).
    // (Without make_way, and with the rule "stay only once every other arm has finished".)
    let text = std::fs::read_to_string(template("coordinated"))
        .unwrap()
        .replace(r#" make_way="home""#, "")
        .replace(
            r#"<transition cond="{others|pieces_left({arm})| or }" target="{arm}_park"/>
            <transition target="{arm}_finished"/>"#,
            r#"<transition cond="{others|In({arm}_finished)| and }" target="{arm}_finished"/>
            <transition target="{arm}_park"/>"#,
        );
    load_plan_str_for(&text, Path::new("strong.scxml"), &arms(3)).unwrap();
    let weak = text.replace("| and }", "| or }");
    assert_ne!(weak, text);
    load_plan_str_for(&weak, Path::new("weak.scxml"), &arms(2)).unwrap();
    let err = load_plan_str_for(&weak, Path::new("weak.scxml"), &arms(3))
        .unwrap_err()
        .to_string();
    assert!(err.contains("deadlock: coordinated PSM"), "{err}");
    assert!(err.starts_with("weak.scxml:"), "{err}");
}

#[test]
fn every_plan_expands_for_one_to_four_arms_where_it_can() {
    for name in PLANS {
        for n in 2..=4 {
            load_plan_for(&template(name), &arms(n))
                .unwrap_or_else(|e| panic!("{name} for {n} arms: {e}"));
        }
    }
    // Case B needs an inserter and a puller.
    let err = load_plan_for(&template("caseB_two_arm"), &arms(1))
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("role `puller` is the 2nd arm, but the plan is expanded for 1 arm(s): PSM1"),
        "{err}"
    );
    for name in [
        "case1_one_arm",
        "caseA_single",
        "case3_parallel",
        "parallel",
    ] {
        load_plan_for(&template(name), &arms(1)).unwrap_or_else(|e| panic!("{name}: {e}"));
    }
}

fn finished(status: &Status) -> bool {
    *status
        == Status::Finished {
            state: "done".into(),
        }
}

/// Three arms against the engine's test double: every piece and throw done, all three moving at
/// once in the parallel plans, one at a time in the sequential one.
#[test]
fn three_arm_expansions_run_to_the_end() {
    let cases: [(&str, u32, u32, usize); 5] = [
        ("case2_sequential", 9, 0, 1),
        ("case3_parallel", 9, 0, 3),
        ("hcsm", 9, 0, 3),
        ("hcsm_clear", 9, 0, 3),
        ("parallel", 0, 9, 3),
    ];
    for (name, pieces, throws, max_moving) in cases {
        let doc = Arc::new(load_plan_for(&template(name), &arms(3)).unwrap());
        for seed in 0..4 {
            let script = FakeScript {
                pieces_total: pieces,
                throws_total: throws,
                jitter_ms: 300,
                seed,
                ..Default::default()
            };
            let r = run_fake(doc.clone(), script, LIMIT_UTIME);
            assert!(r.error.is_none(), "{name}: {:?}", r.error);
            assert!(finished(r.status()), "{name} seed {seed}: {:?}", r.status());
            assert_eq!(r.skills.pieces_delivered(), pieces, "{name} seed {seed}");
            assert_eq!(r.skills.throws_done(), throws, "{name} seed {seed}");
            let max = max_concurrent_moving_arms(r.interpreter.trace());
            assert_eq!(max, max_moving, "{name} seed {seed}");
        }
    }
}

/// The bowl lock among three arms: first come first served, so hcsm_clear never has two arms in the
/// bowl area; when all three close their jaws in the same instant exactly one goes first (the
/// seeded draw), each arm in some trial.
#[test]
fn three_arms_take_the_bowl_in_turn() {
    let script = |seed: u64, jitter_ms: u32| FakeScript {
        pieces_total: 9,
        jitter_ms,
        seed,
        bowl_distance_m: arms(3).into_iter().map(|a| (a, 0.05)).collect(),
        ..Default::default()
    };
    let clear = Arc::new(load_plan_for(&template("hcsm_clear"), &arms(3)).unwrap());
    let hcsm = Arc::new(load_plan_for(&template("hcsm"), &arms(3)).unwrap());
    let mut firsts = BTreeSet::new();
    for seed in 0..12 {
        let r = run_fake(clear.clone(), script(seed, 300), LIMIT_UTIME);
        assert!(
            finished(r.status()),
            "hcsm_clear seed {seed}: {:?}",
            r.status()
        );
        assert_eq!(r.skills.pieces_delivered(), 9, "hcsm_clear seed {seed}");
        assert_eq!(r.skills.max_in_bowl_area, 1, "hcsm_clear seed {seed}");
        // No jitter: the three jaws close in the same instant.
        let r = run_fake(hcsm.clone(), script(seed, 0), LIMIT_UTIME);
        assert!(finished(r.status()), "hcsm seed {seed}: {:?}", r.status());
        assert_eq!(r.skills.pieces_delivered(), 9, "hcsm seed {seed}");
        let granted: Vec<String> = r
            .interpreter
            .trace()
            .iter()
            .filter_map(|e| match &e.step {
                TraceStep::LockGranted { arm, .. } => Some(arm.to_string()),
                _ => None,
            })
            .collect();
        assert_eq!(granted.len(), 9, "hcsm seed {seed}: one grant per piece");
        // The first three grants go to three different arms: the tie's winner, then the others.
        let round: BTreeSet<&String> = granted[..3].iter().collect();
        assert_eq!(round.len(), 3, "hcsm seed {seed}: {granted:?}");
        firsts.insert(granted[0].clone());
    }
    assert_eq!(
        firsts.len(),
        3,
        "every arm wins a tie in some trial: {firsts:?}"
    );
}

#[test]
fn errors_in_a_template_name_its_line_and_column() {
    let text = std::fs::read_to_string(template("case3_parallel")).unwrap();
    let bad = text.replacen("target=\"{arm}_pick\"", "target=\"{arm}_pik\"", 1);
    let line = bad.lines().position(|l| l.contains("_pik")).unwrap() + 1;
    let column = bad
        .lines()
        .nth(line - 1)
        .unwrap()
        .find("{arm}_pik")
        .unwrap()
        + 1;
    let err = load_plan_str_for(&bad, Path::new("t.scxml"), &arms(3)).unwrap_err();
    let messages: Vec<String> = err.0.iter().map(|e| e.to_string()).collect();
    assert_eq!(
        messages,
        (1..=3)
            .map(|i| format!("t.scxml:{line}:{column}: no state has id `PSM{i}_pik`"))
            .collect::<Vec<_>>()
    );
    let same_id = text.replace("id=\"{arm}_pick\"", "id=\"pick\"");
    let err = load_plan_str(&same_id, Path::new("t.scxml"))
        .unwrap_err()
        .to_string();
    assert!(
        err.contains(
            "state id `pick` is the same in every arm's copy of this state: put `{arm}` in it"
        ),
        "{err}"
    );
}

#[test]
fn plan_generate_prints_plain_scxml_that_loads_as_the_template() {
    let hcsm = template("hcsm");
    let out = parsurg_output(&[
        "plan",
        "generate",
        hcsm.to_str().unwrap(),
        "--arms",
        "PSM1,PSM2,PSM3",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8(out.stdout).unwrap();
    assert!(text.starts_with("<?xml"), "{}", &text[..80]);
    assert!(text.contains("Expanded from the template"), "the note");
    let xml = roxmltree::Document::parse(&text).unwrap();
    // No template construct left (comments are copied as written).
    for node in xml.descendants().filter(|n| n.is_element()) {
        assert_ne!(node.tag_name().name(), "each-arm");
        for a in node.attributes() {
            assert!(
                a.name() != "roles" && !a.value().contains(['{', '}']),
                "{a:?}"
            );
        }
    }
    let ps_elements: BTreeSet<&str> = xml
        .descendants()
        .filter(|n| n.tag_name().namespace() == Some(parsurg::exec::PS_NS))
        .map(|n| n.tag_name().name())
        .collect();
    assert_eq!(
        ps_elements,
        ["acquire", "assign", "jaw", "look", "move", "pick", "release"]
            .into_iter()
            .collect()
    );
    let generated = load_plan_str_for(&text, Path::new("g.scxml"), &[]).unwrap();
    let expanded = load_plan_for(&hcsm, &arms(3)).unwrap();
    assert_eq!(statechart(&generated), statechart(&expanded));

    // The default arms are the task's scene's: PSM1,PSM2, the two-arm plan.
    let out = parsurg_output(&["plan", "generate", hcsm.to_str().unwrap()]);
    assert!(out.status.success());
    let text = String::from_utf8(out.stdout).unwrap();
    let old = load_plan(&root().join("tests/data/plans_two_arm/hcsm.scxml")).unwrap();
    let generated = load_plan_str_for(&text, Path::new("g.scxml"), &[]).unwrap();
    assert_eq!(statechart(&generated), statechart(&old));

    // A plan's name serves as `run --plan` takes it; an unknown one is named.
    let out = parsurg_output(&["plan", "generate", "hcsm", "--arms", "PSM1,PSM2,PSM3"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8(out.stdout).unwrap();
    let generated = load_plan_str_for(&text, Path::new("g.scxml"), &[]).unwrap();
    assert_eq!(statechart(&generated), statechart(&expanded));
    let out = parsurg_output(&["plan", "check", "no_such_plan"]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("no_such_plan"));
}

#[test]
fn plan_check_and_export_take_the_arms() {
    let plans: Vec<String> = PLANS
        .iter()
        .map(|n| template(n).display().to_string())
        .collect();
    let mut args = vec!["plan", "check", "--arms", "PSM1,PSM2,PSM3"];
    args.extend(plans.iter().map(String::as_str));
    let out = parsurg_output(&args);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{stdout}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert_eq!(
        stdout.matches(": ok for PSM1,PSM2,PSM3 (").count(),
        9,
        "{stdout}"
    );

    let hcsm = template("hcsm");
    let out = parsurg_output(&[
        "plan",
        "export",
        hcsm.to_str().unwrap(),
        "--arms",
        "PSM1,PSM2,PSM3",
    ]);
    assert!(out.status.success());
    let dot = String::from_utf8(out.stdout).unwrap();
    assert!(
        dot.contains("PSM3_holding") && dot.starts_with("digraph"),
        "{}",
        &dot[..60]
    );

    let out = parsurg_output(&[
        "plan",
        "generate",
        hcsm.to_str().unwrap(),
        "--arms",
        "PSM1,ECM",
    ]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("`ECM` is not an arm"), "{err}");
    assert!(out.stdout.is_empty());

    let out = parsurg_output(&[
        "plan",
        "check",
        hcsm.to_str().unwrap(),
        "--arms",
        "PSM2,PSM2",
    ]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("--arms names PSM2 twice"), "{err}");

    let out = parsurg_output(&[
        "plan",
        "generate",
        template("caseB_two_arm").to_str().unwrap(),
        "--arms",
        "PSM1",
    ]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("caseB_two_arm.scxml:") && err.contains("role `puller`"),
        "{err}"
    );
    assert!(out.stdout.is_empty());
}
