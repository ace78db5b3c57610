//! Reads an SCXML plan with roxmltree into a [`Document`], rejecting anything outside the documented
//! subset (unknown element, attribute, state id, guard or event) with `file:line:column` errors.

use std::collections::HashMap;
use std::fmt;
use std::path::{Path, PathBuf};

use roxmltree::{Attribute, Node};

use super::action::{Action, Arm};
use super::document::{Document, SourcePos, StateIdx, StateKind, StateNode, Transition};
use super::event::is_valid_descriptor;
use super::guard::parse_guard;
use super::template::{Expansion, Template, DEFAULT_ARMS};

/// The W3C SCXML namespace (every SCXML element lives in it).
pub const SCXML_NS: &str = "http://www.w3.org/2005/07/scxml";
/// The parsurg namespace for actions and the `ps:task` attribute.
pub const PS_NS: &str = "https://parsurg.dev/scxml";
/// How deep elements may nest in a plan (`<scxml>` is level 1). Every walk over a plan (loading,
/// drawing, the interpreter's entry and exit sets) recurses at most this deep, so no file can
/// exhaust the stack; a plan of any number of states fits, nested up to this depth.
pub const MAX_NESTING: usize = 256;

/// One problem in a plan file, at a position.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct PlanError {
    pub file: PathBuf,
    pub pos: SourcePos,
    pub message: String,
}

impl fmt::Display for PlanError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let (line, col) = (self.pos.line, self.pos.column);
        write!(f, "{}:{line}:{col}: {}", self.file.display(), self.message)
    }
}

/// Every problem found in a plan file (at least one), in file order.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub struct PlanErrors(pub Vec<PlanError>);

impl fmt::Display for PlanErrors {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for (i, e) in self.0.iter().enumerate() {
            if i > 0 {
                writeln!(f)?;
            }
            write!(f, "{e}")?;
        }
        Ok(())
    }
}

/// Loads and checks a plan file, a template expanded for [`DEFAULT_ARMS`] (the paper's two-arm
/// scenes); [`load_plan_for`] expands it for a scene's arms.
pub fn load_plan(path: &Path) -> Result<Document, PlanErrors> {
    load_plan_for(path, &DEFAULT_ARMS)
}

/// Loads and checks a plan file, a template expanded for `arms` (a plain plan is read as it is).
pub fn load_plan_for(path: &Path, arms: &[Arm]) -> Result<Document, PlanErrors> {
    match std::fs::read_to_string(path) {
        Ok(text) => load_plan_str_for(&text, path, arms),
        Err(e) => Err(PlanErrors(vec![PlanError {
            file: path.to_owned(),
            pos: SourcePos::default(),
            message: format!("cannot read the plan: {e}"),
        }])),
    }
}

/// Loads and checks plan text (a template expanded for [`DEFAULT_ARMS`]); `file` names it in errors.
pub fn load_plan_str(text: &str, file: &Path) -> Result<Document, PlanErrors> {
    load_plan_str_for(text, file, &DEFAULT_ARMS)
}

/// Loads and checks plan text, a template expanded for `arms`; `file` names it in errors.
pub fn load_plan_str_for(text: &str, file: &Path, arms: &[Arm]) -> Result<Document, PlanErrors> {
    let template = Template::parse(text, file)?;
    let expansion = template.expand(arms)?;
    load_expansion(&template, &expansion)
}

/// Loads and checks a template's expansion; errors name the template's file, line and column.
pub fn load_expansion(template: &Template, expansion: &Expansion) -> Result<Document, PlanErrors> {
    let file = template.file();
    let parsed;
    let (xml, map) = if expansion.is_plain() {
        (template.xml(), None)
    } else {
        // The template parsed and replaced values are escaped, so this holds but for a bug.
        parsed = roxmltree::Document::parse(&expansion.text).map_err(|e| {
            let arms: Vec<String> = expansion.arms.iter().map(Arm::to_string).collect();
            PlanErrors(vec![PlanError {
                file: file.to_owned(),
                pos: SourcePos::default(),
                message: format!(
                    "the expansion for {} is not well-formed XML: {e}",
                    arms.join(",")
                ),
            }])
        })?;
        (&parsed, Some(expansion))
    };
    let positions = Positions {
        text: template.text(),
        lines: template.lines(),
        map,
    };
    if let Some(too_deep) = nested_too_deep(xml) {
        return Err(PlanErrors(vec![PlanError {
            file: file.to_owned(),
            pos: positions.pos(too_deep.range().start),
            message: format!(
                "<{}> is nested {} elements deep: plans nest at most {MAX_NESTING} deep",
                qname(too_deep),
                MAX_NESTING + 1
            ),
        }]));
    }
    let mut loader = Loader {
        xml,
        positions,
        file: file.to_owned(),
        errors: Vec::new(),
        states: Vec::new(),
        transitions: Vec::new(),
        raw: Vec::new(),
        ids: HashMap::new(),
    };
    let doc = loader.run();
    if loader.errors.is_empty() {
        Ok(doc)
    } else {
        loader.errors.sort_by_key(|e| (e.pos.line, e.pos.column));
        // The copies of one template line for several arms can make the same error.
        loader.errors.dedup();
        Err(PlanErrors(loader.errors))
    }
}

