//! Statistics over seeds, after rliable (Agarwal et al., NeurIPS 2021): the interquartile
//! mean, percentile-bootstrap confidence intervals (seeded), and the probability of
//! improvement. With one task per report the stratified bootstrap is the plain bootstrap
//! over seeds.
use rand::{Rng, SeedableRng};

/// Median (mean of the two middle values for an even count). NaN for an empty list.
pub fn median(xs: &[f64]) -> f64 {
    if xs.is_empty() {
        return f64::NAN;
    }
    let mut v = xs.to_vec();
    v.sort_by(|a, b| a.total_cmp(b));
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        (v[n / 2 - 1] + v[n / 2]) / 2.0
    }
}

pub fn mean(xs: &[f64]) -> f64 {
    if xs.is_empty() {
        return f64::NAN;
    }
    xs.iter().sum::<f64>() / xs.len() as f64
}

/// Interquartile mean: the mean of the middle half, `floor(n/4)` values cut from each end
/// (scipy's `trim_mean(x, 0.25)`, which rliable uses). For n < 4 nothing is cut.
pub fn iqm(xs: &[f64]) -> f64 {
    if xs.is_empty() {
        return f64::NAN;
    }
    let mut v = xs.to_vec();
    v.sort_by(|a, b| a.total_cmp(b));
    let cut = v.len() / 4;
    mean(&v[cut..v.len() - cut])
}

/// A percentile bootstrap CI of `stat` over `xs`: `resamples` resamples with replacement
/// (seeded), the (1-level)/2 and (1+level)/2 quantiles of the statistic.
pub fn bootstrap_ci(
    xs: &[f64],
    stat: impl Fn(&[f64]) -> f64,
    resamples: usize,
    level: f64,
    seed: u64,
) -> (f64, f64) {
    if xs.is_empty() {
        return (f64::NAN, f64::NAN);
    }
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let mut buf = vec![0.0; xs.len()];
    let mut stats: Vec<f64> = (0..resamples)
        .map(|_| {
            for b in buf.iter_mut() {
                *b = xs[rng.gen_range(0..xs.len())];
            }
            stat(&buf)
        })
        .collect();
    stats.sort_by(|a, b| a.total_cmp(b));
    (
        quantile(&stats, (1.0 - level) / 2.0),
        quantile(&stats, (1.0 + level) / 2.0),
    )
}

/// Linear-interpolated quantile of sorted values (numpy's default).
pub fn quantile(sorted: &[f64], q: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let pos = q.clamp(0.0, 1.0) * (sorted.len() - 1) as f64;
    let (lo, hi) = (pos.floor() as usize, pos.ceil() as usize);
    sorted[lo] + (sorted[hi] - sorted[lo]) * (pos - lo as f64)
}

/// P(A better than B): over every pair (a, b), 1 if a is better, 1/2 on a tie.
/// `lower_is_better` for episodes to target.
pub fn prob_improvement(a: &[f64], b: &[f64], lower_is_better: bool) -> f64 {
    if a.is_empty() || b.is_empty() {
        return f64::NAN;
    }
    let mut s = 0.0;
    for &x in a {
        for &y in b {
            let better = if lower_is_better { x < y } else { x > y };
            s += if x == y {
                0.5
            } else if better {
                1.0
            } else {
                0.0
            };
        }
    }
    s / (a.len() * b.len()) as f64
}

/// A two-sample percentile bootstrap of `stat(a, b)`: A and B resampled independently.
pub fn bootstrap_ci2(
    a: &[f64],
    b: &[f64],
    stat: impl Fn(&[f64], &[f64]) -> f64,
    resamples: usize,
    level: f64,
    seed: u64,
) -> (f64, f64) {
    if a.is_empty() || b.is_empty() {
        return (f64::NAN, f64::NAN);
    }
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let (mut ra, mut rb) = (vec![0.0; a.len()], vec![0.0; b.len()]);
    let mut stats: Vec<f64> = (0..resamples)
        .map(|_| {
            for v in ra.iter_mut() {
                *v = a[rng.gen_range(0..a.len())];
            }
            for v in rb.iter_mut() {
                *v = b[rng.gen_range(0..b.len())];
            }
            stat(&ra, &rb)
        })
        .collect();
    stats.sort_by(|x, y| x.total_cmp(y));
    (
        quantile(&stats, (1.0 - level) / 2.0),
        quantile(&stats, (1.0 + level) / 2.0),
    )
}

/// Episodes to target, censored: a seed that never reached it counts at its budget.
pub fn censored(reached: Option<u64>, budget: u64) -> f64 {
    reached.unwrap_or(budget) as f64
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn iqm_of_known_lists() {
        // 8 values: cut 2 from each end -> mean of [3, 4, 5, 6] = 4.5.
        assert_eq!(iqm(&[8.0, 1.0, 7.0, 2.0, 6.0, 3.0, 5.0, 4.0]), 4.5);
        // 5 values: cut 1 from each end -> mean of [2, 3, 100] = 35.
        assert_eq!(iqm(&[1.0, 2.0, 3.0, 100.0, 1000.0]), 35.0);
        // Fewer than 4: the plain mean.
        assert_eq!(iqm(&[1.0, 2.0, 6.0]), 3.0);
        assert_eq!(median(&[3.0, 1.0, 2.0, 10.0]), 2.5);
    }

    #[test]
    fn percentile_bootstrap_on_a_tiny_sample() {
        // Every resample of a constant list has the same mean.
        assert_eq!(bootstrap_ci(&[2.0; 5], mean, 2000, 0.95, 1), (2.0, 2.0));
        // Two values {0, 1}, mean of 2 draws: 0 w.p. 1/4, 0.5 w.p. 1/2, 1 w.p. 1/4, so
        // the 2.5% and 97.5% quantiles are 0 and 1.
        let (lo, hi) = bootstrap_ci(&[0.0, 1.0], mean, 2000, 0.95, 7);
        assert_eq!((lo, hi), (0.0, 1.0));
        // The same seed gives the same interval; a 50% interval is narrower.
        let x = [1.0, 5.0, 2.0, 9.0, 4.0, 4.0, 7.0];
        assert_eq!(
            bootstrap_ci(&x, iqm, 2000, 0.95, 3),
            bootstrap_ci(&x, iqm, 2000, 0.95, 3)
        );
        let (a, b) = bootstrap_ci(&x, mean, 2000, 0.95, 3);
        let (c, d) = bootstrap_ci(&x, mean, 2000, 0.5, 3);
        assert!(a <= c && d <= b && a < b, "{a} {b} {c} {d}");
        assert_eq!(quantile(&[1.0, 2.0, 3.0, 4.0], 0.5), 2.5);
    }

    #[test]
    fn probability_of_improvement_and_censoring() {
        // A = {1, 2}, B = {2, 3}, lower is better: pairs (1,2) (1,3) (2,3) win, (2,2) ties.
        assert_eq!(prob_improvement(&[1.0, 2.0], &[2.0, 3.0], true), 3.5 / 4.0);
        assert_eq!(prob_improvement(&[1.0, 2.0], &[2.0, 3.0], false), 0.5 / 4.0);
        assert_eq!(censored(Some(300), 2000), 300.0);
        assert_eq!(censored(None, 2000), 2000.0);
        // Censoring changes the IQM: seeds that never reached count at the budget.
        let xs: Vec<f64> = [Some(100), Some(200), None, Some(150)]
            .iter()
            .map(|&r| censored(r, 1000))
            .collect();
        assert_eq!(iqm(&xs), 175.0);
    }
}
