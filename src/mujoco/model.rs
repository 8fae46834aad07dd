//! `Model`: owns one `mjModel`.
use super::ffi;
use super::MjError;
use std::ffi::{c_char, c_int, CStr, CString};
use std::fmt;
use std::path::Path;
use std::ptr::NonNull;

/// Kinds of named objects we look up.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum ObjKind {
    Body,
    Joint,
    Geom,
    Site,
    Actuator,
    Sensor,
}

impl ObjKind {
    fn raw(self) -> c_int {
        (match self {
            ObjKind::Body => ffi::mjtObj__mjOBJ_BODY,
            ObjKind::Joint => ffi::mjtObj__mjOBJ_JOINT,
            ObjKind::Geom => ffi::mjtObj__mjOBJ_GEOM,
            ObjKind::Site => ffi::mjtObj__mjOBJ_SITE,
            ObjKind::Actuator => ffi::mjtObj__mjOBJ_ACTUATOR,
            ObjKind::Sensor => ffi::mjtObj__mjOBJ_SENSOR,
        }) as c_int
    }
}

impl fmt::Display for ObjKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            ObjKind::Body => "body",
            ObjKind::Joint => "joint",
            ObjKind::Geom => "geom",
            ObjKind::Site => "site",
            ObjKind::Actuator => "actuator",
            ObjKind::Sensor => "sensor",
        })
    }
}

/// A primitive geom shape with MuJoCo's size convention (half-sizes / radii).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum GeomShape {
    Sphere {
        radius: f64,
    },
    /// Half-extents.
    Box {
        half: [f64; 3],
    },
    /// Semi-axes.
    Ellipsoid {
        radii: [f64; 3],
    },
    /// Radius and half-height.
    Cylinder {
        radius: f64,
        half_height: f64,
    },
    Capsule {
        radius: f64,
        half_height: f64,
    },
}

impl GeomShape {
    fn raw(&self) -> (c_int, [f64; 3]) {
        match *self {
            GeomShape::Sphere { radius } => {
                (ffi::mjtGeom__mjGEOM_SPHERE as c_int, [radius, 0.0, 0.0])
            }
            GeomShape::Box { half } => (ffi::mjtGeom__mjGEOM_BOX as c_int, half),
            GeomShape::Ellipsoid { radii } => (ffi::mjtGeom__mjGEOM_ELLIPSOID as c_int, radii),
            GeomShape::Cylinder {
                radius,
                half_height,
            } => (
                ffi::mjtGeom__mjGEOM_CYLINDER as c_int,
                [radius, half_height, 0.0],
            ),
            GeomShape::Capsule {
                radius,
                half_height,
            } => (
                ffi::mjtGeom__mjGEOM_CAPSULE as c_int,
                [radius, half_height, 0.0],
            ),
        }
    }

    /// Radius of the bounding sphere (MuJoCo's `geom_rbound`).
    pub fn bounding_radius(&self) -> f64 {
        match *self {
            GeomShape::Sphere { radius } => radius,
            GeomShape::Box { half } => {
                (half[0] * half[0] + half[1] * half[1] + half[2] * half[2]).sqrt()
            }
            GeomShape::Ellipsoid { radii } => radii[0].max(radii[1]).max(radii[2]),
            GeomShape::Cylinder {
                radius,
                half_height,
            } => (radius * radius + half_height * half_height).sqrt(),
            GeomShape::Capsule {
                radius,
                half_height,
            } => radius + half_height,
        }
    }

    /// Half of the vertical extent when resting in its default orientation.
    pub fn half_height(&self) -> f64 {
        match *self {
            GeomShape::Sphere { radius } => radius,
            GeomShape::Box { half } => half[2],
            GeomShape::Ellipsoid { radii } => radii[2],
            GeomShape::Cylinder { half_height, .. } => half_height,
            GeomShape::Capsule {
                radius,
                half_height,
            } => radius + half_height,
        }
    }

