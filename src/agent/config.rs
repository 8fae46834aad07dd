//! `agent:` configuration: plain serde structs, every field defaulted (the study's E1
//! defaults) so a partial YAML map merges, unknown keys rejected.
use crate::layout::Layout;
use crate::nn::{AdamConfig, Loss};
use crate::replay::{ReplayConfig, ReplayKind};
use serde::{Deserialize, Serialize};

/// A configuration error naming the key path, e.g. `agent.replay.alpha: must be >= 0 (got -1)`.
#[derive(Debug, Clone, thiserror::Error, PartialEq)]
#[error("{path}: {msg}")]
pub struct ConfigError {
    pub path: String,
    pub msg: String,
}

/// The longest n-step window (`agent.n_step`): beyond a few dozen steps the return is
/// Monte Carlo in all but name, and each running episode keeps its window in memory.
pub const MAX_N_STEP: u64 = 1000;

fn is_one(n: &u64) -> bool {
    *n == 1
}

fn err(path: impl Into<String>, msg: impl Into<String>) -> ConfigError {
    ConfigError {
        path: path.into(),
        msg: msg.into(),
    }
}

/// How actions are chosen from the Q-vector.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ActionMode {
    /// One argmax over all outputs: one actuator moves per step.
    #[default]
    Single,
    /// One argmax inside each actuator group: every actuator moves each step.
    Simultaneous,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Decay {
    /// ε = start + (end - start)·min(1, episode / over_episodes)
    #[default]
    Linear,
    /// ε = start·(end/start)^min(1, episode / over_episodes)  (reaches `end` at over_episodes)
    Exponential,
}

/// A fully resolved ε schedule over episodes.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct EpsilonSchedule {
    pub start: f64,
    pub end: f64,
    pub decay: Decay,
    pub over_episodes: u64,
}

impl EpsilonSchedule {
    /// ε at (0-based) `episode`.
    pub fn value(&self, episode: u64) -> f64 {
        let f = if self.over_episodes == 0 {
            1.0
        } else {
            (episode as f64 / self.over_episodes as f64).min(1.0)
        };
        match self.decay {
            Decay::Linear => self.start + (self.end - self.start) * f,
            Decay::Exponential => {
                if self.start <= 0.0 {
                    0.0
                } else {
                    self.start * (self.end / self.start).powf(f)
                }
            }
        }
    }
}

/// One `per_actuator` entry: a number (that actuator's start ε) or a partial schedule map
/// (missing keys come from the shared schedule).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum ActuatorEpsilon {
    Start(f64),
    Schedule(EpsilonOverride),
}

#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EpsilonOverride {
    #[serde(skip_serializing_if = "Option::is_none")]
    pub start: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub end: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub decay: Option<Decay>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub over_episodes: Option<u64>,
}

/// `agent.lr_decay`: a linear fall of the learning rate over a stage's episodes.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LrDecay {
    /// The learning rate reached at `over_episodes` and held after it.
    pub to: f64,
    pub over_episodes: u64,
}

/// `agent.epsilon`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EpsilonConfig {
    pub start: f64,
    pub end: f64,
    pub decay: Decay,
    pub over_episodes: u64,
    /// One entry per actuator in Layout order (the study's per-actuator ε).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub per_actuator: Option<Vec<ActuatorEpsilon>>,
}

impl Default for EpsilonConfig {
    fn default() -> Self {
        EpsilonConfig {
            start: 1.0,
            end: 0.01,
            decay: Decay::Linear,
            over_episodes: 3000,
            per_actuator: None,
        }
    }
}

impl EpsilonConfig {
    pub fn shared(&self) -> EpsilonSchedule {
        EpsilonSchedule {
            start: self.start,
            end: self.end,
            decay: self.decay,
            over_episodes: self.over_episodes,
        }
    }
    /// One schedule per actuator.
    pub fn schedules(&self, n_actuators: usize) -> Vec<EpsilonSchedule> {
        let s = self.shared();
        match &self.per_actuator {
            None => vec![s; n_actuators],
            Some(list) => list
                .iter()
                .map(|e| match e {
                    ActuatorEpsilon::Start(x) => EpsilonSchedule { start: *x, ..s },
                    ActuatorEpsilon::Schedule(o) => EpsilonSchedule {
                        start: o.start.unwrap_or(s.start),
                        end: o.end.unwrap_or(s.end),
                        decay: o.decay.unwrap_or(s.decay),
                        over_episodes: o.over_episodes.unwrap_or(s.over_episodes),
                    },
                })
                .collect(),
        }
    }
}

