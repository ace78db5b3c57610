//! Which arms a plan can still move, read from the statechart alone: for the run, whether a
//! coordinated arm has finished (no motion of it can ever start again from the active
//! configuration, so its standing volume is held for good); for `parsurg plan check`, the static
//! deadlock of coordinated plans (an arm that can finish standing at a place every arm shares —
//! the bowl — where another coordinated arm moves: once it has finished there, that motion's
//! reservation can never be granted).
//!
//! Guards are not evaluated (but for `In(final state)`, which pins another region where it is): a
//! transition counts if it exists. Both answers are therefore
//! conservative in the safe direction for their use: an arm is declared finished only when no
//! transition at all can lead to a motion of it, and the static check reports every path on which
//! an arm's last move can end at the shared place.

use std::collections::{BTreeSet, VecDeque};

use super::action::{Action, Arm, MoveTarget, SkillAction};
use super::document::{Document, SourcePos, StateIdx, StateKind, TransitionIdx};
use super::guard::Guard;

/// A set of arms as bits (bit n: `PSMn`).
type Arms = u16;

fn bit(arm: Arm) -> Arms {
    1 << arm.number()
}

fn motion_arms(actions: &[Action]) -> Arms {
    actions
        .iter()
        .filter_map(|a| match a {
            Action::Skill(s) if s.is_motion() => s.arm().map(bit),
            _ => None,
        })
        .fold(0, |m, b| m | b)
}

/// Per state, the arms a motion of which can start once the state is entered (its own and its
/// descendants' entry and exit actions, and everything their transitions lead to).
#[derive(Debug, Clone)]
pub struct MotionReach {
    /// R(s): the arms that may move from entering `s` on.
    entered: Vec<Arms>,
    /// What an active state adds by itself: its exit actions and what its own transitions lead to.
    leaving: Vec<Arms>,
}

impl MotionReach {
    pub fn new(doc: &Document) -> Self {
        let n = doc.states.len();
        let local: Vec<Arms> = doc
            .states
            .iter()
            .map(|s| {
                let mut m = 0;
                for block in s.onentry.iter().chain(&s.onexit) {
                    m |= motion_arms(block);
                }
                if let Some(init) = s.initial {
                    m |= motion_arms(&doc.transitions[init].actions);
                }
                m
            })
            .collect();
        let mut reach = Self {
            entered: local.clone(),
            leaving: vec![0; n],
        };
        // R grows monotonically; a fixpoint in at most (states × arms) rounds, a few in practice.
        loop {
            let mut changed = false;
            for s in (0..n).rev() {
                let mut m = local[s];
                for &c in &doc.state(s).children {
                    m |= reach.entered[c];
                }
                for &t in &doc.state(s).transitions {
                    m |= reach.through(doc, t);
                }
                if m != reach.entered[s] {
                    reach.entered[s] = m;
                    changed = true;
                }
            }
            if !changed {
                break;
            }
        }
        for s in 0..n {
            let node = doc.state(s);
            let mut m = node.onexit.iter().fold(0, |m, b| m | motion_arms(b));
            for &t in &node.transitions {
                m |= reach.through(doc, t);
            }
            reach.leaving[s] = m;
        }
        reach
    }

    /// The arms that may move once transition `t` is taken: its actions, the states it enters and
    /// (for a parallel ancestor it enters) the other regions.
    fn through(&self, doc: &Document, t: TransitionIdx) -> Arms {
        let tr = &doc.transitions[t];
        let mut m = motion_arms(&tr.actions);
        let domain = doc.transition_domain(t);
        for &target in &tr.targets {
            m |= self.entered[target];
            for anc in doc.proper_ancestors(target, domain) {
                if doc.kind(anc) == StateKind::Parallel {
                    m |= self.entered[anc];
                } else if anc != Document::ROOT {
                    m |= doc
                        .state(anc)
                        .onentry
                        .iter()
                        .fold(0, |m, b| m | motion_arms(b));
                }
            }
        }
        m
    }

    /// The arms a motion of which may still start from the configuration `active`.
    pub fn may_move(&self, active: impl IntoIterator<Item = StateIdx>) -> BTreeSet<Arm> {
        let m = active
            .into_iter()
            .fold(0, |m, s| m | self.leaving.get(s).copied().unwrap_or(0));
        (1..=9u8)
            .filter(|n| m & (1 << n) != 0)
            .filter_map(|n| format!("PSM{n}").parse().ok())
            .collect()
    }

