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

/// `policy_tau`: the averaged policy trails the online net, survives an export/import,
/// is what a policy checkpoint's `q.*` holds, and `swap_policy` makes it act.
#[test]
fn the_policy_average_trails_the_online_net_and_is_the_exported_policy() {
    let mut c = cfg();
    c.policy_tau = Some(0.01);
    let mut es = envs();
    let layout = es[0].layout().clone();
    let mut agent = Agent::new(c.clone(), layout.clone(), 3).unwrap();
    let opts = TrainOptions {
        first_episode: 0,
        end_episode: 15,
        threads: 1,
    };
    train(&mut agent, &mut es, &opts, |_| Control::Continue).unwrap();
    assert!(agent.counters().updates > 100, "{:?}", agent.counters());
    let named = |t: &[(String, Vec<usize>, Vec<f32>)], p: &str| -> Vec<f32> {
        t.iter()
            .filter(|(n, _, _)| n.starts_with(p))
            .flat_map(|(_, _, d)| d.clone())
            .collect()
    };
    let all = agent.export_tensors();
    let (q, pol) = (named(&all, "q."), named(&all, "policy."));
    assert_eq!(q.len(), pol.len());
    assert_ne!(q, pol, "the average must lag the online net");
    // The average of the path is nearer to the online net than the start was.
    let start = named(
        &Agent::new(c.clone(), layout.clone(), 3)
            .unwrap()
            .export_tensors(),
        "q.",
    );
    let d = |a: &[f32], b: &[f32]| a.iter().zip(b).map(|(x, y)| (x - y).powi(2)).sum::<f32>();
    assert!(d(&pol, &q) < d(&start, &q));
    assert!(d(&pol, &start) > 0.0);
    // A policy checkpoint's q.* is the average and carries no policy.*.
    let p = agent.export_policy_tensors();
    assert_eq!(named(&p, "q."), pol);
    assert!(named(&p, "policy.").is_empty());
    // Exact round trip keeps the average.
    let back = Agent::from_tensors(c.clone(), layout.clone(), &all, agent.adam().step, 0).unwrap();
    assert_eq!(back.export_tensors(), all);
    // swap_policy: act() now uses the average; swapping again restores the online net.
    let obs = vec![0.3f32; layout.n_inputs()];
    let on_q = agent.online().forward(&obs, 1);
    let avg_q = agent.policy().forward(&obs, 1);
    assert_ne!(on_q, avg_q);
    agent.swap_policy();
    assert_eq!(agent.online().forward(&obs, 1), avg_q);
    agent.swap_policy();
    assert_eq!(agent.online().forward(&obs, 1), on_q);
    // Without policy_tau the policy is the online net.
    let plain = Agent::new(cfg(), layout, 3).unwrap();
    assert_eq!(
        named(&plain.export_policy_tensors(), "q."),
        named(&plain.export_tensors(), "q.")
    );
}
