# E13's graft rules compared by what E14 needs after each: the headline chain's E8, E9,
# E10, `copy` graft and E14, restated here unchanged (the same fingerprints, so the same
# networks: tests/curricula.rs), beside a `zero` and a `split` graft of the same E10 net,
# each followed by E14 with the headline's settings:
#   curriculum run docs/experiments/e13_inits.yaml --seeds 1-10 --jobs 2
#   curriculum compare docs/experiments/e13_inits.yaml:e14_three_finger docs/experiments/e13_inits.yaml:e14_three_finger_zero --seeds 1-10
#   curriculum compare docs/experiments/e13_inits.yaml:e14_three_finger docs/experiments/e13_inits.yaml:e14_three_finger_split --seeds 1-10
# The rules (src/surgery.rs): `copy` copies the index finger's input columns and output
# rows to the middle finger's; `zero` copies the rows and leaves the new columns zero
# (function-preserving); `split` copies, then halves the index's and the middle's columns
# (Net2Net). Results over ten seeds: docs/results.md, E13.
name: e13_inits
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
  e8_two_finger:
    fingers: [thumb, index]
    # Evaluated with the cube moved up to 5 mm: on the fixed task every greedy episode is
    # the same trajectory, and a net that passes it can fail 5 mm away (docs/results.md).
    train: {episodes: 3000, eval: {every: 50, episodes: 20, placement_radius: 0.005}, until: {greedy_success: 0.9}, checkpoint_every: 50}
  e9_random_height:
    from: e8_two_finger
    task: {start_height: [0.1, 0.3]}
    agent: {replay: {capacity: 100000}, epsilon: {start: 0.2, over_episodes: 500}}
    # 90%, as E10 and E14: with 95%, seed 2 peaked at 90% and never made it.
    train: {episodes: 2000, eval: {every: 50, episodes: 40}, until: {greedy_success: 0.9}, checkpoint_every: 50}
  e10_shapes:
    from: e9_random_height
    task: {start_height: [0.1, 0.3], object: [cube, {shape: sphere, size: [0.032]}, {shape: ellipsoid, size: [0.036, 0.03, 0.028]}, cuboid]}
    # The round shapes are a little larger than the hand's defaults (sphere r 3.2 cm
    # instead of 2.6, ellipsoid 3.6 x 3.0 x 2.8 cm instead of 3.0 x 2.4 x 2.2; the cube is
    # 5 cm wide): a pinch learned on the cube lifts them from more grasp heights (the
    # survey test lifts both from every start height), and E9's nets lift them more often
    # before any E10 training (docs/results.md, E10). At the default sizes E10 met its
    # target on 3 of 5 seeds.
    # A fixed learning rate: lowering it (`lr_decay`, 5e-5 -> 2e-5 over 1000 episodes)
    # and a round-shapes-first stage both did worse on seed 1.
    # Three-step returns (`n_step: 3`): with one-step targets E10 met its target on 3 of
    # 5 seeds (850, 450, -, -, 900 episodes); with three-step targets, from the same E9
    # nets, on every seed. A grasp is paid only after 40-100 steps of lifting.
    agent: {replay: {capacity: 100000}, epsilon: {start: 0.2, over_episodes: 500}, n_step: 3}
    # Scored by the worst shape, 20 episodes each (the objects are taken in turn, each
    # evaluation env a fixed share): 18/20 on every shape is the target.
    # A 3000-episode budget: with 1500, one seed in eight ended at 80% and still
    # climbing. With 3000 (which also makes prioritised replay's beta rise half as fast,
    # so every seed trains differently), E10 met its target on seeds 1-10, after 50 to
    # 2900 episodes (seed 8: 2900; docs/results.md, E10).
    train: {episodes: 3000, eval: {every: 50, episodes: 80, per_object: true}, until: {greedy_success: 0.9}, checkpoint_every: 50}
  e13_add_middle:
    graft: {from: e10_shapes, add: [middle_finger], init: copy}
  e14_three_finger:
    from: e13_add_middle
    fingers: [thumb, index, middle]
    # Above the goal without every fingertip, the episode goes on (`goal_without_touch:
    # continue`) instead of ending at reward 0, which taught a quick two-finger exit; each
    # fingertip that comes into contact pays a potential-based bonus (`touch_shaping:
    # 1.0`), so a seed that stopped lifting has a reason to explore; and three-step
    # returns, as E10. With all three, E14 met 90% on seeds 1-10 (50 to 900 episodes, median
    # 100); with `end` and one-step returns on 3 of 5 seeds, and with any two of
    # the three on at most 4 of 5 (docs/results.md, E14).
    task: {reward: all_distal_touch, goal_without_touch: continue, touch_shaping: 1.0}
    agent: {replay: {capacity: 100000}, epsilon: {start: 0.2, over_episodes: 300}, n_step: 3}
    # Evaluated with the cube moved up to 5 mm, as E8: the task has no randomness.
    train: {episodes: 1500, eval: {every: 50, episodes: 20, placement_radius: 0.005}, until: {greedy_success: 0.9}, checkpoint_every: 50}
  e13_add_middle_zero:
    graft: {from: e10_shapes, add: [middle_finger], init: zero}
  e14_three_finger_zero:
    from: e13_add_middle_zero
    fingers: [thumb, index, middle]
    task: {reward: all_distal_touch, goal_without_touch: continue, touch_shaping: 1.0}
    agent: {replay: {capacity: 100000}, epsilon: {start: 0.2, over_episodes: 300}, n_step: 3}
    train: {episodes: 1500, eval: {every: 50, episodes: 20, placement_radius: 0.005}, until: {greedy_success: 0.9}, checkpoint_every: 50}
  e13_add_middle_split:
    graft: {from: e10_shapes, add: [middle_finger], init: split}
  e14_three_finger_split:
    from: e13_add_middle_split
    fingers: [thumb, index, middle]
    task: {reward: all_distal_touch, goal_without_touch: continue, touch_shaping: 1.0}
    agent: {replay: {capacity: 100000}, epsilon: {start: 0.2, over_episodes: 300}, n_step: 3}
    train: {episodes: 1500, eval: {every: 50, episodes: 20, placement_radius: 0.005}, until: {greedy_success: 0.9}, checkpoint_every: 50}
