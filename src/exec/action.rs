//! The executable content of a plan: SCXML's `<raise>` plus the parsurg actions (`ps:move`, `ps:jaw`, …),
//! and the completion event each skill action raises (the vocabulary in `models/plans/README.md`).

use std::fmt;
use std::str::FromStr;

use serde::Serialize;

/// A PSM named in a plan: `PSM1` … `PSM9`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize)]
#[serde(into = "String")]
pub struct Arm(u8);

impl Arm {
    pub const PSM1: Arm = Arm(1);
    pub const PSM2: Arm = Arm(2);

    /// The arm's number (1 for PSM1).
    pub fn number(self) -> u8 {
        self.0
    }
}

impl fmt::Display for Arm {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "PSM{}", self.0)
    }
}

impl From<Arm> for String {
    fn from(arm: Arm) -> String {
        arm.to_string()
    }
}

/// A name that is not an arm of a plan.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("`{name}` is not an arm (expected PSM1 … PSM9)")]
pub struct ArmNameError {
    pub name: String,
}

impl FromStr for Arm {
    type Err = ArmNameError;
    fn from_str(s: &str) -> Result<Self, ArmNameError> {
        match s.strip_prefix("PSM").and_then(|n| n.parse::<u8>().ok()) {
            Some(n @ 1..=9) if s.len() == 4 => Ok(Arm(n)),
            _ => Err(ArmNameError { name: s.to_owned() }),
        }
    }
}

/// Where `<ps:move arm=".." to=".."/>` sends an arm. Every target is resolved by the skills from the
/// latest perception and the arm's current piece or throw, never from ground truth.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum MoveTarget {
    /// At the clearance height above the arm's current piece (approach, and lift after the grasp).
    AbovePiece,
    /// Down at the grasp height on the arm's current piece.
    Piece,
    /// At the clearance height above the bowl's midpoint (where the jaw opens to drop).
    AboveBowl,
    /// At the clearance height above a drop spot on the arm's own side of the bowl: the two ring
    /// spots nearest that side, taken in turn by each arm's own drops, so two arms can drop at once
    /// (the side points from the bowl's midpoint away from the mean of the arms' directions to
    /// their RCMs; `src/skills/drop_spots.rs`).
    AboveBowlOwnSide,
    /// Just outside the bowl area, on the arm's own side, at the clearance height.
    ClearOfBowl,
    /// The needle tip at the entry point of the arm's current throw, oriented along the throw's arc.
    Entry,
    /// The grasp on the exposed part of the needle the arm is working (exit side).
    Needle,
    /// Straight up from where the arm is, to the clearance height.
    Clear,
    /// The arm's home pose (out of the workspace of the other arms).
    Home,
}

/// `<ps:jaw arm=".." to="open|closed"/>`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum JawTarget {
    Open,
    Closed,
}

/// `<ps:extract arm=".." until="partial|out"/>`: how far the needle is drawn out along its arc.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum ExtractUntil {
    /// Almost out: a short end stays in the tissue so the needle can be released and regrasped.
    Partial,
    /// Entirely out of the tissue (the throw is complete).
    Out,
}

/// Where `<ps:assign split="..">` puts the boundaries of the throws' contiguous blocks.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum AssignSplit {
    /// Blocks of equal size (the paper's III-B: the second arm from the middle).
    #[default]
    Even,
    /// The boundaries of least predicted makespan (throws only; `src/skills/schedule/mts.rs`).
    Balanced,
}

impl AssignSplit {
    pub fn is_even(&self) -> bool {
        *self == AssignSplit::Even
    }
}

