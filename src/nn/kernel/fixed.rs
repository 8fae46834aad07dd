//! A matmul whose every output element is one fused multiply-add chain in a fixed order,
//! `c = fma(a[i,0], b[0,j], 0); c = fma(a[i,1], b[1,j], c); ...; c = fma(a[i,k-1], b[k-1,j], c)`,
//! on every CPU: AVX-512, AVX2 + FMA and the portable loop (`f32::mul_add`) vectorise
//! across output columns only, never across the reduction, so they give the same bits.
//! So do the thread count (threads split output tiles) and the problem's orientation
//! (`C = A·B` and `Cᵀ = Bᵀ·Aᵀ` compute the same chains). A run is therefore reproducible
//! across hosts whatever SIMD width they have, which a blocked GEMM that sums partial
//! dot products (gemm 0.19's AVX-512 and AVX2 kernels differ from each other) is not.
//!
//! The exception, [`Sum::of`]: where gemm 0.15 (the reference kernel) sums with a
//! multiply then an add, so does this one (`c = c + a*b`, same order): a one-row product
//! with `B`'s rows contiguous (acting for one state), a one-column one, and `k <= 2`.
//! With it, every product of the 256-256 nets has gemm 0.15's bits, so the shipped
//! results reproduce (fused one-row products change seed 3's whole chain from E14 on).
//!
//! Layout: register tiles of `MR x NR` outputs. The `A` operand is read in place through
//! its strides (each row panel broadcasts one element per row per step); the `B` operand
//! is read in place when its rows are contiguous, else the problem is transposed or `B`
//! is copied. A column panel of `B` that several row panels read, or a partial one, is
//! copied contiguous (zero-padded); weights come packed already ([`pack`]).

use super::view::View;
use std::mem::MaybeUninit;

/// `out` as a slice the kernels may write (not read) uninitialised.
pub(super) fn as_uninit(out: &mut [f32]) -> &mut [MaybeUninit<f32>] {
    // SAFETY: same layout; only valid f32 values are written through it.
    unsafe { &mut *(out as *mut [f32] as *mut [MaybeUninit<f32>]) }
}

/// Which inner loop runs. All give identical results (tested).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kernel {
    /// 8 x 32 tile of AVX-512 registers.
    Avx512,
    /// 6 x 16 tile of AVX2 registers, with FMA.
    Avx2,
    /// Plain loops over `f32::mul_add` (any CPU; slow where FMA is emulated).
    Portable,
}

impl Kernel {
    /// The fastest kernel this CPU runs, or the one `CURRICULUM_KERNEL` names
    /// (`avx512`, `avx2` or `portable`; for benchmarks: every kernel gives the same
    /// bits, so it changes only the speed). A name this CPU cannot run is ignored.
    pub fn detect() -> Kernel {
        use std::sync::OnceLock;
        static K: OnceLock<Kernel> = OnceLock::new();
        *K.get_or_init(|| {
            let available = Kernel::available();
            let named = std::env::var("CURRICULUM_KERNEL").ok().and_then(|name| {
                let name = name.trim().to_ascii_lowercase();
                available.iter().copied().find(|k| k.name() == name)
            });
            named.unwrap_or(available[0])
        })
    }

    /// Kernels this CPU can run, fastest first (for tests and benchmarks).
    pub fn available() -> Vec<Kernel> {
        let mut v = Vec::new();
        #[cfg(target_arch = "x86_64")]
        {
            if std::is_x86_feature_detected!("avx512f") {
                v.push(Kernel::Avx512);
            }
            if std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma") {
                v.push(Kernel::Avx2);
            }
        }
        v.push(Kernel::Portable);
        v
    }

    /// Lower-case name, as `CURRICULUM_KERNEL` takes it.
    pub fn name(self) -> &'static str {
        match self {
            Kernel::Avx512 => "avx512",
            Kernel::Avx2 => "avx2",
            Kernel::Portable => "portable",
        }
    }

    /// Rows and columns of one register tile.
    fn tile(self) -> (usize, usize) {
        match self {
            Kernel::Avx512 => (8, 32),
            Kernel::Avx2 => (6, 16),
            Kernel::Portable => (4, 16),
        }
    }
}

