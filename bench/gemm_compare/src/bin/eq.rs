//! Bit-equality of gemm 0.19 against 0.15.5 on random full-precision data, odd shapes,
//! transposed operands (stride swaps, as src/nn/gemm.rs's `.t()`), 1 and 2 threads.
//! Prints each differing case and a count.
use rand::{Rng, SeedableRng};
fn call(
    v: u8,
    m: usize,
    n: usize,
    k: usize,
    dst: &mut [f32],
    lhs: &[f32],
    lcs: isize,
    lrs: isize,
    rhs: &[f32],
    rcs: isize,
    rrs: isize,
    th: usize,
) {
    unsafe {
        if v == 15 {
            gemm15::gemm(
                m,
                n,
                k,
                dst.as_mut_ptr(),
                1,
                n as isize,
                false,
                lhs.as_ptr(),
                lcs,
                lrs,
                rhs.as_ptr(),
                rcs,
                rrs,
                0.0,
                1.0,
                false,
                false,
                false,
                if th > 1 {
                    gemm15::Parallelism::Rayon(th)
                } else {
                    gemm15::Parallelism::None
                },
            );
        } else {
            gemm19::gemm(
                m,
                n,
                k,
                dst.as_mut_ptr(),
                1,
                n as isize,
                false,
                lhs.as_ptr(),
                lcs,
                lrs,
                rhs.as_ptr(),
                rcs,
                rrs,
                0.0,
                1.0,
                false,
                false,
                false,
                if th > 1 {
                    gemm19::Parallelism::Rayon(th)
                } else {
                    gemm19::Parallelism::None
                },
            );
        }
    }
}
fn main() {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
    let dims = [
        1usize, 2, 3, 7, 8, 15, 16, 21, 24, 31, 64, 100, 128, 255, 256, 257, 512, 1000, 1024,
    ];
    let (mut cases, mut bad) = (0, 0);
    for _ in 0..400 {
        let m = dims[rng.gen_range(0..dims.len())];
        let k = dims[rng.gen_range(0..dims.len())];
        let n = dims[rng.gen_range(0..dims.len())];
        if m * k * n > 300_000_000 {
            continue;
        }
        let a: Vec<f32> = (0..m * k)
            .map(|_| rng.gen_range(-1.0f32..1.0) * 10f32.powi(rng.gen_range(-3..2)))
            .collect();
        let b: Vec<f32> = (0..k * n).map(|_| rng.gen_range(-1.0f32..1.0)).collect();
        for &(ta, tb) in &[(false, false), (true, false), (false, true)] {
            // a stored [m,k] row-major (cs 1, rs k) or [k,m] row-major read transposed (cs m, rs 1)
            let (lcs, lrs) = if ta { (m as isize, 1) } else { (1, k as isize) };
            let (rcs, rrs) = if tb { (k as isize, 1) } else { (1, n as isize) };
            for th in [1, 2] {
                let mut c15 = vec![0f32; m * n];
                let mut c19 = vec![1f32; m * n];
                call(15, m, n, k, &mut c15, &a, lcs, lrs, &b, rcs, rrs, th);
                call(19, m, n, k, &mut c19, &a, lcs, lrs, &b, rcs, rrs, th);
                cases += 1;
                if c15
                    .iter()
                    .zip(&c19)
                    .any(|(x, y)| x.to_bits() != y.to_bits())
                {
                    bad += 1;
                    let nd = c15
                        .iter()
                        .zip(&c19)
                        .filter(|(x, y)| x.to_bits() != y.to_bits())
                        .count();
                    if bad <= 40 {
                        println!(
                            "DIFF m={m} k={k} n={n} ta={ta} tb={tb} th={th}: {nd}/{} differ",
                            m * n
                        );
                    }
                }
            }
        }
    }
    println!("{cases} cases, {bad} with any differing bit");
}
