//! `Data`: owns one `mjData` and keeps its `Model` alive.
use super::ffi;
use super::model::{Model, ObjKind};
use super::MjError;
use std::ptr::NonNull;
use std::sync::Arc;

const N_WARN: usize = ffi::mjtWarning__mjNWARNING as usize;

/// What MuJoCo reported during a step.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct StepReport {
    /// New warnings of any kind raised during the step(s).
    pub new_warnings: u32,
    /// New "bad qacc" warnings: MuJoCo reset the simulation because it went unstable.
    pub bad_qacc: u32,
}

impl StepReport {
    /// The simulation went unstable (MuJoCo warned about bad positions, velocities or
    /// accelerations and reset the state).
    pub fn unstable(&self) -> bool {
        self.new_warnings > 0
    }
}

/// Simulation state for one env.
pub struct Data {
    ptr: NonNull<ffi::mjData>,
    model: Arc<Model>,
    warn_seen: [i32; N_WARN],
    poisoned: bool,
}

// SAFETY: `Data` owns its mjData exclusively; moving it to another thread is fine. It is
// not `Sync`: all access that touches the C struct goes through `&self`/`&mut self` of one
// owner. The `Arc<Model>` is itself Send + Sync.
unsafe impl Send for Data {}

impl Drop for Data {
    fn drop(&mut self) {
        // SAFETY: `ptr` came from mj_makeData and is freed exactly once, here; the model it
        // was made for is still alive (we hold the Arc until after this).
        unsafe { ffi::mj_deleteData(self.ptr.as_ptr()) }
    }
}

impl Data {
    pub fn new(model: Arc<Model>) -> Result<Data, MjError> {
        let mut out: *mut ffi::mjData = std::ptr::null_mut();
        // SAFETY: the model pointer is valid; the shim catches fatal errors.
        let rc = unsafe { super::cur_make_data(model.as_ptr(), &mut out) };
        let ptr = match NonNull::new(out) {
            Some(p) if rc == 0 => p,
            _ => return Err(MjError::Fatal(super::last_error())),
        };
        let mut d = Data {
            ptr,
            model,
            warn_seen: [0; N_WARN],
            poisoned: false,
        };
        d.sync_warnings();
        Ok(d)
    }

    pub fn model(&self) -> &Model {
        &self.model
    }

    pub fn model_arc(&self) -> &Arc<Model> {
        &self.model
    }

    /// Mutable access to the model for per-episode changes (object shape, pose). If the
    /// model is shared with other `Data`, this `Data` gets its own copy first (clone on
    /// write), so other envs are never affected.
    pub fn model_mut(&mut self) -> &mut Model {
        Arc::make_mut(&mut self.model)
    }

    /// For the renderer (`mjv_updateScene` uses the data's stack as scratch space).
    pub(super) fn as_mut_ptr(&mut self) -> *mut ffi::mjData {
        self.ptr.as_ptr()
    }

    fn raw(&self) -> &ffi::mjData {
        // SAFETY: `ptr` is valid while `self` lives.
        unsafe { self.ptr.as_ref() }
    }

    fn sync_warnings(&mut self) {
        let w = &self.raw().warning;
        let mut seen = [0; N_WARN];
        for (s, w) in seen.iter_mut().zip(w.iter()) {
            *s = w.number;
        }
        self.warn_seen = seen;
    }

    fn take_report(&mut self) -> StepReport {
        let mut r = StepReport::default();
        let w = self.raw().warning;
        for (i, w) in w.iter().enumerate() {
            let new = (w.number - self.warn_seen[i]).max(0) as u32;
            r.new_warnings += new;
            if i == ffi::mjtWarning__mjWARN_BADQACC as usize {
                r.bad_qacc += new;
            }
        }
        self.sync_warnings();
        r
    }

    fn guard(&mut self, rc: i32) -> Result<(), MjError> {
        if rc != 0 {
            self.poisoned = true;
            return Err(MjError::Fatal(super::last_error()));
        }
        Ok(())
    }

    /// One physics step.
    pub fn step(&mut self) -> Result<StepReport, MjError> {
        self.step_n(1)
    }

    /// `n` physics steps; warnings raised during them are reported, not ignored.
    pub fn step_n(&mut self, n: usize) -> Result<StepReport, MjError> {
        if self.poisoned {
            return Err(MjError::Poisoned);
        }
        // SAFETY: model and data are valid and match (data was made from this model or an
        // identical copy); the shim catches fatal errors.
        let rc = unsafe { super::cur_step_n(self.model.as_ptr(), self.ptr.as_ptr(), n as i32) };
        self.guard(rc)?;
        Ok(self.take_report())
    }

    /// Recompute derived quantities (positions, contacts, sensors) without stepping.
    pub fn forward(&mut self) -> Result<StepReport, MjError> {
        if self.poisoned {
            return Err(MjError::Poisoned);
        }
        // SAFETY: as in `step_n`.
        let rc = unsafe { super::cur_forward(self.model.as_ptr(), self.ptr.as_ptr()) };
        self.guard(rc)?;
        Ok(self.take_report())
    }