/// `agent:` — the DDQN agent.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AgentConfig {
    /// Hidden layer sizes (ReLU).
    pub hidden: Vec<usize>,
    /// Adam learning rate.
    pub lr: f64,
    /// Lower the learning rate linearly from `lr` to `to` over the stage's first
    /// `over_episodes` episodes, then hold it (absent: `lr` throughout).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub lr_decay: Option<LrDecay>,
    pub adam_beta1: f64,
    pub adam_beta2: f64,
    pub adam_eps: f64,
    /// Discount γ.
    pub gamma: f64,
    /// n-step returns: a stored transition sums `n_step` rewards, discounted, and its
    /// target bootstraps from the state `n_step` steps later with γ^n (Sutton 1988;
    /// Rainbow, Hessel et al. 2018). A goal reached inside the window ends it without
    /// bootstrapping; the last n − 1 steps of a truncated or unstable episode, whose
    /// window runs past its end, are not stored. 1 (the default) is one-step Q-learning.
    #[serde(skip_serializing_if = "is_one")]
    pub n_step: u64,
    /// Minibatch size.
    pub batch: usize,
    pub replay: ReplayConfig,
    /// Env steps per learning update.
    pub replay_period: u64,
    /// Hard target copy every this many updates (unless `target_tau` is set).
    pub target_update: u64,
    /// Polyak-averaged target instead of hard copies: after every update the target moves
    /// this fraction of the way to the online net (0.005 averages over ~200 updates).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub target_tau: Option<f64>,
    /// A Polyak-averaged copy of the online net is the stage's policy: after every update
    /// it moves this fraction of the way to the online net (0.001 averages over ~1000
    /// updates). Greedy evaluations score it, and `best.safetensors`,
    /// `final.safetensors` and a child stage get it; the online net still acts while
    /// training. Weight averaging along the training path damps the swings of the greedy
    /// policy between neighbouring evaluations (Nikishin et al. 2018, "Improving
    /// stability in deep reinforcement learning with weight averaging").
    #[serde(skip_serializing_if = "Option::is_none")]
    pub policy_tau: Option<f64>,
    /// No learning before this many env steps.
    pub learning_starts: u64,
    /// Advantage learning (Bellemare et al. 2016, "Increasing the action gap"): the target
    /// of Q(s, a) becomes `y - alpha * (max_b Q_tg(s, b) - Q_tg(s, a))` (per actuator in
    /// simultaneous mode). Suboptimal actions are pushed further below the best, so small
    /// errors in the estimates flip the greedy action less often. 0.9 is the paper's value.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub advantage_learning: Option<f64>,
    pub epsilon: EpsilonConfig,
    pub mode: ActionMode,
    pub loss: Loss,
    /// Clip the global gradient L2 norm to this value.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub grad_clip: Option<f64>,
}

impl Default for AgentConfig {
    fn default() -> Self {
        let adam = AdamConfig::default();
        AgentConfig {
            hidden: vec![1024, 512],
            lr: 1e-4,
            lr_decay: None,
            adam_beta1: adam.beta1,
            adam_beta2: adam.beta2,
            adam_eps: adam.eps,
            gamma: 0.99,
            n_step: 1,
            batch: 64,
            replay: ReplayConfig::default(),
            replay_period: 4,
            target_update: 1000,
            target_tau: None,
            policy_tau: None,
            learning_starts: 1000,
            advantage_learning: None,
            epsilon: EpsilonConfig::default(),
            mode: ActionMode::Single,
            loss: Loss::Mse,
            grad_clip: None,
        }
    }
}

