//! `lcm-gen-rs`: generate Rust from LCM type files, or print their fingerprints.

use std::path::PathBuf;
use std::process::ExitCode;

const USAGE: &str = "\
usage: lcm-gen-rs --rust-out DIR FILE.lcm...
       lcm-gen-rs --fingerprints FILE.lcm...

  --rust-out DIR    write one Rust module per LCM package into DIR, plus DIR/mod.rs
                    (use with: include!(\"DIR/mod.rs\"), depends on the lcm-codec crate)
  --json            also implement lcm_codec::json::ToJson (lcm-codec feature `json`)
  --fingerprints    print `package.type 0x<fingerprint>` for every type, in file order
  -h, --help        show this help
";

enum Mode {
    RustOut(PathBuf),
    Fingerprints,
}

fn run() -> Result<(), String> {
    let mut args = std::env::args().skip(1);
    let mut mode = None;
    let mut files = Vec::new();
    let mut options = lcm_gen_rs::Options::default();
    while let Some(a) = args.next() {
        match a.as_str() {
            "-h" | "--help" => {
                print!("{USAGE}");
                return Ok(());
            }
            "--rust-out" => {
                let dir = args.next().ok_or("--rust-out needs a directory")?;
                mode = Some(Mode::RustOut(dir.into()));
            }
            "--fingerprints" => mode = Some(Mode::Fingerprints),
            "--json" => options.json = true,
            s if s.starts_with('-') => return Err(format!("unknown option `{s}`\n\n{USAGE}")),
            _ => files.push(PathBuf::from(a)),
        }
    }
    let mode = mode.ok_or(format!(
        "choose --rust-out DIR or --fingerprints\n\n{USAGE}"
    ))?;
    if files.is_empty() {
        return Err(format!("no .lcm files given\n\n{USAGE}"));
    }
    let set = lcm_gen_rs::TypeSet::from_files(&files).map_err(|e| e.to_string())?;
    match mode {
        Mode::Fingerprints => {
            for s in set.structs() {
                let name = s.full_name();
                let fp = set.fingerprint(&name).expect("type is in the set");
                println!("{name} {fp:#018x}");
            }
        }
        Mode::RustOut(dir) => {
            for p in set.write_rust(&dir, &options).map_err(|e| e.to_string())? {
                eprintln!("wrote {}", p.display());
            }
        }
    }
    Ok(())
}

fn main() -> ExitCode {
    match run() {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("lcm-gen-rs: {e}");
            ExitCode::FAILURE
        }
    }
}
