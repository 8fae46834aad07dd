//! Runtime-shaped MLP on dfdx tensors, Adam, losses, and named tensors for checkpoints.
//!
//! dfdx 0.13's `nn` layers only take compile-time sizes, so the network keeps one
//! `Tensor<(usize, usize)>` weight and one `Tensor<(usize,)>` bias per layer, plus host
//! copies of both that are kept equal to them. The forward and the hand-written backward
//! run their matmuls through [`kernel`] on those copies (a fixed-order kernel: every
//! product has the same bits on every CPU and thread count, and the bits of gemm 0.15,
//! the kernel under dfdx's `matmul`, on the shipped networks' shapes but where gemm
//! splits the inner dimension), with bias + ReLU in host loops; the backward is tested
//! against dfdx's autodiff (`leaky_traced()`, `backward()`, `grads.get(&w)`:
//! [`Mlp::loss_grads_autodiff`]).
//!
//! Internally a layer's weight is stored transposed, `[in, out]`, so the forward is a plain
//! `x · Wt` (no permuted view). Everything public — [`LayerParams`], named tensors, Adam
//! moments — uses the checkpoint convention `[out, in]` row-major.
//!
//! Init (Keras-like "uniform ±1/sqrt(fan_in)"): weights and biases are both drawn from
//! U(-1/sqrt(fan_in), 1/sqrt(fan_in)) with the caller's ChaCha8Rng.
use dfdx::prelude::*;
use rand::Rng;

pub mod adam;
// The `unsafe` outside src/mujoco/: the matmul kernel's raw pointers and SIMD intrinsics
// (bounds checked in `kernel::matmul_into`).
#[allow(unsafe_code)]
pub mod kernel;
pub use adam::{Adam, AdamConfig, AdamState};
use kernel::View;

/// A 2-D runtime-shaped tensor.
pub type T2 = Tensor<(usize, usize), f32, Cpu>;
/// A 1-D runtime-shaped tensor.
pub type T1 = Tensor<(usize,), f32, Cpu>;

/// One named tensor of a checkpoint: name, shape, row-major data.
pub type NamedTensor = (String, Vec<usize>, Vec<f32>);

#[derive(Debug, thiserror::Error, PartialEq)]
pub enum NnError {
    #[error("tensor `{name}`: expected shape {expected:?}, got {got:?}")]
    Shape {
        name: String,
        expected: Vec<usize>,
        got: Vec<usize>,
    },
    #[error("tensor `{0}` is missing")]
    Missing(String),
    #[error("tensor `{name}`: {len} values do not fill shape {shape:?}")]
    Data {
        name: String,
        shape: Vec<usize>,
        len: usize,
    },
    #[error("network: {0}")]
    Network(String),
}

/// Plain parameters of one layer: `weight` is `[out, in]` row-major, `bias` is `[out]`.
#[derive(Debug, Clone, PartialEq)]
pub struct LayerParams {
    pub inputs: usize,
    pub outputs: usize,
    pub weight: Vec<f32>,
    pub bias: Vec<f32>,
}

/// Row-major transpose of an `rows x cols` matrix.
pub fn transpose(data: &[f32], rows: usize, cols: usize) -> Vec<f32> {
    let mut out = vec![0.0; data.len()];
    for r in 0..rows {
        for c in 0..cols {
            out[c * rows + r] = data[r * cols + c];
        }
    }
    out
}

/// Matmuls of at least this many multiply-adds are worth a second thread.
pub(crate) const PARALLEL_MACS: usize = 1 << 21;

/// Weight matrices of at least this many elements are copied into their tensor and
/// their packed copy on two threads.
const SYNC_PARALLEL: usize = 1 << 16;

/// Run `a` and `b` concurrently on rayon's pool when `parallel`, else in sequence.
/// Used to run two independent matmuls at once: each also uses rayon's pool, and two at
/// once keep both cores busier than one small-m matmul. (`rayon::join`, not a thread
/// spawned per call: a spawn costs tens of µs, several times per update.) A panic in
/// either is raised again here, as a scoped thread's would be.
pub fn join<A: Send, B: Send>(
    parallel: bool,
    a: impl FnOnce() -> A + Send,
    b: impl FnOnce() -> B + Send,
) -> (A, B) {
    if !parallel {
        let x = a();
        return (x, b());
    }
    rayon::join(a, b)
}

