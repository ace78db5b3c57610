//! Generated plans of any size, for the size tests and the plan-size bench: a flat chain of states
//! (each opening PSM1's jaw, then on to the next) and states nested inside each other.

#![allow(dead_code)]

const HEAD: &str = r#"<scxml xmlns="http://www.w3.org/2005/07/scxml" xmlns:ps="https://parsurg.dev/scxml" version="1.0" datamodel="null" ps:task="debridement">"#;

/// `states` states in a row, `s0` → `s1` → … → the final `done`.
pub fn flat_chain(states: usize) -> String {
    let mut text = String::with_capacity(states * 130 + 200);
    text.push_str(HEAD);
    text.push('\n');
    for i in 0..states {
        let next = if i + 1 == states {
            "done".to_owned()
        } else {
            format!("s{}", i + 1)
        };
        text.push_str(&format!(
            "<state id=\"s{i}\"><onentry><ps:jaw arm=\"PSM1\" to=\"open\"/></onentry>\
             <transition event=\"PSM1.opened\" target=\"{next}\"/></state>\n"
        ));
    }
    text.push_str("<final id=\"done\"/></scxml>\n");
    text
}

/// `depth` compound states each inside the one before, the innermost opening PSM1's jaw; every
/// level leaves for the final `done` on `PSM1.opened`. The elements nest `depth + 3` deep (scxml,
/// the states, the leaf, its onentry and action make `depth + 4`).
pub fn nested(depth: usize) -> String {
    let mut text = String::with_capacity(depth * 70 + 300);
    text.push_str(HEAD);
    text.push('\n');
    for i in 0..depth {
        text.push_str(&format!(
            "<state id=\"n{i}\"><transition event=\"PSM1.opened\" target=\"done\"/>\n"
        ));
    }
    text.push_str(
        "<state id=\"leaf\"><onentry><ps:jaw arm=\"PSM1\" to=\"open\"/></onentry></state>\n",
    );
    text.push_str(&"</state>".repeat(depth));
    text.push_str("\n<final id=\"done\"/></scxml>\n");
    text
}

/// A guard of `depth` nested `not`s.
pub fn deep_guard_plan(depth: usize) -> String {
    let cond = format!("{}true", "!".repeat(depth));
    format!(
        "{HEAD}\n<state id=\"a\"><transition cond=\"{cond}\" target=\"done\"/></state>\n<final id=\"done\"/></scxml>\n"
    )
}