/// Largest tile of any kernel, for the stack buffer edge tiles are written through.
const MAX_TILE: usize = 8 * 32;

/// Problems below this many multiply-adds run on the calling thread.
const PARALLEL_MACS: usize = 1 << 18;

/// Width of the column panels of a packed `B` ([`pack`]); every kernel's tile width
/// divides it.
pub const PANEL: usize = 32;

/// A read-only operand: element (r, c) at `ptr + r*rs + c*cs`, or, if `packed`, a `B`
/// in [`pack`]'s layout.
#[derive(Clone, Copy)]
struct Src {
    ptr: *const f32,
    rs: usize,
    cs: usize,
    packed: bool,
}

/// `w` (row-major `k x n`) as column panels of [`PANEL`] columns, each `[k][PANEL]`
/// contiguous, the last zero-padded: the layout the kernels read `B` in, so a weight
/// matrix packed once per update is read in place by every product that follows.
pub fn pack(w: &[f32], k: usize, n: usize, out: &mut Vec<f32>) {
    assert_eq!(w.len(), k * n, "pack: length");
    let np = n.div_ceil(PANEL);
    // Every element, padding included, is written below: a buffer of the right length
    // (a repack) is not cleared first.
    out.resize(np * k * PANEL, 0.0);
    for (r, row) in w.chunks_exact(n.max(1)).enumerate().take(k) {
        for (p, chunk) in row.chunks(PANEL).enumerate() {
            let at = (p * k + r) * PANEL;
            out[at..at + chunk.len()].copy_from_slice(chunk);
            out[at + chunk.len()..at + PANEL].fill(0.0);
        }
    }
}

/// `out = a · B` with `B` (`k x n`) given as [`pack`]'s panels.
pub(super) fn matmul_packed(
    kern: Kernel,
    a: View,
    b: &[f32],
    n: usize,
    out: &mut [MaybeUninit<f32>],
    threads: usize,
) {
    let (m, k) = (a.rows, a.cols);
    assert_eq!(
        b.len(),
        n.div_ceil(PANEL) * k * PANEL,
        "matmul: packed length"
    );
    assert_eq!(out.len(), m * n, "matmul: output length");
    let c = Dst {
        ptr: out.as_mut_ptr().cast(),
        rs: n,
        cs: 1,
    };
    let threads = threads_for(m, n, k, threads);
    let sb = Src {
        ptr: b.as_ptr(),
        rs: PANEL,
        cs: 1,
        packed: true,
    };
    // Packed weights are a row-major `B`.
    let sum = Sum::of(m, n, k, (a.rs, a.cs), (PANEL, 1));
    Problem::new(kern, sum, (m, n, k), src(a), sb, c).run(threads);
}

/// `threads` for a product this large, else 1 (below [`PARALLEL_MACS`]).
fn threads_for(m: usize, n: usize, k: usize, threads: usize) -> usize {
    if m * n * k >= PARALLEL_MACS {
        threads.max(1)
    } else {
        1
    }
}

fn src(v: View) -> Src {
    Src {
        ptr: v.data.as_ptr(),
        rs: v.rs,
        cs: v.cs,
        packed: false,
    }
}

/// The output: element (r, c) at `ptr + r*rs + c*cs`; tiles are disjoint, so threads
/// write through copies of it.
#[derive(Clone, Copy)]
struct Dst {
    ptr: *mut f32,
    rs: usize,
    cs: usize,
}

// SAFETY: threads write disjoint elements of the output, and read the inputs only.
unsafe impl Send for Src {}
unsafe impl Sync for Src {}
unsafe impl Send for Dst {}
unsafe impl Sync for Dst {}

/// `out = a · b` (row-major `a.rows x b.cols`, overwritten), with kernel `kern` on up to
/// `threads` rayon threads. Shapes and bounds are the caller's to check
/// (`kernel::matmul_into`); `k >= 1`, `m, n >= 1`.
pub(super) fn matmul(kern: Kernel, a: View, b: View, out: &mut [MaybeUninit<f32>], threads: usize) {
    let (m, k, n) = (a.rows, a.cols, b.cols);
    debug_assert_eq!(b.rows, k);
    assert_eq!(out.len(), m * n, "matmul: output length");
    let c = Dst {
        ptr: out.as_mut_ptr().cast(),
        rs: n,
        cs: 1,
    };
    let threads = threads_for(m, n, k, threads);
    oriented(kern, m, n, k, src(a), src(b), c, threads);
}

