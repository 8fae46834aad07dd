//! Offscreen rendering: `Renderer` owns an OSMesa GL context (gl_shim.c), an `mjvScene`
//! and an `mjrContext`, and turns a `Data` seen from a `Camera` into an `RgbImage`.
//!
//! The GL context is current on the thread that created it, so a `Renderer` is neither
//! `Send` nor `Sync` (it holds raw pointers); make it on the thread that renders.
//! Every mjv/mjr call that can raise `mju_error` goes through the shim's guard.
use super::data::Data;
use super::ffi;
use super::model::Model;
use super::MjError;
use std::ffi::{c_char, c_int, c_uchar, c_void, CStr};
use std::ptr::NonNull;

extern "C" {
    fn cur_gl_available() -> c_int;
    fn cur_gl_create(
        width: c_int,
        height: c_int,
        out: *mut *mut c_void,
        err: *mut c_char,
        err_sz: c_int,
    ) -> c_int;
    fn cur_gl_make_current(g: *mut c_void) -> c_int;
    fn cur_gl_destroy(g: *mut c_void);
    fn cur_make_scene(m: *const ffi::mjModel, scn: *mut ffi::mjvScene, maxgeom: c_int) -> c_int;
    fn cur_make_context(
        m: *const ffi::mjModel,
        con: *mut ffi::mjrContext,
        fontscale: c_int,
    ) -> c_int;
    fn cur_update_scene(
        m: *const ffi::mjModel,
        d: *mut ffi::mjData,
        opt: *const ffi::mjvOption,
        cam: *mut ffi::mjvCamera,
        scn: *mut ffi::mjvScene,
    ) -> c_int;
    fn cur_render_read(
        viewport: ffi::mjrRect,
        scn: *mut ffi::mjvScene,
        con: *const ffi::mjrContext,
        rgb: *mut c_uchar,
    ) -> c_int;
}

/// Largest image side we accept (MuJoCo's offscreen buffer and OSMesa's limits are near).
pub const MAX_SIDE: u32 = 4096;

/// Why rendering could not start or a frame could not be drawn.
#[derive(Debug, Clone, thiserror::Error, PartialEq)]
pub enum RenderError {
    #[error("offscreen rendering is unavailable: {0}")]
    NoGl(String),
    #[error("image size {width}x{height}: each side must be 1..={MAX_SIDE}")]
    BadSize { width: u32, height: u32 },
    #[error("MuJoCo renderer: {0}")]
    Mujoco(String),
    #[error(transparent)]
    Sim(#[from] MjError),
}

/// Whether this build can render (OSMesa was found when it was compiled).
pub fn gl_available() -> bool {
    // SAFETY: returns a constant.
    unsafe { cur_gl_available() != 0 }
}

/// An 8-bit RGB image, rows top to bottom.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RgbImage {
    pub width: u32,
    pub height: u32,
    /// `width * height * 3` bytes.
    pub data: Vec<u8>,
}

impl RgbImage {
    pub fn new(width: u32, height: u32) -> RgbImage {
        RgbImage {
            width,
            height,
            data: vec![0; width as usize * height as usize * 3],
        }
    }
    pub fn pixel(&self, x: u32, y: u32) -> [u8; 3] {
        let i = (y as usize * self.width as usize + x as usize) * 3;
        [self.data[i], self.data[i + 1], self.data[i + 2]]
    }
    pub fn put(&mut self, x: u32, y: u32, c: [u8; 3]) {
        if x < self.width && y < self.height {
            let i = (y as usize * self.width as usize + x as usize) * 3;
            self.data[i..i + 3].copy_from_slice(&c);
        }
    }
}

/// A free camera: looks at `lookat` from `distance` m, `azimuth`/`elevation` in degrees
/// (MuJoCo's convention: azimuth 90 looks along +y, elevation -90 looks straight down).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Camera {
    pub lookat: [f64; 3],
    pub distance: f64,
    pub azimuth: f64,
    pub elevation: f64,
}

/// The owned OSMesa context (gl_shim.c's `cur_gl`).
struct GlContext {
    ptr: NonNull<c_void>,
}

impl Drop for GlContext {
    fn drop(&mut self) {
        // SAFETY: `ptr` came from cur_gl_create and is destroyed exactly once, here, after
        // the Renderer freed the MuJoCo context that used it.
        unsafe { cur_gl_destroy(self.ptr.as_ptr()) }
    }
}

/// Renders `Data` offscreen at a fixed size.
pub struct Renderer {
    width: u32,
    height: u32,
    // Boxed: both structs are large and MuJoCo keeps no pointer to them, but they must not
    // move while the context is in use.
    scene: Box<ffi::mjvScene>,
    context: Box<ffi::mjrContext>,
    option: ffi::mjvOption,
    rgb: Vec<u8>,
    // Dropped after `scene` and `context` are freed in `Drop::drop`.
    gl: GlContext,
}

