//! Finds the LCM C library, generates FFI bindings for `lcm/lcm.h` (which includes
//! `lcm/eventlog.h`) into `OUT_DIR`, and links `liblcm` dynamically with an rpath.
//!
//! The prefix is searched in this order:
//! 1. `LCM_PREFIX`: a prefix with `include/lcm/lcm.h` and `lib/liblcm.so` (or `lib64/`);
//! 2. pkg-config `lcm` (a system install, as on the robot's onboard PC);
//! 3. the workspace's `.venv` made by `scripts/setup.sh`:
//!    `../.venv/lib/python3.*/site-packages` (the lcm wheel installs a whole prefix there).
//!
//! Metadata for direct dependents' build scripts (`links = "lcm"`):
//! `DEP_LCM_PREFIX`, `DEP_LCM_INCLUDE`, `DEP_LCM_LIBDIR`, `DEP_LCM_VERSION`, `DEP_LCM_SOURCE`.

use std::env;
use std::fs;
use std::path::{Path, PathBuf};

struct Found {
    /// Installation prefix (has `bin/lcm-gen`, `share/java/lcm.jar` for full installs).
    prefix: PathBuf,
    /// Directory holding the `lcm/` header directory.
    include: PathBuf,
    /// Directory holding `liblcm.so`.
    libdir: PathBuf,
    /// How it was found, for messages.
    source: &'static str,
}

fn main() {
    println!("cargo::rerun-if-changed=build.rs");
    println!("cargo::rerun-if-env-changed=LCM_PREFIX");

    let found = match find_lcm() {
        Ok(found) => found,
        Err(msg) => {
            for line in msg.lines() {
                println!("cargo::error={line}");
            }
            return;
        }
    };

    let header = found.include.join("lcm/lcm.h");
    for h in [
        "lcm.h",
        "eventlog.h",
        "lcm_version.h",
        "lcm_export.h",
        "lcm_c_namespace.h",
    ] {
        let p = found.include.join("lcm").join(h);
        if p.exists() {
            println!("cargo::rerun-if-changed={}", p.display());
        }
    }
    let so = found.libdir.join("liblcm.so");
    if so.exists() {
        println!("cargo::rerun-if-changed={}", so.display());
    }

    let version = read_version(&found.include.join("lcm/lcm_version.h"));

    // --- bindings -----------------------------------------------------------------------------
    let bindings = bindgen::Builder::default()
        .header(header.display().to_string())
        .clang_arg(format!("-I{}", found.include.display()))
        .allowlist_function("lcm_.*")
        .allowlist_type("_?lcm_.*")
        .allowlist_var("LCM_.*")
        // Only what is allowlisted: `lcm_eventlog_t` holds a `FILE *`, for which libc's opaque
        // FILE is used instead of glibc's internal layout.
        .allowlist_recursively(false)
        .raw_line("pub use libc::FILE;")
        .derive_default(true)
        .generate_comments(false)
        .layout_tests(true)
        .parse_callbacks(Box::new(bindgen::CargoCallbacks::new()))
        .generate();
    let bindings = match bindings {
        Ok(b) => b,
        Err(e) => {
            println!(
                "cargo::error=bindgen failed on {} (found via {}): {e}. Is libclang installed (apt install libclang-dev)?",
                header.display(),
                found.source
            );
            return;
        }
    };
    let out = PathBuf::from(env::var_os("OUT_DIR").expect("OUT_DIR is set by cargo"));
    bindings
        .write_to_file(out.join("bindings.rs"))
        .expect("write bindings.rs into OUT_DIR");

    // --- linking ------------------------------------------------------------------------------
    println!("cargo::rustc-link-search=native={}", found.libdir.display());
    println!("cargo::rustc-link-lib=dylib=lcm");
    // The rpath applies to this package's own binaries, tests, examples and doctests. A
    // library's build script cannot add linker arguments to other packages' targets; dependent
    // packages with binaries or tests add the same argument from DEP_LCM_LIBDIR (see the crate
    // docs, section "Run-time linking").
    if found.libdir.to_string_lossy().contains(',') {
        println!(
            "cargo::warning=LCM lib dir {} contains a comma; no rpath emitted (set LD_LIBRARY_PATH)",
            found.libdir.display()
        );
    } else {
        println!(
            "cargo::rustc-link-arg=-Wl,-rpath,{}",
            found.libdir.display()
        );
    }

    // --- metadata -----------------------------------------------------------------------------
    println!("cargo::metadata=prefix={}", found.prefix.display());
    println!("cargo::metadata=include={}", found.include.display());
    println!("cargo::metadata=libdir={}", found.libdir.display());
    println!("cargo::metadata=version={version}");
    println!("cargo::metadata=source={}", found.source);
    // The same values for the library itself (`lcm::build_info`).
    println!(
        "cargo::rustc-env=LCM_BUILD_PREFIX={}",
        found.prefix.display()
    );
    println!(
        "cargo::rustc-env=LCM_BUILD_INCLUDE={}",
        found.include.display()
    );
    println!(
        "cargo::rustc-env=LCM_BUILD_LIBDIR={}",
        found.libdir.display()
    );
    println!("cargo::rustc-env=LCM_BUILD_VERSION={version}");
    println!("cargo::rustc-env=LCM_BUILD_SOURCE={}", found.source);
}