/// Template positions of offsets in the text the loader reads.
pub(super) struct Positions<'x> {
    text: &'x str,
    lines: &'x LineIndex,
    map: Option<&'x Expansion>,
}

impl Positions<'_> {
    fn pos(&self, offset: usize) -> SourcePos {
        let offset = self.map.map_or(offset, |m| m.template_offset(offset));
        self.lines.pos(self.text, offset)
    }
}

/// The first element nested deeper than [`MAX_NESTING`], found without recursion.
fn nested_too_deep<'a, 'i>(xml: &'a roxmltree::Document<'i>) -> Option<Node<'a, 'i>> {
    // Node ids number the nodes in document order, parents before children.
    let mut depth: Vec<u32> = Vec::new();
    for node in xml.root().descendants() {
        let at = node.id().get_usize();
        if depth.len() <= at {
            depth.resize(at + 1, 0);
        }
        let parent = node.parent().map_or(0, |p| depth[p.id().get_usize()]);
        depth[at] = parent + u32::from(node.is_element());
        if depth[at] as usize > MAX_NESTING {
            return Some(node);
        }
    }
    None
}

/// Line starts of the text, for `line:column` of an offset in O(log n) (roxmltree's `text_pos_at`
/// scans from the start of the text, which made checking a large plan quadratic).
pub(super) struct LineIndex {
    starts: Vec<usize>,
}

impl LineIndex {
    pub(super) fn new(text: &str) -> Self {
        let mut starts = vec![0];
        starts.extend(
            text.bytes()
                .enumerate()
                .filter(|(_, b)| *b == b'\n')
                .map(|(i, _)| i + 1),
        );
        Self { starts }
    }

    /// As roxmltree's `text_pos_at`: 1-based line, and column in characters.
    pub(super) fn pos(&self, text: &str, offset: usize) -> SourcePos {
        let offset = offset.min(text.len());
        let line = self.starts.partition_point(|&s| s <= offset);
        let start = self.starts[line - 1];
        let column = text.get(start..offset).map_or(0, |t| t.chars().count()) + 1;
        SourcePos {
            line: line as u32,
            column: column as u32,
        }
    }
}

/// Text to resolve once every state id is known.
struct Raw {
    /// `None` for a state's default initial transition.
    transition: usize,
    targets: Option<(String, SourcePos)>,
    cond: Option<(String, SourcePos)>,
    events: Option<(String, SourcePos)>,
}

pub(super) struct Loader<'x, 'i> {
    xml: &'x roxmltree::Document<'i>,
    positions: Positions<'x>,
    file: PathBuf,
    errors: Vec<PlanError>,
    states: Vec<StateNode>,
    transitions: Vec<Transition>,
    raw: Vec<Raw>,
    /// Each state id (the first state that has it).
    ids: HashMap<String, StateIdx>,
}

const STATE_CHILDREN: &[&str] = &[
    "onentry",
    "onexit",
    "transition",
    "initial",
    "state",
    "parallel",
    "final",
];

impl Loader<'_, '_> {
    fn pos(&self, offset: usize) -> SourcePos {
        self.positions.pos(offset)
    }

    pub(super) fn error(&mut self, offset: usize, message: String) {
        let pos = self.pos(offset);
        self.errors.push(PlanError {
            file: self.file.clone(),
            pos,
            message,
        });
    }

    pub(super) fn attr_error(&mut self, attr: &Attribute, message: String) {
        self.error(attr.range_value().start, message);
    }

