//! `curriculum eval CKPT`: greedy (or ε-greedy) success rate on the checkpoint's own
//! task or an overridden one; `--record DIR` renders the first episodes as GIFs.
use super::args::TaskFlags;
use crate::cli::EvalArgs;
use crate::console::Console;
use crate::error::bad_input;
use std::path::Path;

pub fn eval(a: &EvalArgs, out: &Console) -> anyhow::Result<i32> {
    let flags = TaskFlags::parse(&a.task)?;
    if a.episodes == 0 {
        return Err(bad_input("--episodes 0: evaluate at least one episode"));
    }
    if a.episodes > 1_000_000 {
        return Err(bad_input(format!(
            "--episodes {}: at most 1000000",
            a.episodes
        )));
    }
    // A long evaluation shows its progress, and Ctrl-C ends it with what it has.
    crate::pipeline::interrupt::install_handler();
    let bar = out.bar(
        a.episodes,
        "  {prefix} [{bar:30}] {pos}/{len} episodes",
        "eval".into(),
    );
    let progress = |n: u64| bar.set_position(n);
    let watch = crate::agent::train::Watch {
        stop: Some(&crate::pipeline::interrupt::STOP),
        progress: Some(&progress),
    };
    let r = crate::pipeline::eval::evaluate(
        &a.checkpoint,
        None,
        |t| flags.apply(t),
        crate::pipeline::eval::Acting {
            mode: flags.mode,
            epsilon: flags.epsilon,
        },
        a.episodes,
        a.seed,
        a.envs,
        &watch,
    )?;
    bar.finish_and_clear();
    if a.json {
        out.line(serde_json::to_string_pretty(&r)?)?;
    } else {
        out.text(crate::pipeline::eval::render(&r))?;
    }
    if crate::pipeline::interrupt::stopping() {
        return Err(crate::error::exit(
            crate::error::code::INTERRUPTED,
            format!(
                "interrupted after {} of {} episodes; the figures above are theirs",
                r.episodes, a.episodes
            ),
        ));
    }
    if let Some(dir) = &a.record {
        record_eval(a, &flags, dir, out)?;
    }
    Ok(0)
}

/// Episodes `eval --record` renders.
pub const RECORD_EPISODES: u64 = 3;

/// `eval --record DIR`: the first greedy episodes (up to RECORD_EPISODES) of one env seeded
/// as eval's first env, as DIR/episode_N.gif. With one eval env these are exactly the first
/// evaluated episodes; with more they are that env's share of them.
fn record_eval(a: &EvalArgs, flags: &TaskFlags, dir: &Path, out: &Console) -> anyhow::Result<()> {
    std::fs::create_dir_all(dir)
        .map_err(|e| bad_input(format!("--record {}: cannot create it: {e}", dir.display())))?;
    let p = crate::pipeline::eval::prepare(
        &a.checkpoint,
        None,
        |t| flags.apply(t),
        flags.mode,
        a.seed,
        1,
    )?;
    let opts = crate::render::RecordOptions {
        size: (480, 360),
        fps: 25.0,
        every: 2,
        camera: crate::render::CameraPreset::Front,
        epsilon: flags.epsilon,
    };
    let n = a.episodes.min(RECORD_EPISODES);
    super::record::record_episodes(
        p,
        opts,
        n,
        |i| dir.join(format!("episode_{i}.gif")),
        true,
        out,
    )?;
    Ok(())
}
