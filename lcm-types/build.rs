//! Generates the LocoMan message types from lcm/*.lcm (the one source of truth).

fn main() {
    let out = std::path::PathBuf::from(std::env::var_os("OUT_DIR").expect("cargo sets OUT_DIR"));
    let options = lcm_gen_rs::Options {
        json: std::env::var_os("CARGO_FEATURE_JSON").is_some(),
    };
    if let Err(e) = lcm_gen_rs::build::generate_dir("lcm", &out, &options) {
        // Show the file:line:column message plainly instead of a panic backtrace.
        eprintln!("error: {e}");
        std::process::exit(1);
    }
}
