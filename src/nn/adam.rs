//! Adam (Kingma & Ba 2015), bias-corrected, state exportable for exact resume.
//!
//! ```text
//!  m ← β1·m + (1-β1)·g
//!  v ← β2·v + (1-β2)·g²
//!  θ ← θ - lr · m̂ / (sqrt(v̂) + ε),   m̂ = m/(1-β1^t), v̂ = v/(1-β2^t)
//! ```
//!
//! (ε is added outside the square root, as in the paper, Keras and PyTorch.)
use super::{transpose, Mlp, MlpGrads, NamedTensor, NnError};
use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AdamConfig {
    pub lr: f64,
    pub beta1: f64,
    pub beta2: f64,
    pub eps: f64,
}

impl Default for AdamConfig {
    fn default() -> Self {
        AdamConfig {
            lr: 1e-4,
            beta1: 0.9,
            beta2: 0.999,
            eps: 1e-7,
        }
    }
}

/// The moments of one layer, internal layout (weights `[in, out]`).
#[derive(Debug, Clone, PartialEq)]
pub struct AdamState {
    pub m_w: Vec<f32>,
    pub m_b: Vec<f32>,
    pub v_w: Vec<f32>,
    pub v_b: Vec<f32>,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Adam {
    pub cfg: AdamConfig,
    /// Steps taken (t in the bias correction); goes into checkpoint metadata.
    pub step: u64,
    layers: Vec<AdamState>,
    /// (in, out) per layer.
    dims: Vec<(usize, usize)>,
}

impl Adam {
    /// Zero moments for `net`.
    pub fn new(cfg: AdamConfig, net: &Mlp) -> Self {
        let s = net.sizes();
        let dims: Vec<_> = s.windows(2).map(|w| (w[0], w[1])).collect();
        let layers = dims
            .iter()
            .map(|&(i, o)| AdamState {
                m_w: vec![0.0; i * o],
                m_b: vec![0.0; o],
                v_w: vec![0.0; i * o],
                v_b: vec![0.0; o],
            })
            .collect();
        Adam {
            cfg,
            step: 0,
            layers,
            dims,
        }
    }

    /// One update of `net` with `grads`.
    pub fn step(&mut self, net: &mut Mlp, grads: &MlpGrads) {
        assert_eq!(grads.layers.len(), self.layers.len(), "adam: layer count");
        self.step += 1;
        let t = self.step as f64;
        let (b1, b2) = (self.cfg.beta1, self.cfg.beta2);
        // Fold the bias corrections into the step size: lr_t = lr·sqrt(1-β2^t)/(1-β1^t),
        // ε_t = ε·sqrt(1-β2^t) gives exactly lr·m̂/(sqrt(v̂)+ε).
        let c2 = (1.0 - b2.powf(t)).sqrt();
        let lr_t = (self.cfg.lr * c2 / (1.0 - b1.powf(t))) as f32;
        let eps_t = (self.cfg.eps * c2) as f32;
        let (b1, b2) = (b1 as f32, b2 as f32);
        let layers = &mut self.layers;
        net.update_params(|i, w, b| {
            let st = &mut layers[i];
            let (gw, gb) = &grads.layers[i];
            let upd = |p: &mut [f32], g: &[f32], m: &mut [f32], v: &mut [f32]| {
                adam_par(p, g, m, v, [b1, b2, lr_t, eps_t]);
            };
            upd(w, gw, &mut st.m_w, &mut st.v_w);
            upd(b, gb, &mut st.m_b, &mut st.v_b);
        });
    }

    /// `adam.m.{i}.weight` (`[out, in]`), `adam.m.{i}.bias`, `adam.v.{i}.*`.
    pub fn export_named(&self) -> Vec<NamedTensor> {
        let mut out = Vec::new();
        for (k, which) in ["m", "v"].iter().enumerate() {
            for (i, (st, &(inp, o))) in self.layers.iter().zip(&self.dims).enumerate() {
                let (w, b) = if k == 0 {
                    (&st.m_w, &st.m_b)
                } else {
                    (&st.v_w, &st.v_b)
                };
                out.push((
                    format!("adam.{which}.{i}.weight"),
                    vec![o, inp],
                    transpose(w, inp, o),
                ));
                out.push((format!("adam.{which}.{i}.bias"), vec![o], b.clone()));
            }
        }
        out
    }

    /// Restore moments (shape-checked against `net`) and the step count.
    pub fn import_named(
        cfg: AdamConfig,
        step: u64,
        tensors: &[NamedTensor],
        net: &Mlp,
    ) -> Result<Self, NnError> {
        let mut a = Adam::new(cfg, net);
        a.step = step;
        let dims = a.dims.clone();
        for which in ["m", "v"] {
            for (i, &(inp, o)) in dims.iter().enumerate() {
                for (suffix, shape) in [("weight", vec![o, inp]), ("bias", vec![o])] {
                    let name = format!("adam.{which}.{i}.{suffix}");
                    let (_, s, d) = tensors
                        .iter()
                        .find(|t| t.0 == name)
                        .ok_or_else(|| NnError::Missing(name.clone()))?;
                    if *s != shape {
                        return Err(NnError::Shape {
                            name,
                            expected: shape,
                            got: s.clone(),
                        });
                    }
                    if d.len() != shape.iter().product::<usize>() {
                        return Err(NnError::Data {
                            name,
                            shape,
                            len: d.len(),
                        });
                    }
                    let st = &mut a.layers[i];
                    let dst = match (which, suffix) {
                        ("m", "weight") => &mut st.m_w,
                        ("m", _) => &mut st.m_b,
                        (_, "weight") => &mut st.v_w,
                        _ => &mut st.v_b,
                    };
                    *dst = if suffix == "weight" {
                        transpose(d, o, inp)
                    } else {
                        d.clone()
                    };
                }
            }
        }
        Ok(a)
    }

