//! How the checks see the machine: files under a root directory (`/proc`, `/sys`, `/dev`,
//! `/etc`), the programs they run (`ip`, `ping`) and the process's resource limits.
//!
//! Every check reads through [`System`] only, so the same check runs against this machine
//! ([`RealSystem`]) and against a made-up one ([`FakeSystem`]: a directory standing for `/`,
//! canned program outputs and limits), which is how each failure and its fix are tested
//! without changing the host.

use std::collections::{HashMap, HashSet};
use std::ffi::CString;
use std::fmt;
use std::io;
use std::os::unix::ffi::OsStrExt as _;
use std::path::{Component, Path, PathBuf};
use std::process::{Command, Stdio};

/// What a program printed and whether it exited with status 0.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct CommandOutput {
    /// Exit status 0.
    pub success: bool,
    /// Standard output, lossily decoded.
    pub stdout: String,
    /// Standard error, lossily decoded.
    pub stderr: String,
}

impl CommandOutput {
    /// A run that exited 0 and printed `stdout`.
    pub fn ok(stdout: &str) -> Self {
        CommandOutput {
            success: true,
            stdout: stdout.to_owned(),
            stderr: String::new(),
        }
    }

    /// A run that exited non-zero and printed `stderr`.
    pub fn failed(stderr: &str) -> Self {
        CommandOutput {
            success: false,
            stdout: String::new(),
            stderr: stderr.to_owned(),
        }
    }
}

/// The resource limits the real-time checks read.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Resource {
    /// `RLIMIT_RTPRIO`: the highest `SCHED_FIFO` priority an unprivileged process may ask for.
    RtPriority,
    /// `RLIMIT_MEMLOCK`: how many bytes `mlockall` may lock.
    MemLock,
}

/// A soft resource limit.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Limit {
    /// `RLIM_INFINITY`.
    Unlimited,
    /// A finite limit (a priority, or bytes).
    Value(u64),
}

impl fmt::Display for Limit {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Limit::Unlimited => f.write_str("unlimited"),
            Limit::Value(v) => write!(f, "{v}"),
        }
    }
}

/// The machine as the checks see it. Paths are absolute paths of the machine (`/proc/loadavg`);
/// an implementation may map them under another root.
pub trait System {
    /// The whole text of a file.
    fn read_to_string(&self, path: &Path) -> io::Result<String>;
    /// The metadata of a file, following symbolic links.
    fn metadata(&self, path: &Path) -> io::Result<std::fs::Metadata>;
    /// The target of a symbolic link, as stored in the link.
    fn read_link(&self, path: &Path) -> io::Result<PathBuf>;
    /// Whether this process may open `path` for reading and writing (`access(2)`).
    fn can_read_write(&self, path: &Path) -> bool;
    /// Runs `program` with `args` and waits for it. An error of kind
    /// [`io::ErrorKind::NotFound`] means the program is not installed.
    fn run(&self, program: &str, args: &[&str]) -> io::Result<CommandOutput>;
    /// This process's soft limit of `resource`.
    fn rlimit(&self, resource: Resource) -> io::Result<Limit>;
}

/// Joins an absolute machine path under `root`, dropping `..` so that nothing escapes it.
fn under_root(root: &Path, path: &Path) -> PathBuf {
    let mut out = root.to_path_buf();
    for part in path.components() {
        if let Component::Normal(p) = part {
            out.push(p);
        }
    }
    out
}

/// This machine. `root` is `/` except where a test or a chroot-like layout puts the files
/// elsewhere; programs and limits are always this process's.
#[derive(Debug, Clone)]
pub struct RealSystem {
    root: PathBuf,
}

impl RealSystem {
    /// The machine as it is.
    pub fn new() -> Self {
        RealSystem { root: "/".into() }
    }

    fn path(&self, path: &Path) -> PathBuf {
        under_root(&self.root, path)
    }
}

impl Default for RealSystem {
    fn default() -> Self {
        Self::new()
    }
}

impl System for RealSystem {
    fn read_to_string(&self, path: &Path) -> io::Result<String> {
        std::fs::read_to_string(self.path(path))
    }

    fn metadata(&self, path: &Path) -> io::Result<std::fs::Metadata> {
        std::fs::metadata(self.path(path))
    }

    fn read_link(&self, path: &Path) -> io::Result<PathBuf> {
        std::fs::read_link(self.path(path))
    }

    fn can_read_write(&self, path: &Path) -> bool {
        let Ok(c_path) = CString::new(self.path(path).as_os_str().as_bytes()) else {
            return false;
        };
        // SAFETY: `c_path` is a valid NUL-terminated string that outlives the call.
        unsafe { libc::access(c_path.as_ptr(), libc::R_OK | libc::W_OK) == 0 }
    }

