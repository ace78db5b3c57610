//! Plan templates: a plan written once per arm role and expanded for a scene's arms into plain W3C
//! SCXML (the `ps:` action elements stay: they are parsurg's executable content).
//!
//! Two constructs, both in parsurg's namespace, are expanded away:
//!
//! - `<ps:each-arm except="…">…</ps:each-arm>` (anywhere inside `<scxml>`): its content once per
//!   arm of the scene, in the scene's arm order, without the arms `except` names (after
//!   placeholders in it are replaced); inside, `{arm}` is that copy's arm.
//! - `ps:roles="inserter puller"` on `<scxml>`: names for the scene's first, second, … arm.
//!
//! Placeholders in attribute values (not in comments or text): `{SET}` is the set's arms separated by
//! spaces; `{SET|PATTERN}` is PATTERN once per arm of the set, with `{arm}` in it that arm, separated
//! by spaces (an empty PATTERN is the arm); `{SET|PATTERN|SEPARATOR}` joins them with SEPARATOR; `{SET|PATTERN|SEPARATOR|EMPTY}`
//! gives EMPTY when the set has no arm. The sets: `arm` (this copy's arm), `others` (every arm but
//! it), `next` and `prev` (the arm after and before it in its `<ps:each-arm>`, none at the ends),
//! `arms` (every arm), `arm1` … `arm9` (the scene's n-th arm) and the names of `ps:roles`.
//!
//! The expansion keeps the template's text around what it replaces, so it reads like a hand-written
//! plan, and remembers where each part came from: errors in the expansion name the template's
//! file, line and column.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

use roxmltree::Node;

use super::action::Arm;
use super::loader::{LineIndex, PlanError, PlanErrors, PS_NS};

/// The arms a template is expanded for when no scene says otherwise: those of the paper's two-arm
/// scenes (`models/scenes/debridement.toml`, `mts.toml`).
pub const DEFAULT_ARMS: [Arm; 2] = [Arm::PSM1, Arm::PSM2];
/// The element repeated per arm (`<ps:each-arm>`).
pub const EACH_ARM: &str = "each-arm";
/// The `<scxml>` attribute naming the arm roles (`ps:roles`).
pub const ROLES: &str = "roles";

/// The longest attribute value a placeholder may make, and the longest expansion: nested
/// placeholders and `<ps:each-arm>`s multiply, and a plan file must not be able to exhaust memory.
const MAX_VALUE_BYTES: usize = 64 * 1024;
const MAX_EXPANSION_BYTES: usize = 4 * 1024 * 1024;

/// Set names a role may not take.
const RESERVED: &[&str] = &["arm", "arms", "others", "next", "prev"];

/// A plan file read as a template (a plan without template constructs is a template whose
/// expansion is itself).
pub struct Template<'t> {
    text: &'t str,
    file: PathBuf,
    xml: roxmltree::Document<'t>,
    lines: LineIndex,
}

/// One part of the expansion: output from `out` on came from the template at `template`,
/// character for character for `verbatim` bytes (0: a replaced attribute value, all of which is
/// placed at the template value's start).
#[derive(Debug, Clone, Copy)]
struct Segment {
    out: usize,
    template: usize,
    verbatim: usize,
}

/// A template expanded for some arms.
#[derive(Debug, Clone)]
pub struct Expansion {
    /// The plain SCXML.
    pub text: String,
    /// The arms it was expanded for.
    pub arms: Vec<Arm>,
    /// Where the `<scxml>` element starts in `text`.
    pub root_start: usize,
    segments: Vec<Segment>,
    identity: bool,
}

impl Expansion {
    /// Whether the plan was no template: its expansion is its own text.
    pub fn is_plain(&self) -> bool {
        self.identity
    }

    /// The template offset that an offset in [`Expansion::text`] came from.
    pub fn template_offset(&self, out: usize) -> usize {
        if self.identity {
            return out;
        }
        let i = self.segments.partition_point(|s| s.out <= out);
        let Some(s) = i.checked_sub(1).map(|i| self.segments[i]) else {
            return 0;
        };
        if out - s.out < s.verbatim {
            s.template + (out - s.out)
        } else {
            s.template
        }
    }
}

