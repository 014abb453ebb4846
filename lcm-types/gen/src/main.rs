//! `lcm-gen-rs`: generate Rust from LCM type files, or print their fingerprints.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{ArgGroup, Parser};

/// Generate Rust from LCM type files, or print their fingerprints.
#[derive(Debug, Parser)]
#[command(
    name = "lcm-gen-rs",
    override_usage = "lcm-gen-rs --rust-out DIR [--json] FILE.lcm...\n       lcm-gen-rs --fingerprints FILE.lcm...",
    group(ArgGroup::new("mode").required(true).args(["rust_out", "fingerprints"]))
)]
struct Args {
    /// Write one Rust module per LCM package into DIR, plus DIR/mod.rs (use with:
    /// include!("DIR/mod.rs"), depends on the lcm-codec crate)
    #[arg(long, value_name = "DIR")]
    rust_out: Option<PathBuf>,
    /// Also implement lcm_codec::json::ToJson (lcm-codec feature `json`)
    #[arg(long, requires = "rust_out")]
    json: bool,
    /// Print `package.type 0x<fingerprint>` for every type, in file order
    #[arg(long)]
    fingerprints: bool,
    /// The LCM type files
    #[arg(value_name = "FILE.lcm", required = true)]
    files: Vec<PathBuf>,
}

fn run(args: Args) -> Result<(), String> {
    let options = lcm_gen_rs::Options { json: args.json };
    let set = lcm_gen_rs::TypeSet::from_files(&args.files).map_err(|e| e.to_string())?;
    match &args.rust_out {
        None => {
            for s in set.structs() {
                let name = s.full_name();
                let fp = set.fingerprint(&name).expect("type is in the set");
                println!("{name} {fp:#018x}");
            }
        }
        Some(dir) => {
            for p in set.write_rust(dir, &options).map_err(|e| e.to_string())? {
                eprintln!("wrote {}", p.display());
            }
        }
    }
    Ok(())
}

fn main() -> ExitCode {
    match run(Args::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("lcm-gen-rs: {e}");
            ExitCode::FAILURE
        }
    }
}
