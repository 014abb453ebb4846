//! Tokenizer and parser for the LCM type language.
//!
//! Grammar (as accepted by the official lcm-gen 1.5):
//! ```text
//! file     := ("package" NAME ";")? struct*
//! struct   := "struct" IDENT "{" (const | member)* "}"
//! const    := "const" TYPE IDENT "=" VALUE ("," IDENT "=" VALUE)* ";"
//! member   := TYPE IDENT dims ("," IDENT dims)* ";"
//! dims     := ("[" (NUMBER | IDENT) "]")*
//! ```
//! `//` and `/* */` comments are allowed anywhere. As in the official lcm-gen, the comments
//! since the previous declaration document the next struct, member or constant declaration: a
//! comment at the end of a line documents the declaration on the *next* line, so `.lcm` files
//! write each doc before its field. The official generator gives a declaration of several
//! names (`const int8_t A = 1, B = 2;`) the doc on its first name only; here every name of the
//! declaration gets it, since each is its own item in Rust.

use crate::ast::{ConstValue, Constant, Dim, Member, Primitive, Span, Struct, TypeRef};
use crate::GenError;

#[derive(Debug, Clone, PartialEq)]
enum Tok {
    Ident(String),
    Number(String),
    Punct(char),
    Eof,
}

#[derive(Debug, Clone)]
struct Token {
    tok: Tok,
    line: usize,
    column: usize,
    /// The comments between the previous token and this one.
    leading: Vec<String>,
}

fn tokenize(file: &str, src: &str) -> Result<Vec<Token>, GenError> {
    let chars: Vec<char> = src.chars().collect();
    let mut tokens: Vec<Token> = Vec::new();
    let mut pending: Vec<String> = Vec::new();
    let (mut i, mut line, mut col) = (0usize, 1usize, 1usize);
    let err = |line, column, message: String| GenError::Parse {
        span: Span {
            file: file.to_string(),
            line,
            column,
        },
        message,
    };

    while i < chars.len() {
        let c = chars[i];
        if c == '\n' {
            i += 1;
            line += 1;
            col = 1;
            continue;
        }
        if c.is_whitespace() {
            i += 1;
            col += 1;
            continue;
        }
        let (start_line, start_col) = (line, col);
        if c == '/' && chars.get(i + 1) == Some(&'/') {
            let mut text = String::new();
            i += 2;
            while i < chars.len() && chars[i] != '\n' {
                text.push(chars[i]);
                i += 1;
            }
            col = 1; // the newline is consumed by the main loop
            push_comment(&mut pending, clean_line_comment(&text));
            continue;
        }
        if c == '/' && chars.get(i + 1) == Some(&'*') {
            let mut text = String::new();
            i += 2;
            col += 2;
            loop {
                if i >= chars.len() {
                    return Err(err(start_line, start_col, "unterminated comment".into()));
                }
                if chars[i] == '*' && chars.get(i + 1) == Some(&'/') {
                    i += 2;
                    col += 2;
                    break;
                }
                if chars[i] == '\n' {
                    line += 1;
                    col = 1;
                } else {
                    col += 1;
                }
                text.push(chars[i]);
                i += 1;
            }
            push_comment(&mut pending, clean_block_comment(&text));
            continue;
        }
        let tok = if c.is_ascii_alphabetic() || c == '_' {
            let mut s = String::new();
            while i < chars.len() && (chars[i].is_ascii_alphanumeric() || "_.".contains(chars[i])) {
                s.push(chars[i]);
                i += 1;
                col += 1;
            }
            Tok::Ident(s)
        } else if c.is_ascii_digit()
            || ((c == '-' || c == '+' || c == '.')
                && chars
                    .get(i + 1)
                    .is_some_and(|d| d.is_ascii_digit() || *d == '.'))
        {
            let mut s = String::new();
            s.push(c);
            i += 1;
            col += 1;
            while i < chars.len() {
                let d = chars[i];
                let after_exponent = matches!(s.chars().last(), Some('e' | 'E'))
                    && !s.starts_with("0x")
                    && !s.starts_with("0X");
                if d.is_ascii_alphanumeric()
                    || d == '.'
                    || ((d == '-' || d == '+') && after_exponent)
                {
                    s.push(d);
                    i += 1;
                    col += 1;
                } else {
                    break;
                }
            }
            Tok::Number(s)
        } else if "{}[];,=".contains(c) {
            i += 1;
            col += 1;
            Tok::Punct(c)
        } else {
            return Err(err(line, col, format!("unexpected character `{c}`")));
        };
        tokens.push(Token {
            tok,
            line: start_line,
            column: start_col,
            leading: std::mem::take(&mut pending),
        });
    }
    tokens.push(Token {
        tok: Tok::Eof,
        line,
        column: col,
        leading: pending,
    });
    Ok(tokens)
}