fn find_lcm() -> Result<Found, String> {
    // 1. LCM_PREFIX: explicit, so a wrong value is an error rather than a silent fallback.
    if let Some(prefix) = env::var_os("LCM_PREFIX").filter(|p| !p.is_empty()) {
        let prefix = PathBuf::from(prefix);
        return from_prefix(&prefix, "LCM_PREFIX").ok_or_else(|| {
            format!(
                "LCM_PREFIX={} does not look like an LCM install prefix: expected {} and liblcm.so in {}/lib (or lib64).",
                prefix.display(),
                prefix.join("include/lcm/lcm.h").display(),
                prefix.display()
            )
        });
    }

    // 2. pkg-config (system install).
    if let Some(found) = from_pkg_config() {
        return Ok(found);
    }

    // 3. The workspace's .venv (scripts/setup.sh installs the lcm wheel there).
    let manifest = PathBuf::from(env::var_os("CARGO_MANIFEST_DIR").expect("set by cargo"));
    let venv = manifest.join("../.venv");
    // No rerun-if-changed on .venv itself (a directory of thousands of Python files): when
    // nothing is found the build fails and cargo reruns this script next time anyway; when it
    // is found, the header and library files are watched below.
    if let Some(found) = from_venv(&venv) {
        return Ok(found);
    }

    Err(format!(
        "could not find the LCM C library (lcm/lcm.h and liblcm.so).\n\
         Looked in: $LCM_PREFIX (unset); pkg-config `lcm` (not found); {}/lib/python3.*/site-packages (no include/lcm/lcm.h).\n\
         Fix: run `scripts/setup.sh` from the workspace root (installs the lcm wheel into .venv), \
         or set LCM_PREFIX to an install prefix containing include/lcm/lcm.h and lib/liblcm.so.",
        venv.display()
    ))
}

fn from_prefix(prefix: &Path, source: &'static str) -> Option<Found> {
    let include = prefix.join("include");
    if !include.join("lcm/lcm.h").is_file() {
        return None;
    }
    let mut candidates = vec![prefix.join("lib"), prefix.join("lib64")];
    // Multiarch layouts, e.g. lib/x86_64-linux-gnu.
    if let Ok(rd) = fs::read_dir(prefix.join("lib")) {
        let mut sub: Vec<PathBuf> = rd
            .flatten()
            .map(|e| e.path())
            .filter(|p| p.is_dir())
            .collect();
        sub.sort();
        candidates.extend(sub);
    }
    let libdir = candidates
        .into_iter()
        .find(|d| d.join("liblcm.so").exists())?;
    Some(Found {
        prefix: canonical(prefix),
        include: canonical(&include),
        libdir: canonical(&libdir),
        source,
    })
}

fn from_pkg_config() -> Option<Found> {
    let lib = pkg_config::Config::new()
        .cargo_metadata(false)
        .env_metadata(true)
        .probe("lcm")
        .ok()?;
    let include = lib
        .include_paths
        .iter()
        .find(|p| p.join("lcm/lcm.h").is_file())
        .cloned()
        .or_else(|| {
            // Default include dirs are often omitted by pkg-config.
            ["/usr/include", "/usr/local/include"]
                .iter()
                .map(PathBuf::from)
                .find(|p| p.join("lcm/lcm.h").is_file())
        })?;
    let libdir = lib
        .link_paths
        .iter()
        .find(|p| p.join("liblcm.so").exists())
        .cloned()
        .or_else(|| {
            pkg_config::get_variable("lcm", "libdir")
                .ok()
                .map(PathBuf::from)
                .filter(|p| p.join("liblcm.so").exists())
        })?;
    let prefix = pkg_config::get_variable("lcm", "prefix")
        .ok()
        .filter(|p| !p.is_empty())
        .map(PathBuf::from)
        .unwrap_or_else(|| include.parent().map(Path::to_path_buf).unwrap_or_default());
    Some(Found {
        prefix: canonical(&prefix),
        include: canonical(&include),
        libdir: canonical(&libdir),
        source: "pkg-config",
    })
}

fn from_venv(venv: &Path) -> Option<Found> {
    let rd = fs::read_dir(venv.join("lib")).ok()?;
    let mut sites: Vec<PathBuf> = rd
        .flatten()
        .filter(|e| e.file_name().to_string_lossy().starts_with("python3."))
        .map(|e| e.path().join("site-packages"))
        .filter(|p| p.join("include/lcm/lcm.h").is_file())
        .collect();
    sites.sort();
    let site = sites.pop()?;
    from_prefix(&site, ".venv")
}

fn canonical(p: &Path) -> PathBuf {
    fs::canonicalize(p).unwrap_or_else(|_| p.to_path_buf())
}

fn read_version(path: &Path) -> String {
    let text = fs::read_to_string(path).unwrap_or_default();
    let get = |name: &str| -> Option<String> {
        text.lines().find_map(|l| {
            let mut it = l.split_whitespace();
            (it.next() == Some("#define") && it.next() == Some(name))
                .then(|| it.next().map(str::to_owned))
                .flatten()
        })
    };
    match (
        get("LCM_VERSION_MAJOR"),
        get("LCM_VERSION_MINOR"),
        get("LCM_VERSION_PATCH"),
    ) {
        (Some(a), Some(b), Some(c)) => format!("{a}.{b}.{c}"),
        _ => "unknown".to_owned(),
    }
}