/// Runs `C = A·B` or, when that copies fewer elements, the same chains as `Cᵀ = Bᵀ·Aᵀ`:
/// the kernel wants its second operand's rows contiguous, so `B` is used in place if
/// `b.cs == 1`, `Aᵀ` if `a.rs == 1`, else `B` is copied (k·n elements) or `A` (k·m, and
/// `C` is then written transposed), whichever is less.
#[allow(clippy::too_many_arguments)]
fn oriented(kern: Kernel, m: usize, n: usize, k: usize, a: Src, b: Src, c: Dst, threads: usize) {
    let sum = Sum::of(m, n, k, (a.rs, a.cs), (b.rs, b.cs));
    let t = |s: Src| Src {
        ptr: s.ptr,
        rs: s.cs,
        cs: s.rs,
        packed: false,
    };
    let ct = Dst {
        ptr: c.ptr,
        rs: c.cs,
        cs: c.rs,
    };
    if b.cs == 1 {
        Problem::new(kern, sum, (m, n, k), a, b, c).run(threads);
    } else if a.rs == 1 {
        Problem::new(kern, sum, (n, m, k), t(b), t(a), ct).run(threads);
    } else if k * n <= m * (k + n) {
        // Copying B (k·n elements) costs less than copying A and writing C transposed.
        let packed = row_major(b, k, n);
        Problem::new(kern, sum, (m, n, k), a, contiguous(&packed, n), c).run(threads);
    } else {
        let packed = row_major(t(a), k, m);
        Problem::new(kern, sum, (n, m, k), t(b), contiguous(&packed, m), ct).run(threads);
    }
}

/// A row-major copy of the `rows x cols` matrix `s`.
fn row_major(s: Src, rows: usize, cols: usize) -> Vec<f32> {
    let mut out = Vec::with_capacity(rows * cols);
    for r in 0..rows {
        // SAFETY: inside the operand (bounds checked by the caller).
        out.extend((0..cols).map(|col| unsafe { *s.ptr.add(r * s.rs + col * s.cs) }));
    }
    out
}

fn contiguous(v: &[f32], cols: usize) -> Src {
    Src {
        ptr: v.as_ptr(),
        rs: cols,
        cs: 1,
        packed: false,
    }
}

/// `C[m, n] = A[m, k] · B[k, n]` with `B`'s rows contiguous (`b.cs == 1`), on one
/// kernel and summing rule.
#[derive(Clone, Copy)]
struct Problem {
    kern: Kernel,
    sum: Sum,
    m: usize,
    n: usize,
    k: usize,
    a: Src,
    b: Src,
    c: Dst,
}

impl Problem {
    fn new(
        kern: Kernel,
        sum: Sum,
        (m, n, k): (usize, usize, usize),
        a: Src,
        b: Src,
        c: Dst,
    ) -> Problem {
        debug_assert_eq!(b.cs, 1);
        Problem {
            kern,
            sum,
            m,
            n,
            k,
            a,
            b,
            c,
        }
    }

    /// Computes `C` on up to `threads` threads.
    fn run(self, threads: usize) {
        let Problem { kern, m, n, .. } = self;
        let (mr, nr) = kern.tile();
        let (mp, np) = (m.div_ceil(mr), n.div_ceil(nr));
        // Split the larger panel count among threads; each thread owns whole tiles.
        let work = |rows: std::ops::Range<usize>, cols: std::ops::Range<usize>| {
            // SAFETY: the tiles of `rows x cols` lie inside the matrices, and no other
            // thread writes them.
            unsafe { self.tiles(rows, cols) }
        };
        if threads <= 1 {
            work(0..mp, 0..np);
            return;
        }
        let split = |count: usize, part: usize| {
            let per = count.div_ceil(threads);
            (part * per).min(count)..((part + 1) * per).min(count)
        };
        rayon::scope(|s| {
            for part in 1..threads {
                s.spawn(move |_| {
                    if np >= threads || np >= mp {
                        work(0..mp, split(np, part))
                    } else {
                        work(split(mp, part), 0..np)
                    }
                });
            }
            if np >= threads || np >= mp {
                work(0..mp, split(np, 0))
            } else {
                work(split(mp, 0), 0..np)
            }
        });
    }