    /// Volume in m^3.
    pub fn volume(&self) -> f64 {
        use std::f64::consts::PI;
        match *self {
            GeomShape::Sphere { radius } => 4.0 / 3.0 * PI * radius.powi(3),
            GeomShape::Box { half } => 8.0 * half[0] * half[1] * half[2],
            GeomShape::Ellipsoid { radii } => 4.0 / 3.0 * PI * radii[0] * radii[1] * radii[2],
            GeomShape::Cylinder {
                radius,
                half_height,
            } => PI * radius * radius * 2.0 * half_height,
            GeomShape::Capsule {
                radius,
                half_height,
            } => PI * radius * radius * 2.0 * half_height + 4.0 / 3.0 * PI * radius.powi(3),
        }
    }

    /// Diagonal inertia (about the centre, principal axes = geom axes) for mass `m`.
    pub fn inertia(&self, m: f64) -> [f64; 3] {
        match *self {
            GeomShape::Sphere { radius } => [0.4 * m * radius * radius; 3],
            GeomShape::Box { half: [a, b, c] } => {
                let (x, y, z) = (2.0 * a, 2.0 * b, 2.0 * c);
                [
                    m * (y * y + z * z) / 12.0,
                    m * (x * x + z * z) / 12.0,
                    m * (x * x + y * y) / 12.0,
                ]
            }
            GeomShape::Ellipsoid { radii: [a, b, c] } => [
                m * (b * b + c * c) / 5.0,
                m * (a * a + c * c) / 5.0,
                m * (a * a + b * b) / 5.0,
            ],
            GeomShape::Cylinder {
                radius: r,
                half_height: h,
            }
            | GeomShape::Capsule {
                radius: r,
                half_height: h,
            } => {
                let l = 2.0 * h;
                let side = m * (3.0 * r * r + l * l) / 12.0;
                [side, side, 0.5 * m * r * r]
            }
        }
    }
}

/// A joint's type.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum JointType {
    Free,
    Ball,
    Slide,
    Hinge,
}

impl fmt::Display for JointType {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            JointType::Free => "free",
            JointType::Ball => "ball",
            JointType::Slide => "slide",
            JointType::Hinge => "hinge",
        })
    }
}

/// An owned, compiled MuJoCo model.
pub struct Model {
    ptr: NonNull<ffi::mjModel>,
}

// SAFETY: `Model` owns its mjModel exclusively. Shared (`&Model`) access only reads it, and
// MuJoCo's stepping functions take `const mjModel*`; mutation needs `&mut Model`.
unsafe impl Send for Model {}
// SAFETY: see above: concurrent `&Model` use is read-only.
unsafe impl Sync for Model {}

impl Drop for Model {
    fn drop(&mut self) {
        // SAFETY: `ptr` came from mj_loadXML/mj_copyModel and is freed exactly once, here.
        unsafe { ffi::mj_deleteModel(self.ptr.as_ptr()) }
    }
}

impl Clone for Model {
    fn clone(&self) -> Self {
        let mut out: *mut ffi::mjModel = std::ptr::null_mut();
        // SAFETY: `self.ptr` is a valid model; the shim catches MuJoCo fatal errors.
        let rc = unsafe { super::cur_copy_model(self.ptr.as_ptr(), &mut out) };
        let ptr = NonNull::new(out)
            .filter(|_| rc == 0)
            .unwrap_or_else(|| panic!("MuJoCo could not copy a model: {}", super::last_error()));
        Model { ptr }
    }
}

impl fmt::Debug for Model {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Model")
            .field("nq", &self.nq())
            .field("nu", &self.nu())
            .field("nsensor", &self.nsensor())
            .finish()
    }
}

macro_rules! count {
    ($($name:ident),*) => {$(
        pub fn $name(&self) -> usize {
            self.raw().$name as usize
        }
    )*};
}

