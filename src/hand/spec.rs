//! The hand file's types as written (`models/*.hand.yaml`), the loaded [`Hand`], and
//! the errors that name the hand file, key and MJCF name.
use super::indexmap_lite;
use crate::mujoco::{Model, ObjKind};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::PathBuf;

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
    /// Also observe the arm's z target (its actuator's control, input `arm:z_target`),
    /// for an arm whose servo follows a step many agent steps late: the position alone
    /// does not tell a hand at rest from one passing on its way to its target.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub observe_arm_target: bool,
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
    /// Default size per object shape (see `task::ObjectSpec` for the meaning).
    pub object_sizes: BTreeMap<crate::task::Shape, Vec<f64>>,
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
    pub task: crate::task::Task,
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
    pub task: Option<crate::task::Task>,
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

impl Hand {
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
}
