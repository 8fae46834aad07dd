//! Agent <-> checkpoint.
use crate::agent::config::{ActionMode, AgentConfig};
use crate::agent::{Agent, Counters};
use crate::checkpoint::{Checkpoint, Metadata, Tensor};
use crate::layout::Layout;
use serde::{Deserialize, Serialize};

/// What `Metadata::resume` holds for an exact resume.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct ResumeState {
    pub rng: rand_chacha::ChaCha8Rng,
    pub counters: Counters,
    /// The next episode to run.
    pub next_episode: u64,
    /// The training envs' RNGs at that point (exact resume).
    #[serde(default)]
    pub env_rngs: Vec<rand_chacha::ChaCha8Rng>,
    /// SHA-256 of the replay memory snapshot written with this checkpoint.
    #[serde(default)]
    pub replay_sha256: Option<String>,
}

/// The agent's policy as a checkpoint (`best`, `final`): `q.*` is [`Agent::policy`] (the
/// `policy_tau` average, or the online net), with the target, Adam, RNG and counters.
pub fn to_checkpoint(agent: &Agent, meta: Metadata, next_episode: u64) -> Checkpoint {
    build(agent, agent.export_policy_tensors(), meta, next_episode)
}

fn build(
    agent: &Agent,
    tensors: Vec<(String, Vec<usize>, Vec<f32>)>,
    mut meta: Metadata,
    next_episode: u64,
) -> Checkpoint {
    let tensors = tensors
        .into_iter()
        .map(|(n, s, d)| (n, Tensor::new(s, d)))
        .collect();
    meta.adam_step = Some(agent.adam().step);
    meta.updates = agent.counters().updates;
    meta.steps = agent.counters().steps;
    meta.agent = serde_json::to_value(agent.config()).ok();
    meta.resume = serde_json::to_value(ResumeState {
        rng: agent.rng().clone(),
        counters: agent.counters(),
        next_episode,
        env_rngs: Vec::new(),
        replay_sha256: None,
    })
    .ok();
    Checkpoint { meta, tensors }
}

/// Everything of the agent (online, target, Adam, the `policy_tau` average, RNG,
/// counters) plus what an exact resume needs beyond it: the training envs' RNGs and the
/// hash of the replay memory snapshot saved beside it.
pub fn to_resume_checkpoint(
    agent: &Agent,
    meta: Metadata,
    next_episode: u64,
    env_rngs: Vec<rand_chacha::ChaCha8Rng>,
    replay_sha256: String,
) -> Checkpoint {
    let mut ck = build(agent, agent.export_tensors(), meta, next_episode);
    ck.meta.resume = serde_json::to_value(ResumeState {
        rng: agent.rng().clone(),
        counters: agent.counters(),
        next_episode,
        env_rngs,
        replay_sha256: Some(replay_sha256),
    })
    .ok();
    ck
}

/// The resume state stored in a checkpoint, if any.
pub fn resume_state(ck: &Checkpoint) -> Option<ResumeState> {
    ck.meta
        .resume
        .clone()
        .and_then(|v| serde_json::from_value::<ResumeState>(v).ok())
}

/// Rebuild an agent. `exact`: also restore Adam, the `policy_tau` average, RNG and
/// counters (resume); otherwise the online weights seed every network and Adam starts
/// fresh (a new stage).
pub fn agent_from(
    ck: &Checkpoint,
    cfg: AgentConfig,
    layout: Layout,
    seed: u64,
    exact: bool,
) -> anyhow::Result<Agent> {
    let mut named: Vec<(String, Vec<usize>, Vec<f32>)> = Vec::new();
    for (k, t) in &ck.tensors {
        if k.starts_with("q.") {
            named.push((k.clone(), t.shape.clone(), t.data.clone()));
            if !exact || !ck.has("target") {
                named.push((
                    k.replacen("q.", "target.", 1),
                    t.shape.clone(),
                    t.data.clone(),
                ));
            }
        } else if exact
            && (k.starts_with("target.") || k.starts_with("adam.") || k.starts_with("policy."))
        {
            named.push((k.clone(), t.shape.clone(), t.data.clone()));
        }
    }
    let step = if exact {
        ck.meta.adam_step.unwrap_or(0)
    } else {
        0
    };
    let mut agent = Agent::from_tensors(cfg, layout, &named, step, seed)?;
    if exact {
        if let Some(r) = ck
            .meta
            .resume
            .clone()
            .and_then(|v| serde_json::from_value::<ResumeState>(v).ok())
        {
            agent.set_rng(r.rng);
            agent.set_counters(r.counters);
        }
    }
    Ok(agent)
}

/// An agent that only acts: the checkpoint's online weights and stored agent config
/// (its action mode unless `mode` overrides it). It never learns, so its replay memory
/// holds one transition whatever batch or capacity the stored config names.
pub fn acting_agent(ck: &Checkpoint, mode: Option<ActionMode>, seed: u64) -> anyhow::Result<Agent> {
    let mut cfg: AgentConfig = ck
        .meta
        .agent
        .clone()
        .and_then(|v| serde_json::from_value(v).ok())
        .unwrap_or_default();
    cfg.hidden = ck.meta.hidden.clone();
    if let Some(m) = mode {
        cfg.mode = m;
    }
    cfg.replay.capacity = 1;
    cfg.batch = 1;
    agent_from(ck, cfg, ck.meta.layout.clone(), seed, false)
}

/// The next episode recorded in a checkpoint (0 when none).
pub fn next_episode(ck: &Checkpoint) -> u64 {
    ck.meta
        .resume
        .clone()
        .and_then(|v| serde_json::from_value::<ResumeState>(v).ok())
        .map(|r| r.next_episode)
        .unwrap_or(ck.meta.episodes)
}
