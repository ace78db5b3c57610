//! The executive: a deterministic statechart engine for a documented subset of W3C SCXML, the parsurg
//! action vocabulary, resource locks, the run trace, and plan export (DOT, Mermaid).

pub mod action;
pub mod arms;
mod content;
pub mod document;
pub mod event;
pub mod export;
pub mod fake_skills;
pub mod guard;
pub mod interpreter;
pub mod loader;
pub mod locks;
pub mod reach;
pub mod skills;
pub mod template;
pub mod trace;

pub use action::{
    Action, Arm, ArmNameError, AssignSplit, ExtractUntil, JawTarget, MoveTarget, Outcome,
    SkillAction,
};
pub use arms::{check_arms, plan_arms};
pub use document::{Document, SourcePos, StateIdx, StateKind};
pub use guard::{Guard, GuardError, NamedGuard};
pub use interpreter::{ExecError, Interpreter, Status};
pub use loader::{
    load_expansion, load_plan, load_plan_for, load_plan_str, load_plan_str_for, PlanError,
    PlanErrors, PS_NS, SCXML_NS,
};
pub use locks::{LockChange, LockError, Locks};
pub use skills::{ActionId, SkillError, Skills};
pub use template::{Expansion, Template, DEFAULT_ARMS};
pub use trace::{max_concurrent_moving_arms, TraceEntry, TraceStep};
