# Baselines from scratch for the comparisons in docs/results.md (E9 against scratch): the same
# defaults as curricula/mpl_two_to_three.yaml, so a stage here differs from its
# counterpart there only in where it starts (fresh weights, ε from 1.0).
#
#   curriculum run curricula/mpl_scratch.yaml --seeds 1-10 --jobs 2
#   curriculum compare curricula/mpl_two_to_three.yaml:e9_random_height curricula/mpl_scratch.yaml:e9_random_height_scratch --seeds 1-10
name: mpl_scratch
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
  e9_random_height_scratch:
    # E9 (random start heights over U[0.1, 0.3]) without E8 first: its evaluation,
    # target and budget are E9's.
    fingers: [thumb, index]
    task: {start_height: [0.1, 0.3]}
    train: {episodes: 2000, eval: {every: 50, episodes: 40}, until: {greedy_success: 0.9}, checkpoint_every: 50}
