//! The network's matmuls on host buffers, with [`fixed`]'s kernel: every
//! output element is one multiply-add chain in a fixed order, so a result has the same
//! bits on every CPU (AVX-512, AVX2 or neither) and thread count.
//!
//! The previous kernel, `gemm` 0.15 (the one under dfdx 0.13's CPU matmul) called with
//! exactly the arguments dfdx passes it, is kept as a reference for `bench agent`'s A/B
//! ([`use_reference_kernel`]). It sums each element in one chain too, fused, or unfused
//! on its one-row path as the fixed kernel does; but it splits the inner dimension into
//! blocks of up to 512 (the 1024-1024 net's), and there its bits differ from the fixed
//! kernel's in the last places (tested below to stay within rounding; `bench agent`
//! counts the differing elements).

pub mod fixed;
mod reference;
mod view;

use reference::reference_into;
pub use reference::reference_matmul;
use std::mem::MaybeUninit;
use std::sync::atomic::{AtomicBool, Ordering};
use view::checked;
pub use view::View;

static REFERENCE: AtomicBool = AtomicBool::new(false);

/// Benchmarks only: route every network matmul through gemm 0.15 (`true`) or the fixed
/// kernel (`false`, the default), process-wide.
pub fn use_reference_kernel(on: bool) {
    REFERENCE.store(on, Ordering::SeqCst);
}

fn reference() -> bool {
    REFERENCE.load(Ordering::Relaxed)
}

/// `out = a · b`, `out` row-major `a.rows x b.cols` (overwritten, not read).
pub fn matmul_into(a: View, b: View, out: &mut [f32]) {
    if !checked(a, b, out.len()) {
        out.fill(0.0);
        return;
    }
    if reference() {
        reference_into(a, b, out);
    } else {
        fixed_into(a, b, fixed::as_uninit(out));
    }
}

/// The fixed kernel into `out` (`checked` shapes), which it writes whole.
fn fixed_into(a: View, b: View, out: &mut [MaybeUninit<f32>]) {
    fixed::matmul(
        fixed::Kernel::detect(),
        a,
        b,
        out,
        rayon::current_num_threads(),
    );
}

/// `a · w` in a new row-major buffer for a weight matrix `w` (`a.cols x n`, row-major)
/// that is also given as [`fixed::pack`](fixed::pack)'s panels, `packed`: the
/// kernel reads those (the reference kernel reads `w`).
pub fn matmul_weights(a: View, w: &[f32], packed: &[f32], n: usize) -> Vec<f32> {
    if reference() || a.rows == 0 || n == 0 || a.cols == 0 {
        return matmul(a, View::new(w, a.cols, n));
    }
    assert!(
        (a.rows - 1) * a.rs + (a.cols - 1) * a.cs < a.data.len(),
        "matmul: view out of bounds"
    );
    new_output(a.rows * n, |out| {
        fixed::matmul_packed(
            fixed::Kernel::detect(),
            a,
            packed,
            n,
            out,
            rayon::current_num_threads(),
        )
    })
}

/// A buffer of `len` elements that `write` fills whole (never zeroed first: the
/// products' outputs are large, and clearing them cost a few percent of an update).
fn new_output(len: usize, write: impl FnOnce(&mut [MaybeUninit<f32>])) -> Vec<f32> {
    let mut out = Vec::with_capacity(len);
    write(&mut out.spare_capacity_mut()[..len]);
    // SAFETY: `write` initialised all `len` elements (the kernels write every output).
    unsafe { out.set_len(len) };
    out
}

/// `a · b` in a new row-major buffer.
pub fn matmul(a: View, b: View) -> Vec<f32> {
    let len = a.rows * b.cols;
    if reference() {
        let mut out = vec![0f32; len];
        matmul_into(a, b, &mut out);
        return out;
    }
    if !checked(a, b, len) {
        return vec![0f32; len];
    }
    new_output(len, |out| fixed_into(a, b, out))
}

