//! Rust source for one LCM struct: the struct, its constants, `Default`, the body codec, `LcmMessage`,
//! and the JSON view and sample used by the registry.

use super::model::{elem_min_size, Model};
use super::naming::{ident, struct_name, type_path};
use super::schema::{ConstValue, Dim, Member, Primitive, Struct, TypeRef};
use std::fmt::Write;

const WIRE: &str = "crate::bus::wire";
const MSG: &str = "crate::bus::message";
const REG: &str = "crate::bus::registry";

fn doc_lines(out: &mut String, indent: &str, doc: Option<&str>) {
    if let Some(doc) = doc {
        for line in doc.lines() {
            let _ = writeln!(out, "{indent}/// {}", line.trim_end());
        }
    }
}

struct Ctx<'a> {
    model: &'a Model,
    st: &'a Struct,
}

impl Ctx<'_> {
    fn elem_type(&self, ty: &TypeRef) -> String {
        match ty {
            TypeRef::Primitive(p) => p.rust_type().to_owned(),
            TypeRef::Struct(q) => type_path(&self.st.name.package, q),
        }
    }

    /// The Rust type of a member: fixed dimensions are arrays, variable ones `Vec`s, outermost first.
    fn member_type(&self, m: &Member) -> String {
        let mut t = self.elem_type(&m.ty);
        for d in m.dims.iter().rev() {
            t = match d {
                Dim::Literal { size, .. } => format!("[{t}; {size}]"),
                Dim::Member { .. } => format!("::std::vec::Vec<{t}>"),
            };
        }
        t
    }

    fn default_expr(&self, m: &Member, level: usize) -> String {
        match m.dims.get(level) {
            None => "::core::default::Default::default()".to_owned(),
            Some(Dim::Literal { .. }) => format!(
                "::core::array::from_fn(|_| {})",
                self.default_expr(m, level + 1)
            ),
            Some(Dim::Member { .. }) => "::std::vec::Vec::new()".to_owned(),
        }
    }

    /// Statements writing the value `v` (a reference) of dimension `level` and below.
    fn encode(&self, m: &Member, v: &str, level: usize, out: &mut String) {
        let field = &m.name;
        if let Some(dim) = m.dims.get(level) {
            if let Dim::Member { name } = dim {
                let _ = writeln!(
                    out,
                    "{WIRE}::check_len({field:?}, {name:?}, i64::from(self.{}), {v}.len())?;",
                    ident(name)
                );
            }
            if level + 1 == m.dims.len() && m.ty == TypeRef::Primitive(Primitive::Byte) {
                let _ = writeln!(out, "buf.extend_from_slice(&{v}[..]);");
                return;
            }
            let e = format!("e{level}");
            let _ = writeln!(out, "for {e} in {v}.iter() {{");
            self.encode(m, &e, level + 1, out);
            let _ = writeln!(out, "}}");
            return;
        }
        let _ = match &m.ty {
            TypeRef::Primitive(Primitive::Boolean) => writeln!(out, "buf.push(u8::from(*{v}));"),
            TypeRef::Primitive(Primitive::Byte) => writeln!(out, "buf.push(*{v});"),
            TypeRef::Primitive(Primitive::String) => {
                writeln!(out, "{WIRE}::put_string(buf, {field:?}, {v})?;")
            }
            TypeRef::Primitive(_) => writeln!(out, "buf.extend_from_slice(&{v}.to_be_bytes());"),
            TypeRef::Struct(_) => writeln!(
                out,
                "{WIRE}::LcmStruct::encode_body({v}, buf).map_err(|e| e.in_field({field:?}))?;"
            ),
        };
    }

    /// An expression reading dimension `level` and below (`d{k}` hold the checked lengths).
    fn decode(&self, m: &Member, level: usize) -> String {
        let field = &m.name;
        match m.dims.get(level) {
            None => match &m.ty {
                TypeRef::Primitive(p) => {
                    let f = match p {
                        Primitive::Int8 => "i8",
                        Primitive::Int16 => "i16",
                        Primitive::Int32 => "i32",
                        Primitive::Int64 => "i64",
                        Primitive::Float => "f32",
                        Primitive::Double => "f64",
                        Primitive::Boolean => "boolean",
                        Primitive::Byte => "byte",
                        Primitive::String => "string",
                    };
                    format!("r.{f}({field:?})?")
                }
                TypeRef::Struct(_) => format!(
                    "<{} as {WIRE}::LcmStruct>::decode_body(r).map_err(|e| e.in_field({field:?}))?",
                    self.elem_type(&m.ty)
                ),
            },
            Some(Dim::Literal { size, .. }) => format!(
                "{WIRE}::try_array::<_, {size}>(r, |r| Ok({}))?",
                self.decode(m, level + 1)
            ),
            Some(Dim::Member { .. }) => {
                if level + 1 == m.dims.len() && m.ty == TypeRef::Primitive(Primitive::Byte) {
                    format!("r.bytes({field:?}, d{level})?")
                } else {
                    format!(
                        "{WIRE}::try_vec(r, d{level}, |r| Ok({}))?",
                        self.decode(m, level + 1)
                    )
                }
            }
        }
    }

    fn json(&self, m: &Member, v: &str, level: usize) -> String {
        if level < m.dims.len() {
            let e = format!("e{level}");
            return format!(
                "::serde_json::Value::Array({v}.iter().map(|{e}| {}).collect())",
                self.json(m, &e, level + 1)
            );
        }
        match &m.ty {
            TypeRef::Primitive(Primitive::String) => {
                format!("::serde_json::Value::from({v}.as_str())")
            }
            TypeRef::Primitive(_) => format!("::serde_json::Value::from(*{v})"),
            TypeRef::Struct(_) => format!("{REG}::LcmValue::to_json({v})"),
        }
    }

    /// A sample value: element seeds grow with the index, lengths come from `len`.
    fn sample(&self, m: &Member, seed: &str, level: usize) -> String {
        if let Some(dim) = m.dims.get(level) {
            let j = format!("j{level}");
            let inner = self.sample(m, &format!("{seed} + {j} * {}", level + 1), level + 1);
            return match dim {
                Dim::Literal { .. } => format!("::core::array::from_fn(|{j}: usize| {inner})"),
                Dim::Member { .. } => format!("(0..len).map(|{j}: usize| {inner}).collect()"),
            };
        }
        match &m.ty {
            TypeRef::Primitive(Primitive::String) => {
                format!("{REG}::sample::string({:?}, {seed})", m.name)
            }
            TypeRef::Primitive(p) => format!(
                "{REG}::sample::{}({seed})",
                p.lcm_name().trim_end_matches("_t")
            ),
            TypeRef::Struct(_) => format!(
                "<{} as {REG}::LcmValue>::sample_at(depth + 1)",
                self.elem_type(&m.ty)
            ),
        }
    }
}

