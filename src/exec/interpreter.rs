//! The statechart interpreter: W3C SCXML's algorithm (entry and exit sets, LCCA, conflicts resolved in
//! document order, run-to-completion macrosteps) over a [`Document`], with locks, skills and a trace.

use std::collections::{BTreeMap, BTreeSet, VecDeque};
use std::sync::Arc;

use serde::Serialize;

use super::action::{Action, Outcome, SkillAction};
use super::document::{Document, StateIdx, StateKind, TransitionIdx};
use super::event::{any_matches, is_valid_event_name};
use super::guard::Guard;
use super::locks::{LockChange, LockError, Locks};
use super::reach::MotionReach;
use super::skills::{ActionId, SkillError, Skills};
use super::trace::{TraceEntry, TraceStep};

/// Microsteps allowed in one macrostep before the run is declared a livelock (eventless loops).
pub const MAX_MICROSTEPS: usize = 10_000;

/// Where a run stands.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
#[serde(tag = "status", rename_all = "snake_case")]
pub enum Status {
    NotStarted,
    Running,
    /// A top-level `<final>` was entered (by convention `done` is success, `failed` failure).
    Finished {
        state: String,
    },
    /// No enabled transition, no pending action, no queued event: nothing can ever happen.
    Deadlock {
        active: Vec<String>,
    },
    /// The run stopped on an error (see the `ExecError` returned then).
    Stopped {
        reason: String,
    },
}

#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ExecError {
    #[error("the plan is not running (status {status:?})")]
    NotRunning { status: Status },
    #[error("action {id} is not pending (never started, or already completed)")]
    UnknownAction { id: ActionId },
    #[error("action {id} (`{action}`) cannot end with {outcome:?}")]
    BadOutcome {
        id: ActionId,
        action: String,
        outcome: Outcome,
    },
    #[error("`{event}` is not an event name")]
    BadEvent { event: String },
    #[error("guard `{guard}` could not be decided: {source}")]
    Guard { guard: String, source: SkillError },
    #[error("in state `{state}`: {source}")]
    Lock { state: String, source: LockError },
    #[error("in state `{state}`: cannot coordinate: {source}")]
    Coordinate { state: String, source: SkillError },
    #[error("no stable configuration after {MAX_MICROSTEPS} microsteps (an eventless loop?); active: {active:?}")]
    Livelock { active: Vec<String> },
    #[error("sim time went back from {from_utime} to {to_utime} µs")]
    TimeWentBack { from_utime: i64, to_utime: i64 },
}

/// One run of a plan. Drive it with [`Interpreter::start`], then [`Interpreter::complete_all`] each
/// time actions end; read [`Interpreter::status`] and the trace after each call.
#[derive(Debug, Clone)]
pub struct Interpreter {
    doc: Arc<Document>,
    config: BTreeSet<StateIdx>,
    internal: VecDeque<String>,
    external: VecDeque<String>,
    pending: BTreeMap<ActionId, SkillAction>,
    next_id: ActionId,
    locks: Locks,
    trace: Vec<TraceEntry>,
    status: Status,
    utime: i64,
    /// For a plan that coordinates arms: which arms can still move (see [`Self::arms_that_may_move`]).
    reach: Option<Arc<MotionReach>>,
}

impl Interpreter {
    pub fn new(doc: Arc<Document>) -> Self {
        let coordinates = doc
            .all_actions()
            .any(|a| matches!(a, Action::Coordinate { .. }));
        let reach = coordinates.then(|| Arc::new(MotionReach::new(&doc)));
        Self {
            reach,
            doc,
            config: BTreeSet::new(),
            internal: VecDeque::new(),
            external: VecDeque::new(),
            pending: BTreeMap::new(),
            next_id: 1,
            locks: Locks::default(),
            trace: Vec::new(),
            status: Status::NotStarted,
            utime: 0,
        }
    }

    pub fn document(&self) -> &Arc<Document> {
        &self.doc
    }

    pub fn status(&self) -> &Status {
        &self.status
    }

    /// Everything recorded so far.
    pub fn trace(&self) -> &[TraceEntry] {
        &self.trace
    }

    /// Takes the entries recorded since the last drain (for publishing on `exec/event`).
    pub fn drain_trace(&mut self) -> Vec<TraceEntry> {
        std::mem::take(&mut self.trace)
    }

    /// The active states' ids in document order.
    pub fn active_states(&self) -> Vec<String> {
        self.config
            .iter()
            .map(|s| self.doc.state(*s).id.clone())
            .collect()
    }

