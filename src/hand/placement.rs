//! What the env reads from the hand's model rather than assumes: where the table top is,
//! how the object's joints place it, which way the arm's slides move the hand, and how
//! an actuator's control relates to its joint's target.
//!
//! Everything here is computed once per env from the hand file and the model at its
//! reference pose (`qpos0`, after `forward`).
use super::spec::{Hand, HandError};
use crate::mujoco::{Data, GeomShape, JointType, Model, ObjKind};

/// How the object is put at a position each episode.
#[derive(Debug, Clone, PartialEq)]
pub enum ObjectDofs {
    /// A free joint: qpos `adr..adr + 7` = position, then the identity quaternion.
    Free { adr: usize },
    /// Three orthogonal slides: qpos of each = the offset from `base` along its world
    /// axis. The body's hinges stay at their reference angle.
    Slides {
        adr: [usize; 3],
        axes: [[f64; 3]; 3],
        base: [f64; 3],
    },
}

/// The object's joints, its resting spot on the table and the table top.
#[derive(Debug, Clone, PartialEq)]
pub struct Placement {
    pub dofs: ObjectDofs,
    /// The object's nominal x, y (world): the body's position in the MJCF.
    pub home: [f64; 2],
    /// The table top's height (world z) under the object.
    pub table_z: f64,
}

fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

impl Placement {
    /// From the hand file and `data` at the model's reference pose (after `forward`).
    pub fn new(hand: &Hand, data: &Data) -> Result<Placement, HandError> {
        let m = data.model();
        let s = &hand.spec;
        let invalid = |message: String| HandError::Invalid {
            path: hand.path.display().to_string(),
            message,
        };
        let body = m
            .id(ObjKind::Body, &s.object.body)
            .map_err(|e| invalid(format!("object.body: {e}")))?;
        let joints = match &s.object.joint {
            Some(j) => ObjectJoints::Free(
                m.id(ObjKind::Joint, j)
                    .map_err(|e| invalid(format!("object.joint: {e}")))?,
            ),
            None => object_joints(m, body)
                .map_err(|e| invalid(format!("object.body: body `{}` {e}", s.object.body)))?,
        };
        let (dofs, home) = match joints {
            ObjectJoints::Free(j) => {
                let p = m.body_pos(body);
                (
                    ObjectDofs::Free {
                        adr: m.jnt_qposadr(j),
                    },
                    [p[0], p[1]],
                )
            }
            ObjectJoints::Slides(js) => {
                // At the reference pose every slide is at its qpos0; the body's position
                // there, less each slide's own offset, is where all slides read zero.
                let mut base = data.xpos(body);
                let q0 = m.qpos0();
                let axes = js.map(|j| data.xaxis(j));
                for (k, &j) in js.iter().enumerate() {
                    for (b, a) in base.iter_mut().zip(axes[k]) {
                        *b -= q0[m.jnt_qposadr(j)] * a;
                    }
                }
                (
                    ObjectDofs::Slides {
                        adr: js.map(|j| m.jnt_qposadr(j)),
                        axes,
                        base,
                    },
                    [base[0], base[1]],
                )
            }
        };
        let table_z = table_top(hand, m, data, body, home)?;
        Ok(Placement {
            dofs,
            home,
            table_z,
        })
    }

    /// Put the object's joints so that its body is at `p` (world), upright.
    pub fn place(&self, qpos: &mut [f64], p: [f64; 3]) {
        match &self.dofs {
            ObjectDofs::Free { adr } => {
                qpos[*adr..*adr + 7].copy_from_slice(&[p[0], p[1], p[2], 1.0, 0.0, 0.0, 0.0])
            }
            ObjectDofs::Slides { adr, axes, base } => {
                let d = [p[0] - base[0], p[1] - base[1], p[2] - base[2]];
                for (a, axis) in adr.iter().zip(axes) {
                    qpos[*a] = dot(d, *axis);
                }
            }
        }
    }
}

/// Top (world z) of a table geom: a box's highest point, a plane's height.
fn geom_top(m: &Model, data: &Data, g: usize) -> f64 {
    let z = data.geom_xpos(g)[2];
    if m.geom_is_plane(g) {
        return z;
    }
    let r = data.geom_xmat(g);
    let h = m.geom_size(g);
    // The box's half-extent along world z: |R_z,k| * h_k summed over its axes.
    z + (r[6].abs() * h[0] + r[7].abs() * h[1] + r[8].abs() * h[2])
}

