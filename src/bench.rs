//! `curriculum bench`: measured figures for docs/performance.md. Never used by tests.
use crate::env::{Env, GraspEnv, Task};
use crate::hand::Hand;
use crate::mujoco::Data;
use rand::{Rng, SeedableRng};
use std::sync::Arc;
use std::time::Instant;

/// What `curriculum bench` measures.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Target {
    /// Physics and env stepping.
    Env,
    /// The agent's update, acting and sum tree.
    Agent,
    /// Training on E8, end to end.
    E2e,
    All,
}

impl Target {
    pub fn name(&self) -> &'static str {
        match self {
            Target::Env => "env",
            Target::Agent => "agent",
            Target::E2e => "e2e",
            Target::All => "all",
        }
    }

    /// This target includes `part`.
    pub fn covers(&self, part: Target) -> bool {
        *self == Target::All || *self == part
    }
}

/// One measured figure.
#[derive(Debug, Clone)]
pub struct Figure {
    pub name: String,
    pub value: f64,
    pub unit: &'static str,
}

impl std::fmt::Display for Figure {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{:<52} {:>14.1} {}", self.name, self.value, self.unit)
    }
}

fn hand_setup(name: &str) -> anyhow::Result<(Hand, Vec<String>, Task)> {
    let hand = Hand::by_name(name)?;
    Ok(match name {
        "gripper" => {
            let task = Task {
                object: crate::env::task::ObjectChoice::One(crate::env::task::ObjectSpec::Shape(
                    crate::env::task::Shape::Sphere,
                )),
                start_height: crate::env::task::ValueOrRange::Value(0.15),
                goal_height: 0.26,
                steps: 250,
                ..Task::default()
            };
            (hand, vec!["claw_left".into(), "claw_right".into()], task)
        }
        _ => (hand, vec!["thumb".into(), "index".into()], Task::default()),
    })
}

/// Raw physics and env throughput. `seconds` per measurement.
pub fn bench_env(seconds: f64, threads: usize) -> anyhow::Result<Vec<Figure>> {
    let mut out = Vec::new();
    for name in ["gripper", "mpl"] {
        let (hand, fingers, task) = hand_setup(name)?;
        let model = Arc::new(hand.load_model()?);
        // Raw mj_step with the hand closing on the object (contacts active).
        let mut env = GraspEnv::new(&hand, model.clone(), &fingers, &task, 1)?;
        let mut obs = vec![0.0; env.layout().n_inputs()];
        env.reset(&mut obs)?;
        let mut d = Data::new(model.clone())?;
        d.qpos_mut().copy_from_slice(env.data().qpos());
        d.forward()?;
        let t0 = Instant::now();
        let mut n = 0usize;
        while t0.elapsed().as_secs_f64() < seconds {
            d.step_n(100)?;
            n += 100;
            if d.time() > 5.0 {
                d.qpos_mut().copy_from_slice(env.data().qpos());
                d.qvel_mut().iter_mut().for_each(|v| *v = 0.0);
            }
        }
        out.push(Figure {
            name: format!("{name}: mj_step, 1 thread"),
            value: n as f64 / t0.elapsed().as_secs_f64(),
            unit: "steps/s",
        });
        // Env steps (substeps physics steps each) with random actions.
        for k in [1usize, threads.max(2)] {
            let mut envs: Vec<GraspEnv> = (0..k)
                .map(|i| GraspEnv::new(&hand, model.clone(), &fingers, &task, i as u64))
                .collect::<Result<_, _>>()?;
            let n_in = envs[0].layout().n_inputs();
            let n_out = envs[0].layout().n_outputs();
            let mut obs = vec![0.0; k * n_in];
            for (e, o) in envs.iter_mut().zip(obs.chunks_mut(n_in)) {
                e.reset(o)?;
            }
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0);
            let t0 = Instant::now();
            let mut steps = 0usize;
            let all: Vec<usize> = (0..k).collect();
            crate::env::pool::with_pool(
                &mut envs,
                n_in,
                k.min(threads),
                |pool| -> anyhow::Result<()> {
                    while t0.elapsed().as_secs_f64() < seconds {
                        let acts: Vec<Vec<usize>> =
                            (0..k).map(|_| vec![rng.gen_range(0..n_out)]).collect();
                        let res = pool.step(&all, &acts, &mut obs);
                        for (i, r) in res.into_iter().enumerate() {
                            if r?.done() {
                                pool.reset(i, &mut obs[i * n_in..(i + 1) * n_in])?;
                            }
                        }
                        steps += k;
                    }
                    Ok(())
                },
            )?;
            out.push(Figure {
                name: format!(
                    "{name}: env steps ({} substeps), {k} env(s), {} thread(s)",
                    task.substeps,
                    k.min(threads)
                ),
                value: steps as f64 / t0.elapsed().as_secs_f64(),
                unit: "steps/s",
            });
        }
    }
    Ok(out)
}

