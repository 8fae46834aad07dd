//! A hand description (`models/*.hand.yaml`): fingers -> joints, actuators, touch sensors,
//! and each finger's graft neighbour with the name map used by network surgery.
//!
//! Loading checks every name against the MJCF model and reports all that do not exist.
use crate::mujoco::{Model, ObjKind};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct JointActuator {
    pub joint: String,
    pub actuator: String,
}

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Arm {
    pub z: JointActuator,
    pub x: JointActuator,
    pub y: JointActuator,
}

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ObjectNames {
    pub body: String,
    pub geom: String,
    pub joint: String,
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
    pub task: crate::env::task::Task,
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
        let model = Model::from_xml_path(&hand.model_path).map_err(|source| HandError::Model {
            path: p.clone(),
            model: hand.model_path.display().to_string(),
            source,
        })?;
        hand.check_against(&model)?;
        Ok(hand)
    }

    pub fn name(&self) -> &str {
        &self.spec.name
    }

    pub fn load_model(&self) -> Result<Model, HandError> {
        Model::from_xml_path(&self.model_path).map_err(|source| HandError::Model {
            path: self.path.display().to_string(),
            model: self.model_path.display().to_string(),
            source,
        })
    }

    /// Every name in the spec resolves in `model`; the neighbour maps are consistent.
    pub fn check_against(&self, model: &Model) -> Result<(), HandError> {
        let s = &self.spec;
        let mut missing = Vec::new();
        let mut want = |kind: ObjKind, name: &str, what: String| {
            if model.id(kind, name).is_err() {
                missing.push(format!("{kind} `{name}` ({what})"));
            }
        };
        for (axis, ja) in [("z", &s.arm.z), ("x", &s.arm.x), ("y", &s.arm.y)] {
            want(ObjKind::Joint, &ja.joint, format!("arm.{axis}.joint"));
            want(
                ObjKind::Actuator,
                &ja.actuator,
                format!("arm.{axis}.actuator"),
            );
        }
        want(ObjKind::Body, &s.object.body, "object.body".into());
        want(ObjKind::Geom, &s.object.geom, "object.geom".into());
        want(ObjKind::Joint, &s.object.joint, "object.joint".into());
        for t in &s.other_touch {
            want(ObjKind::Sensor, t, "other_touch".into());
        }
        for a in &s.check.close {
            want(ObjKind::Actuator, a, "check.close".into());
        }
        for j in s.preshape.keys() {
            want(ObjKind::Joint, j, "preshape".into());
        }
        for (name, f) in s.fingers.iter() {
            for j in &f.joints {
                want(ObjKind::Joint, j, format!("fingers.{name}.joints"));
            }
            for a in &f.actuators {
                want(ObjKind::Actuator, a, format!("fingers.{name}.actuators"));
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
