//! One trial's timeline per arm, read from its event log: the arm's states, its actions (motions
//! and others), its waits for a resource and its holds of one, and the collisions it was in, on the
//! sim-time axis. Plain values; `timeline_plot` draws them.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use crate::bus::{msg, EventLogError, EventLogReader, LcmMessage};

/// The executive's transitions, actions and locks (`exec_event_t`).
pub const EXEC_EVENT_CHANNEL: &str = "exec/event";
/// The sim's collision episodes (`collision_t`).
pub const COLLISION_CHANNEL: &str = "sim/collision";

/// What a span on a lane is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SpanKind {
    /// The arm's innermost active state (a state whose id is the arm's name or starts with it and `_`).
    State,
    /// An action that moves the arm (`move`, `jaw`, `insert`, `extract`, ...).
    Motion,
    /// Any other action of the arm (`pick`, `look`, ...).
    Action,
    /// Queued for a resource (a lock), until granted.
    Wait,
    /// Holding a resource, from grant to release.
    Hold,
}

/// A stretch of sim time on one lane.
#[derive(Debug, Clone, PartialEq)]
pub struct Span {
    pub kind: SpanKind,
    pub start_utime: i64,
    pub end_utime: i64,
    pub label: String,
    /// False when the log ended before the span did.
    pub closed: bool,
}

impl Span {
    pub fn duration_s(&self) -> f64 {
        (self.end_utime - self.start_utime) as f64 * 1e-6
    }
}

/// One arm's lane.
#[derive(Debug, Clone, PartialEq)]
pub struct Lane {
    pub arm: String,
    pub spans: Vec<Span>,
}

impl Lane {
    pub fn of(&self, kind: SpanKind) -> impl Iterator<Item = &Span> {
        self.spans.iter().filter(move |s| s.kind == kind)
    }

    /// Total time covered by spans of any of `kinds` (overlaps counted once), seconds.
    pub fn total_of(&self, kinds: &[SpanKind]) -> f64 {
        let mut spans: Vec<(i64, i64)> = self
            .spans
            .iter()
            .filter(|s| kinds.contains(&s.kind))
            .map(|s| (s.start_utime, s.end_utime))
            .collect();
        spans.sort_unstable();
        let (mut total, mut reach) = (0i64, i64::MIN);
        for (a, b) in spans {
            let a = a.max(reach);
            if b > a {
                total += b - a;
                reach = b;
            }
        }
        total as f64 * 1e-6
    }
}

/// A collision episode, marked on the lanes of the arms it involved.
#[derive(Debug, Clone, PartialEq)]
pub struct CollisionMark {
    pub utime: i64,
    pub body_a: String,
    pub body_b: String,
    /// The lanes (arm names) of the two bodies.
    pub arms: Vec<String>,
}

/// One trial's timeline.
#[derive(Debug, Clone, PartialEq)]
pub struct Timeline {
    pub plan: String,
    /// The end of the run (its `run.*` event), else the last event.
    pub end_utime: i64,
    /// How the run ended (`run.finished`, ...), if the log says.
    pub outcome: Option<String>,
    /// Lanes in the order of the arms' names.
    pub lanes: Vec<Lane>,
    pub collisions: Vec<CollisionMark>,
}

/// Why a timeline cannot be read.
#[derive(Debug, thiserror::Error)]
pub enum TimelineError {
    #[error(transparent)]
    Log(#[from] EventLogError),
    #[error("{path}: event {index} on `{channel}` at {utime} µs: {message}")]
    Decode {
        path: PathBuf,
        index: usize,
        channel: String,
        utime: i64,
        message: String,
    },
    #[error("{path}: no `{EXEC_EVENT_CHANNEL}` event naming an arm: not a trial's log?")]
    NoArms { path: PathBuf },
}

/// The plain fields of one `exec/event`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ExecEventFields {
    pub utime: i64,
    pub plan: String,
    pub source: String,
    pub target: String,
    /// `kind` or `kind:event` (`action_started`, `action_completed:PSM1.arrived`, `run.finished`).
    pub event: String,
    pub arm: String,
}

