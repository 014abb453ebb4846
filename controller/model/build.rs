//! The MuJoCo cross-check tests link libmujoco: give them an rpath to the link folder that
//! scripts/setup.sh makes (MUJOCO_DYNAMIC_LINK_DIR, set in .cargo/config.toml).

fn main() {
    println!("cargo:rerun-if-env-changed=MUJOCO_DYNAMIC_LINK_DIR");
    if let Ok(dir) = std::env::var("MUJOCO_DYNAMIC_LINK_DIR") {
        println!("cargo:rustc-link-arg-tests=-Wl,-rpath,{dir}");
        println!("cargo:rustc-link-arg-benches=-Wl,-rpath,{dir}");
    }
}