impl Model {
    /// Load an MJCF file. Errors carry MuJoCo's own message (with line/column).
    pub fn from_xml_path(path: impl AsRef<Path>) -> Result<Model, MjError> {
        super::init()?;
        let path = path.as_ref();
        if !path.is_file() {
            return Err(MjError::MissingFile {
                path: path.display().to_string(),
            });
        }
        let c_path =
            CString::new(path.to_string_lossy().as_bytes()).map_err(|_| MjError::Load {
                source_name: path.display().to_string(),
                message: "path contains a NUL byte".into(),
            })?;
        load(&c_path, std::ptr::null(), &path.display().to_string())
    }

    /// Load MJCF from a string (through MuJoCo's virtual file system; no temp files).
    pub fn from_xml_str(xml: &str) -> Result<Model, MjError> {
        super::init()?;
        let vfs = Vfs::with_file("model.xml", xml.as_bytes())?;
        let name = CString::new("model.xml").expect("no NUL");
        load(&name, vfs.as_ptr(), "<xml string>")
    }

    pub(super) fn as_ptr(&self) -> *const ffi::mjModel {
        self.ptr.as_ptr()
    }

    fn raw(&self) -> &ffi::mjModel {
        // SAFETY: `ptr` is valid for the lifetime of `self`.
        unsafe { self.ptr.as_ref() }
    }

    fn raw_mut(&mut self) -> &mut ffi::mjModel {
        // SAFETY: `ptr` is valid and `&mut self` guarantees exclusive access.
        unsafe { self.ptr.as_mut() }
    }

    count!(
        nq,
        nv,
        nu,
        njnt,
        nbody,
        ngeom,
        nsite,
        nsensor,
        nsensordata,
        neq
    );

    /// Simulation time step in seconds.
    pub fn timestep(&self) -> f64 {
        self.raw().opt.timestep
    }

    fn count_of(&self, kind: ObjKind) -> usize {
        match kind {
            ObjKind::Body => self.nbody(),
            ObjKind::Joint => self.njnt(),
            ObjKind::Geom => self.ngeom(),
            ObjKind::Site => self.nsite(),
            ObjKind::Actuator => self.nu(),
            ObjKind::Sensor => self.nsensor(),
        }
    }

    fn check(&self, kind: ObjKind, id: usize) -> Result<(), MjError> {
        let count = self.count_of(kind);
        if id >= count {
            return Err(MjError::BadId { kind, id, count });
        }
        Ok(())
    }

    /// Name -> id. Unknown names are a typed error naming the kind and the name.
    pub fn id(&self, kind: ObjKind, name: &str) -> Result<usize, MjError> {
        let unknown = || MjError::UnknownName {
            kind,
            name: name.to_string(),
        };
        let c = CString::new(name).map_err(|_| unknown())?;
        // SAFETY: valid model pointer and NUL-terminated name; mj_name2id only reads.
        let id = unsafe { ffi::mj_name2id(self.as_ptr(), kind.raw(), c.as_ptr()) };
        if id < 0 {
            Err(unknown())
        } else {
            Ok(id as usize)
        }
    }

    /// Id -> name (None for unnamed objects).
    pub fn name(&self, kind: ObjKind, id: usize) -> Option<String> {
        self.check(kind, id).ok()?;
        // SAFETY: id is in range; the returned pointer is into the model's name buffer.
        let p = unsafe { ffi::mj_id2name(self.as_ptr(), kind.raw(), id as c_int) };
        if p.is_null() {
            return None;
        }
        // SAFETY: MuJoCo names are NUL-terminated and live as long as the model.
        Some(unsafe { CStr::from_ptr(p) }.to_string_lossy().into_owned())
    }

    /// All names of one kind, in id order (unnamed objects are skipped).
    pub fn names(&self, kind: ObjKind) -> Vec<String> {
        (0..self.count_of(kind))
            .filter_map(|i| self.name(kind, i))
            .collect()
    }

    fn slice<T>(&self, p: *const T, len: usize) -> &[T] {
        if len == 0 || p.is_null() {
            return &[];
        }
        // SAFETY: `p` is one of the model's arrays, allocated with `len` elements.
        unsafe { std::slice::from_raw_parts(p, len) }
    }

