//! With the `mujoco` feature, adds an rpath to the MuJoCo library (as the root crate's
//! build script does for its own binaries: its link arguments do not reach this
//! extension), so `import doie` finds `libmujoco.so` without LD_LIBRARY_PATH.

fn main() {
    println!("cargo:rerun-if-changed=build.rs");
    println!("cargo:rerun-if-env-changed=MUJOCO_DYNAMIC_LINK_DIR");
    if std::env::var_os("CARGO_FEATURE_MUJOCO").is_none() {
        return;
    }
    // `.cargo/config.toml` at the workspace root sets it (absolute).
    if let Some(dir) = std::env::var_os("MUJOCO_DYNAMIC_LINK_DIR") {
        let dir = std::path::PathBuf::from(dir);
        println!("cargo:rustc-link-arg=-Wl,-rpath,{}", dir.display());
    }
}
