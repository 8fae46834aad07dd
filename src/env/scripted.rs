//! Open-loop scripted controllers: prove a task is physically solvable before learning.
use super::{Env, EnvError, GraspEnv, StepOutcome};
use crate::hand::Hand;
use crate::mujoco::Model;
use std::sync::Arc;

/// Step the arm's `-` op for `descend_steps` steps, then the `+` op of each actuator in
/// `close` in turn for `close_steps` steps, then the arm's `+` until the episode ends.
/// Returns the last outcome and the steps taken.
pub fn close_then_lift(
    env: &mut GraspEnv,
    descend_steps: usize,
    close: &[String],
    close_steps: usize,
) -> Result<(StepOutcome, usize), EnvError> {
    let l = env.layout().clone();
    let find = |name: String| {
        l.output_index(&name)
            .ok_or_else(|| EnvError::Other(format!("no output `{name}` in the layout")))
    };
    let close: Vec<usize> = close
        .iter()
        .map(|a| find(format!("{a}:+")))
        .collect::<Result<_, _>>()?;
    let arm = l.actuators().last().cloned().unwrap_or_default();
    let up = find(format!("{arm}:+"))?;
    let down = find(format!("{arm}:-"))?;
    let mut obs = vec![0.0; l.n_inputs()];
    env.reset(&mut obs)?;
    let mut t = 0;
    loop {
        let a = if t < descend_steps {
            down
        } else if t < descend_steps + close_steps && !close.is_empty() {
            close[(t - descend_steps) % close.len()]
        } else {
            up
        };
        let o = env.step(&[a], &mut obs)?;
        t += 1;
        if o.done() {
            return Ok((o, t));
        }
    }
}

/// The hand's own scripted check (its yaml `check:` section) on a fresh env.
pub fn hand_check(
    hand: &Hand,
    seed: u64,
) -> Result<(GraspEnv, StepOutcome, usize), super::grasp::BuildError> {
    let model = Arc::new(hand.load_model()?);
    hand_check_with(hand, model, seed)
}

pub fn hand_check_with(
    hand: &Hand,
    model: Arc<Model>,
    seed: u64,
) -> Result<(GraspEnv, StepOutcome, usize), super::grasp::BuildError> {
    let c = &hand.spec.check;
    let mut env = GraspEnv::new(hand, model, &c.fingers, &c.task, seed)?;
    let (o, t) = close_then_lift(&mut env, c.descend_steps, &c.close, c.close_steps)
        .map_err(|e| super::grasp::BuildError::Task(e.to_string()))?;
    Ok((env, o, t))
}
