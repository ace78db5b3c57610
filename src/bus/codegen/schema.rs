//! The parsed form of `.lcm` files: structs, members, array dimensions and constants, as lcm-gen sees them.
//! Names keep the exact text of the source, because lcm-gen hashes the text as written.

use std::fmt;
use std::path::PathBuf;

/// One of lcm-gen 1.3.1's primitive types (`int8_t` … `boolean`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Primitive {
    Int8,
    Int16,
    Int32,
    Int64,
    Float,
    Double,
    Boolean,
    Byte,
    String,
}

impl Primitive {
    /// Parses an LCM primitive type name, as written in a `.lcm` file.
    pub fn from_lcm(name: &str) -> Option<Self> {
        Some(match name {
            "int8_t" => Primitive::Int8,
            "int16_t" => Primitive::Int16,
            "int32_t" => Primitive::Int32,
            "int64_t" => Primitive::Int64,
            "float" => Primitive::Float,
            "double" => Primitive::Double,
            "boolean" => Primitive::Boolean,
            "byte" => Primitive::Byte,
            "string" => Primitive::String,
            _ => return None,
        })
    }

    /// The LCM name, which lcm-gen hashes for primitive members.
    pub fn lcm_name(self) -> &'static str {
        match self {
            Primitive::Int8 => "int8_t",
            Primitive::Int16 => "int16_t",
            Primitive::Int32 => "int32_t",
            Primitive::Int64 => "int64_t",
            Primitive::Float => "float",
            Primitive::Double => "double",
            Primitive::Boolean => "boolean",
            Primitive::Byte => "byte",
            Primitive::String => "string",
        }
    }

    /// The Rust type the generated code uses.
    pub fn rust_type(self) -> &'static str {
        match self {
            Primitive::Int8 => "i8",
            Primitive::Int16 => "i16",
            Primitive::Int32 => "i32",
            Primitive::Int64 => "i64",
            Primitive::Float => "f32",
            Primitive::Double => "f64",
            Primitive::Boolean => "bool",
            Primitive::Byte => "u8",
            Primitive::String => "::std::string::String",
        }
    }

    /// Encoded size in bytes; for a string, the size of the empty string (length + NUL).
    pub fn min_size(self) -> usize {
        match self {
            Primitive::Int8 | Primitive::Boolean | Primitive::Byte => 1,
            Primitive::Int16 => 2,
            Primitive::Int32 | Primitive::Float => 4,
            Primitive::Int64 | Primitive::Double => 8,
            Primitive::String => 5,
        }
    }

    /// May this type size an array (`int8_t` … `int64_t`)?
    pub fn is_array_dimension(self) -> bool {
        matches!(
            self,
            Primitive::Int8 | Primitive::Int16 | Primitive::Int32 | Primitive::Int64
        )
    }

    /// May this type hold a `const` (integers and floating point)?
    pub fn is_const_type(self) -> bool {
        self.is_array_dimension() || matches!(self, Primitive::Float | Primitive::Double)
    }
}

/// A fully qualified struct name: package (possibly empty or dotted) and short name.
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct QualName {
    pub package: String,
    pub name: String,
}

impl QualName {
    /// Splits `a.b.name_t` at the last dot; a name without a dot takes `default_package`.
    pub fn resolve(text: &str, default_package: &str) -> Self {
        match text.rsplit_once('.') {
            Some((package, name)) => QualName {
                package: package.to_owned(),
                name: name.to_owned(),
            },
            None => QualName {
                package: default_package.to_owned(),
                name: text.to_owned(),
            },
        }
    }
}

impl fmt::Display for QualName {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.package.is_empty() {
            write!(f, "{}", self.name)
        } else {
            write!(f, "{}.{}", self.package, self.name)
        }
    }
}

/// A member's type: a primitive, or another struct (any package).
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum TypeRef {
    Primitive(Primitive),
    Struct(QualName),
}

/// One array dimension, keeping the source text that lcm-gen hashes.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Dim {
    /// A literal size such as `3` or `0x10` (lcm-gen's `LCM_CONST`, mode 0).
    Literal { text: String, size: usize },
    /// The value of an earlier integer member (lcm-gen's `LCM_VAR`, mode 1).
    Member { name: String },
}

impl Dim {
    /// lcm-gen's dimension mode: 0 for a constant size, 1 for a variable one.
    pub fn mode(&self) -> u8 {
        match self {
            Dim::Literal { .. } => 0,
            Dim::Member { .. } => 1,
        }
    }

    /// The text as written in the `.lcm` file.
    pub fn text(&self) -> &str {
        match self {
            Dim::Literal { text, .. } => text,
            Dim::Member { name } => name,
        }
    }
}

/// A struct member (field).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Member {
    pub name: String,
    pub ty: TypeRef,
    pub dims: Vec<Dim>,
    pub doc: Option<String>,
}

/// The value of a `const` declaration, already checked against its type.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ConstValue {
    Int(i64),
    Float(f64),
}

/// A `const` declaration inside a struct.
#[derive(Debug, Clone, PartialEq)]
pub struct Const {
    pub name: String,
    pub ty: Primitive,
    pub text: String,
    pub value: ConstValue,
    pub doc: Option<String>,
}

/// One `struct` from a `.lcm` file.
#[derive(Debug, Clone, PartialEq)]
pub struct Struct {
    pub name: QualName,
    pub file: PathBuf,
    pub line: usize,
    pub members: Vec<Member>,
    pub consts: Vec<Const>,
    pub doc: Option<String>,
}

impl Struct {
    /// Is this member the length of some variable array in the struct?
    pub fn is_length_member(&self, name: &str) -> bool {
        self.members
            .iter()
            .flat_map(|m| &m.dims)
            .any(|d| matches!(d, Dim::Member { name: n } if n == name))
    }
}