/// A skill the engine hands to [`crate::exec::Skills`]; it completes later with an [`Outcome`].
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
#[serde(tag = "skill", rename_all = "snake_case")]
pub enum SkillAction {
    /// Capture a stereo frame (`ECM/capture`) and perceive it (detections). `arm` only names the event.
    Look { arm: Option<Arm> },
    /// Split the task's work among the arms: pieces evenly by distance (paper IV-A), throws in
    /// contiguous blocks along the wound (III-B: the first arm from one end, the next from the middle,
    /// or with `split="balanced"` from where the predicted makespan is least).
    Assign {
        arms: Vec<Arm>,
        #[serde(skip_serializing_if = "AssignSplit::is_even")]
        split: AssignSplit,
    },
    /// Split the pieces among the arms by the schedule of least predicted makespan: which arm takes
    /// which piece, each arm's order (`pick` follows it) and the bowl sequence (`bowl_turn`).
    Schedule { arms: Vec<Arm> },
    /// Make the nearest assigned piece still on the tissue (latest detections) the arm's current piece.
    Pick { arm: Arm },
    /// Move the arm (IK then a joint trajectory, `move_cp`).
    Move { arm: Arm, to: MoveTarget },
    /// Open or close the arm's jaw.
    Jaw { arm: Arm, to: JawTarget },
    /// Make the arm's next assigned throw current (its entry and exit points from the latest detections).
    NextThrow { arm: Arm },
    /// Stream the needle along the throw's arc (`servo_cp`) until its tip leaves the exit point.
    Insert { arm: Arm },
    /// Draw the needle out along its arc.
    Extract { arm: Arm, until: ExtractUntil },
}

/// How a started skill ended.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
#[serde(tag = "outcome", content = "reason", rename_all = "snake_case")]
pub enum Outcome {
    Done,
    /// Only for `<ps:jaw to="closed">`: the jaw closed on nothing.
    Missed,
    Fault(String),
}

impl SkillAction {
    /// The arm the action moves or is attributed to.
    pub fn arm(&self) -> Option<Arm> {
        match self {
            SkillAction::Look { arm } => *arm,
            SkillAction::Assign { .. } | SkillAction::Schedule { .. } => None,
            SkillAction::Pick { arm }
            | SkillAction::Move { arm, .. }
            | SkillAction::Jaw { arm, .. }
            | SkillAction::NextThrow { arm }
            | SkillAction::Insert { arm }
            | SkillAction::Extract { arm, .. } => Some(*arm),
        }
    }

    /// True for actions that move an arm (move, jaw, insert, extract): what "an arm is moving" means.
    pub fn is_motion(&self) -> bool {
        matches!(
            self,
            SkillAction::Move { .. }
                | SkillAction::Jaw { .. }
                | SkillAction::Insert { .. }
                | SkillAction::Extract { .. }
        )
    }

    /// The event prefix of the action: the arm's name, or `look` / `assign` when no arm is named.
    fn prefix(&self) -> String {
        match (self, self.arm()) {
            (_, Some(arm)) => arm.to_string(),
            (SkillAction::Assign { .. }, None) => "assign".into(),
            (SkillAction::Schedule { .. }, None) => "schedule".into(),
            (_, None) => "look".into(),
        }
    }

    fn done_word(&self) -> &'static str {
        match self {
            SkillAction::Look { arm: Some(_) } => "seen",
            SkillAction::Look { arm: None }
            | SkillAction::Assign { .. }
            | SkillAction::Schedule { .. } => "done",
            SkillAction::Pick { .. } => "picked",
            SkillAction::Move { .. } => "arrived",
            SkillAction::Jaw {
                to: JawTarget::Open,
                ..
            } => "opened",
            SkillAction::Jaw {
                to: JawTarget::Closed,
                ..
            } => "grasped",
            SkillAction::NextThrow { .. } => "throw_ready",
            SkillAction::Insert { .. } => "inserted",
            SkillAction::Extract { .. } => "extracted",
        }
    }

    /// The event raised when the action ends with `outcome`; `None` if the outcome is not one this
    /// action can have (`Missed` from anything but a closing jaw).
    pub fn completion_event(&self, outcome: &Outcome) -> Option<String> {
        let word = match outcome {
            Outcome::Done => self.done_word(),
            Outcome::Missed
                if matches!(
                    self,
                    SkillAction::Jaw {
                        to: JawTarget::Closed,
                        ..
                    }
                ) =>
            {
                "missed"
            }
            Outcome::Missed => return None,
            Outcome::Fault(_) => "fault",
        };
        Some(format!("{}.{word}", self.prefix()))
    }

    /// Every event the action can raise (for `parsurg plan check`).
    pub fn possible_events(&self) -> Vec<String> {
        let mut events = vec![
            format!("{}.{}", self.prefix(), self.done_word()),
            format!("{}.fault", self.prefix()),
        ];
        if matches!(
            self,
            SkillAction::Jaw {
                to: JawTarget::Closed,
                ..
            }
        ) {
            events.push(format!("{}.missed", self.prefix()));
        }
        events
    }

    /// The element's local name in the parsurg namespace.
    pub fn element_name(&self) -> &'static str {
        match self {
            SkillAction::Look { .. } => "look",
            SkillAction::Assign { .. } => "assign",
            SkillAction::Schedule { .. } => "schedule",
            SkillAction::Pick { .. } => "pick",
            SkillAction::Move { .. } => "move",
            SkillAction::Jaw { .. } => "jaw",
            SkillAction::NextThrow { .. } => "next_throw",
            SkillAction::Insert { .. } => "insert",
            SkillAction::Extract { .. } => "extract",
        }
    }
}

