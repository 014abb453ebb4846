//! `lcm-gen-rs`: a parser for the LCM type language and a Rust code generator whose output is
//! byte-for-byte compatible with the official `lcm-gen` (C, C++, Python, Java, ...).
//!
//! The generated code depends only on the small runtime crate `lcm-codec`: one struct per LCM
//! type with public fields, the fingerprint constant, allocation-free encoding into a caller's
//! buffer, exact encoded size, and decoding from a byte slice with typed errors. Decoders never
//! panic and never allocate more than the input length justifies.
//!
//! Use it from a build script:
//!
//! ```no_run
//! // build.rs
//! let out = std::path::PathBuf::from(std::env::var("OUT_DIR").unwrap());
//! lcm_gen_rs::build::generate_dir("lcm", &out, &lcm_gen_rs::Options::default()).unwrap();
//! // lib.rs: include!(concat!(env!("OUT_DIR"), "/mod.rs"));
//! ```
//!
//! or from the command line: `lcm-gen-rs --rust-out DIR FILES…`, and
//! `lcm-gen-rs --fingerprints FILES…` to print each type's fingerprint.
//!
//! Type mapping: `int8_t`→`i8`, `int16_t`→`i16`, `int32_t`→`i32`, `int64_t`→`i64`, `byte`→`u8`,
//! `float`→`f32`, `double`→`f64`, `string`→`String`, `boolean`→`bool`; a constant dimension `[N]`
//! becomes `[T; N]`, a variable one `Vec<T>`, outermost first (`double m[n][3]` is
//! `Vec<[f64; 3]>`). Package `a.b` becomes module `a::b`; type and member names are kept as
//! written (Rust keywords become raw identifiers, `self`/`super`/`crate`/`Self` get a trailing `_`).

pub mod ast;
pub mod parse;
mod rust;

use std::collections::{BTreeMap, HashSet};
use std::path::{Path, PathBuf};

use ast::{Dim, Span, Struct, TypeRef};

pub use rust::GeneratedFile;

/// Why LCM files could not be turned into Rust.
#[derive(Debug, thiserror::Error)]
pub enum GenError {
    /// A syntax or semantic error at a place in a file.
    #[error("{span}: {message}")]
    Parse { span: Span, message: String },
    /// A file could not be read or written.
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
}

/// A checked set of LCM structs from one or more files: every referenced type is defined,
/// names are unique, and no struct contains itself by value.
#[derive(Debug, Clone)]
pub struct TypeSet {
    structs: Vec<Struct>,
    index: BTreeMap<String, usize>,
}

impl TypeSet {
    /// Parses and checks the given files.
    pub fn from_files<P: AsRef<Path>>(paths: &[P]) -> Result<TypeSet, GenError> {
        let mut sources = Vec::new();
        for p in paths {
            let p = p.as_ref();
            let text = std::fs::read_to_string(p).map_err(|source| GenError::Io {
                path: p.to_path_buf(),
                source,
            })?;
            sources.push((p.display().to_string(), text));
        }
        let refs: Vec<(&str, &str)> = sources
            .iter()
            .map(|(n, t)| (n.as_str(), t.as_str()))
            .collect();
        TypeSet::from_sources(&refs)
    }

    /// Parses and checks `(file name, text)` pairs.
    pub fn from_sources(sources: &[(&str, &str)]) -> Result<TypeSet, GenError> {
        let mut structs = Vec::new();
        for (name, text) in sources {
            structs.extend(parse::parse_str(name, text)?);
        }
        let mut index = BTreeMap::new();
        for (i, s) in structs.iter().enumerate() {
            if let Some(&prev) = index.get(&s.full_name()) {
                let prev: &Struct = &structs[prev];
                return Err(GenError::Parse {
                    span: s.span.clone(),
                    message: format!(
                        "type `{}` is already defined at {}",
                        s.full_name(),
                        prev.span
                    ),
                });
            }
            index.insert(s.full_name(), i);
        }
        let set = TypeSet { structs, index };
        set.check_references()?;
        set.check_value_cycles()?;
        Ok(set)
    }

    /// The structs in file order.
    pub fn structs(&self) -> &[Struct] {
        &self.structs
    }

    /// The struct with this fully qualified name.
    pub fn get(&self, full_name: &str) -> Option<&Struct> {
        self.index.get(full_name).map(|&i| &self.structs[i])
    }

