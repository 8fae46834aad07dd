//! The curriculum file's types: the serde view of the file as written, and the validated
//! [`Curriculum`] with its resolved [`Stage`]s.
use super::super::run_id::RunId;
use crate::agent::config::AgentConfig;
use crate::hand::Hand;
use crate::surgery::Init;
use crate::task::Task;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::collections::BTreeSet;
use std::path::PathBuf;

/// `until`: stop once the success rate over the last `window` training episodes reaches
/// `success_rate`, or once a periodic greedy evaluation (`train.eval`) reaches
/// `greedy_success`; with both, either one stops the stage.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Until {
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub success_rate: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub greedy_success: Option<f64>,
    #[serde(default = "default_window")]
    pub window: usize,
}

fn default_window() -> usize {
    100
}

/// `eval`: every `every` training episodes, run `episodes` greedy episodes (no learning,
/// the same episodes each time) and keep the best policy so far as `best.safetensors`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EvalSpec {
    pub every: u64,
    #[serde(default = "default_eval_episodes")]
    pub episodes: u64,
    /// Score an evaluation by its worst object (each shape must succeed), not the mean.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub per_object: bool,
    /// Evaluate with the object placed up to this far (m) from its spot: on a task with no
    /// randomness every greedy episode is the same trajectory, and this makes the
    /// evaluation ask for a grasp that survives small errors.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub placement_radius: Option<f64>,
}

fn default_eval_episodes() -> u64 {
    20
}

/// Which of a parent stage's checkpoints a child starts from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CheckpointChoice {
    /// `best.safetensors` (the best greedy evaluation) where the parent evaluates;
    /// `final.safetensors` otherwise.
    #[default]
    Best,
    Final,
}

impl CheckpointChoice {
    pub fn file(&self) -> &'static str {
        match self {
            CheckpointChoice::Best => "best.safetensors",
            CheckpointChoice::Final => "final.safetensors",
        }
    }
    pub fn name(&self) -> &'static str {
        match self {
            CheckpointChoice::Best => "best",
            CheckpointChoice::Final => "final",
        }
    }
}

/// `from: STAGE` or `from: {stage: STAGE, checkpoint: best | final}`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum FromRef {
    Stage(String),
    Ref(FromMap),
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FromMap {
    pub stage: String,
    #[serde(default)]
    pub checkpoint: Option<CheckpointChoice>,
}

impl FromRef {
    pub fn stage(&self) -> &String {
        match self {
            FromRef::Stage(s) => s,
            FromRef::Ref(m) => &m.stage,
        }
    }
    /// The checkpoint asked for, if the file names one.
    pub fn checkpoint(&self) -> Option<CheckpointChoice> {
        match self {
            FromRef::Stage(_) => None,
            FromRef::Ref(m) => m.checkpoint,
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Train {
    /// Episode budget.
    pub episodes: u64,
    /// Optional budget in agent steps (all envs); the stage ends at whichever comes first.
    #[serde(default)]
    pub steps: Option<u64>,
    #[serde(default)]
    pub until: Option<Until>,
    /// Write `latest.safetensors` every this many episodes.
    #[serde(default = "default_checkpoint_every")]
    pub checkpoint_every: u64,
    /// Envs stepped together (one batched forward pass to act for all).
    #[serde(default = "default_envs")]
    pub envs: usize,
    /// Threads stepping the envs.
    #[serde(default = "default_threads")]
    pub threads: usize,
    /// Periodic greedy evaluation and the best checkpoint.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub eval: Option<EvalSpec>,
}

fn default_checkpoint_every() -> u64 {
    100
}
fn default_envs() -> usize {
    2
}
fn default_threads() -> usize {
    2
}

/// `widen:` as `{0: 2048}` (hidden layer index -> new size).
pub type Widen = BTreeMap<usize, usize>;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GraftSpec {
    pub from: FromRef,
    #[serde(default)]
    pub add: Vec<String>,
    #[serde(default)]
    pub remove: Vec<String>,
    #[serde(default)]
    pub init: Init,
    #[serde(default)]
    pub widen: Widen,
}

/// A stage as written (agent/task still partial). Typed so that unknown keys and wrong
/// types are caught with their location.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StageSpec {
    #[serde(default)]
    pub from: Option<FromRef>,
    #[serde(default)]
    pub after: Vec<String>,
    #[serde(default)]
    pub fingers: Option<Vec<String>>,
    #[serde(default)]
    pub task: Option<Task>,
    #[serde(default)]
    pub agent: Option<AgentConfig>,
    #[serde(default)]
    pub train: Option<Train>,
    #[serde(default)]
    pub graft: Option<GraftSpec>,
    #[serde(default)]
    pub seed: Option<u64>,
    /// How each training episode's task is chosen (absent: the envs draw their own).
    #[serde(default)]
    pub sampler: Option<crate::sampler::SamplerSpec>,
}

#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Defaults {
    #[serde(default)]
    pub agent: Option<AgentConfig>,
    #[serde(default)]
    pub task: Option<Task>,
    #[serde(default)]
    pub fingers: Option<Vec<String>>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FileSpec {
    pub name: String,
    pub hand: String,
    #[serde(default)]
    pub seed: u64,
    /// Run every stage once per seed, under `seed-<n>/` (`seeds: [1, 2, 3]`).
    #[serde(default)]
    pub seeds: Option<Vec<u64>>,
    #[serde(default)]
    pub defaults: Defaults,
    /// Defaults for where the stages run (`run --executor slurm`); flags override them.
    /// Not part of any fingerprint: where a stage ran does not change what it is.
    #[serde(default)]
    pub executor: ExecutorSpec,
    pub stages: crate::hand::indexmap_lite::OrderedMap<StageSpec>,
}

/// `executor:` in a curriculum file.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ExecutorSpec {
    #[serde(default)]
    pub slurm: SlurmSpec,
}

/// `executor: {slurm: {...}}`: sbatch options for every stage run of the file.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SlurmSpec {
    /// `--partition`.
    #[serde(default)]
    pub partition: Option<String>,
    /// `--time`, in Slurm's form (`90`, `2:00:00`, `1-12:00:00`).
    #[serde(default)]
    pub time: Option<String>,
    /// `--cpus-per-task` (default: each stage's `threads`).
    #[serde(default)]
    pub cpus_per_task: Option<usize>,
    /// `--mem` (`4G`, `500M`).
    #[serde(default)]
    pub mem: Option<String>,
    /// More sbatch arguments, passed as they are (`[--qos=short, --account=lab]`).
    #[serde(default)]
    pub sbatch_args: Vec<String>,
}