/// `z += b` per row, then ReLU when `relu`.
fn bias_act(z: &mut [f32], b: &[f32], relu: bool) {
    for row in z.chunks_mut(b.len()) {
        for (z, &b) in row.iter_mut().zip(b) {
            let v = *z + b;
            *z = if relu && v <= 0.0 { 0.0 } else { v };
        }
    }
}

#[derive(Clone, Debug)]
struct Layer {
    /// `[in, out]` (transposed).
    wt: T2,
    b: T1,
    /// Host copies of `wt` and `b` (kept equal to them): Adam updates these, then copies
    /// them into the tensors; the bias add runs on the host.
    wh: Vec<f32>,
    bh: Vec<f32>,
    /// `wh` in the matmul kernel's panel layout ([`kernel::fixed::pack`]), repacked whenever
    /// `wh` changes: the forward reads the weights from here.
    wp: Vec<f32>,
}

impl Layer {
    /// Copy the host weights into the tensors and the packed copy.
    fn sync(&mut self) {
        let (i, o) = (self.wt.shape().0, self.b.shape().0);
        // Two copies of the weights, on two threads when they are large.
        let Layer { wt, b, wh, bh, wp } = self;
        join(
            i * o >= SYNC_PARALLEL,
            || {
                wt.copy_from(wh);
                b.copy_from(bh);
            },
            || kernel::fixed::pack(wh, i, o, wp),
        );
    }
}

/// Gradients of all parameters, in the internal layout (`wt` is `[in, out]`).
#[derive(Clone, Debug, Default)]
pub struct MlpGrads {
    /// Per layer: (dL/dWt `[in, out]`, dL/db `[out]`).
    pub layers: Vec<(Vec<f32>, Vec<f32>)>,
}

impl MlpGrads {
    /// Global L2 norm over every gradient.
    pub fn norm(&self) -> f64 {
        self.layers
            .iter()
            .flat_map(|(w, b)| w.iter().chain(b.iter()))
            .map(|&g| (g as f64) * (g as f64))
            .sum::<f64>()
            .sqrt()
    }
    /// Scale every gradient so the global norm is at most `max_norm`; returns the norm before.
    pub fn clip_norm(&mut self, max_norm: f64) -> f64 {
        let n = self.norm();
        if n > max_norm && n > 0.0 {
            let s = (max_norm / n) as f32;
            for (w, b) in &mut self.layers {
                w.iter_mut().chain(b.iter_mut()).for_each(|g| *g *= s);
            }
        }
        n
    }
}

/// A multi-layer perceptron: ReLU hidden layers, linear output.
#[derive(Clone, Debug)]
pub struct Mlp {
    dev: Cpu,
    layers: Vec<Layer>,
}

impl Mlp {
    /// A fresh net with layer sizes `[in, hidden.., out]`, Keras-like uniform init.
    pub fn new(sizes: &[usize], rng: &mut impl Rng) -> Result<Self, NnError> {
        if sizes.len() < 2 || sizes.contains(&0) {
            return Err(NnError::Network(format!(
                "layer sizes must be >= 2 entries, all > 0 (got {sizes:?})"
            )));
        }
        let params = sizes
            .windows(2)
            .map(|w| {
                let (i, o) = (w[0], w[1]);
                let lim = 1.0 / (i as f32).sqrt();
                LayerParams {
                    inputs: i,
                    outputs: o,
                    weight: (0..i * o).map(|_| rng.gen_range(-lim..lim)).collect(),
                    bias: (0..o).map(|_| rng.gen_range(-lim..lim)).collect(),
                }
            })
            .collect();
        Self::from_params(params)
    }

