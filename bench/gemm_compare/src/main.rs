//! Speed of gemm 0.15.5 (what src/nn/gemm.rs calls, with its arguments) against gemm 0.19
//! (AVX-512 kernels with `--features v4`, AVX2 ones without) on the DDQN update's shapes,
//! 2 threads, best of 3; and whether the two give the same bits on this data.
use std::time::Instant;
fn run15(m: usize, k: usize, n: usize, a: &[f32], b: &[f32], c: &mut [f32], th: usize) {
    unsafe {
        gemm15::gemm(
            m,
            n,
            k,
            c.as_mut_ptr(),
            1,
            n as isize,
            false,
            a.as_ptr(),
            1,
            k as isize,
            b.as_ptr(),
            1,
            n as isize,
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
    }
}
fn run19(m: usize, k: usize, n: usize, a: &[f32], b: &[f32], c: &mut [f32], th: usize) {
    unsafe {
        gemm19::gemm(
            m,
            n,
            k,
            c.as_mut_ptr(),
            1,
            n as isize,
            false,
            a.as_ptr(),
            1,
            k as isize,
            b.as_ptr(),
            1,
            n as isize,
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
fn main() {
    let th = 2;
    for &(m, k, n) in &[
        (64usize, 1024usize, 1024usize),
        (128, 1024, 1024),
        (1024, 64, 1024),
        (1024, 1024, 1024),
        (8, 1024, 1024),
        (128, 256, 256),
        (64, 256, 256),
        (256, 64, 256),
    ] {
        let a: Vec<f32> = (0..m * k)
            .map(|i| ((i * 7919) % 1000) as f32 / 1000.0 - 0.5)
            .collect();
        let b: Vec<f32> = (0..k * n)
            .map(|i| ((i * 104729) % 1000) as f32 / 1000.0 - 0.5)
            .collect();
        let mut c15 = vec![0f32; m * n];
        let mut c19 = vec![0f32; m * n];
        let flop = 2.0 * (m * k * n) as f64;
        let iters = ((2e9 / flop) as usize).max(20);
        let mut best = [0f64; 2];
        for _rep in 0..3 {
            for (j, f) in [
                run15 as fn(usize, usize, usize, &[f32], &[f32], &mut [f32], usize),
                run19,
            ]
            .iter()
            .enumerate()
            {
                let c = if j == 0 { &mut c15 } else { &mut c19 };
                f(m, k, n, &a, &b, c, th);
                let t = Instant::now();
                for _ in 0..iters {
                    f(m, k, n, &a, &b, c, th);
                }
                let g = flop * iters as f64 / t.elapsed().as_secs_f64() / 1e9;
                best[j] = best[j].max(g);
            }
        }
        let same = c15
            .iter()
            .zip(&c19)
            .filter(|(x, y)| x.to_bits() == y.to_bits())
            .count();
        let maxd = c15
            .iter()
            .zip(&c19)
            .map(|(x, y)| (x - y).abs())
            .fold(0f32, f32::max);
        println!("[{m},{k}]x[{k},{n}] 2 threads: gemm 0.15.5 {:.1} GFLOP/s, gemm 0.19{} {:.1} GFLOP/s ({:.2}x); bit-equal {}/{} max |diff| {:e}",
            best[0], if cfg!(feature = "v4") { " (x86-v4)" } else { " (AVX2)" }, best[1], best[1] / best[0], same, m * n, maxd);
    }
}