    fn run(&self, program: &str, args: &[&str]) -> io::Result<CommandOutput> {
        // The C locale keeps `ip` and `ping` output in the English the parsers expect.
        let out = Command::new(program)
            .args(args)
            .env("LC_ALL", "C")
            .stdin(Stdio::null())
            .output()?;
        Ok(CommandOutput {
            success: out.status.success(),
            stdout: String::from_utf8_lossy(&out.stdout).into_owned(),
            stderr: String::from_utf8_lossy(&out.stderr).into_owned(),
        })
    }

    fn rlimit(&self, resource: Resource) -> io::Result<Limit> {
        let which = match resource {
            Resource::RtPriority => libc::RLIMIT_RTPRIO,
            Resource::MemLock => libc::RLIMIT_MEMLOCK,
        };
        let mut lim = libc::rlimit {
            rlim_cur: 0,
            rlim_max: 0,
        };
        // SAFETY: `lim` is a valid, writable rlimit for the duration of the call.
        if unsafe { libc::getrlimit(which, &mut lim) } != 0 {
            return Err(io::Error::last_os_error());
        }
        Ok(if lim.rlim_cur == libc::RLIM_INFINITY {
            Limit::Unlimited
        } else {
            Limit::Value(lim.rlim_cur)
        })
    }
}

/// A made-up machine: files under a directory that stands for `/`, canned outputs of the
/// programs, and given limits. A program without a canned output is not installed; a limit
/// not given reads as 0.
#[derive(Debug, Clone)]
pub struct FakeSystem {
    root: PathBuf,
    commands: HashMap<String, CommandOutput>,
    limits: HashMap<Resource, Limit>,
    denied: HashSet<PathBuf>,
}

impl FakeSystem {
    /// A machine whose `/` is the (existing) directory `root`.
    pub fn new(root: &Path) -> Self {
        FakeSystem {
            root: root.to_path_buf(),
            commands: HashMap::new(),
            limits: HashMap::new(),
            denied: HashSet::new(),
        }
    }

    /// Writes the file `path` (absolute, as on the machine), creating its directories.
    pub fn file(&mut self, path: &str, text: &str) -> &mut Self {
        let full = under_root(&self.root, Path::new(path));
        if let Some(dir) = full.parent() {
            std::fs::create_dir_all(dir).expect("fake system: cannot create a directory");
        }
        std::fs::write(&full, text).expect("fake system: cannot write a file");
        self
    }

    /// Makes `path` a symbolic link to `target` (stored as given: relative targets resolve
    /// from the link's directory).
    pub fn symlink(&mut self, path: &str, target: &str) -> &mut Self {
        let full = under_root(&self.root, Path::new(path));
        if let Some(dir) = full.parent() {
            std::fs::create_dir_all(dir).expect("fake system: cannot create a directory");
        }
        std::os::unix::fs::symlink(target, &full).expect("fake system: cannot make a link");
        self
    }

    /// Makes `path` exist but not be readable and writable by this process.
    pub fn deny(&mut self, path: &str) -> &mut Self {
        self.denied.insert(PathBuf::from(path));
        self
    }

    /// What running `command_line` (program and arguments joined by single spaces) prints.
    pub fn command(&mut self, command_line: &str, output: CommandOutput) -> &mut Self {
        self.commands.insert(command_line.to_owned(), output);
        self
    }

    /// Sets a soft resource limit.
    pub fn limit(&mut self, resource: Resource, limit: Limit) -> &mut Self {
        self.limits.insert(resource, limit);
        self
    }

    fn path(&self, path: &Path) -> PathBuf {
        under_root(&self.root, path)
    }
}

impl System for FakeSystem {
    fn read_to_string(&self, path: &Path) -> io::Result<String> {
        std::fs::read_to_string(self.path(path))
    }

    fn metadata(&self, path: &Path) -> io::Result<std::fs::Metadata> {
        std::fs::metadata(self.path(path))
    }

    fn read_link(&self, path: &Path) -> io::Result<PathBuf> {
        std::fs::read_link(self.path(path))
    }

    fn can_read_write(&self, path: &Path) -> bool {
        self.path(path).exists() && !self.denied.contains(path)
    }

    fn run(&self, program: &str, args: &[&str]) -> io::Result<CommandOutput> {
        let line = std::iter::once(program)
            .chain(args.iter().copied())
            .collect::<Vec<_>>()
            .join(" ");
        self.commands.get(&line).cloned().ok_or_else(|| {
            io::Error::new(io::ErrorKind::NotFound, format!("{program}: not installed"))
        })
    }

    fn rlimit(&self, resource: Resource) -> io::Result<Limit> {
        Ok(self
            .limits
            .get(&resource)
            .copied()
            .unwrap_or(Limit::Value(0)))
    }
}
