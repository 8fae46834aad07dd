//! Proportional prioritised replay (Schaul et al. 2016).
//!
//! ```text
//!  p_i = |δ_i| + ε_p,   stored q_i = p_i^α,   P(i) = q_i / Σ_k q_k
//!  w_i = (N·P(i))^-β / max_j w_j
//! ```
//!
//! New transitions get the largest p seen so far (1 at the start), so each is replayed at
//! least once soon. The IS weights are normalised by the maximum **over the sampled
//! batch** (the common practical choice, e.g. Dopamine/OpenAI baselines use the batch or
//! the global min P; we use the batch), so weights are in (0, 1] and the largest is 1.
use super::{Batch, ReplayConfig, Storage, SumTree, Transition};
use rand::Rng;

#[derive(Debug, Clone)]
pub struct PrioritizedReplay {
    pub(crate) storage: Storage,
    pub(crate) tree: SumTree,
    alpha: f64,
    eps: f64,
    /// max p (before α) seen so far.
    pub(crate) max_priority: f64,
    idx: Vec<usize>,
}

impl PrioritizedReplay {
    pub fn new(cfg: &ReplayConfig, n_in: usize, slots: usize) -> Self {
        PrioritizedReplay {
            storage: Storage::new(cfg.capacity, n_in, slots),
            tree: SumTree::new(cfg.capacity),
            alpha: cfg.alpha,
            eps: cfg.eps,
            max_priority: 1.0,
            idx: Vec::new(),
        }
    }
    pub fn len(&self) -> usize {
        self.storage.len()
    }
    pub fn is_empty(&self) -> bool {
        self.storage.is_empty()
    }
    pub fn tree(&self) -> &SumTree {
        &self.tree
    }
    pub fn max_priority(&self) -> f64 {
        self.max_priority
    }
    pub fn push(&mut self, t: &Transition) {
        let i = self.storage.push(t);
        self.tree.set(i, self.max_priority.powf(self.alpha));
    }

    /// Stratified sample of `n` with IS weights for exponent `beta`.
    pub fn sample_into(&mut self, n: usize, beta: f64, rng: &mut impl Rng, b: &mut Batch) {
        assert!(
            !self.is_empty(),
            "prioritized replay: sample from empty memory"
        );
        self.tree.sample_stratified(n, rng, &mut self.idx);
        self.storage.gather(&self.idx, b);
        is_weights(&self.tree, &self.idx, self.len(), beta, &mut b.weights);
    }

    /// `p = |δ| + ε_p`, stored as p^α; also raises the running max.
    pub fn update_priorities(&mut self, indices: &[usize], abs_td: &[f32]) {
        for (&i, &d) in indices.iter().zip(abs_td) {
            let p = d.abs() as f64 + self.eps;
            self.max_priority = self.max_priority.max(p);
            self.tree.set(i, p.powf(self.alpha));
        }
    }
}

/// `w_i = (N·P(i))^-β / max_j w_j` over the batch `indices`.
pub fn is_weights(tree: &SumTree, indices: &[usize], n: usize, beta: f64, out: &mut Vec<f32>) {
    let total = tree.total();
    out.clear();
    // Easy to get wrong: the largest weight belongs to the SMALLEST P in the batch.
    let raw: Vec<f64> = indices
        .iter()
        .map(|&i| (n as f64 * tree.get(i) / total).powf(-beta))
        .collect();
    let max = raw.iter().cloned().fold(0.0, f64::max);
    out.extend(raw.iter().map(|w| (w / max) as f32));
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::replay::ReplayKind;
    use rand::SeedableRng;

    fn cfg(alpha: f64) -> ReplayConfig {
        ReplayConfig {
            kind: ReplayKind::Prioritized,
            capacity: 4,
            alpha,
            beta0: 0.5,
            eps: 0.01,
        }
    }

    fn push(r: &mut PrioritizedReplay, k: usize) {
        let o = [k as f32];
        r.push(&Transition {
            obs: &o,
            actions: &[0],
            reward: k as f32,
            next_obs: &o,
            terminated: false,
        });
    }

    #[test]
    fn is_weights_golden() {
        // priorities (after α) 1, 2, 3, 4: total 10, N = 4 -> N·P = 0.4, 0.8, 1.2, 1.6
        let mut t = SumTree::new(4);
        for i in 0..4 {
            t.set(i, (i + 1) as f64);
        }
        let mut w = Vec::new();
        is_weights(&t, &[0, 1, 2, 3], 4, 0.5, &mut w);
        // (N·P)^-0.5 / max = sqrt(0.4 / N·P)
        let expect = [1.0, 0.5f64.sqrt(), (1.0f64 / 3.0).sqrt(), 0.5];
        for (a, e) in w.iter().zip(expect) {
            assert!((*a as f64 - e).abs() < 1e-6, "{w:?}");
        }
        // batch max: only leaves 2 and 3 sampled -> leaf 2 gets 1
        is_weights(&t, &[3, 2], 4, 1.0, &mut w);
        assert!((w[0] - 0.75).abs() < 1e-6 && w[1] == 1.0, "{w:?}");
    }

    #[test]
    fn priorities_follow_td_errors_and_max() {
        let mut r = PrioritizedReplay::new(&cfg(0.5), 1, 1);
        push(&mut r, 0);
        push(&mut r, 1);
        assert_eq!(r.tree().total(), 2.0); // both at max 1^α
        r.update_priorities(&[0, 1], &[3.99, 0.99]);
        assert!((r.tree().get(0) - 2.0).abs() < 1e-6);
        assert!((r.tree().get(1) - 1.0).abs() < 1e-6);
        assert!((r.max_priority() - 4.0).abs() < 1e-6);
        push(&mut r, 2); // new at max p = 4 -> 4^0.5 = 2
        assert!((r.tree().get(2) - 2.0).abs() < 1e-6);
        let mut b = Batch::default();
        r.sample_into(
            3,
            0.5,
            &mut rand_chacha::ChaCha8Rng::seed_from_u64(0),
            &mut b,
        );
        assert_eq!(b.len(), 3);
        assert!(b.weights.iter().all(|&w| w > 0.0 && w <= 1.0));
        assert!(b.weights.contains(&1.0));
    }

    #[test]
    fn sampling_frequency_follows_p_alpha() {
        // |δ| = 0, 1, 3 (+ε 0.01) with α = 0.6: expected P ∝ p^α. 60,000 draws; each count
        // within 5 sd (sd ≤ sqrt(n·P)).
        let mut c = cfg(0.6);
        c.capacity = 3;
        let mut r = PrioritizedReplay::new(&c, 1, 1);
        for k in 0..3 {
            push(&mut r, k);
        }
        r.update_priorities(&[0, 1, 2], &[0.0, 1.0, 3.0]);
        let q: Vec<f64> = [0.01f64, 1.01, 3.01].iter().map(|p| p.powf(0.6)).collect();
        let s: f64 = q.iter().sum();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let mut b = Batch::default();
        let mut counts = [0f64; 3];
        let n = 60_000;
        for _ in 0..n / 60 {
            r.sample_into(60, 0.5, &mut rng, &mut b);
            for &i in &b.indices {
                counts[i] += 1.0;
            }
        }
        for i in 0..3 {
            let e = n as f64 * q[i] / s;
            assert!(
                (counts[i] - e).abs() < 5.0 * e.sqrt() + 1.0,
                "{i}: {} vs {e}",
                counts[i]
            );
        }
    }
}