/// Builds the timeline from the executive's events and the sim's collisions, each in time order.
#[derive(Debug)]
pub struct TimelineBuilder {
    plan: String,
    end_utime: i64,
    outcome: Option<String>,
    lanes: BTreeMap<String, Vec<Span>>,
    /// Action id → (lane, index of its span).
    open_actions: BTreeMap<String, (String, usize)>,
    /// (arm, resource) → index of the open wait or hold span.
    open_waits: BTreeMap<(String, String), usize>,
    open_holds: BTreeMap<(String, String), usize>,
    /// Per arm, its active states (outermost first) and the index of the open state span.
    states: BTreeMap<String, (Vec<String>, Option<usize>)>,
    collisions: Vec<(i64, String, String)>,
}

impl TimelineBuilder {
    /// A builder with one lane per arm (states are put on a lane by their id, so the arms must be
    /// known before the first state is entered).
    pub fn new(arms: impl IntoIterator<Item = String>) -> Self {
        Self {
            plan: String::new(),
            end_utime: 0,
            outcome: None,
            lanes: arms.into_iter().map(|a| (a, Vec::new())).collect(),
            open_actions: BTreeMap::new(),
            open_waits: BTreeMap::new(),
            open_holds: BTreeMap::new(),
            states: BTreeMap::new(),
            collisions: Vec::new(),
        }
    }

    fn open(&mut self, arm: &str, kind: SpanKind, utime: i64, label: String) -> usize {
        let spans = self.lanes.entry(arm.to_owned()).or_default();
        spans.push(Span {
            kind,
            start_utime: utime,
            end_utime: utime,
            label,
            closed: false,
        });
        spans.len() - 1
    }

    fn close(&mut self, arm: &str, index: usize, utime: i64) {
        if let Some(s) = self.lanes.get_mut(arm).and_then(|l| l.get_mut(index)) {
            s.end_utime = utime;
            s.closed = true;
        }
    }

    /// The arm a state belongs to: a known arm whose name is the id or its prefix before `_`.
    fn arm_of_state(&self, state: &str) -> Option<String> {
        self.lanes
            .keys()
            .filter(|arm| {
                state == arm.as_str()
                    || state
                        .strip_prefix(arm.as_str())
                        .is_some_and(|rest| rest.starts_with('_'))
            })
            .max_by_key(|arm| arm.len())
            .cloned()
    }

    /// Reopens the state span of `arm` for its innermost active state (after an entry or exit).
    fn restate(&mut self, arm: &str, utime: i64) {
        let (stack, open) = self.states.get(arm).cloned().unwrap_or_default();
        if let Some(i) = open {
            self.close(arm, i, utime);
        }
        let next = stack
            .last()
            .map(|top| self.open(arm, SpanKind::State, utime, top.clone()));
        self.states.entry(arm.to_owned()).or_default().1 = next;
    }