    fn run(&mut self) -> Document {
        let root = self.xml.root_element();
        let mut doc = Document {
            file: self.file.clone(),
            name: None,
            task: None,
            states: Vec::new(),
            transitions: Vec::new(),
        };
        if root.tag_name().name() != "scxml" || root.tag_name().namespace() != Some(SCXML_NS) {
            self.error(
                root.range().start,
                format!("the root element must be <scxml xmlns=\"{SCXML_NS}\">"),
            );
            return doc;
        }
        self.check_attrs(
            root,
            &["version", "name", "initial", "datamodel"],
            &["task"],
        );
        doc.name = root.attribute("name").map(str::to_owned);
        doc.task = root.attribute((PS_NS, "task")).map(str::to_owned);
        if let Some(attr) = find_attr(root, None, "datamodel") {
            if attr.value() != "null" {
                self.attr_error(&attr, "only datamodel=\"null\" is supported".into());
            }
        }
        if let Some(task) = find_attr(root, Some(PS_NS), "task") {
            if !["debridement", "mts"].contains(&task.value()) {
                self.attr_error(
                    &task,
                    format!("ps:task `{}` is not debridement or mts", task.value()),
                );
            }
        }
        self.states.push(StateNode {
            id: String::new(),
            kind: StateKind::Root,
            parent: None,
            children: Vec::new(),
            initial: None,
            transitions: Vec::new(),
            onentry: Vec::new(),
            onexit: Vec::new(),
            pos: self.pos(root.range().start),
        });
        for child in self.element_children(root, &["state", "parallel", "final"]) {
            self.state(child, Document::ROOT);
        }
        self.default_initial(Document::ROOT, root);
        self.resolve();
        doc.states = std::mem::take(&mut self.states);
        doc.transitions = std::mem::take(&mut self.transitions);
        self.check_events(&doc);
        if self.errors.is_empty() {
            for (pos, message) in super::reach::coordination_deadlocks(&doc) {
                self.push_at(pos, message);
            }
        }
        doc
    }

    /// Whether `child` of `parent` is an element; non-blank text there is reported as an error
    /// (comments, processing instructions and white space are passed over).
    pub(super) fn is_element_child(&mut self, child: Node, parent: Node) -> bool {
        if child.is_text() && !child.text().unwrap_or("").trim().is_empty() {
            self.error(
                child.range().start,
                format!("unexpected text in <{}>", qname(parent)),
            );
        }
        child.is_element()
    }

    /// The element children of `node`, reporting text and elements not in `allowed`.
    fn element_children<'a, 'i2>(
        &mut self,
        node: Node<'a, 'i2>,
        allowed: &[&str],
    ) -> Vec<Node<'a, 'i2>> {
        let mut out = Vec::new();
        for child in node.children() {
            if !self.is_element_child(child, node) {
                continue;
            }
            let name = child.tag_name();
            if name.namespace() == Some(SCXML_NS) && allowed.contains(&name.name()) {
                out.push(child);
            } else {
                self.error(
                    child.range().start,
                    format!(
                        "unknown element <{}> in <{}> (allowed: {})",
                        qname(child),
                        qname(node),
                        allowed.join(", ")
                    ),
                );
            }
        }
        out
    }

    /// Reports attributes outside `plain` (no namespace) and `ps` (parsurg namespace).
    pub(super) fn check_attrs(&mut self, node: Node, plain: &[&str], ps: &[&str]) {
        for attr in node.attributes() {
            let ok = match attr.namespace() {
                None => plain.contains(&attr.name()),
                Some(PS_NS) => ps.contains(&attr.name()),
                Some(_) => false,
            };
            if !ok {
                let mut allowed: Vec<String> = plain.iter().map(|s| s.to_string()).collect();
                allowed.extend(ps.iter().map(|s| format!("ps:{s}")));
                self.error(
                    attr.range().start,
                    format!(
                        "unknown attribute `{}` on <{}> (allowed: {})",
                        attr_qname(&attr),
                        qname(node),
                        if allowed.is_empty() {
                            "none".into()
                        } else {
                            allowed.join(", ")
                        }
                    ),
                );
            }
        }
    }

