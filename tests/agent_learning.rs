//! The agent really learns: the toy "lower, close, lift" task to 100% greedy success,
//! for both action modes and both replay kinds.
use curriculum::agent::{evaluate, train, ActionMode, Agent, AgentConfig, Control, TrainOptions};
use curriculum::env::toy::ToyEnv;
use curriculum::env::Env;
use curriculum::replay::ReplayKind;

fn small_config(mode: ActionMode, kind: ReplayKind) -> AgentConfig {
    let mut c = AgentConfig {
        hidden: vec![64, 64],
        lr: 1e-3,
        batch: 32,
        replay_period: 1,
        target_update: 100,
        learning_starts: 200,
        mode,
        ..Default::default()
    };
    c.gamma = 0.95;
    c.replay.kind = kind;
    c.replay.capacity = 20_000;
    c.epsilon.over_episodes = 150;
    c.epsilon.end = 0.05;
    c
}

fn solve(mode: ActionMode, kind: ReplayKind) {
    solve_with(small_config(mode, kind));
}

fn solve_with(cfg: AgentConfig) {
    let (mode, kind) = (cfg.mode, cfg.replay.kind);
    let mut envs: Vec<ToyEnv> = (0..4).map(|_| ToyEnv::lift().with_random_start()).collect();
    for (i, e) in envs.iter_mut().enumerate() {
        e.seed(100 + i as u64);
    }
    let layout = envs[0].layout().clone();
    let mut agent = Agent::new(cfg, layout, 7).unwrap();
    let mut eval_envs: Vec<ToyEnv> = (0..3).map(|z| ToyEnv::new(4, z + 1, 40)).collect();
    // The untrained net does not solve it (so this test can fail).
    let before = evaluate(&mut agent, &mut eval_envs, 3, 1).unwrap();
    assert!(
        before.success_rate < 1.0,
        "untrained agent already solves: {before:?}"
    );
    // Budget: up to 600 episodes (<= 24,000 steps), checking greedy success every 50.
    let mut solved_at = None;
    for chunk in 0..12u64 {
        let opts = TrainOptions {
            first_episode: chunk * 50,
            end_episode: (chunk + 1) * 50,
            threads: 2,
        };
        train(&mut agent, &mut envs, &opts, |_| Control::Continue).unwrap();
        let ev = evaluate(&mut agent, &mut eval_envs, 3, 1).unwrap();
        if ev.success_rate == 1.0 {
            solved_at = Some((chunk + 1) * 50);
            break;
        }
    }
    let steps = agent.counters().steps;
    eprintln!("{mode:?}/{kind:?}: solved after {solved_at:?} episodes, {steps} steps");
    assert!(
        solved_at.is_some(),
        "{mode:?}/{kind:?} did not solve the toy task in 600 episodes"
    );
    // and greedy episodes are short (near-optimal: 7 steps single, 5 simultaneous from z=2)
    let ev = evaluate(&mut agent, &mut [ToyEnv::lift()], 1, 1).unwrap();
    let optimal = if mode == ActionMode::Single { 7.0 } else { 5.0 };
    assert!(
        ev.success_rate == 1.0 && ev.mean_length <= optimal + 2.0,
        "{ev:?}"
    );
}

/// Three-step returns (`agent.n_step`) learn it too.
#[test]
fn n_step_returns_solve_toy() {
    let mut cfg = small_config(ActionMode::Simultaneous, ReplayKind::Prioritized);
    cfg.n_step = 3;
    solve_with(cfg);
}

#[test]
fn single_prioritized_solves_toy() {
    solve(ActionMode::Single, ReplayKind::Prioritized);
}
#[test]
fn single_uniform_solves_toy() {
    solve(ActionMode::Single, ReplayKind::Uniform);
}
#[test]
fn simultaneous_prioritized_solves_toy() {
    solve(ActionMode::Simultaneous, ReplayKind::Prioritized);
}
#[test]
fn simultaneous_uniform_solves_toy() {
    solve(ActionMode::Simultaneous, ReplayKind::Uniform);
}