fn push_comment(pending: &mut Vec<String>, text: String) {
    if !text.is_empty() {
        pending.push(text);
    }
}

fn clean_line_comment(text: &str) -> String {
    text.trim_start_matches('/').trim().to_string()
}

fn clean_block_comment(text: &str) -> String {
    let lines: Vec<&str> = text
        .lines()
        .map(|l| {
            let t = l.trim();
            t.strip_prefix('*').map(str::trim).unwrap_or(t)
        })
        .collect();
    let text = lines.join("\n");
    text.trim_matches(|c: char| c == '*' || c.is_whitespace())
        .to_string()
}

fn is_identifier(s: &str) -> bool {
    let mut chars = s.chars();
    chars
        .next()
        .is_some_and(|c| c.is_ascii_alphabetic() || c == '_')
        && chars.all(|c| c.is_ascii_alphanumeric() || c == '_')
}

fn is_qualified_name(s: &str) -> bool {
    s.split('.').all(is_identifier)
}

struct Parser<'a> {
    file: &'a str,
    tokens: Vec<Token>,
    pos: usize,
}

impl Parser<'_> {
    fn peek(&self) -> &Token {
        &self.tokens[self.pos]
    }

    fn next(&mut self) -> Token {
        let t = self.tokens[self.pos].clone();
        if !matches!(t.tok, Tok::Eof) {
            self.pos += 1;
        }
        t
    }

    fn span_of(&self, t: &Token) -> Span {
        Span {
            file: self.file.to_string(),
            line: t.line,
            column: t.column,
        }
    }

    fn error_at(&self, t: &Token, message: impl Into<String>) -> GenError {
        GenError::Parse {
            span: self.span_of(t),
            message: message.into(),
        }
    }

    fn expect_punct(&mut self, c: char) -> Result<Token, GenError> {
        let t = self.next();
        if t.tok == Tok::Punct(c) {
            Ok(t)
        } else {
            Err(self.error_at(&t, format!("expected `{c}`, found {}", describe(&t.tok))))
        }
    }

    fn expect_ident(&mut self, what: &str) -> Result<(String, Token), GenError> {
        let t = self.next();
        match &t.tok {
            Tok::Ident(s) => Ok((s.clone(), t.clone())),
            other => Err(self.error_at(&t, format!("expected {what}, found {}", describe(other)))),
        }
    }

    fn expect_simple_ident(&mut self, what: &str) -> Result<(String, Token), GenError> {
        let (s, t) = self.expect_ident(what)?;
        if !is_identifier(&s) {
            return Err(self.error_at(&t, format!("invalid {what} `{s}`")));
        }
        Ok((s, t))
    }

    fn parse_file(&mut self) -> Result<Vec<Struct>, GenError> {
        let mut package = String::new();
        if self.peek().tok == Tok::Ident("package".into()) {
            self.next();
            let (name, t) = self.expect_ident("a package name")?;
            if !is_qualified_name(&name) {
                return Err(self.error_at(&t, format!("invalid package name `{name}`")));
            }
            package = name;
            self.expect_punct(';')?;
        }
        let mut structs = Vec::new();
        loop {
            let t = self.next();
            match &t.tok {
                Tok::Eof => break,
                Tok::Ident(kw) if kw == "struct" => structs.push(self.parse_struct(&package, t)?),
                Tok::Ident(kw) if kw == "enum" => {
                    return Err(self.error_at(
                        &t,
                        "enums are not supported (as in lcm-gen 1.5): use integer constants",
                    ))
                }
                Tok::Ident(kw) if kw == "package" => {
                    return Err(self.error_at(&t, "`package` must come first and only once"))
                }
                other => {
                    return Err(
                        self.error_at(&t, format!("expected `struct`, found {}", describe(other)))
                    )
                }
            }
        }
        Ok(structs)
    }

    fn parse_struct(&mut self, package: &str, struct_tok: Token) -> Result<Struct, GenError> {
        let (name, _) = self.expect_simple_ident("a struct name")?;
        self.expect_punct('{')?;
        let mut s = Struct {
            package: package.to_string(),
            name,
            members: Vec::new(),
            constants: Vec::new(),
            doc: join_doc(&struct_tok.leading),
            span: self.span_of(&struct_tok),
        };
        loop {
            let t = self.peek().clone();
            match &t.tok {
                Tok::Punct('}') => {
                    self.next();
                    break;
                }
                Tok::Ident(kw) if kw == "const" => {
                    self.next();
                    self.parse_const(&mut s, &t)?;
                }
                Tok::Ident(_) => self.parse_member(&mut s)?,
                Tok::Eof => {
                    return Err(self.error_at(&t, format!("struct `{}` is not closed", s.name)))
                }
                other => {
                    return Err(self.error_at(
                        &t,
                        format!(
                            "expected a member, a const or `}}`, found {}",
                            describe(other)
                        ),
                    ))
                }
            }
        }
        Ok(s)
    }

    fn check_new_name(&self, s: &Struct, name: &str, t: &Token) -> Result<(), GenError> {
        if s.members.iter().any(|m| m.name == name) || s.constants.iter().any(|c| c.name == name) {
            return Err(self.error_at(t, format!("duplicate member name `{name}`")));
        }
        Ok(())
    }

    fn parse_const(&mut self, s: &mut Struct, const_tok: &Token) -> Result<(), GenError> {
        let (ty_name, ty_tok) = self.expect_ident("a const type")?;
        let ty = Primitive::from_lcm_name(&ty_name)
            .filter(|p| p.is_const_type())
            .ok_or_else(|| {
                self.error_at(
                    &ty_tok,
                    format!(
                        "invalid type `{ty_name}` for a const: allowed are int8_t, int16_t, \
                         int32_t, int64_t, float and double"
                    ),
                )
            })?;
        let mut decls = Vec::new();
        loop {
            let (name, name_tok) = self.expect_simple_ident("a const name")?;
            self.check_new_name(s, &name, &name_tok)?;
            if decls
                .iter()
                .any(|(n, _, _, _): &(String, _, _, _)| *n == name)
            {
                return Err(self.error_at(&name_tok, format!("duplicate member name `{name}`")));
            }
            self.expect_punct('=')?;
            let vt = self.next();
            let text = match &vt.tok {
                Tok::Number(n) => n.clone(),
                other => {
                    return Err(
                        self.error_at(&vt, format!("expected a number, found {}", describe(other)))
                    )
                }
            };
            let value = parse_const_value(ty, &text).map_err(|m| self.error_at(&vt, m))?;
            decls.push((name, value, text, name_tok));
            let sep = self.next();
            match sep.tok {
                Tok::Punct(',') => continue,
                Tok::Punct(';') => {
                    let doc = join_doc(&const_tok.leading);
                    for (name, value, text, name_tok) in decls {
                        s.constants.push(Constant {
                            name,
                            ty,
                            value,
                            text,
                            doc: doc.clone(),
                            span: self.span_of(&name_tok),
                        });
                    }
                    return Ok(());
                }
                ref other => {
                    return Err(self.error_at(
                        &sep,
                        format!("expected `,` or `;`, found {}", describe(other)),
                    ))
                }
            }
        }
    }

    fn parse_member(&mut self, s: &mut Struct) -> Result<(), GenError> {
        let (ty_name, ty_tok) = self.expect_ident("a type")?;
        let ty = match Primitive::from_lcm_name(&ty_name) {
            Some(p) => TypeRef::Primitive(p),
            None => {
                if !is_qualified_name(&ty_name) {
                    return Err(self.error_at(&ty_tok, format!("invalid type name `{ty_name}`")));
                }
                if ty_name.contains('.') || s.package.is_empty() {
                    TypeRef::Struct(ty_name)
                } else {
                    TypeRef::Struct(format!("{}.{}", s.package, ty_name))
                }
            }
        };
        let first = s.members.len();
        loop {
            let (name, name_tok) = self.expect_simple_ident("a member name")?;
            self.check_new_name(s, &name, &name_tok)?;
            let mut dims = Vec::new();
            while self.peek().tok == Tok::Punct('[') {
                self.next();
                let dt = self.next();
                let dim = match &dt.tok {
                    Tok::Number(text) => {
                        let size = parse_int(text)
                            .ok()
                            .and_then(|v| usize::try_from(v).ok())
                            .ok_or_else(|| {
                                self.error_at(&dt, format!("invalid array size `{text}`"))
                            })?;
                        if size == 0 {
                            return Err(self.error_at(&dt, "constant array size must be > 0"));
                        }
                        Dim::Fixed {
                            size,
                            text: text.clone(),
                        }
                    }
                    Tok::Ident(var) => {
                        let sizer = s.members.iter().find(|m| m.name == *var).ok_or_else(|| {
                            self.error_at(
                                &dt,
                                format!(
                                    "unknown array size variable `{var}`: it must be an integer \
                                     member declared before the array"
                                ),
                            )
                        })?;
                        let sizer = match sizer.ty {
                            TypeRef::Primitive(p) if p.is_integer() && sizer.dims.is_empty() => p,
                            _ => {
                                return Err(self.error_at(
                                    &dt,
                                    format!("array size `{var}` must be a scalar integer member"),
                                ))
                            }
                        };
                        Dim::Variable {
                            member: var.clone(),
                            sizer,
                        }
                    }
                    other => {
                        return Err(self.error_at(
                            &dt,
                            format!("expected an array size, found {}", describe(other)),
                        ))
                    }
                };
                dims.push(dim);
                self.expect_punct(']')?;
            }
            s.members.push(Member {
                name,
                ty: ty.clone(),
                dims,
                doc: None,
                span: self.span_of(&name_tok),
            });
            let sep = self.next();
            match sep.tok {
                Tok::Punct(',') => continue,
                Tok::Punct(';') => {
                    let doc = join_doc(&ty_tok.leading);
                    for m in &mut s.members[first..] {
                        m.doc.clone_from(&doc);
                    }
                    return Ok(());
                }
                ref other => {
                    return Err(self.error_at(
                        &sep,
                        format!("expected `,` or `;`, found {}", describe(other)),
                    ))
                }
            }
        }
    }
}

