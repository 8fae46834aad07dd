//! Links Debian's libmujoco (2.2.2) and compiles the small C shims: src/mujoco/shim.c
//! turns MuJoCo's fatal errors into error returns; src/mujoco/gl_shim.c creates an
//! offscreen OpenGL context through OSMesa for `curriculum render`.
//!
//! OSMesa is optional at build time: when /usr/include/GL/osmesa.h is missing the GL shim
//! is compiled as a stub whose context creation fails with a message naming the package
//! (`libosmesa6-dev`), so training, evaluation and the tests that do not render still
//! build and run; only rendering fails, at run time, with exit code 2.
use std::path::Path;

fn main() {
    println!("cargo:rerun-if-changed=src/mujoco/shim.c");
    println!("cargo:rerun-if-changed=src/mujoco/gl_shim.c");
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

    let osmesa_header = Path::new("/usr/include/GL/osmesa.h");
    println!("cargo:rerun-if-changed={}", osmesa_header.display());
    // CURRICULUM_NO_OSMESA=1 builds the stub even where OSMesa is installed (to check the
    // run-time error of a machine without it).
    println!("cargo:rerun-if-env-changed=CURRICULUM_NO_OSMESA");
    let have_osmesa = osmesa_header.exists() && std::env::var_os("CURRICULUM_NO_OSMESA").is_none();
    let mut gl = cc::Build::new();
    gl.file("src/mujoco/gl_shim.c").include("/usr/include");
    if have_osmesa {
        gl.define("CUR_HAVE_OSMESA", None);
    } else {
        println!(
            "cargo:warning=building without OSMesa ({} missing or CURRICULUM_NO_OSMESA set): \
             `curriculum render` will fail at run time. Install it with: apt-get install -y libosmesa6-dev",
            osmesa_header.display()
        );
    }
    gl.compile("curriculum_gl_shim");
    // After both archives: MuJoCo's renderer resolves GL through the current context.
    println!("cargo:rustc-link-lib=dylib=mujoco");
    if have_osmesa {
        println!("cargo:rustc-link-lib=dylib=OSMesa");
    }
}