    fn slice_mut<T>(&mut self, p: *mut T, len: usize) -> &mut [T] {
        if len == 0 || p.is_null() {
            return &mut [];
        }
        // SAFETY: as `slice`, and `&mut self` gives exclusive access.
        unsafe { std::slice::from_raw_parts_mut(p, len) }
    }

    /// Address of joint `j` in qpos.
    pub fn jnt_qposadr(&self, j: usize) -> usize {
        self.slice(self.raw().jnt_qposadr, self.njnt())[j] as usize
    }

    /// Address of joint `j` in qvel.
    pub fn jnt_dofadr(&self, j: usize) -> usize {
        self.slice(self.raw().jnt_dofadr, self.njnt())[j] as usize
    }

    /// Joint range [lo, hi] (only meaningful for limited joints).
    pub fn jnt_range(&self, j: usize) -> [f64; 2] {
        let r = self.slice(self.raw().jnt_range, 2 * self.njnt());
        [r[2 * j], r[2 * j + 1]]
    }

    /// Actuator control range [lo, hi].
    pub fn actuator_ctrlrange(&self, a: usize) -> [f64; 2] {
        let r = self.slice(self.raw().actuator_ctrlrange, 2 * self.nu());
        [r[2 * a], r[2 * a + 1]]
    }

    /// (address, dimension) of sensor `s` in sensordata.
    pub fn sensor_span(&self, s: usize) -> (usize, usize) {
        let adr = self.slice(self.raw().sensor_adr, self.nsensor())[s] as usize;
        let dim = self.slice(self.raw().sensor_dim, self.nsensor())[s] as usize;
        (adr, dim)
    }

    /// Every touch sensor with its site: (sensor id, site id, sensordata address).
    pub fn touch_sites(&self) -> Vec<(usize, usize, usize)> {
        let n = self.nsensor();
        let types = self.slice(self.raw().sensor_type, n);
        let objs = self.slice(self.raw().sensor_objid, n);
        let adrs = self.slice(self.raw().sensor_adr, n);
        (0..n)
            .filter(|&s| types[s] == ffi::mjtSensor__mjSENS_TOUCH as i32 && objs[s] >= 0)
            .map(|s| (s, objs[s] as usize, adrs[s] as usize))
            .collect()
    }

    /// The reference configuration qpos0.
    pub fn qpos0(&self) -> &[f64] {
        self.slice(self.raw().qpos0, self.nq())
    }

    /// Body `b`'s position relative to its parent.
    pub fn body_pos(&self, b: usize) -> [f64; 3] {
        let p = self.slice(self.raw().body_pos, 3 * self.nbody());
        [p[3 * b], p[3 * b + 1], p[3 * b + 2]]
    }

    /// Set body `b`'s position (relative to its parent) and orientation quaternion.
    pub fn set_body_pose(
        &mut self,
        b: usize,
        pos: [f64; 3],
        quat: [f64; 4],
    ) -> Result<(), MjError> {
        self.check(ObjKind::Body, b)?;
        let n = self.nbody();
        let pos_p = self.raw().body_pos;
        self.slice_mut(pos_p, 3 * n)[3 * b..3 * b + 3].copy_from_slice(&pos);
        let quat_p = self.raw().body_quat;
        self.slice_mut(quat_p, 4 * n)[4 * b..4 * b + 4].copy_from_slice(&quat);
        Ok(())
    }

