//! A hand description (`models/*.hand.yaml`): fingers -> joints, actions (actuators or
//! synergies) and touch sensors, the arm's axes with their signs, the object body, the
//! table, and each finger's graft neighbour with the name map used by network surgery.
//!
//! Loading checks every name against the MJCF model and reports all that do not exist,
//! then checks what the names stand for (an actuator drives a joint of its finger, a touch
//! sensor is a touch sensor, an arm slide moves the hand along its axis, ...): every
//! error names the hand file, the key and the MJCF name.
use crate::mujoco::{JointType, Model, ObjKind};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// One arm axis: a slide joint and the actuator that drives it.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct JointActuator {
    pub joint: String,
    pub actuator: String,
    /// `1` when the joint's + direction moves the hand along the world's + axis (z: up),
    /// `-1` when it moves it the other way. Checked against the model at load.
    #[serde(default = "plus_one", skip_serializing_if = "is_plus_one")]
    pub sign: f64,
}

fn plus_one() -> f64 {
    1.0
}

fn is_plus_one(v: &f64) -> bool {
    *v == 1.0
}

/// The slides that move the hand: `z` (up and down: the `arm:z` input and the arm's
/// action), `x` and `y` (horizontal: moved only by shaking).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Arm {
    pub z: JointActuator,
    pub x: JointActuator,
    pub y: JointActuator,
}

impl Arm {
    /// (key, axis, world unit vector) for each axis.
    pub fn axes(&self) -> [(&'static str, &JointActuator, [f64; 3]); 3] {
        [
            ("z", &self.z, [0.0, 0.0, 1.0]),
            ("x", &self.x, [1.0, 0.0, 0.0]),
            ("y", &self.y, [0.0, 1.0, 0.0]),
        ]
    }
}

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ObjectNames {
    /// The object's body: its world position is the object's position.
    pub body: String,
    /// The geom whose shape and size each episode's object sets (the body's only geom).
    pub geom: String,
    /// A free joint of the body. Without it, the body's own joints are used: a free
    /// joint, or three orthogonal slides (and any hinges, reset to 0 each episode).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub joint: Option<String>,
}

/// Where the table is: a geom, or every geom of a body (boxes and planes). Its top is
/// where the object is placed. Without `table:`, the table is the highest top of a static
/// box or plane under the object.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct TableNames {
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub geom: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub body: Option<String>,
}

/// What each episode starts the actuators' controls at.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum StartControl {
    /// Each control is its joint's start position (position servos: `<position>`, or a
    /// `general` actuator whose bias is minus its gain): the joint's target.
    #[default]
    Target,
    /// Each control holds its joint at its start position against gravity, from the
    /// actuator's affine gain and bias (`general` servos that are springs with a load,
    /// such as ADROIT's arm: its control 0.1 holds the arm at the bottom of its range).
    Hold,
}

impl StartControl {
    fn is_target(&self) -> bool {
        *self == StartControl::Target
    }
}

/// What an action's target is kept within.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TargetRange {
    /// The actuator's control range.
    #[default]
    Control,
    /// Also the joint's range (its limits, converted to controls the way the episode's
    /// start controls are): pressing on past a limit does not move a target the
    /// observation cannot see, so as many `+` as `-` undo it.
    Joint,
}