    /// Build a net from raw per-layer parameters (for surgery and checkpoints).
    pub fn from_params(params: Vec<LayerParams>) -> Result<Self, NnError> {
        if params.is_empty() {
            return Err(NnError::Network("no layers".into()));
        }
        let dev = Cpu::default();
        let mut layers = Vec::with_capacity(params.len());
        for (i, p) in params.into_iter().enumerate() {
            if p.weight.len() != p.inputs * p.outputs || p.inputs == 0 || p.outputs == 0 {
                return Err(NnError::Data {
                    name: format!("q.{i}.weight"),
                    shape: vec![p.outputs, p.inputs],
                    len: p.weight.len(),
                });
            }
            if p.bias.len() != p.outputs {
                return Err(NnError::Shape {
                    name: format!("q.{i}.bias"),
                    expected: vec![p.outputs],
                    got: vec![p.bias.len()],
                });
            }
            if let Some(prev) = layers.last() {
                let prev: &Layer = prev;
                if prev.b.shape().0 != p.inputs {
                    return Err(NnError::Shape {
                        name: format!("q.{i}.weight"),
                        expected: vec![p.outputs, prev.b.shape().0],
                        got: vec![p.outputs, p.inputs],
                    });
                }
            }
            let wh = transpose(&p.weight, p.outputs, p.inputs);
            let wt = dev.tensor_from_vec(wh.clone(), (p.inputs, p.outputs));
            let b = dev.tensor_from_vec(p.bias.clone(), (p.outputs,));
            let mut wp = Vec::new();
            kernel::fixed::pack(&wh, p.inputs, p.outputs, &mut wp);
            layers.push(Layer {
                wt,
                b,
                wh,
                bh: p.bias,
                wp,
            });
        }
        Ok(Mlp { dev, layers })
    }

    /// Per-layer parameters, weights `[out, in]` row-major.
    pub fn layer_params(&self) -> Vec<LayerParams> {
        self.layers
            .iter()
            .map(|l| {
                let (i, o) = *l.wt.shape();
                LayerParams {
                    inputs: i,
                    outputs: o,
                    weight: transpose(&l.wh, i, o),
                    bias: l.bh.clone(),
                }
            })
            .collect()
    }

    /// Layer sizes `[in, hidden.., out]`.
    pub fn sizes(&self) -> Vec<usize> {
        let mut s = vec![self.layers[0].wt.shape().0];
        s.extend(self.layers.iter().map(|l| l.b.shape().0));
        s
    }
    pub fn n_inputs(&self) -> usize {
        self.layers[0].wt.shape().0
    }
    pub fn n_outputs(&self) -> usize {
        self.layers.last().map(|l| l.b.shape().0).unwrap_or(0)
    }
    pub fn n_layers(&self) -> usize {
        self.layers.len()
    }
    pub fn n_params(&self) -> usize {
        self.layers
            .iter()
            .map(|l| l.wt.shape().0 * l.wt.shape().1 + l.b.shape().0)
            .sum()
    }

    /// Copy every parameter of `other` (same sizes) into `self` (the hard target update).
    pub fn copy_from(&mut self, other: &Mlp) {
        assert_eq!(self.sizes(), other.sizes(), "copy_from: sizes differ");
        // dfdx tensors are reference-counted: a clone shares the buffer until written.
        self.layers = other.layers.clone();
    }

    /// Move every parameter a fraction `tau` of the way to `other`'s (same sizes):
    /// `self = (1 - tau) * self + tau * other` (the Polyak-averaged target update).
    pub fn blend_from(&mut self, other: &Mlp, tau: f32) {
        assert_eq!(self.sizes(), other.sizes(), "blend_from: sizes differ");
        for (l, o) in self.layers.iter_mut().zip(&other.layers) {
            for (a, &b) in l.wh.iter_mut().zip(&o.wh).chain(l.bh.iter_mut().zip(&o.bh)) {
                *a += tau * (b - *a);
            }
            l.sync();
        }
    }

    /// Q-values for `batch` rows of `x` (`batch * n_inputs`), row-major `[batch, n_outputs]`.
    pub fn forward(&self, x: &[f32], batch: usize) -> Vec<f32> {
        assert_eq!(x.len(), batch * self.n_inputs(), "forward: input length");
        self.forward_host(x.to_vec(), batch, |_, _| {})
    }

