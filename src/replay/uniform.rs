//! Uniform FIFO replay: the oldest transition is overwritten when full; sampling is
//! uniform with replacement.
use super::{Batch, Storage, Transition};
use rand::Rng;

#[derive(Debug, Clone)]
pub struct UniformReplay {
    pub(crate) storage: Storage,
    idx: Vec<usize>,
}

impl UniformReplay {
    pub fn new(capacity: usize, n_in: usize, slots: usize) -> Self {
        UniformReplay {
            storage: Storage::new(capacity, n_in, slots),
            idx: Vec::new(),
        }
    }
    pub fn len(&self) -> usize {
        self.storage.len()
    }
    pub fn is_empty(&self) -> bool {
        self.storage.is_empty()
    }
    pub fn push(&mut self, t: &Transition) {
        self.storage.push(t);
    }
    pub fn sample_into(&mut self, n: usize, rng: &mut impl Rng, b: &mut Batch) {
        assert!(!self.is_empty(), "uniform replay: sample from empty memory");
        let len = self.len();
        self.idx.clear();
        self.idx.extend((0..n).map(|_| rng.gen_range(0..len)));
        self.storage.gather(&self.idx, b);
        b.weights.clear();
        b.weights.resize(n, 1.0);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn fifo_overwrites_oldest() {
        let mut r = UniformReplay::new(3, 1, 1);
        for k in 0..5 {
            let o = [k as f32];
            r.push(&Transition {
                obs: &o,
                actions: &[k],
                reward: k as f32,
                next_obs: &o,
                terminated: k == 4,
            });
        }
        assert_eq!(r.len(), 3);
        let mut b = Batch::default();
        r.sample_into(200, &mut rand_chacha::ChaCha8Rng::seed_from_u64(0), &mut b);
        let mut seen: Vec<_> = b.reward.iter().map(|&x| x as usize).collect();
        seen.sort();
        seen.dedup();
        assert_eq!(seen, vec![2, 3, 4]);
        for (i, &rw) in b.reward.iter().enumerate() {
            assert_eq!(b.actions[i], rw as usize);
            assert_eq!(b.terminated[i], rw == 4.0);
            assert_eq!(b.obs[i], rw);
        }
    }
}