    pub fn exec_event(&mut self, e: &ExecEventFields) {
        if self.plan.is_empty() {
            self.plan = e.plan.clone();
        }
        self.end_utime = self.end_utime.max(e.utime);
        if !e.arm.is_empty() {
            self.lanes.entry(e.arm.clone()).or_default();
        }
        let (kind, _) = e.event.split_once(':').unwrap_or((e.event.as_str(), ""));
        match kind {
            "action_started" if !e.arm.is_empty() => {
                let motion = ["move", "jaw", "insert", "extract", "servo"]
                    .iter()
                    .any(|verb| e.target.split_whitespace().next() == Some(verb));
                let k = if motion {
                    SpanKind::Motion
                } else {
                    SpanKind::Action
                };
                // The lane names the arm: `move PSM1 above_piece` is drawn as `move above_piece`.
                let label: Vec<&str> = e
                    .target
                    .split_whitespace()
                    .filter(|w| *w != e.arm)
                    .collect();
                let i = self.open(&e.arm, k, e.utime, label.join(" "));
                self.open_actions
                    .insert(e.source.clone(), (e.arm.clone(), i));
            }
            "action_completed" => {
                if let Some((arm, i)) = self.open_actions.remove(&e.source) {
                    self.close(&arm, i, e.utime);
                }
            }
            "lock_queued" => {
                let i = self.open(
                    &e.arm,
                    SpanKind::Wait,
                    e.utime,
                    format!("wait {}", e.source),
                );
                self.open_waits.insert((e.arm.clone(), e.source.clone()), i);
            }
            "lock_granted" => {
                let key = (e.arm.clone(), e.source.clone());
                if let Some(i) = self.open_waits.remove(&key) {
                    self.close(&e.arm, i, e.utime);
                }
                let i = self.open(&e.arm, SpanKind::Hold, e.utime, e.source.clone());
                self.open_holds.insert(key, i);
            }
            // A coordinated arm's command held at its reservation, until it is sent.
            "motion_held" => {
                let key = (e.arm.clone(), format!("motion {}", e.source));
                if let Some(i) = self.open_waits.remove(&key) {
                    self.close(&e.arm, i, e.utime);
                }
                let label = format!("hold {}", e.target.replace(&format!("{} ", e.arm), ""));
                let i = self.open(&e.arm, SpanKind::Wait, e.utime, label);
                self.open_waits.insert(key, i);
            }
            "motion_sent" => {
                let key = (e.arm.clone(), format!("motion {}", e.source));
                if let Some(i) = self.open_waits.remove(&key) {
                    self.close(&e.arm, i, e.utime);
                }
            }
            "lock_released" => {
                if let Some(i) = self.open_holds.remove(&(e.arm.clone(), e.source.clone())) {
                    self.close(&e.arm, i, e.utime);
                }
            }
            "enter" => {
                if let Some(arm) = self.arm_of_state(&e.target) {
                    self.states
                        .entry(arm.clone())
                        .or_default()
                        .0
                        .push(e.target.clone());
                    self.restate(&arm, e.utime);
                }
            }
            "exit" => {
                if let Some(arm) = self.arm_of_state(&e.source) {
                    let stack = &mut self.states.entry(arm.clone()).or_default().0;
                    if let Some(at) = stack.iter().rposition(|s| *s == e.source) {
                        stack.truncate(at);
                    }
                    self.restate(&arm, e.utime);
                }
            }
            k if k.starts_with("run.") => {
                self.outcome = Some(k.to_owned());
            }
            _ => {}
        }
    }

    pub fn collision(&mut self, utime: i64, body_a: &str, body_b: &str) {
        self.end_utime = self.end_utime.max(utime);
        self.collisions
            .push((utime, body_a.to_owned(), body_b.to_owned()));
    }

    /// The timeline; spans still open end at the end of the run.
    pub fn finish(mut self) -> Timeline {
        let end = self.end_utime;
        for spans in self.lanes.values_mut() {
            for s in spans.iter_mut().filter(|s| !s.closed) {
                s.end_utime = end;
            }
        }
        let arm_of_body = |body: &str| {
            self.lanes
                .keys()
                .filter(|arm| {
                    body.strip_prefix(arm.as_str()).is_some_and(|rest| {
                        rest.is_empty() || rest.starts_with('/') || rest.starts_with('_')
                    })
                })
                .max_by_key(|arm| arm.len())
                .cloned()
        };
        let collisions = self
            .collisions
            .iter()
            .map(|(utime, a, b)| CollisionMark {
                utime: *utime,
                body_a: a.clone(),
                body_b: b.clone(),
                arms: [a, b].iter().filter_map(|body| arm_of_body(body)).collect(),
            })
            .collect();
        Timeline {
            plan: self.plan,
            end_utime: end,
            outcome: self.outcome,
            lanes: self
                .lanes
                .into_iter()
                .map(|(arm, spans)| Lane { arm, spans })
                .collect(),
            collisions,
        }
    }
}

