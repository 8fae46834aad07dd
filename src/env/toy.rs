//! A small deterministic "lower, close, lift" task with a real Layout, for learning tests
//! and benchmarks (no simulator).
//!
//! State: arm height `z ∈ {0..levels-1}`, claw `c ∈ {0 (open), 1, 2 (closed)}`, and an
//! object on the table (height 0). The object is grasped while `z == 0 && c == 2` and then
//! moves with the arm; opening the claw drops it back to the table. Reaching `z ==
//! levels-1` with the object grasped is the goal.
//!
//! Actuators `A_z` and `A_claw`, 3 ops each (`-`, `0`, `+`). Inputs:
//! `arm:z` (z / (levels-1)), `joint:claw` (c / 2), `touch:claw` (1 when grasping).
//! Reward (the study's Algorithm 7): goal 10 (terminated, success); object height went up
//! +0.1; otherwise -0.11. Episodes are truncated after `max_steps`.
//! With `random_start`, the start height is drawn from the env's RNG in 1..levels.
use super::{Env, EnvError, StepOutcome};
use crate::layout::Layout;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

#[derive(Debug, Clone)]
pub struct ToyEnv {
    layout: Layout,
    levels: i32,
    max_steps: u32,
    start_z: i32,
    random_start: bool,
    rng: ChaCha8Rng,
    z: i32,
    claw: i32,
    obj: i32,
    t: u32,
}

impl ToyEnv {
    /// `levels >= 2` arm heights, start at height `start_z`.
    pub fn new(levels: i32, start_z: i32, max_steps: u32) -> Self {
        assert!(levels >= 2 && (0..levels).contains(&start_z));
        let layout = Layout::new(
            vec!["arm:z".into(), "joint:claw".into(), "touch:claw".into()],
            &["A_z".into(), "A_claw".into()],
            3,
        )
        .expect("toy layout");
        ToyEnv {
            layout,
            levels,
            max_steps,
            start_z,
            random_start: false,
            rng: ChaCha8Rng::seed_from_u64(0),
            z: start_z,
            claw: 0,
            obj: 0,
            t: 0,
        }
    }

    /// The default learning-test task: 4 heights, start at 2, 40 steps.
    pub fn lift() -> Self {
        Self::new(4, 2, 40)
    }

    pub fn with_random_start(mut self) -> Self {
        self.random_start = true;
        self
    }

    fn grasped(&self) -> bool {
        self.claw == 2 && self.obj == self.z
    }

    fn write_obs(&self, obs: &mut [f32]) {
        obs[0] = self.z as f32 / (self.levels - 1) as f32;
        obs[1] = self.claw as f32 / 2.0;
        obs[2] = self.grasped() as i32 as f32;
    }

    /// Apply one op (-1, 0, +1) to one actuator.
    fn apply(&mut self, output: usize) {
        let g = self.layout.group_of(output);
        let d = (output % 3) as i32 - 1;
        let was_grasped = self.grasped();
        if g == 0 {
            self.z = (self.z + d).clamp(0, self.levels - 1);
            if was_grasped {
                self.obj = self.z;
            }
        } else {
            self.claw = (self.claw + d).clamp(0, 2);
            if was_grasped && self.claw < 2 {
                self.obj = 0; // dropped
            }
        }
    }
}

impl Env for ToyEnv {
    fn layout(&self) -> &Layout {
        &self.layout
    }
    fn seed(&mut self, seed: u64) {
        self.rng = ChaCha8Rng::seed_from_u64(seed);
    }
    fn reset(&mut self, obs: &mut [f32]) -> Result<(), EnvError> {
        self.z = if self.random_start {
            self.rng.gen_range(1..self.levels)
        } else {
            self.start_z
        };
        self.claw = 0;
        self.obj = 0;
        self.t = 0;
        self.write_obs(obs);
        Ok(())
    }
    fn step(&mut self, actions: &[usize], obs: &mut [f32]) -> Result<StepOutcome, EnvError> {
        let before = self.obj;
        // Simultaneous: claw first, then arm (so "close + lift" in one step lifts).
        let mut acts = actions.to_vec();
        acts.sort_by_key(|&a| std::cmp::Reverse(self.layout.group_of(a)));
        for a in acts {
            if a >= self.layout.n_outputs() {
                return Err(EnvError::Other(format!("toy env: action {a} out of range")));
            }
            self.apply(a);
        }
        self.t += 1;
        self.write_obs(obs);
        let success = self.obj == self.levels - 1;
        let reward = if success {
            10.0
        } else if self.obj > before {
            0.1
        } else {
            -0.11
        };
        Ok(StepOutcome {
            reward,
            terminated: success,
            truncated: !success && self.t >= self.max_steps,
            success,
            unstable: false,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scripted_solution_succeeds() {
        let mut e = ToyEnv::lift();
        let mut o = [0.0; 3];
        e.reset(&mut o).unwrap();
        assert_eq!(o, [2.0 / 3.0, 0.0, 0.0]);
        // A_z:- twice, A_claw:+ twice, A_z:+ three times
        let plan = [0, 0, 5, 5, 2, 2];
        for a in plan {
            let r = e.step(&[a], &mut o).unwrap();
            assert!(!r.done());
        }
        assert_eq!(o, [2.0 / 3.0, 1.0, 1.0]);
        let r = e.step(&[2], &mut o).unwrap();
        assert!(r.terminated && r.success && r.reward == 10.0);
        // simultaneous: opening while lifting drops the object
        e.reset(&mut o).unwrap();
        for a in [[0, 5], [0, 5], [2, 3]] {
            e.step(&a, &mut o).unwrap();
        }
        assert_eq!(o[2], 0.0);
    }

    #[test]
    fn truncates_at_step_limit() {
        let mut e = ToyEnv::new(3, 1, 2);
        let mut o = [0.0; 3];
        e.reset(&mut o).unwrap();
        assert!(!e.step(&[1], &mut o).unwrap().done());
        let r = e.step(&[1], &mut o).unwrap();
        assert!(r.truncated && !r.terminated && r.reward == -0.11);
    }
}
