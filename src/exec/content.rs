//! The loader's half for executable content: `<raise>` and the `ps:` action elements with their
//! attributes checked, and the check that every transition's event can be raised by the plan.

use std::collections::BTreeSet;

use roxmltree::Node;
use serde::Serialize;

use super::action::{
    parse_keyword, Action, Arm, ArmNameError, KeywordError, SkillAction, EXTRACT_UNTIL,
    JAW_TARGETS, MOVE_TARGETS,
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

    fn action(&mut self, node: Node, parent: Node) -> Option<Action> {
        let (ns, name) = (node.tag_name().namespace(), node.tag_name().name());
        let spec: Option<(&[&str], &[&str])> = match (ns, name) {
            (Some(SCXML_NS), "raise") => Some((&["event"], &[])),
            (Some(PS_NS), "move") => Some((&["arm", "to"], &[])),
            (Some(PS_NS), "jaw") => Some((&["arm", "to"], &[])),
            (Some(PS_NS), "look") => Some((&[], &["arm"])),
            (Some(PS_NS), "assign") => Some((&["arms"], &[])),
            (Some(PS_NS), "pick" | "next_throw" | "insert") => Some((&["arm"], &[])),
            (Some(PS_NS), "extract") => Some((&["arm", "until"], &[])),
            (Some(PS_NS), "acquire" | "release") => Some((&["resource", "arm"], &[])),
            (Some(PS_NS), "coordinate") => Some((&["arms"], &["yield"])),
            _ => None,
        };
        let Some((required, optional)) = spec else {
            self.error(
                node.range().start,
                format!(
                    "unknown action <{}> in <{}> (allowed: raise, ps:move, ps:jaw, ps:look, ps:assign, ps:pick, ps:next_throw, ps:insert, ps:extract, ps:acquire, ps:release, ps:coordinate)",
                    qname(node),
                    qname(parent)
                ),
            );
            return None;
        };
        let all: Vec<&str> = required.iter().chain(optional).copied().collect();
        self.check_attrs(node, &all, &[]);
        for r in required {
            if node.attribute(*r).is_none() {
                self.error(node.range().start, format!("<{}> needs `{r}`", qname(node)));
                return None;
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
        let mut bad = false;
        let mut value =
            |loader: &mut Self, key: &str, parse: &dyn Fn(&str) -> Result<(), AttrError>| {
                if let Some(attr) = find_attr(node, None, key) {
                    if let Err(e) = parse(attr.value()) {
                        loader.attr_error(&attr, format!("<{}> {key}: {e}", qname(node)));
                        bad = true;
                    }
                }
            };
        value(self, "arm", &arm_name);
        value(self, "arms", &arm_list);
        value(self, "resource", &resource_name);
        value(self, "event", &event_name);
        let to = node.attribute("to").unwrap_or("");
        match name {
            "move" => value(self, "to", &|s| keyword(s, &MOVE_TARGETS)),
            "coordinate" => value(self, "yield", &|s| keyword(s, &MOVE_TARGETS)),
            "jaw" => value(self, "to", &|s| keyword(s, &JAW_TARGETS)),
            "extract" => value(self, "until", &|s| keyword(s, &EXTRACT_UNTIL)),
            _ => {}
        }
        if bad {
            return None;
        }
        let arm = || node.attribute("arm").and_then(|a| a.parse::<Arm>().ok());
        let resource = || node.attribute("resource").unwrap_or_default().to_owned();
        Some(match name {
            "raise" => Action::Raise {
                event: node.attribute("event")?.to_owned(),
            },
            "acquire" => Action::Acquire {
                resource: resource(),
                arm: arm()?,
            },
            "release" => Action::Release {
                resource: resource(),
                arm: arm()?,
            },
            "coordinate" => Action::Coordinate {
                arms: node
                    .attribute("arms")?
                    .split_whitespace()
                    .filter_map(|a| a.parse().ok())
                    .collect(),
                yield_to: node
                    .attribute("yield")
                    .and_then(|y| parse_keyword(y, &MOVE_TARGETS).ok()),
            },
            other => Action::Skill(match other {
                "move" => SkillAction::Move {
                    arm: arm()?,
                    to: parse_keyword(to, &MOVE_TARGETS).ok()?,
                },
                "jaw" => SkillAction::Jaw {
                    arm: arm()?,
                    to: parse_keyword(to, &JAW_TARGETS).ok()?,
                },
                "look" => SkillAction::Look { arm: arm() },
                "assign" => SkillAction::Assign {
                    arms: node
                        .attribute("arms")?
                        .split_whitespace()
                        .filter_map(|a| a.parse().ok())
                        .collect(),
                },
                "pick" => SkillAction::Pick { arm: arm()? },
                "next_throw" => SkillAction::NextThrow { arm: arm()? },
                "insert" => SkillAction::Insert { arm: arm()? },
                _ => SkillAction::Extract {
                    arm: arm()?,
                    until: parse_keyword(node.attribute("until")?, &EXTRACT_UNTIL).ok()?,
                },
            }),
        })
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

fn arm_name(s: &str) -> Result<(), AttrError> {
    s.parse::<Arm>()?;
    Ok(())
}

/// `arms`: one arm or more, separated by white space.
fn arm_list(s: &str) -> Result<(), AttrError> {
    if s.split_whitespace().next().is_none() {
        return Err(AttrError::NoArm);
    }
    s.split_whitespace().try_for_each(arm_name)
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

fn keyword<T: Serialize + Copy>(s: &str, all: &[T]) -> Result<(), AttrError> {
    parse_keyword(s, all)?;
    Ok(())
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
