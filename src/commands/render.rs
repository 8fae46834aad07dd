//! `curriculum render`: greedy episodes of a checkpoint as a GIF, APNG, PNG contact
//! sheet or MP4, or a hand model alone from three views (`--model`), offscreen.
use super::record::{record_episodes, render_error};
use crate::cli::RenderArgs;
use crate::console::Console;
use crate::error::bad_input;
use crate::mujoco::{Data, Model};
use std::path::Path;
use std::sync::Arc;

pub fn render(a: &RenderArgs, out: &Console) -> anyhow::Result<i32> {
    use crate::render::{parse_size, CameraPreset, RecordOptions};
    let size = parse_size(&a.size).map_err(render_error)?;
    let camera: CameraPreset = a.camera.parse().map_err(render_error)?;
    if !(a.fps > 0.0 && a.fps <= 100.0) {
        return Err(bad_input(format!("--fps {}: must be in (0, 100]", a.fps)));
    }
    if a.every == 0 {
        return Err(bad_input("--every 0: render every K-th step, K >= 1"));
    }
    if a.episodes == 0 || a.episodes > 100 {
        return Err(bad_input(format!(
            "--episodes {}: render 1 to 100 episodes",
            a.episodes
        )));
    }
    let format = crate::render::encode::Format::from_path(&a.out).map_err(render_error)?;
    if let Some(target) = &a.model {
        if format != crate::render::encode::Format::Png {
            return Err(bad_input(format!(
                "--out {}: --model renders three still views into one .png",
                a.out.display()
            )));
        }
        return render_model(target, size, &a.out, out);
    }
    let ckpt = a
        .checkpoint
        .as_ref()
        .expect("clap requires CHECKPOINT or --model");
    let flags = super::args::TaskFlags::parse(&a.task)?;
    let p = crate::pipeline::eval::prepare(ckpt, None, |t| flags.apply(t), flags.mode, a.seed, 1)?;
    let opts = RecordOptions {
        size,
        fps: a.fps,
        every: a.every,
        camera,
        epsilon: flags.epsilon,
    };
    out.line(format!(
        "rendering {} {} episode(s) of {} (camera {}, every {} step(s))",
        a.episodes,
        if flags.epsilon > 0.0 {
            format!("ε={}", flags.epsilon)
        } else {
            "greedy".into()
        },
        ckpt.display(),
        camera.name(),
        a.every
    ))?;
    record_episodes(p, opts, a.episodes, |_| a.out.clone(), false, out)?;
    Ok(0)
}

/// `render --model`: the hand in its episode-start pose (the hand's own check task:
/// preshape, start height, object placed and settled), or an MJCF file at qpos0.
fn render_model(
    target: &Path,
    size: (u32, u32),
    file: &Path,
    out: &Console,
) -> anyhow::Result<i32> {
    let t0 = std::time::Instant::now();
    let img = match super::env::resolve_hand(target).map_err(bad_input)? {
        Some(hand) => {
            let c = &hand.spec.check;
            let mut envs = crate::env::build_envs(&hand, &c.fingers, &c.task, 1, 0, 0)?;
            let env = &mut envs[0];
            let mut obs = vec![0f32; crate::env::Env::layout(env).n_inputs()];
            crate::env::Env::reset(env, &mut obs)?;
            let object = env.object_pos();
            crate::render::three_views(env.data_mut(), object, size, hand.name())
        }
        None => {
            let m = Model::from_xml_path(target).map_err(bad_input)?;
            let mut d = Data::new(Arc::new(m))?;
            d.forward()?;
            let object = crate::render::object_or_origin(&d);
            let name = target.display().to_string();
            crate::render::three_views(&mut d, object, size, &name)
        }
    }
    .map_err(render_error)?;
    crate::render::encode::save_png(file, &img).map_err(render_error)?;
    out.line(format!(
        "wrote {} ({}x{}, front/side/top, {:.2} s)",
        file.display(),
        img.width,
        img.height,
        t0.elapsed().as_secs_f64()
    ))?;
    Ok(0)
}
