# Quickstart: the gripper lifts the sphere (the study's E1) with a small network and
# settings that learn in minutes on a 2-core laptop. README's main job.
name: quickstart
hand: gripper
seed: 1
defaults:
  agent:
    hidden: [128, 128]
    lr: 0.0005
    batch: 64
    replay: {kind: prioritized, capacity: 100000, alpha: 0.6, beta0: 0.5}
    replay_period: 4
    target_update: 500
    learning_starts: 1000
    epsilon: {start: 1.0, end: 0.02, decay: linear, over_episodes: 300}
  task: {object: sphere, start_height: 0.15, goal_height: 0.26, steps: 250}
stages:
  lift_sphere:
    fingers: [claw_left, claw_right]
    train: {episodes: 1500, until: {success_rate: 0.95, window: 100}, checkpoint_every: 50}
