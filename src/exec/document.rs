//! The loaded statechart: states in document order (index 0 is `<scxml>`), transitions, and the
//! tree queries the interpreter needs (ancestors, descendants, LCCA).

use std::path::PathBuf;

use super::action::Action;
use super::guard::Guard;

/// A state's index; indices follow document order (a pre-order walk), so sorting by index is
/// SCXML's entry order and reverse sorting its exit order.
pub type StateIdx = usize;
/// A transition's index in [`Document::transitions`] (document order).
pub type TransitionIdx = usize;

/// Where something sits in its plan file (1-based, as roxmltree reports).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct SourcePos {
    pub line: u32,
    pub column: u32,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StateKind {
    /// The `<scxml>` element itself: never in the configuration.
    Root,
    Atomic,
    Compound,
    Parallel,
    Final,
}

#[derive(Debug, Clone)]
pub struct StateNode {
    pub id: String,
    pub kind: StateKind,
    pub parent: Option<StateIdx>,
    pub children: Vec<StateIdx>,
    /// The default entry of a compound state or the root (from `initial=`, `<initial>`, or the
    /// first child state).
    pub initial: Option<TransitionIdx>,
    /// The state's own transitions in document order (the initial transition is not among them).
    pub transitions: Vec<TransitionIdx>,
    /// One entry per `<onentry>` block.
    pub onentry: Vec<Vec<Action>>,
    pub onexit: Vec<Vec<Action>>,
    pub pos: SourcePos,
}

#[derive(Debug, Clone)]
pub struct Transition {
    pub source: StateIdx,
    /// Event descriptors; empty for an eventless transition.
    pub events: Vec<String>,
    pub cond: Option<Guard>,
    /// The `cond` as written (for drawings).
    pub cond_text: Option<String>,
    pub targets: Vec<StateIdx>,
    /// `type="internal"`: does not exit a compound source when all targets are inside it.
    pub internal: bool,
    pub actions: Vec<Action>,
    pub pos: SourcePos,
}

/// A plan: what `Loader` builds from an SCXML file and the interpreter runs.
#[derive(Debug, Clone)]
pub struct Document {
    pub file: PathBuf,
    /// `<scxml name="..">`.
    pub name: Option<String>,
    /// `ps:task="debridement|mts"`: which task the plan is written for.
    pub task: Option<String>,
    pub states: Vec<StateNode>,
    pub transitions: Vec<Transition>,
}

impl Document {
    pub const ROOT: StateIdx = 0;

    pub fn state(&self, idx: StateIdx) -> &StateNode {
        &self.states[idx]
    }

    /// The state with this id (the root's id is never matched).
    pub fn find(&self, id: &str) -> Option<StateIdx> {
        self.states
            .iter()
            .skip(1)
            .position(|s| s.id == id)
            .map(|i| i + 1)
    }

    pub fn kind(&self, idx: StateIdx) -> StateKind {
        self.states[idx].kind
    }

    /// True if `a` is a proper descendant of `b`.
    pub fn is_descendant(&self, a: StateIdx, b: StateIdx) -> bool {
        let mut cur = self.states[a].parent;
        while let Some(p) = cur {
            if p == b {
                return true;
            }
            cur = self.states[p].parent;
        }
        false
    }

    /// The proper ancestors of `state`, innermost first, stopping before `upto` (or at the root,
    /// included, when `upto` is `None`).
    pub fn proper_ancestors(&self, state: StateIdx, upto: Option<StateIdx>) -> Vec<StateIdx> {
        let mut out = Vec::new();
        let mut cur = self.states[state].parent;
        while let Some(p) = cur {
            if Some(p) == upto {
                break;
            }
            out.push(p);
            cur = self.states[p].parent;
        }
        out
    }

    /// The least common compound ancestor (or the root) of the states (W3C `findLCCA`).
    pub fn lcca(&self, states: &[StateIdx]) -> StateIdx {
        let (head, tail) = states.split_first().expect("findLCCA of no states");
        for anc in self.proper_ancestors(*head, None) {
            if matches!(self.kind(anc), StateKind::Compound | StateKind::Root)
                && tail.iter().all(|s| self.is_descendant(*s, anc))
            {
                return anc;
            }
        }
        Self::ROOT
    }

    /// The transition domain (W3C `getTransitionDomain`); `None` for a targetless transition.
    pub fn transition_domain(&self, t: TransitionIdx) -> Option<StateIdx> {
        let tr = &self.transitions[t];
        if tr.targets.is_empty() {
            return None;
        }
        if tr.internal
            && self.kind(tr.source) == StateKind::Compound
            && tr.targets.iter().all(|s| self.is_descendant(*s, tr.source))
        {
            return Some(tr.source);
        }
        let mut list = vec![tr.source];
        list.extend(&tr.targets);
        Some(self.lcca(&list))
    }

    /// Every action in the document (for checks and drawings).
    pub fn all_actions(&self) -> impl Iterator<Item = &Action> {
        let in_states = self
            .states
            .iter()
            .flat_map(|s| s.onentry.iter().chain(&s.onexit).flatten());
        in_states.chain(self.transitions.iter().flat_map(|t| &t.actions))
    }

    /// The transition's source id, written for people (`scxml` for the root's initial transition).
    pub fn display_id(&self, idx: StateIdx) -> &str {
        if idx == Self::ROOT {
            "scxml"
        } else {
            &self.states[idx].id
        }
    }
}