impl TargetRange {
    fn is_control(&self) -> bool {
        *self == TargetRange::Control
    }
}

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Neighbour {
    /// The finger whose weights a graft copies.
    pub finger: String,
    /// New name -> neighbour's name, for joints, actuators and touch sensors. Names of the
    /// new finger that are not in the map start from zeros when grafted.
    pub map: BTreeMap<String, String>,
}

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Finger {
    pub joints: Vec<String>,
    /// The finger's actions: MJCF actuators, or synergies of the hand file (one action
    /// that moves several actuators together). Each is one group of outputs in a Layout.
    pub actuators: Vec<String>,
    pub touch: Vec<String>,
    /// The fingertip touch sensor (used by the `all_distal_touch` reward).
    pub distal: String,
    #[serde(default)]
    pub neighbour: Option<Neighbour>,
}

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct HandSpec {
    pub name: String,
    /// MJCF file, relative to the hand yaml.
    pub model: String,
    pub arm: Arm,
    pub object: ObjectNames,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub table: Option<TableNames>,
    /// How to get the MJCF when it is not in the repository (a command), for the error
    /// a missing model file gives.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fetch: Option<String>,
    #[serde(default, skip_serializing_if = "StartControl::is_target")]
    pub start_control: StartControl,
    #[serde(default, skip_serializing_if = "TargetRange::is_control")]
    pub target_range: TargetRange,
    /// Synergy name -> (actuator -> weight): one action that changes every listed
    /// actuator's target by `weight` steps at once. A finger lists it among its
    /// `actuators` like an actuator.
    #[serde(default, skip_serializing_if = "indexmap_lite::OrderedMap::is_empty")]
    pub synergies: indexmap_lite::OrderedMap<indexmap_lite::OrderedMap<f64>>,
    #[serde(default)]
    pub other_touch: Vec<String>,
    /// Joint name -> initial angle (and actuator target) at each episode start.
    #[serde(default)]
    pub preshape: BTreeMap<String, f64>,
    pub joint_step: f64,
    pub arm_step: f64,
    /// Default size per object shape (see `env::task::ObjectSpec` for the meaning).
    pub object_sizes: BTreeMap<crate::env::task::Shape, Vec<f64>>,
    /// Object density (kg/m^3) unless the task says otherwise.
    pub object_density: f64,
    /// A scripted open-loop check that proves the task is physically solvable.
    pub check: ScriptedCheck,
    /// Finger name -> finger. Kept in file order (the Layout order).
    pub fingers: indexmap_lite::OrderedMap<Finger>,
}

/// `curriculum env check`'s scripted lift: with `fingers` enabled on `task`, step the arm's
/// `-` op for `descend_steps` steps, then the `+` op of each `close` actuator in turn for
/// `close_steps` steps, then raise the arm.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ScriptedCheck {
    pub fingers: Vec<String>,
    pub close: Vec<String>,
    pub close_steps: usize,
    /// Arm `-` steps before closing (0: close where the episode starts).
    #[serde(default)]
    pub descend_steps: usize,
    #[serde(default)]
    pub task: crate::env::Task,
    /// More scripted lifts `env check` runs after this one (e.g. with another finger):
    /// each key left out is this check's.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub also: Vec<CheckVariant>,
}

/// A further scripted lift: the keys it gives replace the main check's.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct CheckVariant {
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fingers: Option<Vec<String>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub close: Option<Vec<String>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub close_steps: Option<usize>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub descend_steps: Option<usize>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub task: Option<crate::env::Task>,
}

impl ScriptedCheck {
    /// This check and each of its `also` variants, every one complete.
    pub fn all(&self) -> Vec<ScriptedCheck> {
        let mut out = vec![ScriptedCheck {
            also: Vec::new(),
            ..self.clone()
        }];
        for v in &self.also {
            out.push(ScriptedCheck {
                fingers: v.fingers.clone().unwrap_or_else(|| self.fingers.clone()),
                close: v.close.clone().unwrap_or_else(|| self.close.clone()),
                close_steps: v.close_steps.unwrap_or(self.close_steps),
                descend_steps: v.descend_steps.unwrap_or(self.descend_steps),
                task: v.task.clone().unwrap_or_else(|| self.task.clone()),
                also: Vec::new(),
            });
        }
        out
    }
}

/// A loaded, validated hand.
#[derive(Debug, Clone)]
pub struct Hand {
    pub spec: HandSpec,
    /// The hand yaml's path.
    pub path: PathBuf,
    /// The MJCF path (resolved).
    pub model_path: PathBuf,
}

