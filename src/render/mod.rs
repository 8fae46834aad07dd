//! `curriculum render`: frames of greedy episodes (or of a hand model alone) with touch
//! sensors coloured by their reading and a caption, written as GIF, PNG or MP4.
//!
//! The GL context and the mjv/mjr calls are in `crate::mujoco::Renderer`; this module
//! only composes frames (cameras, colours, captions in a built-in 5x7 font) and encodes
//! them (`encode`).
pub mod encode;
pub mod font;

use crate::agent::Agent;
use crate::env::{Env, EnvError, GraspEnv};
use crate::mujoco::{Camera, Data, MjError, Model, ObjKind, Renderer, RgbImage};
use encode::Sink;
use std::path::PathBuf;
use std::str::FromStr;

/// Errors of rendering and writing frames.
#[derive(Debug, thiserror::Error)]
pub enum RenderError {
    #[error(transparent)]
    Gl(#[from] crate::mujoco::RenderError),
    #[error("--out {}: {message}", path.display())]
    Output { path: PathBuf, message: String },
    #[error("--out *.mp4 needs ffmpeg, which is not installed (apt-get install -y ffmpeg); or write .gif or .png")]
    NoFfmpeg,
    #[error("--size `{0}`: expected WxH with each side in 16..=4096, e.g. 480x360")]
    BadSize(String),
    #[error("--camera `{0}`: expected front, side or top")]
    BadCamera(String),
    /// More work than one render may ask for (see [`check_work`]).
    #[error("{0}")]
    TooMuchWork(String),
    #[error(transparent)]
    Env(#[from] EnvError),
    #[error(transparent)]
    Sim(#[from] MjError),
}

/// Parse `WxH` (e.g. `480x360`).
pub fn parse_size(s: &str) -> Result<(u32, u32), RenderError> {
    let bad = || RenderError::BadSize(s.to_string());
    let (w, h) = s.trim().split_once(['x', 'X']).ok_or_else(bad)?;
    let w: u32 = w.trim().parse().map_err(|_| bad())?;
    let h: u32 = h.trim().parse().map_err(|_| bad())?;
    let ok = |v: u32| (16..=crate::mujoco::MAX_SIDE).contains(&v);
    if !ok(w) || !ok(h) {
        return Err(bad());
    }
    Ok((w, h))
}

/// Camera presets that frame the hand and the object.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CameraPreset {
    /// Facing the palm (the hand models' palms face +x): the camera is on +x.
    Front,
    /// From the thumb and index side (+y).
    Side,
    /// From above, tilted toward the palm side so the forearm does not hide the fingers.
    Top,
}

impl FromStr for CameraPreset {
    type Err = RenderError;
    fn from_str(s: &str) -> Result<Self, RenderError> {
        match s.trim() {
            "front" => Ok(CameraPreset::Front),
            "side" => Ok(CameraPreset::Side),
            "top" => Ok(CameraPreset::Top),
            _ => Err(RenderError::BadCamera(s.to_string())),
        }
    }
}

impl CameraPreset {
    pub const ALL: [CameraPreset; 3] = [CameraPreset::Front, CameraPreset::Side, CameraPreset::Top];

    pub fn name(self) -> &'static str {
        match self {
            CameraPreset::Front => "front",
            CameraPreset::Side => "side",
            CameraPreset::Top => "top",
        }
    }

    /// The camera for an object at `object` (world, m): it looks a little above the
    /// object, where the fingers close, from about 45 cm.
    pub fn camera(self, object: [f64; 3]) -> Camera {
        self.camera_between(object, None)
    }

    /// As `camera`, but when the hand (`hand`, e.g. its palm) is high above the object
    /// the camera looks half way up, so a lift keeps both in the picture.
    pub fn camera_between(self, object: [f64; 3], hand: Option<[f64; 3]>) -> Camera {
        let mut z = object[2] + 0.06;
        if let Some(h) = hand {
            z = z.max(0.5 * (object[2] + h[2]));
        }
        let lookat = [object[0], object[1], z];
        let (azimuth, elevation, distance) = match self {
            // MuJoCo looks along (cos el cos az, cos el sin az, sin el).
            CameraPreset::Front => (180.0, -12.0, 0.45),
            CameraPreset::Side => (-90.0, -12.0, 0.45),
            CameraPreset::Top => (180.0, -60.0, 0.55),
        };
        Camera {
            lookat,
            distance,
            azimuth,
            elevation,
        }
    }
}

/// Touch reading (N) at which a sensor is drawn fully red.
pub const TOUCH_FULL: f64 = 2.0;

/// Colour of every touch sensor's site from its reading: green (0) to red (>= TOUCH_FULL).
pub fn touch_colours(data: &Data) -> Vec<(usize, [f32; 4])> {
    let sd = data.sensordata();
    data.model()
        .touch_sites()
        .into_iter()
        .map(|(_, site, adr)| {
            let t = (sd[adr] / TOUCH_FULL).clamp(0.0, 1.0) as f32;
            (site, [t, 1.0 - t, 0.0, 0.5])
        })
        .collect()
}

/// Draw `lines` on a dark band at the top of the image.
pub fn caption(img: &mut RgbImage, lines: &[String]) {
    let scale = if img.width >= 960 { 2 } else { 1 };
    let pad = 3 * scale;
    let band = lines.len() as u32 * font::CELL_H * scale + 2 * pad;
    for y in 0..band.min(img.height) {
        for x in 0..img.width {
            let p = img.pixel(x, y);
            img.put(x, y, p.map(|v| v / 4));
        }
    }
    for (i, l) in lines.iter().enumerate() {
        font::draw_text(
            img,
            pad,
            pad + i as u32 * font::CELL_H * scale,
            l,
            scale,
            [240, 240, 240],
        );
    }
}

/// Split `words` into lines at most `width` characters wide.
pub fn wrap(words: &[String], width: usize) -> Vec<String> {
    let mut lines = Vec::new();
    let mut cur = String::new();
    for w in words {
        if !cur.is_empty() && cur.len() + 1 + w.len() > width {
            lines.push(std::mem::take(&mut cur));
        }
        if !cur.is_empty() {
            cur.push(' ');
        }
        cur.push_str(w);
    }
    if !cur.is_empty() {
        lines.push(cur);
    }
    lines
}

/// How episodes are recorded.
#[derive(Debug, Clone, Copy)]
pub struct RecordOptions {
    pub size: (u32, u32),
    pub fps: f64,
    /// Render every K-th agent step (and always the first and the last).
    pub every: usize,
    pub camera: CameraPreset,
    /// ε on every actuator (0 = greedy), as `eval --epsilon`.
    pub epsilon: f64,
}

/// What one recorded episode did.
#[derive(Debug, Clone, PartialEq)]
pub struct EpisodeRecord {
    pub steps: usize,
    pub reward: f64,
    pub success: bool,
    pub frames: usize,
}

/// Most agent steps one render may simulate, over all its episodes (`--episodes` x the
/// episode's steps, from `--steps` or the checkpoint's task). 100 episodes of the
/// study's 500-step tasks fit twice over.
pub const MAX_STEPS: u64 = 100_000;

/// Most frames one render may draw at 640x480 over all its episodes (about 13 minutes
/// of video at 25 fps); larger frames count for their share of pixels, so at 4096x4096
/// about 360 frames fit. Each frame is drawn in software GL and encoded, and a GIF grows
/// by tens of KB per frame.
pub const MAX_FRAMES: u64 = 20_000;

/// Frames one episode of `steps` agent steps gives when every `every`-th step is drawn:
/// the first (before any step), every `every`-th step, and the last.
pub fn frames_per_episode(steps: usize, every: usize) -> u64 {
    let (steps, every) = (steps as u64, every.max(1) as u64);
    1 + steps / every + (!steps.is_multiple_of(every)) as u64
}

/// Refuse a render that would simulate more than [`MAX_STEPS`] agent steps or draw more
/// than [`MAX_FRAMES`] frames' worth of 640x480 pixels: `episodes` episodes of `steps`
/// steps each, every `opts.every`-th drawn at `opts.size`.
pub fn check_work(episodes: u64, steps: usize, opts: &RecordOptions) -> Result<(), RenderError> {
    let total_steps = episodes.saturating_mul(steps as u64);
    if total_steps > MAX_STEPS {
        return Err(RenderError::TooMuchWork(format!(
            "{episodes} episode(s) of {steps} steps is {total_steps} agent steps to render: at most {MAX_STEPS} (lower --steps or --episodes)"
        )));
    }
    let frames = episodes.saturating_mul(frames_per_episode(steps, opts.every));
    let pixels = opts.size.0 as u64 * opts.size.1 as u64;
    let budget = MAX_FRAMES * 640 * 480;
    if frames.saturating_mul(pixels) > budget {
        return Err(RenderError::TooMuchWork(format!(
            "{frames} frames at {}x{} ({episodes} episode(s) of {steps} steps, every {} drawn): at most {} frames at this size ({MAX_FRAMES} at 640x480); raise --every, or lower --steps, --episodes or --size",
            opts.size.0,
            opts.size.1,
            opts.every,
            budget / pixels.max(1)
        )));
    }
    Ok(())
}

/// Renders greedy episodes of an agent into a sink.
pub struct Recorder {
    renderer: Renderer,
    opts: RecordOptions,
    /// Frames rendered and the seconds spent in `Renderer::render` (for the speed figure).
    pub rendered: usize,
    pub render_seconds: f64,
}

impl Recorder {
    pub fn new(model: &Model, opts: RecordOptions) -> Result<Recorder, RenderError> {
        Ok(Recorder {
            renderer: Renderer::new(model, opts.size.0, opts.size.1)?,
            opts,
            rendered: 0,
            render_seconds: 0.0,
        })
    }

