# The study's gripper variants E4-E7, each a sibling branch on the E1 task, learnt from
# scratch with the same small network so they compare with each other and with E1
# (curricula/quickstart.yaml is the same E1 setup with real-valued touch, 3 ops, single).
#   E4 binary touch   E5 simultaneous actions (200 steps)   E6 2 ops   E7 touch only
name: gripper_variants
hand: gripper
seed: 1
defaults:
  agent:
    hidden: [128, 128]
    lr: 0.0005
    replay: {kind: prioritized, capacity: 100000}
    target_update: 500
    learning_starts: 1000
    epsilon: {start: 1.0, end: 0.02, decay: linear, over_episodes: 300}
  task: {object: sphere, start_height: 0.15, goal_height: 0.26, steps: 250}
  fingers: [claw_left, claw_right]
stages:
  e1_reference:
    train: {episodes: 1500, until: {success_rate: 0.95, window: 100}}
  e4_binary_touch:
    task: {touch: {binary: true}}
    train: {episodes: 1500, until: {success_rate: 0.95, window: 100}}
  e5_simultaneous:
    agent: {mode: simultaneous}
    task: {steps: 200}
    train: {episodes: 1500, until: {success_rate: 0.95, window: 100}}
  e6_two_ops:
    task: {ops: 2}
    train: {episodes: 1500, until: {success_rate: 0.95, window: 100}}
  e7_touch_only:
    task: {touch_only: true}
    train: {episodes: 1500, until: {success_rate: 0.95, window: 100}}
