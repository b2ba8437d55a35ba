//! Tells the shader macro where the WGSL lives. The files are edited in the workspace's
//! `shaders/` folder; `crates/xgs-raster/shaders` is a symbolic link to it, so `cargo package`
//! carries them inside the crate. A checkout without symbolic links (Git on Windows with
//! `core.symlinks=false` leaves a small text file) falls back to the workspace folder.
use std::path::Path;

fn main() {
    let manifest = std::env::var("CARGO_MANIFEST_DIR").expect("cargo sets CARGO_MANIFEST_DIR");
    let manifest = Path::new(&manifest);
    let inside = manifest.join("shaders");
    let dir = if inside.is_dir() {
        inside
    } else {
        manifest.join("../../shaders")
    };
    if !dir.join("project.wgsl").is_file() {
        panic!(
            "xgs-raster: no WGSL shaders at {} (expected shaders/project.wgsl)",
            dir.display()
        );
    }
    println!("cargo:rustc-env=XGS_SHADER_DIR={}", dir.display());
    println!("cargo:rerun-if-changed=build.rs");
    println!("cargo:rerun-if-changed={}", dir.display());
}
