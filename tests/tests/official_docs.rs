//! Field documentation as lcm-spy users see it: the official `lcm-gen` attaches the comments
//! written since the previous declaration to the next one, so an end-of-line comment would
//! document the field on the next line. For every field of the shipped `.lcm` files, the doc in
//! the official Python (`lcm-gen -p`, read with Python's own `ast` module) and Java (`lcm-gen -j`)
//! output is the field's own doc, the same one our generator puts on the Rust field.
//!
//! Needs the project's `.venv` (scripts/setup.sh); fails, not skips, without it.

use std::collections::BTreeMap;
use std::path::Path;
use std::process::Command;

use lcm_gen_rs::TypeSet;
use locoman_tests::{repo_root, Env};

/// Type name → field name → doc, for every field that has one.
type Docs = BTreeMap<String, BTreeMap<String, String>>;

/// Whitespace-insensitive text, without the `LCM Type: ...` lines the generators add.
fn normalize(doc: &str) -> String {
    doc.lines()
        .map(str::trim)
        .filter(|l| !l.is_empty() && !l.starts_with("LCM Type:"))
        .collect::<Vec<_>>()
        .join(" ")
        .split_whitespace()
        .collect::<Vec<_>>()
        .join(" ")
}

fn shipped_files() -> Vec<std::path::PathBuf> {
    let dir = repo_root().join("lcm-types/lcm");
    let mut files: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "lcm"))
        .collect();
    files.sort();
    assert!(files.len() >= 8, "the LocoMan types in {}", dir.display());
    files
}

/// What our parser (the one behind the Rust types) attaches to each field.
fn ours() -> Docs {
    let set = TypeSet::from_files(&shipped_files()).unwrap();
    let mut docs = Docs::new();
    for s in set.structs() {
        let fields = docs.entry(s.full_name()).or_default();
        for m in &s.members {
            let doc = m
                .doc
                .as_deref()
                .unwrap_or_else(|| panic!("{}.{} has no doc", s.full_name(), m.name));
            fields.insert(m.name.clone(), normalize(doc));
        }
    }
    docs
}

/// For each generated module: the string literal right after `self.<field> = ...` in
/// `__init__`, which is where `lcm-gen -p` puts a field's doc.
const PYTHON_DOCS: &str = r#"
import ast, json, pathlib, sys
out = {}
for path in sorted(pathlib.Path(sys.argv[1]).rglob("*.py")):
    if path.name == "__init__.py":
        continue
    tree = ast.parse(path.read_text())
    for cls in [n for n in tree.body if isinstance(n, ast.ClassDef)]:
        package = path.parent.name
        fields = out.setdefault(package + "." + cls.name, {})
        init = next(f for f in cls.body if isinstance(f, ast.FunctionDef) and f.name == "__init__")
        body = init.body
        for stmt, after in zip(body, body[1:] + [None]):
            if isinstance(stmt, ast.Assign) and isinstance(stmt.targets[0], ast.Attribute):
                doc = ""
                if isinstance(after, ast.Expr) and isinstance(after.value, ast.Constant):
                    doc = after.value.value
                fields[stmt.targets[0].attr] = doc
print(json.dumps(out))
"#;