    pub fn layers(&self) -> &[AdamState] {
        &self.layers
    }
}

/// The element-wise update on one slice.
fn adam_slice(
    p: &mut [f32],
    g: &[f32],
    m: &mut [f32],
    v: &mut [f32],
    [b1, b2, lr_t, eps_t]: [f32; 4],
) {
    for (((p, &g), m), v) in p.iter_mut().zip(g).zip(m.iter_mut()).zip(v.iter_mut()) {
        // Moments of weights whose gradient stays 0 (dead ReLUs) decay geometrically
        // into subnormal floats, which are very slow on x86: flush them to 0 below 1e-30.
        let mm = b1 * *m + (1.0 - b1) * g;
        let vv = b2 * *v + (1.0 - b2) * g * g;
        *m = if mm.abs() < 1e-30 { 0.0 } else { mm };
        *v = if vv < 1e-30 { 0.0 } else { vv };
        *p -= lr_t * *m / (v.sqrt() + eps_t);
    }
}

/// Large layers are split over rayon's pool (element-wise, so the result does not depend
/// on the split; the pool's size follows the `threads` knob, docs/performance.md).
/// Neither a thread spawn nor `available_parallelism` (which reads cgroup files) per call:
/// this runs for every layer of every update.
fn adam_par(p: &mut [f32], g: &[f32], m: &mut [f32], v: &mut [f32], c: [f32; 4]) {
    use rayon::prelude::*;
    let threads = rayon::current_num_threads().min(4);
    if threads < 2 || p.len() < 1 << 16 {
        return adam_slice(p, g, m, v, c);
    }
    let chunk = p.len().div_ceil(threads);
    p.par_chunks_mut(chunk)
        .zip(g.par_chunks(chunk))
        .zip(m.par_chunks_mut(chunk))
        .zip(v.par_chunks_mut(chunk))
        .for_each(|(((p, g), m), v)| adam_slice(p, g, m, v, c));
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::nn::LayerParams;

    #[test]
    fn one_step_matches_hand_computation() {
        // 1 -> 1 linear net, w = 0.5, b = -1; grads gw = 2, gb = -0.1
        let mut net = Mlp::from_params(vec![LayerParams {
            inputs: 1,
            outputs: 1,
            weight: vec![0.5],
            bias: vec![-1.0],
        }])
        .unwrap();
        let cfg = AdamConfig {
            lr: 0.1,
            beta1: 0.9,
            beta2: 0.999,
            eps: 1e-8,
        };
        let mut adam = Adam::new(cfg, &net);
        let g = MlpGrads {
            layers: vec![(vec![2.0], vec![-0.1])],
        };
        adam.step(&mut net, &g);
        // t=1: m = 0.1·g, v = 0.001·g², m̂ = g, v̂ = g² -> θ -= lr·g/(|g|+ε) ≈ lr·sign(g)
        let p = net.layer_params();
        assert!((p[0].weight[0] - 0.4).abs() < 1e-6, "{:?}", p);
        assert!((p[0].bias[0] + 0.9).abs() < 1e-6, "{:?}", p);
        assert!((adam.layers[0].m_w[0] - 0.2).abs() < 1e-7);
        assert!((adam.layers[0].v_w[0] - 0.004).abs() < 1e-7);
        // t=2 with g = 1: m = 0.9·0.2+0.1 = 0.28, v = 0.999·0.004+0.001 = 0.004996,
        // m̂ = 0.28/0.19, v̂ = 0.004996/0.001999; Δ = 0.1·m̂/sqrt(v̂)
        let g2 = MlpGrads {
            layers: vec![(vec![1.0], vec![0.0])],
        };
        adam.step(&mut net, &g2);
        let mh = 0.28f64 / 0.19;
        let vh = 0.004996f64 / (1.0 - 0.999f64.powi(2));
        let expect = 0.4 - 0.1 * mh / (vh.sqrt() + 1e-8);
        let w = net.layer_params()[0].weight[0] as f64;
        assert!((w - expect).abs() < 1e-5, "{w} vs {expect}");
        // export/import round trip
        let named = adam.export_named();
        let names: Vec<_> = named.iter().map(|t| t.0.as_str()).collect();
        assert_eq!(
            names,
            [
                "adam.m.0.weight",
                "adam.m.0.bias",
                "adam.v.0.weight",
                "adam.v.0.bias"
            ]
        );
        let back = Adam::import_named(cfg, adam.step, &named, &net).unwrap();
        assert_eq!(back, adam);
    }
}
