//! A sum tree over a fixed number of leaves (proportional prioritised replay).
//!
//! Leaves hold priorities (already raised to α by the caller); every inner node holds the
//! sum of its children, so the total is the root and a prefix-sum search is O(log n).
//! Sums are f64 so adding and removing millions of f32-sized priorities does not drift.
//! The tree is a flat array (node 1 = root, children of k are 2k and 2k+1, leaf i is
//! node `cap2 + i` with `cap2` the capacity rounded up to a power of two).
use rand::Rng;

#[derive(Debug, Clone)]
pub struct SumTree {
    capacity: usize,
    pub(crate) cap2: usize,
    pub(crate) nodes: Vec<f64>,
}

impl SumTree {
    /// All leaves start at priority 0.
    pub fn new(capacity: usize) -> Self {
        assert!(capacity > 0, "sum tree capacity must be > 0");
        let cap2 = capacity.next_power_of_two();
        SumTree {
            capacity,
            cap2,
            nodes: vec![0.0; 2 * cap2],
        }
    }

    pub fn capacity(&self) -> usize {
        self.capacity
    }

    /// Sum of all leaves.
    pub fn total(&self) -> f64 {
        self.nodes[1]
    }

    pub fn get(&self, i: usize) -> f64 {
        self.nodes[self.cap2 + i]
    }

    /// Set leaf `i` to `p >= 0`, O(log n).
    pub fn set(&mut self, i: usize, p: f64) {
        assert!(i < self.capacity, "sum tree index {i} out of range");
        assert!(
            p >= 0.0 && p.is_finite(),
            "sum tree priority must be finite and >= 0, got {p}"
        );
        let mut k = self.cap2 + i;
        self.nodes[k] = p;
        while k > 1 {
            k /= 2;
            self.nodes[k] = self.nodes[2 * k] + self.nodes[2 * k + 1];
        }
    }

    /// The leaf whose cumulative range contains `prefix` (clamped into [0, total)).
    ///
    /// Easy to get wrong: a prefix at (or, through rounding, beyond) a boundary must not
    /// land on a zero-priority leaf or on a leaf past the filled part. The descent only
    /// enters a child whose sum is > 0, so as long as the total is > 0 the leaf returned
    /// has a positive priority.
    pub fn find(&self, prefix: f64) -> usize {
        assert!(self.total() > 0.0, "sum tree: find on an empty tree");
        let mut x = prefix.max(0.0);
        let mut k = 1;
        while k < self.cap2 {
            let (l, r) = (self.nodes[2 * k], self.nodes[2 * k + 1]);
            if (x < l && l > 0.0) || r <= 0.0 {
                // `x` may exceed `l` here only when the right side is empty (rounding).
                x = x.min(l);
                k *= 2;
            } else {
                x -= l;
                k = 2 * k + 1;
            }
        }
        k - self.cap2
    }

    /// Stratified sampling (PER paper): split [0, total) into `n` equal segments and draw
    /// one uniform prefix in each.
    pub fn sample_stratified(&self, n: usize, rng: &mut impl Rng, out: &mut Vec<usize>) {
        out.clear();
        let seg = self.total() / n as f64;
        for j in 0..n {
            let u: f64 = rng.gen();
            out.push(self.find(seg * (j as f64 + u)));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn golden_totals_and_finds() {
        // leaves 1, 0, 3, 2, 4 (capacity 5 -> 8 leaves, the last three empty)
        let mut t = SumTree::new(5);
        for (i, p) in [1.0, 0.0, 3.0, 2.0, 4.0].into_iter().enumerate() {
            t.set(i, p);
        }
        assert_eq!(t.total(), 10.0);
        // cumulative ranges: [0,1)->0, [1,4)->2, [4,6)->3, [6,10)->4
        assert_eq!(t.find(0.0), 0);
        assert_eq!(t.find(0.999), 0);
        assert_eq!(t.find(1.0), 2); // not the zero leaf 1
        assert_eq!(t.find(3.9), 2);
        assert_eq!(t.find(4.0), 3);
        assert_eq!(t.find(6.0), 4);
        assert_eq!(t.find(9.999), 4);
        assert_eq!(t.find(10.0), 4); // at the total: last non-empty leaf, not leaf 5..7
        assert_eq!(t.find(1e9), 4);
        t.set(2, 0.5);
        assert_eq!(t.total(), 7.5);
        assert_eq!(t.find(1.4), 2);
        assert_eq!(t.find(1.5), 3);
    }

    #[test]
    fn property_totals_equal_sum_of_leaves() {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        for cap in [1, 2, 3, 17, 100, 1000] {
            let mut t = SumTree::new(cap);
            let mut leaves = vec![0.0f64; cap];
            for _ in 0..5000 {
                let i = rng.gen_range(0..cap);
                let p = if rng.gen_bool(0.1) {
                    0.0
                } else {
                    rng.gen_range(0.0..5.0)
                };
                t.set(i, p);
                leaves[i] = p;
                let s: f64 = leaves.iter().sum();
                assert!((t.total() - s).abs() < 1e-9 * s.max(1.0), "cap {cap}");
                if s > 0.0 {
                    let leaf = t.find(rng.gen_range(0.0..s));
                    assert!(
                        leaf < cap && leaves[leaf] > 0.0,
                        "cap {cap} found empty leaf {leaf}"
                    );
                }
            }
        }
    }

    #[test]
    fn sampling_frequencies_follow_priorities() {
        // Priorities 1..=8; 400,000 stratified draws. Each count is binomial-like with
        // sd <= sqrt(n·p) ≈ 300 (stratification only lowers it); allow 5 sd.
        let mut t = SumTree::new(8);
        for i in 0..8 {
            t.set(i, (i + 1) as f64);
        }
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let mut counts = [0usize; 8];
        let mut out = Vec::new();
        let draws = 400_000;
        for _ in 0..draws / 32 {
            t.sample_stratified(32, &mut rng, &mut out);
            for &i in &out {
                counts[i] += 1;
            }
        }
        for (i, &c) in counts.iter().enumerate() {
            let expect = draws as f64 * (i + 1) as f64 / 36.0;
            let sd = (draws as f64 * (i + 1) as f64 / 36.0).sqrt();
            assert!(
                (c as f64 - expect).abs() < 5.0 * sd,
                "leaf {i}: {c} vs {expect}"
            );
        }
    }

    #[test]
    fn stratified_covers_each_segment() {
        let mut t = SumTree::new(4);
        for i in 0..4 {
            t.set(i, 1.0);
        }
        let mut out = Vec::new();
        t.sample_stratified(4, &mut ChaCha8Rng::seed_from_u64(0), &mut out);
        assert_eq!(out, vec![0, 1, 2, 3]);
    }
}
