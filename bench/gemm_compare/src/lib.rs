//! The one call both binaries make: `dst[m,n] = lhs[m,k] · rhs[k,n]` through gemm 0.15.5
//! or 0.19, with src/nn/gemm.rs's arguments (dst row-major, `read_dst` false, alpha 0,
//! beta 1, no conjugation). Operands are given by column and row strides, so a
//! transposed operand is a stride swap.

/// Which gemm release.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Release {
    V015,
    V019,
}

/// An operand: its data and (column stride, row stride).
pub struct Operand<'a> {
    pub data: &'a [f32],
    pub cs: isize,
    pub rs: isize,
}

impl<'a> Operand<'a> {
    /// Row-major `[rows, cols]`, read as it is (`t = false`) or transposed: then `data`
    /// holds `[cols, rows]` row-major.
    pub fn new(data: &'a [f32], rows: usize, cols: usize, t: bool) -> Self {
        assert_eq!(data.len(), rows * cols, "operand length");
        let (cs, rs) = if t {
            (rows as isize, 1)
        } else {
            (1, cols as isize)
        };
        Operand { data, cs, rs }
    }
}

macro_rules! call {
    ($krate:ident, $m:expr, $n:expr, $k:expr, $dst:expr, $lhs:expr, $rhs:expr, $th:expr) => {
        // SAFETY: `Operand::new` checked both operands' lengths against their shapes, and
        // `dst` is `m * n` long (asserted by the caller), so every strided read and write
        // stays inside its slice.
        unsafe {
            $krate::gemm(
                $m,
                $n,
                $k,
                $dst.as_mut_ptr(),
                1,
                $n as isize,
                false,
                $lhs.data.as_ptr(),
                $lhs.cs,
                $lhs.rs,
                $rhs.data.as_ptr(),
                $rhs.cs,
                $rhs.rs,
                0.0,
                1.0,
                false,
                false,
                false,
                if $th > 1 {
                    $krate::Parallelism::Rayon($th)
                } else {
                    $krate::Parallelism::None
                },
            )
        }
    };
}

/// `dst = lhs · rhs` with `lhs` `[m, k]` and `rhs` `[k, n]`, on `threads` threads.
pub fn matmul(
    r: Release,
    (m, k, n): (usize, usize, usize),
    dst: &mut [f32],
    lhs: &Operand,
    rhs: &Operand,
    threads: usize,
) {
    assert_eq!(dst.len(), m * n, "dst length");
    assert_eq!(lhs.data.len(), m * k, "lhs length");
    assert_eq!(rhs.data.len(), k * n, "rhs length");
    match r {
        Release::V015 => call!(gemm15, m, n, k, dst, lhs, rhs, threads),
        Release::V019 => call!(gemm19, m, n, k, dst, lhs, rhs, threads),
    }
}

/// How many entries of `a` and `b` differ in at least one bit.
pub fn differing(a: &[f32], b: &[f32]) -> usize {
    a.iter()
        .zip(b)
        .filter(|(x, y)| x.to_bits() != y.to_bits())
        .count()
}
