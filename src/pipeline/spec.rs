//! The curriculum file: serde types, the merge rule, and validation before anything runs.
//!
//! Merge rule: a train stage's `agent:` and `task:` are the file's `defaults` with the
//! stage's own values laid over them **key by key, recursively through maps**; a list or
//! a scalar in the stage replaces the default's whole value (`hidden: [64]` replaces
//! `[1024, 1024]`; `epsilon: {start: 0.2}` keeps the default `end`, `decay`, ...).
//! Stages do not inherit `agent`/`task` from their parent stage, only weights.
//!
//! Errors name the file, line and column (serde_yaml's location, or the stage's line for
//! semantic checks), the stage and the key.
use crate::agent::config::AgentConfig;
use crate::env::Task;
use crate::hand::Hand;
use crate::surgery::Init;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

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

/// The same file with agent/task sections kept as raw YAML for the key-by-key merge.
#[derive(Debug, Deserialize)]
struct RawFile {
    #[serde(default)]
    defaults: RawSections,
    stages: BTreeMap<String, RawSections>,
}

#[derive(Debug, Default, Deserialize)]
struct RawSections {
    #[serde(default)]
    agent: Option<serde_yaml::Value>,
    #[serde(default)]
    task: Option<serde_yaml::Value>,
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
    /// Set when this is one seed of a multi-seed run: stages live under
    /// `<checkpoints>/<name>/seed-<n>/`.
    pub seed_dir: Option<String>,
    /// In file order.
    pub stages: Vec<Stage>,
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

struct Ctx<'a> {
    file: String,
    text: &'a str,
}

impl Ctx<'_> {
    fn err(&self, stage: Option<&str>, key: Option<&str>, message: impl Into<String>) -> SpecError {
        let line = stage
            .and_then(|s| self.find_line(s, key))
            .map(|l| l.to_string());
        SpecError {
            file: self.file.clone(),
            line,
            stage: stage.map(String::from),
            key: key.map(String::from),
            message: message.into(),
        }
    }

    /// Line of `stage:` under `stages:`, or of the first segment of `key` after it.
    fn find_line(&self, stage: &str, key: Option<&str>) -> Option<usize> {
        let lines: Vec<&str> = self.text.lines().collect();
        let start = lines
            .iter()
            .position(|l| l.trim_start().starts_with("stages:"))?;
        let pat = format!("{stage}:");
        let s = (start + 1..lines.len())
            .find(|&i| lines[i].trim_start().starts_with(&pat) && lines[i].starts_with(' '))?;
        let indent = lines[s].len() - lines[s].trim_start().len();
        let mut best = s;
        if let Some(key) = key {
            let mut from = s;
            for seg in key.split('.') {
                let seg = seg.split('[').next().unwrap_or(seg);
                let pat = format!("{seg}:");
                let found = (from..lines.len())
                    .take_while(|&i| {
                        i == s
                            || lines[i].trim().is_empty()
                            || lines[i].len() - lines[i].trim_start().len() > indent
                    })
                    .find(|&i| {
                        let t = lines[i].trim_start().trim_start_matches("- ");
                        t.starts_with(&pat)
                            || t.contains(&format!(" {pat}"))
                            || t.contains(&format!("{{{pat}"))
                            || t.contains(&format!(", {pat}"))
                    });
                match found {
                    Some(i) => {
                        best = i;
                        from = i;
                    }
                    None => break,
                }
            }
        }
        Some(best + 1)
    }
}

fn yaml_error(file: &str, e: &serde_yaml::Error) -> SpecError {
    let line = e.location().map(|l| format!("{}:{}", l.line(), l.column()));
    // serde_yaml prefixes the path, e.g. "stages.x.agent: unknown field `lr2`, ...".
    let msg = e.to_string();
    let msg = match msg.rsplit_once(" at line ") {
        Some((m, _)) => m.to_string(),
        None => msg,
    };
    let (key, message) = match msg.split_once(": ") {
        Some((k, m)) if !k.contains(' ') => (Some(k.to_string()), m.to_string()),
        _ => (None, msg),
    };
    let (stage, key) = match key.as_deref().and_then(|k| k.strip_prefix("stages.")) {
        Some(rest) => match rest.split_once('.') {
            Some((s, k)) => (Some(s.to_string()), Some(k.to_string())),
            None => (Some(rest.to_string()), None),
        },
        None => (None, key),
    };
    SpecError {
        file: file.to_string(),
        line,
        stage,
        key,
        message,
    }
}

