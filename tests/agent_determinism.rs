//! Same seed (and thread count) -> identical metrics, bit for bit; resume continues.
use curriculum::agent::{
    train, Agent, AgentConfig, Control, Counters, EpisodeMetrics, TrainOptions,
};
use curriculum::env::toy::ToyEnv;
use curriculum::env::Env;

fn cfg() -> AgentConfig {
    let mut c = AgentConfig {
        hidden: vec![32, 32],
        lr: 1e-3,
        batch: 16,
        replay_period: 2,
        target_update: 50,
        learning_starts: 64,
        ..Default::default()
    };
    c.replay.capacity = 5000;
    c.epsilon.over_episodes = 40;
    c
}

fn envs() -> Vec<ToyEnv> {
    (0..3)
        .map(|i| {
            let mut e = ToyEnv::lift().with_random_start();
            e.seed(i);
            e
        })
        .collect()
}

fn bits(m: &[EpisodeMetrics]) -> Vec<(u64, u64, u64, u64, bool, u64)> {
    m.iter()
        .map(|m| {
            (
                m.episode,
                m.total_reward.to_bits(),
                m.mean_max_q.to_bits(),
                m.mean_loss.to_bits(),
                m.success,
                m.steps,
            )
        })
        .collect()
}

fn run(seed: u64, threads: usize) -> (Vec<EpisodeMetrics>, Agent) {
    let mut es = envs();
    let mut agent = Agent::new(cfg(), es[0].layout().clone(), seed).unwrap();
    let mut out = Vec::new();
    let opts = TrainOptions {
        first_episode: 0,
        end_episode: 40,
        threads,
    };
    train(&mut agent, &mut es, &opts, |m| {
        out.push(m.clone());
        Control::Continue
    })
    .unwrap();
    (out, agent)
}

#[test]
fn same_seed_same_metrics_bit_for_bit() {
    let (a, agent_a) = run(11, 2);
    let (b, agent_b) = run(11, 2);
    assert_eq!(a.len(), 40);
    assert!(agent_a.counters().updates > 0);
    assert_eq!(bits(&a), bits(&b));
    assert_eq!(agent_a.export_tensors(), agent_b.export_tensors());
    // thread count does not matter for the toy env either
    let (c, _) = run(11, 1);
    assert_eq!(bits(&a), bits(&c));
    // and a different seed differs
    let (d, _) = run(12, 2);
    assert_ne!(bits(&a), bits(&d));
}

#[test]
fn stop_and_resume_state_is_exposed() {
    let mut es = envs();
    let mut agent = Agent::new(cfg(), es[0].layout().clone(), 3).unwrap();
    let opts = TrainOptions {
        first_episode: 0,
        end_episode: 100,
        threads: 1,
    };
    let mut n = 0;
    let s = train(&mut agent, &mut es, &opts, |_| {
        n += 1;
        if n == 10 {
            Control::Stop
        } else {
            Control::Continue
        }
    })
    .unwrap();
    assert!(s.stopped && s.episodes_finished == 10);
    let c = agent.counters();
    // rebuild from the exported state
    let tensors = agent.export_tensors();
    let mut back = Agent::from_tensors(
        cfg(),
        agent.layout().clone(),
        &tensors,
        agent.adam().step,
        0,
    )
    .unwrap();
    back.set_rng(agent.rng().clone());
    back.set_counters(c);
    assert_eq!(back.export_tensors(), tensors);
    assert_eq!(back.adam(), agent.adam());
    assert_eq!(back.counters(), Counters { ..c });
    let rng_json = serde_json::to_string(agent.rng()).unwrap();
    assert_eq!(rng_json, serde_json::to_string(back.rng()).unwrap());
    // resumed training continues the ε schedule at the given episode
    let mut first = None;
    train(
        &mut back,
        &mut es,
        &TrainOptions {
            first_episode: s.next_episode,
            end_episode: s.next_episode + 1,
            threads: 1,
        },
        |m| {
            first = Some(m.clone());
            Control::Continue
        },
    )
    .unwrap();
    let m = first.unwrap();
    assert_eq!(m.episode, s.next_episode);
    assert!((m.epsilon - agent.epsilons(s.next_episode)[0]).abs() < 1e-12);
    assert!(m.steps > c.steps);
}