/// Whether a table geom lies under (x, y): a plane always (its normal must point up), a
/// box when (x, y) is inside its footprint.
fn under(m: &Model, data: &Data, g: usize, xy: [f64; 2]) -> bool {
    let r = data.geom_xmat(g);
    let c = data.geom_xpos(g);
    if m.geom_is_plane(g) {
        return r[8] > 0.999;
    }
    let h = m.geom_size(g);
    (0..2).all(|i| {
        let extent = r[3 * i].abs() * h[0] + r[3 * i + 1].abs() * h[1] + r[3 * i + 2].abs() * h[2];
        (xy[i] - c[i]).abs() <= extent
    })
}

/// The table top under the object: the named table's, or the highest top of a static box
/// or plane under the object's home that is below the object's centre.
fn table_top(
    hand: &Hand,
    m: &Model,
    data: &Data,
    object: usize,
    home: [f64; 2],
) -> Result<f64, HandError> {
    let s = &hand.spec;
    let invalid = |message: String| HandError::Invalid {
        path: hand.path.display().to_string(),
        message,
    };
    let (candidates, what): (Vec<usize>, String) = match &s.table {
        Some(t) => match (&t.geom, &t.body) {
            (Some(g), None) => (
                vec![m
                    .id(ObjKind::Geom, g)
                    .map_err(|e| invalid(format!("table.geom: {e}")))?],
                format!("table.geom `{g}`"),
            ),
            (None, Some(b)) => {
                let bid = m
                    .id(ObjKind::Body, b)
                    .map_err(|e| invalid(format!("table.body: {e}")))?;
                (m.body_geoms(bid).collect(), format!("table.body `{b}`"))
            }
            _ => {
                return Err(invalid(
                    "table: give exactly one of `geom` and `body`".into(),
                ))
            }
        },
        None => (
            (0..m.ngeom())
                .filter(|&g| {
                    let b = m.geom_bodyid(g);
                    b != object && m.body_weldid(b) == 0
                })
                .collect(),
            "a static box or plane (no `table:` in the hand file)".into(),
        ),
    };
    let centre = data.xpos(object)[2];
    candidates
        .into_iter()
        .filter(|&g| is_table_geom(m, g) && under(m, data, g, home))
        .map(|g| geom_top(m, data, g))
        .filter(|&top| top <= centre)
        .fold(None, |best: Option<f64>, top| {
            Some(best.map_or(top, |b| b.max(top)))
        })
        .ok_or_else(|| {
            invalid(format!(
                "table: {what} has no top under the object `{}` at ({:.3}, {:.3}); name the table with `table: {{geom: NAME}}` or `table: {{body: NAME}}`",
                s.object.body, home[0], home[1]
            ))
        })
}

/// Each arm slide moves the hand along its world axis, the way its `sign` says.
pub fn check_arm_axes(hand: &Hand, data: &Data) -> Result<(), HandError> {
    let m = data.model();
    let s = &hand.spec;
    let world = |j: usize| data.xaxis(j);
    let fmt = |v: [f64; 3]| format!("({:.2}, {:.2}, {:.2})", v[0], v[1], v[2]);
    for (key, ja, unit) in s.arm.axes() {
        let Ok(j) = m.id(ObjKind::Joint, &ja.joint) else {
            continue; // reported by check_against
        };
        let a = world(j);
        let along = dot(a, unit);
        if along * ja.sign > 0.99 {
            continue;
        }
        // Name the slide of the same body that does move the hand along this axis.
        let hint = m
            .body_joints(m.jnt_bodyid(j))
            .filter(|&k| m.jnt_type(k) == crate::mujoco::JointType::Slide)
            .find_map(|k| {
                let d = dot(world(k), unit);
                (d.abs() > 0.99).then(|| {
                    format!(
                        "; joint `{}` moves it along {key} (sign {})",
                        m.name(ObjKind::Joint, k).unwrap_or_default(),
                        if d > 0.0 { 1 } else { -1 }
                    )
                })
            })
            .unwrap_or_default();
        return Err(HandError::Invalid {
            path: hand.path.display().to_string(),
            message: format!(
                "arm.{key}: joint `{}` moves the hand along {} in the world, not along {}{key} (sign {}){hint}",
                ja.joint,
                fmt(a),
                if ja.sign > 0.0 { "+" } else { "-" },
                ja.sign
            ),
        });
    }
    Ok(())
}

