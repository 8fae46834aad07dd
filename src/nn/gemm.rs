//! The network's matmuls on host buffers: `gemm` 0.15 (the kernel under dfdx 0.13's CPU
//! matmul) called with exactly the arguments dfdx passes it — the same strides, `alpha`,
//! `beta`, `read_dst = false` and `Parallelism::Rayon(rayon::current_num_threads())` — so
//! every product is bit-identical to `Tensor::matmul`, without dfdx's per-call output
//! allocation, zero fill and copy back to the host. The weights stay in the dfdx tensors;
//! the GEMM reads their host copies, which are kept equal to them (`nn::Layer`).
//!
//! gemm splits output tiles among threads, never the reduction, so the thread count does
//! not change a result either (tested below against dfdx).

/// A strided, read-only view of an `rows x cols` matrix in `data`.
#[derive(Clone, Copy, Debug)]
pub struct View<'a> {
    data: &'a [f32],
    rows: usize,
    cols: usize,
    /// Row and column strides, in elements.
    rs: usize,
    cs: usize,
}

impl<'a> View<'a> {
    /// A row-major `rows x cols` matrix.
    pub fn new(data: &'a [f32], rows: usize, cols: usize) -> View<'a> {
        assert_eq!(data.len(), rows * cols, "matrix view: length");
        View {
            data,
            rows,
            cols,
            rs: cols,
            cs: 1,
        }
    }

    /// The transpose (a stride swap, no copy).
    pub fn t(self) -> View<'a> {
        View {
            rows: self.cols,
            cols: self.rows,
            rs: self.cs,
            cs: self.rs,
            ..self
        }
    }
}

/// `out = a · b`, `out` row-major `a.rows x b.cols` (overwritten, not read).
pub fn matmul_into(a: View, b: View, out: &mut [f32]) {
    let (m, k, n) = (a.rows, a.cols, b.cols);
    assert_eq!(b.rows, k, "matmul: inner dimensions");
    assert_eq!(out.len(), m * n, "matmul: output length");
    if m == 0 || n == 0 {
        return;
    }
    if k == 0 {
        out.fill(0.0);
        return;
    }
    // Every element the kernel reads lies inside its slice.
    for v in [&a, &b] {
        assert!(
            (v.rows - 1) * v.rs + (v.cols - 1) * v.cs < v.data.len(),
            "matmul: view out of bounds"
        );
    }
    // SAFETY: the bounds were checked above; `out` is exclusively borrowed and does not
    // alias `a` or `b` (both shared borrows).
    unsafe {
        gemm::gemm(
            m,
            n,
            k,
            out.as_mut_ptr(),
            1,
            n as isize,
            false,
            a.data.as_ptr(),
            a.cs as isize,
            a.rs as isize,
            b.data.as_ptr(),
            b.cs as isize,
            b.rs as isize,
            0.0,
            1.0,
            false,
            false,
            false,
            gemm::Parallelism::Rayon(rayon::current_num_threads()),
        )
    }
}

/// `a · b` in a new row-major buffer.
pub fn matmul(a: View, b: View) -> Vec<f32> {
    let mut out = vec![0f32; a.rows * b.cols];
    matmul_into(a, b, &mut out);
    out
}

#[cfg(test)]
mod tests {
    use super::{matmul, matmul_into, View};
    use dfdx::prelude::{Axes2, Cpu, PermuteTo, TensorFromVec, TryMatMul};
    use rand::{Rng, SeedableRng};

    fn random(n: usize, rng: &mut impl Rng) -> Vec<f32> {
        // Some exact zeros, as after a ReLU.
        (0..n)
            .map(|_| {
                let v: f32 = rng.gen_range(-1.0..1.0);
                if v < -0.7 {
                    0.0
                } else {
                    v
                }
            })
            .collect()
    }

    fn bits(v: &[f32]) -> Vec<u32> {
        v.iter().map(|x| x.to_bits()).collect()
    }

    /// Every product the network takes (forward, dWt = Hᵀ·dZ, dH = dZ·Wtᵀ), at shapes of
    /// the E8 nets (acting, batch-64 and 128-row updates) and a small odd one, equals
    /// dfdx's `matmul` to the bit, on 1 and 2 threads.
    #[test]
    fn products_equal_dfdx_matmul_to_the_bit() {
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
            for threads in [1, 2] {
                let pool = rayon::ThreadPoolBuilder::new()
                    .num_threads(threads)
                    .build()
                    .unwrap();
                let (fwd, dw, dh) = pool.install(|| {
                    let (vh, vw, vdz) = (
                        View::new(&h, r, i),
                        View::new(&w, i, o),
                        View::new(&dz, r, o),
                    );
                    (matmul(vh, vw), matmul(vh.t(), vdz), matmul(vdz, vw.t()))
                });
                let at = format!("{r}x{i}x{o}, {threads} thread(s)");
                assert_eq!(bits(&fwd), bits(&want_fwd), "forward {at}");
                assert_eq!(bits(&dw), bits(&want_dw), "dW {at}");
                assert_eq!(bits(&dh), bits(&want_dh), "dH {at}");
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
