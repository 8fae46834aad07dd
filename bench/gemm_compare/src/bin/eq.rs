//! Bit-equality of gemm 0.19 against 0.15.5 on random full-precision data, odd shapes,
//! transposed operands (stride swaps, as src/nn/gemm.rs's `.t()`), 1 and 2 threads.
//! Prints the first 40 differing cases and a count.
use gemm_compare::{differing, matmul, Operand, Release};
use rand::{Rng, SeedableRng};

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
            let (lhs, rhs) = (Operand::new(&a, m, k, ta), Operand::new(&b, k, n, tb));
            for th in [1, 2] {
                let mut c15 = vec![0f32; m * n];
                let mut c19 = vec![1f32; m * n];
                matmul(Release::V015, (m, k, n), &mut c15, &lhs, &rhs, th);
                matmul(Release::V019, (m, k, n), &mut c19, &lhs, &rhs, th);
                cases += 1;
                let nd = differing(&c15, &c19);
                if nd > 0 {
                    bad += 1;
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
