//! Speed of gemm 0.15.5 (what src/nn/gemm.rs calls, with its arguments) against gemm 0.19
//! (AVX-512 kernels with `--features v4`, AVX2 ones without) on the DDQN update's shapes,
//! 2 threads, best of 3; and whether the two give the same bits on this data.
use gemm_compare::{differing, matmul, Operand, Release};
use std::time::Instant;

fn main() {
    let th = 2;
    let label = if cfg!(feature = "v4") {
        "x86-v4"
    } else {
        "AVX2"
    };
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
        let (lhs, rhs) = (Operand::new(&a, m, k, false), Operand::new(&b, k, n, false));
        let mut out = [vec![0f32; m * n], vec![0f32; m * n]];
        let flop = 2.0 * (m * k * n) as f64;
        let iters = ((2e9 / flop) as usize).max(20);
        let mut best = [0f64; 2];
        for _rep in 0..3 {
            for (j, r) in [Release::V015, Release::V019].into_iter().enumerate() {
                matmul(r, (m, k, n), &mut out[j], &lhs, &rhs, th);
                let t = Instant::now();
                for _ in 0..iters {
                    matmul(r, (m, k, n), &mut out[j], &lhs, &rhs, th);
                }
                best[j] = best[j].max(flop * iters as f64 / t.elapsed().as_secs_f64() / 1e9);
            }
        }
        println!(
            "[{m},{k}]x[{k},{n}] {th} threads: gemm 0.15.5 {:.1} GFLOP/s, gemm 0.19 ({label}) {:.1} GFLOP/s ({:.2}x); {} of {} entries differ in a bit",
            best[0],
            best[1],
            best[1] / best[0],
            differing(&out[0], &out[1]),
            m * n
        );
    }
}