    pub fn is_active(&self, id: &str) -> bool {
        self.doc.find(id).is_some_and(|s| self.config.contains(&s))
    }

    /// The started actions not yet completed, in start order.
    pub fn pending(&self) -> impl Iterator<Item = (ActionId, &SkillAction)> {
        self.pending.iter().map(|(id, a)| (*id, a))
    }

    /// The arms a motion of which may still start: those with a motion pending, and those whose
    /// motions a transition from the active configuration can lead to (guards not evaluated).
    /// Every arm the plan names, for a plan without `<ps:coordinate>` (not analysed).
    pub fn arms_that_may_move(&self) -> BTreeSet<super::action::Arm> {
        let Some(reach) = &self.reach else {
            return super::arms::plan_arms(&self.doc).into_keys().collect();
        };
        let mut arms = reach.may_move(self.config.iter().copied());
        arms.extend(
            self.pending
                .values()
                .filter(|a| a.is_motion())
                .filter_map(SkillAction::arm),
        );
        arms
    }

    pub fn locks(&self) -> &Locks {
        &self.locks
    }

    /// Enters the initial configuration and runs the first macrostep.
    pub fn start(&mut self, skills: &mut dyn Skills, utime: i64) -> Result<&Status, ExecError> {
        if self.status != Status::NotStarted {
            return Err(ExecError::NotRunning {
                status: self.status.clone(),
            });
        }
        self.status = Status::Running;
        self.utime = utime;
        let initial = self
            .doc
            .state(Document::ROOT)
            .initial
            .expect("a loaded plan has an initial state");
        let result = self
            .enter_states(skills, &[initial])
            .and_then(|()| self.settle(skills));
        self.finish_call(result)
    }

    /// Reports that one action ended.
    pub fn complete(
        &mut self,
        skills: &mut dyn Skills,
        utime: i64,
        id: ActionId,
        outcome: Outcome,
    ) -> Result<&Status, ExecError> {
        self.complete_all(skills, utime, vec![(id, outcome)])
    }

    /// Reports every action that ended at `utime`; their events are queued in the order given (give
    /// them in [`ActionId`] order for a deterministic run), then processed one macrostep each.
    pub fn complete_all(
        &mut self,
        skills: &mut dyn Skills,
        utime: i64,
        completions: Vec<(ActionId, Outcome)>,
    ) -> Result<&Status, ExecError> {
        self.advance(utime)?;
        for (id, outcome) in completions {
            let action = self
                .pending
                .get(&id)
                .ok_or(ExecError::UnknownAction { id })?;
            let event = action
                .completion_event(&outcome)
                .ok_or_else(|| ExecError::BadOutcome {
                    id,
                    action: action.to_string(),
                    outcome: outcome.clone(),
                })?;
            self.pending.remove(&id);
            self.record(TraceStep::ActionCompleted {
                id,
                event: event.clone(),
            });
            self.external.push_back(event);
        }
        let result = self.settle(skills);
        self.finish_call(result)
    }

    /// Queues an external event that no action raised (an operator's `abort`, a test's stimulus).
    pub fn deliver(
        &mut self,
        skills: &mut dyn Skills,
        utime: i64,
        event: &str,
    ) -> Result<&Status, ExecError> {
        if !is_valid_event_name(event) {
            return Err(ExecError::BadEvent {
                event: event.into(),
            });
        }
        self.advance(utime)?;
        self.external.push_back(event.to_owned());
        let result = self.settle(skills);
        self.finish_call(result)
    }

    fn advance(&mut self, utime: i64) -> Result<(), ExecError> {
        if self.status != Status::Running {
            return Err(ExecError::NotRunning {
                status: self.status.clone(),
            });
        }
        if utime < self.utime {
            return Err(ExecError::TimeWentBack {
                from_utime: self.utime,
                to_utime: utime,
            });
        }
        self.utime = utime;
        Ok(())
    }

    fn finish_call(&mut self, result: Result<(), ExecError>) -> Result<&Status, ExecError> {
        match result {
            Ok(()) => Ok(&self.status),
            Err(e) => {
                self.status = Status::Stopped {
                    reason: e.to_string(),
                };
                Err(e)
            }
        }
    }

    fn record(&mut self, step: TraceStep) {
        self.trace.push(TraceEntry {
            utime: self.utime,
            step,
        });
    }

