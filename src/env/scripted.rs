//! Open-loop scripted controllers: prove a task is physically solvable before learning.
use super::{Env, EnvError, GraspEnv, StepOutcome};
use crate::hand::{Hand, ScriptedCheck};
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
    run_check(hand, model, &hand.spec.check, seed)
}

/// One scripted lift (a `check` or one of its `also` variants) on a fresh env.
pub fn run_check(
    hand: &Hand,
    model: Arc<Model>,
    c: &ScriptedCheck,
    seed: u64,
) -> Result<(GraspEnv, StepOutcome, usize), super::grasp::BuildError> {
    let mut env = GraspEnv::new(hand, model, &c.fingers, &c.task, seed)?;
    let (o, t) = close_then_lift(&mut env, c.descend_steps, &c.close, c.close_steps)
        .map_err(|e| super::grasp::BuildError::Task(e.to_string()))?;
    Ok((env, o, t))
}

/// What one scripted lift of `env check` did.
#[derive(Debug, Clone, PartialEq)]
pub struct CheckReport {
    pub fingers: Vec<String>,
    pub inputs: usize,
    pub outputs: usize,
    pub success: bool,
    pub unstable: bool,
    pub steps: usize,
    /// The object's centre height at the end, and the goal.
    pub object_z: f64,
    pub goal: f64,
}

impl std::fmt::Display for CheckReport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        writeln!(
            f,
            "scripted lift with fingers [{}]: layout {} inputs / {} outputs",
            self.fingers.join(", "),
            self.inputs,
            self.outputs
        )?;
        write!(
            f,
            "  {} after {} steps: object at z = {:.3} m (goal {:.3}){}",
            if self.success { "LIFTED" } else { "FAILED" },
            self.steps,
            self.object_z,
            self.goal,
            if self.unstable {
                ", simulation unstable"
            } else {
                ""
            }
        )
    }
}

/// Every scripted lift of the hand's `check` (the main one, then each `also`).
pub fn hand_checks(
    hand: &Hand,
    model: Arc<Model>,
    seed: u64,
) -> Result<Vec<CheckReport>, super::grasp::BuildError> {
    hand.spec
        .check
        .all()
        .iter()
        .map(|c| {
            let (env, o, t) = run_check(hand, model.clone(), c, seed)?;
            let l = env.layout();
            Ok(CheckReport {
                fingers: hand.resolve_fingers(&c.fingers)?,
                inputs: l.n_inputs(),
                outputs: l.n_outputs(),
                success: o.success,
                unstable: o.unstable,
                steps: t,
                object_z: env.object_pos()[2],
                goal: c.task.goal_height,
            })
        })
        .collect()
}
