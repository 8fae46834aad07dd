//! Statistics over seeds, after rliable (Agarwal et al., NeurIPS 2021): the interquartile
//! mean, percentile-bootstrap confidence intervals (seeded), and the probability of
//! improvement. With one task per report the stratified bootstrap is the plain bootstrap
//! over seeds.
//!
//! For comparing two stages, the percentile interval under-covers at a handful of seeds
//! (five seeds gave P = 0.98 [0.88, 1.00] where ten gave 0.72 [0.49, 0.92]), so `compare`
//! also uses a bias-corrected and accelerated (BCa) interval (Efron 1987) and a
//! permutation test of the same statistic, exact when the splits are few enough to
//! enumerate, else Monte Carlo (seeded). Both follow scipy.stats (`bootstrap` with
//! `method="BCa"`, `permutation_test` with `permutation_type="independent"`), and the
//! tests check them against numbers scipy gives.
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

/// The sorted bootstrap distribution of `stat(a, b)`: `resamples` draws with A and B
/// resampled independently (seeded). Empty if a side is empty.
pub fn bootstrap_dist2(
    a: &[f64],
    b: &[f64],
    stat: impl Fn(&[f64], &[f64]) -> f64,
    resamples: usize,
    seed: u64,
) -> Vec<f64> {
    if a.is_empty() || b.is_empty() {
        return Vec::new();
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
    stats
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
    let stats = bootstrap_dist2(a, b, stat, resamples, seed);
    (
        quantile(&stats, (1.0 - level) / 2.0),
        quantile(&stats, (1.0 + level) / 2.0),
    )
}

/// The standard normal distribution function Φ.
pub fn norm_cdf(z: f64) -> f64 {
    0.5 * libm::erfc(-z / std::f64::consts::SQRT_2)
}

/// Φ⁻¹, the standard normal quantile: Acklam's rational approximation (relative error
/// 1.2e-9), then one Halley step on Φ, which brings it to double precision.
/// ±∞ at 0 and 1, NaN outside [0, 1].
pub fn norm_ppf(p: f64) -> f64 {
    if p.is_nan() || !(0.0..=1.0).contains(&p) {
        return f64::NAN;
    }
    if p == 0.0 {
        return f64::NEG_INFINITY;
    }
    if p == 1.0 {
        return f64::INFINITY;
    }
    const A: [f64; 6] = [
        -3.969683028665376e1,
        2.209460984245205e2,
        -2.759285104469687e2,
        1.38357751867269e2,
        -3.066479806614716e1,
        2.506628277459239,
    ];
    const B: [f64; 5] = [
        -5.447609879822406e1,
        1.615858368580409e2,
        -1.556989798598866e2,
        6.680131188771972e1,
        -1.328068155288572e1,
    ];
    const C: [f64; 6] = [
        -7.784894002430293e-3,
        -3.223964580411365e-1,
        -2.400758277161838,
        -2.549732539343734,
        4.374664141464968,
        2.938163982698783,
    ];
    const D: [f64; 4] = [
        7.784695709041462e-3,
        3.224671290700398e-1,
        2.445134137142996,
        3.754408661907416,
    ];
    let tail = |q: f64| {
        (((((C[0] * q + C[1]) * q + C[2]) * q + C[3]) * q + C[4]) * q + C[5])
            / ((((D[0] * q + D[1]) * q + D[2]) * q + D[3]) * q + 1.0)
    };
    let x = if p < 0.02425 {
        tail((-2.0 * p.ln()).sqrt())
    } else if p > 1.0 - 0.02425 {
        -tail((-2.0 * (1.0 - p).ln()).sqrt())
    } else {
        let q = p - 0.5;
        let r = q * q;
        (((((A[0] * r + A[1]) * r + A[2]) * r + A[3]) * r + A[4]) * r + A[5]) * q
            / (((((B[0] * r + B[1]) * r + B[2]) * r + B[3]) * r + B[4]) * r + 1.0)
    };
    // Halley: e = Φ(x) - p, u = e √(2π) e^{x²/2}, x -= u / (1 + x u / 2).
    let e = norm_cdf(x) - p;
    let u = e * (2.0 * std::f64::consts::PI).sqrt() * (x * x / 2.0).exp();
    x - u / (1.0 + x * u / 2.0)
}

/// The BCa acceleration from jackknife values, one list per sample (scipy's
/// multi-sample form): for sample j with n_j values, leave each out in turn to get
/// θ_(i); with U_i = (n_j - 1)(mean θ_(·) - θ_(i)),
///
///     a = Σ_j Σ_i U_i³ / n_j³  /  ( 6 (Σ_j Σ_i U_i² / n_j²)^{3/2} ).
///
/// 0 when every jackknife value is the same (nothing to correct).
pub fn bca_acceleration(jackknife: &[Vec<f64>]) -> f64 {
    let (mut num, mut den) = (0.0, 0.0);
    for th in jackknife {
        let n = th.len() as f64;
        let m = mean(th);
        for t in th {
            let u = (n - 1.0) * (m - t);
            num += u.powi(3) / n.powi(3);
            den += u.powi(2) / n.powi(2);
        }
    }
    if den <= 0.0 || !den.is_finite() {
        return 0.0;
    }
    num / (6.0 * den.powf(1.5))
}

/// The two quantile levels BCa reads off the bootstrap distribution, for the estimate
/// `theta`, the sorted bootstrap values `boot`, acceleration `a` and a `level` interval:
///
///     z0 = Φ⁻¹( (#{θ* < θ} + #{θ* ≤ θ}) / 2B )        (ties count half: scipy's rule)
///     α1 = Φ( z0 + (z0 + z_α) / (1 - a (z0 + z_α)) ),  α = (1 - level) / 2
///     α2 = the same with z_{1-α}.
///
/// Easy to get wrong: the bias correction z0 enters twice, and with a = 0 and z0 = 0
/// this is the percentile interval. None when z0 is infinite (every bootstrap value on
/// one side of θ): no correction can be estimated.
pub fn bca_levels(theta: f64, boot: &[f64], a: f64, level: f64) -> Option<(f64, f64)> {
    let b = boot.len() as f64;
    if boot.is_empty() || !theta.is_finite() {
        return None;
    }
    let gamma = (theta * 1e-14).abs();
    let below = boot.iter().filter(|&&t| t < theta - gamma).count() as f64;
    let at_or_below = boot.iter().filter(|&&t| t <= theta + gamma).count() as f64;
    let z0 = norm_ppf((below + at_or_below) / (2.0 * b));
    if !z0.is_finite() {
        return None;
    }
    let alpha = (1.0 - level) / 2.0;
    let adjust = |z: f64| {
        let num = z0 + z;
        norm_cdf(z0 + num / (1.0 - a * num))
    };
    Some((adjust(norm_ppf(alpha)), adjust(norm_ppf(1.0 - alpha))))
}

/// A two-sample bias-corrected and accelerated bootstrap interval of `stat(a, b)` from
/// its sorted bootstrap distribution `boot` (see [`bootstrap_dist2`]): NaN when a side
/// has fewer than 2 values (no jackknife) or the correction cannot be estimated.
pub fn bca_ci2(
    a: &[f64],
    b: &[f64],
    stat: impl Fn(&[f64], &[f64]) -> f64,
    boot: &[f64],
    level: f64,
) -> (f64, f64) {
    if a.len() < 2 || b.len() < 2 {
        return (f64::NAN, f64::NAN);
    }
    let leave_out = |xs: &[f64], i: usize| -> Vec<f64> {
        xs.iter()
            .enumerate()
            .filter(|&(k, _)| k != i)
            .map(|(_, &v)| v)
            .collect()
    };
    let jack_a: Vec<f64> = (0..a.len()).map(|i| stat(&leave_out(a, i), b)).collect();
    let jack_b: Vec<f64> = (0..b.len()).map(|i| stat(a, &leave_out(b, i))).collect();
    let acc = bca_acceleration(&[jack_a, jack_b]);
    match bca_levels(stat(a, b), boot, acc, level) {
        Some((lo, hi)) => (quantile(boot, lo), quantile(boot, hi)),
        None => (f64::NAN, f64::NAN),
    }
}

/// A permutation test's result for a statistic T(a, b).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Permutation {
    /// P(T ≥ observed) under random relabelling of the pooled values.
    pub p_greater: f64,
    /// P(T ≤ observed).
    pub p_less: f64,
    /// Two-sided: min(1, 2 min(p_greater, p_less)) (scipy's rule).
    pub p_two_sided: f64,
    /// Every split of the pooled values was enumerated (else Monte Carlo).
    pub exact: bool,
    /// The splits enumerated, or the random relabellings drawn.
    pub permutations: usize,
}

