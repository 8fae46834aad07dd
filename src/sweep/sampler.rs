//! Samplers: where the next trial goes. One trait for grid, random and bayes, and the
//! sweep driver speaks only to it.
use super::space::Space;
use rand::{Rng, SeedableRng};
use serde::{Deserialize, Serialize};

/// What a sampler knows when it proposes: the finished trials (point in the unit cube,
/// objective to MINIMISE) and the points of trials still running (no result yet).
#[derive(Debug, Clone, Default)]
pub struct History {
    pub done: Vec<(Vec<f64>, f64)>,
    pub running: Vec<Vec<f64>>,
    /// Points of every trial proposed before, failed ones included (a failed trial has
    /// no objective, so it is not in `done`, but proposing it again would waste a trial).
    pub tried: Vec<Vec<f64>>,
}

impl History {
    /// Every point proposed so far: done, running and `tried`.
    pub fn all_points(&self) -> impl Iterator<Item = &Vec<f64>> {
        self.done
            .iter()
            .map(|(p, _)| p)
            .chain(&self.running)
            .chain(&self.tried)
    }
}

/// Proposes trial `k`'s point in `[0, 1]^d`. Implementations are deterministic given
/// their seed, `k` and the history, so a sweep can be replayed; the sweep's source also
/// records every proposal, so a resumed sweep never asks twice.
pub trait Sampler: Send {
    /// None: nothing left to propose (a grid that is exhausted).
    fn propose(&mut self, k: usize, history: &History) -> Option<Vec<f64>>;
    /// A note on how the last proposal was made (for the progress display).
    fn note(&self) -> String {
        String::new()
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Method {
    Grid,
    Random,
    Bayes,
}

impl Method {
    pub fn name(&self) -> &'static str {
        match self {
            Method::Grid => "grid",
            Method::Random => "random",
            Method::Bayes => "bayes",
        }
    }
}

/// Every grid point in row-major order, each once.
pub struct GridSampler {
    space: Space,
}

impl GridSampler {
    pub fn new(space: Space) -> Self {
        GridSampler { space }
    }
}

impl Sampler for GridSampler {
    fn propose(&mut self, k: usize, _: &History) -> Option<Vec<f64>> {
        self.space.grid_point(k)
    }
}

/// Independent uniform points; point `k` depends only on the seed and `k`.
pub struct RandomSampler {
    dims: usize,
    seed: u64,
}

impl RandomSampler {
    pub fn new(dims: usize, seed: u64) -> Self {
        RandomSampler { dims, seed }
    }
}

/// The RNG for trial `k` of a sweep seeded with `seed`.
pub fn trial_rng(seed: u64, k: usize) -> rand_chacha::ChaCha8Rng {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(k as u64 + 1);
    rng
}

pub fn uniform_point(rng: &mut impl Rng, dims: usize) -> Vec<f64> {
    (0..dims).map(|_| rng.gen::<f64>()).collect()
}

impl Sampler for RandomSampler {
    fn propose(&mut self, k: usize, _: &History) -> Option<Vec<f64>> {
        Some(uniform_point(&mut trial_rng(self.seed, k), self.dims))
    }
}
