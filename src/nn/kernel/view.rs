//! A strided, read-only view of a matrix: what every product of the kernel takes.

/// A strided, read-only view of an `rows x cols` matrix in `data`.
#[derive(Clone, Copy, Debug)]
pub struct View<'a> {
    pub(crate) data: &'a [f32],
    pub(crate) rows: usize,
    pub(crate) cols: usize,
    /// Row and column strides, in elements.
    pub(crate) rs: usize,
    pub(crate) cs: usize,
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

    /// Element (r, c).
    pub fn at(&self, r: usize, c: usize) -> f32 {
        self.data[r * self.rs + c * self.cs]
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

/// Checks shapes and bounds for an output of `len` elements; `false` when there is
/// nothing to compute (an empty output, or `k == 0`: the output is all zeros).
pub(super) fn checked(a: View, b: View, len: usize) -> bool {
    let (m, k, n) = (a.rows, a.cols, b.cols);
    assert_eq!(b.rows, k, "matmul: inner dimensions");
    assert_eq!(len, m * n, "matmul: output length");
    if m == 0 || n == 0 || k == 0 {
        return false;
    }
    // Every element the kernel reads lies inside its slice.
    for v in [&a, &b] {
        assert!(
            (v.rows - 1) * v.rs + (v.cols - 1) * v.cs < v.data.len(),
            "matmul: view out of bounds"
        );
    }
    true
}

/// Helpers for the matmul tests of the kernel.
#[cfg(test)]
pub(super) mod test_support {
    use rand::Rng;

    /// `n` entries in [-1, 1), some exact zeros, as after a ReLU.
    pub fn random(n: usize, rng: &mut impl Rng) -> Vec<f32> {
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

    pub fn bits(v: &[f32]) -> Vec<u32> {
        v.iter().map(|x| x.to_bits()).collect()
    }
}