/// How an actuator's control relates to its joint: for a servo (force = gain * ctrl +
/// bias0 + bias1 * length) the target is where the force is zero.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Servo {
    affine: Option<[f64; 4]>,
}

impl Servo {
    pub fn of(m: &Model, a: usize) -> Servo {
        Servo {
            affine: m.actuator_affine(a),
        }
    }

    /// A position servo: its control is its joint's target (bias1 = -gain, no offset,
    /// gear 1).
    fn is_position(&self) -> bool {
        matches!(self.affine, Some([g, b0, b1, gear]) if g > 0.0 && b0 == 0.0 && b1 == -g && gear == 1.0)
    }

    /// Control units per unit of joint target: 1 for a position servo, `-bias1 * gear /
    /// gain` for another affine servo, 1 for anything else (its control is stepped as is).
    pub fn per_target(&self) -> f64 {
        match self.affine {
            _ if self.is_position() => 1.0,
            Some([g, _, b1, gear]) if g != 0.0 && b1 * gear < 0.0 => -b1 * gear / g,
            _ => 1.0,
        }
    }

    /// The control that holds the joint at `q` against the generalised force `bias`
    /// (gravity, from `qfrc_bias`): for a servo, `(bias / gear - bias0 - bias1 * gear * q)
    /// / gain`; `q` itself for an actuator that is not an affine servo.
    pub fn hold(&self, q: f64, bias: f64) -> f64 {
        match self.affine {
            Some([g, b0, b1, gear]) if g != 0.0 && gear != 0.0 => {
                (bias / gear - b0 - b1 * gear * q) / g
            }
            _ => q,
        }
    }
}

/// The object's rest height above the table for a shape: half its height, plus a small
/// gap so it drops onto the table instead of starting in contact.
pub fn rest_height(table_z: f64, shape: &GeomShape) -> f64 {
    table_z + shape.half_height() + 0.0005
}

/// How an object body can be placed: by a free joint, or by three orthogonal slides
/// (plus any hinges, which stay at 0).
#[derive(Debug, Clone, PartialEq)]
pub enum ObjectJoints {
    Free(usize),
    Slides([usize; 3]),
}

/// The joints that place the body `b`, or what is wrong with them.
pub fn object_joints(m: &Model, b: usize) -> Result<ObjectJoints, String> {
    let joints: Vec<usize> = m.body_joints(b).collect();
    let of = |t: JointType| joints.iter().copied().filter(move |&j| m.jnt_type(j) == t);
    let free: Vec<usize> = of(JointType::Free).collect();
    let slides: Vec<usize> = of(JointType::Slide).collect();
    let names = |v: &[usize]| {
        v.iter()
            .map(|&j| format!("`{}`", m.name(ObjKind::Joint, j).unwrap_or_default()))
            .collect::<Vec<_>>()
            .join(", ")
    };
    if joints.is_empty() {
        return Err("has no joints: the object needs a free joint or three slides".into());
    }
    if free.len() == 1 && joints.len() == 1 {
        return Ok(ObjectJoints::Free(free[0]));
    }
    if !free.is_empty() || of(JointType::Ball).next().is_some() {
        return Err(format!(
            "mixes a free or ball joint with others ({}): the object needs a free joint or three slides",
            names(&joints)
        ));
    }
    if slides.len() != 3 {
        return Err(format!(
            "has {} slide joint(s) ({}): the object needs three, along three orthogonal axes",
            slides.len(),
            names(&slides)
        ));
    }
    let ax: Vec<[f64; 3]> = slides.iter().map(|&j| m.jnt_axis(j)).collect();
    let dot = |a: [f64; 3], b: [f64; 3]| a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
    for (i, k) in [(0, 1), (0, 2), (1, 2)] {
        if dot(ax[i], ax[k]).abs() > 1e-6 {
            return Err(format!(
                "has slides {} whose axes are not orthogonal",
                names(&[slides[i], slides[k]])
            ));
        }
    }
    Ok(ObjectJoints::Slides([slides[0], slides[1], slides[2]]))
}

/// A geom that can be a table: a box or a plane that collides.
pub fn is_table_geom(m: &Model, g: usize) -> bool {
    m.geom_collides(g)
        && (m.geom_is_plane(g)
            || matches!(m.geom_shape(g), Some(crate::mujoco::GeomShape::Box { .. })))
}