impl fmt::Display for SkillAction {
    /// A short form for traces and drawings: `move PSM1 above_bowl`.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.element_name())?;
        match self {
            SkillAction::Assign { arms, .. } | SkillAction::Schedule { arms } => {
                for arm in arms {
                    write!(f, " {arm}")?;
                }
                if let SkillAction::Assign {
                    split: AssignSplit::Balanced,
                    ..
                } = self
                {
                    write!(f, " balanced")?;
                }
                Ok(())
            }
            SkillAction::Move { arm, to } => write!(f, " {arm} {}", snake(to)),
            SkillAction::Jaw { arm, to } => write!(f, " {arm} {}", snake(to)),
            SkillAction::Extract { arm, until } => write!(f, " {arm} {}", snake(until)),
            other => match other.arm() {
                Some(arm) => write!(f, " {arm}"),
                None => Ok(()),
            },
        }
    }
}

/// The snake_case spelling of a unit enum (as serde writes it).
fn snake<T: Serialize>(value: &T) -> String {
    serde_json::to_value(value)
        .ok()
        .and_then(|v| v.as_str().map(str::to_owned))
        .unwrap_or_default()
}

impl MoveTarget {
    /// The places over the bowl, where a piece is dropped.
    pub const OVER_BOWL: [MoveTarget; 2] = [Self::AboveBowl, Self::AboveBowlOwnSide];

    /// Over the bowl, where a piece is dropped (`above_bowl`, `above_bowl_own_side`).
    pub fn is_over_bowl(self) -> bool {
        Self::OVER_BOWL.contains(&self)
    }
}

/// A keyword that is none of the values an attribute takes (`known`, in their order).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("`{value}` is not one of {}", known.join(", "))]
pub struct KeywordError {
    pub value: String,
    pub known: Vec<String>,
}

/// Parses a snake_case keyword into one of a unit enum's values.
pub(crate) fn parse_keyword<T: Serialize + Copy>(
    value: &str,
    all: &[T],
) -> Result<T, KeywordError> {
    all.iter()
        .copied()
        .find(|v| snake(v) == value)
        .ok_or_else(|| KeywordError {
            value: value.to_owned(),
            known: all.iter().map(snake).collect(),
        })
}

pub(crate) const MOVE_TARGETS: [MoveTarget; 9] = [
    MoveTarget::AbovePiece,
    MoveTarget::Piece,
    MoveTarget::AboveBowl,
    MoveTarget::AboveBowlOwnSide,
    MoveTarget::ClearOfBowl,
    MoveTarget::Entry,
    MoveTarget::Needle,
    MoveTarget::Clear,
    MoveTarget::Home,
];
pub(crate) const JAW_TARGETS: [JawTarget; 2] = [JawTarget::Open, JawTarget::Closed];
pub(crate) const EXTRACT_UNTIL: [ExtractUntil; 2] = [ExtractUntil::Partial, ExtractUntil::Out];
pub(crate) const ASSIGN_SPLITS: [AssignSplit; 2] = [AssignSplit::Even, AssignSplit::Balanced];

/// One piece of executable content, run in document order inside `<onentry>`, `<onexit>` or a
/// `<transition>`.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
#[serde(tag = "action", rename_all = "snake_case")]
pub enum Action {
    /// `<raise event=".."/>`: an internal event, processed in the same macrostep.
    Raise { event: String },
    /// `<ps:acquire resource=".." arm=".."/>`: grant now or queue (FIFO); raises `RESOURCE.granted.ARM`.
    Acquire { resource: String, arm: Arm },
    /// `<ps:release resource=".." arm=".."/>`: free the resource (or withdraw a queued request).
    Release { resource: String, arm: Arm },
    /// `<ps:coordinate arms=".."/>`: from now on every motion of these arms is predicted and
    /// reserved in space and time before it is sent (held until its swept volume keeps clear of
    /// the other coordinated arms'); see [`crate::exec::Skills::coordinate`]. With `yield="T"`, a
    /// waits-for cycle of blocked motions is broken by first sending one arm of it to target `T`;
    /// with `make_way="T"`, an arm whose region has finished moves to `T` when it stands where
    /// another arm's motion must go.
    Coordinate {
        arms: Vec<Arm>,
        yield_to: Option<MoveTarget>,
        make_way: Option<MoveTarget>,
    },
    /// A skill, started on [`crate::exec::Skills`].
    Skill(SkillAction),
}