    /// Every tile in row panels `rows` x column panels `cols`.
    ///
    /// # Safety
    /// `a`, `b`, `c` address `m x k`, `k x n` (rows contiguous) and `m x n` matrices, and no
    /// other thread touches these tiles of `c`.
    unsafe fn tiles(self, rows: std::ops::Range<usize>, cols: std::ops::Range<usize>) {
        let Problem {
            kern,
            sum,
            m,
            n,
            k,
            a,
            b,
            c,
        } = self;
        let (mr, nr) = kern.tile();
        let mut b_pack: Vec<f32> = Vec::new();
        let mut tile = [0f32; MAX_TILE];
        let reused = rows.len() >= 2;
        for jp in cols {
            let j0 = jp * nr;
            let nv = nr.min(n - j0);
            // The panel is copied ([k][nr], zero-padded) when several row panels read it or it
            // is partial: B's rows are often 4 KiB apart, which maps a whole panel onto a few
            // cache sets. A single row panel (acting) streams it in place.
            let (bp, b_ks) = if b.packed {
                (b.ptr.add((j0 / PANEL) * k * PANEL + j0 % PANEL), PANEL)
            } else if nv == nr && !reused {
                (b.ptr.add(j0), b.rs)
            } else {
                // Every element is written (a partial panel zero-padded): not cleared first.
                b_pack.resize(k * nr, 0.0);
                for (r, dst) in b_pack.chunks_exact_mut(nr).enumerate() {
                    let src = std::slice::from_raw_parts(b.ptr.add(r * b.rs + j0), nv);
                    dst[..nv].copy_from_slice(src);
                    dst[nv..].fill(0.0);
                }
                (b_pack.as_ptr(), nr)
            };
            for ip in rows.clone() {
                let i0 = ip * mr;
                let mv = mr.min(m - i0);
                // Straight into C when the kernel writes exactly the valid rows and columns.
                let direct = nv == nr && c.cs == 1 && kernel_rows(kern, mv) == mv;
                let (out, o_rs) = if direct {
                    (c.ptr.add(i0 * c.rs + j0), c.rs)
                } else {
                    (tile.as_mut_ptr(), nr)
                };
                let p = Panel {
                    k,
                    a: a.ptr.add(i0 * a.rs),
                    a_rs: a.rs,
                    a_ks: a.cs,
                    b: bp,
                    b_ks,
                    c: out,
                    c_rs: o_rs,
                    a_rows: usize::MAX,
                    sum,
                };
                // A partial row panel may run a kernel with more rows (`kernel_rows`): then
                // it writes into `tile` and only its valid rows are copied out.
                panel(kern, p, mv);
                if !direct {
                    for r in 0..mv {
                        for t in 0..nv {
                            *c.ptr.add((i0 + r) * c.rs + (j0 + t) * c.cs) = tile[r * nr + t];
                        }
                    }
                }
            }
        }
    }
}

/// Rows of the kernel that runs for `rows` valid rows (1..=MR), and so writes: the
/// smallest row count a kernel exists for that covers them.
fn kernel_rows(kern: Kernel, rows: usize) -> usize {
    let (mr, _) = kern.tile();
    match rows {
        1 | 2 if kern != Kernel::Portable => rows,
        3 | 4 => 4,
        _ => mr,
    }
}

/// Runs the kernel of [`kernel_rows`] rows for `rows` valid rows of panel `p`; the
/// kernel's rows past the valid ones repeat the last.
unsafe fn panel(kern: Kernel, p: Panel, rows: usize) {
    let kr = kernel_rows(kern, rows);
    let p = p.clamp(rows, kr);
    match p.sum {
        Sum::Fused => panel_sum::<true>(kern, p, kr),
        Sum::Unfused => panel_sum::<false>(kern, p, kr),
    }
}

