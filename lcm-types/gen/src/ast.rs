//! The parsed form of LCM type files.

use std::fmt;

/// Where something is in a source file (1-based line and column).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Span {
    pub file: String,
    pub line: usize,
    pub column: usize,
}

impl fmt::Display for Span {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}:{}:{}", self.file, self.line, self.column)
    }
}

/// The primitive types of the LCM type language.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Primitive {
    Int8,
    Int16,
    Int32,
    Int64,
    Byte,
    Float,
    Double,
    String,
    Boolean,
}

impl Primitive {
    /// The primitive named `name` in the LCM language, if it is one.
    pub fn from_lcm_name(name: &str) -> Option<Primitive> {
        Some(match name {
            "int8_t" => Primitive::Int8,
            "int16_t" => Primitive::Int16,
            "int32_t" => Primitive::Int32,
            "int64_t" => Primitive::Int64,
            "byte" => Primitive::Byte,
            "float" => Primitive::Float,
            "double" => Primitive::Double,
            "string" => Primitive::String,
            "boolean" => Primitive::Boolean,
            _ => return None,
        })
    }

    /// The name as written in LCM files (and folded into fingerprints).
    pub fn lcm_name(self) -> &'static str {
        match self {
            Primitive::Int8 => "int8_t",
            Primitive::Int16 => "int16_t",
            Primitive::Int32 => "int32_t",
            Primitive::Int64 => "int64_t",
            Primitive::Byte => "byte",
            Primitive::Float => "float",
            Primitive::Double => "double",
            Primitive::String => "string",
            Primitive::Boolean => "boolean",
        }
    }

    /// Encoded size in bytes; for strings, the size of an empty one.
    pub fn min_size(self) -> usize {
        match self {
            Primitive::Int8 | Primitive::Byte | Primitive::Boolean => 1,
            Primitive::Int16 => 2,
            Primitive::Int32 | Primitive::Float => 4,
            Primitive::Int64 | Primitive::Double => 8,
            Primitive::String => 5,
        }
    }

    /// Integer types may size arrays.
    pub fn is_integer(self) -> bool {
        matches!(
            self,
            Primitive::Int8 | Primitive::Int16 | Primitive::Int32 | Primitive::Int64
        )
    }

    /// Types a `const` may have (as in the official lcm-gen).
    pub fn is_const_type(self) -> bool {
        self.is_integer() || matches!(self, Primitive::Float | Primitive::Double)
    }
}

/// A member's type: a primitive or a struct named by its fully qualified name.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum TypeRef {
    Primitive(Primitive),
    /// Fully qualified (`package.name`, or just `name` for types without a package).
    Struct(String),
}

/// One array dimension.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Dim {
    /// A constant size, with the text as written (it is hashed verbatim).
    Fixed { size: usize, text: String },
    /// A size given by an earlier integer member of type `sizer`.
    Variable { member: String, sizer: Primitive },
}

/// A data member of a struct.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Member {
    pub name: String,
    pub ty: TypeRef,
    pub dims: Vec<Dim>,
    pub doc: Option<String>,
    pub span: Span,
}

/// The value of a `const`.
#[derive(Debug, Clone, PartialEq)]
pub enum ConstValue {
    Int(i64),
    Float(f64),
}

/// A named constant of a struct.
#[derive(Debug, Clone, PartialEq)]
pub struct Constant {
    pub name: String,
    pub ty: Primitive,
    pub value: ConstValue,
    /// The value as written in the file.
    pub text: String,
    pub doc: Option<String>,
    pub span: Span,
}

/// An LCM struct.
#[derive(Debug, Clone, PartialEq)]
pub struct Struct {
    pub package: String,
    pub name: String,
    pub members: Vec<Member>,
    pub constants: Vec<Constant>,
    pub doc: Option<String>,
    pub span: Span,
}

impl Struct {
    /// `package.name`, or `name` when there is no package.
    pub fn full_name(&self) -> String {
        if self.package.is_empty() {
            self.name.clone()
        } else {
            format!("{}.{}", self.package, self.name)
        }
    }
}
