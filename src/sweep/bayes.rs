//! Bayesian optimisation: a Gaussian process (egobox-gp: ordinary kriging, constant
//! mean, squared-exponential correlation, hyperparameters fitted by the crate) over the
//! trials so far, and the point of largest expected improvement.
//!
//! For a minimisation with best observed value f*, GP mean mu(x) and deviation s(x):
//!
//!     EI(x) = (f* - mu) Phi(z) + s phi(z),   z = (f* - mu) / s        (EI = 0 where s = 0)
//!
//! Batches (`--jobs N`): a trial still running enters the GP with a lie for its
//! objective, the best value so far ("constant liar, min"), so the next proposal goes
//! elsewhere rather than on top of it. The easy slip is the sign: the objective here is
//! always minimised (the driver negates success rates).
//!
//! EI is maximised over a seeded random candidate set (uniform points plus small
//! perturbations of the best trials): with a handful of dimensions and tens of trials
//! this is cheaper and sturdier than gradient steps on EI, and exactly reproducible.
//!
//! A candidate whose parameters (decoded: an `int_uniform` or `choice` maps a whole
//! interval of the cube to one value) equal a trial already proposed is dropped, so a
//! discrete space is never tried twice; once every distinct point is tried, the sampler
//! proposes nothing and the sweep ends early.
use super::sampler::{trial_rng, uniform_point, History, Sampler};
use super::space::Space;
use egobox_gp::correlation_models::SquaredExponentialCorr;
use egobox_gp::mean_models::ConstantMean;
use egobox_gp::GaussianProcess;
use linfa::prelude::Dataset;
use ndarray::{Array1, Array2};
use rand::Rng;
use std::collections::HashSet;

pub struct BayesSampler {
    space: Space,
    dims: usize,
    seed: u64,
    /// Random trials before the first GP proposal.
    initial: usize,
    candidates: usize,
    note: String,
}

impl BayesSampler {
    pub fn new(space: Space, seed: u64, initial: usize) -> Self {
        BayesSampler {
            dims: space.dims(),
            space,
            seed,
            initial: initial.max(2),
            candidates: 4000,
            note: String::new(),
        }
    }
}

/// The standard normal density and distribution function.
fn phi(z: f64) -> f64 {
    (-0.5 * z * z).exp() / (2.0 * std::f64::consts::PI).sqrt()
}

fn big_phi(z: f64) -> f64 {
    0.5 * erfc(-z / std::f64::consts::SQRT_2)
}

/// The complementary error function (Numerical Recipes' Chebyshev fit, relative error
/// below 1.2e-7 everywhere).
fn erfc(x: f64) -> f64 {
    let z = x.abs();
    let t = 1.0 / (1.0 + 0.5 * z);
    let r = t
        * (-z * z - 1.265_512_23
            + t * (1.000_023_68
                + t * (0.374_091_96
                    + t * (0.096_784_18
                        + t * (-0.186_288_06
                            + t * (0.278_868_07
                                + t * (-1.135_203_98
                                    + t * (1.488_515_87
                                        + t * (-0.822_152_23 + t * 0.170_872_77)))))))))
            .exp();
    if x >= 0.0 {
        r
    } else {
        2.0 - r
    }
}

/// Expected improvement below `best` of a normal with mean `mu` and variance `var`.
pub fn expected_improvement(mu: f64, var: f64, best: f64) -> f64 {
    let s = var.max(0.0).sqrt();
    if s < 1e-12 {
        return (best - mu).max(0.0);
    }
    let z = (best - mu) / s;
    (best - mu) * big_phi(z) + s * phi(z)
}

/// A fitted GP's mean and variance at points (rows).
pub struct Surrogate {
    gp: GaussianProcess<f64, ConstantMean, SquaredExponentialCorr>,
}

impl Surrogate {
    /// Fit to points (rows of `x`) and values `y`.
    pub fn fit(x: &[Vec<f64>], y: &[f64]) -> Result<Surrogate, String> {
        use linfa::traits::Fit;
        let d = x.first().map(|p| p.len()).unwrap_or(0);
        let xs = Array2::from_shape_vec((x.len(), d), x.concat()).map_err(|e| e.to_string())?;
        let ys = Array1::from_vec(y.to_vec());
        let gp = GaussianProcess::<f64, ConstantMean, SquaredExponentialCorr>::params(
            ConstantMean::default(),
            SquaredExponentialCorr::default(),
        )
        // RL objectives are noisy: a nugget lets the GP pass near, not through, them
        // (and keeps repeated points from making the correlation matrix singular).
        .nugget(1e-3)
        .fit(&Dataset::new(xs, ys))
        .map_err(|e| e.to_string())?;
        Ok(Surrogate { gp })
    }

    pub fn predict(&self, points: &[Vec<f64>]) -> Result<(Vec<f64>, Vec<f64>), String> {
        let d = points.first().map(|p| p.len()).unwrap_or(0);
        let xs = Array2::from_shape_vec((points.len(), d), points.concat())
            .map_err(|e| e.to_string())?;
        let (m, v) = self.gp.predict_valvar(&xs).map_err(|e| e.to_string())?;
        Ok((m.to_vec(), v.to_vec()))
    }
}