/// The decoder's local variable index of member `name`.
fn local(st: &Struct, name: &str) -> usize {
    st.members
        .iter()
        .position(|m| m.name == name)
        .expect("dimension members are checked by the parser")
}

fn const_item(c: &super::schema::Const) -> String {
    let ty = c.ty.rust_type();
    let value = match c.value {
        ConstValue::Int(v) => v.to_string(),
        ConstValue::Float(v) if c.ty == Primitive::Float => format!("{:?}", v as f32),
        ConstValue::Float(v) => format!("{v:?}"),
    };
    format!("pub const {}: {ty} = {value};", ident(&c.name))
}

/// The Rust source of one struct, for the module of its package.
pub fn emit_struct(model: &Model, st: &Struct) -> String {
    let cx = Ctx { model, st };
    let mut o = String::new();
    definition(&cx, &mut o);
    consts(&cx, &mut o);
    default_impl(&cx, &mut o);
    encode_body(&cx, &mut o);
    decode_body(&cx, &mut o);
    message_impl(&cx, &mut o);
    value_impl(&cx, &mut o);
    o
}

/// The struct, with the type's and the members' documentation.
fn definition(cx: &Ctx<'_>, o: &mut String) {
    let st = cx.st;
    let name = struct_name(&st.name.name);
    let full = st.name.to_string();
    doc_lines(o, "", st.doc.as_deref());
    let _ = writeln!(
        o,
        "///\n/// LCM type `{full}` from `{}`.",
        st.file.display()
    );
    let _ = writeln!(o, "#[derive(Debug, Clone, PartialEq)]");
    let _ = writeln!(o, "#[allow(non_snake_case)]\npub struct {name} {{");
    for m in &st.members {
        doc_lines(o, "    ", m.doc.as_deref());
        let _ = writeln!(o, "    pub {}: {},", ident(&m.name), cx.member_type(m));
    }
    let _ = writeln!(o, "}}\n");
}

