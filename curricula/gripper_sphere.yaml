# The study's gripper experiments E1-E3 (../shared/SEED-FACTS.md):
#   E1 lift the sphere from a fixed start height (study: net 11-1024-512-9; here
#      11-256-256-9 to fit a laptop's compute budget, see docs/results.md)
#   E3 random start height U[0.10, 0.20] by curriculum from E1 (memory 100k, eps0 0.2)
#   E2 the same random-height task from scratch, as a sibling to compare
name: gripper_sphere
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
  e1_lift:
    fingers: [claw_left, claw_right]
    train: {episodes: 3000, until: {success_rate: 0.95, window: 100}}
  e3_random_height:
    from: e1_lift
    task: {start_height: [0.10, 0.20]}
    agent: {replay: {capacity: 100000}, epsilon: {start: 0.2, over_episodes: 300}}
    train: {episodes: 2000, until: {success_rate: 0.9, window: 100}}
  e2_random_height_scratch:
    fingers: [claw_left, claw_right]
    task: {start_height: [0.10, 0.20]}
    train: {episodes: 1500, until: {success_rate: 0.9, window: 100}}