    /// Runs the macrostep, then each queued external event, then looks for a deadlock.
    fn settle(&mut self, skills: &mut dyn Skills) -> Result<(), ExecError> {
        self.macrostep(skills)?;
        while self.status == Status::Running {
            let Some(event) = self.external.pop_front() else {
                break;
            };
            let enabled = self.select_transitions(skills, Some(&event))?;
            if !enabled.is_empty() {
                self.microstep(skills, &enabled, Some(&event))?;
            }
            self.macrostep(skills)?;
        }
        if self.status == Status::Running && self.pending.is_empty() && self.external.is_empty() {
            let active = self.active_states();
            self.record(TraceStep::Deadlock {
                active: active.clone(),
            });
            self.status = Status::Deadlock { active };
        }
        Ok(())
    }

    /// Eventless transitions and internal events until the configuration is stable.
    fn macrostep(&mut self, skills: &mut dyn Skills) -> Result<(), ExecError> {
        let mut microsteps = 0;
        while self.status == Status::Running {
            microsteps += 1;
            if microsteps > MAX_MICROSTEPS {
                return Err(ExecError::Livelock {
                    active: self.active_states(),
                });
            }
            let enabled = self.select_transitions(skills, None)?;
            if !enabled.is_empty() {
                self.microstep(skills, &enabled, None)?;
                continue;
            }
            let Some(event) = self.internal.pop_front() else {
                break;
            };
            let enabled = self.select_transitions(skills, Some(&event))?;
            if !enabled.is_empty() {
                self.microstep(skills, &enabled, Some(&event))?;
            }
        }
        if self.status != Status::Running && !matches!(self.status, Status::Stopped { .. }) {
            self.exit_interpreter(skills)?;
        }
        Ok(())
    }