fn python_docs(env: &Env, dir: &Path) -> Docs {
    let status = Command::new(env.lcm_gen())
        .arg("-p")
        .arg("--ppath")
        .arg(dir)
        .args(shipped_files())
        .status()
        .expect("run lcm-gen -p");
    assert!(status.success(), "lcm-gen -p failed");
    let out = Command::new(&env.python)
        .args(["-c", PYTHON_DOCS])
        .arg(dir)
        .output()
        .expect("run the venv python");
    assert!(
        out.status.success(),
        "reading the generated Python failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let raw: BTreeMap<String, BTreeMap<String, String>> =
        serde_json::from_slice(&out.stdout).unwrap();
    raw.into_iter()
        .map(|(t, fields)| {
            let fields = fields
                .into_iter()
                .map(|(f, d)| (f, normalize(&d)))
                .filter(|(_, d)| !d.is_empty())
                .collect();
            (t, fields)
        })
        .collect()
}

/// The Javadoc right before each `public <type> <field>;` of the generated classes.
fn java_docs(env: &Env, dir: &Path) -> Docs {
    let status = Command::new(env.lcm_gen())
        .arg("-j")
        .arg("--jpath")
        .arg(dir)
        .args(shipped_files())
        .status()
        .expect("run lcm-gen -j");
    assert!(status.success(), "lcm-gen -j failed");
    let mut docs = Docs::new();
    for entry in std::fs::read_dir(dir.join("locoman")).unwrap() {
        let path = entry.unwrap().path();
        let class = path.file_stem().unwrap().to_string_lossy().into_owned();
        let text = std::fs::read_to_string(&path).unwrap();
        let fields = docs.entry(format!("locoman.{class}")).or_default();
        let mut pending: Option<String> = None;
        let mut in_doc: Option<Vec<String>> = None;
        for line in text.lines().map(str::trim) {
            if let Some(lines) = &mut in_doc {
                if line == "*/" {
                    pending = Some(lines.join("\n"));
                    in_doc = None;
                } else {
                    lines.push(line.trim_start_matches('*').to_owned());
                }
            } else if line == "/**" {
                in_doc = Some(Vec::new());
            } else if let Some(decl) = line.strip_prefix("public ") {
                // `public double q[];`, `public String source;` — not methods, constants or the
                // class itself.
                let is_field = decl.ends_with(';')
                    && !decl.contains('(')
                    && !decl.starts_with("static")
                    && !decl.starts_with("final");
                if is_field {
                    let name = decl
                        .trim_end_matches(';')
                        .trim_end_matches("[]")
                        .rsplit(' ')
                        .next()
                        .unwrap()
                        .to_owned();
                    if let Some(d) = pending.take() {
                        fields.insert(name, normalize(&d));
                    }
                }
                pending = None;
            } else if !line.is_empty() {
                pending = None;
            }
        }
    }
    docs
}

fn differences(what: &str, theirs: &Docs, ours: &Docs) -> Vec<String> {
    let mut out = Vec::new();
    for (ty, fields) in ours {
        for (field, doc) in fields {
            match theirs.get(ty).and_then(|f| f.get(field)) {
                Some(d) if d == doc => {}
                Some(d) => out.push(format!("{what} {ty}.{field}: {d:?}, expected {doc:?}")),
                None => out.push(format!("{what} {ty}.{field}: no doc, expected {doc:?}")),
            }
        }
    }
    for (ty, fields) in theirs {
        for field in fields.keys() {
            if !ours.get(ty).is_some_and(|f| f.contains_key(field)) {
                out.push(format!("{what} {ty}.{field}: a field we do not know"));
            }
        }
    }
    out
}

#[test]
fn the_official_python_and_java_document_every_field_with_its_own_doc() {
    let env = Env::get();
    let ours = ours();
    let fields: usize = ours.values().map(BTreeMap::len).sum();
    let dir = tempfile::tempdir().unwrap();
    let python = python_docs(&env, &dir.path().join("python"));
    let java = java_docs(&env, &dir.path().join("java"));
    let mut wrong = differences("python", &python, &ours);
    wrong.extend(differences("java", &java, &ours));
    assert!(
        wrong.is_empty(),
        "{} of {fields} field docs differ:\n  {}",
        wrong.len(),
        wrong.join("\n  ")
    );
    // The field the shifted docs were first noticed on.
    assert_eq!(python["locoman.estop_t"]["action"], "ACTION_* above");
    assert_eq!(
        java["locoman.estop_t"]["utime"],
        "microseconds, sender's clock"
    );
    println!("{fields} fields, each documented with its own doc in the official Python and Java");
}

#[test]
fn no_shipped_lcm_file_documents_a_field_at_the_end_of_its_line() {
    // An end-of-line comment would document the *next* field in every official generator.
    let mut found = Vec::new();
    for path in shipped_files() {
        let text = std::fs::read_to_string(&path).unwrap();
        for (i, line) in text.lines().enumerate() {
            if let Some((code, _)) = line.split_once("//").or_else(|| line.split_once("/*")) {
                if code.trim_end().ends_with(';') {
                    found.push(format!("{}:{}: {}", path.display(), i + 1, line.trim()));
                }
            }
        }
    }
    assert!(
        found.is_empty(),
        "end-of-line docs:\n  {}",
        found.join("\n  ")
    );
}
