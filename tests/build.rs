//! Generates the torture types (every feature of the LCM language) used by the tests, and
//! compiles the official lcm-gen C code for the codec benchmark (benches/codec.rs).

use std::path::{Path, PathBuf};
use std::process::Command;

fn main() {
    // Test and bench binaries find liblcm through an rpath (see the lcm crate docs).
    if let Ok(dir) = std::env::var("DEP_LCM_LIBDIR") {
        println!("cargo::rustc-link-arg=-Wl,-rpath,{dir}");
    }
    // And libmujoco, for the simulation scenarios (MUJOCO_DYNAMIC_LINK_DIR: .cargo/config.toml).
    println!("cargo:rerun-if-env-changed=MUJOCO_DYNAMIC_LINK_DIR");
    if let Ok(dir) = std::env::var("MUJOCO_DYNAMIC_LINK_DIR") {
        println!("cargo::rustc-link-arg=-Wl,-rpath,{dir}");
    }
    let out = PathBuf::from(std::env::var_os("OUT_DIR").expect("cargo sets OUT_DIR"));
    let options = lcm_gen_rs::Options { json: true };
    if let Err(e) = lcm_gen_rs::build::generate_dir("lcm", &out, &options) {
        eprintln!("error: {e}");
        std::process::exit(1);
    }
    if let Err(e) = build_c_bench(&out) {
        eprintln!("error: {e}");
        std::process::exit(1);
    }
}

/// The LocoMan types the benchmark compares with the official C code.
const C_BENCH_TYPES: [&str; 2] = ["robot_state_t", "joint_command_t"];

/// Runs the `.venv` wheel's `lcm-gen -c` on the benchmarked types into `OUT_DIR/lcmgen-c` and
/// compiles that with `bench-c/codec_bench.c` into a static library (only `lcm_coretypes.h` is
/// needed: `--c-no-pubsub`, no liblcm).
fn build_c_bench(out: &Path) -> Result<(), String> {
    let manifest = PathBuf::from(std::env::var_os("CARGO_MANIFEST_DIR").expect("set by cargo"));
    let root = manifest.parent().expect("tests/ is inside the workspace");
    let venv = root.join(".venv");
    println!("cargo:rerun-if-changed=build.rs");
    println!("cargo:rerun-if-changed=bench-c");
    // If .venv appears (or the wheel is reinstalled) later, look again.
    println!("cargo:rerun-if-changed={}", venv.join("lib").display());
    let prefix = lcm_prefix(&venv)?;
    let lcm_gen = prefix.join("bin/lcm-gen");
    let include = prefix.join("include");
    println!("cargo:rerun-if-changed={}", lcm_gen.display());
    println!(
        "cargo:rerun-if-changed={}",
        include.join("lcm/lcm_coretypes.h").display()
    );

    let gen_dir = out.join("lcmgen-c");
    let _ = std::fs::remove_dir_all(&gen_dir);
    std::fs::create_dir_all(&gen_dir).map_err(|e| format!("{}: {e}", gen_dir.display()))?;
    let lcm_files: Vec<PathBuf> = C_BENCH_TYPES
        .iter()
        .map(|t| root.join(format!("lcm-types/lcm/{t}.lcm")))
        .collect();
    for f in &lcm_files {
        println!("cargo:rerun-if-changed={}", f.display());
    }
    let status = Command::new(&lcm_gen)
        .arg("-c")
        .arg("--c-no-pubsub")
        .arg("--c-cpath")
        .arg(&gen_dir)
        .arg("--c-hpath")
        .arg(&gen_dir)
        .args(&lcm_files)
        .status()
        .map_err(|e| format!("could not run {}: {e}", lcm_gen.display()))?;
    if !status.success() {
        return Err(format!("{} -c failed ({status})", lcm_gen.display()));
    }

    let mut build = cc::Build::new();
    for t in C_BENCH_TYPES {
        build.file(gen_dir.join(format!("locoman_{t}.c")));
    }
    build
        .file(manifest.join("bench-c/codec_bench.c"))
        .include(&gen_dir)
        .include(&include)
        .opt_level(3)
        .flag("-O3")
        // cc turns frame pointers on with debug info; the Rust side (release, debug = 1) has
        // none, so neither side pays for them.
        .force_frame_pointer(false)
        .flag("-std=gnu11")
        // The generated code has unused parameters and `(void)` casts everywhere.
        .flag_if_supported("-Wno-unused-parameter")
        .try_compile("locoman_codec_bench_c")
        .map_err(|e| format!("compiling the C codec bench: {e}"))?;

    // What compiled it, for the benchmark's report.
    let compiler = build.get_compiler();
    let version = compiler
        .to_command()
        .arg("--version")
        .output()
        .ok()
        .and_then(|o| String::from_utf8(o.stdout).ok())
        .and_then(|s| s.lines().next().map(str::to_owned))
        .unwrap_or_else(|| compiler.path().display().to_string());
    let flags: Vec<String> = compiler
        .args()
        .iter()
        .map(|a| a.to_string_lossy().into_owned())
        .filter(|a| !a.starts_with("-I") && !a.starts_with('/'))
        .collect();
    println!(
        "cargo:rustc-env=LOCOMAN_BENCH_C_COMPILER={version} {}",
        flags.join(" ")
    );
    Ok(())
}

/// The LCM prefix the lcm wheel installs into `.venv`'s site-packages (`bin/lcm-gen`,
/// `include/lcm/lcm_coretypes.h`).
fn lcm_prefix(venv: &Path) -> Result<PathBuf, String> {
    let missing = || {
        format!(
            "the official lcm-gen is not in {}: run scripts/setup.sh from the workspace root \
             (it installs the lcm wheel into .venv); the codec benchmark compiles its C output",
            venv.join("lib/python3.*/site-packages/bin/lcm-gen")
                .display()
        )
    };
    let mut sites: Vec<PathBuf> = std::fs::read_dir(venv.join("lib"))
        .map_err(|_| missing())?
        .flatten()
        .filter(|e| e.file_name().to_string_lossy().starts_with("python3."))
        .map(|e| e.path().join("site-packages"))
        .filter(|p| {
            p.join("bin/lcm-gen").is_file() && p.join("include/lcm/lcm_coretypes.h").is_file()
        })
        .collect();
    sites.sort();
    sites.pop().ok_or_else(missing)
}