impl<'t> Template<'t> {
    /// Parses the template's XML (errors name `file`).
    pub fn parse(text: &'t str, file: &Path) -> Result<Self, PlanErrors> {
        let xml = roxmltree::Document::parse(text).map_err(|e| {
            let pos = e.pos();
            PlanErrors(vec![PlanError {
                file: file.to_owned(),
                pos: super::document::SourcePos {
                    line: pos.row,
                    column: pos.col,
                },
                message: format!("not well-formed XML: {e}"),
            }])
        })?;
        Ok(Self {
            text,
            file: file.to_owned(),
            xml,
            lines: LineIndex::new(text),
        })
    }

    pub fn text(&self) -> &'t str {
        self.text
    }

    pub fn file(&self) -> &Path {
        &self.file
    }

    pub(super) fn xml(&self) -> &roxmltree::Document<'t> {
        &self.xml
    }

    pub(super) fn lines(&self) -> &LineIndex {
        &self.lines
    }

    /// `ps:task` of the root element, read before any expansion.
    pub fn task(&self) -> Option<&str> {
        self.xml.root_element().attribute((PS_NS, "task"))
    }

    /// Whether anything in it depends on the arms (a `<ps:each-arm>`, `ps:roles` or a placeholder).
    pub fn is_template(&self) -> bool {
        self.xml.descendants().any(|n| {
            n.is_element()
                && (is_each_arm(n)
                    || n.attributes().any(|a| {
                        a.value().contains(['{', '}'])
                            || (a.namespace() == Some(PS_NS) && a.name() == ROLES)
                    }))
        })
    }

    /// The plain SCXML for `arms` (in the scene's order).
    pub fn expand(&self, arms: &[Arm]) -> Result<Expansion, PlanErrors> {
        let root = self.xml.root_element();
        if !self.is_template() {
            return Ok(Expansion {
                text: self.text.to_owned(),
                arms: arms.to_vec(),
                root_start: root.range().start,
                segments: Vec::new(),
                identity: true,
            });
        }
        let mut errors = Vec::new();
        let mut unique = BTreeSet::new();
        for arm in arms {
            if !unique.insert(*arm) {
                errors.push(self.error(0, format!("{arm} is given twice in the arms")));
            }
        }
        let roles = self.roles(root, &mut errors);
        let mut ex = Expander {
            template: self,
            out: String::with_capacity(self.text.len() * (arms.len().max(1))),
            segments: Vec::new(),
            errors,
            scope: Scope {
                arms,
                roles,
                frames: Vec::new(),
            },
            dedent: 0,
            root_start: 0,
            too_long: false,
        };
        let doc_root = self.xml.root();
        let mut cursor = 0;
        for child in doc_root.children() {
            ex.copy(cursor, child.range().start);
            ex.node(child);
            cursor = child.range().end;
        }
        ex.copy(cursor, self.text.len());
        if ex.errors.is_empty() {
            Ok(Expansion {
                text: ex.out,
                arms: arms.to_vec(),
                root_start: ex.root_start,
                segments: ex.segments,
                identity: false,
            })
        } else {
            ex.errors.sort_by_key(|e| (e.pos.line, e.pos.column));
            ex.errors.dedup();
            Err(PlanErrors(ex.errors))
        }
    }

    fn error(&self, offset: usize, message: String) -> PlanError {
        PlanError {
            file: self.file.clone(),
            pos: self.lines.pos(self.text, offset),
            message,
        }
    }

    /// `ps:roles` of the root: role names in arm order.
    fn roles(&self, root: Node, errors: &mut Vec<PlanError>) -> Vec<String> {
        let Some(attr) = root
            .attributes()
            .find(|a| a.namespace() == Some(PS_NS) && a.name() == ROLES)
        else {
            return Vec::new();
        };
        let at = attr.range_value().start;
        let mut roles: Vec<String> = Vec::new();
        for name in attr.value().split_whitespace() {
            if !super::loader::is_valid_id(name) {
                errors.push(self.error(
                    at,
                    format!("ps:roles: `{name}` is not a name (letters, digits and `_`)"),
                ));
            } else if RESERVED.contains(&name) || arm_number(name).is_some() {
                errors.push(self.error(
                    at,
                    format!("ps:roles: `{name}` is a placeholder's own name; choose another"),
                ));
            } else if roles.iter().any(|r| r == name) {
                errors.push(self.error(at, format!("ps:roles: `{name}` is named twice")));
            } else {
                roles.push(name.to_owned());
            }
        }
        if roles.is_empty() && errors.is_empty() {
            errors.push(self.error(at, "ps:roles names no role".into()));
        }
        roles
    }
}