/// The fingerprint and the type's constants as associated consts.
fn consts(cx: &Ctx<'_>, o: &mut String) {
    let (model, st) = (cx.model, cx.st);
    let name = struct_name(&st.name.name);
    let full = st.name.to_string();
    let fp = model.fingerprints[&st.name];
    let _ = writeln!(o, "#[allow(non_upper_case_globals)]\nimpl {name} {{");
    let _ = writeln!(o, "    /// lcm-gen's fingerprint of `{full}`.");
    let _ = writeln!(o, "    pub const FINGERPRINT: u64 = {fp:#018x};");
    for c in &st.consts {
        doc_lines(o, "    ", c.doc.as_deref());
        let _ = writeln!(o, "    {}", const_item(c));
    }
    let _ = writeln!(o, "}}\n");
}

/// `Default`: zeros, empty strings and arrays, defaults of nested types.
fn default_impl(cx: &Ctx<'_>, o: &mut String) {
    let st = cx.st;
    let name = struct_name(&st.name.name);
    let _ = writeln!(o, "impl ::core::default::Default for {name} {{");
    let _ = writeln!(o, "    fn default() -> Self {{\n        Self {{");
    for m in &st.members {
        let _ = writeln!(
            o,
            "            {}: {},",
            ident(&m.name),
            cx.default_expr(m, 0)
        );
    }
    let _ = writeln!(o, "        }}\n    }}\n}}\n");
}

/// `LcmStruct`'s size and `encode_body` (the impl block is closed by [`decode_body`]).
fn encode_body(cx: &Ctx<'_>, o: &mut String) {
    let (model, st) = (cx.model, cx.st);
    let name = struct_name(&st.name.name);
    let _ = writeln!(o, "impl {WIRE}::LcmStruct for {name} {{");
    let _ = writeln!(
        o,
        "    const MIN_SIZE: usize = {};",
        model.min_sizes[&st.name]
    );
    let _ = writeln!(
        o,
        "    fn encode_body(&self, buf: &mut ::std::vec::Vec<u8>) -> ::core::result::Result<(), {MSG}::EncodeError> {{"
    );
    let _ = writeln!(o, "        let _ = &buf;");
    for m in &st.members {
        let mut body = String::new();
        cx.encode(m, "v", 0, &mut body);
        let _ = writeln!(
            o,
            "        {{\n            let v = &self.{};",
            ident(&m.name)
        );
        for line in body.lines() {
            let _ = writeln!(o, "            {line}");
        }
        let _ = writeln!(o, "        }}");
    }
    let _ = writeln!(o, "        Ok(())\n    }}");
}