    /// A `<state>`, `<parallel>` or `<final>` under `parent`, with everything inside it.
    fn state(&mut self, node: Node, parent: StateIdx) {
        let tag = node.tag_name().name();
        let (kind, plain, children): (StateKind, &[&str], &[&str]) = match tag {
            "state" => (StateKind::Atomic, &["id", "initial"], STATE_CHILDREN),
            "parallel" => (
                StateKind::Parallel,
                &["id"],
                &["onentry", "onexit", "transition", "state", "parallel"],
            ),
            _ => (StateKind::Final, &["id"], &["onentry", "onexit"]),
        };
        self.check_attrs(node, plain, &[]);
        let id = self.state_id(node, tag);
        let idx = self.states.len();
        self.ids.entry(id.clone()).or_insert(idx);
        self.states.push(StateNode {
            id,
            kind,
            parent: Some(parent),
            children: Vec::new(),
            initial: None,
            transitions: Vec::new(),
            onentry: Vec::new(),
            onexit: Vec::new(),
            pos: self.pos(node.range().start),
        });
        self.states[parent].children.push(idx);
        let initial_element = self.state_content(node, idx, children);
        if kind == StateKind::Atomic && !self.states[idx].children.is_empty() {
            self.states[idx].kind = StateKind::Compound;
        }
        self.state_initial(node, idx, initial_element);
    }

    /// The state's id, checked (well-formed, not used before); a made-up one if it has none.
    fn state_id(&mut self, node: Node, tag: &str) -> String {
        let id = match node.attribute("id") {
            Some(id) => id.to_owned(),
            None => {
                self.error(node.range().start, format!("<{tag}> needs an id"));
                format!("_{}", self.states.len())
            }
        };
        if let Some(attr) = find_attr(node, None, "id") {
            if !is_valid_id(&id) {
                self.attr_error(
                    &attr,
                    format!(
                        "state id `{id}`: use letters, digits and `_` (not starting with a digit)"
                    ),
                );
            } else if let Some(&prev) = self.ids.get(&id) {
                let p = self.states[prev].pos;
                let message = if p == self.pos(node.range().start) {
                    // Two copies of one <ps:each-arm> state.
                    format!(
                        "state id `{id}` is the same in every arm's copy of this state: put `{{arm}}` in it"
                    )
                } else {
                    format!("state id `{id}` is already used at {}:{}", p.line, p.column)
                };
                self.attr_error(&attr, message);
            }
        }
        id
    }

    /// What state `idx` holds (the `allowed` elements): entry and exit actions, transitions and
    /// child states, in document order; its `<initial>` element, if it has one, is returned.
    fn state_content<'a, 'i2>(
        &mut self,
        node: Node<'a, 'i2>,
        idx: StateIdx,
        allowed: &[&str],
    ) -> Option<Node<'a, 'i2>> {
        let mut initial_element = None;
        for child in self.element_children(node, allowed) {
            match child.tag_name().name() {
                "onentry" | "onexit" => {
                    self.check_attrs(child, &[], &[]);
                    let actions = self.executable(child);
                    let s = &mut self.states[idx];
                    if child.tag_name().name() == "onentry" {
                        s.onentry.push(actions);
                    } else {
                        s.onexit.push(actions);
                    }
                }
                "transition" => {
                    let t = self.transition(child, idx);
                    self.states[idx].transitions.push(t);
                }
                "initial" => {
                    if initial_element.is_some() {
                        self.error(
                            child.range().start,
                            "a state has at most one <initial>".into(),
                        );
                    }
                    initial_element = Some(child);
                }
                _ => self.state(child, idx),
            }
        }
        initial_element
    }

    /// State `idx`'s initial child: from `initial=`, from its `<initial>` element, or by default
    /// the first child state; either given to a state without child states is an error.
    fn state_initial(&mut self, node: Node, idx: StateIdx, initial_element: Option<Node>) {
        let compound = self.states[idx].kind == StateKind::Compound;
        let initial_attr = find_attr(node, None, "initial");
        match (initial_attr, initial_element) {
            (Some(attr), Some(el)) => {
                self.error(
                    el.range().start,
                    "use either initial= or <initial>, not both".into(),
                );
                let _ = attr;
            }
            (Some(attr), None) if !compound => {
                self.attr_error(&attr, "initial= on a state without child states".into());
            }
            (None, Some(el)) if !compound => {
                self.error(
                    el.range().start,
                    "<initial> in a state without child states".into(),
                );
            }
            (Some(attr), None) => {
                let value = (attr.value().to_owned(), self.pos(attr.range_value().start));
                self.add_initial(idx, Some(value), Vec::new(), node);
            }
            (None, Some(el)) => self.initial_element(idx, el),
            (None, None) if compound => self.default_initial(idx, node),
            (None, None) => {}
        }
    }