/// The largest hidden layer accepted (a 65536-wide layer is already 16 GiB of weights
/// against a layer of the same width).
pub const MAX_HIDDEN: usize = 65_536;
/// The largest batch accepted.
pub const MAX_BATCH: usize = 1 << 20;

/// This machine's memory in bytes (`MemTotal` of /proc/meminfo; 16 GiB if unreadable).
pub fn machine_memory() -> u64 {
    std::fs::read_to_string("/proc/meminfo")
        .ok()
        .and_then(|t| {
            t.lines()
                .find_map(|l| l.strip_prefix("MemTotal:"))
                .and_then(|v| v.trim().trim_end_matches("kB").trim().parse::<u64>().ok())
        })
        .map(|kb| kb * 1024)
        .unwrap_or(16 << 30)
}

fn gib(b: f64) -> String {
    format!("{:.1} GiB", b / (1u64 << 30) as f64)
}

/// Bytes the network needs: online + target weights, Adam's m and v (4 copies, f32), plus
/// a batch of activations and gradients per layer.
pub fn network_bytes(n_in: usize, hidden: &[usize], n_out: usize, batch: usize) -> f64 {
    let mut widths = vec![n_in as f64];
    widths.extend(hidden.iter().map(|&h| h as f64));
    widths.push(n_out as f64);
    let params: f64 = widths.windows(2).map(|w| w[0] * w[1] + w[1]).sum();
    let acts: f64 = widths.iter().sum::<f64>() * batch as f64 * 4.0;
    16.0 * params + 4.0 * acts
}

fn in_unit(path: &str, x: f64) -> Result<(), ConfigError> {
    if !(0.0..=1.0).contains(&x) {
        return Err(err(path, format!("must be in [0, 1] (got {x})")));
    }
    Ok(())
}

fn check_schedule(path: &str, s: &EpsilonSchedule, fields: &[&str]) -> Result<(), ConfigError> {
    let has = |f: &str| fields.contains(&f);
    if has("start") {
        in_unit(&format!("{path}.start"), s.start)?;
    }
    if has("end") {
        in_unit(&format!("{path}.end"), s.end)?;
    }
    if has("over_episodes") && s.over_episodes == 0 {
        return Err(err(format!("{path}.over_episodes"), "must be >= 1 (got 0)"));
    }
    if s.decay == Decay::Exponential && s.end <= 0.0 && s.start > 0.0 {
        return Err(err(
            format!("{path}.end"),
            format!("exponential decay needs end > 0 (got {})", s.end),
        ));
    }
    Ok(())
}

impl AgentConfig {
    /// The learning rate for (0-based) stage `episode`: `lr`, or on `lr_decay`'s line.
    pub fn lr_at(&self, episode: u64) -> f64 {
        match &self.lr_decay {
            None => self.lr,
            Some(d) => {
                let f = (episode as f64 / d.over_episodes as f64).min(1.0);
                self.lr + (d.to - self.lr) * f
            }
        }
    }

    pub fn adam(&self) -> AdamConfig {
        AdamConfig {
            lr: self.lr,
            beta1: self.adam_beta1,
            beta2: self.adam_beta2,
            eps: self.adam_eps,
        }
    }

    /// Layer sizes `[inputs, hidden.., outputs]` for `layout`.
    pub fn sizes(&self, layout: &Layout) -> Vec<usize> {
        let mut s = vec![layout.n_inputs()];
        s.extend(&self.hidden);
        s.push(layout.n_outputs());
        s
    }

    /// Validate against `layout`; errors name the key under `agent.`.
    pub fn validate(&self, layout: &Layout) -> Result<(), ConfigError> {
        self.validate_at("agent", layout)
    }