impl Drop for Renderer {
    fn drop(&mut self) {
        // SAFETY: the context and scene were made by mjr_makeContext / mjv_makeScene and
        // are freed exactly once, here, with their GL context made current first (freeing
        // GL objects needs it). `gl` is dropped after this body.
        unsafe {
            cur_gl_make_current(self.gl.ptr.as_ptr());
            ffi::mjr_freeContext(&mut *self.context);
            ffi::mjv_freeScene(&mut *self.scene);
        }
    }
}

impl Renderer {
    /// A renderer for models like `model` (same meshes and textures) at `width x height`.
    /// Settings that only affect speed are set on a private copy of the model: no
    /// multisampling (`offsamples = 0`) and 1024-pixel shadow maps, ~4x faster on
    /// llvmpipe than MuJoCo's defaults.
    pub fn new(model: &Model, width: u32, height: u32) -> Result<Renderer, RenderError> {
        if width == 0 || height == 0 || width > MAX_SIDE || height > MAX_SIDE {
            return Err(RenderError::BadSize { width, height });
        }
        super::init()?;
        let mut err = vec![0 as c_char; 512];
        let mut out: *mut c_void = std::ptr::null_mut();
        // SAFETY: `out` and `err` are valid for writing; `err`'s size is passed.
        let rc = unsafe {
            cur_gl_create(
                width as c_int,
                height as c_int,
                &mut out,
                err.as_mut_ptr(),
                err.len() as c_int,
            )
        };
        let gl = match NonNull::new(out) {
            Some(ptr) if rc == 0 => GlContext { ptr },
            _ => {
                // SAFETY: the shim NUL-terminated the message within `err`.
                let msg = unsafe { CStr::from_ptr(err.as_ptr()) };
                return Err(RenderError::NoGl(msg.to_string_lossy().into_owned()));
            }
        };
        let mut m = model.clone();
        {
            // SAFETY: `m` is our own copy, exclusively borrowed; plain field writes.
            let vis = unsafe { &mut (*m.as_mut_ptr()).vis };
            vis.global.offwidth = width as c_int;
            vis.global.offheight = height as c_int;
            vis.quality.offsamples = 0;
            vis.quality.shadowsize = 1024;
        }
        // SAFETY: all-zero is a valid bit pattern for these plain C structs (ints, floats,
        // null pointers); the mjv/mjr "default" functions then initialise them.
        let mut scene: Box<ffi::mjvScene> = Box::new(unsafe { std::mem::zeroed() });
        // SAFETY: as above.
        let mut context: Box<ffi::mjrContext> = Box::new(unsafe { std::mem::zeroed() });
        // SAFETY: as above.
        let mut option: ffi::mjvOption = unsafe { std::mem::zeroed() };
        // SAFETY: valid, exclusively owned structs; these only write defaults.
        unsafe {
            ffi::mjv_defaultScene(&mut *scene);
            ffi::mjr_defaultContext(&mut *context);
            ffi::mjv_defaultOption(&mut option);
        }
        // Sites (touch sensors) in group 0 are drawn; make sure groups 0-2 are on, and
        // the group of every touch sensor's site (ADROIT keeps them in group 4).
        for g in option.sitegroup.iter_mut().take(3) {
            *g = 1;
        }
        for (_, site, _) in m.touch_sites() {
            if let Some(g) = option.sitegroup.get_mut(m.site_group(site)) {
                *g = 1;
            }
        }
        // SAFETY: `m` is a valid model, `scene` a defaulted scene; errors are caught.
        if unsafe { cur_make_scene(m.as_ptr(), &mut *scene, 2000) } != 0 {
            return Err(RenderError::Mujoco(super::last_error()));
        }
        let mut r = Renderer {
            width,
            height,
            scene,
            context,
            option,
            rgb: vec![0; width as usize * height as usize * 3],
            gl,
        };
        // SAFETY: the GL context is current on this thread (cur_gl_create made it so);
        // `m` is valid; `context` is defaulted. On error, Drop frees what was made
        // (mjr_freeContext accepts a partly made context).
        if unsafe { cur_make_context(m.as_ptr(), &mut *r.context, 100) } != 0 {
            return Err(RenderError::Mujoco(super::last_error()));
        }
        if r.context.offWidth < width as c_int || r.context.offHeight < height as c_int {
            return Err(RenderError::Mujoco(format!(
                "offscreen buffer is {}x{}, smaller than {width}x{height}",
                r.context.offWidth, r.context.offHeight
            )));
        }
        Ok(r)
    }

    pub fn size(&self) -> (u32, u32) {
        (self.width, self.height)
    }