fn is_each_arm(node: Node) -> bool {
    node.is_element()
        && node.tag_name().namespace() == Some(PS_NS)
        && node.tag_name().name() == EACH_ARM
}

/// `armN` → N (1 … 9).
fn arm_number(name: &str) -> Option<usize> {
    let n = name.strip_prefix("arm")?;
    (n.len() == 1)
        .then(|| n.parse::<usize>().ok())
        .flatten()
        .filter(|n| *n >= 1)
}

fn ordinal(n: usize) -> String {
    let suffix = match (n % 10, n % 100) {
        (1, 11) | (2, 12) | (3, 13) => "th",
        (1, _) => "st",
        (2, _) => "nd",
        (3, _) => "rd",
        _ => "th",
    };
    format!("{n}{suffix}")
}

fn arm_list(arms: &[Arm]) -> String {
    if arms.is_empty() {
        "none".into()
    } else {
        arms.iter()
            .map(Arm::to_string)
            .collect::<Vec<_>>()
            .join(",")
    }
}

/// One `<ps:each-arm>` copy (or one element of a placeholder's pattern) being expanded.
struct Frame {
    list: Vec<Arm>,
    at: usize,
}

struct Scope<'a> {
    arms: &'a [Arm],
    roles: Vec<String>,
    frames: Vec<Frame>,
}

impl Scope<'_> {
    fn nth(&self, n: usize, what: &str) -> Result<Vec<Arm>, String> {
        match self.arms.get(n - 1) {
            Some(arm) => Ok(vec![*arm]),
            None => Err(format!(
                "{what} is the {} arm, but the plan is expanded for {} arm(s): {}",
                ordinal(n),
                self.arms.len(),
                arm_list(self.arms)
            )),
        }
    }

    /// The arms a set name stands for.
    fn set(&self, name: &str) -> Result<Vec<Arm>, String> {
        let frame = self.frames.last();
        let outside = || format!("`{{{name}}}` is only defined inside <ps:{EACH_ARM}>");
        match name {
            "arms" => Ok(self.arms.to_vec()),
            "arm" => frame.map(|f| vec![f.list[f.at]]).ok_or_else(outside),
            "others" => frame
                .map(|f| {
                    let me = f.list[f.at];
                    self.arms.iter().copied().filter(|a| *a != me).collect()
                })
                .ok_or_else(outside),
            "next" => frame
                .map(|f| f.list.get(f.at + 1).copied().into_iter().collect())
                .ok_or_else(outside),
            "prev" => frame
                .map(|f| f.at.checked_sub(1).map(|i| f.list[i]).into_iter().collect())
                .ok_or_else(outside),
            _ => {
                if let Some(n) = arm_number(name) {
                    return self.nth(n, &format!("`{{{name}}}`"));
                }
                if let Some(i) = self.roles.iter().position(|r| r == name) {
                    return self.nth(i + 1, &format!("role `{name}`"));
                }
                let roles = if self.roles.is_empty() {
                    String::new()
                } else {
                    format!(" or a role of ps:roles ({})", self.roles.join(", "))
                };
                Err(format!(
                    "`{{{name}}}` is not a placeholder: use arm, others, next, prev, arms, arm1 … \
                     arm9{roles}"
                ))
            }
        }
    }

    /// `value` with its placeholders replaced; an error as (byte offset in `value`, message).
    fn substitute(&mut self, value: &str, base: usize) -> Result<String, (usize, String)> {
        let mut out = String::with_capacity(value.len());
        let mut i = 0;
        while let Some(rel) = value[i..].find(['{', '}']) {
            let at = i + rel;
            out.push_str(&value[i..at]);
            if value[at..].starts_with('}') {
                return Err((base + at, "a `}` with no `{` before it".into()));
            }
            let end = matching_brace(value, at)
                .ok_or_else(|| (base + at, "a `{` with no `}` after it".into()))?;
            out.push_str(&self.placeholder(&value[at + 1..end], base + at + 1)?);
            i = end + 1;
        }
        out.push_str(&value[i..]);
        if out.len() > MAX_VALUE_BYTES {
            return Err((
                base,
                format!("the value expands to more than {MAX_VALUE_BYTES} bytes"),
            ));
        }
        Ok(out)
    }

    /// `SET`, `SET|PATTERN`, `SET|PATTERN|SEPARATOR` or `SET|PATTERN|SEPARATOR|EMPTY`.
    fn placeholder(&mut self, inner: &str, base: usize) -> Result<String, (usize, String)> {
        let parts = split_top(inner);
        if parts.len() > 4 {
            return Err((
                base,
                format!("`{{{inner}}}`: at most SET|PATTERN|SEPARATOR|EMPTY"),
            ));
        }
        let (name_at, name) = parts[0];
        let set = self
            .set(name.trim())
            .map_err(|m| (base.saturating_sub(1) + name_at, m))?;
        if set.is_empty() {
            return match parts.get(3) {
                Some(&(at, empty)) => self.substitute(empty, base + at),
                None => Ok(String::new()),
            };
        }
        let sep = parts.get(2).map_or(" ", |p| p.1);
        let mut pieces = Vec::with_capacity(set.len());
        for (k, arm) in set.iter().enumerate() {
            match parts.get(1) {
                None | Some((_, "")) => pieces.push(arm.to_string()),
                Some(&(at, pattern)) => {
                    self.frames.push(Frame {
                        list: set.clone(),
                        at: k,
                    });
                    let piece = self.substitute(pattern, base + at);
                    self.frames.pop();
                    pieces.push(piece?);
                }
            }
        }
        Ok(pieces.join(sep))
    }
}