    /// W3C `selectTransitions` / `selectEventlessTransitions`: per atomic state in document order,
    /// the first matching transition of the state or its nearest ancestor, then conflicts removed.
    fn select_transitions(
        &self,
        skills: &mut dyn Skills,
        event: Option<&str>,
    ) -> Result<Vec<TransitionIdx>, ExecError> {
        let doc = self.doc.clone();
        let mut enabled: Vec<TransitionIdx> = Vec::new();
        for &atomic in self
            .config
            .iter()
            .filter(|s| doc.state(**s).children.is_empty())
        {
            let mut chain = vec![atomic];
            chain.extend(doc.proper_ancestors(atomic, Some(Document::ROOT)));
            'chain: for s in chain {
                for &t in &doc.state(s).transitions {
                    let tr = &doc.transitions[t];
                    let matches = match event {
                        None => tr.events.is_empty(),
                        Some(e) => !tr.events.is_empty() && any_matches(&tr.events, e),
                    };
                    if matches && self.cond_holds(skills, tr.cond.as_ref())? {
                        if !enabled.contains(&t) {
                            enabled.push(t);
                        }
                        break 'chain;
                    }
                }
            }
        }
        Ok(self.remove_conflicts(enabled))
    }

    fn cond_holds(&self, skills: &mut dyn Skills, cond: Option<&Guard>) -> Result<bool, ExecError> {
        let Some(cond) = cond else { return Ok(true) };
        cond.eval(&mut |leaf| match leaf {
            Guard::In(s) => Ok(self.config.contains(s)),
            Guard::Holds { resource, arm } => Ok(self.locks.holder(resource) == Some(*arm)),
            Guard::Named(named) => skills.guard(named).map_err(|source| ExecError::Guard {
                guard: named.to_string(),
                source,
            }),
            other => unreachable!("Guard::eval only passes leaves, got {other:?}"),
        })
    }

    /// W3C `removeConflictingTransitions`: of two transitions whose exit sets intersect, the one from
    /// the deeper source wins, else the earlier in document order (selection order).
    fn remove_conflicts(&self, enabled: Vec<TransitionIdx>) -> Vec<TransitionIdx> {
        let doc = &self.doc;
        let mut filtered: Vec<TransitionIdx> = Vec::new();
        for t1 in enabled {
            let exit1 = self.exit_set(&[t1]);
            let mut preempted = false;
            let mut to_remove = Vec::new();
            for &t2 in &filtered {
                if !exit1.is_disjoint(&self.exit_set(&[t2])) {
                    if doc.is_descendant(doc.transitions[t1].source, doc.transitions[t2].source) {
                        to_remove.push(t2);
                    } else {
                        preempted = true;
                        break;
                    }
                }
            }
            if !preempted {
                filtered.retain(|t| !to_remove.contains(t));
                filtered.push(t1);
            }
        }
        filtered
    }

    /// W3C `computeExitSet`: the active states inside each transition's domain.
    fn exit_set(&self, transitions: &[TransitionIdx]) -> BTreeSet<StateIdx> {
        let mut out = BTreeSet::new();
        for &t in transitions {
            if let Some(domain) = self.doc.transition_domain(t) {
                out.extend(
                    self.config
                        .iter()
                        .filter(|s| self.doc.is_descendant(**s, domain)),
                );
            }
        }
        out
    }

    fn microstep(
        &mut self,
        skills: &mut dyn Skills,
        enabled: &[TransitionIdx],
        event: Option<&str>,
    ) -> Result<(), ExecError> {
        let doc = self.doc.clone();
        for &t in enabled {
            let tr = &doc.transitions[t];
            self.record(TraceStep::Transition {
                source: doc.display_id(tr.source).to_owned(),
                targets: tr
                    .targets
                    .iter()
                    .map(|s| doc.state(*s).id.clone())
                    .collect(),
                event: event.map(str::to_owned),
            });
        }
        let to_exit = self.exit_set(enabled);
        for &s in to_exit.iter().rev() {
            self.exit_state(skills, s)?;
        }
        for &t in enabled {
            self.execute(
                skills,
                doc.transitions[t].source,
                &doc.transitions[t].actions,
            )?;
        }
        self.enter_states(skills, enabled)
    }

    fn exit_state(&mut self, skills: &mut dyn Skills, s: StateIdx) -> Result<(), ExecError> {
        let doc = self.doc.clone();
        self.record(TraceStep::Exit {
            state: doc.state(s).id.clone(),
        });
        for block in &doc.state(s).onexit {
            self.execute(skills, s, block)?;
        }
        self.config.remove(&s);
        Ok(())
    }

    /// After a top-level final: every remaining state exits (its exit actions run), innermost first.
    fn exit_interpreter(&mut self, skills: &mut dyn Skills) -> Result<(), ExecError> {
        let remaining: Vec<StateIdx> = self.config.iter().rev().copied().collect();
        for s in remaining {
            self.exit_state(skills, s)?;
        }
        Ok(())
    }

    fn enter_states(
        &mut self,
        skills: &mut dyn Skills,
        enabled: &[TransitionIdx],
    ) -> Result<(), ExecError> {
        let doc = self.doc.clone();
        let mut to_enter = BTreeSet::new();
        let mut default_entry = BTreeSet::new();
        for &t in enabled {
            for &s in &doc.transitions[t].targets {
                self.add_descendants(s, &mut to_enter, &mut default_entry);
            }
            let domain = doc.transition_domain(t);
            for &s in &doc.transitions[t].targets {
                self.add_ancestors(s, domain, &mut to_enter, &mut default_entry);
            }
        }
        for s in to_enter {
            self.config.insert(s);
            let node = doc.state(s);
            self.record(TraceStep::Enter {
                state: node.id.clone(),
            });
            for block in &node.onentry {
                self.execute(skills, s, block)?;
            }
            if default_entry.contains(&s) {
                if let Some(init) = node.initial {
                    self.execute(skills, s, &doc.transitions[init].actions)?;
                }
            }
            if node.kind == StateKind::Final {
                let parent = node.parent.expect("a final state has a parent");
                if parent == Document::ROOT {
                    self.record(TraceStep::Finished {
                        state: node.id.clone(),
                    });
                    self.status = Status::Finished {
                        state: node.id.clone(),
                    };
                } else {
                    self.internal
                        .push_back(format!("done.state.{}", doc.state(parent).id));
                    if let Some(grand) = doc.state(parent).parent {
                        if doc.kind(grand) == StateKind::Parallel
                            && doc
                                .state(grand)
                                .children
                                .iter()
                                .all(|c| self.in_final_state(*c))
                        {
                            self.internal
                                .push_back(format!("done.state.{}", doc.state(grand).id));
                        }
                    }
                }
            }
        }
        Ok(())
    }

    /// W3C `addDescendantStatesToEnter` (no history states in this subset).
    fn add_descendants(
        &self,
        s: StateIdx,
        to_enter: &mut BTreeSet<StateIdx>,
        default_entry: &mut BTreeSet<StateIdx>,
    ) {
        let doc = &self.doc;
        to_enter.insert(s);
        match doc.kind(s) {
            StateKind::Compound => {
                default_entry.insert(s);
                let init = doc
                    .state(s)
                    .initial
                    .expect("a compound state has an initial transition");
                for &t in &doc.transitions[init].targets {
                    self.add_descendants(t, to_enter, default_entry);
                }
                for &t in &doc.transitions[init].targets {
                    self.add_ancestors(t, Some(s), to_enter, default_entry);
                }
            }
            StateKind::Parallel => {
                for &child in &doc.state(s).children {
                    if !to_enter.iter().any(|e| doc.is_descendant(*e, child)) {
                        self.add_descendants(child, to_enter, default_entry);
                    }
                }
            }
            _ => {}
        }
    }

    /// W3C `addAncestorStatesToEnter`: the ancestors of `s` below `ancestor`, filling parallel regions.
    fn add_ancestors(
        &self,
        s: StateIdx,
        ancestor: Option<StateIdx>,
        to_enter: &mut BTreeSet<StateIdx>,
        default_entry: &mut BTreeSet<StateIdx>,
    ) {
        let doc = &self.doc;
        for anc in doc.proper_ancestors(s, ancestor) {
            if anc == Document::ROOT {
                break;
            }
            to_enter.insert(anc);
            if doc.kind(anc) == StateKind::Parallel {
                for &child in &doc.state(anc).children {
                    if !to_enter.iter().any(|e| doc.is_descendant(*e, child)) {
                        self.add_descendants(child, to_enter, default_entry);
                    }
                }
            }
        }
    }

    /// W3C `isInFinalState`.
    fn in_final_state(&self, s: StateIdx) -> bool {
        let doc = &self.doc;
        match doc.kind(s) {
            StateKind::Compound => doc
                .state(s)
                .children
                .iter()
                .any(|c| doc.kind(*c) == StateKind::Final && self.config.contains(c)),
            StateKind::Parallel => doc
                .state(s)
                .children
                .iter()
                .all(|c| self.in_final_state(*c)),
            _ => false,
        }
    }

    /// Runs executable content; `state` names where it sits (for errors).
    fn execute(
        &mut self,
        skills: &mut dyn Skills,
        state: StateIdx,
        actions: &[Action],
    ) -> Result<(), ExecError> {
        let lock_error = |doc: &Document, source| ExecError::Lock {
            state: doc.display_id(state).to_owned(),
            source,
        };
        for action in actions {
            match action {
                Action::Raise { event } => self.internal.push_back(event.clone()),
                Action::Acquire { resource, arm } => {
                    let change = self
                        .locks
                        .acquire(resource, *arm)
                        .map_err(|e| lock_error(&self.doc, e))?;
                    self.lock_changed(resource, *arm, change);
                }
                Action::Release { resource, arm } => {
                    let changes = self
                        .locks
                        .release(resource, *arm)
                        .map_err(|e| lock_error(&self.doc, e))?;
                    for change in changes {
                        self.lock_changed(resource, *arm, change);
                    }
                }
                Action::Coordinate {
                    arms,
                    yield_to,
                    make_way,
                } => {
                    skills
                        .coordinate(arms, *yield_to, *make_way)
                        .map_err(|source| ExecError::Coordinate {
                            state: self.doc.display_id(state).to_owned(),
                            source,
                        })?;
                    self.record(TraceStep::Coordinate { arms: arms.clone() });
                }
                Action::Skill(skill) => {
                    let id = self.next_id;
                    self.next_id += 1;
                    self.record(TraceStep::ActionStarted {
                        id,
                        action: skill.to_string(),
                        arm: skill.arm(),
                        motion: skill.is_motion(),
                    });
                    self.pending.insert(id, skill.clone());
                    if let Err(e) = skills.start(id, skill) {
                        tracing::warn!(action = %skill, error = %e, "skill could not start");
                        self.pending.remove(&id);
                        let event = skill
                            .completion_event(&Outcome::Fault(e.message))
                            .expect("every action can fault");
                        self.record(TraceStep::ActionCompleted {
                            id,
                            event: event.clone(),
                        });
                        self.external.push_back(event);
                    }
                }
            }
        }
        Ok(())
    }

    fn lock_changed(&mut self, resource: &str, arm: super::action::Arm, change: LockChange) {
        let resource = resource.to_owned();
        match change {
            LockChange::Granted(to) => {
                if to != arm {
                    self.record(TraceStep::LockReleased {
                        resource: resource.clone(),
                        arm,
                    });
                }
                self.internal.push_back(format!("{resource}.granted.{to}"));
                self.record(TraceStep::LockGranted { resource, arm: to });
            }
            LockChange::Queued { arm, place } => self.record(TraceStep::LockQueued {
                resource,
                arm,
                place,
            }),
            LockChange::Freed | LockChange::Withdrawn(_) => {
                self.record(TraceStep::LockReleased { resource, arm })
            }
        }
    }
}
