//! `curriculum bench env | agent | e2e | all`: speed figures for docs/performance.md.
use super::args::parse_choice;
use crate::cli::BenchArgs;
use crate::console::Console;
use crate::error::bad_input;

pub fn bench(a: &BenchArgs, out: &Console) -> anyhow::Result<i32> {
    use crate::bench::Target;
    let what = a.what;
    if let Some(s) = a.seconds {
        if !(s > 0.0 && s <= 3600.0) {
            return Err(bad_input(format!("--seconds {s}: must be in (0, 3600]")));
        }
    }
    if !(1..=64).contains(&a.envs) {
        return Err(bad_input(format!("--envs {}: must be in 1..=64", a.envs)));
    }
    let mode: crate::agent::config::ActionMode =
        parse_choice("--mode", "mode", &a.mode, "single, simultaneous")?;
    let hiddens = hidden_sizes(&a.hidden)?;
    out.line(format!(
        "curriculum bench {}: {} cores available, MuJoCo {}",
        what.name(),
        std::thread::available_parallelism()
            .map(|n| n.get())
            .unwrap_or(1),
        crate::mujoco::version_string()
    ))?;
    if what.covers(Target::Env) {
        for f in crate::bench::bench_env(a.seconds.unwrap_or(2.0), a.threads)? {
            out.line(f.to_string())?;
        }
    }
    if what.covers(Target::Agent) {
        let mut opts = crate::agent::bench::BenchOptions::default();
        if a.quick {
            opts.updates = 20;
            opts.act_iters = 200;
            opts.tree_rounds = 2000;
        }
        for line in crate::agent::bench::bench_agent(opts) {
            out.line(line)?;
        }
    }
    if what.covers(Target::E2e) {
        // `--seconds` is exactly the time per network.
        let secs = a.seconds.unwrap_or(if a.quick { 5.0 } else { 20.0 });
        for f in crate::bench::bench_e2e(secs, &hiddens, a.envs, mode)? {
            out.line(f.to_string())?;
        }
    }
    if what.covers(Target::Stage) {
        let dir = std::env::temp_dir().join(format!("curriculum-bench-{}", std::process::id()));
        let stages = if a.quick { 50 } else { 500 };
        for f in crate::bench::bench_stage(stages, &dir)? {
            out.line(f.to_string())?;
        }
    }
    Ok(0)
}

/// `--hidden 256,256` (repeatable); default: the 1024-1024 and 256-256 nets.
fn hidden_sizes(hidden: &[String]) -> anyhow::Result<Vec<Vec<usize>>> {
    if hidden.is_empty() {
        return Ok(vec![vec![1024, 1024], vec![256, 256]]);
    }
    hidden
        .iter()
        .map(|h| {
            h.split(',')
                .map(|x| {
                    x.trim()
                        .parse::<usize>()
                        .ok()
                        .filter(|&v| (1..=crate::agent::config::MAX_HIDDEN).contains(&v))
                })
                .collect::<Option<Vec<usize>>>()
                .filter(|v| !v.is_empty())
                .ok_or_else(|| {
                    bad_input(format!(
                        "--hidden {h}: sizes separated by commas, each 1..={}",
                        crate::agent::config::MAX_HIDDEN
                    ))
                })
        })
        .collect()
}
