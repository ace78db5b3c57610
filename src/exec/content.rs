//! The loader's half for executable content: `<raise>` and the `ps:` action elements with their
//! attributes checked, and the check that every transition's event can be raised by the plan.

use std::collections::BTreeSet;

use roxmltree::Node;
use serde::Serialize;

use super::action::{
    parse_keyword, Action, Arm, ArmNameError, KeywordError, SkillAction, ASSIGN_SPLITS,
    EXTRACT_UNTIL, JAW_TARGETS, MOVE_TARGETS,
};
use super::document::{Document, StateKind};
use super::event::{descriptor_matches, is_valid_descriptor, is_valid_event_name};
use super::loader::{find_attr, is_valid_id, qname, Loader, PS_NS, SCXML_NS};

impl Loader<'_, '_> {
    /// The actions inside `<onentry>`, `<onexit>` or a transition.
    pub(super) fn executable(&mut self, node: Node) -> Vec<Action> {
        let mut actions = Vec::new();
        for child in node.children() {
            if !self.is_element_child(child, node) {
                continue;
            }
            if let Some(action) = self.action(child, node) {
                actions.push(action);
            }
        }
        actions
    }

    /// One action element: its shape checked, then its attribute values, then read by its kind.
    /// `None` if it is unknown or anything about it is wrong (reported).
    fn action(&mut self, node: Node, parent: Node) -> Option<Action> {
        let Some((required, optional)) = attributes_of(node) else {
            self.error(
                node.range().start,
                format!(
                    "unknown action <{}> in <{}> (allowed: raise, ps:move, ps:jaw, ps:look, ps:assign, ps:schedule, ps:pick, ps:next_throw, ps:insert, ps:extract, ps:acquire, ps:release, ps:coordinate)",
                    qname(node),
                    qname(parent)
                ),
            );
            return None;
        };
        if !self.action_shape(node, required, optional) {
            return None;
        }
        let common_ok = self.common_values(node);
        let action = match node.tag_name().name() {
            "raise" => raise(node),
            "acquire" | "release" => lock(node),
            "coordinate" => self.coordinate(node),
            "move" => self.move_to(node),
            "jaw" => self.jaw(node),
            "look" => Some(Action::Skill(SkillAction::Look { arm: arm_of(node) })),
            "assign" | "schedule" => self.assign(node),
            "pick" | "next_throw" | "insert" => arm_only(node),
            _ => self.extract(node),
        };
        action.filter(|_| common_ok)
    }

    /// An action element's attributes (none unknown, each required one there) and content (none);
    /// `false` if a required attribute is missing (then its content is not looked at).
    fn action_shape(&mut self, node: Node, required: &[&str], optional: &[&str]) -> bool {
        let all: Vec<&str> = required.iter().chain(optional).copied().collect();
        self.check_attrs(node, &all, &[]);
        for r in required {
            if node.attribute(*r).is_none() {
                self.error(node.range().start, format!("<{}> needs `{r}`", qname(node)));
                return false;
            }
        }
        for child in node.children() {
            if child.is_element()
                || (child.is_text() && !child.text().unwrap_or("").trim().is_empty())
            {
                self.error(
                    child.range().start,
                    format!("<{}> holds nothing", qname(node)),
                );
            }
        }
        true
    }

    /// The values of `arm`, `arms`, `resource` and `event`, checked on every action element that
    /// has them (allowed there or not); whether all are good.
    fn common_values(&mut self, node: Node) -> bool {
        let good = [
            self.value(node, "arm", arm_name).is_ok(),
            self.value(node, "arms", arm_list).is_ok(),
            self.value(node, "resource", resource_name).is_ok(),
            self.value(node, "event", event_name).is_ok(),
        ];
        good.iter().all(|g| *g)
    }

    /// `key`'s value read by `parse` (`Ok(None)` if the element has no such attribute); a bad value
    /// is reported at the value, as `<ps:NAME> KEY: what is wrong`.
    fn value<T>(
        &mut self,
        node: Node,
        key: &str,
        parse: impl FnOnce(&str) -> Result<T, AttrError>,
    ) -> Result<Option<T>, Reported> {
        let Some(attr) = find_attr(node, None, key) else {
            return Ok(None);
        };
        parse(attr.value()).map(Some).map_err(|e| {
            self.attr_error(&attr, format!("<{}> {key}: {e}", qname(node)));
            Reported
        })
    }