#[derive(Debug, thiserror::Error)]
pub enum HandError {
    #[error("hand file {path}: {message}")]
    Read { path: String, message: String },
    #[error("hand file {path}: {message}")]
    Parse { path: String, message: String },
    #[error("hand file {path}: model {model}: {source}")]
    Model {
        path: String,
        model: String,
        source: crate::mujoco::MjError,
    },
    #[error("hand file {path}: model {model} is not there: it is fetched at set-up, not kept in the repository; run `{fetch}`")]
    NotFetched {
        path: String,
        model: String,
        fetch: String,
    },
    #[error("hand file {path}: names not found in {model}:\n{}", missing.iter().map(|m| format!("  - {m}")).collect::<Vec<_>>().join("\n"))]
    MissingNames {
        path: String,
        model: String,
        missing: Vec<String>,
    },
    #[error("hand file {path}: {message}")]
    Invalid { path: String, message: String },
    #[error("unknown finger `{finger}` for hand `{hand}` (fingers: {known})")]
    UnknownFinger {
        hand: String,
        finger: String,
        known: String,
    },
    #[error("unknown hand `{name}`: no file {path}")]
    UnknownHand { name: String, path: String },
    #[error("unknown hand `{name}`: a hand is named by a plain name (letters, digits, `_`, `-`), such as `mpl` or `gripper`")]
    BadHandName { name: String },
}

/// Normalise a user-given finger name: `middle_finger` = `middle`.
pub fn normalise_finger(name: &str) -> &str {
    name.strip_suffix("_finger").unwrap_or(name)
}

/// The folder with the shipped models: `$CURRICULUM_MODELS`, else `./models`, else the
/// crate's own `models/` (so the binary works from any directory of a checkout).
pub fn models_dir() -> PathBuf {
    if let Ok(p) = std::env::var("CURRICULUM_MODELS") {
        return PathBuf::from(p);
    }
    let local = PathBuf::from("models");
    if local.join("mpl.hand.yaml").exists() {
        return local;
    }
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("models")
}

impl Hand {
    /// Load a hand by name (`mpl`, `gripper`) from `models_dir()`.
    pub fn by_name(name: &str) -> Result<Hand, HandError> {
        // Only plain names: a name from a file (a checkpoint's metadata) must not reach
        // outside models/.
        let plain = !name.is_empty()
            && name.len() <= 64
            && name
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-');
        let path = models_dir().join(format!("{name}.hand.yaml"));
        if !plain {
            return Err(HandError::BadHandName {
                name: name.escape_debug().to_string(),
            });
        }
        if !path.exists() {
            return Err(HandError::UnknownHand {
                name: name.to_string(),
                path: path.display().to_string(),
            });
        }
        Hand::load(&path)
    }

