# E2's random-height task (gripper_sphere.yaml: the sphere from start heights U[0.10,
# 0.20], from scratch, until 90% over 100 training episodes) with the start height
# chosen over five height bins instead of uniformly: by learning progress
# (e2_random_height_lp) and by Prioritized Level Replay (e2_random_height_plr), each
# with its method's published defaults.
# Compare with gripper_sphere.yaml's e2_random_height_scratch (uniform) and e1_lift +
# e3_random_height (the hand-made curriculum): docs/results.md, "Automatic curricula inside a stage".
name: gripper_auto
hand: gripper
seed: 1
defaults:
  agent:
    hidden: [256, 256]
    lr: 0.0005
    batch: 64
    gamma: 0.99
    replay: {kind: prioritized, capacity: 300000, alpha: 0.6, beta0: 0.5}
    replay_period: 4
    target_update: 500
    learning_starts: 1000
    epsilon: {start: 1.0, end: 0.01, decay: linear, over_episodes: 300}
  task: {object: sphere, start_height: 0.15, goal_height: 0.26, steps: 250}
stages:
  e2_random_height_lp:
    fingers: [claw_left, claw_right]
    task: {start_height: [0.10, 0.20]}
    sampler: {method: learning_progress, bins: {start_height: 5}}
    train: {episodes: 1500, until: {success_rate: 0.9, window: 100}}
  e2_random_height_plr:
    fingers: [claw_left, claw_right]
    task: {start_height: [0.10, 0.20]}
    sampler: {method: plr, bins: {start_height: 5}}
    train: {episodes: 1500, until: {success_rate: 0.9, window: 100}}
