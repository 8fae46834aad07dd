//! `curriculum eval`: greedy success rate of a checkpoint on its task.
use crate::agent::config::AgentConfig;
use crate::checkpoint::Checkpoint;
use crate::env::{step_all, Env, Task};
use crate::hand::Hand;
use serde::Serialize;
use std::collections::BTreeMap;
use std::path::Path;

#[derive(Debug, Clone, Default, Serialize)]
pub struct PerObject {
    pub episodes: u64,
    pub successes: u64,
}

#[derive(Debug, Clone, Serialize)]
pub struct EvalReport {
    pub checkpoint: String,
    pub episodes: u64,
    pub successes: u64,
    pub success_rate: f64,
    pub mean_reward: f64,
    pub mean_length: f64,
    pub unstable: u64,
    pub per_object: BTreeMap<String, PerObject>,
    pub task: Task,
    pub steps_per_second: f64,
}

/// Evaluate greedily for `episodes` episodes on `task` (None: the checkpoint's own).
pub fn evaluate(
    path: &Path,
    task: Option<Task>,
    overrides: impl FnOnce(&mut Task),
    episodes: u64,
    seed: u64,
    n_envs: usize,
) -> anyhow::Result<EvalReport> {
    let ck = Checkpoint::load(path).map_err(crate::commands::bad_input)?;
    let hand = Hand::by_name(&ck.meta.hand).map_err(crate::commands::bad_input)?;
    let mut task = match task {
        Some(t) => t,
        None => match &ck.meta.task {
            Some(v) => serde_json::from_value(v.clone()).map_err(|e| {
                crate::commands::bad_input(format!(
                    "{}: stored task does not parse: {e}",
                    path.display()
                ))
            })?,
            None => Task::default(),
        },
    };
    overrides(&mut task);
    task.validate("task.").map_err(crate::commands::bad_input)?;
    let mut cfg: AgentConfig = ck
        .meta
        .agent
        .clone()
        .and_then(|v| serde_json::from_value(v).ok())
        .unwrap_or_default();
    cfg.hidden = ck.meta.hidden.clone();
    // Acting only: a tiny replay memory is enough.
    cfg.replay.capacity = cfg.batch.max(1);
    let layout = ck.meta.layout.clone();
    let mut agent = super::nets::agent_from(&ck, cfg, layout.clone(), seed, false)?;
    let mut envs =
        super::runner::build_envs(&hand, &ck.meta.fingers, &task, n_envs.max(1), seed, 0)?;
    if envs[0].layout() != &layout {
        return Err(crate::commands::bad_input(format!(
            "{}: the task's layout differs from the checkpoint's (ops or touch_only changed)",
            path.display()
        )));
    }
    let n_in = layout.n_inputs();
    let k = envs.len();
    let mut obs = vec![0f32; k * n_in];
    let mut next = vec![0f32; k * n_in];
    let mut running: Vec<Option<(f64, u64, String)>> = vec![None; k];
    let mut started = 0;
    let mut report = EvalReport {
        checkpoint: path.display().to_string(),
        episodes: 0,
        successes: 0,
        success_rate: 0.0,
        mean_reward: 0.0,
        mean_length: 0.0,
        unstable: 0,
        per_object: BTreeMap::new(),
        task: task.clone(),
        steps_per_second: 0.0,
    };
    let t0 = std::time::Instant::now();
    let mut steps = 0u64;
    for i in 0..k {
        if started < episodes {
            envs[i].reset(&mut obs[i * n_in..(i + 1) * n_in])?;
            running[i] = Some((0.0, 0, envs[i].episode_label().unwrap_or_default()));
            started += 1;
        }
    }
    let (mut total_len, mut total_rew) = (0u64, 0.0);
    loop {
        let active: Vec<usize> = (0..k).filter(|&i| running[i].is_some()).collect();
        if active.is_empty() {
            break;
        }
        let batch: Vec<f32> = active
            .iter()
            .flat_map(|&i| obs[i * n_in..(i + 1) * n_in].iter().copied())
            .collect();
        let acted = agent.act(&batch, None);
        let results: Vec<_> = if active.len() == k {
            step_all(&mut envs, &acted.actions, &mut next, k.min(2))
        } else {
            active
                .iter()
                .zip(&acted.actions)
                .map(|(&i, a)| envs[i].step(a, &mut next[i * n_in..(i + 1) * n_in]))
                .collect()
        };
        for (&i, r) in active.iter().zip(results) {
            let out = r?;
            steps += 1;
            let run = running[i].as_mut().expect("active");
            run.0 += out.reward as f64;
            run.1 += 1;
            obs[i * n_in..(i + 1) * n_in].copy_from_slice(&next[i * n_in..(i + 1) * n_in]);
            if out.done() || out.unstable {
                let (rew, len, label) = running[i].take().expect("active");
                report.episodes += 1;
                report.successes += out.success as u64;
                report.unstable += out.unstable as u64;
                total_len += len;
                total_rew += rew;
                let po = report.per_object.entry(label).or_default();
                po.episodes += 1;
                po.successes += out.success as u64;
                if started < episodes {
                    envs[i].reset(&mut obs[i * n_in..(i + 1) * n_in])?;
                    running[i] = Some((0.0, 0, envs[i].episode_label().unwrap_or_default()));
                    started += 1;
                }
            }
        }
    }
    let n = report.episodes.max(1) as f64;
    report.success_rate = report.successes as f64 / n;
    report.mean_reward = total_rew / n;
    report.mean_length = total_len as f64 / n;
    report.steps_per_second = steps as f64 / t0.elapsed().as_secs_f64().max(1e-9);
    Ok(report)
}

pub fn render(r: &EvalReport) -> String {
    let mut s = format!(
        "{}: greedy success {}/{} = {:.1}%, mean reward {:.2}, mean length {:.1} steps{}\n",
        r.checkpoint,
        r.successes,
        r.episodes,
        100.0 * r.success_rate,
        r.mean_reward,
        r.mean_length,
        if r.unstable > 0 {
            format!(", {} unstable episodes", r.unstable)
        } else {
            String::new()
        }
    );
    let mut t = crate::inspect::Table::new(&["object", "episodes", "success"]);
    for (k, v) in &r.per_object {
        t.row(vec![
            k.clone(),
            v.episodes.to_string(),
            format!(
                "{:.1}%",
                100.0 * v.successes as f64 / v.episodes.max(1) as f64
            ),
        ]);
    }
    s.push_str(&t.render("  "));
    s.push('\n');
    s
}
