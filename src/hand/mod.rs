//! A hand description (`models/*.hand.yaml`): fingers -> joints, actions (actuators or
//! synergies) and touch sensors, the arm's axes with their signs, the object body, the
//! table, and each finger's graft neighbour with the name map used by network surgery.
//!
//! Loading checks every name against the MJCF model and reports all that do not exist,
//! then checks what the names stand for (an actuator drives a joint of its finger, a touch
//! sensor is a touch sensor, an arm slide moves the hand along its axis, ...): every
//! error names the hand file, the key and the MJCF name.
mod check;
pub mod indexmap_lite;
pub mod placement;
mod spec;

pub use placement::{is_table_geom, object_joints, ObjectJoints};
use serde::{Deserialize, Serialize};
pub use spec::*;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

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
        placement::check_arm_axes(&hand, &data)?;
        placement::Placement::new(&hand, &data)?;
        Ok(hand)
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
            if self.spec.observe_arm_target {
                inputs.push("arm:z_target".to_string());
            }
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
