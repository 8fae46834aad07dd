//! `curriculum bench agent`: update, acting and sum-tree throughput (never asserted).
use super::{Agent, AgentConfig};
use crate::layout::Layout;
use crate::replay::{SumTree, Transition};
use dfdx::prelude::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::time::Instant;

/// How long each part runs.
#[derive(Debug, Clone, Copy)]
pub struct BenchOptions {
    /// Timed DDQN updates (after 5 warm-up updates).
    pub updates: usize,
    /// Timed acting calls per batch size.
    pub act_iters: usize,
    /// Sum-tree sample+update rounds of 64.
    pub tree_rounds: usize,
}

impl Default for BenchOptions {
    fn default() -> Self {
        BenchOptions {
            updates: 200,
            act_iters: 2000,
            tree_rounds: 20_000,
        }
    }
}

/// The E8 shape: 15 inputs, 7 actuators x 3 ops = 21 outputs.
pub fn e8_layout() -> Layout {
    let inputs = (0..15).map(|i| format!("in:{i}")).collect();
    let acts: Vec<String> = (0..7).map(|i| format!("A_{i}")).collect();
    Layout::new(inputs, &acts, 3).expect("bench layout")
}

/// Matmul throughput of dfdx's CPU kernel (gemm crate, on rayon's global pool) for
/// `[m, k] x [k, n]`, in GFLOP/s.
pub fn matmul_gflops(m: usize, k: usize, n: usize, iters: usize) -> f64 {
    let dev = Cpu::default();
    let a: Tensor<(usize, usize), f32, Cpu> = dev.sample_uniform_like(&(m, k));
    let b: Tensor<(usize, usize), f32, Cpu> = dev.sample_uniform_like(&(k, n));
    let _ = a.clone().matmul(b.clone());
    let t = Instant::now();
    for _ in 0..iters {
        let c = a.clone().matmul(b.clone());
        std::hint::black_box(&c);
    }
    2.0 * (m * k * n * iters) as f64 / t.elapsed().as_secs_f64() / 1e9
}

/// Throughput of the network's own matmul (`nn::kernel`, the fixed-order kernel) for
/// `[m, k] x [k, n]` with the operands as the network passes them: `"fwd"` H·W,
/// `"dw"` Hᵀ·dZ (H is `[k, m]`), `"dh"` dZ·Wᵀ (W is `[n, k]`); GFLOP/s.
pub fn kernel_gflops(m: usize, k: usize, n: usize, form: &str, iters: usize) -> f64 {
    use crate::nn::kernel::{matmul_into, View};
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    let a: Vec<f32> = (0..m * k).map(|_| rng.gen_range(-1.0..1.0)).collect();
    let b: Vec<f32> = (0..k * n).map(|_| rng.gen_range(-1.0..1.0)).collect();
    let mut out = vec![0f32; m * n];
    let (va, vb) = match form {
        "fwd" => (View::new(&a, m, k), View::new(&b, k, n)),
        "dw" => (View::new(&a, k, m).t(), View::new(&b, k, n)),
        _ => (View::new(&a, m, k), View::new(&b, n, k).t()),
    };
    matmul_into(va, vb, &mut out);
    let t = Instant::now();
    for _ in 0..iters {
        matmul_into(va, vb, &mut out);
        std::hint::black_box(&out);
    }
    2.0 * (m * k * n * iters) as f64 / t.elapsed().as_secs_f64() / 1e9
}

/// `(m, k, n)` of a `[m, k] x [k, n]` product.
type Shape = (usize, usize, usize);