/// End-to-end agent steps/s with learning on the MPL E8 task (thumb + index, cube),
/// for each hidden-size list: k envs on threads, batched acting, prioritised replay,
/// one update every 4 steps, from the first step (learning_starts = batch).
pub fn bench_e2e(
    seconds: f64,
    hiddens: &[Vec<usize>],
    envs: usize,
    mode: crate::agent::config::ActionMode,
) -> anyhow::Result<Vec<Figure>> {
    use crate::agent::config::AgentConfig;
    use std::sync::atomic::{AtomicBool, Ordering};
    let hand = Hand::by_name("mpl")?;
    let fingers = vec!["thumb".to_string(), "index".to_string()];
    let task = Task::default();
    let mut out = Vec::new();
    for hidden in hiddens {
        let mut envs_v = crate::env::build_envs(&hand, &fingers, &task, envs, 1, 0)?;
        let layout = envs_v[0].layout().clone();
        let cfg = AgentConfig {
            hidden: hidden.clone(),
            learning_starts: 64,
            mode,
            ..AgentConfig::default()
        };
        let mut agent = crate::agent::Agent::new(cfg, layout, 1)?;
        let opts = crate::agent::train::TrainOptions {
            first_episode: 0,
            end_episode: u64::MAX / 2,
            threads: envs.min(2),
        };
        // Blocks of equal time, alternating the fixed kernel and the reference (gemm
        // 0.15), on the same agent and envs, so both see the same machine load; each
        // block restarts the envs' episodes. Totals per kernel: (steps, updates, secs).
        let blocks = 8;
        let mut totals = [(0u64, 0u64, 0f64); 2];
        for block in 0..blocks {
            let reference = block % 2 == 1;
            crate::nn::kernel::use_reference_kernel(reference);
            let before = agent.counters();
            let stop = AtomicBool::new(false);
            let t0 = Instant::now();
            let r = std::thread::scope(|s| -> anyhow::Result<()> {
                s.spawn(|| {
                    std::thread::sleep(std::time::Duration::from_secs_f64(seconds / blocks as f64));
                    stop.store(true, Ordering::SeqCst);
                });
                crate::agent::train::train_with_stop(
                    &mut agent,
                    &mut envs_v,
                    &opts,
                    3000,
                    Some(&stop),
                    |_| crate::agent::train::Control::Continue,
                )?;
                Ok(())
            });
            crate::nn::kernel::use_reference_kernel(false);
            r?;
            let (after, t) = (agent.counters(), &mut totals[reference as usize]);
            t.0 += after.steps - before.steps;
            t.1 += after.updates - before.updates;
            t.2 += t0.elapsed().as_secs_f64();
        }
        // The label's sizes come from the Layout, not fixed strings.
        let l = agent.layout();
        let sizes: Vec<String> = std::iter::once(l.n_inputs().to_string())
            .chain(hidden.iter().map(|h| h.to_string()))
            .chain(std::iter::once(l.n_outputs().to_string()))
            .collect();
        let net = sizes.join("-");
        let labels = [
            (
                format!("E8 end to end, net {net}, {envs} envs, {mode:?}"),
                format!("  (updates, net {net})"),
            ),
            (
                format!("  same, reference kernel, interleaved: net {net}"),
                format!("  (updates, reference kernel, net {net})"),
            ),
        ];
        for ((label, updates_label), (steps, updates, secs)) in labels.into_iter().zip(totals) {
            out.push(Figure {
                name: label,
                value: steps as f64 / secs,
                unit: "agent steps/s",
            });
            out.push(Figure {
                name: updates_label,
                value: updates as f64 / secs,
                unit: "updates/s",
            });
        }
    }
    Ok(out)
}