/// Splits enumerated exactly up to this many (C(20, 10) = 184,756: ten seeds a side is
/// exact); beyond, [`PERMUTATIONS`] random relabellings.
pub const EXACT_PERMUTATIONS: usize = 200_000;

/// Random relabellings of a Monte Carlo permutation test.
pub const PERMUTATIONS: usize = 20_000;

/// C(n, k), saturating.
fn choose(n: usize, k: usize) -> usize {
    let k = k.min(n - k.min(n));
    let mut c: u128 = 1;
    for i in 0..k {
        c = c * (n - i) as u128 / (i + 1) as u128;
        if c > usize::MAX as u128 {
            return usize::MAX;
        }
    }
    c as usize
}

/// A permutation test of `stat(a, b)` (two independent samples): the values are pooled
/// and every split into |a| and |b| values (exact, when there are at most
/// [`EXACT_PERMUTATIONS`]), or `resamples` random splits (seeded), gives the statistic's
/// null distribution.
///
///     exact:        p_greater = #{T_π ≥ t} / N      (the observed split is one of the N)
///     Monte Carlo:  p_greater = (#{T_π ≥ t} + 1) / (B + 1)
///
/// Ties within a relative 1e-14 of t count as equal, as in scipy. NaN p-values when a
/// side is empty.
pub fn permutation_test(
    a: &[f64],
    b: &[f64],
    stat: impl Fn(&[f64], &[f64]) -> f64,
    resamples: usize,
    seed: u64,
) -> Permutation {
    let (n, m) = (a.len(), b.len());
    if n == 0 || m == 0 {
        return Permutation {
            p_greater: f64::NAN,
            p_less: f64::NAN,
            p_two_sided: f64::NAN,
            exact: false,
            permutations: 0,
        };
    }
    let t = stat(a, b);
    let gamma = (t * 1e-14).abs();
    let pooled: Vec<f64> = a.iter().chain(b).copied().collect();
    let (mut ge, mut le) = (0usize, 0usize);
    let (mut xa, mut xb) = (Vec::with_capacity(n), Vec::with_capacity(m));
    let mut count = |xa: &[f64], xb: &[f64]| {
        let v = stat(xa, xb);
        ge += (v >= t - gamma) as usize;
        le += (v <= t + gamma) as usize;
    };
    let total = choose(n + m, n);
    let exact = total <= EXACT_PERMUTATIONS;
    let draws = if exact {
        // Every n-subset of the pooled indices, in lexicographic order.
        let mut idx: Vec<usize> = (0..n).collect();
        loop {
            xa.clear();
            xb.clear();
            let mut k = 0;
            for (i, &v) in pooled.iter().enumerate() {
                if k < n && idx[k] == i {
                    xa.push(v);
                    k += 1;
                } else {
                    xb.push(v);
                }
            }
            count(&xa, &xb);
            // Next subset: the rightmost index that can move, moves; the rest follow it.
            let Some(i) = (0..n).rev().find(|&i| idx[i] < i + m) else {
                break;
            };
            idx[i] += 1;
            for j in i + 1..n {
                idx[j] = idx[j - 1] + 1;
            }
        }
        total
    } else {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let mut perm = pooled.clone();
        for _ in 0..resamples {
            // A partial Fisher-Yates shuffle: the first n are a uniform random subset.
            for i in 0..n {
                let j = rng.gen_range(i..perm.len());
                perm.swap(i, j);
            }
            count(&perm[..n], &perm[n..]);
        }
        resamples
    };
    let (p_greater, p_less) = if exact {
        (ge as f64 / draws as f64, le as f64 / draws as f64)
    } else {
        (
            (ge + 1) as f64 / (draws + 1) as f64,
            (le + 1) as f64 / (draws + 1) as f64,
        )
    };
    Permutation {
        p_greater,
        p_less,
        p_two_sided: (2.0 * p_greater.min(p_less)).min(1.0),
        exact,
        permutations: draws,
    }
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

    #[test]
    fn normal_quantiles_match_scipy() {
        // scipy.stats.norm.ppf / cdf.
        let close = |x: f64, y: f64| (x - y).abs() <= 1e-13 * y.abs().max(1.0);
        assert!(
            close(norm_ppf(0.975), 1.959963984540054),
            "{}",
            norm_ppf(0.975)
        );
        assert!(close(norm_ppf(0.3), -0.5244005127080409));
        assert!(close(norm_ppf(1e-10), -6.361340902404056));
        assert!(close(norm_cdf(1.96), 0.9750021048517795));
        assert_eq!(norm_ppf(0.5), 0.0);
        assert_eq!(norm_ppf(0.0), f64::NEG_INFINITY);
        assert!(norm_ppf(1.5).is_nan());
    }

    /// P(A better), lower is better, as `compare --metric episodes` uses it.
    fn pi(a: &[f64], b: &[f64]) -> f64 {
        prob_improvement(a, b, true)
    }

    #[test]
    fn exact_permutation_test_by_hand_and_against_scipy() {
        // A = {1, 2, 3}, B = {4, 5, 6}, lower is better: P(A better) = 1. Of the
        // C(6, 3) = 20 splits only the observed one reaches 1, so p = 1/20 one-sided.
        let p = permutation_test(&[1.0, 2.0, 3.0], &[4.0, 5.0, 6.0], pi, PERMUTATIONS, 1);
        assert!(p.exact);
        assert_eq!(p.permutations, 20);
        assert_eq!(p.p_greater, 1.0 / 20.0);
        assert_eq!(p.p_less, 1.0);
        assert_eq!(p.p_two_sided, 0.1);
        // The five-seed E11 vs E8 counts (docs/results.md): scipy.stats.permutation_test
        // (independent, exact) gives p = 2/252 one-sided for both statistics.
        let e8 = [250.0, 350.0, 400.0, 250.0, 200.0];
        let e11 = [100.0, 150.0, 100.0, 200.0, 50.0];
        assert_eq!(pi(&e11, &e8), 0.98);
        let p = permutation_test(&e11, &e8, pi, PERMUTATIONS, 1);
        assert!(p.exact && p.permutations == 252);
        assert_eq!(p.p_greater, 2.0 / 252.0);
        assert_eq!(p.p_less, 1.0);
        assert_eq!(p.p_two_sided, 0.015873015873015872);
        let d = permutation_test(&e11, &e8, |u, v| iqm(u) - iqm(v), PERMUTATIONS, 1);
        assert_eq!((d.p_less, d.p_greater), (2.0 / 252.0, 1.0));
    }

    #[test]
    fn monte_carlo_permutation_test_is_seeded_and_close_to_exact() {
        // 11 against 11 seeds: C(22, 11) = 705,432 splits, past EXACT_PERMUTATIONS.
        let a: Vec<f64> = (0..11).map(|i| (i * 7 % 11) as f64).collect();
        let b: Vec<f64> = (0..11).map(|i| (i * 5 % 11) as f64 + 2.5).collect();
        let p = permutation_test(&a, &b, pi, PERMUTATIONS, 3);
        assert!(!p.exact && p.permutations == PERMUTATIONS);
        assert_eq!(p, permutation_test(&a, &b, pi, PERMUTATIONS, 3));
        // A is 0..=10, B is 2.5..=12.5: A is lower in 85 of the 121 pairs (the
        // Mann-Whitney U). Its exact one-sided p (scipy.stats.mannwhitneyu, method
        // "exact"; no ties) is 0.0582; 20,000 draws put the estimate within 0.005.
        assert_eq!(pi(&a, &b), 85.0 / 121.0);
        assert!((p.p_greater - 0.0582).abs() < 0.005, "{p:?}");
    }

    #[test]
    fn bca_acceleration_by_hand() {
        // mean(A) - mean(B), A = {0, 1, 5}, B = {2, 2}: leaving out each A value gives
        // 1, 0.5, -1.5 (mean 0), so U = 2 (0 - θ_i) = -2, -1, 3; B's are all 0.
        // a = (18/27) / (6 (14/9)^1.5) = 0.0572702...
        let jack = [vec![1.0, 0.5, -1.5], vec![0.0, 0.0]];
        assert!((bca_acceleration(&jack) - 0.05727026612409093).abs() < 1e-15);
        assert_eq!(bca_acceleration(&[vec![1.0; 4], vec![2.0; 3]]), 0.0);
        // With a = 0 and the estimate at the bootstrap median, BCa is the percentile
        // interval: levels 0.025 and 0.975.
        let boot: Vec<f64> = (0..101).map(|i| i as f64).collect();
        let (l, h) = bca_levels(50.0, &boot, 0.0, 0.95).unwrap();
        assert!(
            (l - 0.025).abs() < 1e-15 && (h - 0.975).abs() < 1e-15,
            "{l} {h}"
        );
        // The estimate at the bootstrap's 30th percentile: z0 = Φ⁻¹(30.5/101); with
        // a = 0.1 the levels are Φ(z0 + (z0 ∓ 1.96)/(1 - 0.1 (z0 ∓ 1.96))).
        let z0 = norm_ppf(30.5 / 101.0);
        let want = |z: f64| norm_cdf(z0 + (z0 + z) / (1.0 - 0.1 * (z0 + z)));
        let (l, h) = bca_levels(30.0, &boot, 0.1, 0.95).unwrap();
        assert!((l - want(-1.959963984540054)).abs() < 1e-12, "{l}");
        assert!((h - want(1.959963984540054)).abs() < 1e-12, "{h}");
        assert!(l < 0.025 && h < 0.975, "the interval moves down: {l} {h}");
        // Every bootstrap value above the estimate: no correction can be estimated.
        assert_eq!(bca_levels(-1.0, &boot, 0.0, 0.95), None);
    }

    #[test]
    fn bca_interval_matches_scipy_on_skewed_data() {
        // scipy.stats.bootstrap(method="BCa", 100,000 resamples, mean of 4 seeds) for
        // mean(A) - mean(B): [-0.740, 14.52]; the percentile interval is [-1.41, 10.74].
        let a = [1.0, 2.0, 3.0, 4.0, 10.0, 30.0, 2.0, 1.0];
        let b = [2.0, 3.0, 2.0, 5.0, 4.0, 3.0];
        let diff = |u: &[f64], v: &[f64]| mean(u) - mean(v);
        let boot = bootstrap_dist2(&a, &b, diff, 100_000, 11);
        let (lo, hi) = bca_ci2(&a, &b, diff, &boot, 0.95);
        assert!((lo - -0.740).abs() < 0.1, "{lo}");
        assert!((hi - 14.52).abs() < 0.5, "{hi}");
        // P(E11 better) on the five-seed counts: scipy's BCa lower end is 0.81 (the
        // percentile one 0.88), the upper 1.
        let e8 = [250.0, 350.0, 400.0, 250.0, 200.0];
        let e11 = [100.0, 150.0, 100.0, 200.0, 50.0];
        let boot = bootstrap_dist2(&e11, &e8, pi, 100_000, 5);
        let (lo, hi) = bca_ci2(&e11, &e8, pi, &boot, 0.95);
        assert!((lo - 0.81).abs() <= 0.02 && hi == 1.0, "{lo} {hi}");
        // One value on a side: no jackknife, no interval.
        assert!(bca_ci2(&[1.0], &b, diff, &boot, 0.95).0.is_nan());
    }
}