/// Elements of `[m, k] x [k, n]` products, in the network's three orientations
/// (forward, dW, dH), where the fixed kernel's bits differ from the reference's
/// (gemm 0.15): `(differing, total)`.
pub fn bits_vs_reference(shapes: &[Shape]) -> (usize, usize) {
    use crate::nn::kernel::{matmul, reference_matmul, View};
    let mut rng = ChaCha8Rng::seed_from_u64(8);
    let (mut differ, mut total) = (0, 0);
    for &(m, k, n) in shapes {
        let a: Vec<f32> = (0..m * k).map(|_| rng.gen_range(-1.0..1.0)).collect();
        let b: Vec<f32> = (0..k * n).map(|_| rng.gen_range(-1.0..1.0)).collect();
        for (va, vb) in [
            (View::new(&a, m, k), View::new(&b, k, n)),
            (View::new(&a, k, m).t(), View::new(&b, k, n)),
            (View::new(&a, m, k), View::new(&b, n, k).t()),
        ] {
            let (x, y) = (matmul(va, vb), reference_matmul(va, vb));
            differ += x
                .iter()
                .zip(&y)
                .filter(|(p, q)| p.to_bits() != q.to_bits())
                .count();
            total += x.len();
        }
    }
    (differ, total)
}

/// Run the agent benchmark; returns printable lines.
pub fn bench_agent(opts: BenchOptions) -> Vec<String> {
    let mut lines = Vec::new();
    let threads = rayon_threads();
    lines.push(format!(
        "agent bench: net 15-1024-1024-21, batch 64, prioritized replay cap 300000; matmul threads (rayon) = {threads}"
    ));
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    let (mut agent, layout) = e8_agent(&mut rng);
    // Interleaved blocks, fixed kernel then the reference (gemm 0.15), so both see the
    // same machine load; the median block of each.
    let rounds = 8;
    lines.extend(update_lines(&mut agent, opts.updates, rounds));
    lines.push(kernel_line());
    lines.push(bits_line());
    lines.extend(act_lines(&mut agent, &layout, &opts, rounds, &mut rng));
    lines.extend(e1_act_lines(&opts, &mut rng));
    lines.push(tree_line(&opts, &mut rng));
    lines
}

/// The E8 agent (15-1024-1024-21) with 20,000 random transitions and 5 updates done.
fn e8_agent(rng: &mut ChaCha8Rng) -> (Agent, Layout) {
    let layout = e8_layout();
    let mut cfg = AgentConfig {
        hidden: vec![1024, 1024],
        ..Default::default()
    };
    cfg.learning_starts = 0;
    let mut agent = Agent::new(cfg, layout.clone(), 1).expect("bench agent");
    let n_in = layout.n_inputs();
    let mut o = vec![0f32; n_in];
    let mut o2 = vec![0f32; n_in];
    for _ in 0..20_000 {
        o.iter_mut().for_each(|x| *x = rng.gen_range(-1.0..1.0));
        o2.iter_mut().for_each(|x| *x = rng.gen_range(-1.0..1.0));
        let a = [rng.gen_range(0..layout.n_outputs())];
        agent.replay.push(&Transition {
            obs: &o,
            actions: &a,
            reward: rng.gen_range(-0.11..0.1),
            next_obs: &o2,
            terminated: rng.gen_bool(0.01),
        });
    }
    for _ in 0..5 {
        agent.learn(0.5);
    }
    (agent, layout)
}