    /// Geom type and size as a shape (None for types we do not model, e.g. planes).
    pub fn geom_shape(&self, g: usize) -> Option<GeomShape> {
        let t = self.slice(self.raw().geom_type, self.ngeom())[g];
        let s = &self.slice(self.raw().geom_size, 3 * self.ngeom())[3 * g..3 * g + 3];
        let t = t as u32;
        Some(if t == ffi::mjtGeom__mjGEOM_SPHERE {
            GeomShape::Sphere { radius: s[0] }
        } else if t == ffi::mjtGeom__mjGEOM_BOX {
            GeomShape::Box {
                half: [s[0], s[1], s[2]],
            }
        } else if t == ffi::mjtGeom__mjGEOM_ELLIPSOID {
            GeomShape::Ellipsoid {
                radii: [s[0], s[1], s[2]],
            }
        } else if t == ffi::mjtGeom__mjGEOM_CYLINDER {
            GeomShape::Cylinder {
                radius: s[0],
                half_height: s[1],
            }
        } else if t == ffi::mjtGeom__mjGEOM_CAPSULE {
            GeomShape::Capsule {
                radius: s[0],
                half_height: s[1],
            }
        } else {
            return None;
        })
    }

    /// Change geom `g`'s type and size (and its bounding radius for collision culling).
    /// If `density` is given, the mass and diagonal inertia of the geom's body are set as
    /// for a solid of that shape (the body must hold only this geom). Call
    /// `Data::set_const` afterwards so derived quantities follow.
    pub fn set_geom_shape(
        &mut self,
        g: usize,
        shape: GeomShape,
        density: Option<f64>,
    ) -> Result<(), MjError> {
        self.check(ObjKind::Geom, g)?;
        let n = self.ngeom();
        let (t, size) = shape.raw();
        let tp = self.raw().geom_type;
        self.slice_mut(tp, n)[g] = t;
        let sp = self.raw().geom_size;
        self.slice_mut(sp, 3 * n)[3 * g..3 * g + 3].copy_from_slice(&size);
        let rp = self.raw().geom_rbound;
        self.slice_mut(rp, n)[g] = shape.bounding_radius();
        if let Some(rho) = density {
            let b = self.slice(self.raw().geom_bodyid, n)[g] as usize;
            let nb = self.nbody();
            let mass = rho * shape.volume();
            let inertia = shape.inertia(mass);
            let mp = self.raw().body_mass;
            self.slice_mut(mp, nb)[b] = mass;
            let ip = self.raw().body_inertia;
            self.slice_mut(ip, 3 * nb)[3 * b..3 * b + 3].copy_from_slice(&inertia);
        }
        Ok(())
    }

    /// Mass of body `b`.
    pub fn body_mass(&self, b: usize) -> f64 {
        self.slice(self.raw().body_mass, self.nbody())[b]
    }

    /// Joint `j`'s type.
    pub fn jnt_type(&self, j: usize) -> JointType {
        match self.slice(self.raw().jnt_type, self.njnt())[j] as u32 {
            ffi::mjtJoint__mjJNT_FREE => JointType::Free,
            ffi::mjtJoint__mjJNT_BALL => JointType::Ball,
            ffi::mjtJoint__mjJNT_SLIDE => JointType::Slide,
            _ => JointType::Hinge,
        }
    }

    /// Joint `j`'s axis in its body's frame.
    pub fn jnt_axis(&self, j: usize) -> [f64; 3] {
        let a = self.slice(self.raw().jnt_axis, 3 * self.njnt());
        [a[3 * j], a[3 * j + 1], a[3 * j + 2]]
    }

    /// The body joint `j` moves.
    pub fn jnt_bodyid(&self, j: usize) -> usize {
        self.slice(self.raw().jnt_bodyid, self.njnt())[j] as usize
    }

    /// Whether joint `j` has limits.
    pub fn jnt_limited(&self, j: usize) -> bool {
        self.slice(self.raw().jnt_limited, self.njnt())[j] != 0
    }

    /// The joints of body `b` (ids, in model order).
    pub fn body_joints(&self, b: usize) -> std::ops::Range<usize> {
        let adr = self.slice(self.raw().body_jntadr, self.nbody())[b];
        let num = self.slice(self.raw().body_jntnum, self.nbody())[b];
        if adr < 0 {
            return 0..0;
        }
        adr as usize..(adr + num) as usize
    }

