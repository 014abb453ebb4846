//! Lets this crate's test binaries (which link MuJoCo through the mujoco-rs dev-dependency)
//! find libmujoco at run time without LD_LIBRARY_PATH: an rpath to the link folder that
//! scripts/setup.sh makes (see .cargo/config.toml). The library itself does not use MuJoCo,
//! so a missing folder only warns here; the tests then fail to load libmujoco.

fn main() {
    println!("cargo:rerun-if-env-changed=MUJOCO_DYNAMIC_LINK_DIR");
    match std::env::var("MUJOCO_DYNAMIC_LINK_DIR") {
        Ok(dir) if std::path::Path::new(&dir).join("libmujoco.so").exists() => {
            println!("cargo:rustc-link-arg=-Wl,-rpath,{dir}");
        }
        Ok(dir) => println!(
            "cargo:warning={dir}/libmujoco.so not found: run scripts/setup.sh before the tests \
             (it links the MuJoCo library of the mujoco==3.17.0 wheel there)"
        ),
        Err(_) => println!(
            "cargo:warning=MUJOCO_DYNAMIC_LINK_DIR is not set: build inside the repository (its \
             .cargo/config.toml sets it) to run the MuJoCo tests"
        ),
    }
}