    /// `<ps:coordinate arms=".." yield=".." make_way=".."/>`.
    fn coordinate(&mut self, node: Node) -> Option<Action> {
        let yield_to = self
            .value(node, "yield", |s| keyword(s, &MOVE_TARGETS))
            .ok()?;
        let make_way = self
            .value(node, "make_way", |s| keyword(s, &MOVE_TARGETS))
            .ok()?;
        Some(Action::Coordinate {
            arms: arms_of(node)?,
            yield_to,
            make_way,
        })
    }

    /// `<ps:move arm=".." to=".."/>`.
    fn move_to(&mut self, node: Node) -> Option<Action> {
        let to = self
            .value(node, "to", |s| keyword(s, &MOVE_TARGETS))
            .ok()??;
        Some(Action::Skill(SkillAction::Move {
            arm: arm_of(node)?,
            to,
        }))
    }

    /// `<ps:jaw arm=".." to="open|closed"/>`.
    fn jaw(&mut self, node: Node) -> Option<Action> {
        let to = self
            .value(node, "to", |s| keyword(s, &JAW_TARGETS))
            .ok()??;
        Some(Action::Skill(SkillAction::Jaw {
            arm: arm_of(node)?,
            to,
        }))
    }

    /// `<ps:assign arms=".." split="even|balanced"/>` and `<ps:schedule arms=".."/>`.
    fn assign(&mut self, node: Node) -> Option<Action> {
        let split = self
            .value(node, "split", |s| keyword(s, &ASSIGN_SPLITS))
            .ok()?
            .unwrap_or_default();
        let arms = arms_of(node)?;
        Some(Action::Skill(match node.tag_name().name() {
            "schedule" => SkillAction::Schedule { arms },
            _ => SkillAction::Assign { arms, split },
        }))
    }

    /// `<ps:extract arm=".." until="partial|out"/>`.
    fn extract(&mut self, node: Node) -> Option<Action> {
        let until = self
            .value(node, "until", |s| keyword(s, &EXTRACT_UNTIL))
            .ok()??;
        Some(Action::Skill(SkillAction::Extract {
            arm: arm_of(node)?,
            until,
        }))
    }

    /// Every transition's descriptors must match an event this plan can raise.
    pub(super) fn check_events(&mut self, doc: &Document) {
        let mut known = BTreeSet::new();
        for action in doc.all_actions() {
            match action {
                Action::Raise { event } => {
                    known.insert(event.clone());
                }
                Action::Acquire { resource, arm } => {
                    known.insert(format!("{resource}.granted.{arm}"));
                }
                Action::Release { .. } | Action::Coordinate { .. } => {}
                Action::Skill(skill) => known.extend(skill.possible_events()),
            }
        }
        for s in doc.states.iter().skip(1) {
            if matches!(s.kind, StateKind::Compound | StateKind::Parallel) {
                known.insert(format!("done.state.{}", s.id));
            }
        }
        for t in &doc.transitions {
            for d in &t.events {
                if is_valid_descriptor(d) && !any_known_matches(&known, d) {
                    let msg = format!(
                        "no action, raise, lock or state of this plan raises an event matching `{d}`"
                    );
                    self.push_at(t.pos, msg);
                }
            }
        }
    }
}

/// What is wrong with an action attribute's value (the loader puts `<ps:NAME> KEY: ` before it).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
enum AttrError {
    #[error(transparent)]
    Arm(#[from] ArmNameError),
    #[error("name at least one arm")]
    NoArm,
    #[error("`{0}` is not a resource name")]
    NotAResource(String),
    #[error("`{0}` is not an event name")]
    NotAnEvent(String),
    #[error(transparent)]
    Keyword(#[from] KeywordError),
}

fn arm_name(s: &str) -> Result<Arm, AttrError> {
    Ok(s.parse::<Arm>()?)
}

/// `arms`: one arm or more, separated by white space.
fn arm_list(s: &str) -> Result<(), AttrError> {
    if s.split_whitespace().next().is_none() {
        return Err(AttrError::NoArm);
    }
    s.split_whitespace().try_for_each(|a| arm_name(a).map(drop))
}

fn resource_name(s: &str) -> Result<(), AttrError> {
    if is_valid_id(s) {
        Ok(())
    } else {
        Err(AttrError::NotAResource(s.to_owned()))
    }
}

fn event_name(s: &str) -> Result<(), AttrError> {
    if is_valid_event_name(s) {
        Ok(())
    } else {
        Err(AttrError::NotAnEvent(s.to_owned()))
    }
}

fn keyword<T: Serialize + Copy>(s: &str, all: &[T]) -> Result<T, AttrError> {
    Ok(parse_keyword(s, all)?)
}

/// The attributes an action element takes (required, optional); `None`: not an action.
fn attributes_of(node: Node) -> Option<(&'static [&'static str], &'static [&'static str])> {
    let (ns, name) = (node.tag_name().namespace(), node.tag_name().name());
    match (ns, name) {
        (Some(SCXML_NS), "raise") => Some((&["event"], &[])),
        (Some(PS_NS), "move") => Some((&["arm", "to"], &[])),
        (Some(PS_NS), "jaw") => Some((&["arm", "to"], &[])),
        (Some(PS_NS), "look") => Some((&[], &["arm"])),
        (Some(PS_NS), "assign") => Some((&["arms"], &["split"])),
        (Some(PS_NS), "schedule") => Some((&["arms"], &[])),
        (Some(PS_NS), "pick" | "next_throw" | "insert") => Some((&["arm"], &[])),
        (Some(PS_NS), "extract") => Some((&["arm", "until"], &[])),
        (Some(PS_NS), "acquire" | "release") => Some((&["resource", "arm"], &[])),
        (Some(PS_NS), "coordinate") => Some((&["arms"], &["yield", "make_way"])),
        _ => None,
    }
}

