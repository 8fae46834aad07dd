# Automatic curricula on the MPL hand, against the headline chain (mpl_two_to_three.yaml,
# whose defaults these are, so a stage here differs from its counterpart there only in
# how its tasks are chosen and where it starts):
#   e10_one_stage_{lp,plr,uniform}: E10's whole task (start heights U[0.1, 0.3] x the
#     four shapes) in one stage from fresh weights, each episode's task chosen by
#     learning progress, by PLR, or uniformly (domain randomisation). Against the chain's
#     E8 + E9 + E10 in total episodes:
#       curriculum compare docs/experiments/mpl_samplers.yaml:e10_one_stage_lp curricula/mpl_two_to_three.yaml:e10_shapes --seeds 1-5 --metric total
#   e8_two_finger -> e9_random_height_lp -> e10_shapes_lp: the chain with learning
#     progress in E9 and E10. Its E8 is the headline's (same name, seed and settings, so
#     the same fingerprint and network: tests/curricula.rs), so the chains differ from E9 on.
# None has been run on five seeds yet; docs/results.md, "Automatic curricula", says
# what has.
name: mpl_samplers
hand: mpl
seed: 1
defaults:
  agent:
    mode: simultaneous
    hidden: [256, 256]
    lr: 0.00005
    loss: huber
    grad_clip: 10
    batch: 128
    replay: {kind: prioritized, capacity: 300000, alpha: 0.6, beta0: 0.5}
    replay_period: 4
    target_tau: 0.005
    learning_starts: 2000
    epsilon: {start: 1.0, end: 0.02, decay: linear, over_episodes: 800}
  task: {object: cube, start_height: 0.17, goal_height: 0.25, steps: 500, rising: record}
stages:
  # One stage from scratch. E10's evaluation and target (worst shape, 20 episodes each,
  # 90%), three-step returns as E10, and a budget of 6000 episodes: about twice what the
  # chain's E8 + E9 + E10 took on its slowest seed.
  e10_one_stage_lp:
    fingers: [thumb, index]
    task: {start_height: [0.1, 0.3], object: [cube, {shape: sphere, size: [0.032]}, {shape: ellipsoid, size: [0.036, 0.03, 0.028]}, cuboid]}
    sampler: {method: learning_progress, bins: {start_height: 5}}
    agent: {n_step: 3}
    train: {episodes: 6000, eval: {every: 50, episodes: 80, per_object: true}, until: {greedy_success: 0.9}, checkpoint_every: 50}
  e10_one_stage_plr:
    fingers: [thumb, index]
    task: {start_height: [0.1, 0.3], object: [cube, {shape: sphere, size: [0.032]}, {shape: ellipsoid, size: [0.036, 0.03, 0.028]}, cuboid]}
    sampler: {method: plr, bins: {start_height: 5}}
    agent: {n_step: 3}
    train: {episodes: 6000, eval: {every: 50, episodes: 80, per_object: true}, until: {greedy_success: 0.9}, checkpoint_every: 50}
  e10_one_stage_uniform:
    fingers: [thumb, index]
    task: {start_height: [0.1, 0.3], object: [cube, {shape: sphere, size: [0.032]}, {shape: ellipsoid, size: [0.036, 0.03, 0.028]}, cuboid]}
    agent: {n_step: 3}
    train: {episodes: 6000, eval: {every: 50, episodes: 80, per_object: true}, until: {greedy_success: 0.9}, checkpoint_every: 50}
  # The headline chain's E8, unchanged, then its E9 and E10 with learning progress.
  e8_two_finger:
    fingers: [thumb, index]
    train: {episodes: 3000, eval: {every: 50, episodes: 20, placement_radius: 0.005}, until: {greedy_success: 0.9}, checkpoint_every: 50}
  e9_random_height_lp:
    from: e8_two_finger
    task: {start_height: [0.1, 0.3]}
    sampler: {method: learning_progress, bins: {start_height: 5}}
    agent: {replay: {capacity: 100000}, epsilon: {start: 0.2, over_episodes: 500}}
    train: {episodes: 2000, eval: {every: 50, episodes: 40}, until: {greedy_success: 0.9}, checkpoint_every: 50}
  e10_shapes_lp:
    from: e9_random_height_lp
    task: {start_height: [0.1, 0.3], object: [cube, {shape: sphere, size: [0.032]}, {shape: ellipsoid, size: [0.036, 0.03, 0.028]}, cuboid]}
    sampler: {method: learning_progress, bins: {start_height: 5}}
    agent: {replay: {capacity: 100000}, epsilon: {start: 0.2, over_episodes: 500}, n_step: 3}
    train: {episodes: 3000, eval: {every: 50, episodes: 80, per_object: true}, until: {greedy_success: 0.9}, checkpoint_every: 50}
