//! Gives locoman-teleop and the tests an rpath to liblcm (see the `lcm` crate docs); without the
//! `cli` feature nothing here links liblcm.

fn main() {
    if let Ok(dir) = std::env::var("DEP_LCM_LIBDIR") {
        println!("cargo::rustc-link-arg=-Wl,-rpath,{dir}");
    }
}