/// A bad attribute value, already in the loader's errors.
struct Reported;

/// The element's `arm` (its value checked before).
fn arm_of(node: Node) -> Option<Arm> {
    node.attribute("arm").and_then(|a| a.parse::<Arm>().ok())
}

/// The element's `arms` (its value checked before).
fn arms_of(node: Node) -> Option<Vec<Arm>> {
    let arms = node.attribute("arms")?.split_whitespace();
    Some(arms.filter_map(|a| a.parse().ok()).collect())
}

/// `<raise event=".."/>`.
fn raise(node: Node) -> Option<Action> {
    Some(Action::Raise {
        event: node.attribute("event")?.to_owned(),
    })
}

/// `<ps:acquire resource=".." arm=".."/>` and `<ps:release ../>`.
fn lock(node: Node) -> Option<Action> {
    let resource = node.attribute("resource").unwrap_or_default().to_owned();
    let arm = arm_of(node)?;
    Some(match node.tag_name().name() {
        "acquire" => Action::Acquire { resource, arm },
        _ => Action::Release { resource, arm },
    })
}

/// `<ps:pick arm=".."/>`, `<ps:next_throw ../>` and `<ps:insert ../>`.
fn arm_only(node: Node) -> Option<Action> {
    let arm = arm_of(node)?;
    Some(Action::Skill(match node.tag_name().name() {
        "pick" => SkillAction::Pick { arm },
        "next_throw" => SkillAction::NextThrow { arm },
        _ => SkillAction::Insert { arm },
    }))
}

/// Whether a descriptor matches one of the events: the event itself, or one under it (`d.` prefix),
/// found in O(log n) in the sorted set (a scan of every event made checking large plans quadratic).
fn any_known_matches(known: &BTreeSet<String>, descriptor: &str) -> bool {
    let d = descriptor.strip_suffix(".*").unwrap_or(descriptor);
    let d = d.strip_suffix('.').unwrap_or(d);
    if d == "*" {
        return !known.is_empty();
    }
    let under = format!("{d}.");
    known.contains(d)
        || known
            .range::<str, _>((
                std::ops::Bound::Included(under.as_str()),
                std::ops::Bound::Unbounded,
            ))
            .next()
            .is_some_and(|e| e.starts_with(&under) && descriptor_matches(descriptor, e))
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;
    use proptest::test_runner::{Config, RngAlgorithm, TestRng, TestRunner};

    /// The sorted-set lookup agrees with matching every known event, over random names (fixed seed).
    #[test]
    fn the_prefix_lookup_agrees_with_the_scan() {
        let name = "(a|b|ab|a-b|b_1)(\\.(a|b|ab|x)){0,3}";
        let descriptor = prop_oneof![
            Just("*".to_owned()),
            name.prop_map(|n| n.to_owned()),
            name.prop_map(|n| format!("{n}.*")),
        ];
        let config = Config {
            cases: 3000,
            failure_persistence: None,
            ..Config::default()
        };
        let mut runner =
            TestRunner::new_with_rng(config, TestRng::from_seed(RngAlgorithm::ChaCha, &[9; 32]));
        let known = proptest::collection::btree_set(name, 0..8);
        runner
            .run(&(known, descriptor), |(known, d)| {
                let scan = known.iter().any(|e| descriptor_matches(&d, e));
                prop_assert_eq!(any_known_matches(&known, &d), scan, "{} in {:?}", d, known);
                Ok(())
            })
            .unwrap();
    }
}
