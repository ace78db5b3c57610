//! A tokenizer and parser for `.lcm` files that accepts exactly what lcm-gen 1.3.1 accepts for structs.
//! Token rules follow lcm-gen's `tokenize.c` (`{` is not a separator; `[ ] ; , ( ) : " '` are).

use super::error::CodegenError;
use super::schema::{Const, ConstValue, Dim, Member, Primitive, QualName, Struct, TypeRef};
use std::path::Path;

const SINGLE_CHAR_TOKENS: &str = "();\",:'[]";
const OP_CHARS: &str = "!~<>=&|^%*+=";

#[derive(Debug, Clone, PartialEq)]
struct Token {
    text: String,
    comment: bool,
    line: usize,
    column: usize,
}

/// Splits a file into lcm-gen's tokens; comments become comment tokens (their text, markers removed).
fn tokenize(path: &Path, src: &str) -> Result<Vec<Token>, CodegenError> {
    let chars: Vec<char> = src.chars().collect();
    let (mut i, mut line, mut col) = (0usize, 1usize, 1usize);
    let mut out = Vec::new();
    let advance = |i: &mut usize, line: &mut usize, col: &mut usize| {
        if chars[*i] == '\n' {
            *line += 1;
            *col = 1;
        } else {
            *col += 1;
        }
        *i += 1;
    };
    while i < chars.len() {
        let c = chars[i];
        if c.is_whitespace() {
            advance(&mut i, &mut line, &mut col);
            continue;
        }
        let (tline, tcol) = (line, col);
        let mut text = String::new();
        let mut comment = false;
        if c == '/' && chars.get(i + 1) == Some(&'/') {
            while i < chars.len() && chars[i] == '/' {
                advance(&mut i, &mut line, &mut col);
            }
            while i < chars.len() && chars[i] != '\n' {
                text.push(chars[i]);
                advance(&mut i, &mut line, &mut col);
            }
            text = text.trim().to_owned();
            comment = true;
        } else if c == '/' && chars.get(i + 1) == Some(&'*') {
            advance(&mut i, &mut line, &mut col);
            advance(&mut i, &mut line, &mut col);
            let mut body = String::new();
            loop {
                if i >= chars.len() {
                    return Err(parse_error(
                        path,
                        tline,
                        tcol,
                        "/*",
                        "EOF reached while parsing comment",
                    ));
                }
                if chars[i] == '*' && chars.get(i + 1) == Some(&'/') {
                    advance(&mut i, &mut line, &mut col);
                    advance(&mut i, &mut line, &mut col);
                    break;
                }
                body.push(chars[i]);
                advance(&mut i, &mut line, &mut col);
            }
            let lines: Vec<&str> = body
                .lines()
                .map(|l| l.trim().trim_start_matches('*').trim())
                .collect();
            text = lines.join("\n").trim().to_owned();
            comment = true;
        } else if c == '"' || c == '\'' {
            // String and character literals have no place in a struct; keep them whole for the error.
            text.push(c);
            advance(&mut i, &mut line, &mut col);
            while i < chars.len() && chars[i] != c && chars[i] != '\n' {
                text.push(chars[i]);
                advance(&mut i, &mut line, &mut col);
            }
            if i < chars.len() && chars[i] == c {
                text.push(c);
                advance(&mut i, &mut line, &mut col);
            }
        } else if OP_CHARS.contains(c) {
            while i < chars.len() && OP_CHARS.contains(chars[i]) {
                text.push(chars[i]);
                advance(&mut i, &mut line, &mut col);
            }
        } else if SINGLE_CHAR_TOKENS.contains(c) {
            text.push(c);
            advance(&mut i, &mut line, &mut col);
        } else {
            while i < chars.len() {
                let c = chars[i];
                if c.is_whitespace() || SINGLE_CHAR_TOKENS.contains(c) || OP_CHARS.contains(c) {
                    break;
                }
                text.push(c);
                advance(&mut i, &mut line, &mut col);
            }
        }
        out.push(Token {
            text,
            comment,
            line: tline,
            column: tcol,
        });
    }
    Ok(out)
}