    fn frame(&mut self, env: &mut GraspEnv, lines: &[String]) -> Result<RgbImage, RenderError> {
        let cam = self
            .opts
            .camera
            .camera_between(env.object_pos(), hand_position(env.data()));
        let colours = touch_colours(env.data());
        let t0 = std::time::Instant::now();
        let mut img = self.renderer.render(env.data_mut(), &cam, &colours)?;
        self.render_seconds += t0.elapsed().as_secs_f64();
        self.rendered += 1;
        caption(&mut img, lines);
        Ok(img)
    }

    /// One greedy episode of `agent` on `env` (already seeded), frames into `sink`.
    /// `episode`/`of` label the caption; `of` episodes of this task must fit
    /// [`check_work`], or nothing is rendered.
    pub fn episode(
        &mut self,
        agent: &mut Agent,
        env: &mut GraspEnv,
        sink: &mut Sink,
        episode: u64,
        of: u64,
    ) -> Result<EpisodeRecord, RenderError> {
        let steps = env.task().steps;
        check_work(of, steps, &self.opts)?;
        let layout = agent.layout().clone();
        let mut obs = vec![0f32; layout.n_inputs()];
        env.reset(&mut obs)?;
        let object = env.object_label();
        let chars = (self.opts.size.0
            / (font::CELL_W * if self.opts.size.0 >= 960 { 2 } else { 1 }))
        .saturating_sub(1)
        .max(10) as usize;
        let head = |t: usize, reward: f64, success: bool| {
            format!(
                "ep {episode}/{of} step {t}/{steps} reward {reward:.2} success {} {object}",
                if success { "YES" } else { "no" }
            )
        };
        let mut rec = EpisodeRecord {
            steps: 0,
            reward: 0.0,
            success: false,
            frames: 0,
        };
        let first = self.frame(env, &wrap(&[head(0, 0.0, false)], chars))?;
        let mut last = first;
        let mut pending = true; // `last` has not been pushed yet
        let eps =
            (self.opts.epsilon > 0.0).then(|| vec![vec![self.opts.epsilon; layout.n_actuators()]]);
        loop {
            let acted = agent.act(&obs, eps.as_deref());
            let actions = &acted.actions[0];
            let out = env.step(actions, &mut obs)?;
            rec.steps += 1;
            rec.reward += out.reward as f64;
            rec.success |= out.success;
            let done = out.done() || out.unstable;
            if rec.steps.is_multiple_of(self.opts.every.max(1)) || done {
                if pending {
                    sink.push(&last, false)?;
                    rec.frames += 1;
                }
                let mut words = vec![head(rec.steps, rec.reward, rec.success)];
                let acts: Vec<String> = actions
                    .iter()
                    .map(|&a| {
                        let n = &layout.outputs[a];
                        n.strip_prefix("A_").unwrap_or(n).replace(':', " ")
                    })
                    .collect();
                let mut lines = wrap(&words, chars);
                words = acts;
                lines.extend(wrap(&words, chars));
                if out.unstable {
                    lines.push("simulation unstable: episode cut".into());
                }
                last = self.frame(env, &lines)?;
                pending = true;
            }
            if done {
                break;
            }
        }
        if pending {
            sink.push(&last, true)?;
            rec.frames += 1;
        }
        Ok(rec)
    }
}

/// The hand `model` (in `data`'s current pose) from the front, the side and the top,
/// side by side, each `size` large and labelled.
pub fn three_views(
    data: &mut Data,
    lookat_object: [f64; 3],
    size: (u32, u32),
    title: &str,
) -> Result<RgbImage, RenderError> {
    let mut r = Renderer::new(data.model(), size.0, size.1)?;
    let colours = touch_colours(data);
    let mut views = Vec::new();
    for p in CameraPreset::ALL {
        let mut img = r.render(data, &p.camera(lookat_object), &colours)?;
        caption(&mut img, &[format!("{title}: {}", p.name())]);
        views.push(img);
    }
    Ok(encode::side_by_side(&views, 4, [255, 255, 255]))
}

/// The hand's position: its `palm` body (MPL) or its `arm` body (the gripper).
pub fn hand_position(data: &Data) -> Option<[f64; 3]> {
    let m = data.model();
    ["palm", "arm"]
        .iter()
        .find_map(|n| m.id(ObjKind::Body, n).ok())
        .map(|b| data.xpos(b))
}

/// Where a model without a hand description should be looked at: its `object` body if
/// it has one, else the world origin.
pub fn object_or_origin(data: &Data) -> [f64; 3] {
    match data.model().id(ObjKind::Body, "object") {
        Ok(b) => data.xpos(b),
        Err(_) => [0.0, 0.0, 0.0],
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sizes_parse_and_are_bounded() {
        assert_eq!(parse_size("480x360").unwrap(), (480, 360));
        assert_eq!(parse_size(" 640X480 ").unwrap(), (640, 480));
        for bad in ["480", "x360", "0x10", "10x10", "480x-1", "99999x100", "axb"] {
            assert!(parse_size(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn wrap_keeps_words_whole() {
        let w: Vec<String> = ["aaa", "bb", "cccc", "d"]
            .iter()
            .map(|s| s.to_string())
            .collect();
        assert_eq!(wrap(&w, 6), vec!["aaa bb", "cccc d"]);
        assert_eq!(wrap(&w, 2), vec!["aaa", "bb", "cccc", "d"]);
    }

    #[test]
    fn render_work_is_bounded_in_steps_frames_and_pixels() {
        let opts = |every: usize, size: (u32, u32)| RecordOptions {
            size,
            fps: 25.0,
            every,
            camera: CameraPreset::Front,
            epsilon: 0.0,
        };
        // 10 steps, every 2nd drawn: the first frame and steps 2, 4, 6, 8, 10.
        assert_eq!(frames_per_episode(10, 2), 6);
        // 11 steps: also the last (step 11).
        assert_eq!(frames_per_episode(11, 2), 7);
        assert_eq!(frames_per_episode(0, 1), 1);
        // The study's largest render: 100 episodes of 500 steps, every 2nd, 480x360.
        assert!(check_work(100, 500, &opts(2, (480, 360))).is_ok());
        // A day-long render is refused, in steps and in frames.
        assert!(matches!(
            check_work(1, 100_000_000, &opts(1000, (480, 360))),
            Err(RenderError::TooMuchWork(m)) if m.contains("--steps")
        ));
        assert!(check_work(1, MAX_STEPS as usize, &opts(1000, (480, 360))).is_ok());
        assert!(check_work(1, MAX_STEPS as usize + 1, &opts(1000, (480, 360))).is_err());
        // 20,000 frames at 640x480 fit; one more does not.
        assert!(check_work(1, 19_999, &opts(1, (640, 480))).is_ok());
        assert!(check_work(1, 20_000, &opts(1, (640, 480))).is_err());
        // Large frames count for their pixels.
        assert!(check_work(1, 500, &opts(1, (4096, 4096))).is_err());
        assert!(check_work(1, 300, &opts(1, (4096, 4096))).is_ok());
    }

    #[test]
    fn camera_presets_parse() {
        assert_eq!("top".parse::<CameraPreset>().unwrap(), CameraPreset::Top);
        assert!("below".parse::<CameraPreset>().is_err());
    }
}