    fn check_references(&self) -> Result<(), GenError> {
        for s in &self.structs {
            for m in &s.members {
                if let TypeRef::Struct(t) = &m.ty {
                    if self.get(t).is_none() {
                        return Err(GenError::Parse {
                            span: m.span.clone(),
                            message: format!(
                                "member `{}` of `{}` has unknown type `{t}` (pass the file that \
                                 defines it too)",
                                m.name,
                                s.full_name()
                            ),
                        });
                    }
                }
            }
        }
        Ok(())
    }

    /// A struct that holds itself by value (not behind a variable-length array) has no finite
    /// size in any language.
    fn check_value_cycles(&self) -> Result<(), GenError> {
        fn visit(
            set: &TypeSet,
            name: &str,
            path: &mut Vec<String>,
            done: &mut HashSet<String>,
        ) -> Result<(), GenError> {
            if done.contains(name) {
                return Ok(());
            }
            if let Some(pos) = path.iter().position(|p| p == name) {
                let s = set.get(name).expect("checked references");
                let mut cycle = path[pos..].to_vec();
                cycle.push(name.to_string());
                return Err(GenError::Parse {
                    span: s.span.clone(),
                    message: format!(
                        "`{name}` contains itself by value ({}); use a variable-length array",
                        cycle.join(" -> ")
                    ),
                });
            }
            path.push(name.to_string());
            let s = set.get(name).expect("checked references");
            for m in &s.members {
                let by_value = m.dims.iter().all(|d| matches!(d, Dim::Fixed { .. }));
                if let (TypeRef::Struct(t), true) = (&m.ty, by_value) {
                    visit(set, t, path, done)?;
                }
            }
            path.pop();
            done.insert(name.to_string());
            Ok(())
        }
        let mut done = HashSet::new();
        for s in &self.structs {
            visit(self, &s.full_name(), &mut Vec::new(), &mut done)?;
        }
        Ok(())
    }

    /// The struct's own hash before its members' types are folded in.
    pub fn base_hash(&self, s: &Struct) -> u64 {
        use lcm_codec::{hash_string, hash_update};
        let mut v: i64 = 0x12345678;
        for m in &s.members {
            v = hash_string(v, &m.name);
            if let TypeRef::Primitive(p) = m.ty {
                v = hash_string(v, p.lcm_name());
            }
            v = hash_update(v, m.dims.len() as u8);
            for d in &m.dims {
                match d {
                    Dim::Fixed { text, .. } => {
                        v = hash_update(v, 0);
                        v = hash_string(v, text);
                    }
                    Dim::Variable { member, .. } => {
                        v = hash_update(v, 1);
                        v = hash_string(v, member);
                    }
                }
            }
        }
        v as u64
    }

    /// The fingerprint written at the start of an encoded message of type `full_name`.
    pub fn fingerprint(&self, full_name: &str) -> Option<u64> {
        self.get(full_name)?;
        Some(self.hash_recursive(full_name, &mut Vec::new()))
    }

    fn hash_recursive(&self, name: &str, parents: &mut Vec<String>) -> u64 {
        if parents.iter().any(|p| p == name) {
            return 0;
        }
        let s = self.get(name).expect("checked references");
        let mut h = self.base_hash(s);
        parents.push(name.to_string());
        for m in &s.members {
            if let TypeRef::Struct(t) = &m.ty {
                h = h.wrapping_add(self.hash_recursive(t, parents));
            }
        }
        parents.pop();
        lcm_codec::rotate_hash(h)
    }

    /// Smallest encoded size of a value of `ty` (strings empty, variable arrays empty).
    pub fn min_size(&self, ty: &TypeRef) -> usize {
        match ty {
            TypeRef::Primitive(p) => p.min_size(),
            TypeRef::Struct(name) => {
                let s = self.get(name).expect("checked references");
                s.members
                    .iter()
                    .map(|m| self.min_member_size(m))
                    .fold(0usize, usize::saturating_add)
            }
        }
    }

    fn min_member_size(&self, m: &ast::Member) -> usize {
        let mut count = 1usize;
        for d in &m.dims {
            match d {
                Dim::Fixed { size, .. } => count = count.saturating_mul(*size),
                Dim::Variable { .. } => return 0,
            }
        }
        count.saturating_mul(self.min_size(&m.ty))
    }

    /// The Rust sources for every package, plus `mod.rs` that declares the module tree.
    pub fn generate_rust(&self, options: &Options) -> Vec<GeneratedFile> {
        rust::generate(self, options)
    }