impl Timeline {
    /// Reads a trial's LCM event log (`exec/event` and `sim/collision`; other channels skipped).
    pub fn from_log(path: &Path) -> Result<Self, TimelineError> {
        let mut exec = Vec::new();
        let mut collisions = Vec::new();
        for (index, event) in EventLogReader::open(path)?.enumerate() {
            let event = event?;
            let decode_error = |message: String| TimelineError::Decode {
                path: path.to_owned(),
                index,
                channel: event.channel.clone(),
                utime: event.utime,
                message,
            };
            match event.channel.as_str() {
                EXEC_EVENT_CHANNEL => {
                    let m = msg::ExecEvent::decode(&event.data)
                        .map_err(|e| decode_error(e.to_string()))?;
                    exec.push(ExecEventFields {
                        utime: m.utime,
                        plan: m.plan,
                        source: m.source_state,
                        target: m.target_state,
                        event: m.event,
                        arm: m.arm,
                    });
                }
                COLLISION_CHANNEL => {
                    let m = msg::Collision::decode(&event.data)
                        .map_err(|e| decode_error(e.to_string()))?;
                    collisions.push((m.utime, m.body_a, m.body_b));
                }
                _ => {}
            }
        }
        let arms: std::collections::BTreeSet<String> = exec
            .iter()
            .filter(|e| !e.arm.is_empty())
            .map(|e| e.arm.clone())
            .collect();
        let mut b = TimelineBuilder::new(arms);
        for e in &exec {
            b.exec_event(e);
        }
        for (utime, a, c) in &collisions {
            b.collision(*utime, a, c);
        }
        let timeline = b.finish();
        if timeline.lanes.is_empty() {
            return Err(TimelineError::NoArms {
                path: path.to_owned(),
            });
        }
        Ok(timeline)
    }

    pub fn end_s(&self) -> f64 {
        self.end_utime as f64 * 1e-6
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ev(utime: i64, event: &str, source: &str, target: &str, arm: &str) -> ExecEventFields {
        ExecEventFields {
            utime,
            plan: "p".into(),
            source: source.into(),
            target: target.into(),
            event: event.into(),
            arm: arm.into(),
        }
    }

    #[test]
    fn states_actions_waits_holds_and_collisions_land_on_their_arms_lanes() {
        let mut b = TimelineBuilder::new(["PSM1".to_string(), "PSM2".to_string()]);
        for e in [
            ev(0, "enter", "", "collecting", ""),
            ev(0, "enter", "", "PSM1", ""),
            ev(0, "enter", "", "PSM1_picking", ""),
            ev(0, "action_started", "7", "move PSM1 above_piece", "PSM1"),
            ev(0, "action_started", "8", "pick PSM2", "PSM2"),
            ev(10_000, "action_completed:PSM2.picked", "8", "", ""),
            ev(20_000, "lock_queued", "bowl", "PSM1", "PSM1"),
            ev(30_000, "action_completed:PSM1.arrived", "7", "", ""),
            ev(30_000, "exit", "PSM1_picking", "", ""),
            ev(30_000, "enter", "", "PSM1_wait", ""),
            ev(
                50_000,
                "lock_granted:bowl.granted.PSM1",
                "bowl",
                "PSM1",
                "PSM1",
            ),
            ev(80_000, "lock_released", "bowl", "PSM1", "PSM1"),
            ev(90_000, "run.finished", "", "done", ""),
        ] {
            b.exec_event(&e);
        }
        b.collision(40_000, "PSM1/shaft", "PSM2/jaw_left");
        let t = b.finish();
        assert_eq!((t.plan.as_str(), t.end_utime), ("p", 90_000));
        assert_eq!(t.outcome.as_deref(), Some("run.finished"));
        let [p1, p2] = &t.lanes[..] else { panic!() };
        let spans = |l: &Lane, k| -> Vec<(i64, i64, String)> {
            l.of(k)
                .map(|s| (s.start_utime, s.end_utime, s.label.clone()))
                .collect()
        };
        assert_eq!(
            spans(p1, SpanKind::State),
            [
                (0, 0, "PSM1".into()),
                (0, 30_000, "PSM1_picking".into()),
                (30_000, 30_000, "PSM1".into()),
                // Still active at the end of the log: it ends with the run.
                (30_000, 90_000, "PSM1_wait".into()),
            ]
        );
        assert_eq!(
            spans(p1, SpanKind::Motion),
            [(0, 30_000, "move above_piece".into())]
        );
        assert_eq!(spans(p2, SpanKind::Action), [(0, 10_000, "pick".into())]);
        assert_eq!(
            spans(p1, SpanKind::Wait),
            [(20_000, 50_000, "wait bowl".into())]
        );
        assert_eq!(spans(p1, SpanKind::Hold), [(50_000, 80_000, "bowl".into())]);
        assert_eq!(t.collisions[0].arms, ["PSM1", "PSM2"]);
        assert!((p1.total_of(&[SpanKind::Motion, SpanKind::Wait]) - 0.05).abs() < 1e-12);
    }
}