    /// Forward on host buffers: per layer one matmul ([`kernel`]), then bias + ReLU in a host
    /// loop (cheaper than dfdx's broadcast add on runtime shapes). `save(i, h)` sees the
    /// input of layer `i`.
    fn forward_host(
        &self,
        x: Vec<f32>,
        rows: usize,
        mut save: impl FnMut(usize, &[f32]),
    ) -> Vec<f32> {
        let n = self.layers.len();
        let mut h = x;
        for (i, l) in self.layers.iter().enumerate() {
            save(i, &h);
            let (li, lo) = (l.wt.shape().0, l.b.shape().0);
            let mut z = kernel::matmul_weights(View::new(&h, rows, li), &l.wh, &l.wp, lo);
            bias_act(&mut z, &l.bh, i + 1 < n);
            h = z;
        }
        h
    }

    /// Forward with gradients. `dloss_dq` receives the Q-values `[batch, n_outputs]` and
    /// returns `(loss, dL/dQ)`; the returned gradients are those of that loss.
    pub fn loss_grads<F>(&self, x: &[f32], batch: usize, dloss_dq: F) -> (f32, Vec<f32>, MlpGrads)
    where
        F: FnOnce(&[f32]) -> (f32, Vec<f32>),
    {
        self.loss_grads_with(x, batch, &[], |q, _| dloss_dq(q))
    }

    /// Like [`loss_grads`](Self::loss_grads), with `extra` rows (e.g. the next states
    /// s') pushed through the same forward pass — one 2B-row matmul is faster than two
    /// B-row ones — without contributing to the gradient. `dloss_dq(q, q_extra)`.
    ///
    /// The backward pass is written by hand ([`kernel`] matmuls, host loops for the bias sum and
    /// the ReLU mask) so it uses only the `batch` rows and skips dL/dx; it is checked
    /// against finite differences and against dfdx's autodiff in the tests.
    ///
    /// ```text
    ///  Z_l = H_{l-1}·Wt_l + b_l,  H_l = relu(Z_l) (last layer: H_L = Z_L = Q)
    ///  dWt_l = H_{l-1}ᵀ·dZ_l,  db_l = Σ_rows dZ_l,  dZ_{l-1} = (dZ_l·Wt_lᵀ) ⊙ [H_{l-1} > 0]
    /// ```
    pub fn loss_grads_with<F>(
        &self,
        x: &[f32],
        batch: usize,
        extra: &[f32],
        dloss_dq: F,
    ) -> (f32, Vec<f32>, MlpGrads)
    where
        F: FnOnce(&[f32], &[f32]) -> (f32, Vec<f32>),
    {
        let n_in = self.n_inputs();
        let n_out = self.n_outputs();
        assert_eq!(x.len(), batch * n_in, "loss_grads: input length");
        assert_eq!(extra.len() % n_in, 0, "loss_grads: extra length");
        let rows = batch + extra.len() / n_in;
        let mut input = Vec::with_capacity(rows * n_in);
        input.extend_from_slice(x);
        input.extend_from_slice(extra);
        // The input of each layer, first `batch` rows.
        let mut saved: Vec<Vec<f32>> = Vec::with_capacity(self.layers.len());
        let n = self.layers.len();
        let qall = self.forward_host(input, rows, |i, h| {
            let li = self.layers[i].wt.shape().0;
            saved.push(h[..batch * li].to_vec());
        });
        let (q, q_extra) = qall.split_at(batch * n_out);
        let (loss, g) = dloss_dq(q, q_extra);
        assert_eq!(g.len(), batch * n_out, "dloss_dq length");
        let mut dz = g;
        let mut layers = vec![(Vec::new(), Vec::new()); n];
        for i in (0..n).rev() {
            let l = &self.layers[i];
            let o = l.b.shape().0;
            let mut db = vec![0f32; o];
            for row in dz.chunks(o) {
                db.iter_mut().zip(row).for_each(|(d, &g)| *d += g);
            }
            let li = l.wt.shape().0;
            let hv = std::mem::take(&mut saved[i]);
            let (vh, vdz) = (View::new(&hv, batch, li), View::new(&dz, batch, o));
            // dWt and dH are independent: run them concurrently (each matmul also uses
            // rayon's pool; two at once keep both cores busier than one 64-row matmul).
            let dwt_job = || kernel::matmul(vh.t(), vdz);
            let dh_job = || (i > 0).then(|| kernel::matmul(vdz, View::new(&l.wh, li, o).t()));
            let (dh, dwt) = join(batch * li * o >= PARALLEL_MACS, dh_job, dwt_job);
            layers[i] = (dwt, db);
            if let Some(mut d) = dh {
                // ReLU': the layer input is H_{i-1} = relu(Z_{i-1}), so Z > 0 iff H > 0.
                d.iter_mut().zip(&hv).for_each(|(d, &h)| {
                    if h <= 0.0 {
                        *d = 0.0
                    }
                });
                dz = d;
            } else {
                dz = Vec::new();
            }
        }
        (loss, q.to_vec(), MlpGrads { layers })
    }