    /// `<initial><transition target=".."/></initial>`.
    fn initial_element(&mut self, idx: StateIdx, el: Node) {
        self.check_attrs(el, &[], &[]);
        let transitions = self.element_children(el, &["transition"]);
        let [t] = transitions.as_slice() else {
            self.error(
                el.range().start,
                "<initial> holds exactly one <transition>".into(),
            );
            return;
        };
        self.check_attrs(*t, &["target"], &[]);
        let Some(attr) = find_attr(*t, None, "target") else {
            self.error(
                t.range().start,
                "the <initial> transition needs a target".into(),
            );
            return;
        };
        let value = (attr.value().to_owned(), self.pos(attr.range_value().start));
        let actions = self.executable(*t);
        self.add_initial(idx, Some(value), actions, *t);
    }

    /// A compound state's (or the root's) default initial transition: `initial=`, else the first child.
    fn default_initial(&mut self, idx: StateIdx, node: Node) {
        if idx == Document::ROOT {
            if let Some(attr) = find_attr(node, None, "initial") {
                let value = (attr.value().to_owned(), self.pos(attr.range_value().start));
                self.add_initial(idx, Some(value), Vec::new(), node);
                return;
            }
        }
        match self.states[idx].children.first() {
            Some(&first) => {
                let t = self.push_transition(idx, vec![first], Vec::new(), node);
                self.states[idx].initial = Some(t);
            }
            None => self.error(node.range().start, "<scxml> holds no state".into()),
        }
    }

    fn add_initial(
        &mut self,
        idx: StateIdx,
        targets: Option<(String, SourcePos)>,
        actions: Vec<Action>,
        node: Node,
    ) {
        let t = self.push_transition(idx, Vec::new(), actions, node);
        self.states[idx].initial = Some(t);
        self.raw.push(Raw {
            transition: t,
            targets,
            cond: None,
            events: None,
        });
    }

    fn push_transition(
        &mut self,
        source: StateIdx,
        targets: Vec<StateIdx>,
        actions: Vec<Action>,
        node: Node,
    ) -> usize {
        self.transitions.push(Transition {
            source,
            events: Vec::new(),
            cond: None,
            cond_text: None,
            targets,
            internal: false,
            actions,
            pos: self.pos(node.range().start),
        });
        self.transitions.len() - 1
    }

    fn transition(&mut self, node: Node, source: StateIdx) -> usize {
        self.check_attrs(node, &["event", "cond", "target", "type"], &[]);
        let actions = self.executable(node);
        let t = self.push_transition(source, Vec::new(), actions, node);
        let grab = |name: &str| {
            find_attr(node, None, name)
                .map(|a| (a.value().to_owned(), self.pos(a.range_value().start)))
        };
        let raw = Raw {
            transition: t,
            targets: grab("target"),
            cond: grab("cond"),
            events: grab("event"),
        };
        if let Some(attr) = find_attr(node, None, "type") {
            match attr.value() {
                "internal" => self.transitions[t].internal = true,
                "external" => {}
                other => {
                    self.attr_error(&attr, format!("type `{other}` is not internal or external"))
                }
            }
        }
        if raw.targets.is_none() && raw.events.is_none() && raw.cond.is_none() {
            self.error(
                node.range().start,
                "a <transition> needs an event, a cond or a target".into(),
            );
        }
        self.raw.push(raw);
        t
    }