/// The DDQN update's throughput with both kernels, and the dfdx matmul's for scale.
fn update_lines(agent: &mut Agent, updates: usize, rounds: usize) -> Vec<String> {
    let mut lines = Vec::new();
    let block = updates.div_ceil(rounds).max(1);
    let [ups, ups_ref] = interleaved(rounds, || {
        let t = Instant::now();
        for _ in 0..block {
            agent.learn(0.5);
        }
        block as f64 / t.elapsed().as_secs_f64()
    });
    // FLOPs per update: forward on s (traced) + backward (~2x forward) + two forwards on s'.
    let fwd: f64 = agent
        .online()
        .sizes()
        .windows(2)
        .map(|w| 2.0 * 64.0 * (w[0] * w[1]) as f64)
        .sum();
    let gflops = 5.0 * fwd * ups / 1e9;
    lines.push(format!(
        "ddqn update (online fwd+bwd, online+target fwd on s', priorities, Adam): {ups:.1} updates/s ({:.2} ms each, ~{gflops:.1} GFLOP/s)",
        1e3 / ups
    ));
    lines.push(format!(
        "  the same with the reference kernel (gemm 0.15, as dfdx), interleaved: {ups_ref:.1} updates/s; fixed/reference {:.2}x (medians of {rounds} blocks of {block})",
        ups / ups_ref
    ));
    let peak_64 = matmul_gflops(64, 1024, 1024, 200);
    let peak_128 = matmul_gflops(128, 1024, 1024, 100);
    let peak_big = matmul_gflops(1024, 1024, 1024, 10);
    lines.push(format!(
        "dfdx matmul: [64,1024]x[1024,1024] {peak_64:.1} GFLOP/s, [128,1024]x[1024,1024] {peak_128:.1}, [1024,1024]x[1024,1024] {peak_big:.1} GFLOP/s; the update runs at {:.0}% of the 1024^3 rate",
        100.0 * gflops / peak_big
    ));
    lines
}

/// The network's own matmul at the shapes it takes, against the reference kernel.
fn kernel_line() -> String {
    let shapes = [
        (1, 1024, 1024, "fwd"),
        (8, 1024, 1024, "fwd"),
        (128, 1024, 1024, "fwd"),
        (128, 1024, 21, "fwd"),
        (1024, 64, 1024, "dw"),
        (64, 1024, 1024, "dh"),
    ];
    let figs: Vec<String> = shapes
        .iter()
        .map(|&(m, k, n, form)| {
            let iters = (4e8 / (2 * m * k * n) as f64).clamp(10.0, 1000.0) as usize;
            let [ours, theirs] = interleaved(5, || kernel_gflops(m, k, n, form, iters));
            format!("{form} [{m},{k}]x[{k},{n}] {ours:.1} (ref {theirs:.1})")
        })
        .collect();
    format!(
        "network matmul (nn::kernel, {} kernel; ref = gemm 0.15, interleaved), GFLOP/s: {}",
        crate::nn::kernel::fixed::Kernel::detect().name(),
        figs.join(", ")
    )
}

/// How many elements of the shipped nets' products differ in their bits from the
/// reference kernel's.
fn bits_line() -> String {
    // The products of the 256-256 nets (E8-E15: 15 or 21 inputs, 21 or 30 outputs,
    // batch 64 or 128, s and s' in one pass, acting for 2 envs), of the 1024-1024 net,
    // and of single rows.
    let groups: [(&str, &[Shape]); 3] = [
        (
            "256-256 nets, 2 to 256 rows",
            &[
                (2, 15, 256),
                (2, 256, 256),
                (2, 256, 21),
                (256, 21, 256),
                (256, 256, 256),
                (256, 256, 30),
                (128, 256, 256),
                (256, 128, 256),
                (64, 256, 21),
            ],
        ),
        (
            "1024-1024 net (k = 1024)",
            &[(64, 1024, 1024), (8, 1024, 21)],
        ),
        ("one row", &[(1, 15, 256), (1, 256, 256), (1, 256, 21)]),
    ];
    let bits: Vec<String> = groups
        .iter()
        .map(|(name, shapes)| {
            let (d, t) = bits_vs_reference(shapes);
            format!("{name}: {d} of {t} differ")
        })
        .collect();
    format!(
        "fixed kernel vs reference, elements whose bits differ: {}",
        bits.join("; ")
    )
}