    /// Reset to the model's reference state (clears a poisoned state too).
    pub fn reset(&mut self) -> Result<(), MjError> {
        // SAFETY: as in `step_n`.
        let rc = unsafe { super::cur_reset(self.model.as_ptr(), self.ptr.as_ptr()) };
        if rc != 0 {
            return Err(MjError::Fatal(super::last_error()));
        }
        self.poisoned = false;
        self.sync_warnings();
        Ok(())
    }

    /// Recompute the model's derived constants (masses, inverse weights) after changing
    /// an object's shape or mass with `model_mut`.
    pub fn set_const(&mut self) -> Result<(), MjError> {
        let dptr = self.ptr.as_ptr();
        let m = self.model_mut().as_mut_ptr();
        // SAFETY: exclusive access to both (model via make_mut, data via &mut self).
        unsafe { ffi::mj_setConst(m, dptr) };
        self.sync_warnings();
        Ok(())
    }

    fn arr(&self, p: *mut f64, len: usize) -> &[f64] {
        if len == 0 || p.is_null() {
            return &[];
        }
        // SAFETY: `p` is one of mjData's arrays with `len` elements for this model.
        unsafe { std::slice::from_raw_parts(p, len) }
    }

    fn arr_mut(&mut self, p: *mut f64, len: usize) -> &mut [f64] {
        if len == 0 || p.is_null() {
            return &mut [];
        }
        // SAFETY: as `arr`, with exclusive access through `&mut self`.
        unsafe { std::slice::from_raw_parts_mut(p, len) }
    }

    pub fn time(&self) -> f64 {
        self.raw().time
    }
    pub fn qpos(&self) -> &[f64] {
        self.arr(self.raw().qpos, self.model.nq())
    }
    pub fn qpos_mut(&mut self) -> &mut [f64] {
        let (p, n) = (self.raw().qpos, self.model.nq());
        self.arr_mut(p, n)
    }
    pub fn qvel(&self) -> &[f64] {
        self.arr(self.raw().qvel, self.model.nv())
    }
    pub fn qvel_mut(&mut self) -> &mut [f64] {
        let (p, n) = (self.raw().qvel, self.model.nv());
        self.arr_mut(p, n)
    }
    pub fn ctrl(&self) -> &[f64] {
        self.arr(self.raw().ctrl, self.model.nu())
    }
    pub fn sensordata(&self) -> &[f64] {
        self.arr(self.raw().sensordata, self.model.nsensordata())
    }

    /// Set actuator `a`'s control. Non-finite values are refused (MuJoCo would silently
    /// zero them and warn).
    pub fn set_ctrl(&mut self, a: usize, value: f64) -> Result<(), MjError> {
        let nu = self.model.nu();
        if a >= nu {
            return Err(MjError::BadId {
                kind: ObjKind::Actuator,
                id: a,
                count: nu,
            });
        }
        if !value.is_finite() {
            return Err(MjError::BadControl {
                actuator: self
                    .model
                    .name(ObjKind::Actuator, a)
                    .unwrap_or_else(|| a.to_string()),
                value,
            });
        }
        let p = self.raw().ctrl;
        self.arr_mut(p, nu)[a] = value;
        Ok(())
    }

    /// World position of body `b` (valid after a step or `forward`).
    pub fn xpos(&self, b: usize) -> [f64; 3] {
        let x = self.arr(self.raw().xpos, 3 * self.model.nbody());
        [x[3 * b], x[3 * b + 1], x[3 * b + 2]]
    }

    /// World position of geom `g`.
    pub fn geom_xpos(&self, g: usize) -> [f64; 3] {
        let x = self.arr(self.raw().geom_xpos, 3 * self.model.ngeom());
        [x[3 * g], x[3 * g + 1], x[3 * g + 2]]
    }

    /// World axis of joint `j` (valid after a step or `forward`).
    pub fn xaxis(&self, j: usize) -> [f64; 3] {
        let x = self.arr(self.raw().xaxis, 3 * self.model.njnt());
        [x[3 * j], x[3 * j + 1], x[3 * j + 2]]
    }

    /// Bias forces (gravity, Coriolis) per degree of freedom (valid after `forward`).
    pub fn qfrc_bias(&self) -> &[f64] {
        self.arr(self.raw().qfrc_bias, self.model.nv())
    }

    /// Orientation of geom `g` as a row-major 3x3 matrix.
    pub fn geom_xmat(&self, g: usize) -> [f64; 9] {
        let x = self.arr(self.raw().geom_xmat, 9 * self.model.ngeom());
        let mut m = [0.0; 9];
        m.copy_from_slice(&x[9 * g..9 * g + 9]);
        m
    }

    /// World position of site `s`.
    pub fn site_xpos(&self, s: usize) -> [f64; 3] {
        let x = self.arr(self.raw().site_xpos, 3 * self.model.nsite());
        [x[3 * s], x[3 * s + 1], x[3 * s + 2]]
    }

    /// Number of active contacts.
    pub fn ncon(&self) -> usize {
        self.raw().ncon as usize
    }
}