unsafe fn panel_sum<const FUSED: bool>(kern: Kernel, p: Panel, kr: usize) {
    match (kern, kr) {
        #[cfg(target_arch = "x86_64")]
        (Kernel::Avx512, 1) => x86::avx512::<1, FUSED>(p),
        #[cfg(target_arch = "x86_64")]
        (Kernel::Avx512, 2) => x86::avx512::<2, FUSED>(p),
        #[cfg(target_arch = "x86_64")]
        (Kernel::Avx512, 4) => x86::avx512::<4, FUSED>(p),
        #[cfg(target_arch = "x86_64")]
        (Kernel::Avx512, _) => x86::avx512::<8, FUSED>(p),
        #[cfg(target_arch = "x86_64")]
        (Kernel::Avx2, 1) => x86::avx2::<1, FUSED>(p),
        #[cfg(target_arch = "x86_64")]
        (Kernel::Avx2, 2) => x86::avx2::<2, FUSED>(p),
        #[cfg(target_arch = "x86_64")]
        (Kernel::Avx2, 4) => x86::avx2::<4, FUSED>(p),
        #[cfg(target_arch = "x86_64")]
        (Kernel::Avx2, _) => x86::avx2::<6, FUSED>(p),
        _ => portable::<4, FUSED>(p),
    }
}

/// How each output element's chain adds a term.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Sum {
    /// `c = fma(a, b, c)`.
    Fused,
    /// `c = c + a*b`, rounded twice.
    Unfused,
}

impl Sum {
    /// Where gemm 0.15 (the reference kernel) sums unfused, so does this kernel,
    /// so that those products keep the bits the shipped results were produced with: its
    /// matrix-vector path (one row with `B`'s rows contiguous, as acting for one state
    /// multiplies by the weights; or one column with `A`'s columns contiguous) and its
    /// path for `k <= 2`. `(rs, cs)`: the operands' strides.
    fn of(m: usize, n: usize, k: usize, a: (usize, usize), b: (usize, usize)) -> Sum {
        if k <= 2 || (m == 1 && b.1 <= b.0) || (n == 1 && a.0 <= a.1) {
            Sum::Unfused
        } else {
            Sum::Fused
        }
    }
}

/// One register tile's inputs: `A` element (r, t) at `a + r*a_rs + t*a_ks`, `B` row `t`
/// at `b + t*b_ks` (tile-width contiguous), output row `r` at `c + r*c_rs`.
#[derive(Clone, Copy)]
struct Panel {
    k: usize,
    a: *const f32,
    a_rs: usize,
    a_ks: usize,
    b: *const f32,
    b_ks: usize,
    c: *mut f32,
    c_rs: usize,
    /// Valid rows of A (the kernel's rows past them repeat the last).
    a_rows: usize,
    sum: Sum,
}

impl Panel {
    /// For a kernel of `mr` rows run on `rows < mr` valid ones: the extra rows read the
    /// last valid row of A (never past it). Their outputs land in the rows after the
    /// valid ones, so the caller must pass an output tile, not C.
    fn clamp(self, rows: usize, mr: usize) -> Panel {
        debug_assert!(rows >= 1 && rows <= mr);
        Panel {
            a_rows: rows,
            ..self
        }
    }

    /// Offset of A's row `r` (clamped to the valid rows).
    #[inline(always)]
    fn a_row(&self, r: usize) -> usize {
        r.min(self.a_rows - 1) * self.a_rs
    }
}

/// The reference loop; the SIMD kernels compute exactly this.
unsafe fn portable<const MR: usize, const FUSED: bool>(p: Panel) {
    const NR: usize = 16;
    let mut acc = [[0f32; NR]; MR];
    for t in 0..p.k {
        let brow = std::slice::from_raw_parts(p.b.add(t * p.b_ks), NR);
        for (r, accr) in acc.iter_mut().enumerate() {
            let av = *p.a.add(p.a_row(r) + t * p.a_ks);
            for (c, &bv) in accr.iter_mut().zip(brow) {
                *c = if FUSED {
                    av.mul_add(bv, *c)
                } else {
                    *c + av * bv
                };
            }
        }
    }
    for (r, accr) in acc.iter().enumerate() {
        std::ptr::copy_nonoverlapping(accr.as_ptr(), p.c.add(r * p.c_rs), NR);
    }
}

