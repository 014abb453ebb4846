//! Gives this package's tests and examples an rpath to liblcm (see the `lcm` crate docs).

fn main() {
    if let Ok(dir) = std::env::var("DEP_LCM_LIBDIR") {
        println!("cargo::rustc-link-arg=-Wl,-rpath,{dir}");
    }
}