    /// The arms that may move while atomic state `z` and its ancestors are active (z's own entry
    /// actions have run).
    fn chain(&self, doc: &Document, z: StateIdx) -> Arms {
        std::iter::once(z)
            .chain(doc.proper_ancestors(z, None))
            .fold(0, |m, s| m | self.leaving[s])
    }
}

/// The atomic states entered by default when `s` is entered (all regions of a parallel state).
fn entry_atoms(doc: &Document, s: StateIdx, out: &mut Vec<StateIdx>) {
    let node = doc.state(s);
    match node.kind {
        StateKind::Compound | StateKind::Root => {
            if let Some(init) = node.initial {
                for &t in &doc.transitions[init].targets {
                    entry_atoms(doc, t, out);
                }
            }
        }
        StateKind::Parallel => {
            for &c in &node.children {
                entry_atoms(doc, c, out);
            }
        }
        StateKind::Atomic | StateKind::Final => out.push(s),
    }
}

/// Moves to `to` of `arm` anywhere in the plan: (state whose entry holds it, or the transition's
/// first target, and where it is written).
fn moves(doc: &Document, arm: Arm, to: MoveTarget) -> Vec<(StateIdx, SourcePos)> {
    let is = |a: &Action| matches!(a, Action::Skill(SkillAction::Move { arm: m, to: t }) if *m == arm && *t == to);
    let mut out = Vec::new();
    for (i, s) in doc.states.iter().enumerate() {
        if s.onentry.iter().flatten().any(is) {
            out.push((i, s.pos));
        }
    }
    for t in &doc.transitions {
        if let (true, Some(&first)) = (t.actions.iter().any(is), t.targets.first()) {
            out.push((first, t.pos));
        }
    }
    out
}

fn moves_arm(actions: &[Action], arm: Arm) -> bool {
    actions
        .iter()
        .any(|a| matches!(a, Action::Skill(SkillAction::Move { arm: m, .. }) if *m == arm))
}

/// The arms that may move while atomic state `z` is active: its chain's, and those of the other
/// regions of each parallel state around it — active in some unknown state of theirs, unless the
/// transition into `z` required `In(x)` of a final state `x` in that region (then the region
/// stays there: only `x`'s and its ancestors' transitions in the region count).
fn concurrent(doc: &Document, reach: &MotionReach, z: StateIdx, pinned: &[StateIdx]) -> Arms {
    let mut m = reach.chain(doc, z);
    let mut inner = z;
    for anc in doc.proper_ancestors(z, None) {
        if doc.kind(anc) == StateKind::Parallel {
            for &c in &doc.state(anc).children {
                if c == inner {
                    continue;
                }
                let pin = pinned.iter().find(|&&x| {
                    doc.kind(x) == StateKind::Final && (x == c || doc.is_descendant(x, c))
                });
                m |= match pin {
                    Some(&x) => std::iter::once(x)
                        .chain(doc.proper_ancestors(x, Some(anc)))
                        .fold(0, |m, s| m | reach.leaving[s]),
                    None => reach.entered[c],
                };
            }
        }
        inner = anc;
    }
    m
}

/// The states a transition's guard requires active (`In(x)`, alone or in a conjunction).
fn required_states(guard: Option<&Guard>) -> Vec<StateIdx> {
    match guard {
        Some(Guard::In(x)) => vec![*x],
        Some(Guard::And(gs)) => gs.iter().flat_map(|g| required_states(Some(g))).collect(),
        _ => Vec::new(),
    }
}