    /// Writes [`TypeSet::generate_rust`] into `dir` (created if missing); returns the paths.
    pub fn write_rust(&self, dir: &Path, options: &Options) -> Result<Vec<PathBuf>, GenError> {
        let io = |path: &Path| {
            let path = path.to_path_buf();
            move |source| GenError::Io { path, source }
        };
        std::fs::create_dir_all(dir).map_err(io(dir))?;
        let mut written = Vec::new();
        for f in self.generate_rust(options) {
            let path = dir.join(&f.name);
            // Leave unchanged files alone so that cargo does not rebuild dependents.
            if std::fs::read_to_string(&path).ok().as_deref() != Some(f.contents.as_str()) {
                std::fs::write(&path, &f.contents).map_err(io(&path))?;
            }
            written.push(path);
        }
        Ok(written)
    }
}

/// What to generate besides the types and their codec.
#[derive(Debug, Clone, Default)]
pub struct Options {
    /// Also implement `lcm_codec::json::ToJson` for every type (needs lcm-codec's `json`
    /// feature).
    pub json: bool,
}

/// Helpers for build scripts.
pub mod build {
    use super::*;

    /// Generates Rust for every `*.lcm` file in `lcm_dir` into `out_dir`, and tells cargo to
    /// rerun when any of them changes. Include the result with
    /// `include!(concat!(env!("OUT_DIR"), "/mod.rs"))`.
    pub fn generate_dir(
        lcm_dir: impl AsRef<Path>,
        out_dir: &Path,
        options: &Options,
    ) -> Result<TypeSet, GenError> {
        let lcm_dir = lcm_dir.as_ref();
        let entries = std::fs::read_dir(lcm_dir).map_err(|source| GenError::Io {
            path: lcm_dir.to_path_buf(),
            source,
        })?;
        let mut files: Vec<PathBuf> = entries
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.extension().is_some_and(|e| e == "lcm"))
            .collect();
        files.sort();
        println!("cargo:rerun-if-changed={}", lcm_dir.display());
        for f in &files {
            println!("cargo:rerun-if-changed={}", f.display());
        }
        let set = TypeSet::from_files(&files)?;
        set.write_rust(out_dir, options)?;
        Ok(set)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn fp(src: &str, name: &str) -> u64 {
        TypeSet::from_sources(&[("t.lcm", src)])
            .unwrap()
            .fingerprint(name)
            .unwrap()
    }

    #[test]
    fn fingerprints_match_the_lcm_reference_vectors() {
        let example = "package exlcm;\nstruct example_t {\n int64_t timestamp;\n \
                       double position[3];\n double orientation[4];\n int32_t num_ranges;\n \
                       int16_t ranges[num_ranges];\n string name;\n boolean enabled;\n}\n";
        assert_eq!(fp(example, "exlcm.example_t"), 0x37553c5361f75516);
        assert_eq!(fp("struct empty_t {}", "empty_t"), 0x2468acf0);
        assert_eq!(
            fp("struct vec3_t { double x, y, z; }", "vec3_t"),
            0xae7e5fba5eeca11e
        );
    }

    #[test]
    fn self_reference_through_a_vector_is_allowed_by_value_is_not() {
        let ok = "package p; struct node_t { int32_t n; node_t kids[n]; }";
        assert!(TypeSet::from_sources(&[("t.lcm", ok)]).is_ok());
        let bad = "package p; struct a_t { b_t b; } struct b_t { a_t a[2]; }";
        let e = TypeSet::from_sources(&[("t.lcm", bad)]).unwrap_err();
        assert!(e.to_string().contains("contains itself by value"), "{e}");
    }

    #[test]
    fn unknown_and_duplicate_types_are_errors() {
        let e =
            TypeSet::from_sources(&[("t.lcm", "package p; struct a_t { q.x_t y; }")]).unwrap_err();
        assert!(e.to_string().contains("unknown type `q.x_t`"), "{e}");
        let e = TypeSet::from_sources(&[
            ("a.lcm", "package p; struct a_t { int8_t x; }"),
            ("b.lcm", "package p;\nstruct a_t { int8_t y; }"),
        ])
        .unwrap_err();
        assert!(
            e.to_string()
                .starts_with("b.lcm:2:1: type `p.a_t` is already defined at a.lcm:1:12"),
            "{e}"
        );
    }
}
