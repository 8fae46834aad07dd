//! MuJoCo 2.2.2 through our own FFI: the ONLY place in the crate with `unsafe`.
//!
//! - `ffi.rs`: bindgen output for Debian's 2.2.2 headers (generated, never edited).
//! - `shim.c` (compiled by build.rs): wrappers that catch MuJoCo's fatal errors
//!   (`mju_error`) with setjmp/longjmp inside C, so an error becomes an `Err` here and
//!   never waits for Enter, exits, or unwinds through Rust frames.
//! - `model.rs`: `Model` owns one `*mut mjModel`; `data.rs`: `Data` owns one `*mut mjData`
//!   and holds an `Arc<Model>`, so the model always outlives its data.
//! - `render.rs` + `gl_shim.c`: offscreen rendering (`Renderer` owns an OSMesa GL context,
//!   an `mjvScene` and an `mjrContext`); the guarded mjv/mjr calls live in `shim.c`.
//!
//! # Threads
//! `Model` is `Send + Sync`: after loading it is only read (every MuJoCo function that
//! steps takes `const mjModel*`); the few setters here take `&mut self`, so Rust's borrow
//! rules forbid mutation while another thread reads. `Data` is `Send` but not `Sync`: one
//! `Data` per env, moved to a worker thread as a whole. The fatal-error jump target is
//! thread-local in the shim, so envs may step concurrently on different threads.

mod data;
#[allow(clippy::all, unused)]
mod ffi;
mod model;
mod render;

pub use data::{Data, StepReport};
pub use model::{GeomShape, JointType, Model, ObjKind};
pub use render::{gl_available, Camera, RenderError, Renderer, RgbImage, MAX_SIDE};

use std::ffi::{c_char, c_int, CStr};
use std::sync::OnceLock;

/// Errors from MuJoCo or from our checks around it.
#[derive(Debug, Clone, thiserror::Error, PartialEq)]
pub enum MjError {
    #[error("MuJoCo library version {linked} does not match the headers the bindings came from ({headers}); install libmujoco-dev 2.2.2")]
    VersionMismatch { linked: i32, headers: i32 },
    #[error("model file {path} not found")]
    MissingFile { path: String },
    #[error("could not load model {source_name}: {message}")]
    Load {
        source_name: String,
        message: String,
    },
    #[error("no {kind} named `{name}` in the model")]
    UnknownName { kind: ObjKind, name: String },
    #[error("{kind} id {id} out of range (model has {count})")]
    BadId {
        kind: ObjKind,
        id: usize,
        count: usize,
    },
    #[error("control for actuator `{actuator}` is not finite ({value})")]
    BadControl { actuator: String, value: f64 },
    #[error("MuJoCo fatal error: {0}")]
    Fatal(String),
    #[error("simulation data is unusable after an earlier fatal error; reset it first")]
    Poisoned,
}

// The shim's functions (src/mujoco/shim.c). Declared by hand: they are ours, not MuJoCo's.
extern "C" {
    fn cur_install_handlers();
    fn cur_last_error() -> *const c_char;
    fn cur_last_warning() -> *const c_char;
    fn cur_step_n(m: *const ffi::mjModel, d: *mut ffi::mjData, n: c_int) -> c_int;
    fn cur_forward(m: *const ffi::mjModel, d: *mut ffi::mjData) -> c_int;
    fn cur_reset(m: *const ffi::mjModel, d: *mut ffi::mjData) -> c_int;
    fn cur_make_data(m: *const ffi::mjModel, out: *mut *mut ffi::mjData) -> c_int;
    fn cur_load_xml(
        filename: *const c_char,
        vfs: *const ffi::mjVFS,
        error: *mut c_char,
        error_sz: c_int,
        out: *mut *mut ffi::mjModel,
    ) -> c_int;
    fn cur_copy_model(m: *const ffi::mjModel, out: *mut *mut ffi::mjModel) -> c_int;
}

/// Install our error/warning handlers and check the linked library's version, once.
/// Every model load goes through here.
pub fn init() -> Result<(), MjError> {
    static INIT: OnceLock<Result<(), MjError>> = OnceLock::new();
    INIT.get_or_init(|| {
        // SAFETY: installs two function pointers in MuJoCo's globals; called once, before
        // any other MuJoCo call of ours (OnceLock), and the handlers live for the program.
        unsafe { cur_install_handlers() };
        // SAFETY: mj_version takes no arguments and reads a constant.
        let linked = unsafe { ffi::mj_version() };
        let headers = ffi::mjVERSION_HEADER as i32;
        if linked != headers {
            return Err(MjError::VersionMismatch { linked, headers });
        }
        Ok(())
    })
    .clone()
}

/// The version string of the linked library, e.g. "2.2.2".
pub fn version_string() -> String {
    // SAFETY: returns a pointer to a static NUL-terminated string inside the library.
    unsafe { CStr::from_ptr(ffi::mj_versionString()) }
        .to_string_lossy()
        .into_owned()
}

fn last_error() -> String {
    // SAFETY: the shim returns a pointer to its thread-local, NUL-terminated buffer.
    unsafe { CStr::from_ptr(cur_last_error()) }
        .to_string_lossy()
        .trim()
        .to_string()
}

