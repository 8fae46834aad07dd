//! Rendering greedy episodes to files, for `render` and `eval --record`.
use crate::console::Console;
use crate::error::bad_input;
use std::path::Path;

/// Map rendering errors to exit codes: what the user can fix (no GL library, an
/// unwritable or unknown --out, a bad --size, no ffmpeg) is exit 2.
pub fn render_error(e: crate::render::RenderError) -> anyhow::Error {
    use crate::mujoco::RenderError as Gl;
    use crate::render::RenderError as R;
    match e {
        R::Gl(Gl::NoGl(_) | Gl::BadSize { .. })
        | R::Output { .. }
        | R::NoFfmpeg
        | R::BadSize(_)
        | R::BadCamera(_)
        | R::TooMuchWork(_) => bad_input(e),
        e => anyhow::Error::new(e),
    }
}

/// Render `n` greedy episodes of a prepared checkpoint: into one file (`out(0)`) or, with
/// `one_file_each`, into `out(1)`, `out(2)`, ...
pub fn record_episodes(
    p: crate::pipeline::eval::Prepared,
    opts: crate::render::RecordOptions,
    n: u64,
    path: impl Fn(u64) -> std::path::PathBuf,
    one_file_each: bool,
    out: &Console,
) -> anyhow::Result<()> {
    use crate::render::{encode::Sink, Recorder};
    let crate::pipeline::eval::Prepared {
        mut agent,
        mut envs,
        ..
    } = p;
    let env = &mut envs[0];
    let mut rec = Recorder::new(env.data().model(), opts).map_err(render_error)?;
    let t0 = std::time::Instant::now();
    let open = |path: &Path| Sink::open(path, opts.size.0, opts.size.1, opts.fps);
    let mut sink = if one_file_each {
        None
    } else {
        Some(open(&path(0)).map_err(render_error)?)
    };
    for ep in 1..=n {
        let r = if one_file_each {
            let path = path(ep);
            let mut s = open(&path).map_err(render_error)?;
            let r = rec
                .episode(&mut agent, env, &mut s, ep, n)
                .map_err(render_error)?;
            s.finish().map_err(render_error)?;
            out.line(format!("wrote {}", path.display()))?;
            r
        } else {
            rec.episode(&mut agent, env, sink.as_mut().expect("open"), ep, n)
                .map_err(render_error)?
        };
        out.line(format!(
            "  episode {ep}/{n}: {} after {} steps, reward {:.2}, {} frames",
            if r.success { "SUCCESS" } else { "no success" },
            r.steps,
            r.reward,
            r.frames
        ))?;
    }
    if let Some(s) = sink {
        s.finish().map_err(render_error)?;
        out.line(format!("wrote {}", path(0).display()))?;
    }
    out.line(format!(
        "rendered {} frames at {}x{} in {:.2} s: {:.1} frames/s rendering ({:.1} frames/s overall)",
        rec.rendered,
        opts.size.0,
        opts.size.1,
        rec.render_seconds,
        rec.rendered as f64 / rec.render_seconds.max(1e-9),
        rec.rendered as f64 / t0.elapsed().as_secs_f64().max(1e-9)
    ))?;
    Ok(())
}