    /// The same gradients through dfdx's autodiff (`leaky_traced`, `backward`,
    /// `grads.get`) of `sum(Q ⊙ G)` with `G = dL/dQ` constant: the reference the
    /// hand-written backward is tested against.
    pub fn loss_grads_autodiff<F>(
        &self,
        x: &[f32],
        batch: usize,
        dloss_dq: F,
    ) -> (f32, Vec<f32>, MlpGrads)
    where
        F: FnOnce(&[f32]) -> (f32, Vec<f32>),
    {
        assert_eq!(x.len(), batch * self.n_inputs(), "loss_grads: input length");
        let x = self
            .dev
            .tensor_from_vec(x.to_vec(), (batch, self.n_inputs()));
        let mut h = x.leaky_traced();
        let n = self.layers.len();
        for (i, l) in self.layers.iter().enumerate() {
            let o = l.b.shape().0;
            let z = h.matmul(l.wt.clone()) + l.b.clone().broadcast_like::<_, Axis<0>>(&(batch, o));
            h = if i + 1 < n { z.relu() } else { z };
        }
        let q = h.as_vec();
        let (loss, g) = dloss_dq(&q);
        assert_eq!(g.len(), q.len(), "dloss_dq length");
        let g = self.dev.tensor_from_vec(g, (batch, self.n_outputs()));
        let s = (h * g).sum::<Rank0, _>();
        let grads = s.backward();
        let layers = self
            .layers
            .iter()
            .map(|l| (grads.get(&l.wt).as_vec(), grads.get(&l.b).as_vec()))
            .collect();
        (loss, q, MlpGrads { layers })
    }

    /// Apply `f(weight_t, bias, layer)` to every layer's internal buffers
    /// (`weight_t` is `[in, out]`); used by Adam.
    pub(crate) fn update_params(&mut self, mut f: impl FnMut(usize, &mut [f32], &mut [f32])) {
        for (i, l) in self.layers.iter_mut().enumerate() {
            f(i, &mut l.wh, &mut l.bh);
            l.sync();
        }
    }

    /// Export as named tensors `{prefix}.{i}.weight` (`[out, in]`) and `{prefix}.{i}.bias`.
    pub fn export_named(&self, prefix: &str) -> Vec<NamedTensor> {
        let mut out = Vec::new();
        for (i, p) in self.layer_params().into_iter().enumerate() {
            out.push((
                format!("{prefix}.{i}.weight"),
                vec![p.outputs, p.inputs],
                p.weight,
            ));
            out.push((format!("{prefix}.{i}.bias"), vec![p.outputs], p.bias));
        }
        out
    }

