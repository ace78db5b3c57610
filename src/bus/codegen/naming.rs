//! Rust names for LCM names: CamelCase struct names (a trailing `_t` dropped), raw identifiers for
//! keywords, and relative module paths between packages.

use super::schema::QualName;

const KEYWORDS: &[&str] = &[
    "as", "async", "await", "break", "const", "continue", "dyn", "else", "enum", "extern", "false",
    "fn", "for", "if", "impl", "in", "let", "loop", "match", "mod", "move", "mut", "pub", "ref",
    "return", "static", "struct", "trait", "true", "type", "unsafe", "use", "where", "while",
    "abstract", "become", "box", "do", "final", "gen", "macro", "override", "priv", "try",
    "typeof", "unsized", "virtual", "yield",
];

/// `arm_state_t` → `ArmState`; `node` → `Node`; `xyz_T2` → `XyzT2`.
pub fn struct_name(lcm_name: &str) -> String {
    let base = lcm_name
        .strip_suffix("_t")
        .filter(|b| !b.is_empty())
        .unwrap_or(lcm_name);
    let mut out = String::new();
    for part in base.split('_').filter(|p| !p.is_empty()) {
        let mut chars = part.chars();
        if let Some(first) = chars.next() {
            out.extend(first.to_uppercase());
            out.push_str(chars.as_str());
        }
    }
    if out.is_empty() || out.starts_with(|c: char| c.is_ascii_digit()) {
        out.insert(0, 'T');
    }
    match out.as_str() {
        "Self" => "Self_".to_owned(),
        _ => out,
    }
}

/// A field, constant or module name usable in Rust: keywords become raw identifiers.
pub fn ident(name: &str) -> String {
    match name {
        "self" | "Self" | "super" | "crate" | "_" => format!("{name}_"),
        _ if KEYWORDS.contains(&name) => format!("r#{name}"),
        _ => name.to_owned(),
    }
}

/// The module path of a package (`a.b` → `["a", "b"]`; the empty package is the root).
pub fn package_path(package: &str) -> Vec<String> {
    if package.is_empty() {
        Vec::new()
    } else {
        package.split('.').map(ident).collect()
    }
}

/// How code in package `from` names the Rust struct of `to`.
pub fn type_path(from: &str, to: &QualName) -> String {
    let name = struct_name(&to.name);
    if from == to.package {
        return name;
    }
    let mut parts: Vec<String> = package_path(from)
        .iter()
        .map(|_| "super".to_owned())
        .collect();
    if parts.is_empty() {
        parts.push("self".to_owned());
    }
    parts.extend(package_path(&to.package));
    parts.push(name);
    parts.join("::")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names() {
        assert_eq!(struct_name("arm_state_t"), "ArmState");
        assert_eq!(struct_name("t"), "T");
        assert_eq!(struct_name("_t"), "T");
        assert_eq!(struct_name("jointState"), "JointState");
        assert_eq!(ident("type"), "r#type");
        assert_eq!(ident("self"), "self_");
        let q = QualName {
            package: "b.c".into(),
            name: "x_t".into(),
        };
        assert_eq!(type_path("a", &q), "super::b::c::X");
        assert_eq!(type_path("b.c", &q), "X");
        assert_eq!(type_path("", &q), "self::b::c::X");
    }
}