/// `LcmStruct::decode_body`: dimensions from earlier members, then each member in order.
fn decode_body(cx: &Ctx<'_>, o: &mut String) {
    let (model, st) = (cx.model, cx.st);
    let _ = writeln!(
        o,
        "    fn decode_body(r: &mut {WIRE}::Reader<'_>) -> ::core::result::Result<Self, {MSG}::DecodeError> {{"
    );
    let _ = writeln!(o, "        let _ = &r;");
    for (k, m) in st.members.iter().enumerate() {
        let vars: Vec<(usize, &Dim)> = m.dims.iter().enumerate().collect();
        if vars.iter().any(|(_, d)| matches!(d, Dim::Member { .. })) {
            let names: Vec<String> = vars.iter().map(|(k, _)| format!("d{k}")).collect();
            let sizes: Vec<String> = vars
                .iter()
                .map(|(_, d)| match d {
                    Dim::Literal { size, .. } => format!("{size}"),
                    Dim::Member { name } => format!("i64::from(m{})", local(st, name)),
                })
                .collect();
            let _ = writeln!(
                o,
                "        #[allow(unused_variables)]\n        let [{}] = r.dims({:?}, [{}], {})?;",
                names.join(", "),
                m.name,
                sizes.join(", "),
                elem_min_size(model, &m.ty)
            );
        }
        let _ = writeln!(
            o,
            "        let m{k}: {} = {};",
            cx.member_type(m),
            cx.decode(m, 0)
        );
    }
    let _ = writeln!(o, "        Ok(Self {{");
    for (k, m) in st.members.iter().enumerate() {
        let _ = writeln!(o, "            {}: m{k},", ident(&m.name));
    }
    let _ = writeln!(o, "        }})\n    }}\n}}\n");
}

/// `LcmMessage`: type name, fingerprint, framed encode and decode.
fn message_impl(cx: &Ctx<'_>, o: &mut String) {
    let st = cx.st;
    let name = struct_name(&st.name.name);
    let full = st.name.to_string();
    let _ = writeln!(o, "impl {MSG}::LcmMessage for {name} {{");
    let _ = writeln!(o, "    const TYPE_NAME: &'static str = {full:?};");
    let _ = writeln!(
        o,
        "    fn fingerprint() -> u64 {{\n        Self::FINGERPRINT\n    }}"
    );
    let _ = writeln!(
        o,
        "    fn try_encode(&self) -> ::core::result::Result<::std::vec::Vec<u8>, {MSG}::EncodeError> {{"
    );
    let _ = writeln!(
        o,
        "        {WIRE}::encode_message(Self::FINGERPRINT, self)\n    }}"
    );
    let _ = writeln!(
        o,
        "    fn decode(bytes: &[u8]) -> ::core::result::Result<Self, {MSG}::DecodeError> {{"
    );
    let _ = writeln!(
        o,
        "        {WIRE}::decode_message({full:?}, Self::FINGERPRINT, bytes)\n    }}\n}}\n"
    );
}

/// `LcmValue`: the JSON view and the sample of the registry.
fn value_impl(cx: &Ctx<'_>, o: &mut String) {
    let st = cx.st;
    let name = struct_name(&st.name.name);
    let _ = writeln!(o, "impl {REG}::LcmValue for {name} {{");
    let _ = writeln!(o, "    fn to_json(&self) -> ::serde_json::Value {{");
    let mutable = if st.members.is_empty() { "" } else { "mut " };
    let _ = writeln!(o, "        let {mutable}map = ::serde_json::Map::new();");
    for m in &st.members {
        let _ = writeln!(
            o,
            "        {{\n            let v = &self.{};\n            map.insert({:?}.to_owned(), {});\n        }}",
            ident(&m.name),
            m.name,
            cx.json(m, "v", 0)
        );
    }
    let _ = writeln!(o, "        ::serde_json::Value::Object(map)\n    }}");
    let _ = writeln!(
        o,
        "    #[allow(unused_variables, clippy::identity_op, clippy::erasing_op)]"
    );
    let _ = writeln!(o, "    fn sample_at(depth: u32) -> Self {{");
    let _ = writeln!(o, "        let len: usize = {REG}::sample::length(depth);");
    let _ = writeln!(o, "        Self {{");
    for (k, m) in st.members.iter().enumerate() {
        let value = if st.is_length_member(&m.name) {
            format!("len as {}", cx.elem_type(&m.ty))
        } else {
            cx.sample(m, &format!("{}", 16 * k), 0)
        };
        let _ = writeln!(o, "            {}: {value},", ident(&m.name));
    }
    let _ = writeln!(o, "        }}\n    }}\n}}");
}
