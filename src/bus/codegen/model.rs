//! A checked set of LCM types: every referenced type exists, no type has infinite size, Rust names do
//! not collide; with each type's fingerprint and smallest encoded size worked out once.

use super::error::CodegenError;
use super::fingerprint::fingerprint;
use super::naming::struct_name;
use super::schema::{Dim, QualName, Struct, TypeRef};
use std::collections::BTreeMap;

/// Every type of one generated module, checked.
#[derive(Debug)]
pub struct Model {
    pub types: BTreeMap<QualName, Struct>,
    pub fingerprints: BTreeMap<QualName, u64>,
    pub min_sizes: BTreeMap<QualName, usize>,
}

fn semantic(st: &Struct, message: String) -> CodegenError {
    CodegenError::Semantic {
        path: st.file.clone(),
        type_name: st.name.to_string(),
        message,
    }
}

impl Model {
    /// Checks the structs of all files together. With `unique_fingerprints`, two types with the same
    /// fingerprint (LCM does not hash struct names) are an error, so a log reader can tell them apart.
    pub fn new(structs: Vec<Struct>, unique_fingerprints: bool) -> Result<Model, CodegenError> {
        let mut types = BTreeMap::new();
        for st in structs {
            if let Some(prior) = types.get(&st.name) {
                let prior: &Struct = prior;
                return Err(semantic(
                    &st,
                    format!(
                        "duplicate type, previously declared in {}",
                        prior.file.display()
                    ),
                ));
            }
            types.insert(st.name.clone(), st);
        }
        let mut rust_names: BTreeMap<(String, String), &QualName> = BTreeMap::new();
        for (name, st) in &types {
            for m in &st.members {
                if let TypeRef::Struct(t) = &m.ty {
                    if !types.contains_key(t) {
                        return Err(semantic(
                            st,
                            format!("member `{}` has unknown type `{t}`", m.name),
                        ));
                    }
                }
            }
            let key = (name.package.clone(), struct_name(&name.name));
            if let Some(other) = rust_names.insert(key.clone(), name) {
                return Err(semantic(
                    st,
                    format!("its Rust name `{}` is also that of `{other}`", key.1),
                ));
            }
        }
        for st in types.values() {
            check_finite(&types, st, &mut Vec::new())?;
        }
        let mut min_sizes = BTreeMap::new();
        for name in types.keys() {
            min_size(&types, name, &mut min_sizes);
        }
        let fingerprints: BTreeMap<QualName, u64> = types
            .keys()
            .map(|n| (n.clone(), fingerprint(&types, n)))
            .collect();
        if unique_fingerprints {
            let mut seen: BTreeMap<u64, &QualName> = BTreeMap::new();
            for (name, fp) in &fingerprints {
                if let Some(other) = seen.insert(*fp, name) {
                    return Err(semantic(
                        &types[name],
                        format!("same fingerprint {fp:#018x} as `{other}`; add or rename a member"),
                    ));
                }
            }
        }
        Ok(Model {
            types,
            fingerprints,
            min_sizes,
        })
    }
}

/// A struct that contains itself through members without a variable dimension has no finite encoding
/// (and no Rust layout).
fn check_finite<'a>(
    types: &'a BTreeMap<QualName, Struct>,
    st: &'a Struct,
    path: &mut Vec<&'a QualName>,
) -> Result<(), CodegenError> {
    if let Some(start) = path.iter().position(|n| **n == st.name) {
        let cycle: Vec<String> = path[start..].iter().map(|n| n.to_string()).collect();
        return Err(semantic(
            st,
            format!(
                "contains itself through fixed-size members ({} -> {}): its size would be infinite; \
                 make one of them a variable-length array",
                cycle.join(" -> "),
                st.name
            ),
        ));
    }
    path.push(&st.name);
    for m in &st.members {
        let fixed = m.dims.iter().all(|d| matches!(d, Dim::Literal { .. }));
        if let (TypeRef::Struct(t), true) = (&m.ty, fixed) {
            check_finite(types, &types[t], path)?;
        }
    }
    path.pop();
    Ok(())
}

/// The fewest bytes a value's body encodes to: variable arrays may be empty, fixed ones are counted.
fn min_size(
    types: &BTreeMap<QualName, Struct>,
    name: &QualName,
    memo: &mut BTreeMap<QualName, usize>,
) -> usize {
    if let Some(&n) = memo.get(name) {
        return n;
    }
    let mut total = 0usize;
    for m in &types[name].members {
        let mut count = 1usize;
        for d in &m.dims {
            count = match d {
                Dim::Literal { size, .. } => count.saturating_mul(*size),
                Dim::Member { .. } => 0,
            };
        }
        if count == 0 {
            continue;
        }
        let elem = match &m.ty {
            TypeRef::Primitive(p) => p.min_size(),
            TypeRef::Struct(t) => min_size(types, t, memo),
        };
        total = total.saturating_add(count.saturating_mul(elem));
    }
    memo.insert(name.clone(), total);
    total
}

/// The smallest encoded size of one element of a member's type.
pub fn elem_min_size(model: &Model, ty: &TypeRef) -> usize {
    match ty {
        TypeRef::Primitive(p) => p.min_size(),
        TypeRef::Struct(t) => model.min_sizes[t],
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bus::codegen::parse::parse_lcm;
    use std::path::Path;

    fn model(src: &str, unique: bool) -> Result<Model, CodegenError> {
        Model::new(parse_lcm(Path::new("t.lcm"), src).unwrap(), unique)
    }

    #[test]
    fn unknown_types_are_named() {
        let e = model("package p; struct a { q.b x; }", false)
            .unwrap_err()
            .to_string();
        assert!(e.contains("unknown type `q.b`"), "{e}");
    }

    #[test]
    fn infinite_types_are_rejected_but_variable_recursion_is_not() {
        let e = model("struct a { b x; } struct b { int8_t n; a y[2]; }", false)
            .unwrap_err()
            .to_string();
        assert!(e.contains("infinite"), "{e}");
        let m = model("struct a { b x; } struct b { int8_t n; a y[n]; }", false).unwrap();
        assert_eq!(m.min_sizes[&QualName::resolve("a", "")], 1);
    }

    #[test]
    fn min_sizes_count_fixed_arrays_and_strings() {
        let m = model(
            "struct a { int16_t n; double v[2][3]; string s; byte b[n]; }",
            false,
        )
        .unwrap();
        assert_eq!(m.min_sizes[&QualName::resolve("a", "")], 2 + 48 + 5);
    }

    #[test]
    fn duplicate_fingerprints_are_an_error_only_when_asked() {
        let src = "struct a { int8_t x; } struct b { int8_t x; }";
        assert!(model(src, false).is_ok());
        let e = model(src, true).unwrap_err().to_string();
        assert!(e.contains("same fingerprint"), "{e}");
    }

    #[test]
    fn rust_name_collisions_are_an_error() {
        let e = model(
            "struct foo_t { int8_t x; } struct foo { int16_t y; }",
            false,
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("Rust name `Foo`"), "{e}");
    }
}
