//! The arms a plan names (in actions, `<ps:assign>` lists, locks and guards), and the check that a
//! scene has each of them — a plan naming `PSM9` must be refused before a trial starts, not end in a
//! deadlock.

use std::collections::BTreeMap;

use super::action::{Action, Arm, SkillAction};
use super::document::{Document, SourcePos};
use super::guard::{Guard, NamedGuard};
use super::loader::{PlanError, PlanErrors};

fn action_arms(action: &Action, out: &mut Vec<Arm>) {
    match action {
        Action::Raise { .. } => {}
        Action::Acquire { arm, .. } | Action::Release { arm, .. } => out.push(*arm),
        Action::Skill(SkillAction::Assign { arms, .. } | SkillAction::Schedule { arms })
        | Action::Coordinate { arms, .. } => out.extend(arms),
        Action::Skill(skill) => out.extend(skill.arm()),
    }
}

fn guard_arms(guard: &Guard, out: &mut Vec<Arm>) {
    // Iterative: guards nest at most `MAX_GUARD_NESTING` deep, but a walk needs no stack at all.
    let mut todo = vec![guard];
    while let Some(g) = todo.pop() {
        match g {
            Guard::Const(_) | Guard::In(_) => {}
            Guard::Holds { arm, .. } => out.push(*arm),
            Guard::Named(named) => match named {
                NamedGuard::PiecesLeft(arm)
                | NamedGuard::ThrowsLeft(arm)
                | NamedGuard::BowlFirst(arm)
                | NamedGuard::BowlTurn(arm)
                | NamedGuard::WaitsHome(arm) => out.push(*arm),
                NamedGuard::GraspedTogether => {}
            },
            Guard::Not(inner) => todo.push(inner),
            Guard::And(gs) | Guard::Or(gs) => todo.extend(gs),
        }
    }
}

/// Every arm the plan names, with where it is first named (the state or transition).
pub fn plan_arms(doc: &Document) -> BTreeMap<Arm, SourcePos> {
    let mut first: BTreeMap<Arm, SourcePos> = BTreeMap::new();
    let mut note = |arms: &mut Vec<Arm>, pos: SourcePos| {
        for arm in arms.drain(..) {
            first
                .entry(arm)
                .and_modify(|p| {
                    if (pos.line, pos.column) < (p.line, p.column) {
                        *p = pos;
                    }
                })
                .or_insert(pos);
        }
    };
    let mut arms = Vec::new();
    for s in &doc.states {
        for action in s.onentry.iter().chain(&s.onexit).flatten() {
            action_arms(action, &mut arms);
        }
        note(&mut arms, s.pos);
    }
    for t in &doc.transitions {
        t.actions.iter().for_each(|a| action_arms(a, &mut arms));
        if let Some(g) = &t.cond {
            guard_arms(g, &mut arms);
        }
        note(&mut arms, t.pos);
    }
    first
}

/// Refuses a plan that names arms the scene does not have: one error per missing arm, at the place
/// the plan first names it, listing the scene's arms.
pub fn check_arms<S: AsRef<str>>(
    doc: &Document,
    scene_name: &str,
    scene_arms: &[S],
) -> Result<(), PlanErrors> {
    let has: Vec<&str> = scene_arms.iter().map(AsRef::as_ref).collect();
    let errors: Vec<PlanError> = plan_arms(doc)
        .into_iter()
        .filter(|(arm, _)| !has.contains(&arm.to_string().as_str()))
        .map(|(arm, pos)| PlanError {
            file: doc.file.clone(),
            pos,
            message: format!(
                "arm `{arm}` is not in scene `{scene_name}` (its arms: {})",
                if has.is_empty() {
                    "none".to_owned()
                } else {
                    has.join(", ")
                }
            ),
        })
        .collect();
    if errors.is_empty() {
        Ok(())
    } else {
        Err(PlanErrors(errors))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::Path;

    const PLAN: &str = r#"<scxml xmlns="http://www.w3.org/2005/07/scxml" xmlns:ps="https://parsurg.dev/scxml" version="1.0" datamodel="null">
<state id="a">
  <onentry><ps:assign arms="PSM1 PSM2"/></onentry>
  <transition event="assign.done" cond="pieces_left(PSM3) || holds(bowl, PSM4)" target="b"/>
</state>
<state id="b"><onentry><ps:move arm="PSM9" to="home"/></onentry>
  <transition event="PSM9.arrived" target="done"/></state>
<final id="done"/>
</scxml>"#;

    #[test]
    fn arms_are_found_in_actions_assign_lists_and_guards() {
        let doc = crate::exec::load_plan_str(PLAN, Path::new("p.scxml")).unwrap();
        let arms: Vec<String> = plan_arms(&doc).keys().map(|a| a.to_string()).collect();
        assert_eq!(arms, ["PSM1", "PSM2", "PSM3", "PSM4", "PSM9"]);
    }

    #[test]
    fn missing_arms_are_named_with_the_scenes_arms() {
        let doc = crate::exec::load_plan_str(PLAN, Path::new("p.scxml")).unwrap();
        let err = check_arms(&doc, "debridement", &["PSM1", "PSM2"]).unwrap_err();
        let text = err.to_string();
        assert_eq!(err.0.len(), 3, "{text}");
        assert!(text.contains("p.scxml:6:"), "{text}");
        assert!(
            text.contains("arm `PSM9` is not in scene `debridement` (its arms: PSM1, PSM2)"),
            "{text}"
        );
        assert!(check_arms(&doc, "all", &["PSM1", "PSM2", "PSM3", "PSM4", "PSM9"]).is_ok());
    }
}