/// The `}` closing the `{` at `open`.
fn matching_brace(s: &str, open: usize) -> Option<usize> {
    let mut depth = 0usize;
    for (i, c) in s[open..].char_indices() {
        match c {
            '{' => depth += 1,
            '}' => {
                depth -= 1;
                if depth == 0 {
                    return Some(open + i);
                }
            }
            _ => {}
        }
    }
    None
}

/// `inner` split at `|` outside nested braces, each part with its offset.
fn split_top(inner: &str) -> Vec<(usize, &str)> {
    let mut parts = Vec::new();
    let (mut depth, mut start) = (0usize, 0);
    for (i, c) in inner.char_indices() {
        match c {
            '{' => depth += 1,
            '}' => depth = depth.saturating_sub(1),
            '|' if depth == 0 => {
                parts.push((start, &inner[start..i]));
                start = i + 1;
            }
            _ => {}
        }
    }
    parts.push((start, &inner[start..]));
    parts
}

/// An attribute value as it may appear between quotes.
fn escape_value(value: &str) -> String {
    let mut out = String::with_capacity(value.len());
    for c in value.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&apos;"),
            _ => out.push(c),
        }
    }
    out
}

struct Expander<'e, 't, 'a> {
    template: &'e Template<'t>,
    out: String,
    segments: Vec<Segment>,
    errors: Vec<PlanError>,
    scope: Scope<'a>,
    /// Spaces taken off each line's start (the indentation of the `<ps:each-arm>` bodies we are in).
    dedent: usize,
    root_start: usize,
    too_long: bool,
}