    /// Sizes that would exhaust memory are refused before anything is allocated: each
    /// hidden layer and the batch against a fixed bound, and the replay memory plus the
    /// network against half of this machine's memory.
    fn check_memory(&self, p: &str, layout: &Layout) -> Result<(), ConfigError> {
        for (i, &h) in self.hidden.iter().enumerate() {
            if h > MAX_HIDDEN {
                return Err(err(
                    format!("{p}.hidden[{i}]"),
                    format!("{h} is too wide (at most {MAX_HIDDEN})"),
                ));
            }
        }
        if self.batch > MAX_BATCH {
            return Err(err(
                format!("{p}.batch"),
                format!("{} is too large (at most {MAX_BATCH})", self.batch),
            ));
        }
        let limit = machine_memory() as f64 / 2.0;
        let (n_in, n_out) = (layout.n_inputs(), layout.n_outputs());
        let slots = match self.mode {
            ActionMode::Single => 1,
            ActionMode::Simultaneous => layout.actuators().len().max(1),
        };
        let per = crate::replay::Storage::bytes_per_transition(n_in, slots) as f64
            + if self.replay.kind == ReplayKind::Prioritized {
                16.0
            } else {
                0.0
            };
        let replay = self.replay.capacity as f64 * per;
        if replay > limit {
            return Err(err(
                format!("{p}.replay.capacity"),
                format!(
                    "{} transitions need {} of memory, more than half of this machine's {}",
                    self.replay.capacity,
                    gib(replay),
                    gib(2.0 * limit)
                ),
            ));
        }
        let net = network_bytes(n_in, &self.hidden, n_out, self.batch);
        if net + replay > limit {
            return Err(err(
                format!("{p}.hidden"),
                format!(
                    "the network {:?} needs {} of memory (with the replay memory {}), more than half of this machine's {}",
                    self.hidden,
                    gib(net),
                    gib(net + replay),
                    gib(2.0 * limit)
                ),
            ));
        }
        Ok(())
    }

    /// Same as [`validate`](Self::validate) with a custom key prefix (e.g.
    /// `stages.two_finger.agent`).
    pub fn validate_at(&self, p: &str, layout: &Layout) -> Result<(), ConfigError> {
        self.check_network(p, layout)?;
        self.check_replay(p, layout)?;
        self.check_updates(p)?;
        self.check_epsilon(p, layout)
    }

    /// The layout, hidden sizes and optimiser.
    fn check_network(&self, p: &str, layout: &Layout) -> Result<(), ConfigError> {
        if layout.n_inputs() == 0 {
            return Err(err(p, "the layout has no inputs"));
        }
        if layout.n_outputs() == 0 || layout.n_outputs() > u16::MAX as usize {
            return Err(err(
                p,
                format!("the layout has {} outputs", layout.n_outputs()),
            ));
        }
        if self.hidden.is_empty() {
            return Err(err(
                format!("{p}.hidden"),
                "needs at least one hidden layer (got [])",
            ));
        }
        for (i, &h) in self.hidden.iter().enumerate() {
            if h == 0 {
                return Err(err(format!("{p}.hidden[{i}]"), "must be > 0 (got 0)"));
            }
        }
        if !(self.lr > 0.0 && self.lr.is_finite()) {
            return Err(err(
                format!("{p}.lr"),
                format!("must be > 0 (got {})", self.lr),
            ));
        }
        if let Some(d) = &self.lr_decay {
            if !(d.to > 0.0 && d.to.is_finite()) {
                return Err(err(
                    format!("{p}.lr_decay.to"),
                    format!("must be > 0 (got {})", d.to),
                ));
            }
            if d.over_episodes == 0 {
                return Err(err(
                    format!("{p}.lr_decay.over_episodes"),
                    "must be >= 1 (got 0)",
                ));
            }
        }
        for (k, v) in [
            ("adam_beta1", self.adam_beta1),
            ("adam_beta2", self.adam_beta2),
        ] {
            if !(0.0..1.0).contains(&v) {
                return Err(err(
                    format!("{p}.{k}"),
                    format!("must be in [0, 1) (got {v})"),
                ));
            }
        }
        if self.adam_eps.is_nan() || self.adam_eps <= 0.0 {
            return Err(err(
                format!("{p}.adam_eps"),
                format!("must be > 0 (got {})", self.adam_eps),
            ));
        }
        Ok(())
    }

