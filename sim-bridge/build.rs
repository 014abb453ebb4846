//! Lets the sim-bridge's binaries and tests find libmujoco and liblcm at run time without
//! LD_LIBRARY_PATH: an rpath to the link folder that scripts/setup.sh makes (see
//! .cargo/config.toml) and to liblcm's directory.

fn main() {
    // liblcm, for the locoman-sim binary (see the lcm crate docs).
    if let Ok(dir) = std::env::var("DEP_LCM_LIBDIR") {
        println!("cargo::rustc-link-arg=-Wl,-rpath,{dir}");
    }
    println!("cargo:rerun-if-env-changed=MUJOCO_DYNAMIC_LINK_DIR");
    match std::env::var("MUJOCO_DYNAMIC_LINK_DIR") {
        Ok(dir) if std::path::Path::new(&dir).join("libmujoco.so").exists() => {
            println!("cargo:rustc-link-arg=-Wl,-rpath,{dir}");
        }
        Ok(dir) => {
            eprintln!(
                "error: {dir}/libmujoco.so not found: run scripts/setup.sh (it links the \
                 MuJoCo library of the mujoco==3.17.0 wheel there)"
            );
            std::process::exit(1);
        }
        Err(_) => {
            eprintln!(
                "error: MUJOCO_DYNAMIC_LINK_DIR is not set: build inside the repository (its \
                 .cargo/config.toml sets it) or point it at a folder with libmujoco.so"
            );
            std::process::exit(1);
        }
    }
}
