//! The outcome of the checks: one [`Check`] each, printed as a table for the operator or as
//! JSON for scripts.

use std::fmt::Write as _;

use serde::Serialize;

/// How a check came out.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Status {
    /// The stack has what it needs.
    Ok,
    /// It works, with a limitation the operator should know about.
    Warn,
    /// Something the stack needs is missing; `fix` says how to add it.
    Fail,
    /// Not checked here (not asked for, or not applicable), `found` says why.
    Skipped,
}

impl Status {
    /// The table's mark.
    pub fn symbol(self) -> &'static str {
        match self {
            Status::Ok => "✓",
            Status::Warn => "!",
            Status::Fail => "✗",
            Status::Skipped => "-",
        }
    }
}

/// One check's outcome.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct Check {
    /// Stable name for scripts (`multicast-route`).
    pub id: &'static str,
    /// What is checked, in words.
    pub title: &'static str,
    /// How it came out.
    pub status: Status,
    /// What was found (and, when skipped, why).
    pub found: String,
    /// Commands that fix a failure or a warning, one a line, ready to paste into a shell.
    pub fix: Vec<String>,
}

impl Check {
    /// An outcome without fix lines.
    pub fn new(id: &'static str, title: &'static str, status: Status, found: String) -> Self {
        Check {
            id,
            title,
            status,
            found,
            fix: Vec::new(),
        }
    }

    /// Adds fix lines.
    pub fn with_fix<I, S>(mut self, lines: I) -> Self
    where
        I: IntoIterator<Item = S>,
        S: Into<String>,
    {
        self.fix.extend(lines.into_iter().map(Into::into));
        self
    }
}

/// The outcome of every check, in the order they ran.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct Report {
    /// Each check's outcome.
    pub checks: Vec<Check>,
}

impl Report {
    /// Whether no check failed (the exit status is 0 then).
    pub fn passed(&self) -> bool {
        self.count(Status::Fail) == 0
    }

    /// How many checks came out as `status`.
    pub fn count(&self, status: Status) -> usize {
        self.checks.iter().filter(|c| c.status == status).count()
    }

    /// The check named `id`.
    pub fn get(&self, id: &str) -> Option<&Check> {
        self.checks.iter().find(|c| c.id == id)
    }

    /// The table for a terminal: a line per check with its mark, title and id, what was found
    /// indented below it, then the fix lines.
    pub fn to_text(&self) -> String {
        let mut out = String::new();
        for c in &self.checks {
            let _ = writeln!(out, "{} {} [{}]", c.status.symbol(), c.title, c.id);
            for line in c.found.lines() {
                let _ = writeln!(out, "    {line}");
            }
            for line in &c.fix {
                let _ = writeln!(out, "    fix: {line}");
            }
        }
        let _ = writeln!(
            out,
            "\n{} failed, {} warning(s), {} ok, {} skipped",
            self.count(Status::Fail),
            self.count(Status::Warn),
            self.count(Status::Ok),
            self.count(Status::Skipped)
        );
        out
    }

    /// The report as pretty-printed JSON: `{"passed": bool, "checks": [{"id", "title",
    /// "status", "found", "fix": [...]}]}`.
    pub fn to_json(&self) -> String {
        #[derive(Serialize)]
        struct Json<'a> {
            passed: bool,
            checks: &'a [Check],
        }
        serde_json::to_string_pretty(&Json {
            passed: self.passed(),
            checks: &self.checks,
        })
        .expect("the report serializes")
    }
}