/// The last warning MuJoCo raised through our handler on this thread.
pub fn last_warning() -> String {
    // SAFETY: as in `last_error`.
    unsafe { CStr::from_ptr(cur_last_warning()) }
        .to_string_lossy()
        .trim()
        .to_string()
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::Arc;

    const PENDULUM: &str = r#"
<mujoco>
  <worldbody>
    <body name="pole" pos="0 0 1">
      <joint name="hinge" type="hinge" axis="0 1 0"/>
      <geom name="bob" type="sphere" size="0.05" pos="0 0 -0.5" mass="1"/>
      <site name="tip" pos="0 0 -0.5" size="0.06"/>
    </body>
  </worldbody>
  <actuator><motor name="m" joint="hinge"/></actuator>
  <sensor><touch name="t" site="tip"/></sensor>
</mujoco>"#;

    #[test]
    fn version_matches_headers() {
        init().unwrap();
        assert!(
            version_string().starts_with("2.2.2"),
            "{}",
            version_string()
        );
    }

    #[test]
    fn loads_from_string_and_looks_up_names() {
        let m = Model::from_xml_str(PENDULUM).unwrap();
        assert_eq!((m.nq(), m.nv(), m.nu(), m.nsensor()), (1, 1, 1, 1));
        assert_eq!(m.id(ObjKind::Joint, "hinge").unwrap(), 0);
        assert_eq!(m.id(ObjKind::Geom, "bob").unwrap(), 0);
        assert_eq!(m.name(ObjKind::Actuator, 0).as_deref(), Some("m"));
        assert!(matches!(
            m.id(ObjKind::Body, "nope"),
            Err(MjError::UnknownName { .. })
        ));
    }

    #[test]
    fn steps_and_resets() {
        let m = Arc::new(Model::from_xml_str(PENDULUM).unwrap());
        let mut d = Data::new(m.clone()).unwrap();
        d.qpos_mut()[0] = 0.5;
        d.forward().unwrap();
        let r = d.step_n(100).unwrap();
        assert!(!r.unstable());
        assert!(d.time() > 0.19 && d.qpos()[0] != 0.5);
        d.reset().unwrap();
        assert_eq!((d.time(), d.qpos()[0]), (0.0, 0.0));
    }

    #[test]
    fn model_outlives_its_data_and_clones_on_write() {
        let m = Arc::new(Model::from_xml_str(PENDULUM).unwrap());
        let mut d1 = Data::new(m.clone()).unwrap();
        let d2 = Data::new(m.clone()).unwrap();
        drop(m);
        d1.model_mut()
            .set_geom_shape(0, GeomShape::Sphere { radius: 0.1 }, Some(1000.0))
            .unwrap();
        assert_eq!(
            d1.model().geom_shape(0),
            Some(GeomShape::Sphere { radius: 0.1 })
        );
        assert_eq!(
            d2.model().geom_shape(0),
            Some(GeomShape::Sphere { radius: 0.05 })
        );
        assert!(
            (d1.model().body_mass(1) - 1000.0 * GeomShape::Sphere { radius: 0.1 }.volume()).abs()
                < 1e-9
        );
    }

    #[test]
    fn bad_accelerations_surface_as_unstable() {
        let m = Arc::new(Model::from_xml_str(PENDULUM).unwrap());
        let mut d = Data::new(m).unwrap();
        // An absurd torque: MuJoCo detects bad qacc, warns and resets the state.
        d.set_ctrl(0, 1e300).unwrap();
        let mut unstable = false;
        for _ in 0..10 {
            unstable |= d.step().unwrap().unstable();
        }
        assert!(unstable, "MuJoCo's warning must be reported");
    }

    #[test]
    fn fatal_errors_become_errors_not_exits() {
        // A stack big enough to load but too small once the boxes touch the floor:
        // MuJoCo raises mju_error("Stack overflow") inside mj_step. It must come back as
        // an error (not an exit or a prompt), and the data must refuse to step until reset.
        let xml = r#"<mujoco><size nstack="300"/><worldbody><geom type="plane" size="1 1 0.1"/>
          <body pos="0 0 0.3"><freejoint/><geom type="box" size="0.1 0.1 0.1"/></body>
          <body pos="0.05 0 0.6"><freejoint/><geom type="box" size="0.1 0.1 0.1"/></body>
          </worldbody></mujoco>"#;
        let m = Arc::new(Model::from_xml_str(xml).unwrap());
        let mut d = Data::new(m).unwrap();
        let err = (0..1000)
            .find_map(|_| d.step().err())
            .expect("the stack overflows");
        assert_eq!(err, MjError::Fatal("Stack overflow".into()));
        assert_eq!(d.step().unwrap_err(), MjError::Poisoned);
        d.reset().unwrap();
        d.step().unwrap();
    }

    #[test]
    fn too_small_stack_at_load_is_a_load_error() {
        let xml = PENDULUM.replace("<worldbody>", "<size nstack=\"1\"/><worldbody>");
        let e = Model::from_xml_str(&xml).unwrap_err();
        assert!(e.to_string().contains("Stack overflow"), "{e}");
    }
}