/// Whether, after `arm`'s move in the entry of `from`, a path without another move of that arm
/// reaches an atomic state from which it can never move again while `other` still may.
fn can_finish_after(
    doc: &Document,
    reach: &MotionReach,
    arm: Arm,
    other: Arm,
    from: StateIdx,
) -> bool {
    let mut start = Vec::new();
    entry_atoms(doc, from, &mut start);
    let mut seen: BTreeSet<(StateIdx, Vec<StateIdx>)> =
        start.iter().map(|&z| (z, Vec::new())).collect();
    let mut todo: VecDeque<(StateIdx, Vec<StateIdx>)> = seen.iter().cloned().collect();
    while let Some((z, pinned)) = todo.pop_front() {
        if reach.chain(doc, z) & bit(arm) == 0 {
            if concurrent(doc, reach, z, &pinned) & bit(other) != 0 {
                return true;
            }
            continue;
        }
        for s in std::iter::once(z).chain(doc.proper_ancestors(z, Some(Document::ROOT))) {
            for &t in &doc.state(s).transitions {
                let tr = &doc.transitions[t];
                if moves_arm(&tr.actions, arm) {
                    continue;
                }
                let pinned = required_states(tr.cond.as_ref());
                for &target in &tr.targets {
                    let mut atoms = Vec::new();
                    entry_atoms(doc, target, &mut atoms);
                    for a in atoms {
                        let moves_again = doc.state(a).onentry.iter().any(|b| moves_arm(b, arm));
                        if !moves_again && seen.insert((a, pinned.clone())) {
                            todo.push_back((a, pinned.clone()));
                        }
                    }
                }
            }
        }
    }
    false
}

/// The places every arm shares (those over the bowl): a coordinated arm that finishes standing
/// there keeps the others out for good.
const SHARED_TARGETS: [MoveTarget; 2] = MoveTarget::OVER_BOWL;

/// The arms named by the plan's `<ps:coordinate>` actions.
pub fn coordinated_arms(doc: &Document) -> BTreeSet<Arm> {
    doc.all_actions()
        .filter_map(|a| match a {
            Action::Coordinate { arms, .. } => Some(arms.iter().copied()),
            _ => None,
        })
        .flatten()
        .collect()
}

/// The coordinated arms that make way once finished (`<ps:coordinate make_way="..">`).
fn arms_making_way(doc: &Document) -> BTreeSet<Arm> {
    doc.all_actions()
        .filter_map(|a| match a {
            Action::Coordinate {
                arms,
                make_way: Some(_),
                ..
            } => Some(arms.iter().copied()),
            _ => None,
        })
        .flatten()
        .collect()
}