/// Deep-merge `over` onto `base`: maps merge key by key, anything else replaces.
pub fn merge(base: &mut serde_yaml::Value, over: &serde_yaml::Value) {
    match (base, over) {
        (serde_yaml::Value::Mapping(b), serde_yaml::Value::Mapping(o)) => {
            for (k, v) in o {
                match b.get_mut(k) {
                    Some(bv) => merge(bv, v),
                    None => {
                        b.insert(k.clone(), v.clone());
                    }
                }
            }
        }
        (b, o) => *b = o.clone(),
    }
}

fn merged<T: serde::de::DeserializeOwned>(
    base: &Option<serde_yaml::Value>,
    over: &Option<serde_yaml::Value>,
) -> Result<T, serde_yaml::Error> {
    let mut v = base
        .clone()
        .unwrap_or(serde_yaml::Value::Mapping(Default::default()));
    if let Some(o) = over {
        merge(&mut v, o);
    }
    if v.is_null() {
        v = serde_yaml::Value::Mapping(Default::default());
    }
    serde_yaml::from_value(v)
}

/// Read, parse and validate a curriculum file. Nothing is written.
pub fn load(path: &Path) -> Result<Curriculum, SpecError> {
    load_with_seed(path, None)
}

/// As `load`, with the curriculum seed overridden (`run --seed`).
pub fn load_with_seed(path: &Path, seed: Option<u64>) -> Result<Curriculum, SpecError> {
    let file = path.display().to_string();
    let fail = |line: Option<String>, message: String| SpecError {
        file: file.clone(),
        line,
        stage: None,
        key: None,
        message,
    };
    // Bounded before reading: a curriculum is a few KB.
    let len = std::fs::metadata(path)
        .map_err(|e| fail(None, format!("cannot read: {e}")))?
        .len();
    if len > MAX_FILE_BYTES {
        return Err(fail(
            None,
            format!("{len} bytes is too large for a curriculum file (at most {MAX_FILE_BYTES})"),
        ));
    }
    let bytes = std::fs::read(path).map_err(|e| fail(None, format!("cannot read: {e}")))?;
    let text = String::from_utf8(bytes).map_err(|e| {
        let at = e.utf8_error().valid_up_to();
        let line = e.as_bytes()[..at].iter().filter(|&&b| b == b'\n').count() + 1;
        fail(
            Some(line.to_string()),
            format!("not UTF-8 text (invalid byte at offset {at}); is this a curriculum file?"),
        )
    })?;
    parse_with_seed(&text, &file, seed)
}

/// The largest curriculum file accepted, and the deepest nesting (YAML's scanner is slow
/// on pathological nesting, so both are checked before parsing).
pub const MAX_FILE_BYTES: u64 = 1 << 20;
pub const MAX_DEPTH: usize = 32;

/// The deepest nesting of flow brackets, and the line where it first exceeds `MAX_DEPTH`.
fn too_deep(text: &str) -> Option<usize> {
    let (mut depth, mut line) = (0usize, 1usize);
    let mut indent_levels: Vec<usize> = Vec::new();
    let mut at_line_start = true;
    let mut col = 0usize;
    let mut in_comment = false;
    let mut prev = ' ';
    for c in text.chars() {
        let before = std::mem::replace(&mut prev, c);
        match c {
            '\n' => {
                line += 1;
                at_line_start = true;
                in_comment = false;
                col = 0;
                continue;
            }
            _ if in_comment => continue,
            '#' if before.is_whitespace() => {
                in_comment = true;
                continue;
            }
            ' ' | '-' if at_line_start => {
                col += 1;
                continue;
            }
            _ => {}
        }
        if at_line_start {
            at_line_start = false;
            // Block nesting: the number of distinct indentation levels open.
            while indent_levels.last().is_some_and(|&l| l >= col) {
                indent_levels.pop();
            }
            indent_levels.push(col);
            if indent_levels.len() + depth > MAX_DEPTH {
                return Some(line);
            }
        }
        match c {
            '[' | '{' => {
                depth += 1;
                if depth + indent_levels.len() > MAX_DEPTH {
                    return Some(line);
                }
            }
            ']' | '}' => depth = depth.saturating_sub(1),
            _ => {}
        }
    }
    None
}

/// Parse and validate curriculum text; `file` is used in messages.
pub fn parse(text: &str, file: &str) -> Result<Curriculum, SpecError> {
    parse_with_seed(text, file, None)
}

