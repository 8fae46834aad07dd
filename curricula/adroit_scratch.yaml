# Baselines from scratch on ADROIT for the comparisons in docs/adroit.md (E9 against
# scratch): the same defaults as curricula/adroit_two_to_three.yaml, so a stage here
# differs from its counterpart there only in where it starts: fresh weights, with E8's
# exploration.
#
#   curriculum run curricula/adroit_scratch.yaml --seeds 1-10
#   curriculum compare curricula/adroit_two_to_three.yaml:e9_random_height curricula/adroit_scratch.yaml:e9_random_height_scratch --seeds 1-10 --metric total
name: adroit_scratch
hand: adroit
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
    n_step: 3
    epsilon: {start: 1.0, end: 0.1, decay: linear, over_episodes: 800}
  task: {object: sphere, start_height: 0.1, goal_height: 0.15, steps: 150, rising: record, scale_inputs: true}
stages:
  e9_random_height_scratch:
    # E9 (random start heights over U[0.02, 0.16]) without E8 first: its evaluation and
    # target are E9's, its exploration E8's (one ε per actuator, the arm's from 0.2), its
    # budget 3000 episodes (E8's).
    fingers: [thumb, index]
    task: {start_height: [0.02, 0.16]}
    agent: {epsilon: {per_actuator: [1.0, 1.0, 1.0, 0.2]}}
    train: {episodes: 3000, eval: {every: 50, episodes: 40}, until: {greedy_success: 0.9}, checkpoint_every: 50}