/// The static deadlocks of a coordinated plan, each at the move that can leave an arm standing
/// for good where another coordinated arm moves (an arm that makes way once finished never does).
pub fn coordination_deadlocks(doc: &Document) -> Vec<(SourcePos, String)> {
    let arms = coordinated_arms(doc);
    if arms.len() < 2 {
        return Vec::new();
    }
    let making_way = arms_making_way(doc);
    let reach = MotionReach::new(doc);
    let mut out = Vec::new();
    for to in SHARED_TARGETS {
        let target = serde_json::to_value(to)
            .ok()
            .and_then(|v| v.as_str().map(str::to_owned))
            .unwrap_or_default();
        for &a in arms.difference(&making_way) {
            for (state, pos) in moves(doc, a, to) {
                for &b in arms.iter().filter(|&&b| b != a) {
                    if !can_finish_after(doc, &reach, a, b, state) {
                        continue;
                    }
                    let Some((other, _)) = moves(doc, b, to).into_iter().next() else {
                        continue;
                    };
                    out.push((
                        pos,
                        format!(
                            "deadlock: coordinated {a} can finish standing at `{target}` (its last move, \
                             in state `{}`) where coordinated {b} moves (`move {b} {target}` in state \
                             `{}`): once {a} has finished there, that motion can never be granted; \
                             move {a} away (e.g. `home`) before its final state, or let finished \
                             arms make way (`<ps:coordinate make_way=\"home\">`)",
                            doc.display_id(state),
                            doc.display_id(other)
                        ),
                    ));
                }
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::exec::load_plan_str;
    use std::path::Path;

    fn plan(body: &str, coordinate: &str) -> String {
        format!(
            r#"<scxml xmlns="http://www.w3.org/2005/07/scxml" xmlns:ps="https://parsurg.dev/scxml"
                version="1.0" datamodel="null" initial="task">
              <state id="task" initial="arms">
                <onentry>{coordinate}</onentry>
                <parallel id="arms">
                  <transition event="done.state.arms" target="done"/>
                  {body}
                </parallel>
              </state>
              <final id="done"/>
            </scxml>"#
        )
    }

    fn region(arm: &str, last: &str) -> String {
        format!(
            r#"<state id="{arm}" initial="{arm}_go">
                 <state id="{arm}_go">
                   <onentry><ps:move arm="{arm}" to="above_bowl"/></onentry>
                   <transition event="{arm}.arrived" target="{arm}_drop"/>
                 </state>
                 <state id="{arm}_drop">
                   <onentry><ps:jaw arm="{arm}" to="open"/></onentry>
                   <transition event="{arm}.opened" target="{arm}_{last}"/>
                 </state>
                 <state id="{arm}_leave">
                   <onentry><ps:move arm="{arm}" to="home"/></onentry>
                   <transition event="{arm}.arrived" target="{arm}_end"/>
                 </state>
                 <final id="{arm}_end"/>
               </state>"#
        )
    }

    #[test]
    fn arms_that_finish_in_the_bowl_are_a_static_deadlock_naming_both() {
        let text = plan(
            &(region("PSM1", "end") + &region("PSM2", "end")),
            r#"<ps:coordinate arms="PSM1 PSM2"/>"#,
        );
        let err = load_plan_str(&text, Path::new("x.scxml")).unwrap_err();
        let msgs: Vec<String> = err.0.iter().map(|e| e.message.clone()).collect();
        assert_eq!(msgs.len(), 2, "{msgs:?}");
        assert!(msgs[0].contains("coordinated PSM1 can finish standing at `above_bowl`"));
        assert!(msgs[0].contains("`move PSM2 above_bowl` in state `PSM2_go`"));
        assert!(msgs[1].contains("coordinated PSM2 can finish"));
        // Leaving the bowl before the final state, or not coordinating, is fine.
        let ok = plan(
            &(region("PSM1", "leave") + &region("PSM2", "leave")),
            r#"<ps:coordinate arms="PSM1 PSM2"/>"#,
        );
        load_plan_str(&ok, Path::new("x.scxml")).unwrap();
        let free = plan(&(region("PSM1", "end") + &region("PSM2", "end")), "");
        load_plan_str(&free, Path::new("x.scxml")).unwrap();
        // Arms that make way once finished never stand in the way for good.
        let making_way = plan(
            &(region("PSM1", "end") + &region("PSM2", "end")),
            r#"<ps:coordinate arms="PSM1 PSM2" make_way="home"/>"#,
        );
        load_plan_str(&making_way, Path::new("x.scxml")).unwrap();
        // Only the arms named with make_way.
        let one = plan(
            &(region("PSM1", "end") + &region("PSM2", "end")),
            r#"<ps:coordinate arms="PSM1 PSM2"/><ps:coordinate arms="PSM1" make_way="home"/>"#,
        );
        let err = load_plan_str(&one, Path::new("x.scxml")).unwrap_err();
        assert_eq!(err.0.len(), 1, "{:?}", err.0);
        assert!(err.0[0].message.contains("coordinated PSM2 can finish"));
        // Staying at the bowl only once the other arm has finished is fine too.
        let last = |arm: &str, other: &str| {
            region(arm, "leave").replace(
                &format!(r#"<transition event="{arm}.opened" target="{arm}_leave"/>"#),
                &format!(
                    r#"<transition event="{arm}.opened" cond="In({other}_end)" target="{arm}_end"/>
                       <transition event="{arm}.opened" target="{arm}_leave"/>"#
                ),
            )
        };
        let skip = plan(
            &(last("PSM1", "PSM2") + &last("PSM2", "PSM1")),
            r#"<ps:coordinate arms="PSM1 PSM2"/>"#,
        );
        assert!(skip.contains("cond=\"In(PSM2_end)\""));
        load_plan_str(&skip, Path::new("x.scxml")).unwrap();
    }

    #[test]
    fn an_arm_may_move_until_its_region_is_final() {
        let text = plan(
            &(region("PSM1", "leave") + &region("PSM2", "leave")),
            r#"<ps:coordinate arms="PSM1 PSM2"/>"#,
        );
        let doc = load_plan_str(&text, Path::new("x.scxml")).unwrap();
        let reach = MotionReach::new(&doc);
        let ids =
            |ids: &[&str]| -> Vec<StateIdx> { ids.iter().map(|i| doc.find(i).unwrap()).collect() };
        let both = reach.may_move(ids(&[
            "task",
            "arms",
            "PSM1",
            "PSM1_drop",
            "PSM2",
            "PSM2_end",
        ]));
        assert_eq!(both.into_iter().collect::<Vec<_>>(), [Arm::PSM1]);
        let none = reach.may_move(ids(&[
            "task", "arms", "PSM1", "PSM1_end", "PSM2", "PSM2_end",
        ]));
        assert!(none.is_empty());
    }
}
