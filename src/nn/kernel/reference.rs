//! The reference kernel: `gemm` 0.15, the one under dfdx 0.13's CPU matmul, called with
//! exactly the arguments dfdx passes it; kept for `bench agent`'s A/B and the tests that
//! compare the two kernels' bits.
use super::view::{checked, View};

/// `a · b` with the reference kernel (gemm 0.15, as dfdx calls it), whatever
/// [`use_reference_kernel`] says: for comparisons of the two kernels' bits.
pub fn reference_matmul(a: View, b: View) -> Vec<f32> {
    let mut out = vec![0f32; a.rows * b.cols];
    if checked(a, b, out.len()) {
        reference_into(a, b, &mut out);
    }
    out
}

/// gemm 0.15 with dfdx's arguments (`checked` shapes).
pub(super) fn reference_into(a: View, b: View, out: &mut [f32]) {
    let (m, k, n) = (a.rows, a.cols, b.cols);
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