/// A validated stage, ready to plan and run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Stage {
    pub name: String,
    /// Weights come from this stage's checkpoint `parent_checkpoint`.
    pub parent: Option<String>,
    /// Which of the parent's checkpoints (resolved: `best` only where the parent keeps one).
    pub parent_checkpoint: CheckpointChoice,
    /// Ordering-only dependencies.
    pub after: Vec<String>,
    /// Fingers the stage's network ends with.
    pub fingers: Vec<String>,
    /// Hidden sizes of the network the stage ends with (graft: after widening).
    pub hidden: Vec<usize>,
    /// Ops per actuator and touch-only: the other two things that shape the Layout.
    pub ops: usize,
    pub touch_only: bool,
    /// `task.scale_inputs` of the network's training (must match the parent's).
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub scale_inputs: bool,
    pub seed: u64,
    pub kind: StageKind,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
#[allow(clippy::large_enum_variant)] // a handful per curriculum
pub enum StageKind {
    Train {
        task: Task,
        agent: AgentConfig,
        train: Train,
        /// Set when the parent's fingers differ: the loader grafts (init copy).
        loader_graft: Option<LoaderGraft>,
        /// `sampler:` (not serialised when absent: a stage without one keeps its
        /// fingerprint).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        sampler: Option<crate::sampler::SamplerSpec>,
    },
    Graft(GraftSpec),
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LoaderGraft {
    pub add: Vec<String>,
    pub remove: Vec<String>,
}

/// A validated curriculum.
#[derive(Debug, Clone)]
pub struct Curriculum {
    pub name: String,
    pub path: PathBuf,
    pub hand: Hand,
    pub seed: u64,
    /// The file's `seeds:` list (empty when it gives one `seed:`).
    pub seeds: Vec<u64>,
    /// Which run of the file this is (a seed of several, a sweep trial): where its stages
    /// live (`paths::curriculum_dir`) and how they are named.
    pub run: RunId,
    /// In file order.
    pub stages: Vec<Stage>,
    /// Indices into `stages`, every stage after its dependencies (ties in file order).
    pub order: Vec<usize>,
    /// The file's `executor:` defaults.
    pub executor: ExecutorSpec,
}

impl Curriculum {
    pub fn stage(&self, name: &str) -> Option<&Stage> {
        self.stages.iter().find(|s| s.name == name)
    }
    /// The stage names in file order, joined with ", " (for messages).
    pub fn stage_names(&self) -> String {
        self.stages
            .iter()
            .map(|s| s.name.as_str())
            .collect::<Vec<_>>()
            .join(", ")
    }

    /// The stages, every one after its dependencies.
    pub fn in_order(&self) -> impl Iterator<Item = &Stage> {
        self.order.iter().map(|&i| &self.stages[i])
    }

    /// The stages `name`'s weights descend from, nearest first: its parent, the
    /// parent's parent, and so on (graft stages included; `after` is not a lineage).
    pub fn lineage(&self, name: &str) -> Vec<&Stage> {
        let mut out: Vec<&Stage> = Vec::new();
        let mut next = self.stage(name).and_then(|s| s.parent.as_deref());
        while let Some(p) = next {
            let Some(st) = self.stage(p) else { break };
            if out.iter().any(|s| s.name == st.name) {
                break; // validation refuses cycles; never loop on one
            }
            out.push(st);
            next = st.parent.as_deref();
        }
        out
    }

