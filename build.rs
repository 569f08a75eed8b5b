//! Build script: with the `mujoco` feature, checks that `scripts/setup-mujoco` has been
//! run (mujoco-rs's own build script runs first and fails on a missing library too, naming
//! the folder; this check catches a library removed after mujoco-rs was built) and adds
//! an rpath to the MuJoCo library directory (mujoco-rs links dynamically but
//! emits no rpath, so binaries, tests and benches would otherwise fail to load
//! `libmujoco.so.3.17.0`). In every build it records the git commit for each run's
//! summary (`DOIE_COMMIT`, see `commit()`).

use std::path::PathBuf;

fn main() {
    println!("cargo:rerun-if-changed=build.rs");
    println!("cargo:rerun-if-env-changed=MUJOCO_DYNAMIC_LINK_DIR");
    println!("cargo:rerun-if-env-changed=DOIE_REQUIRE_DM_CONTROL");
    println!("cargo::rustc-check-cfg=cfg(doie_dm_control)");
    commit();
    if std::env::var_os("CARGO_FEATURE_MUJOCO").is_none() {
        return;
    }
    let manifest = PathBuf::from(std::env::var("CARGO_MANIFEST_DIR").expect("set by cargo"));
    // The dm_control agreement test runs when `.venv` exists (else it is reported as
    // ignored) or when DOIE_REQUIRE_DM_CONTROL asks for it (CI: then a missing `.venv`
    // fails it instead of hiding it).
    let python = manifest.join(".venv").join("bin").join("python");
    // Watched only when it exists: cargo reruns a build script on every build for a
    // missing path. `scripts/setup-mujoco` creates `.venv` with the MuJoCo library,
    // whose change (watched below) reruns this script.
    if python.exists() {
        println!("cargo:rerun-if-changed={}", python.display());
    }
    if python.exists() || std::env::var_os("DOIE_REQUIRE_DM_CONTROL").is_some() {
        println!("cargo:rustc-cfg=doie_dm_control");
    }
    // `.cargo/config.toml` sets MUJOCO_DYNAMIC_LINK_DIR to this folder (absolute).
    let dir = std::env::var_os("MUJOCO_DYNAMIC_LINK_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| {
            manifest
                .join(".mujoco")
                .join("lib-from-scripts-setup-mujoco")
        });
    let lib = dir.join("libmujoco.so");
    println!("cargo:rerun-if-changed={}", lib.display());
    if !lib.exists() {
        panic!(
            "\n\nthe `mujoco` feature needs MuJoCo 3.17.0, but {} does not exist.\n\
             Run `scripts/setup-mujoco` (from {}) once, then build again.\n\n",
            lib.display(),
            manifest.display()
        );
    }
    println!("cargo:rustc-link-arg=-Wl,-rpath,{}", dir.display());
}

/// The commit the binary is built from (`DOIE_COMMIT`, "unknown" outside a git
/// checkout; "-dirty" when tracked files differ from it), recorded in each run's
/// summary so that evidence names the code that made it.
fn commit() {
    let git = |args: &[&str]| {
        std::process::Command::new("git")
            .args(args)
            .output()
            .ok()
            .filter(|o| o.status.success())
            .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
    };
    let Some(hash) = git(&["rev-parse", "--short=12", "HEAD"]) else {
        println!("cargo:rustc-env=DOIE_COMMIT=unknown");
        return;
    };
    // A commit or a checkout moves HEAD or its ref; an edit changes the sources.
    for f in ["src", "crates", "Cargo.toml", "Cargo.lock"] {
        println!("cargo:rerun-if-changed={f}");
    }
    if let Some(dir) = git(&["rev-parse", "--absolute-git-dir"]) {
        let dir = PathBuf::from(dir);
        // A new commit writes a loose ref under refs/heads even when refs are packed.
        for f in ["HEAD", "packed-refs", "refs/heads"] {
            if dir.join(f).exists() {
                println!("cargo:rerun-if-changed={}", dir.join(f).display());
            }
        }
        if let Some(r) = git(&["symbolic-ref", "-q", "HEAD"]) {
            if dir.join(&r).exists() {
                println!("cargo:rerun-if-changed={}", dir.join(r).display());
            }
        }
    }
    // Refreshed first, so a file touched but unchanged is not counted as an edit.
    let _ = git(&["update-index", "-q", "--refresh"]);
    let dirty = git(&["diff-index", "--name-only", "HEAD", "--"]).is_some_and(|s| !s.is_empty());
    let suffix = if dirty { "-dirty" } else { "" };
    println!("cargo:rustc-env=DOIE_COMMIT={hash}{suffix}");
}
