//! `cargo bench --bench agent`: prints the agent figures (see docs/performance.md).
fn main() {
    let quick = std::env::args().any(|a| a == "--quick");
    let mut opts = curriculum::agent::bench::BenchOptions::default();
    if quick {
        opts.updates = 20;
        opts.act_iters = 200;
        opts.tree_rounds = 2000;
    }
    for line in curriculum::agent::bench::bench_agent(opts) {
        println!("{line}");
    }
}
