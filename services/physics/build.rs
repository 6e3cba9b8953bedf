//! With the `mujoco` feature, writes MuJoCo's folder (MUJOCO_DYNAMIC_LINK_DIR, which
//! .cargo/config.toml sets to .mujoco/lib) into the run path of this package's binaries and
//! tests: they then start without LD_LIBRARY_PATH. The launch crate uses this same file.
fn main() {
    println!("cargo::rerun-if-env-changed=MUJOCO_DYNAMIC_LINK_DIR");
    if std::env::var_os("CARGO_FEATURE_MUJOCO").is_none() {
        return;
    }
    if let Ok(dir) = std::env::var("MUJOCO_DYNAMIC_LINK_DIR") {
        println!("cargo::rustc-link-arg=-Wl,-rpath,{dir}");
    }
}