    /// Parse the yaml and check every name against the MJCF model.
    pub fn load(path: &Path) -> Result<Hand, HandError> {
        let p = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|e| HandError::Read {
            path: p.clone(),
            message: e.to_string(),
        })?;
        let spec: HandSpec = serde_yaml::from_str(&text).map_err(|e| HandError::Parse {
            path: p.clone(),
            message: e.to_string(),
        })?;
        let model_path = path.parent().unwrap_or(Path::new(".")).join(&spec.model);
        let hand = Hand {
            spec,
            path: path.to_path_buf(),
            model_path,
        };
        let model = hand.load_model()?;
        hand.check_against(&model)?;
        // What needs the model's kinematics: the arm's axes, the object's joints, the table.
        let mut data = crate::mujoco::Data::new(std::sync::Arc::new(model)).map_err(|source| {
            HandError::Model {
                path: p.clone(),
                model: hand.model_path.display().to_string(),
                source,
            }
        })?;
        data.forward().map_err(|source| HandError::Model {
            path: p.clone(),
            model: hand.model_path.display().to_string(),
            source,
        })?;
        crate::env::placement::check_arm_axes(&hand, &data)?;
        crate::env::placement::Placement::new(&hand, &data)?;
        Ok(hand)
    }

    pub fn name(&self) -> &str {
        &self.spec.name
    }

    pub fn load_model(&self) -> Result<Model, HandError> {
        Model::from_xml_path(&self.model_path).map_err(|source| match (&source, &self.spec.fetch) {
            (crate::mujoco::MjError::MissingFile { .. }, Some(fetch)) => HandError::NotFetched {
                path: self.path.display().to_string(),
                model: self.model_path.display().to_string(),
                fetch: fetch.clone(),
            },
            _ => HandError::Model {
                path: self.path.display().to_string(),
                model: self.model_path.display().to_string(),
                source,
            },
        })
    }

    /// The arm heights the arm's z slide can start at: its range, times its sign.
    pub fn arm_height_range(&self, m: &Model) -> Result<[f64; 2], HandError> {
        let j = m
            .id(ObjKind::Joint, &self.spec.arm.z.joint)
            .map_err(|e| HandError::Invalid {
                path: self.path.display().to_string(),
                message: format!("arm.z.joint: {e}"),
            })?;
        let [lo, hi] = m.jnt_range(j);
        Ok(if self.spec.arm.z.sign < 0.0 {
            [-hi, -lo]
        } else {
            [lo, hi]
        })
    }

    /// The MJCF actuators an action moves, with their weights: a synergy's members, or
    /// the actuator itself (weight 1).
    pub fn action_members(&self, action: &str) -> Vec<(String, f64)> {
        match self.spec.synergies.get(action) {
            Some(m) => m.iter().map(|(a, w)| (a.clone(), *w)).collect(),
            None => vec![(action.to_string(), 1.0)],
        }
    }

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

    /// Look up a finger by user-given name (`middle_finger` = `middle`).
    pub fn finger(&self, name: &str) -> Result<(&str, &Finger), HandError> {
        let n = normalise_finger(name);
        self.spec
            .fingers
            .get_key_value(n)
            .map(|(k, f)| (k.as_str(), f))
            .ok_or_else(|| HandError::UnknownFinger {
                hand: self.spec.name.clone(),
                finger: name.to_string(),
                known: self
                    .spec
                    .fingers
                    .keys()
                    .cloned()
                    .collect::<Vec<_>>()
                    .join(", "),
            })
    }

    /// Normalise and check a list of finger names; returns them in the hand's order.
    pub fn resolve_fingers(&self, names: &[String]) -> Result<Vec<String>, HandError> {
        let mut chosen = std::collections::HashSet::new();
        for n in names {
            let (k, _) = self.finger(n)?;
            chosen.insert(k.to_string());
        }
        Ok(self
            .spec
            .fingers
            .keys()
            .filter(|k| chosen.contains(*k))
            .cloned()
            .collect())
    }

    /// The observation/action layout for these fingers (in hand order).
    pub fn layout(
        &self,
        fingers: &[String],
        obs: &ObsOptions,
        ops: usize,
    ) -> Result<crate::layout::Layout, HandError> {
        let fingers = self.resolve_fingers(fingers)?;
        let mut inputs = Vec::new();
        if !obs.touch_only {
            for f in &fingers {
                for j in &self.spec.fingers.get(f).expect("resolved").joints {
                    inputs.push(format!("joint:{j}"));
                }
            }
            inputs.push("arm:z".to_string());
        }
        for f in &fingers {
            for t in &self.spec.fingers.get(f).expect("resolved").touch {
                inputs.push(format!("touch:{t}"));
            }
        }
        let mut actuators: Vec<String> = Vec::new();
        for f in &fingers {
            actuators.extend(
                self.spec
                    .fingers
                    .get(f)
                    .expect("resolved")
                    .actuators
                    .iter()
                    .cloned(),
            );
        }
        actuators.push(self.spec.arm.z.actuator.clone());
        crate::layout::Layout::new(inputs, &actuators, ops).map_err(|e| HandError::Invalid {
            path: self.path.display().to_string(),
            message: e.to_string(),
        })
    }

    /// Layout-level neighbour map for grafting `finger`: new input/output name -> the
    /// neighbour's. Only names whose neighbour counterpart exists are included.
    pub fn graft_map(&self, finger: &str) -> Result<(String, BTreeMap<String, String>), HandError> {
        let (fname, f) = self.finger(finger)?;
        let n = f.neighbour.as_ref().ok_or_else(|| HandError::Invalid {
            path: self.path.display().to_string(),
            message: format!("finger `{fname}` has no graft neighbour"),
        })?;
        let mut map = BTreeMap::new();
        for (new, old) in &n.map {
            if f.joints.contains(new) {
                map.insert(format!("joint:{new}"), format!("joint:{old}"));
            } else if f.touch.contains(new) {
                map.insert(format!("touch:{new}"), format!("touch:{old}"));
            } else if f.actuators.contains(new) {
                for op in ["-", "0", "+"] {
                    map.insert(format!("{new}:{op}"), format!("{old}:{op}"));
                }
            }
        }
        Ok((n.finger.clone(), map))
    }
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

