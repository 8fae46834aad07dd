//! `curriculum eval CKPT`: greedy (or ε-greedy) success rate on the checkpoint's own
//! task or an overridden one; `--record DIR` renders the first episodes as GIFs.
use super::parse_choice;
use crate::cli::EvalArgs;
use crate::console::Console;
use crate::error::bad_input;
use std::path::Path;

/// The task flags `eval` and `render` share, parsed.
#[derive(Debug, Clone, Default)]
pub struct TaskFlags {
    pub object: Option<crate::env::task::ObjectChoice>,
    pub start: Option<crate::env::task::ValueOrRange>,
    pub reward: Option<crate::env::task::RewardKind>,
    pub mode: Option<crate::agent::config::ActionMode>,
    pub goal_height: Option<f64>,
    pub steps: Option<usize>,
    pub placement_radius: Option<f64>,
    pub shaking: Option<f64>,
    /// ε on every actuator when acting (0 = greedy).
    pub epsilon: f64,
}

impl TaskFlags {
    /// Parse and check `eval`'s and `render`'s task and acting flags.
    pub fn parse(a: &crate::cli::TaskArgs) -> anyhow::Result<TaskFlags> {
        if !(0.0..=1.0).contains(&a.epsilon) {
            return Err(bad_input(format!(
                "--epsilon {}: must be in [0, 1]",
                a.epsilon
            )));
        }
        use crate::env::task::{ObjectChoice, ObjectSpec, Shape, ValueOrRange};
        let object = match &a.object {
            None => None,
            Some(s) => {
                let mut v = Vec::new();
                for part in s.split(',') {
                    let (name, size) = match part.split_once(':') {
                        None => (part, None),
                        Some((name, size)) => (name, Some(size)),
                    };
                    let shape: Shape = parse_choice(
                        "--object",
                        "shape",
                        name,
                        "sphere, cube, ellipsoid, cuboid, cylinder",
                    )?;
                    match size {
                        None => v.push(ObjectSpec::Shape(shape)),
                        Some(size) => {
                            let size = size
                                .split('x')
                                .map(|p| p.trim().parse::<f64>())
                                .collect::<Result<Vec<f64>, _>>()
                                .map_err(|_| {
                                    bad_input(format!(
                                        "--object `{part}`: a size is metres joined by `x`, e.g. `sphere:0.032`"
                                    ))
                                })?;
                            v.push(ObjectSpec::Sized {
                                shape,
                                size: Some(size),
                                density: None,
                            });
                        }
                    }
                }
                Some(if v.len() == 1 {
                    ObjectChoice::One(v.remove(0))
                } else {
                    ObjectChoice::Many(v)
                })
            }
        };
        let start = match &a.start_height {
            None => None,
            Some(s) => {
                let parts: Vec<Result<f64, _>> =
                    s.split(',').map(|p| p.trim().parse::<f64>()).collect();
                match parts.as_slice() {
                    [Ok(v)] => Some(ValueOrRange::Value(*v)),
                    [Ok(lo), Ok(hi)] => Some(ValueOrRange::Range([*lo, *hi])),
                    _ => return Err(bad_input(format!("--start-height `{s}`: a value or LO,HI"))),
                }
            }
        };
        let reward = a
            .reward
            .as_deref()
            .map(|s| {
                parse_choice(
                    "--reward",
                    "reward",
                    s,
                    "lift_delta, height, all_distal_touch",
                )
            })
            .transpose()?;
        let mode = a
            .mode
            .as_deref()
            .map(|s| parse_choice("--mode", "mode", s, "single, simultaneous"))
            .transpose()?;
        Ok(TaskFlags {
            object,
            start,
            reward,
            mode,
            goal_height: a.goal_height,
            steps: a.steps,
            placement_radius: a.placement_radius,
            shaking: a.shaking,
            epsilon: a.epsilon,
        })
    }

    pub fn apply(&self, t: &mut crate::env::Task) {
        if let Some(r) = self.reward {
            t.reward = r;
        }
        if let Some(o) = &self.object {
            t.object = o.clone();
        }
        if let Some(s) = self.start {
            t.start_height = s;
        }
        if let Some(g) = self.goal_height {
            t.goal_height = g;
        }
        if let Some(n) = self.steps {
            t.steps = n;
        }
        if let Some(r) = self.placement_radius {
            t.placement_radius = r;
        }
        if let Some(amplitude) = self.shaking {
            t.shaking = Some(crate::env::task::Shaking {
                amplitude,
                ..Default::default()
            });
        }
    }
}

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
    )?;
    if a.json {
        out.line(serde_json::to_string_pretty(&r)?)?;
    } else {
        out.text(crate::pipeline::eval::render(&r))?;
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
    super::render::record_episodes(
        p,
        opts,
        n,
        |i| dir.join(format!("episode_{i}.gif")),
        true,
        out,
    )?;
    Ok(())
}