impl Expander<'_, '_, '_> {
    /// The template's `from..to`, as it is (but for the dedent).
    fn copy(&mut self, from: usize, to: usize) {
        if from >= to {
            return;
        }
        let text = &self.template.text[from..to];
        if self.dedent == 0 {
            self.verbatim(from, text);
            return;
        }
        let mut at = from;
        let mut rest = text;
        let mut line_start = false;
        while !rest.is_empty() {
            if line_start {
                let spaces = rest
                    .bytes()
                    .take(self.dedent)
                    .take_while(|b| *b == b' ')
                    .count();
                at += spaces;
                rest = &rest[spaces..];
            }
            let line = rest.find('\n').map_or(rest.len(), |i| i + 1);
            self.verbatim(at, &rest[..line]);
            at += line;
            rest = &rest[line..];
            line_start = true;
        }
    }

    fn verbatim(&mut self, template: usize, text: &str) {
        if text.is_empty() {
            return;
        }
        self.segments.push(Segment {
            out: self.out.len(),
            template,
            verbatim: text.len(),
        });
        self.out.push_str(text);
    }

    fn replaced(&mut self, template: usize, text: &str) {
        self.segments.push(Segment {
            out: self.out.len(),
            template,
            verbatim: 0,
        });
        self.out.push_str(text);
    }

    fn error(&mut self, offset: usize, message: String) {
        let e = self.template.error(offset, message);
        self.errors.push(e);
    }

    /// The value of attribute `attr` with placeholders replaced (errors reported), as text.
    fn value(&mut self, attr: &roxmltree::Attribute) -> Option<String> {
        let raw = &self.template.text[attr.range_value()];
        // Offsets inside the value are exact when it holds no entity reference.
        let exact = raw == attr.value();
        let start = attr.range_value().start;
        match self.scope.substitute(attr.value(), 0) {
            Ok(v) => Some(v),
            Err((at, message)) => {
                let offset = if exact { start + at } else { start };
                self.error(offset, format!("{}: {message}", attr_name(attr)));
                None
            }
        }
    }

    fn node(&mut self, node: Node) {
        if self.out.len() > MAX_EXPANSION_BYTES {
            if !self.too_long {
                self.too_long = true;
                let message = format!("the plan expands to more than {MAX_EXPANSION_BYTES} bytes");
                self.error(node.range().start, message);
            }
            return;
        }
        if !node.is_element() {
            self.copy(node.range().start, node.range().end);
            return;
        }
        if is_each_arm(node) {
            self.each_arm(node);
            return;
        }
        let is_root = node == self.template.xml.root_element();
        if is_root {
            self.root_start = self.out.len();
        }
        let mut cursor = node.range().start;
        for attr in node.attributes() {
            let range = attr.range();
            if is_root && attr.namespace() == Some(PS_NS) && attr.name() == ROLES {
                let before = &self.template.text[cursor..range.start];
                let kept = before.trim_end().len();
                self.copy(cursor, cursor + kept);
                cursor = range.end;
                continue;
            }
            if !attr.value().contains(['{', '}']) {
                continue;
            }
            let value_range = attr.range_value();
            self.copy(cursor, value_range.start);
            if let Some(v) = self.value(&attr) {
                self.replaced(value_range.start, &escape_value(&v));
            }
            cursor = value_range.end;
        }
        let children: Vec<Node> = node.children().collect();
        for child in children {
            self.copy(cursor, child.range().start);
            self.node(child);
            cursor = child.range().end;
        }
        self.copy(cursor, node.range().end);
    }

    /// `<ps:each-arm>`: its content once per arm, leading white space kept only between copies
    /// (the parent's text before the element indents the first), the body dedented to the element's
    /// own indentation.
    fn each_arm(&mut self, node: Node) {
        let mut except: BTreeSet<Arm> = BTreeSet::new();
        for attr in node.attributes() {
            if attr.namespace().is_none() && attr.name() == "except" {
                let Some(v) = self.value(&attr) else { continue };
                for name in v.split_whitespace() {
                    match name.parse::<Arm>() {
                        Ok(arm) => {
                            except.insert(arm);
                        }
                        Err(e) => self.error(attr.range_value().start, format!("except: {e}")),
                    }
                }
            } else {
                self.error(
                    attr.range().start,
                    format!(
                        "unknown attribute `{}` on <ps:{EACH_ARM}> (allowed: except)",
                        attr_name(&attr)
                    ),
                );
            }
        }
        let list: Vec<Arm> = self
            .scope
            .arms
            .iter()
            .copied()
            .filter(|a| !except.contains(a))
            .collect();
        let children: Vec<Node> = node.children().collect();
        let blank = |n: &Node| n.is_text() && n.text().is_some_and(|t| t.trim().is_empty());
        let first = usize::from(children.first().is_some_and(blank));
        let last = children.len()
            - usize::from(children.len() > first && blank(&children[children.len() - 1]));
        let indent = |offset: usize| {
            let text = &self.template.text[..offset];
            let line = &text[text.rfind('\n').map_or(0, |i| i + 1)..];
            line.trim_start_matches(' ')
                .is_empty()
                .then_some(line.len())
        };
        let extra = match (
            indent(node.range().start),
            children
                .iter()
                .find(|c| c.is_element())
                .and_then(|c| indent(c.range().start)),
        ) {
            (Some(own), Some(body)) if body > own => body - own,
            _ => 0,
        };
        let saved = self.dedent;
        self.dedent += extra;
        for at in 0..list.len() {
            self.scope.frames.push(Frame {
                list: list.clone(),
                at,
            });
            let from = if at == 0 { first } else { 0 };
            for child in &children[from.min(last)..last] {
                self.node(*child);
            }
            self.scope.frames.pop();
        }
        self.dedent = saved;
    }
}