#[cfg(target_arch = "x86_64")]
mod x86 {
    use super::Panel;
    use std::arch::x86_64::*;

    /// One kernel per instruction set: an `MR x 2·LANES` tile in two registers per row,
    /// one broadcast of A and two FMAs per row and step.
    macro_rules! kernel {
        ($name:ident, $feature:literal, $lanes:literal, $zero:ident, $load:ident,
         $splat:ident, $fma:ident, $mul:ident, $add:ident, $store:ident) => {
            #[target_feature(enable = $feature)]
            pub(super) unsafe fn $name<const MR: usize, const FUSED: bool>(p: Panel) {
                let rows: [usize; MR] = std::array::from_fn(|r| p.a_row(r));
                let mut acc = [[$zero(); 2]; MR];
                for t in 0..p.k {
                    let brow = p.b.add(t * p.b_ks);
                    let b0 = $load(brow);
                    let b1 = $load(brow.add($lanes));
                    let arow = p.a.add(t * p.a_ks);
                    for (r, accr) in acc.iter_mut().enumerate() {
                        let av = $splat(*arow.add(rows[r]));
                        if FUSED {
                            accr[0] = $fma(av, b0, accr[0]);
                            accr[1] = $fma(av, b1, accr[1]);
                        } else {
                            accr[0] = $add(accr[0], $mul(av, b0));
                            accr[1] = $add(accr[1], $mul(av, b1));
                        }
                    }
                }
                for (r, accr) in acc.iter().enumerate() {
                    let row = p.c.add(r * p.c_rs);
                    $store(row, accr[0]);
                    $store(row.add($lanes), accr[1]);
                }
            }
        };
    }

    kernel!(
        avx512,
        "avx512f",
        16,
        _mm512_setzero_ps,
        _mm512_loadu_ps,
        _mm512_set1_ps,
        _mm512_fmadd_ps,
        _mm512_mul_ps,
        _mm512_add_ps,
        _mm512_storeu_ps
    );
    kernel!(
        avx2,
        "avx2,fma",
        8,
        _mm256_setzero_ps,
        _mm256_loadu_ps,
        _mm256_set1_ps,
        _mm256_fmadd_ps,
        _mm256_mul_ps,
        _mm256_add_ps,
        _mm256_storeu_ps
    );
}

#[cfg(test)]
mod tests {
    use super::super::view::test_support::{bits, random};
    use super::super::view::View;
    use super::{matmul, Kernel};
    use rand::SeedableRng;

    /// Tests: [`matmul`] with the thread split taken whatever the problem size.
    fn run_forced(kern: Kernel, a: View, b: View, out: &mut [f32], threads: usize) {
        let (m, k, n) = (a.rows, a.cols, b.cols);
        let c = super::Dst {
            ptr: out.as_mut_ptr(),
            rs: n,
            cs: 1,
        };
        super::oriented(kern, m, n, k, super::src(a), super::src(b), c, threads);
    }

    /// The defining chain, one element at a time (fused, or unfused where
    /// [`super::Sum::of`] says).
    fn chain(a: View, b: View) -> Vec<f32> {
        let mut out = vec![0f32; a.rows * b.cols];
        let sum = super::Sum::of(a.rows, b.cols, a.cols, (a.rs, a.cs), (b.rs, b.cs));
        for i in 0..a.rows {
            for j in 0..b.cols {
                let mut c = 0f32;
                for t in 0..a.cols {
                    c = if sum == super::Sum::Unfused {
                        c + a.at(i, t) * b.at(t, j)
                    } else {
                        a.at(i, t).mul_add(b.at(t, j), c)
                    };
                }
                out[i * b.cols + j] = c;
            }
        }
        out
    }