    /// Import `{prefix}.{i}.*` tensors (layers 0.. until a weight is missing). When
    /// `expected_sizes` is given, shapes must match it exactly.
    pub fn import_named(
        prefix: &str,
        tensors: &[NamedTensor],
        expected_sizes: Option<&[usize]>,
    ) -> Result<Mlp, NnError> {
        let find = |name: &str| tensors.iter().find(|t| t.0 == name);
        let mut params = Vec::new();
        let mut i = 0;
        loop {
            let wname = format!("{prefix}.{i}.weight");
            let bname = format!("{prefix}.{i}.bias");
            let Some((_, wshape, wdata)) = find(&wname) else {
                if let Some(sizes) = expected_sizes {
                    if i + 1 < sizes.len() {
                        return Err(NnError::Missing(wname));
                    }
                }
                break;
            };
            let (_, bshape, bdata) = find(&bname).ok_or_else(|| NnError::Missing(bname.clone()))?;
            if wshape.len() != 2 {
                return Err(NnError::Shape {
                    name: wname,
                    expected: vec![0, 0],
                    got: wshape.clone(),
                });
            }
            let (o, inp) = (wshape[0], wshape[1]);
            if let Some(sizes) = expected_sizes {
                let exp = sizes.get(i..i + 2).map(|s| vec![s[1], s[0]]);
                if exp.as_deref() != Some(wshape.as_slice()) {
                    return Err(NnError::Shape {
                        name: wname,
                        expected: exp.unwrap_or_default(),
                        got: wshape.clone(),
                    });
                }
            }
            if let Some(prev) = params.last() {
                let prev: &LayerParams = prev;
                if prev.outputs != inp {
                    return Err(NnError::Shape {
                        name: wname,
                        expected: vec![o, prev.outputs],
                        got: wshape.clone(),
                    });
                }
            }
            if bshape != &vec![o] {
                return Err(NnError::Shape {
                    name: bname,
                    expected: vec![o],
                    got: bshape.clone(),
                });
            }
            if wdata.len() != o * inp {
                return Err(NnError::Data {
                    name: wname,
                    shape: wshape.clone(),
                    len: wdata.len(),
                });
            }
            if bdata.len() != o {
                return Err(NnError::Data {
                    name: bname,
                    shape: bshape.clone(),
                    len: bdata.len(),
                });
            }
            params.push(LayerParams {
                inputs: inp,
                outputs: o,
                weight: wdata.clone(),
                bias: bdata.clone(),
            });
            i += 1;
        }
        if params.is_empty() {
            return Err(NnError::Missing(format!("{prefix}.0.weight")));
        }
        Mlp::from_params(params)
    }
}

/// The regression loss on TD errors `δ = Q(s,a) - y`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Loss {
    /// `ℓ(δ) = δ²`, `ℓ'(δ) = 2δ`.
    #[default]
    Mse,
    /// Huber with κ = 1: `ℓ = δ²/2` if `|δ| ≤ 1` else `|δ| - 1/2`, `ℓ' = clamp(δ, -1, 1)`.
    Huber,
}

