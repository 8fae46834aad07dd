//! What a hand file's names stand for, checked against its model: every name resolves,
//! arm and finger actuators drive their own joints, touch sensors are touch sensors, the
//! object's joints can place it; the neighbour maps are consistent.
use super::placement::{is_table_geom, object_joints};
use super::spec::{Hand, HandError};
use crate::mujoco::{JointType, Model, ObjKind};

impl Hand {
    /// Every name in the spec resolves in `model`, and means what its key says: arm and
    /// finger actuators drive their own joints, touch sensors are touch sensors, the
    /// object's joints can place it; the neighbour maps are consistent.
    pub fn check_against(&self, model: &Model) -> Result<(), HandError> {
        let s = &self.spec;
        let mut missing = Vec::new();
        let mut want = |kind: ObjKind, name: &str, what: String| {
            if model.id(kind, name).is_err() {
                missing.push(format!("{kind} `{name}` ({what})"));
            }
        };
        for (axis, ja, _) in s.arm.axes() {
            want(ObjKind::Joint, &ja.joint, format!("arm.{axis}.joint"));
            want(
                ObjKind::Actuator,
                &ja.actuator,
                format!("arm.{axis}.actuator"),
            );
        }
        want(ObjKind::Body, &s.object.body, "object.body".into());
        want(ObjKind::Geom, &s.object.geom, "object.geom".into());
        if let Some(j) = &s.object.joint {
            want(ObjKind::Joint, j, "object.joint".into());
        }
        if let Some(t) = &s.table {
            if let Some(g) = &t.geom {
                want(ObjKind::Geom, g, "table.geom".into());
            }
            if let Some(b) = &t.body {
                want(ObjKind::Body, b, "table.body".into());
            }
        }
        for t in &s.other_touch {
            want(ObjKind::Sensor, t, "other_touch".into());
        }
        for (name, members) in s.synergies.iter() {
            for (a, _) in members.iter() {
                want(ObjKind::Actuator, a, format!("synergies.{name}"));
            }
        }
        let is_synergy = |a: &str| s.synergies.get(a).is_some();
        for (i, c) in s.check.all().iter().enumerate() {
            let key = if i == 0 {
                "check.close".to_string()
            } else {
                format!("check.also[{}].close", i - 1)
            };
            for a in &c.close {
                if !is_synergy(a) {
                    want(ObjKind::Actuator, a, key.clone());
                }
            }
        }
        for j in s.preshape.keys() {
            want(ObjKind::Joint, j, "preshape".into());
        }
        for (name, f) in s.fingers.iter() {
            for j in &f.joints {
                want(ObjKind::Joint, j, format!("fingers.{name}.joints"));
            }
            for a in &f.actuators {
                if !is_synergy(a) {
                    want(ObjKind::Actuator, a, format!("fingers.{name}.actuators"));
                }
            }
            for t in &f.touch {
                want(ObjKind::Sensor, t, format!("fingers.{name}.touch"));
            }
            want(ObjKind::Sensor, &f.distal, format!("fingers.{name}.distal"));
        }
        if !missing.is_empty() {
            return Err(HandError::MissingNames {
                path: self.path.display().to_string(),
                model: self.model_path.display().to_string(),
                missing,
            });
        }
        let bad = self.meaning_problems(model);
        if !bad.is_empty() {
            return Err(HandError::Invalid {
                path: self.path.display().to_string(),
                message: if bad.len() == 1 {
                    bad[0].clone()
                } else {
                    format!(
                        "{} problems:\n{}",
                        bad.len(),
                        bad.iter()
                            .map(|m| format!("  - {m}"))
                            .collect::<Vec<_>>()
                            .join("\n")
                    )
                },
            });
        }
        let invalid = |message: String| HandError::Invalid {
            path: self.path.display().to_string(),
            message,
        };
        for (name, f) in s.fingers.iter() {
            if !f.touch.contains(&f.distal) {
                return Err(invalid(format!(
                    "fingers.{name}.distal `{}` is not one of the finger's touch sensors",
                    f.distal
                )));
            }
            if let Some(n) = &f.neighbour {
                let Some(nf) = s.fingers.get(&n.finger) else {
                    return Err(invalid(format!(
                        "fingers.{name}.neighbour.finger: unknown finger `{}`",
                        n.finger
                    )));
                };
                let own: Vec<&String> = f
                    .joints
                    .iter()
                    .chain(&f.actuators)
                    .chain(&f.touch)
                    .collect();
                let theirs: Vec<&String> = nf
                    .joints
                    .iter()
                    .chain(&nf.actuators)
                    .chain(&nf.touch)
                    .collect();
                for (new, old) in &n.map {
                    if !own.contains(&new) {
                        return Err(invalid(format!(
                            "fingers.{name}.neighbour.map: `{new}` is not a joint, actuator or sensor of `{name}`"
                        )));
                    }
                    if !theirs.contains(&old) {
                        return Err(invalid(format!(
                            "fingers.{name}.neighbour.map: `{old}` is not a joint, actuator or sensor of `{}`",
                            n.finger
                        )));
                    }
                }
            }
        }
        Ok(())
    }