/// Acting for 1, 8 and 32 states on the E8 net, with both kernels.
fn act_lines(
    agent: &mut Agent,
    layout: &Layout,
    opts: &BenchOptions,
    rounds: usize,
    rng: &mut ChaCha8Rng,
) -> Vec<String> {
    let mut lines = Vec::new();
    let n_in = layout.n_inputs();
    for k in [1usize, 8, 32] {
        let obs: Vec<f32> = (0..k * n_in).map(|_| rng.gen_range(-1.0..1.0)).collect();
        let eps = vec![vec![0.1; layout.n_actuators()]; k];
        agent.act(&obs, Some(&eps));
        let iters = opts.act_iters.div_ceil(rounds).max(1);
        let [us, us_ref] = interleaved(rounds, || {
            let t = Instant::now();
            for _ in 0..iters {
                std::hint::black_box(agent.act(&obs, Some(&eps)));
            }
            t.elapsed().as_secs_f64() * 1e6 / iters as f64
        });
        lines.push(format!(
            "act (batched forward + eps-greedy) for {k:>2} states: {us:.1} us (reference kernel {us_ref:.1} us)"
        ));
    }
    lines
}

/// Acting on the E1 net (11-1024-512-9), for comparison.
fn e1_act_lines(opts: &BenchOptions, rng: &mut ChaCha8Rng) -> Vec<String> {
    let mut lines = Vec::new();
    let e1 = Layout::new(
        (0..11).map(|i| format!("in:{i}")).collect(),
        &["A_0".into(), "A_1".into(), "A_2".into()],
        3,
    )
    .expect("e1 layout");
    let mut e1cfg = AgentConfig::default();
    e1cfg.replay.capacity = 1000;
    let mut e1agent = Agent::new(e1cfg, e1, 3).expect("e1 agent");
    for k in [1usize, 8, 32] {
        let obs: Vec<f32> = (0..k * 11).map(|_| rng.gen_range(-1.0..1.0)).collect();
        let eps = vec![vec![0.1; 3]; k];
        e1agent.act(&obs, Some(&eps));
        let t = Instant::now();
        for _ in 0..opts.act_iters {
            std::hint::black_box(e1agent.act(&obs, Some(&eps)));
        }
        let us = t.elapsed().as_secs_f64() * 1e6 / opts.act_iters as f64;
        lines.push(format!(
            "act on the E1 net 11-1024-512-9 for {k:>2} states: {us:.1} us"
        ));
    }
    lines
}

/// The sum tree's stratified sampling and priority updates.
fn tree_line(opts: &BenchOptions, rng: &mut ChaCha8Rng) -> String {
    let cap = 300_000;
    let mut tree = SumTree::new(cap);
    for i in 0..cap {
        tree.set(i, rng.gen_range(0.01..2.0));
    }
    let mut idx = Vec::with_capacity(64);
    let t = Instant::now();
    for _ in 0..opts.tree_rounds {
        tree.sample_stratified(64, rng, &mut idx);
        for &i in &idx {
            tree.set(i, rng.gen_range(0.01..2.0));
        }
    }
    let ops = (opts.tree_rounds * 128) as f64 / t.elapsed().as_secs_f64();
    format!(
        "sum tree ({cap} leaves): {:.2} M ops/s (one op = one stratified sample or one priority update)",
        ops / 1e6
    )
}

/// `measure` run `rounds` times with the fixed kernel and as often with the reference
/// (gemm 0.15), alternating, so both see the same machine load: the median of each.
fn interleaved(rounds: usize, mut measure: impl FnMut() -> f64) -> [f64; 2] {
    let mut per = [Vec::new(), Vec::new()];
    for _ in 0..rounds {
        for (j, reference) in [false, true].into_iter().enumerate() {
            crate::nn::kernel::use_reference_kernel(reference);
            per[j].push(measure());
        }
    }
    crate::nn::kernel::use_reference_kernel(false);
    per.map(|mut v| {
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    })
}

fn rayon_threads() -> usize {
    std::env::var("RAYON_NUM_THREADS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or_else(|| {
            std::thread::available_parallelism()
                .map(|n| n.get())
                .unwrap_or(1)
        })
}
