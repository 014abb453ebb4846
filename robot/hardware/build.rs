//! Gives the `locoman-robot` binary and this package's tests an rpath to liblcm (see the
//! `lcm` crate docs), so that the process runs without LD_LIBRARY_PATH.

fn main() {
    if let Ok(dir) = std::env::var("DEP_LCM_LIBDIR") {
        println!("cargo::rustc-link-arg=-Wl,-rpath,{dir}");
    }
}