fn parse_with_seed(
    text: &str,
    file: &str,
    seed_override: Option<u64>,
) -> Result<Curriculum, SpecError> {
    let ctx = Ctx {
        file: file.to_string(),
        text,
    };
    if text.len() as u64 > MAX_FILE_BYTES {
        return Err(ctx.err(
            None,
            None,
            format!("too large for a curriculum (at most {MAX_FILE_BYTES} bytes)"),
        ));
    }
    if let Some(line) = too_deep(text) {
        return Err(SpecError {
            file: file.to_string(),
            line: Some(line.to_string()),
            stage: None,
            key: None,
            message: format!("nested more than {MAX_DEPTH} levels deep; a curriculum needs a few"),
        });
    }
    // The text is scanned once into a YAML value; both typed views come from it. Only on
    // an error is the text parsed again, for serde_yaml's line and column.
    let value: serde_yaml::Value = serde_yaml::from_str(text).map_err(|e| yaml_error(file, &e))?;
    let mut spec: FileSpec = match FileSpec::deserialize(value.clone()) {
        Ok(s) => s,
        Err(_) => serde_yaml::from_str::<FileSpec>(text).map_err(|e| yaml_error(file, &e))?,
    };
    if let Some(s) = seed_override {
        spec.seed = s;
    }
    let raw: RawFile = match RawFile::deserialize(value) {
        Ok(r) => r,
        Err(_) => serde_yaml::from_str(text).map_err(|e| yaml_error(file, &e))?,
    };
    if spec.stages.is_empty() {
        return Err(ctx.err(None, Some("stages"), "no stages"));
    }
    if let Some(list) = &spec.seeds {
        let line = text
            .lines()
            .position(|l| l.starts_with("seeds:"))
            .map(|i| (i + 1).to_string());
        let bad = |m: String| SpecError {
            file: file.to_string(),
            line: line.clone(),
            stage: None,
            key: Some("seeds".into()),
            message: m,
        };
        if list.is_empty() || list.len() > 1000 {
            return Err(bad(format!("give 1 to 1000 seeds (got {})", list.len())));
        }
        let mut sorted = list.clone();
        sorted.sort();
        sorted.dedup();
        if sorted.len() != list.len() {
            return Err(bad("a seed is listed twice".into()));
        }
        if text.lines().any(|l| l.starts_with("seed:")) {
            return Err(bad("give either `seed:` or `seeds:`, not both".into()));
        }
    }
    if spec.name.trim().is_empty() || spec.name.contains(['/', '\\']) || spec.name.starts_with('.')
    {
        return Err(SpecError {
            file: file.to_string(),
            line: None,
            stage: None,
            key: Some("name".into()),
            message: format!("`{}` cannot be a folder name", spec.name),
        });
    }
    if spec.executor.slurm.cpus_per_task == Some(0) {
        return Err(SpecError {
            file: file.to_string(),
            line: text
                .lines()
                .position(|l| l.trim_start().starts_with("cpus_per_task:"))
                .map(|i| (i + 1).to_string()),
            stage: None,
            key: Some("executor.slurm.cpus_per_task".into()),
            message: "must be at least 1".into(),
        });
    }
    let hand_line = text
        .lines()
        .position(|l| l.starts_with("hand:"))
        .map(|i| (i + 1).to_string());
    let hand = Hand::by_name(&spec.hand).map_err(|e| SpecError {
        file: file.to_string(),
        line: hand_line.clone(),
        stage: None,
        key: Some("hand".into()),
        message: e.to_string(),
    })?;
    let names: Vec<&String> = spec.stages.keys().collect();
    for (name, s) in spec.stages.iter() {
        if let Err(why) = check_stage_name(name) {
            return Err(ctx.err(Some(name), None, why));
        }
        let e = |key: &str, m: String| ctx.err(Some(name), Some(key), m);
        for dep in s
            .from
            .iter()
            .map(FromRef::stage)
            .chain(&s.after)
            .chain(s.graft.as_ref().map(|g| g.from.stage()))
        {
            if !names.contains(&dep) {
                let key = if s.from.as_ref().map(FromRef::stage) == Some(dep) {
                    "from"
                } else if s.after.contains(dep) {
                    "after"
                } else {
                    "graft.from"
                };
                return Err(e(
                    key,
                    format!(
                        "unknown stage `{dep}` (stages: {})",
                        names
                            .iter()
                            .map(|n| n.as_str())
                            .collect::<Vec<_>>()
                            .join(", ")
                    ),
                ));
            }
            if dep == name {
                let key =
                    if s.after.contains(dep) && s.from.as_ref().map(FromRef::stage) != Some(dep) {
                        "after"
                    } else if s.graft.is_some() {
                        "graft.from"
                    } else {
                        "from"
                    };
                return Err(e(key, "a stage cannot depend on itself".into()));
            }
        }
        match (&s.graft, &s.train) {
            (Some(_), _)
                if s.train.is_some()
                    || s.task.is_some()
                    || s.agent.is_some()
                    || s.fingers.is_some()
                    || s.from.is_some() =>
            {
                return Err(e("graft", "a graft stage has only `graft:` (and `after:`, `seed:`); train keys belong to the stage after it".into()));
            }
            (None, None) => return Err(e(
                "train",
                "missing: a stage is either a train stage (`train:`) or a graft stage (`graft:`)"
                    .into(),
            )),
            _ => {}
        }
        if let Some(t) = &s.train {
            if t.episodes == 0 {
                return Err(e("train.episodes", "must be at least 1".into()));
            }
            if t.checkpoint_every == 0 {
                return Err(e("train.checkpoint_every", "must be at least 1".into()));
            }
            if t.envs == 0 || t.threads == 0 {
                return Err(e(
                    "train.envs",
                    "envs and threads must be at least 1".into(),
                ));
            }
            if let Some(u) = &t.until {
                if u.window == 0 {
                    return Err(e("train.until.window", "must be at least 1".into()));
                }
                if u.success_rate.is_none() && u.greedy_success.is_none() {
                    return Err(e(
                        "train.until",
                        "needs `success_rate` or `greedy_success` (or both)".into(),
                    ));
                }
                for (k, v) in [
                    ("success_rate", u.success_rate),
                    ("greedy_success", u.greedy_success),
                ] {
                    if let Some(v) = v {
                        if !(v > 0.0 && v <= 1.0) {
                            return Err(e(
                                &format!("train.until.{k}"),
                                format!("must be in (0, 1] (got {v})"),
                            ));
                        }
                    }
                }
                if u.greedy_success.is_some() && t.eval.is_none() {
                    return Err(e(
                        "train.until.greedy_success",
                        "needs `train.eval: {every: N, episodes: M}` to evaluate greedily".into(),
                    ));
                }
            }
            if let Some(ev) = &t.eval {
                if ev.every == 0 || ev.episodes == 0 {
                    return Err(e(
                        "train.eval",
                        "`every` and `episodes` must be at least 1".into(),
                    ));
                }
                if let Some(r) = ev.placement_radius {
                    if !(0.0..=0.5).contains(&r) {
                        return Err(e(
                            "train.eval.placement_radius",
                            format!("must be in [0, 0.5] m (got {r})"),
                        ));
                    }
                }
                if ev.episodes > 100_000 {
                    return Err(e(
                        "train.eval.episodes",
                        format!("{} is too many (at most 100000)", ev.episodes),
                    ));
                }
            }
            if s.steps_zero() {
                return Err(e("train.steps", "must be at least 1".into()));
            }
        }
    }
    // Cycles (over from/after/graft.from), naming every stage in the cycle.
    let graph = super::dag::Graph::new(&spec);
    if let Some(cycle) = graph.find_cycle() {
        // The key of the first stage's edge into the cycle: its weights parent, its graft
        // source, or an ordering-only `after`.
        let first = spec.stages.get(&cycle[0]).expect("known stage");
        let key = if first
            .from
            .as_ref()
            .is_some_and(|f| cycle.contains(f.stage()))
        {
            "from"
        } else if first
            .graft
            .as_ref()
            .is_some_and(|g| cycle.contains(g.from.stage()))
        {
            "graft.from"
        } else {
            "after"
        };
        return Err(SpecError {
            file: file.to_string(),
            line: ctx.find_line(&cycle[0], None).map(|l| l.to_string()),
            stage: Some(cycle[0].clone()),
            key: Some(key.into()),
            message: format!(
                "cycle: {}",
                cycle
                    .iter()
                    .chain(std::iter::once(&cycle[0]))
                    .cloned()
                    .collect::<Vec<_>>()
                    .join(" -> ")
            ),
        });
    }
    // Resolve in dependency order: fingers, merged agent/task, loader grafts.
    let mut resolved: BTreeMap<String, Stage> = BTreeMap::new();
    // The hand's model, loaded once if a task needs checking against it.
    let mut model: Option<Result<crate::mujoco::Model, String>> = None;
    for name in graph.topo_order() {
        let s = spec.stages.get(&name).expect("known stage");
        let e = |key: &str, m: String| ctx.err(Some(&name), Some(key), m);
        let seed = s.seed.unwrap_or_else(|| stage_seed(spec.seed, &name));
        // Which of the parent's checkpoints this stage loads: `best` where the parent keeps
        // one (a train stage with `eval`), unless the file says `final`.
        let choose = |from: &FromRef, key: &str| -> Result<CheckpointChoice, SpecError> {
            let p = &resolved[from.stage()];
            let keeps_best =
                matches!(&p.kind, StageKind::Train { train, .. } if train.eval.is_some());
            match from.checkpoint() {
                Some(CheckpointChoice::Best) if !keeps_best => Err(e(
                    key,
                    format!(
                        "stage `{}` keeps no best checkpoint (it has no `train.eval`); use `checkpoint: final`",
                        p.name
                    ),
                )),
                Some(c) => Ok(c),
                None if keeps_best => Ok(CheckpointChoice::Best),
                None => Ok(CheckpointChoice::Final),
            }
        };
        let stage = if let Some(g) = &s.graft {
            let parent_checkpoint = choose(&g.from, "graft.from")?;
            let parent = &resolved[g.from.stage()];
            let fingers = crate::surgery::plan_fingers(&hand, &parent.fingers, &g.add, &g.remove)
                .map_err(|err| {
                // Name the list the offending finger came from.
                let msg = err.to_string();
                let key = if g.remove.iter().any(|r| msg.contains(&format!("`{r}`")))
                    || matches!(
                        err,
                        crate::surgery::SurgeryError::NotPresent(_)
                            | crate::surgery::SurgeryError::NoFingersLeft
                    ) {
                    "graft.remove"
                } else {
                    "graft.add"
                };
                e(key, msg)
            })?;
            let mut hidden = parent.hidden.clone();
            for (&layer, &size) in &g.widen {
                match hidden.get(layer) {
                    None => {
                        return Err(e(
                            "graft.widen",
                            format!(
                                "hidden layer {layer} does not exist (parent has {})",
                                hidden.len()
                            ),
                        ))
                    }
                    Some(_) if size > crate::agent::config::MAX_HIDDEN => {
                        return Err(e(
                            "graft.widen",
                            format!(
                                "{size} units for layer {layer} is too wide (at most {})",
                                crate::agent::config::MAX_HIDDEN
                            ),
                        ))
                    }
                    Some(&h) if size <= h => {
                        return Err(e(
                            "graft.widen",
                            format!("layer {layer} has {h} units; {size} is not wider"),
                        ))
                    }
                    _ => hidden[layer] = size,
                }
            }
            Stage {
                name: name.clone(),
                parent: Some(g.from.stage().clone()),
                parent_checkpoint,
                after: s.after.clone(),
                fingers,
                hidden,
                ops: parent.ops,
                touch_only: parent.touch_only,
                scale_inputs: parent.scale_inputs,
                seed,
                kind: StageKind::Graft(g.clone()),
            }
        } else {
            let rawsec = raw.stages.get(&name);
            let agent: AgentConfig =
                merged(&raw.defaults.agent, &rawsec.and_then(|r| r.agent.clone()))
                    .map_err(|err| e("agent", err.to_string()))?;
            let task: Task = merged(&raw.defaults.task, &rawsec.and_then(|r| r.task.clone()))
                .map_err(|err| e("task", err.to_string()))?;
            task.validate("task.").map_err(|m| {
                let (k, msg) = m.split_once(": ").unwrap_or(("task", &m));
                e(k, msg.to_string())
            })?;
            {
                // Preshape joints and start heights are checked against the hand's model.
                let m = model.get_or_insert_with(|| hand.load_model().map_err(|x| x.to_string()));
                let m = m.as_ref().map_err(|x| e("hand", x.clone()))?;
                for j in task.preshape.keys() {
                    if m.id(crate::mujoco::ObjKind::Joint, j).is_err() {
                        return Err(e(
                            &format!("task.preshape.{j}"),
                            format!("hand `{}` has no joint `{j}`", hand.name()),
                        ));
                    }
                }
                if let Ok([lo, hi]) = hand.arm_height_range(m) {
                    if task.start_height.lo() < lo || task.start_height.hi() > hi {
                        return Err(e(
                            "task.start_height",
                            format!(
                                "{} is outside the arm's height range [{lo}, {hi}] m of hand `{}`",
                                task.start_height,
                                hand.name()
                            ),
                        ));
                    }
                }
            }
            let parent = s.from.as_ref().map(|f| f.stage().clone());
            let parent_checkpoint = match &s.from {
                Some(f) => choose(f, "from")?,
                None => CheckpointChoice::Final,
            };
            let given = s.fingers.clone().or_else(|| spec.defaults.fingers.clone());
            let parent_fingers = parent.as_ref().map(|p| resolved[p].fingers.clone());
            let fingers = match (&given, &parent_fingers) {
                (Some(f), _) => hand
                    .resolve_fingers(f)
                    .map_err(|err| e("fingers", err.to_string()))?,
                (None, Some(pf)) => pf.clone(),
                (None, None) => {
                    return Err(e(
                        "fingers",
                        "missing: a stage without `from:` must list its fingers".into(),
                    ))
                }
            };
            let layout = hand
                .layout(
                    &fingers,
                    &crate::hand::ObsOptions {
                        touch_only: task.touch_only,
                    },
                    task.ops,
                )
                .map_err(|err| e("fingers", err.to_string()))?;
            agent
                .validate_at("agent", &layout)
                .map_err(|err| e(&err.path, err.msg.clone()))?;
            let mut loader_graft = None;
            if let Some(pf) = &parent_fingers {
                let add: Vec<String> = fingers
                    .iter()
                    .filter(|f| !pf.contains(f))
                    .cloned()
                    .collect();
                let remove: Vec<String> = pf
                    .iter()
                    .filter(|f| !fingers.contains(f))
                    .cloned()
                    .collect();
                if !add.is_empty() || !remove.is_empty() {
                    crate::surgery::plan_fingers(&hand, pf, &add, &remove).map_err(|err| {
                        e(
                            "fingers",
                            format!(
                                "the loader cannot graft the parent's [{}] to [{}]: {err}",
                                pf.join(", "),
                                fingers.join(", ")
                            ),
                        )
                    })?;
                    loader_graft = Some(LoaderGraft { add, remove });
                }
                let p = &resolved[parent.as_ref().expect("parent")];
                let ph = p.hidden.clone();
                let explicit = rawsec
                    .and_then(|r| r.agent.as_ref())
                    .and_then(|a| a.get("hidden"))
                    .is_some();
                if ph != agent.hidden && explicit {
                    return Err(e("agent.hidden", format!("{:?} differs from the parent's network {:?}; widen it with a graft stage", agent.hidden, ph)));
                }
                if p.ops != task.ops || p.touch_only != task.touch_only {
                    return Err(e("task", "ops and touch_only must match the parent's network (they change its layout)".into()));
                }
                if p.scale_inputs != task.scale_inputs {
                    return Err(e("task.scale_inputs", format!("{} differs from the parent's network ({}): the net was trained on {} inputs", task.scale_inputs, p.scale_inputs, if p.scale_inputs { "scaled" } else { "raw" })));
                }
            }
            let mut agent = agent;
            if let Some(p) = &parent {
                agent.hidden = resolved[p].hidden.clone();
            }
            Stage {
                name: name.clone(),
                parent,
                parent_checkpoint,
                after: s.after.clone(),
                fingers,
                hidden: agent.hidden.clone(),
                ops: task.ops,
                touch_only: task.touch_only,
                scale_inputs: task.scale_inputs,
                seed,
                kind: StageKind::Train {
                    task,
                    agent,
                    train: s.train.clone().expect("checked"),
                    loader_graft,
                },
            }
        };
        resolved.insert(name, stage);
    }
    let stages = spec
        .stages
        .keys()
        .map(|n| resolved.remove(n).expect("resolved"))
        .collect();
    Ok(Curriculum {
        name: spec.name,
        path: PathBuf::from(file),
        hand,
        seed: spec.seed,
        seeds: spec.seeds.clone().unwrap_or_default(),
        seed_dir: None,
        stages,
        executor: spec.executor,
    })
}

impl StageSpec {
    fn steps_zero(&self) -> bool {
        self.train.as_ref().and_then(|t| t.steps) == Some(0)
    }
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

    /// This curriculum for one seed of a multi-seed run (stage seeds derive from it; the
    /// stages live under `seed-<n>/`).
    pub fn for_seed(&self, seed: u64) -> Result<Curriculum, SpecError> {
        let mut c = load_with_seed(&self.path, Some(seed))?;
        c.seeds = self.seeds.clone();
        c.seed_dir = Some(format!("seed-{seed}"));
        Ok(c)
    }
}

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
