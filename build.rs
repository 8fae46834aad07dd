//! Links Debian's libmujoco (2.2.2) and compiles the small C shim that turns MuJoCo's
//! fatal errors into error returns (src/mujoco/shim.c).
use std::path::Path;

fn main() {
    println!("cargo:rerun-if-changed=src/mujoco/shim.c");
    println!("cargo:rerun-if-changed=build.rs");
    let header = Path::new("/usr/include/mujoco/mujoco.h");
    let lib_candidates = [
        "/usr/lib/x86_64-linux-gnu/libmujoco.so",
        "/usr/lib/aarch64-linux-gnu/libmujoco.so",
        "/usr/lib/libmujoco.so",
        "/usr/local/lib/libmujoco.so",
    ];
    let found_lib = lib_candidates.iter().any(|p| Path::new(p).exists());
    if !header.exists() || !found_lib {
        panic!(
            "\n\nMuJoCo 2.2.2 development files were not found (need {} and libmujoco.so).\n\
             Install them with:\n\n    sudo apt-get install libmujoco-dev\n\n",
            header.display()
        );
    }
    cc::Build::new()
        .file("src/mujoco/shim.c")
        .include("/usr/include")
        .flag_if_supported("-Wno-unused-parameter")
        .compile("curriculum_mujoco_shim");
    println!("cargo:rustc-link-lib=dylib=mujoco");
}