fn attr_name(attr: &roxmltree::Attribute) -> String {
    match attr.namespace() {
        Some(PS_NS) => format!("ps:{}", attr.name()),
        _ => attr.name().to_owned(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn arms3() -> Vec<Arm> {
        ["PSM1", "PSM2", "PSM3"]
            .map(|a| a.parse().unwrap())
            .to_vec()
    }

    fn expand(text: &str, arms: &[Arm]) -> Result<String, String> {
        let t = Template::parse(text, Path::new("t.scxml")).map_err(|e| e.to_string())?;
        t.expand(arms).map(|e| e.text).map_err(|e| e.to_string())
    }

    fn wrap(body: &str) -> String {
        format!(
            "<scxml xmlns=\"http://www.w3.org/2005/07/scxml\" xmlns:ps=\"{PS_NS}\" \
             ps:roles=\"inserter puller\">\n{body}\n</scxml>"
        )
    }

    fn values(text: &str, arms: &[Arm]) -> Vec<String> {
        let out = expand(&wrap(text), arms).unwrap();
        let xml = roxmltree::Document::parse(&out).unwrap();
        xml.descendants()
            .filter_map(|n| n.attribute("v").map(str::to_owned))
            .collect()
    }

    #[test]
    fn a_plain_plan_expands_to_itself() {
        let plain = "<?xml version=\"1.0\"?>\n<!-- c {arm} -->\n<scxml xmlns=\"http://www.w3.org/2005/07/scxml\">\n  <state id=\"a\"/>\n</scxml>\n";
        let t = Template::parse(plain, Path::new("p.scxml")).unwrap();
        assert!(!t.is_template());
        let e = t.expand(&arms3()).unwrap();
        assert_eq!(e.text, plain);
        assert_eq!(e.template_offset(17), 17);
    }

    #[test]
    fn placeholders_in_attribute_values() {
        let got = values(
            r#"<x v="{arms}"/><x v="{arms|{arm}.fault} look.fault"/><x v="{arm1}_turn"/>
               <x v="{inserter} {puller}"/>
               <ps:each-arm><x v="{arm}_{others|In({arm}_done)| and }"/><x v="{next|{arm}_turn||finished}"/><x v="{prev}"/></ps:each-arm>"#,
            &arms3(),
        );
        assert_eq!(
            got,
            [
                "PSM1 PSM2 PSM3",
                "PSM1.fault PSM2.fault PSM3.fault look.fault",
                "PSM1_turn",
                "PSM1 PSM2",
                "PSM1_In(PSM2_done) and In(PSM3_done)",
                "PSM2_turn",
                "",
                "PSM2_In(PSM1_done) and In(PSM3_done)",
                "PSM3_turn",
                "PSM1",
                "PSM3_In(PSM1_done) and In(PSM2_done)",
                "finished",
                "PSM2",
            ]
        );
    }

    #[test]
    fn each_arm_except_and_nesting() {
        let got = values(
            r#"<ps:each-arm except="{inserter}"><x v="{arm}:{next||x|last}"/></ps:each-arm>
               <ps:each-arm><ps:each-arm except="{arm}"><x v="{arm}"/></ps:each-arm></ps:each-arm>"#,
            &arms3(),
        );
        assert_eq!(
            got,
            [
                "PSM2:PSM3",
                "PSM3:last",
                "PSM2",
                "PSM3",
                "PSM1",
                "PSM3",
                "PSM1",
                "PSM2"
            ]
        );
    }

    #[test]
    fn the_expansion_is_indented_like_the_template_and_escaped() {
        let text = wrap(
            "  <parallel id=\"p\">\n    <ps:each-arm>\n      <state id=\"{arm}\" v=\"{others|a&amp;{arm}}\">\n        <x/>\n      </state>\n    </ps:each-arm>\n  </parallel>",
        );
        let out = expand(&text, &DEFAULT_ARMS).unwrap();
        assert!(
            out.contains(
                "  <parallel id=\"p\">\n    <state id=\"PSM1\" v=\"a&amp;PSM2\">\n      <x/>\n    </state>\n    <state id=\"PSM2\" v=\"a&amp;PSM1\">\n      <x/>\n    </state>\n  </parallel>"
            ),
            "{out}"
        );
        assert!(!out.contains("roles") && !out.contains(EACH_ARM), "{out}");
    }

    #[test]
    fn offsets_map_back_to_the_template() {
        let text = wrap("<ps:each-arm>\n<state id=\"{arm}_s\"><y/></state>\n</ps:each-arm>");
        let t = Template::parse(&text, Path::new("t.scxml")).unwrap();
        let e = t.expand(&DEFAULT_ARMS).unwrap();
        let y_tpl = text.find("<y/>").unwrap();
        let y_out: Vec<usize> = e.text.match_indices("<y/>").map(|(i, _)| i).collect();
        assert_eq!(y_out.len(), 2);
        for i in y_out {
            assert_eq!(e.template_offset(i), y_tpl);
        }
        let id_tpl = text.find("{arm}_s").unwrap();
        let id_out = e.text.find("PSM2_s").unwrap();
        assert_eq!(e.template_offset(id_out), id_tpl);
    }

    #[test]
    fn errors_name_the_template_position() {
        let cases = [
            (
                r#"<x v="{arm}"/>"#,
                "2:7: v: `{arm}` is only defined inside <ps:each-arm>",
            ),
            (
                r#"<x v="{arm3}"/>"#,
                "2:7: v: `{arm3}` is the 3rd arm, but the plan is expanded for 2 arm(s): PSM1,PSM2",
            ),
            (
                r#"<x v="a {bogus}"/>"#,
                "2:9: v: `{bogus}` is not a placeholder",
            ),
            (r#"<x v="a {arms"/>"#, "2:9: v: a `{` with no `}` after it"),
            (r#"<x v="a }"/>"#, "2:9: v: a `}` with no `{` before it"),
            (
                r#"<x v="{arms|a|b|c|d}"/>"#,
                "at most SET|PATTERN|SEPARATOR|EMPTY",
            ),
            (
                r#"<ps:each-arm only="PSM1"/>"#,
                "2:14: unknown attribute `only` on <ps:each-arm>",
            ),
            (
                r#"<ps:each-arm except="ECM"/>"#,
                "except: `ECM` is not an arm",
            ),
        ];
        for (body, want) in cases {
            let err = expand(&wrap(body), &DEFAULT_ARMS).unwrap_err();
            assert!(err.contains(want), "{body}: {err}");
            assert!(err.starts_with("t.scxml:"), "{err}");
        }
        let roles = "<scxml xmlns=\"http://www.w3.org/2005/07/scxml\" xmlns:ps=\"https://parsurg.dev/scxml\" ps:roles=\"a next a 1x\"><x v=\"{arms}\"/></scxml>";
        let err = expand(roles, &DEFAULT_ARMS).unwrap_err();
        assert!(err.contains("`next` is a placeholder's own name"), "{err}");
        assert!(err.contains("`a` is named twice"), "{err}");
        assert!(err.contains("`1x` is not a name"), "{err}");
        let twice = expand(&wrap("<x v=\"{arms}\"/>"), &[Arm::PSM1, Arm::PSM1]).unwrap_err();
        assert!(twice.contains("PSM1 is given twice"), "{twice}");
    }

    #[test]
    fn an_empty_set_gives_its_empty_text_or_nothing() {
        let got = values(
            r#"<ps:each-arm><x v="[{others|In({arm}_f)| and |true}]"/><x v="[{others}]"/></ps:each-arm>"#,
            &[Arm::PSM1],
        );
        assert_eq!(got, ["[true]", "[]"]);
    }

    #[test]
    fn nested_repetition_cannot_exhaust_memory() {
        let mut value = String::from("{arm}");
        for _ in 0..12 {
            value = format!("{{arms|{value}}}");
        }
        let nine: Vec<Arm> = (1..=9)
            .map(|i| format!("PSM{i}").parse().unwrap())
            .collect();
        let err = expand(&wrap(&format!("<x v=\"{value}\"/>")), &nine).unwrap_err();
        assert!(err.contains("expands to more than 65536 bytes"), "{err}");
        let mut body = String::from("<x/>");
        for _ in 0..12 {
            body = format!("<ps:each-arm>{body}</ps:each-arm>");
        }
        let err = expand(&wrap(&body), &nine).unwrap_err();
        assert!(err.contains("the plan expands to more than"), "{err}");
    }

    #[test]
    fn ordinals() {
        assert_eq!(
            [1, 2, 3, 4, 11, 12, 13, 21].map(ordinal),
            ["1st", "2nd", "3rd", "4th", "11th", "12th", "13th", "21st"]
        );
    }
}
