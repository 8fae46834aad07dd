//! Replay memories: uniform FIFO and proportional prioritised (sum tree), over one flat
//! preallocated transition storage (no `Vec` per transition).
use rand::Rng;
use serde::{Deserialize, Serialize};

pub mod prioritized;
pub mod snapshot;
pub mod sum_tree;
pub mod uniform;

pub use prioritized::PrioritizedReplay;
pub use sum_tree::SumTree;
pub use uniform::UniformReplay;

#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ReplayKind {
    Uniform,
    #[default]
    Prioritized,
}

/// `agent.replay` in a curriculum.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ReplayConfig {
    pub kind: ReplayKind,
    pub capacity: usize,
    /// Priority exponent α (0 = uniform).
    pub alpha: f64,
    /// IS-weight exponent at the start of the stage; annealed linearly to 1.
    pub beta0: f64,
    /// ε_p in `p = |δ| + ε_p`.
    pub eps: f64,
}

impl Default for ReplayConfig {
    fn default() -> Self {
        ReplayConfig {
            kind: ReplayKind::Prioritized,
            capacity: 300_000,
            alpha: 0.6,
            beta0: 0.5,
            eps: 1e-6,
        }
    }
}

impl ReplayConfig {
    /// β after `fraction` (0..=1) of the stage: β0 + (1 - β0)·fraction.
    pub fn beta(&self, fraction: f64) -> f64 {
        self.beta0 + (1.0 - self.beta0) * fraction.clamp(0.0, 1.0)
    }
}

/// One transition to store. `actions` has one entry in single-action mode, one per
/// actuator group in simultaneous mode (indices into the layout's outputs).
#[derive(Debug, Clone, Copy)]
pub struct Transition<'a> {
    pub obs: &'a [f32],
    pub actions: &'a [usize],
    pub reward: f32,
    pub next_obs: &'a [f32],
    /// Goal reached: the target does not bootstrap. (Truncated steps are stored with
    /// `terminated = false`: they bootstrap.)
    pub terminated: bool,
}

/// A sampled minibatch, row-major; reused between samples to avoid allocation.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Batch {
    pub indices: Vec<usize>,
    pub obs: Vec<f32>,
    pub next_obs: Vec<f32>,
    pub reward: Vec<f32>,
    pub terminated: Vec<bool>,
    /// `len * slots` action indices.
    pub actions: Vec<usize>,
    /// Importance-sampling weights (1 for uniform replay).
    pub weights: Vec<f32>,
}

impl Batch {
    pub fn len(&self) -> usize {
        self.indices.len()
    }
    pub fn is_empty(&self) -> bool {
        self.indices.is_empty()
    }
}

/// Flat FIFO ring storage of transitions.
///
/// Bytes per transition: `2·4·n_in` (obs, next_obs) + 4 (reward) + 1 (flags) +
/// `2·slots` (u16 actions).
#[derive(Debug, Clone)]
pub struct Storage {
    pub(crate) capacity: usize,
    pub(crate) n_in: usize,
    pub(crate) slots: usize,
    pub(crate) obs: Vec<f32>,
    pub(crate) next_obs: Vec<f32>,
    pub(crate) reward: Vec<f32>,
    pub(crate) terminated: Vec<u8>,
    pub(crate) actions: Vec<u16>,
    pub(crate) len: usize,
    pub(crate) next: usize,
}