fn describe(t: &Tok) -> String {
    match t {
        Tok::Ident(s) => format!("`{s}`"),
        Tok::Number(s) => format!("number `{s}`"),
        Tok::Punct(c) => format!("`{c}`"),
        Tok::Eof => "end of file".into(),
    }
}

fn join_doc(comments: &[String]) -> Option<String> {
    if comments.is_empty() {
        None
    } else {
        Some(comments.join("\n"))
    }
}

fn parse_int(text: &str) -> Result<i64, String> {
    let (neg, body) = match text.strip_prefix('-') {
        Some(b) => (true, b),
        None => (false, text.strip_prefix('+').unwrap_or(text)),
    };
    let magnitude =
        if let Some(hex) = body.strip_prefix("0x").or_else(|| body.strip_prefix("0X")) {
            u64::from_str_radix(hex, 16)
        } else {
            body.parse::<u64>()
        }
        .map_err(|_| format!("invalid integer `{text}`"))?;
    if neg {
        if magnitude > i64::MIN.unsigned_abs() {
            return Err(format!("integer `{text}` out of range"));
        }
        Ok((magnitude as i64).wrapping_neg())
    } else {
        i64::try_from(magnitude).map_err(|_| format!("integer `{text}` out of range"))
    }
}

fn parse_const_value(ty: Primitive, text: &str) -> Result<ConstValue, String> {
    match ty {
        Primitive::Float | Primitive::Double => {
            let v: f64 = text
                .parse()
                .map_err(|_| format!("invalid floating-point value `{text}`"))?;
            if !v.is_finite() || (ty == Primitive::Float && v.abs() > f64::from(f32::MAX)) {
                return Err(format!(
                    "floating-point value `{text}` out of range for {}",
                    ty.lcm_name()
                ));
            }
            Ok(ConstValue::Float(v))
        }
        _ => {
            let v = parse_int(text)?;
            let (lo, hi) = match ty {
                Primitive::Int8 => (i64::from(i8::MIN), i64::from(i8::MAX)),
                Primitive::Int16 => (i64::from(i16::MIN), i64::from(i16::MAX)),
                Primitive::Int32 => (i64::from(i32::MIN), i64::from(i32::MAX)),
                _ => (i64::MIN, i64::MAX),
            };
            if v < lo || v > hi {
                return Err(format!(
                    "integer value `{text}` out of range for {}",
                    ty.lcm_name()
                ));
            }
            Ok(ConstValue::Int(v))
        }
    }
}