fn parse_error(
    path: &Path,
    line: usize,
    column: usize,
    token: &str,
    message: &str,
) -> CodegenError {
    CodegenError::Parse {
        path: path.to_owned(),
        line,
        column,
        token: token.to_owned(),
        message: message.to_owned(),
    }
}

/// Is `s` a C identifier (lcm-gen checks only the first character; the generated code needs all)?
pub fn is_identifier(s: &str) -> bool {
    let mut chars = s.chars();
    matches!(chars.next(), Some(c) if c.is_ascii_alphabetic() || c == '_')
        && chars.all(|c| c.is_ascii_alphanumeric() || c == '_')
}

/// Parses a C integer literal as `strtoll(s, &end, 0)` does, requiring the whole text to be consumed.
pub fn parse_c_integer(s: &str) -> Option<i64> {
    let (neg, digits) = match s.strip_prefix('-') {
        Some(rest) => (true, rest),
        None => (false, s.strip_prefix('+').unwrap_or(s)),
    };
    let (radix, body) = if let Some(hex) = digits
        .strip_prefix("0x")
        .or_else(|| digits.strip_prefix("0X"))
    {
        (16, hex)
    } else if digits.len() > 1 && digits.starts_with('0') {
        (8, &digits[1..])
    } else {
        (10, digits)
    };
    if body.is_empty() || body.starts_with(['+', '-']) {
        return None;
    }
    let magnitude = i128::from_str_radix(body, radix).ok()?;
    let value = if neg { -magnitude } else { magnitude };
    i64::try_from(value).ok()
}

struct Parser<'a> {
    path: &'a Path,
    tokens: Vec<Token>,
    pos: usize,
    package: String,
    /// Comments seen since the last declaration: the doc of the next struct or member.
    doc: Vec<String>,
}

impl<'a> Parser<'a> {
    fn skip_comments(&mut self) {
        while let Some(t) = self.tokens.get(self.pos) {
            if !t.comment {
                break;
            }
            self.doc.push(t.text.clone());
            self.pos += 1;
        }
    }

    fn take_doc(&mut self) -> Option<String> {
        let doc = std::mem::take(&mut self.doc);
        let doc: Vec<String> = doc.into_iter().filter(|d| !d.is_empty()).collect();
        (!doc.is_empty()).then(|| doc.join("\n"))
    }

    fn error_here(&self, message: &str) -> CodegenError {
        match self.tokens.get(self.pos.saturating_sub(1)) {
            Some(t) => parse_error(self.path, t.line, t.column, &t.text, message),
            None => parse_error(self.path, 1, 1, "", message),
        }
    }

    /// The next non-comment token, or an error naming what was expected.
    fn next(&mut self, expected: &str) -> Result<Token, CodegenError> {
        self.skip_comments();
        match self.tokens.get(self.pos) {
            Some(t) => {
                self.pos += 1;
                Ok(t.clone())
            }
            None => Err(self.error_here(&format!("end of file reached, expected {expected}"))),
        }
    }

    fn peek_is(&mut self, text: &str) -> bool {
        self.skip_comments();
        matches!(self.tokens.get(self.pos), Some(t) if t.text == text)
    }

    fn try_consume(&mut self, text: &str) -> bool {
        let found = self.peek_is(text);
        if found {
            self.pos += 1;
        }
        found
    }

    fn require(&mut self, text: &str) -> Result<(), CodegenError> {
        let t = self.next(&format!("`{text}`"))?;
        if t.text != text {
            return Err(self.error_here(&format!("expected `{text}`")));
        }
        Ok(())
    }

    fn parse_file(&mut self, structs: &mut Vec<Struct>) -> Result<(), CodegenError> {
        loop {
            self.skip_comments();
            if self.pos >= self.tokens.len() {
                return Ok(());
            }
            let t = self.next("`package` or `struct`")?;
            match t.text.as_str() {
                "package" => {
                    let name = self.next("package name")?;
                    if !name.text.split('.').all(is_identifier) {
                        return Err(self.error_here("invalid package name"));
                    }
                    self.package = name.text;
                    self.require(";")?;
                    self.doc.clear();
                }
                "struct" => structs.push(self.parse_struct(t.line)?),
                "enum" => {
                    return Err(self.error_here(
                        "enums are not supported (lcm-gen 1.3.1 has no C++ or Python output for them); \
                         use a struct with const members",
                    ))
                }
                _ => return Err(self.error_here("missing struct token")),
            }
        }
    }