    /// Draw `data` (its own model) from `camera`. `site_rgba` overrides the colour of
    /// sites by id for this frame only (touch sensors coloured by their reading); the
    /// model is not changed. `data` is `&mut` because `mjv_updateScene` uses its stack.
    pub fn render(
        &mut self,
        data: &mut Data,
        camera: &Camera,
        site_rgba: &[(usize, [f32; 4])],
    ) -> Result<RgbImage, RenderError> {
        let mut cam: ffi::mjvCamera = ffi::mjvCamera {
            type_: ffi::mjtCamera__mjCAMERA_FREE as c_int,
            fixedcamid: -1,
            trackbodyid: -1,
            lookat: camera.lookat,
            distance: camera.distance,
            azimuth: camera.azimuth,
            elevation: camera.elevation,
        };
        let m = data.model_arc().clone();
        let d = data.as_mut_ptr();
        // SAFETY: the GL context is ours and is made current on this thread (a Renderer is
        // not Send, but another Renderer on the same thread may have switched it).
        if unsafe { cur_gl_make_current(self.gl.ptr.as_ptr()) } != 0 {
            return Err(RenderError::NoGl(
                "could not make the GL context current".into(),
            ));
        }
        // SAFETY: model and data match (the data holds its model); `scene` was made with
        // mjv_makeScene; errors are caught by the shim.
        if unsafe { cur_update_scene(m.as_ptr(), d, &self.option, &mut cam, &mut *self.scene) } != 0
        {
            return Err(RenderError::Mujoco(super::last_error()));
        }
        if !site_rgba.is_empty() {
            let n = self.scene.ngeom.max(0) as usize;
            // SAFETY: mjv_updateScene filled `ngeom` entries of `geoms`.
            let geoms = unsafe { std::slice::from_raw_parts_mut(self.scene.geoms, n) };
            for g in geoms
                .iter_mut()
                .filter(|g| g.objtype == ffi::mjtObj__mjOBJ_SITE as c_int)
            {
                if let Some((_, c)) = site_rgba.iter().find(|(s, _)| *s as c_int == g.objid) {
                    g.rgba = *c;
                }
            }
        }
        let viewport = ffi::mjrRect {
            left: 0,
            bottom: 0,
            width: self.width as c_int,
            height: self.height as c_int,
        };
        // SAFETY: the context is current and made for this size; `rgb` holds
        // width*height*3 bytes; errors are caught by the shim.
        if unsafe {
            cur_render_read(
                viewport,
                &mut *self.scene,
                &*self.context,
                self.rgb.as_mut_ptr(),
            )
        } != 0
        {
            return Err(RenderError::Mujoco(super::last_error()));
        }
        // mjr_readPixels returns rows bottom-up: flip.
        let mut img = RgbImage::new(self.width, self.height);
        let row = self.width as usize * 3;
        for (y, dst) in img.data.chunks_exact_mut(row).enumerate() {
            let src = (self.height as usize - 1 - y) * row;
            dst.copy_from_slice(&self.rgb[src..src + row]);
        }
        Ok(img)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::Arc;

    const SCENE: &str = r#"
<mujoco>
  <worldbody>
    <light pos="0 0 2" dir="0 0 -1"/>
    <geom type="plane" size="1 1 0.1" rgba="0.5 0.5 0.5 1"/>
    <body pos="0 0 0.1">
      <geom name="ball" type="sphere" size="0.1" rgba="0.9 0.1 0.1 1"/>
      <site name="s" pos="0.3 0 0" size="0.05" rgba="1 1 1 1"/>
    </body>
  </worldbody>
</mujoco>"#;

    #[test]
    fn renders_a_red_ball_and_recolours_a_site() {
        if !gl_available() {
            eprintln!("skipped: built without OSMesa");
            return;
        }
        let m = Arc::new(Model::from_xml_str(SCENE).unwrap());
        let mut d = Data::new(m.clone()).unwrap();
        d.forward().unwrap();
        let mut r = Renderer::new(&m, 64, 48).unwrap();
        let cam = Camera {
            lookat: [0.0, 0.0, 0.1],
            distance: 1.5,
            azimuth: 90.0,
            elevation: -30.0,
        };
        let img = r.render(&mut d, &cam, &[]).unwrap();
        let c = img.pixel(32, 24);
        assert!(
            c[0] > 100 && c[1] < 60 && c[2] < 60,
            "centre is the ball: {c:?}"
        );
        let green = |img: &RgbImage| {
            img.data
                .chunks(3)
                .filter(|p| p[1] > 150 && p[0] < 80 && p[2] < 80)
                .count()
        };
        assert_eq!(green(&img), 0);
        let img = r
            .render(&mut d, &cam, &[(0, [0.0, 1.0, 0.0, 1.0])])
            .unwrap();
        assert!(green(&img) > 5, "the site is drawn green");
    }

    #[test]
    fn refuses_bad_sizes() {
        let m = Model::from_xml_str(SCENE).unwrap();
        assert!(matches!(
            Renderer::new(&m, 0, 10),
            Err(RenderError::BadSize { .. })
        ));
    }
}