/// Parses one LCM file's text; `file` names it in errors.
pub fn parse_str(file: &str, src: &str) -> Result<Vec<Struct>, GenError> {
    let tokens = tokenize(file, src)?;
    Parser {
        file,
        tokens,
        pos: 0,
    }
    .parse_file()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_members_dims_consts_and_docs() {
        let src = "package p.q;\n// A doc\nstruct a_t {\n  const int8_t X = 0x7f, Y = -3;\n  \
                   // count\n  int32_t n;\n  double m[n][3], z;\n  other_t o;\n  r.s_t t;\n}\n";
        let s = &parse_str("t.lcm", src).unwrap()[0];
        assert_eq!(s.full_name(), "p.q.a_t");
        assert_eq!(s.doc.as_deref(), Some("A doc"));
        assert_eq!(s.constants[0].value, ConstValue::Int(127));
        assert_eq!(s.constants[1].value, ConstValue::Int(-3));
        assert_eq!(s.members[0].doc.as_deref(), Some("count"));
        assert_eq!(s.members[1].doc, None);
        assert_eq!(s.members[1].dims.len(), 2);
        assert!(s.members[2].dims.is_empty());
        assert_eq!(s.members[3].ty, TypeRef::Struct("p.q.other_t".into()));
        assert_eq!(s.members[4].ty, TypeRef::Struct("r.s_t".into()));
    }

    #[test]
    fn a_comment_documents_the_next_declaration_as_the_official_lcm_gen_does() {
        let src = "/** S */ struct a_t { // first\n  int64_t utime; // of utime's successor\n  \
                   /* two */\n  // lines\n  double a[2], b;\n  const int8_t K = 1, L = 2; // to c\n  \
                   int8_t c;\n  int8_t d; // dropped: nothing follows\n}\n";
        let s = &parse_str("t.lcm", src).unwrap()[0];
        assert_eq!(s.doc.as_deref(), Some("S"));
        let docs: Vec<Option<&str>> = s.members.iter().map(|m| m.doc.as_deref()).collect();
        assert_eq!(
            docs,
            [
                Some("first"),
                Some("of utime's successor\ntwo\nlines"),
                Some("of utime's successor\ntwo\nlines"),
                Some("to c"),
                None
            ]
        );
        assert_eq!(s.constants[0].doc, None);
        assert_eq!(s.constants[1].doc, None);
    }

    #[test]
    fn errors_name_line_and_column() {
        let e = parse_str("bad.lcm", "package p;\nstruct a {\n  int32_t x\n}\n").unwrap_err();
        assert_eq!(e.to_string(), "bad.lcm:4:1: expected `,` or `;`, found `}`");
        let e = parse_str("bad.lcm", "struct a { double y[n]; int32_t n; }").unwrap_err();
        assert!(e
            .to_string()
            .starts_with("bad.lcm:1:21: unknown array size variable `n`"));
        let e = parse_str("bad.lcm", "struct a { const int8_t X = 0xff; }").unwrap_err();
        assert!(e.to_string().contains("out of range for int8_t"), "{e}");
        let e = parse_str("bad.lcm", "struct a { const byte X = 1; }").unwrap_err();
        assert!(
            e.to_string().contains("invalid type `byte` for a const"),
            "{e}"
        );
        let e = parse_str("bad.lcm", "struct a { double y[0]; }").unwrap_err();
        assert!(e.to_string().contains("must be > 0"), "{e}");
        let e = parse_str("bad.lcm", "struct a { int32_t x; int64_t x; }").unwrap_err();
        assert!(e.to_string().contains("duplicate member name `x`"), "{e}");
        let e = parse_str("bad.lcm", "struct a { /* open").unwrap_err();
        assert!(e.to_string().contains("unterminated comment"), "{e}");
    }
}