    fn parse_struct(&mut self, line: usize) -> Result<Struct, CodegenError> {
        let name = self.next("struct name")?;
        if !is_identifier(&name.text) {
            return Err(self.error_here("invalid struct name"));
        }
        let doc = self.take_doc();
        let mut st = Struct {
            name: QualName {
                package: self.package.clone(),
                name: name.text,
            },
            file: self.path.to_owned(),
            line,
            members: Vec::new(),
            consts: Vec::new(),
            doc,
        };
        self.require("{")?;
        self.doc.clear();
        while !self.try_consume("}") {
            self.parse_member(&mut st)?;
        }
        self.doc.clear();
        Ok(st)
    }

    fn check_new_name(&self, st: &Struct, name: &Token) -> Result<(), CodegenError> {
        if !is_identifier(&name.text) {
            return Err(self.error_here("invalid member name: must be [a-zA-Z_][a-zA-Z0-9_]*"));
        }
        let taken = st.members.iter().any(|m| m.name == name.text)
            || st.consts.iter().any(|c| c.name == name.text);
        if taken {
            return Err(self.error_here(&format!("duplicate member name `{}`", name.text)));
        }
        Ok(())
    }

    fn parse_member(&mut self, st: &mut Struct) -> Result<(), CodegenError> {
        if self.try_consume("struct") || self.peek_is("enum") {
            return Err(self.error_here("nested struct and enum declarations are not implemented"));
        }
        if self.try_consume("const") {
            return self.parse_const(st);
        }
        let ty_tok = self.next("type identifier")?;
        let ty = match Primitive::from_lcm(&ty_tok.text) {
            Some(p) => TypeRef::Primitive(p),
            None if ty_tok.text.split('.').all(is_identifier) => {
                if ty_tok.text == "int" {
                    return Err(self.error_here(
                        "unknown type `int`; use int8_t, int16_t, int32_t or int64_t",
                    ));
                }
                TypeRef::Struct(QualName::resolve(&ty_tok.text, &self.package))
            }
            None => return Err(self.error_here("invalid type name")),
        };
        loop {
            let doc = self.take_doc();
            let name = self.next("member name")?;
            self.check_new_name(st, &name)?;
            let mut dims = Vec::new();
            while self.try_consume("[") {
                dims.push(self.parse_dim(st)?);
                self.require("]")?;
            }
            st.members.push(Member {
                name: name.text,
                ty: ty.clone(),
                dims,
                doc,
            });
            if !self.try_consume(",") {
                break;
            }
        }
        self.require(";")
    }

    fn parse_dim(&mut self, st: &Struct) -> Result<Dim, CodegenError> {
        let t = self.next("array size")?;
        if t.text.starts_with(|c: char| c.is_ascii_digit()) {
            return match parse_c_integer(&t.text) {
                Some(n) if n > 0 && n <= i32::MAX as i64 => Ok(Dim::Literal {
                    text: t.text,
                    size: n as usize,
                }),
                Some(_) => Err(self.error_here("constant array size must be > 0 and fit an int")),
                None => Err(self.error_here("invalid constant array size")),
            };
        }
        if t.text == "]" {
            return Err(
                self.error_here("array sizes must be declared either as a constant or variable")
            );
        }
        if st.consts.iter().any(|c| c.name == t.text) {
            return Err(self.error_here(
                "lcm-gen 1.3.1 does not accept a const as an array size; write the number or use a member",
            ));
        }
        match st.members.iter().find(|m| m.name == t.text) {
            Some(m) if !m.dims.is_empty() => {
                Err(self.error_here(&format!("array dimension `{}` must not be an array", t.text)))
            }
            Some(Member {
                ty: TypeRef::Primitive(p),
                ..
            }) if p.is_array_dimension() => Ok(Dim::Member { name: t.text }),
            Some(_) => Err(self.error_here(&format!("array dimension `{}` must be an integer type", t.text))),
            None => Err(self.error_here(&format!(
                "unknown variable array index `{}`; index variables must be declared before the array",
                t.text
            ))),
        }
    }

