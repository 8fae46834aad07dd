//! Bad agent configurations are rejected with errors naming the key; partial maps merge.
use curriculum::agent::{ActuatorEpsilon, AgentConfig, Decay};
use curriculum::env::toy::ToyEnv;
use curriculum::env::Env;

fn check(yaml: &str, expect: &str) {
    let layout = ToyEnv::lift().layout().clone();
    let cfg: AgentConfig = serde_yaml::from_str(yaml).unwrap_or_else(|e| panic!("{yaml}: {e}"));
    let e = cfg.validate(&layout).expect_err(yaml).to_string();
    assert!(
        e.starts_with(expect),
        "{yaml}: got `{e}`, want `{expect}...`"
    );
}

#[test]
fn errors_name_the_key() {
    check(
        "replay: {alpha: -1}",
        "agent.replay.alpha: must be >= 0 (got -1)",
    );
    check(
        "batch: 64\nreplay: {capacity: 10}",
        "agent.batch: must be <= replay.capacity 10 (got 64)",
    );
    check("hidden: [1024, 0]", "agent.hidden[1]: must be > 0");
    check("hidden: []", "agent.hidden:");
    check(
        "lr_decay: {to: 0, over_episodes: 10}",
        "agent.lr_decay.to: must be > 0 (got 0)",
    );
    check(
        "lr_decay: {to: .nan, over_episodes: 10}",
        "agent.lr_decay.to: must be > 0 (got NaN)",
    );
    check(
        "lr_decay: {to: 1e-5, over_episodes: 0}",
        "agent.lr_decay.over_episodes: must be >= 1",
    );
    check(
        "epsilon: {start: 1.5}",
        "agent.epsilon.start: must be in [0, 1] (got 1.5)",
    );
    check(
        "epsilon: {end: -0.1}",
        "agent.epsilon.end: must be in [0, 1]",
    );
    check(
        "epsilon: {per_actuator: [1.0, 0.2, 1.0]}",
        "agent.epsilon.per_actuator: expected 2 entries, one per actuator (A_z, A_claw), got 3",
    );
    check(
        "epsilon: {per_actuator: [1.0, 2.0]}",
        "agent.epsilon.per_actuator[1]: must be in [0, 1] (got 2)",
    );
    check(
        "epsilon: {per_actuator: [1.0, {end: 7}]}",
        "agent.epsilon.per_actuator[1].end:",
    );
    check("gamma: 1.01", "agent.gamma: must be in [0, 1] (got 1.01)");
    check("lr: 0", "agent.lr: must be > 0");
    check("replay_period: 0", "agent.replay_period:");
    check("target_update: 0", "agent.target_update:");
    check("replay: {beta0: 2}", "agent.replay.beta0:");
    check("replay: {eps: 0}", "agent.replay.eps:");
    check("grad_clip: -1", "agent.grad_clip:");
    check(
        "advantage_learning: 1",
        "agent.advantage_learning: must be in [0, 1) (got 1)",
    );
    check(
        "target_tau: 0",
        "agent.target_tau: must be in (0, 1] (got 0)",
    );
    check(
        "target_tau: 1.5",
        "agent.target_tau: must be in (0, 1] (got 1.5)",
    );
    check(
        "target_tau: .nan",
        "agent.target_tau: must be in (0, 1] (got NaN)",
    );
    check("n_step: 0", "agent.n_step: must be 1 to 1000 (got 0)");
    check("n_step: 5000", "agent.n_step: must be 1 to 1000 (got 5000)");
    check(
        "policy_tau: 0",
        "agent.policy_tau: must be in (0, 1] (got 0)",
    );
    check(
        "policy_tau: .inf",
        "agent.policy_tau: must be in (0, 1] (got inf)",
    );
    check(
        "epsilon: {decay: exponential, end: 0}",
        "agent.epsilon.end: exponential decay needs end > 0",
    );
}

#[test]
fn unknown_keys_are_rejected() {
    for y in [
        "alhpa: 1",
        "replay: {alhpa: 0.6}",
        "epsilon: {strat: 1}",
        "mode: sideways",
    ] {
        let e = serde_yaml::from_str::<AgentConfig>(y)
            .expect_err(y)
            .to_string();
        assert!(!e.is_empty());
    }
    let e = serde_yaml::from_str::<AgentConfig>("replay: {alhpa: 0.6}")
        .unwrap_err()
        .to_string();
    assert!(e.contains("alhpa"), "{e}");
}

#[test]
fn partial_maps_merge_with_defaults() {
    let c: AgentConfig = serde_yaml::from_str(
        "epsilon: {start: 0.2, per_actuator: [0.2, {start: 1.0, decay: exponential}]}\nreplay: {capacity: 100000}",
    )
    .unwrap();
    let d = AgentConfig::default();
    assert_eq!(c.replay.capacity, 100_000);
    assert_eq!(c.replay.alpha, d.replay.alpha);
    assert_eq!(c.hidden, vec![1024, 512]);
    assert_eq!(c.epsilon.end, 0.01);
    assert_eq!(c.epsilon.over_episodes, 3000);
    let s = c.epsilon.schedules(2);
    assert_eq!((s[0].start, s[0].decay), (0.2, Decay::Linear));
    assert_eq!(
        (s[1].start, s[1].decay, s[1].end),
        (1.0, Decay::Exponential, 0.01)
    );
    assert!(matches!(
        c.epsilon.per_actuator.as_ref().unwrap()[0],
        ActuatorEpsilon::Start(_)
    ));
    c.validate(ToyEnv::lift().layout()).unwrap();
    // round trip
    let back: AgentConfig = serde_yaml::from_str(&serde_yaml::to_string(&c).unwrap()).unwrap();
    assert_eq!(back, c);
}

#[test]
fn lr_decay_falls_linearly_then_holds_and_reaches_adam() {
    let cfg: AgentConfig =
        serde_yaml::from_str("lr: 0.0001\nlr_decay: {to: 0.00002, over_episodes: 100}").unwrap();
    let close = |a: f64, b: f64| (a - b).abs() < 1e-12;
    assert!(close(cfg.lr_at(0), 1e-4));
    assert!(close(cfg.lr_at(50), 6e-5));
    assert!(close(cfg.lr_at(100), 2e-5));
    assert!(close(cfg.lr_at(5000), 2e-5));
    let plain = AgentConfig {
        lr: 3e-4,
        ..Default::default()
    };
    assert!(close(plain.lr_at(5000), 3e-4));
    let layout = ToyEnv::lift().layout().clone();
    let mut agent = curriculum::agent::Agent::new(cfg, layout, 1).unwrap();
    agent.schedule_lr(75);
    assert!(close(agent.adam().cfg.lr, 4e-5));
    // Absent from a config without it, so older fingerprints stay as they were.
    let y = serde_yaml::to_string(&plain).unwrap();
    assert!(!y.contains("lr_decay"), "{y}");
    assert!(serde_yaml::from_str::<AgentConfig>("lr_decay: {to: 1e-5, over: 3}").is_err());
}
