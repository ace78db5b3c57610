//! Draws a plan: Graphviz DOT (clusters for compound and parallel states) and Mermaid
//! `stateDiagram-v2`, from the same [`Document`] the interpreter runs.

use std::fmt::Write as _;

use super::action::Action;
use super::document::{Document, StateIdx, StateKind, Transition};

/// A transition's label: `event [cond] / actions`.
fn transition_label(t: &Transition) -> String {
    let mut label = t.events.join(" ");
    if let Some(cond) = &t.cond_text {
        if !label.is_empty() {
            label.push(' ');
        }
        write!(label, "[{cond}]").ok();
    }
    if !t.actions.is_empty() {
        let actions: Vec<String> = t.actions.iter().map(Action::to_string).collect();
        write!(label, " / {}", actions.join("; ")).ok();
    }
    label
}

/// A state's entry and exit actions, one per line (`exit: ..` for exit actions).
fn action_lines(doc: &Document, s: StateIdx) -> Vec<String> {
    let node = doc.state(s);
    let entry = node.onentry.iter().flatten().map(|a| a.to_string());
    let exit = node.onexit.iter().flatten().map(|a| format!("exit: {a}"));
    entry.chain(exit).collect()
}

fn dot_escape(text: &str) -> String {
    text.replace('\\', "\\\\")
        .replace('"', "\\\"")
        .replace('\n', "\\n")
}

fn is_cluster(doc: &Document, s: StateIdx) -> bool {
    matches!(doc.kind(s), StateKind::Compound | StateKind::Parallel)
}

/// The node an edge attaches to: the state itself, or a compound state's start point.
fn dot_node(doc: &Document, s: StateIdx) -> String {
    if s == Document::ROOT {
        "__start".into()
    } else if is_cluster(doc, s) {
        format!("{}__start", doc.state(s).id)
    } else {
        doc.state(s).id.clone()
    }
}

/// The plan as a Graphviz digraph (`dot -Tpng`): compound states are solid clusters, parallel states
/// dashed clusters whose regions are side by side, final states double-bordered.
pub fn to_dot(doc: &Document) -> String {
    let name = doc.name.clone().unwrap_or_else(|| "plan".into());
    let mut out = String::new();
    writeln!(out, "digraph \"{}\" {{", dot_escape(&name)).ok();
    out.push_str("  compound=true;\n  rankdir=TB;\n  fontname=\"Helvetica\";\n");
    out.push_str("  node [shape=box, style=rounded, fontname=\"Helvetica\", fontsize=10];\n");
    out.push_str("  edge [fontname=\"Helvetica\", fontsize=9];\n");
    out.push_str("  __start [shape=point, width=0.12];\n");
    for &child in &doc.state(Document::ROOT).children {
        dot_state(doc, child, 1, &mut out);
    }
    for (i, t) in doc.transitions.iter().enumerate() {
        let is_initial = doc.state(t.source).initial == Some(i);
        let targets: Vec<StateIdx> = if t.targets.is_empty() {
            vec![t.source]
        } else {
            t.targets.clone()
        };
        if is_initial && doc.kind(t.source) == StateKind::Parallel {
            continue;
        }
        for target in targets {
            let mut attrs = Vec::new();
            if !is_initial {
                attrs.push(format!("label=\"{}\"", dot_escape(&transition_label(t))));
            }
            if is_cluster(doc, t.source)
                && !is_initial
                && !doc.is_descendant(target, t.source)
                && target != t.source
            {
                attrs.push(format!("ltail=\"cluster_{}\"", doc.state(t.source).id));
            }
            if is_cluster(doc, target) && !doc.is_descendant(t.source, target) && target != t.source
            {
                attrs.push(format!("lhead=\"cluster_{}\"", doc.state(target).id));
            }
            writeln!(
                out,
                "  \"{}\" -> \"{}\" [{}];",
                dot_node(doc, t.source),
                dot_node(doc, target),
                attrs.join(", ")
            )
            .ok();
        }
    }
    out.push_str("}\n");
    out
}

fn dot_state(doc: &Document, s: StateIdx, depth: usize, out: &mut String) {
    let pad = "  ".repeat(depth);
    let node = doc.state(s);
    let mut label = node.id.clone();
    for line in action_lines(doc, s) {
        label.push('\n');
        label.push_str(&line);
    }
    let label = dot_escape(&label);
    match node.kind {
        StateKind::Compound | StateKind::Parallel => {
            let parallel = node.kind == StateKind::Parallel;
            writeln!(out, "{pad}subgraph \"cluster_{}\" {{", node.id).ok();
            let style = if parallel { "dashed" } else { "rounded" };
            let mark = if parallel { " (parallel)" } else { "" };
            writeln!(
                out,
                "{pad}  label=\"{}{mark}\";\n{pad}  style={style};",
                label
            )
            .ok();
            writeln!(
                out,
                "{pad}  \"{}__start\" [shape=point, width=0.08];",
                node.id
            )
            .ok();
            for &child in &node.children {
                dot_state(doc, child, depth + 1, out);
            }
            writeln!(out, "{pad}}}").ok();
        }
        StateKind::Final => {
            writeln!(
                out,
                "{pad}\"{}\" [label=\"{label}\", peripheries=2];",
                node.id
            )
            .ok();
        }
        _ => {
            writeln!(out, "{pad}\"{}\" [label=\"{label}\"];", node.id).ok();
        }
    }
}