impl Loss {
    /// (ℓ(δ), ℓ'(δ)).
    pub fn value_grad(self, delta: f32) -> (f32, f32) {
        match self {
            Loss::Mse => (delta * delta, 2.0 * delta),
            Loss::Huber => {
                if delta.abs() <= 1.0 {
                    (0.5 * delta * delta, delta)
                } else {
                    (delta.abs() - 0.5, delta.signum())
                }
            }
        }
    }
    /// Weighted mean `Σ w_i ℓ(δ_i) / n` and its derivative per sample `w_i ℓ'(δ_i) / n`.
    pub fn weighted(self, deltas: &[f32], weights: &[f32]) -> (f32, Vec<f32>) {
        let n = deltas.len().max(1) as f32;
        let mut total = 0.0;
        let grads = deltas
            .iter()
            .zip(weights)
            .map(|(&d, &w)| {
                let (l, g) = self.value_grad(d);
                total += w * l;
                w * g / n
            })
            .collect();
        (total / n, grads)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    fn tiny() -> Mlp {
        // 2 -> 2 (relu) -> 1
        Mlp::from_params(vec![
            LayerParams {
                inputs: 2,
                outputs: 2,
                weight: vec![1.0, -1.0, 0.5, 2.0],
                bias: vec![0.0, 0.1],
            },
            LayerParams {
                inputs: 2,
                outputs: 1,
                weight: vec![3.0, -2.0],
                bias: vec![0.5],
            },
        ])
        .unwrap()
    }

    #[test]
    fn blend_from_moves_tau_of_the_way_and_forward_uses_it() {
        let mut a = tiny();
        let mut p = a.layer_params();
        for l in &mut p {
            l.weight.iter_mut().for_each(|w| *w += 1.0);
            l.bias.iter_mut().for_each(|b| *b -= 2.0);
        }
        let b = Mlp::from_params(p.clone()).unwrap();
        let before = a.layer_params();
        a.blend_from(&b, 0.25);
        for (got, (x, y)) in a.layer_params().iter().zip(before.iter().zip(&p)) {
            for (g, (u, v)) in got.weight.iter().zip(x.weight.iter().zip(&y.weight)) {
                assert!((g - (0.75 * u + 0.25 * v)).abs() < 1e-6);
            }
            for (g, (u, v)) in got.bias.iter().zip(x.bias.iter().zip(&y.bias)) {
                assert!((g - (0.75 * u + 0.25 * v)).abs() < 1e-6);
            }
        }
        // The tensors follow the host copies: the forward pass sees the blended net.
        let want = Mlp::from_params(a.layer_params())
            .unwrap()
            .forward(&[0.3, -0.7], 1);
        assert_eq!(a.forward(&[0.3, -0.7], 1), want);
        a.blend_from(&b, 1.0);
        assert_eq!(a.forward(&[0.3, -0.7], 1), b.forward(&[0.3, -0.7], 1));
    }

    #[test]
    fn forward_matches_hand_computation() {
        // x = (1, 2): h = relu(1-2+0, 0.5+4+0.1) = (0, 4.6); q = 0*3 - 2*4.6 + 0.5 = -8.7
        let q = tiny().forward(&[1.0, 2.0], 1);
        assert!((q[0] + 8.7).abs() < 1e-5, "{q:?}");
    }

    #[test]
    fn params_round_trip_and_named() {
        let net = tiny();
        let p = net.layer_params();
        assert_eq!(p[0].weight, vec![1.0, -1.0, 0.5, 2.0]);
        let named = net.export_named("q");
        let names: Vec<_> = named.iter().map(|t| t.0.as_str()).collect();
        assert_eq!(names, ["q.0.weight", "q.0.bias", "q.1.weight", "q.1.bias"]);
        assert_eq!(named[0].1, vec![2, 2]);
        assert_eq!(named[2].1, vec![1, 2]);
        let back = Mlp::import_named("q", &named, Some(&[2, 2, 1])).unwrap();
        assert_eq!(back.layer_params(), p);
        let err = Mlp::import_named("q", &named, Some(&[3, 2, 1])).unwrap_err();
        assert!(err.to_string().contains("q.0.weight"), "{err}");
        let mut bad = named.clone();
        bad[3].1 = vec![2];
        let err = Mlp::import_named("q", &bad, None).unwrap_err();
        assert!(err.to_string().contains("q.1.bias"), "{err}");
    }

    #[test]
    fn gradients_match_finite_differences() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let net = Mlp::new(&[4, 6, 5, 3], &mut rng).unwrap();
        let batch = 3;
        let x: Vec<f32> = (0..batch * 4).map(|_| rng.gen_range(-1.0..1.0)).collect();
        let c: Vec<f32> = (0..batch * 3).map(|_| rng.gen_range(-1.0..1.0)).collect();
        // loss = Σ c ⊙ q²/2 (non-linear in q)
        let loss_of = |q: &[f32]| -> f64 {
            q.iter()
                .zip(&c)
                .map(|(&q, &c)| 0.5 * c as f64 * (q as f64).powi(2))
                .sum()
        };
        let (_, _, grads) = net.loss_grads(&x, batch, |q| {
            (
                loss_of(q) as f32,
                q.iter().zip(&c).map(|(q, c)| q * c).collect(),
            )
        });
        let params = net.layer_params();
        let h = 1e-2f32;
        let mut checked = 0;
        for (li, p) in params.iter().enumerate() {
            for k in 0..p.weight.len() + p.bias.len() {
                let eval = |delta: f32| {
                    let mut pp = params.clone();
                    if k < p.weight.len() {
                        pp[li].weight[k] += delta;
                    } else {
                        pp[li].bias[k - p.weight.len()] += delta;
                    }
                    loss_of(&Mlp::from_params(pp).unwrap().forward(&x, batch))
                };
                let fd = (eval(h) - eval(-h)) / (2.0 * h as f64);
                let an = if k < p.weight.len() {
                    let (o, i) = (k / p.inputs, k % p.inputs);
                    grads.layers[li].0[i * p.outputs + o]
                } else {
                    grads.layers[li].1[k - p.weight.len()]
                } as f64;
                assert!(
                    (fd - an).abs() < 2e-3 + 1e-2 * an.abs(),
                    "layer {li} param {k}: fd {fd} vs {an}"
                );
                checked += 1;
            }
        }
        assert_eq!(checked, net.n_params());
        // the hand-written backward equals dfdx's autodiff
        let (_, _, auto) = net.loss_grads_autodiff(&x, batch, |q| {
            (
                loss_of(q) as f32,
                q.iter().zip(&c).map(|(q, c)| q * c).collect(),
            )
        });
        for (a, b) in grads.layers.iter().zip(&auto.layers) {
            for (u, v) in a.0.iter().chain(&a.1).zip(b.0.iter().chain(&b.1)) {
                assert!((u - v).abs() < 1e-5 * (1.0 + v.abs()), "{u} vs {v}");
            }
        }
        // extra rows change nothing but are returned
        let extra: Vec<f32> = (0..2 * 4).map(|_| rng.gen_range(-1.0..1.0)).collect();
        let mut q_extra = Vec::new();
        let (_, _, with) = net.loss_grads_with(&x, batch, &extra, |q, qe| {
            q_extra = qe.to_vec();
            (0.0, q.iter().zip(&c).map(|(q, c)| q * c).collect())
        });
        assert_eq!(q_extra, net.forward(&extra, 2));
        for (a, b) in grads.layers.iter().zip(&with.layers) {
            for (u, v) in a.0.iter().chain(&a.1).zip(b.0.iter().chain(&b.1)) {
                assert!((u - v).abs() < 1e-5 * (1.0 + v.abs()), "{u} vs {v}");
            }
        }
    }