    /// What the names stand for, once they all resolve: each problem names the key and
    /// the MJCF name.
    fn meaning_problems(&self, m: &Model) -> Vec<String> {
        let s = &self.spec;
        let mut bad = Vec::new();
        let id = |kind, name: &str| m.id(kind, name).expect("checked above");
        let joint_name = |j: usize| m.name(ObjKind::Joint, j).unwrap_or_else(|| format!("#{j}"));
        // An actuator with a joint transmission must drive one of `joints`.
        let drives = |key: &str, actuator: &str, joints: &[String], bad: &mut Vec<String>| {
            let a = id(ObjKind::Actuator, actuator);
            if let Some(j) = m.actuator_joint(a) {
                let jn = joint_name(j);
                if !joints.contains(&jn) {
                    bad.push(format!(
                        "{key}: actuator `{actuator}` drives joint `{jn}`, which is not {}",
                        match joints {
                            [one] => format!("`{one}`"),
                            _ => format!("one of the finger's joints [{}]", joints.join(", ")),
                        }
                    ));
                }
            }
        };
        for (axis, ja, _) in s.arm.axes() {
            let j = id(ObjKind::Joint, &ja.joint);
            if m.jnt_type(j) != JointType::Slide {
                bad.push(format!(
                    "arm.{axis}.joint: joint `{}` is a {} joint; the arm moves on slides",
                    ja.joint,
                    m.jnt_type(j)
                ));
            }
            drives(
                &format!("arm.{axis}.actuator"),
                &ja.actuator,
                std::slice::from_ref(&ja.joint),
                &mut bad,
            );
            if ja.sign != 1.0 && ja.sign != -1.0 {
                bad.push(format!(
                    "arm.{axis}.sign: must be 1 or -1 (got {})",
                    ja.sign
                ));
            }
        }
        for (name, members) in s.synergies.iter() {
            if m.id(ObjKind::Actuator, name).is_ok() {
                bad.push(format!(
                    "synergies.{name}: the model has an actuator of that name; give the synergy another"
                ));
            }
            if members.is_empty() {
                bad.push(format!("synergies.{name}: lists no actuators"));
            }
            for (a, w) in members.iter() {
                if !(w.is_finite() && *w != 0.0 && w.abs() <= 10.0) {
                    bad.push(format!(
                        "synergies.{name}.{a}: the weight must be a non-zero number in [-10, 10] (got {w})"
                    ));
                }
            }
        }
        for (name, f) in s.fingers.iter() {
            for j in &f.joints {
                let t = m.jnt_type(id(ObjKind::Joint, j));
                if !matches!(t, JointType::Hinge | JointType::Slide) {
                    bad.push(format!(
                        "fingers.{name}.joints: joint `{j}` is a {t} joint; a finger's joints are hinges or slides"
                    ));
                }
            }
            for action in &f.actuators {
                let key = if s.synergies.get(action).is_some() {
                    format!("fingers.{name}.actuators (synergy `{action}`)")
                } else {
                    format!("fingers.{name}.actuators")
                };
                for (a, _) in self.action_members(action) {
                    drives(&key, &a, &f.joints, &mut bad);
                }
            }
            for t in f.touch.iter().chain([&f.distal]) {
                if !m.sensor_is_touch(id(ObjKind::Sensor, t)) {
                    bad.push(format!(
                        "fingers.{name}.touch: sensor `{t}` is not a touch sensor"
                    ));
                }
            }
        }
        for t in &s.other_touch {
            if !m.sensor_is_touch(id(ObjKind::Sensor, t)) {
                bad.push(format!("other_touch: sensor `{t}` is not a touch sensor"));
            }
        }
        let body = id(ObjKind::Body, &s.object.body);
        let geom = id(ObjKind::Geom, &s.object.geom);
        if m.geom_bodyid(geom) != body || m.body_geoms(body).len() != 1 {
            bad.push(format!(
                "object.geom: geom `{}` must be the only geom of body `{}` (its mass and inertia follow the episode's shape)",
                s.object.geom, s.object.body
            ));
        }
        if m.geom_shape(geom).is_none() {
            bad.push(format!(
                "object.geom: geom `{}` is not a sphere, box, ellipsoid, cylinder or capsule",
                s.object.geom
            ));
        }
        if let Some(j) = &s.object.joint {
            let jid = id(ObjKind::Joint, j);
            if m.jnt_bodyid(jid) != body {
                bad.push(format!(
                    "object.joint: joint `{j}` is not a joint of body `{}`",
                    s.object.body
                ));
            } else if m.jnt_type(jid) != JointType::Free {
                bad.push(format!(
                    "object.joint: joint `{j}` is a {} joint, not a free joint; leave `joint` out to place the object with its body's joints",
                    m.jnt_type(jid)
                ));
            }
        } else if let Err(e) = object_joints(m, body) {
            bad.push(format!("object.body: body `{}` {e}", s.object.body));
        }
        if let Some(t) = &s.table {
            match (&t.geom, &t.body) {
                (Some(_), Some(_)) | (None, None) => {
                    bad.push("table: give exactly one of `geom` and `body`".to_string())
                }
                (Some(g), None) => {
                    let gid = id(ObjKind::Geom, g);
                    if !is_table_geom(m, gid) {
                        bad.push(format!("table.geom: geom `{g}` is not a box or a plane"));
                    }
                }
                (None, Some(b)) => {
                    let bid = id(ObjKind::Body, b);
                    if !m.body_geoms(bid).any(|g| is_table_geom(m, g)) {
                        bad.push(format!("table.body: body `{b}` has no box or plane geom"));
                    }
                }
            }
        }
        bad
    }
}