fn mermaid_text(text: &str) -> String {
    text.replace(';', ",").replace('"', "'")
}

/// The plan as a Mermaid `stateDiagram-v2`: compound states as composite states, parallel regions
/// separated by `--`, final states pointing to the enclosing `[*]`.
pub fn to_mermaid(doc: &Document) -> String {
    let mut out = String::from("stateDiagram-v2\n");
    mermaid_block(doc, Document::ROOT, 1, &mut out);
    out
}

fn mermaid_block(doc: &Document, parent: StateIdx, depth: usize, out: &mut String) {
    let pad = "    ".repeat(depth);
    let node = doc.state(parent);
    if let Some(init) = node.initial {
        if node.kind != StateKind::Parallel {
            for &t in &doc.transitions[init].targets {
                writeln!(out, "{pad}[*] --> {}", doc.state(t).id).ok();
            }
        }
    }
    for (i, &child) in node.children.iter().enumerate() {
        let c = doc.state(child);
        if node.kind == StateKind::Parallel && i > 0 {
            writeln!(out, "{pad}--").ok();
        }
        if is_cluster(doc, child) {
            writeln!(out, "{pad}state {} {{", c.id).ok();
            mermaid_block(doc, child, depth + 1, out);
            writeln!(out, "{pad}}}").ok();
        }
        for line in action_lines(doc, child) {
            writeln!(out, "{pad}{} : {}", c.id, mermaid_text(&line)).ok();
        }
        if c.kind == StateKind::Final {
            writeln!(out, "{pad}{} --> [*]", c.id).ok();
        }
        for &t in &c.transitions {
            let tr = &doc.transitions[t];
            let label = mermaid_text(&transition_label(tr));
            let targets = if tr.targets.is_empty() {
                vec![child]
            } else {
                tr.targets.clone()
            };
            for target in targets {
                let arrow = format!("{pad}{} --> {}", c.id, doc.state(target).id);
                if label.is_empty() {
                    writeln!(out, "{arrow}").ok();
                } else {
                    writeln!(out, "{arrow} : {label}").ok();
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::exec::loader::load_plan_str;
    use std::path::Path;

    const PLAN: &str = r#"<scxml xmlns="http://www.w3.org/2005/07/scxml" xmlns:ps="https://parsurg.dev/scxml" initial="p">
      <parallel id="p">
        <transition event="done.state.p" target="end"/>
        <state id="r1"><state id="a"><onentry><ps:jaw arm="PSM1" to="open"/></onentry>
          <transition event="PSM1.opened" target="a_done"/></state><final id="a_done"/></state>
        <state id="r2"><final id="b_done"/></state>
      </parallel>
      <final id="end"/>
    </scxml>"#;

    #[test]
    fn dot_has_clusters_and_labelled_edges() {
        let doc = load_plan_str(PLAN, Path::new("t.scxml")).unwrap();
        let dot = to_dot(&doc);
        assert!(dot.contains("subgraph \"cluster_p\""), "{dot}");
        assert!(dot.contains("label=\"p (parallel)\""), "{dot}");
        assert!(dot.contains("\"a\" [label=\"a\\njaw PSM1 open\"]"), "{dot}");
        assert!(
            dot.contains("\"a\" -> \"a_done\" [label=\"PSM1.opened\"]"),
            "{dot}"
        );
        assert!(
            dot.contains("\"p__start\" -> \"end\" [label=\"done.state.p\", ltail=\"cluster_p\"]"),
            "{dot}"
        );
        assert!(
            dot.contains("\"__start\" -> \"p__start\" [lhead=\"cluster_p\"]"),
            "{dot}"
        );
    }

    #[test]
    fn mermaid_separates_regions() {
        let doc = load_plan_str(PLAN, Path::new("t.scxml")).unwrap();
        let m = to_mermaid(&doc);
        assert!(m.starts_with("stateDiagram-v2\n    [*] --> p\n"), "{m}");
        assert!(m.contains("state p {"), "{m}");
        assert!(m.contains("\n        --\n"), "{m}");
        assert!(m.contains("a --> a_done : PSM1.opened"), "{m}");
        assert!(m.contains("p --> end : done.state.p"), "{m}");
    }
}