/// Observation options that change the Layout.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct ObsOptions {
    /// Only touch values: no joint positions, no arm height.
    pub touch_only: bool,
}

/// A tiny insertion-ordered map for yaml maps whose order matters (finger order).
pub mod indexmap_lite {
    use serde::de::{MapAccess, Visitor};
    use serde::{Deserialize, Deserializer, Serialize, Serializer};
    use std::fmt;

    #[derive(Debug, Clone, PartialEq)]
    pub struct OrderedMap<V>(pub Vec<(String, V)>);

    impl<V> Default for OrderedMap<V> {
        fn default() -> Self {
            OrderedMap(Vec::new())
        }
    }

    impl<V> OrderedMap<V> {
        pub fn get(&self, k: &str) -> Option<&V> {
            self.0.iter().find(|(kk, _)| kk == k).map(|(_, v)| v)
        }
        pub fn get_key_value(&self, k: &str) -> Option<(&String, &V)> {
            self.0.iter().find(|(kk, _)| kk == k).map(|(k, v)| (k, v))
        }
        pub fn keys(&self) -> impl Iterator<Item = &String> {
            self.0.iter().map(|(k, _)| k)
        }
        pub fn iter(&self) -> impl Iterator<Item = (&String, &V)> {
            self.0.iter().map(|(k, v)| (k, v))
        }
        pub fn len(&self) -> usize {
            self.0.len()
        }
        pub fn is_empty(&self) -> bool {
            self.0.is_empty()
        }
    }

    impl<V: Serialize> Serialize for OrderedMap<V> {
        fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
            use serde::ser::SerializeMap;
            let mut m = s.serialize_map(Some(self.0.len()))?;
            for (k, v) in &self.0 {
                m.serialize_entry(k, v)?;
            }
            m.end()
        }
    }

    impl<'de, V: Deserialize<'de>> Deserialize<'de> for OrderedMap<V> {
        fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
            struct V2<V>(std::marker::PhantomData<V>);
            impl<'de, V: Deserialize<'de>> Visitor<'de> for V2<V> {
                type Value = OrderedMap<V>;
                fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                    f.write_str("a map")
                }
                fn visit_map<A: MapAccess<'de>>(self, mut a: A) -> Result<Self::Value, A::Error> {
                    let mut out = Vec::new();
                    while let Some((k, v)) = a.next_entry::<String, V>()? {
                        if out.iter().any(|(kk, _): &(String, V)| *kk == k) {
                            return Err(serde::de::Error::custom(format!("duplicate key `{k}`")));
                        }
                        out.push((k, v));
                    }
                    Ok(OrderedMap(out))
                }
            }
            d.deserialize_map(V2(std::marker::PhantomData))
        }
    }
}
