//! lcm-gen's type fingerprint: a per-struct hash of member names, primitive types and dimension text,
//! then a recursive sum over struct members, rotated left by one bit (LCM's `lcm-type-ref`, lcmgen.c).

use super::schema::{Struct, TypeRef};
use std::collections::BTreeMap;

use super::schema::QualName;

/// One step of lcm-gen's `hash_update`: the shift right is arithmetic (the C type is `int64_t`) and the
/// byte is a signed `char`.
fn hash_update(v: i64, c: i8) -> i64 {
    ((v << 8) ^ (v >> 55)).wrapping_add(i64::from(c))
}

/// lcm-gen's `hash_string_update`: the length (as a `char`), then every byte as a signed `char`.
fn hash_string_update(mut v: i64, s: &str) -> i64 {
    v = hash_update(v, s.len() as u8 as i8);
    for b in s.bytes() {
        v = hash_update(v, b as i8);
    }
    v
}

/// lcm-gen's `lcm_struct_hash`: the struct's own hash, before nested types are folded in.
pub fn base_hash(st: &Struct) -> i64 {
    let mut v: i64 = 0x1234_5678;
    for m in &st.members {
        v = hash_string_update(v, &m.name);
        if let TypeRef::Primitive(p) = &m.ty {
            v = hash_string_update(v, p.lcm_name());
        }
        v = hash_update(v, m.dims.len() as u8 as i8);
        for d in &m.dims {
            v = hash_update(v, d.mode() as i8);
            v = hash_string_update(v, d.text());
        }
    }
    v
}

/// The full fingerprint of `name`, as lcm-gen's `_computeHash(NULL)`: a type already on the path from
/// the root contributes 0 (cycles are cut by type identity, never by hash value).
pub fn fingerprint(types: &BTreeMap<QualName, Struct>, name: &QualName) -> u64 {
    fn recurse<'a>(
        types: &'a BTreeMap<QualName, Struct>,
        name: &'a QualName,
        parents: &mut Vec<&'a QualName>,
    ) -> u64 {
        if parents.contains(&name) {
            return 0;
        }
        let st = &types[name];
        parents.push(name);
        let mut hash = base_hash(st) as u64;
        for m in &st.members {
            if let TypeRef::Struct(inner) = &m.ty {
                hash = hash.wrapping_add(recurse(types, inner, parents));
            }
        }
        parents.pop();
        hash.rotate_left(1)
    }
    recurse(types, name, &mut Vec::new())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bus::codegen::parse::parse_lcm;
    use std::path::Path;

    fn types(src: &str) -> BTreeMap<QualName, Struct> {
        parse_lcm(Path::new("t.lcm"), src)
            .unwrap()
            .into_iter()
            .map(|s| (s.name.clone(), s))
            .collect()
    }

    fn qn(package: &str, name: &str) -> QualName {
        QualName {
            package: package.into(),
            name: name.into(),
        }
    }

    #[test]
    fn shift_is_arithmetic_on_negative_hashes() {
        // With a negative v, a logical shift would clear the top bits that the arithmetic one keeps.
        let v = i64::MIN + 0x55;
        assert_eq!(hash_update(v, 0), (v << 8) ^ -256);
    }

    #[test]
    fn name_bytes_are_signed() {
        // 0xb5 ('µ' in Latin-1) is -75 as a C char: adding it must lower the hash.
        assert_eq!(hash_update(0, -75), -75);
        let s = "\u{b5}";
        assert_eq!(
            hash_string_update(0, s),
            hash_update(hash_update(hash_update(0, 2), -62), -75)
        );
    }

    #[test]
    fn dimension_text_is_hashed_as_written() {
        let t = types("package p; struct a { int8_t x[3]; } struct b { int8_t x[0x3]; }");
        assert_ne!(base_hash(&t[&qn("p", "a")]), base_hash(&t[&qn("p", "b")]));
    }

    #[test]
    fn struct_name_is_not_hashed_but_member_names_are() {
        let t = types(
            "package p; struct a { int8_t x; } struct b { int8_t x; } struct c { int8_t y; }",
        );
        assert_eq!(
            fingerprint(&t, &qn("p", "a")),
            fingerprint(&t, &qn("p", "b"))
        );
        assert_ne!(
            fingerprint(&t, &qn("p", "a")),
            fingerprint(&t, &qn("p", "c"))
        );
    }

    #[test]
    fn recursive_types_terminate_and_cut_by_identity() {
        // a and b have the same base hash; cutting by hash value would stop at b, by identity it does not.
        let t = types("package p; struct a { int32_t n; b k[n]; } struct b { int32_t n; a k[n]; }");
        let fa = fingerprint(&t, &qn("p", "a"));
        let base = base_hash(&t[&qn("p", "a")]) as u64;
        let fb_under_a = base.wrapping_add(0).rotate_left(1);
        assert_eq!(fa, base.wrapping_add(fb_under_a).rotate_left(1));
    }
}