#[test]
fn huber_clip_and_per_actuator_epsilon_solve_toy() {
    use curriculum::agent::ActuatorEpsilon;
    let mut cfg = small_config(ActionMode::Single, ReplayKind::Prioritized);
    cfg.loss = curriculum::nn::Loss::Huber;
    cfg.grad_clip = Some(10.0);
    // the study's setting: the arm height actuator explores less
    cfg.epsilon.per_actuator = Some(vec![
        ActuatorEpsilon::Start(0.2),
        ActuatorEpsilon::Start(1.0),
    ]);
    let mut envs: Vec<ToyEnv> = (0..4).map(|_| ToyEnv::lift().with_random_start()).collect();
    let layout = envs[0].layout().clone();
    let mut agent = Agent::new(cfg, layout, 5).unwrap();
    let mut eval_envs: Vec<ToyEnv> = (0..3).map(|z| ToyEnv::new(4, z + 1, 40)).collect();
    let mut solved_at = None;
    let mut next = 0;
    // train in chunks of 50 finished episodes, stopping from the callback like an
    // `until` would, and resuming at the returned episode index
    for chunk in 0..12u64 {
        let opts = TrainOptions {
            first_episode: next,
            end_episode: 600,
            threads: 1,
        };
        let mut finished = 0;
        let s = train(&mut agent, &mut envs, &opts, |_| {
            finished += 1;
            if finished == 50 {
                Control::Stop
            } else {
                Control::Continue
            }
        })
        .unwrap();
        assert!(
            s.stopped && s.next_episode >= next + 50,
            "{s:?} (chunk {chunk})"
        );
        next = s.next_episode;
        if evaluate(&mut agent, &mut eval_envs, 3, 1)
            .unwrap()
            .success_rate
            == 1.0
        {
            solved_at = Some(s.next_episode);
            break;
        }
    }
    assert!(
        solved_at.is_some(),
        "huber/clip/per-actuator ε did not solve the toy task"
    );
}

/// Wraps the toy env and flags every 5th step as unstable.
struct Flaky {
    inner: ToyEnv,
    n: u32,
}

impl Env for Flaky {
    fn layout(&self) -> &curriculum::layout::Layout {
        self.inner.layout()
    }
    fn seed(&mut self, seed: u64) {
        self.inner.seed(seed)
    }
    fn reset(&mut self, obs: &mut [f32]) -> Result<(), curriculum::env::EnvError> {
        self.inner.reset(obs)
    }
    fn step(
        &mut self,
        a: &[usize],
        obs: &mut [f32],
    ) -> Result<curriculum::env::StepOutcome, curriculum::env::EnvError> {
        let mut o = self.inner.step(a, obs)?;
        self.n += 1;
        if self.n.is_multiple_of(5) {
            o.unstable = true;
            o.truncated = true;
        }
        Ok(o)
    }
}

#[test]
fn unstable_steps_are_not_stored_and_end_the_episode() {
    let mut envs = vec![
        Flaky {
            inner: ToyEnv::lift(),
            n: 0,
        },
        Flaky {
            inner: ToyEnv::lift(),
            n: 2,
        },
    ];
    let layout = envs[0].layout().clone();
    let mut agent = Agent::new(
        small_config(ActionMode::Single, ReplayKind::Uniform),
        layout,
        1,
    )
    .unwrap();
    let mut metrics = Vec::new();
    let opts = TrainOptions {
        first_episode: 0,
        end_episode: 20,
        threads: 2,
    };
    train(&mut agent, &mut envs, &opts, |m| {
        metrics.push(m.clone());
        Control::Continue
    })
    .unwrap();
    let unstable = metrics.iter().filter(|m| m.unstable).count() as u64;
    assert!(unstable > 0);
    assert!(metrics
        .iter()
        .filter(|m| m.unstable)
        .all(|m| m.length <= 5 && !m.success));
    let steps: u64 = metrics.iter().map(|m| m.length).sum();
    assert_eq!(agent.counters().steps, steps);
    assert_eq!(agent.replay().len() as u64, steps - unstable);
}