    /// Resolves targets and guards now that every state id is known.
    fn resolve(&mut self) {
        let raws = std::mem::take(&mut self.raw);
        let ids: Vec<String> = self.states.iter().map(|s| s.id.clone()).collect();
        let index = std::mem::take(&mut self.ids);
        let find = |id: &str| index.get(id).copied();
        for raw in raws {
            let t = raw.transition;
            if let Some((text, pos)) = raw.targets {
                let mut targets = Vec::new();
                for id in text.split_whitespace() {
                    match find(id) {
                        Some(s) => targets.push(s),
                        None => self.push_at(pos, format!("no state has id `{id}`")),
                    }
                }
                if targets.is_empty() && text.split_whitespace().next().is_none() {
                    self.push_at(pos, "an empty target".into());
                }
                let source = self.transitions[t].source;
                let is_initial = self.states[source].initial == Some(t);
                if is_initial {
                    for &s in &targets {
                        if !is_descendant(&self.states, s, source) {
                            let msg = format!(
                                "initial state `{}` is not inside `{}`",
                                ids[s],
                                display(&ids, source)
                            );
                            self.push_at(pos, msg);
                        }
                    }
                }
                self.transitions[t].targets = targets;
            }
            if let Some((text, pos)) = raw.events {
                let events: Vec<String> = text.split_whitespace().map(str::to_owned).collect();
                if events.is_empty() {
                    self.push_at(
                        pos,
                        "an empty event attribute (leave it out for an eventless transition)"
                            .into(),
                    );
                }
                for e in &events {
                    if !is_valid_descriptor(e) {
                        self.push_at(pos, format!("`{e}` is not an event descriptor"));
                    }
                }
                self.transitions[t].events = events;
            }
            if let Some((text, pos)) = raw.cond {
                self.transitions[t].cond_text = Some(text.clone());
                match parse_guard(&text, &find) {
                    Ok(g) => self.transitions[t].cond = Some(g),
                    Err(e) => self.push_at(pos, e.to_string()),
                }
            }
        }
        for (idx, s) in self.states.iter().enumerate() {
            if s.kind == StateKind::Final && !s.transitions.is_empty() {
                let pos = self.transitions[s.transitions[0]].pos;
                let msg = format!("final state `{}` cannot have transitions", ids[idx]);
                self.errors.push(PlanError {
                    file: self.file.clone(),
                    pos,
                    message: msg,
                });
            }
        }
    }

    pub(super) fn push_at(&mut self, pos: SourcePos, message: String) {
        self.errors.push(PlanError {
            file: self.file.clone(),
            pos,
            message,
        });
    }
}

fn is_descendant(states: &[StateNode], a: StateIdx, b: StateIdx) -> bool {
    let mut cur = states[a].parent;
    while let Some(p) = cur {
        if p == b {
            return true;
        }
        cur = states[p].parent;
    }
    false
}

fn display(ids: &[String], idx: StateIdx) -> &str {
    if idx == Document::ROOT {
        "scxml"
    } else {
        &ids[idx]
    }
}

pub(super) fn is_valid_id(id: &str) -> bool {
    let mut chars = id.chars();
    matches!(chars.next(), Some(c) if c.is_ascii_alphabetic() || c == '_')
        && chars.all(|c| c.is_ascii_alphanumeric() || c == '_')
}

pub(super) fn find_attr<'a, 'i>(
    node: Node<'a, 'i>,
    ns: Option<&str>,
    name: &str,
) -> Option<Attribute<'a, 'i>> {
    node.attributes()
        .find(|a| a.namespace() == ns && a.name() == name)
}

pub(super) fn qname(node: Node) -> String {
    match node.tag_name().namespace() {
        Some(PS_NS) => format!("ps:{}", node.tag_name().name()),
        _ => node.tag_name().name().to_owned(),
    }
}

fn attr_qname(attr: &Attribute) -> String {
    match attr.namespace() {
        Some(PS_NS) => format!("ps:{}", attr.name()),
        Some(_) => format!("{{{}}}{}", attr.namespace().unwrap_or(""), attr.name()),
        None => attr.name().to_owned(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;
    use proptest::test_runner::{Config, RngAlgorithm, TestRng, TestRunner};

    /// The line index gives roxmltree's own `text_pos_at` for every offset (fixed seed).
    #[test]
    fn line_index_positions_equal_roxmltrees() {
        let config = Config {
            cases: 2000,
            failure_persistence: None,
            ..Config::default()
        };
        let mut runner =
            TestRunner::new_with_rng(config, TestRng::from_seed(RngAlgorithm::ChaCha, &[5; 32]));
        let body = "[a-z\\n é<>]{0,60}";
        runner
            .run(&body, |body| {
                let text = format!("<r>{body}</r>");
                let Ok(xml) = roxmltree::Document::parse(&text) else {
                    return Ok(());
                };
                let lines = LineIndex::new(&text);
                for (offset, _) in text.char_indices() {
                    let want = xml.text_pos_at(offset);
                    let got = lines.pos(&text, offset);
                    prop_assert_eq!((got.line, got.column), (want.row, want.col), "{}", offset);
                }
                Ok(())
            })
            .unwrap();
    }
}