impl BayesSampler {
    /// The decoded parameters of a point, as a comparable key.
    fn key(&self, point: &[f64]) -> String {
        serde_yaml::to_string(&self.space.decode(point)).unwrap_or_default()
    }

    fn tried(&self, h: &History) -> HashSet<String> {
        h.all_points().map(|p| self.key(p)).collect()
    }

    /// A uniform point whose parameters were not tried yet (None after many draws: the
    /// space is exhausted, or nearly).
    fn fresh_uniform(&self, k: usize, tried: &HashSet<String>) -> Option<Vec<f64>> {
        let mut rng = trial_rng(self.seed, k);
        (0..10_000)
            .map(|_| uniform_point(&mut rng, self.dims))
            .find(|p| !tried.contains(&self.key(p)))
    }

    fn gp_proposal(&self, k: usize, h: &History) -> Result<Option<Vec<f64>>, String> {
        let best = h.done.iter().map(|(_, y)| *y).fold(f64::INFINITY, f64::min);
        let mut x: Vec<Vec<f64>> = h.done.iter().map(|(p, _)| p.clone()).collect();
        let mut y: Vec<f64> = h.done.iter().map(|(_, v)| *v).collect();
        // Constant liar: every running trial is assumed to come in at the best so far.
        for p in &h.running {
            x.push(p.clone());
            y.push(best);
        }
        let gp = Surrogate::fit(&x, &y)?;
        let mut rng = trial_rng(self.seed ^ 0xb4e5_0000, k);
        let mut cands: Vec<Vec<f64>> = (0..self.candidates)
            .map(|_| uniform_point(&mut rng, self.dims))
            .collect();
        // Local search around the best few trials.
        let mut ranked = h.done.clone();
        ranked.sort_by(|a, b| a.1.total_cmp(&b.1));
        for (p, _) in ranked.iter().take(3) {
            for scale in [0.02, 0.05, 0.1] {
                for _ in 0..100 {
                    cands.push(
                        p.iter()
                            .map(|&c| (c + scale * gauss(&mut rng)).clamp(0.0, 1.0))
                            .collect(),
                    );
                }
            }
        }
        let tried = self.tried(h);
        cands.retain(|c| !tried.contains(&self.key(c)));
        if cands.is_empty() {
            return Ok(self.fresh_uniform(k, &tried));
        }
        let (mu, var) = gp.predict(&cands)?;
        let (i, ei) = mu
            .iter()
            .zip(&var)
            .map(|(&m, &v)| expected_improvement(m, v, best))
            .enumerate()
            .fold(
                (0, f64::NEG_INFINITY),
                |acc, (i, e)| {
                    if e > acc.1 {
                        (i, e)
                    } else {
                        acc
                    }
                },
            );
        if !ei.is_finite() {
            return Err("expected improvement is not finite".into());
        }
        Ok(Some(cands.swap_remove(i)))
    }
}

/// A standard normal draw (Box-Muller).
fn gauss(rng: &mut impl Rng) -> f64 {
    let u1: f64 = rng.gen::<f64>().max(1e-300);
    let u2: f64 = rng.gen();
    (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
}

impl Sampler for BayesSampler {
    fn propose(&mut self, k: usize, h: &History) -> Option<Vec<f64>> {
        let exhausted = |s: &mut Self| {
            s.note = "every distinct point of the space has been tried".into();
            None
        };
        if h.done.len() < self.initial {
            self.note = format!(
                "random (initial design: {} of {} trials done)",
                h.done.len(),
                self.initial
            );
            let p = self.fresh_uniform(k, &self.tried(h));
            return p.or_else(|| exhausted(self));
        }
        match self.gp_proposal(k, h) {
            Ok(Some(p)) => {
                self.note = format!(
                    "GP + expected improvement over {} trials ({} running as liars)",
                    h.done.len(),
                    h.running.len()
                );
                Some(p)
            }
            Ok(None) => exhausted(self),
            Err(e) => {
                self.note = format!("random (the GP fit failed: {e})");
                let p = self.fresh_uniform(k, &self.tried(h));
                p.or_else(|| exhausted(self))
            }
        }
    }
    fn note(&self) -> String {
        self.note.clone()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn normal_functions_match_tables() {
        assert!((big_phi(0.0) - 0.5).abs() < 1e-7);
        assert!((big_phi(1.959_964) - 0.975).abs() < 1e-6);
        assert!((big_phi(-1.0) - 0.158_655_25).abs() < 1e-6);
        assert!((phi(0.0) - 0.398_942_28).abs() < 1e-8);
    }

    #[test]
    fn expected_improvement_by_hand() {
        // mu = best: EI = s * phi(0) = 0.5 * 0.39894.
        assert!((expected_improvement(1.0, 0.25, 1.0) - 0.5 * 0.398_942_28).abs() < 1e-6);
        // No uncertainty: the plain improvement, never negative.
        assert_eq!(expected_improvement(0.2, 0.0, 1.0), 0.8);
        assert_eq!(expected_improvement(2.0, 0.0, 1.0), 0.0);
        // More uncertainty at the same mean is worth more.
        assert!(expected_improvement(2.0, 1.0, 1.0) > expected_improvement(2.0, 0.1, 1.0));
    }
}