impl fmt::Display for Action {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Action::Raise { event } => write!(f, "raise {event}"),
            Action::Acquire { resource, arm } => write!(f, "acquire {resource} {arm}"),
            Action::Release { resource, arm } => write!(f, "release {resource} {arm}"),
            Action::Coordinate {
                arms,
                yield_to,
                make_way,
            } => {
                write!(f, "coordinate")?;
                for arm in arms {
                    write!(f, " {arm}")?;
                }
                if let Some(to) = yield_to {
                    write!(f, " yield {}", snake(to))?;
                }
                match make_way {
                    Some(to) => write!(f, " make_way {}", snake(to)),
                    None => Ok(()),
                }
            }
            Action::Skill(skill) => write!(f, "{skill}"),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn arms_parse_and_print() {
        assert_eq!("PSM2".parse::<Arm>().unwrap(), Arm::PSM2);
        assert_eq!(Arm::PSM1.to_string(), "PSM1");
        for bad in ["PSM0", "PSM10", "psm1", "ECM", "PSM", "PSM+1"] {
            assert!(bad.parse::<Arm>().is_err(), "{bad}");
        }
        assert_eq!(
            "ECM".parse::<Arm>().unwrap_err().to_string(),
            "`ECM` is not an arm (expected PSM1 … PSM9)"
        );
    }

    #[test]
    fn completion_events_follow_the_vocabulary() {
        let close = SkillAction::Jaw {
            arm: Arm::PSM1,
            to: JawTarget::Closed,
        };
        assert_eq!(
            close.completion_event(&Outcome::Done).unwrap(),
            "PSM1.grasped"
        );
        assert_eq!(
            close.completion_event(&Outcome::Missed).unwrap(),
            "PSM1.missed"
        );
        let mv = SkillAction::Move {
            arm: Arm::PSM2,
            to: MoveTarget::AboveBowl,
        };
        assert_eq!(mv.completion_event(&Outcome::Done).unwrap(), "PSM2.arrived");
        assert_eq!(mv.completion_event(&Outcome::Missed), None);
        assert_eq!(
            mv.completion_event(&Outcome::Fault("ik".into())).unwrap(),
            "PSM2.fault"
        );
        assert_eq!(mv.to_string(), "move PSM2 above_bowl");
        let look = SkillAction::Look { arm: None };
        assert_eq!(look.completion_event(&Outcome::Done).unwrap(), "look.done");
        let assign = SkillAction::Assign {
            arms: vec![Arm::PSM1, Arm::PSM2],
            split: AssignSplit::Even,
        };
        assert_eq!(assign.possible_events(), ["assign.done", "assign.fault"]);
        assert_eq!(assign.to_string(), "assign PSM1 PSM2");
        // The even split is the element without `split`: its trace reads as before.
        assert_eq!(
            serde_json::to_value(&assign).unwrap(),
            serde_json::json!({"skill": "assign", "arms": ["PSM1", "PSM2"]})
        );
        let balanced = SkillAction::Assign {
            arms: vec![Arm::PSM1, Arm::PSM2],
            split: AssignSplit::Balanced,
        };
        assert_eq!(balanced.to_string(), "assign PSM1 PSM2 balanced");
        assert_eq!(
            serde_json::to_value(&balanced).unwrap()["split"],
            "balanced"
        );
    }

    #[test]
    fn keywords_parse_with_a_helpful_error() {
        assert_eq!(
            parse_keyword("above_bowl", &MOVE_TARGETS).unwrap(),
            MoveTarget::AboveBowl
        );
        let err = parse_keyword("bowl", &MOVE_TARGETS)
            .unwrap_err()
            .to_string();
        assert!(
            err.starts_with("`bowl` is not one of above_piece, piece, above_bowl"),
            "{err}"
        );
    }
}