    /// Discount, replay memory, batch and the memory they take.
    fn check_replay(&self, p: &str, layout: &Layout) -> Result<(), ConfigError> {
        in_unit(&format!("{p}.gamma"), self.gamma)?;
        let r = &self.replay;
        if r.capacity == 0 {
            return Err(err(format!("{p}.replay.capacity"), "must be > 0 (got 0)"));
        }
        if self.batch == 0 {
            return Err(err(format!("{p}.batch"), "must be > 0 (got 0)"));
        }
        self.check_memory(p, layout)?;
        if self.batch > r.capacity {
            return Err(err(
                format!("{p}.batch"),
                format!(
                    "must be <= replay.capacity {} (got {})",
                    r.capacity, self.batch
                ),
            ));
        }
        if !(r.alpha >= 0.0 && r.alpha.is_finite()) {
            return Err(err(
                format!("{p}.replay.alpha"),
                format!("must be >= 0 (got {})", r.alpha),
            ));
        }
        in_unit(&format!("{p}.replay.beta0"), r.beta0)?;
        if !(r.eps > 0.0 && r.eps.is_finite()) {
            return Err(err(
                format!("{p}.replay.eps"),
                format!("must be > 0 (got {})", r.eps),
            ));
        }
        Ok(())
    }

    /// How often and how the networks learn: periods, targets, returns, clipping.
    fn check_updates(&self, p: &str) -> Result<(), ConfigError> {
        if self.replay_period == 0 {
            return Err(err(format!("{p}.replay_period"), "must be >= 1 (got 0)"));
        }
        if self.target_update == 0 {
            return Err(err(format!("{p}.target_update"), "must be >= 1 (got 0)"));
        }
        if let Some(a) = self.advantage_learning {
            if !(0.0..1.0).contains(&a) {
                return Err(err(
                    format!("{p}.advantage_learning"),
                    format!("must be in [0, 1) (got {a})"),
                ));
            }
        }
        if !(1..=MAX_N_STEP).contains(&self.n_step) {
            return Err(err(
                format!("{p}.n_step"),
                format!("must be 1 to {MAX_N_STEP} (got {})", self.n_step),
            ));
        }
        for (key, tau) in [
            ("target_tau", self.target_tau),
            ("policy_tau", self.policy_tau),
        ] {
            if let Some(t) = tau {
                if !(t > 0.0 && t <= 1.0) {
                    return Err(err(
                        format!("{p}.{key}"),
                        format!("must be in (0, 1] (got {t})"),
                    ));
                }
            }
        }
        if let Some(c) = self.grad_clip {
            if !(c > 0.0 && c.is_finite()) {
                return Err(err(
                    format!("{p}.grad_clip"),
                    format!("must be > 0 (got {c})"),
                ));
            }
        }
        Ok(())
    }

    /// The exploration schedules, shared and per actuator.
    fn check_epsilon(&self, p: &str, layout: &Layout) -> Result<(), ConfigError> {
        let e = &self.epsilon;
        check_schedule(
            &format!("{p}.epsilon"),
            &e.shared(),
            &["start", "end", "over_episodes"],
        )?;
        if let Some(list) = &e.per_actuator {
            let names = layout.actuators();
            if list.len() != names.len() {
                return Err(err(
                    format!("{p}.epsilon.per_actuator"),
                    format!(
                        "expected {} entries, one per actuator ({}), got {}",
                        names.len(),
                        names.join(", "),
                        list.len()
                    ),
                ));
            }
            for (i, (entry, s)) in list.iter().zip(e.schedules(names.len())).enumerate() {
                let path = format!("{p}.epsilon.per_actuator[{i}]");
                match entry {
                    ActuatorEpsilon::Start(x) => in_unit(&path, *x)
                        .map_err(|e| err(e.path, format!("{} ({})", e.msg, names[i])))?,
                    ActuatorEpsilon::Schedule(o) => {
                        let mut fields = vec![];
                        if o.start.is_some() {
                            fields.push("start");
                        }
                        if o.end.is_some() {
                            fields.push("end");
                        }
                        if o.over_episodes.is_some() {
                            fields.push("over_episodes");
                        }
                        check_schedule(&path, &s, &fields)?;
                    }
                }
            }
        }
        Ok(())
    }
}