    fn parse_const(&mut self, st: &mut Struct) -> Result<(), CodegenError> {
        let ty_tok = self.next("const type")?;
        let ty = match Primitive::from_lcm(&ty_tok.text) {
            Some(p) if p.is_const_type() => p,
            _ => return Err(self.error_here("invalid type for const")),
        };
        loop {
            let doc = self.take_doc();
            let name = self.next("const name")?;
            self.check_new_name(st, &name)?;
            self.require("=")?;
            let v = self.next("constant value")?;
            let value = const_value(ty, &v.text).map_err(|e| self.error_here(&e.to_string()))?;
            st.consts.push(Const {
                name: name.text,
                ty,
                text: v.text,
                value,
                doc,
            });
            if !self.try_consume(",") {
                break;
            }
        }
        self.require(";")
    }
}

/// What is wrong with a const's value (the parser puts it at the value's token).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
enum ConstError {
    #[error("expected integer value")]
    NotAnInteger,
    #[error("integer value out of range for {}", ty.lcm_name())]
    IntegerOutOfRange { ty: Primitive },
    #[error("expected floating point value (decimal notation)")]
    NotAFloat,
    #[error("floating point constants must be finite")]
    NotFinite,
    #[error("floating point value out of range for float")]
    FloatOutOfRange,
    #[error("invalid type for const")]
    InvalidType,
}

/// Checks a const's text against its type the way lcm-gen does (strtoll / strtod, range checks).
fn const_value(ty: Primitive, text: &str) -> Result<ConstValue, ConstError> {
    let int_range = |min: i64, max: i64| -> Result<ConstValue, ConstError> {
        let v = parse_c_integer(text).ok_or(ConstError::NotAnInteger)?;
        if v < min || v > max {
            return Err(ConstError::IntegerOutOfRange { ty });
        }
        Ok(ConstValue::Int(v))
    };
    match ty {
        Primitive::Int8 => int_range(i8::MIN.into(), i8::MAX.into()),
        Primitive::Int16 => int_range(i16::MIN.into(), i16::MAX.into()),
        Primitive::Int32 => int_range(i32::MIN.into(), i32::MAX.into()),
        Primitive::Int64 => int_range(i64::MIN, i64::MAX),
        Primitive::Float | Primitive::Double => {
            let v: f64 = text.parse().map_err(|_| ConstError::NotAFloat)?;
            if !v.is_finite() {
                return Err(ConstError::NotFinite);
            }
            if ty == Primitive::Float && v.abs() > f32::MAX as f64 {
                return Err(ConstError::FloatOutOfRange);
            }
            Ok(ConstValue::Float(v))
        }
        _ => Err(ConstError::InvalidType),
    }
}