    /// The geoms of body `b` (ids, in model order).
    pub fn body_geoms(&self, b: usize) -> std::ops::Range<usize> {
        let adr = self.slice(self.raw().body_geomadr, self.nbody())[b];
        let num = self.slice(self.raw().body_geomnum, self.nbody())[b];
        if adr < 0 {
            return 0..0;
        }
        adr as usize..(adr + num) as usize
    }

    /// Body `b`'s parent (the world body 0 is its own parent).
    pub fn body_parentid(&self, b: usize) -> usize {
        self.slice(self.raw().body_parentid, self.nbody())[b] as usize
    }

    /// The body `b` is welded to: 0 for a body that cannot move relative to the world.
    pub fn body_weldid(&self, b: usize) -> usize {
        self.slice(self.raw().body_weldid, self.nbody())[b] as usize
    }

    /// The body geom `g` belongs to.
    pub fn geom_bodyid(&self, g: usize) -> usize {
        self.slice(self.raw().geom_bodyid, self.ngeom())[g] as usize
    }

    /// Whether geom `g` is a plane.
    pub fn geom_is_plane(&self, g: usize) -> bool {
        self.slice(self.raw().geom_type, self.ngeom())[g] as u32 == ffi::mjtGeom__mjGEOM_PLANE
    }

    /// Geom `g`'s size parameters (MuJoCo's convention for its type).
    pub fn geom_size(&self, g: usize) -> [f64; 3] {
        let s = self.slice(self.raw().geom_size, 3 * self.ngeom());
        [s[3 * g], s[3 * g + 1], s[3 * g + 2]]
    }

    /// Whether geom `g` can collide with anything (contype or conaffinity non-zero).
    pub fn geom_collides(&self, g: usize) -> bool {
        let n = self.ngeom();
        self.slice(self.raw().geom_contype, n)[g] != 0
            || self.slice(self.raw().geom_conaffinity, n)[g] != 0
    }

    /// The joint actuator `a` drives, if its transmission is a joint.
    pub fn actuator_joint(&self, a: usize) -> Option<usize> {
        let nu = self.nu();
        let t = self.slice(self.raw().actuator_trntype, nu)[a] as u32;
        let id = self.slice(self.raw().actuator_trnid, 2 * nu)[2 * a];
        (t == ffi::mjtTrn__mjTRN_JOINT && id >= 0).then_some(id as usize)
    }

    /// Actuator `a` as an affine servo: `(gain, bias0, bias1, gear)` with force
    /// `gain * ctrl + bias0 + bias1 * length`, length = `gear * q` for a joint transmission.
    /// None unless it has no activation dynamics, a fixed gain and an affine (or no) bias.
    pub fn actuator_affine(&self, a: usize) -> Option<[f64; 4]> {
        let nu = self.nu();
        let r = self.raw();
        let dyn_ = self.slice(r.actuator_dyntype, nu)[a] as u32;
        let gain = self.slice(r.actuator_gaintype, nu)[a] as u32;
        let bias = self.slice(r.actuator_biastype, nu)[a] as u32;
        if dyn_ != ffi::mjtDyn__mjDYN_NONE
            || gain != ffi::mjtGain__mjGAIN_FIXED
            || !(bias == ffi::mjtBias__mjBIAS_NONE || bias == ffi::mjtBias__mjBIAS_AFFINE)
        {
            return None;
        }
        let n = ffi::mjNGAIN as usize;
        let g = &self.slice(r.actuator_gainprm, n * nu)[n * a..n * a + n];
        let nb = ffi::mjNBIAS as usize;
        let b = &self.slice(r.actuator_biasprm, nb * nu)[nb * a..nb * a + nb];
        let gear = self.slice(r.actuator_gear, 6 * nu)[6 * a];
        Some(if bias == ffi::mjtBias__mjBIAS_AFFINE {
            [g[0], b[0], b[1], gear]
        } else {
            [g[0], 0.0, 0.0, gear]
        })
    }

    /// Site `s`'s visual group.
    pub fn site_group(&self, s: usize) -> usize {
        self.slice(self.raw().site_group, self.nsite())[s].max(0) as usize
    }