    #[test]
    fn threaded_backward_matches_autodiff() {
        // big enough that dWt and dH run on two threads (batch·in·out >= PARALLEL_MACS)
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        let net = Mlp::new(&[8, 512, 512, 4], &mut rng).unwrap();
        let batch = 8;
        assert!(batch * 512 * 512 >= PARALLEL_MACS);
        let x: Vec<f32> = (0..batch * 8).map(|_| rng.gen_range(-1.0..1.0)).collect();
        let g = |q: &[f32]| (0.0, q.iter().map(|q| q.sin()).collect::<Vec<_>>());
        let (_, _, hand) = net.loss_grads(&x, batch, g);
        let (_, _, auto) = net.loss_grads_autodiff(&x, batch, g);
        for (a, b) in hand.layers.iter().zip(&auto.layers) {
            for (u, v) in a.0.iter().chain(&a.1).zip(b.0.iter().chain(&b.1)) {
                assert!((u - v).abs() < 1e-5 * (1.0 + v.abs()), "{u} vs {v}");
            }
        }
    }

    #[test]
    fn losses_golden() {
        assert_eq!(Loss::Mse.value_grad(0.5), (0.25, 1.0));
        assert_eq!(Loss::Huber.value_grad(0.5), (0.125, 0.5));
        assert_eq!(Loss::Huber.value_grad(-3.0), (2.5, -1.0));
        let (l, g) = Loss::Mse.weighted(&[1.0, -2.0], &[1.0, 0.5]);
        assert_eq!(l, (1.0 + 0.5 * 4.0) / 2.0);
        assert_eq!(g, vec![1.0, -1.0]);
    }

    #[test]
    fn clip_norm_scales() {
        let mut g = MlpGrads {
            layers: vec![(vec![3.0], vec![4.0])],
        };
        assert_eq!(g.clip_norm(1.0), 5.0);
        assert!((g.layers[0].0[0] - 0.6).abs() < 1e-6 && (g.layers[0].1[0] - 0.8).abs() < 1e-6);
    }
}