    /// Every kernel, on 1 and 3 threads, in every operand orientation the network uses
    /// (and neither operand contiguous), gives the chain's bits, on shapes with partial
    /// tiles in both directions.
    #[test]
    fn every_kernel_gives_the_chains_bits() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        for &(m, k, n) in &[
            (1, 1, 1),
            (5, 2, 40),
            (40, 9, 1),
            (1, 15, 256),
            (3, 7, 5),
            (8, 1024, 21),
            (13, 33, 47),
            (64, 100, 96),
            (7, 300, 70),
        ] {
            let a = random(m * k, &mut rng);
            let b = random(k * n, &mut rng);
            let at = random(m * k, &mut rng);
            let bt = random(k * n, &mut rng);
            let va = View::new(&a, m, k);
            let vb = View::new(&b, k, n);
            let vat = View::new(&at, k, m).t();
            let vbt = View::new(&bt, n, k).t();
            for (name, x, y) in [
                ("a.b", va, vb),
                ("at.b", vat, vb),
                ("a.bt", va, vbt),
                ("at.bt", vat, vbt),
            ] {
                let want = bits(&chain(x, y));
                for kern in Kernel::available() {
                    for threads in [1, 3] {
                        let mut out = vec![f32::NAN; m * n];
                        let pool = rayon::ThreadPoolBuilder::new()
                            .num_threads(threads)
                            .build()
                            .unwrap();
                        // Force the threaded path even on small shapes.
                        pool.install(|| run_forced(kern, x, y, &mut out, threads));
                        assert_eq!(
                            bits(&out),
                            want,
                            "{name} {m}x{k}x{n} {kern:?} {threads} thread(s)"
                        );
                    }
                }
            }
        }
    }

    /// A packed `B` gives the same bits as the plain one, on every kernel.
    #[test]
    fn packed_b_gives_the_same_bits() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        for &(m, k, n) in &[
            (1, 15, 256),
            (3, 7, 5),
            (8, 1024, 21),
            (130, 64, 100),
            (64, 300, 1024),
        ] {
            let a = random(m * k, &mut rng);
            let b = random(k * n, &mut rng);
            let va = View::new(&a, m, k);
            let want = bits(&chain(va, View::new(&b, k, n)));
            let mut packed = Vec::new();
            super::pack(&b, k, n, &mut packed);
            for kern in Kernel::available() {
                for threads in [1, 2] {
                    let mut out = vec![f32::NAN; m * n];
                    super::matmul_packed(kern, va, &packed, n, super::as_uninit(&mut out), threads);
                    assert_eq!(bits(&out), want, "{m}x{k}x{n} {kern:?} {threads}");
                }
            }
        }
    }

    /// A one-row product with the weights as the forward passes them (acting for one
    /// state) has gemm 0.15's bits: its matrix-vector path sums unfused in the same order.
    #[test]
    fn one_row_products_match_the_reference_kernel() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(8);
        for &(k, n) in &[
            (15, 256),
            (256, 256),
            (256, 21),
            (21, 256),
            (1024, 1024),
            (7, 5),
        ] {
            let a = random(k, &mut rng);
            let b = random(k * n, &mut rng);
            let (va, vb) = (View::new(&a, 1, k), View::new(&b, k, n));
            let want = bits(&super::super::reference::reference_matmul(va, vb));
            let mut packed = Vec::new();
            super::pack(&b, k, n, &mut packed);
            for kern in Kernel::available() {
                let mut out = vec![f32::NAN; n];
                matmul(kern, va, vb, super::as_uninit(&mut out), 1);
                assert_eq!(bits(&out), want, "1x{k}x{n} {kern:?}");
                let mut out = vec![f32::NAN; n];
                super::matmul_packed(kern, va, &packed, n, super::as_uninit(&mut out), 1);
                assert_eq!(bits(&out), want, "packed 1x{k}x{n} {kern:?}");
            }
        }
    }

    #[test]
    fn threaded_threshold_path_matches() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(6);
        let (m, k, n) = (64, 256, 200);
        let a = random(m * k, &mut rng);
        let b = random(k * n, &mut rng);
        let (va, vb) = (View::new(&a, m, k), View::new(&b, k, n));
        let want = bits(&chain(va, vb));
        for kern in Kernel::available() {
            let mut out = vec![0f32; m * n];
            matmul(kern, va, vb, super::as_uninit(&mut out), 2);
            assert_eq!(bits(&out), want, "{kern:?}");
        }
    }
}
