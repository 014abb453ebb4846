//! Generates the torture types (every feature of the LCM language) used by the tests.

fn main() {
    let out = std::path::PathBuf::from(std::env::var_os("OUT_DIR").expect("cargo sets OUT_DIR"));
    let options = lcm_gen_rs::Options { json: true };
    if let Err(e) = lcm_gen_rs::build::generate_dir("lcm", &out, &options) {
        eprintln!("error: {e}");
        std::process::exit(1);
    }
}