    /// Everything downstream of `name` (not including it).
    pub fn descendants(&self, name: &str) -> BTreeSet<String> {
        let mut out = BTreeSet::new();
        let mut todo = vec![name.to_string()];
        while let Some(n) = todo.pop() {
            for s in self.stages.iter().filter(|s| s.deps().any(|d| *d == n)) {
                if out.insert(s.name.clone()) {
                    todo.push(s.name.clone());
                }
            }
        }
        out
    }
}

impl Stage {
    /// Every dependency: the weights parent, then the ordering-only `after`s.
    pub fn deps(&self) -> impl Iterator<Item = &String> {
        self.parent.iter().chain(&self.after)
    }
}

/// A validation error: where, which stage, which key, what is wrong.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{file}{}: {}{}{message}", line.as_ref().map(|l| format!(":{l}")).unwrap_or_default(), stage.as_ref().map(|s| format!("stage `{s}`: ")).unwrap_or_default(), key.as_ref().map(|k| format!("key `{k}`: ")).unwrap_or_default())]
pub struct SpecError {
    pub file: String,
    /// "line" or "line:column".
    pub line: Option<String>,
    pub stage: Option<String>,
    pub key: Option<String>,
    pub message: String,
}

/// Parse a seed list: `1-5`, `1,4,9`, or a mix (`1-3,7`).
pub fn parse_seeds(spec: &str) -> Result<Vec<u64>, String> {
    let mut out = Vec::new();
    for part in spec.split(',').map(str::trim).filter(|p| !p.is_empty()) {
        let num = |x: &str| {
            x.trim()
                .parse::<u64>()
                .map_err(|_| format!("--seeds {spec}: `{x}` is not a seed (a whole number)"))
        };
        match part.split_once('-') {
            Some((a, b)) => {
                let (a, b) = (num(a)?, num(b)?);
                if b < a || b - a >= 1000 {
                    return Err(format!("--seeds {spec}: bad range `{part}`"));
                }
                out.extend(a..=b);
            }
            None => out.push(num(part)?),
        }
    }
    if out.is_empty() || out.len() > 1000 {
        return Err(format!("--seeds {spec}: give 1 to 1000 seeds"));
    }
    let mut sorted = out.clone();
    sorted.sort();
    sorted.dedup();
    if sorted.len() != out.len() {
        return Err(format!("--seeds {spec}: a seed is listed twice"));
    }
    Ok(out)
}

impl Curriculum {
    /// The largest `threads` of its train stages (at least 1).
    pub fn max_threads(&self) -> usize {
        self.stages
            .iter()
            .filter_map(|s| match &s.kind {
                StageKind::Train { train, .. } => Some(train.threads),
                StageKind::Graft(_) => None,
            })
            .max()
            .unwrap_or(1)
            .max(1)
    }
}

/// The largest curriculum file accepted, and the deepest nesting (YAML's scanner is slow
/// on pathological nesting, so both are checked before parsing).
pub const MAX_FILE_BYTES: u64 = 1 << 20;
pub const MAX_DEPTH: usize = 32;

/// Names that the checkpoint folder layout uses for itself.
const RESERVED: [&str; 5] = ["sweeps", "report", "curriculum.lock", "examples", "jobs"];

/// A stage name is a folder name: 1-64 of `[A-Za-z0-9_-]`, not a reserved name and not
/// `seed-<n>` (the per-seed folders).
pub fn check_stage_name(name: &str) -> Result<(), String> {
    let shown = name.escape_debug().to_string();
    if name.is_empty() {
        return Err("a stage name cannot be empty".into());
    }
    if name.chars().count() > 64 {
        return Err(format!(
            "stage name `{}...` is longer than 64 characters",
            shown.chars().take(20).collect::<String>()
        ));
    }
    if !name
        .chars()
        .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-')
    {
        return Err(format!(
            "stage name `{shown}`: use only letters, digits, `_` and `-`"
        ));
    }
    let lower = name.to_ascii_lowercase();
    if RESERVED.contains(&lower.as_str())
        || lower
            .strip_prefix("seed-")
            .is_some_and(|n| n.chars().all(|c| c.is_ascii_digit()))
    {
        return Err(format!(
            "stage name `{name}` is reserved (the checkpoint folder uses it)"
        ));
    }
    Ok(())
}

/// A stage's seed when the file gives none: derived from the curriculum seed and the
/// stage name, so sibling stages explore differently and renaming is a change.
pub fn stage_seed(seed: u64, name: &str) -> u64 {
    use sha2::Digest;
    let h = sha2::Sha256::digest(format!("{seed}/{name}").as_bytes());
    u64::from_le_bytes([h[0], h[1], h[2], h[3], h[4], h[5], h[6], h[7]])
}