    /// Whether sensor `s` is a touch sensor.
    pub fn sensor_is_touch(&self, s: usize) -> bool {
        self.slice(self.raw().sensor_type, self.nsensor())[s] as u32 == ffi::mjtSensor__mjSENS_TOUCH
    }

    /// Mutable access for `Data::set_const`.
    pub(super) fn as_mut_ptr(&mut self) -> *mut ffi::mjModel {
        let _ = self.raw_mut();
        self.ptr.as_ptr()
    }
}

fn load(filename: &CStr, vfs: *const ffi::mjVFS, source_name: &str) -> Result<Model, MjError> {
    let mut err = vec![0 as c_char; 1024];
    let mut out: *mut ffi::mjModel = std::ptr::null_mut();
    // SAFETY: `filename` is NUL-terminated, `vfs` is null or a valid VFS that outlives the
    // call, `err` has the size we pass. The shim catches fatal errors.
    let rc = unsafe {
        super::cur_load_xml(
            filename.as_ptr(),
            vfs,
            err.as_mut_ptr(),
            err.len() as c_int,
            &mut out,
        )
    };
    if rc != 0 {
        return Err(MjError::Load {
            source_name: source_name.to_string(),
            message: super::last_error(),
        });
    }
    match NonNull::new(out) {
        Some(ptr) => Ok(Model { ptr }),
        None => {
            // SAFETY: MuJoCo NUL-terminates the message within the buffer size we gave.
            let message = unsafe { CStr::from_ptr(err.as_ptr()) }
                .to_string_lossy()
                .trim()
                .to_string();
            Err(MjError::Load {
                source_name: source_name.to_string(),
                message,
            })
        }
    }
}

/// MuJoCo's virtual file system (a large C struct), owned and freed here.
struct Vfs {
    ptr: NonNull<ffi::mjVFS>,
}

impl Vfs {
    fn with_file(name: &str, bytes: &[u8]) -> Result<Vfs, MjError> {
        let layout = std::alloc::Layout::new::<ffi::mjVFS>();
        // SAFETY: mjVFS is plain C data; an all-zero value is valid and mj_defaultVFS
        // initialises it anyway. The layout is non-zero-sized.
        let raw = unsafe { std::alloc::alloc_zeroed(layout) } as *mut ffi::mjVFS;
        let ptr = NonNull::new(raw).unwrap_or_else(|| std::alloc::handle_alloc_error(layout));
        let vfs = Vfs { ptr };
        let c_name = CString::new(name).expect("no NUL in VFS name");
        let load_err = |message: &str| MjError::Load {
            source_name: "<xml string>".into(),
            message: message.into(),
        };
        // SAFETY: `vfs.ptr` points to a zeroed mjVFS we own; the name is NUL-terminated.
        unsafe {
            ffi::mj_defaultVFS(vfs.ptr.as_ptr());
            let rc =
                ffi::mj_makeEmptyFileVFS(vfs.ptr.as_ptr(), c_name.as_ptr(), bytes.len() as c_int);
            if rc != 0 {
                return Err(load_err(
                    "could not create a virtual file for the XML string",
                ));
            }
            let v = vfs.ptr.as_ptr();
            let idx = ((*v).nfile - 1) as usize;
            let dst = (*v).filedata[idx] as *mut u8;
            std::ptr::copy_nonoverlapping(bytes.as_ptr(), dst, bytes.len());
        }
        Ok(vfs)
    }

    fn as_ptr(&self) -> *const ffi::mjVFS {
        self.ptr.as_ptr()
    }
}

impl Drop for Vfs {
    fn drop(&mut self) {
        // SAFETY: frees the file buffers MuJoCo allocated, then our own allocation, once.
        unsafe {
            ffi::mj_deleteVFS(self.ptr.as_ptr());
            std::alloc::dealloc(
                self.ptr.as_ptr() as *mut u8,
                std::alloc::Layout::new::<ffi::mjVFS>(),
            );
        }
    }
}