#[cfg(test)]
mod tests {
    use super::view::test_support::{bits, random};
    use super::{matmul, matmul_into, matmul_weights, View};
    use dfdx::prelude::{Axes2, Cpu, PermuteTo, TensorFromVec, TryMatMul};
    use rand::SeedableRng;

    /// Every product the network takes (forward, dWt = Hᵀ·dZ, dH = dZ·Wtᵀ), at shapes of
    /// the E8 nets (acting, batch-64 and 128-row updates) and a small odd one: the
    /// reference kernel equals dfdx's `matmul` to the bit, and the fixed kernel (plain
    /// and with packed weights) agrees with it to rounding, on 1 and 2 threads.
    #[test]
    fn products_match_dfdx_matmul() {
        let dev = Cpu::default();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        // (rows, in, out)
        for &(r, i, o) in &[
            (1, 15, 256),
            (2, 256, 256),
            (8, 1024, 1024),
            (128, 15, 256),
            (128, 256, 256),
            (128, 256, 21),
            (64, 1024, 1024),
            (3, 7, 5),
        ] {
            let h = random(r * i, &mut rng);
            let w = random(i * o, &mut rng);
            let dz = random(r * o, &mut rng);
            let th = dev.tensor_from_vec(h.clone(), (r, i));
            let tw = dev.tensor_from_vec(w.clone(), (i, o));
            let tdz = dev.tensor_from_vec(dz.clone(), (r, o));
            let want_fwd = th.clone().matmul(tw.clone()).as_vec();
            let want_dw = th.permute::<_, Axes2<1, 0>>().matmul(tdz.clone()).as_vec();
            let want_dh = tdz.matmul(tw.permute::<_, Axes2<1, 0>>()).as_vec();
            let mut packed = Vec::new();
            super::fixed::pack(&w, i, o, &mut packed);
            for threads in [1, 2] {
                let pool = rayon::ThreadPoolBuilder::new()
                    .num_threads(threads)
                    .build()
                    .unwrap();
                let (vh, vw, vdz) = (
                    View::new(&h, r, i),
                    View::new(&w, i, o),
                    View::new(&dz, r, o),
                );
                let reference = super::reference_matmul;
                let at = format!("{r}x{i}x{o}, {threads} thread(s)");
                pool.install(|| {
                    assert_eq!(
                        bits(&reference(vh, vw)),
                        bits(&want_fwd),
                        "ref forward {at}"
                    );
                    assert_eq!(bits(&reference(vh.t(), vdz)), bits(&want_dw), "ref dW {at}");
                    assert_eq!(bits(&reference(vdz, vw.t())), bits(&want_dh), "ref dH {at}");
                    let close = |got: &[f32], want: &[f32], k: usize, what: &str| {
                        assert_eq!(got.len(), want.len());
                        // |error| <= k * eps * sum|a||b| <= k * eps * k (entries in [-1, 1])
                        let tol = 2.0 * (k as f32) * (k as f32) * f32::EPSILON;
                        for (g, w) in got.iter().zip(want) {
                            assert!((g - w).abs() <= tol, "{what} {at}: {g} vs {w}");
                        }
                    };
                    close(&matmul(vh, vw), &want_fwd, i, "forward");
                    close(
                        &matmul_weights(vh, &w, &packed, o),
                        &want_fwd,
                        i,
                        "packed forward",
                    );
                    close(&matmul(vh.t(), vdz), &want_dw, r, "dW");
                    close(&matmul(vdz, vw.t()), &want_dh, o, "dH");
                });
            }
        }
    }

    #[test]
    fn empty_and_bad_shapes() {
        let a = [1.0, 2.0];
        let b: [f32; 0] = [];
        let mut out = [7.0; 2];
        matmul_into(View::new(&a, 2, 1).t().t(), View::new(&b, 1, 0), &mut []);
        matmul_into(View::new(&b, 2, 0), View::new(&b, 0, 1), &mut out);
        assert_eq!(out, [0.0, 0.0]);
        let r = std::panic::catch_unwind(|| matmul(View::new(&a, 1, 2), View::new(&a, 1, 2)));
        assert!(r.is_err(), "inner dimensions must agree");
    }
}