/// Parses one `.lcm` file's text into its structs.
pub fn parse_lcm(path: &Path, src: &str) -> Result<Vec<Struct>, CodegenError> {
    let mut parser = Parser {
        path,
        tokens: tokenize(path, src)?,
        pos: 0,
        package: String::new(),
        doc: Vec::new(),
    };
    let mut structs = Vec::new();
    parser.parse_file(&mut structs)?;
    Ok(structs)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(src: &str) -> Result<Vec<Struct>, CodegenError> {
        parse_lcm(Path::new("t.lcm"), src)
    }

    fn error(src: &str) -> String {
        parse(src).unwrap_err().to_string()
    }

    #[test]
    fn parses_members_dims_consts_and_docs() {
        let s = parse(
            "package a.b;\n// The doc.\nstruct x_t {\n  const int8_t K = -0x10, L = 010;\n  // n doc\n  \
             int32_t n;\n  double v[n][0x3], w;\n  other.y_t y;\n  z_t z;\n}\n",
        )
        .unwrap();
        let x = &s[0];
        assert_eq!(x.name.to_string(), "a.b.x_t");
        assert_eq!(x.doc.as_deref(), Some("The doc."));
        assert_eq!(x.consts[0].value, ConstValue::Int(-16));
        assert_eq!(
            x.consts[1].value,
            ConstValue::Int(8),
            "C octal, as strtoll reads it"
        );
        assert_eq!(x.members[0].doc.as_deref(), Some("n doc"));
        assert_eq!(
            x.members[1].dims,
            vec![
                Dim::Member { name: "n".into() },
                Dim::Literal {
                    text: "0x3".into(),
                    size: 3
                }
            ]
        );
        assert!(x.members[2].dims.is_empty(), "w is a plain double");
        assert_eq!(
            x.members[3].ty,
            TypeRef::Struct(QualName::resolve("other.y_t", ""))
        );
        assert_eq!(
            x.members[4].ty,
            TypeRef::Struct(QualName::resolve("a.b.z_t", ""))
        );
    }

    #[test]
    fn block_comments_and_missing_spaces_around_separators() {
        let s = parse("/* top\n * more */ struct t { int8_t a[2],b;/* c */ }").unwrap();
        assert_eq!(s[0].members.len(), 2);
        assert_eq!(s[0].doc.as_deref(), Some("top\nmore"));
    }

    /// A bad const gives `file:line:column: message (at `token`)`, the message word for word.
    #[test]
    fn const_errors_name_the_value_and_the_type() {
        for (src, message) in [
            (
                "struct t {\n const int8_t S = 300; }",
                "t.lcm:2:19: integer value out of range for int8_t (at `300`)",
            ),
            (
                "struct t {\n const int32_t S = 1.5; }",
                "t.lcm:2:20: expected integer value (at `1.5`)",
            ),
            (
                "struct t {\n const double S = 0x10; }",
                "t.lcm:2:19: expected floating point value (decimal notation) (at `0x10`)",
            ),
            (
                "struct t {\n const double S = inf; }",
                "t.lcm:2:19: floating point constants must be finite (at `inf`)",
            ),
            (
                "struct t {\n const float S = 1e39; }",
                "t.lcm:2:18: floating point value out of range for float (at `1e39`)",
            ),
        ] {
            assert_eq!(error(src), message, "{src}");
        }
        assert_eq!(
            const_value(Primitive::Boolean, "1")
                .unwrap_err()
                .to_string(),
            "invalid type for const"
        );
    }

    #[test]
    fn rejects_what_lcm_gen_rejects() {
        let cases = [
            (
                "struct t { int32_t n; int32_t n; }",
                "duplicate member name",
            ),
            (
                "struct t { double v[n]; int32_t n; }",
                "declared before the array",
            ),
            (
                "struct t { double n; double v[n]; }",
                "must be an integer type",
            ),
            (
                "struct t { int8_t n[2]; double v[n]; }",
                "must not be an array",
            ),
            ("struct t { double v[0]; }", "must be > 0"),
            (
                "struct t { double v[]; }",
                "either as a constant or variable",
            ),
            ("struct t { const string S = 1; }", "invalid type for const"),
            ("struct t { const int8_t S = 300; }", "out of range"),
            ("struct t { const int32_t S = 1.5; }", "expected integer"),
            ("struct t { int x; }", "unknown type `int`"),
            ("enum e { A, B }", "enums are not supported"),
            ("struct t { int32_t a }", "expected `;`"),
            ("struct t { int32_t a;", "end of file"),
            ("message t { }", "missing struct token"),
        ];
        for (src, want) in cases {
            let got = error(src);
            assert!(got.contains(want), "{src}: got `{got}`, want `{want}`");
        }
    }

    #[test]
    fn const_array_sizes_are_rejected_like_lcm_gen_1_3_1() {
        let got = error("struct t { const int32_t N = 3; double v[N]; }");
        assert!(
            got.contains("does not accept a const as an array size"),
            "{got}"
        );
    }

    #[test]
    fn errors_name_file_line_and_token() {
        let got = error("package p;\nstruct t {\n  int32_t 9lives;\n}");
        assert!(got.starts_with("t.lcm:3:11:"), "{got}");
        assert!(got.contains("`9lives`"), "{got}");
    }

    #[test]
    fn c_integers() {
        assert_eq!(parse_c_integer("0x7fff"), Some(0x7fff));
        assert_eq!(parse_c_integer("-9223372036854775808"), Some(i64::MIN));
        assert_eq!(parse_c_integer("9223372036854775808"), None);
        assert_eq!(parse_c_integer("3abc"), None);
        assert_eq!(parse_c_integer("08"), None);
    }
}