impl Storage {
    pub fn new(capacity: usize, n_in: usize, slots: usize) -> Self {
        assert!(capacity > 0 && slots > 0);
        Storage {
            capacity,
            n_in,
            slots,
            obs: vec![0.0; capacity * n_in],
            next_obs: vec![0.0; capacity * n_in],
            reward: vec![0.0; capacity],
            terminated: vec![0; capacity],
            actions: vec![0; capacity * slots],
            len: 0,
            next: 0,
        }
    }
    pub fn len(&self) -> usize {
        self.len
    }
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }
    pub fn capacity(&self) -> usize {
        self.capacity
    }
    pub fn bytes_per_transition(n_in: usize, slots: usize) -> usize {
        2 * 4 * n_in + 4 + 1 + 2 * slots
    }
    /// Store, overwriting the oldest when full; returns the slot written.
    pub fn push(&mut self, t: &Transition) -> usize {
        assert_eq!(t.obs.len(), self.n_in, "replay: obs length");
        assert_eq!(t.next_obs.len(), self.n_in, "replay: next_obs length");
        assert_eq!(t.actions.len(), self.slots, "replay: action slots");
        let i = self.next;
        let n = self.n_in;
        self.obs[i * n..(i + 1) * n].copy_from_slice(t.obs);
        self.next_obs[i * n..(i + 1) * n].copy_from_slice(t.next_obs);
        self.reward[i] = t.reward;
        self.terminated[i] = t.terminated as u8;
        for (d, &a) in self.actions[i * self.slots..(i + 1) * self.slots]
            .iter_mut()
            .zip(t.actions)
        {
            *d = u16::try_from(a).expect("action index fits u16");
        }
        self.next = (i + 1) % self.capacity;
        self.len = (self.len + 1).min(self.capacity);
        i
    }
    /// Fill `b` with the transitions at `indices` (weights are left to the caller).
    pub fn gather(&self, indices: &[usize], b: &mut Batch) {
        let n = self.n_in;
        b.indices.clear();
        b.indices.extend_from_slice(indices);
        b.obs.clear();
        b.next_obs.clear();
        b.reward.clear();
        b.terminated.clear();
        b.actions.clear();
        for &i in indices {
            b.obs.extend_from_slice(&self.obs[i * n..(i + 1) * n]);
            b.next_obs
                .extend_from_slice(&self.next_obs[i * n..(i + 1) * n]);
            b.reward.push(self.reward[i]);
            b.terminated.push(self.terminated[i] != 0);
            b.actions.extend(
                self.actions[i * self.slots..(i + 1) * self.slots]
                    .iter()
                    .map(|&a| a as usize),
            );
        }
    }
}

/// Either replay memory.
#[derive(Debug, Clone)]
pub enum Replay {
    Uniform(UniformReplay),
    Prioritized(PrioritizedReplay),
}

impl Replay {
    pub fn new(cfg: &ReplayConfig, n_in: usize, slots: usize) -> Self {
        match cfg.kind {
            ReplayKind::Uniform => Replay::Uniform(UniformReplay::new(cfg.capacity, n_in, slots)),
            ReplayKind::Prioritized => {
                Replay::Prioritized(PrioritizedReplay::new(cfg, n_in, slots))
            }
        }
    }
    pub fn len(&self) -> usize {
        match self {
            Replay::Uniform(r) => r.len(),
            Replay::Prioritized(r) => r.len(),
        }
    }
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
    pub fn push(&mut self, t: &Transition) {
        match self {
            Replay::Uniform(r) => r.push(t),
            Replay::Prioritized(r) => r.push(t),
        }
    }
    /// Sample `n` transitions into `b`; `beta` is only used by prioritised replay.
    pub fn sample_into(&mut self, n: usize, beta: f64, rng: &mut impl Rng, b: &mut Batch) {
        match self {
            Replay::Uniform(r) => r.sample_into(n, rng, b),
            Replay::Prioritized(r) => r.sample_into(n, beta, rng, b),
        }
    }
    /// After a learning step: new priorities from |δ| (no-op for uniform replay).
    pub fn update_priorities(&mut self, indices: &[usize], abs_td: &[f32]) {
        if let Replay::Prioritized(r) = self {
            r.update_priorities(indices, abs_td);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn memory_for_the_e8_net() {
        // 15 inputs; single mode 1 action slot, simultaneous 7 (one per actuator)
        assert_eq!(Storage::bytes_per_transition(15, 1), 127);
        assert_eq!(Storage::bytes_per_transition(15, 7), 139);
        let s = Storage::new(1000, 15, 7);
        let bytes = s.obs.len() * 4
            + s.next_obs.len() * 4
            + s.reward.len() * 4
            + s.terminated.len()
            + s.actions.len() * 2;
        assert_eq!(bytes, 139 * 1000);
    }
}
