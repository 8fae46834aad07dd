# Two fingers to three (the study's E8 -> E9 -> E10 -> E13 -> E14 -> E15), in
# SIMULTANEOUS action mode (the study's other contribution: one argmax per actuator, all
# applied every step; it learned as well as single mode, E5):
#   thumb + index lift the cube, then from random heights, then new shapes; graft the
#   middle finger onto the trained network (E13, `copy`: its input columns and output rows
#   copy the index finger's); train the three-finger lift where rising and the goal only
#   count while all three distal sensors touch (E14, the study peaked at 7%); then hold
#   under shaking (E15), next to the two-finger network under the same shaking.
# Every train stage evaluates greedily every 50 episodes, keeps its best network
# (best.safetensors), stops once the greedy evaluation reaches its target, and hands the
# best network to its children.
# Why simultaneous: with `copy` the middle finger's Q-values equal the index finger's, so
# in simultaneous mode the new finger closes whenever the index closes and the grafted
# net already lifts with three fingertips on the cube; in single mode the argmax always
# prefers the index's copy and the middle finger never moves (docs/results.md, E14).
# Learning settings: the +0.1 for "rising" only counts a new record height (`rising:
# record`; the study's step rule pays a hand that rocks a round object on every up-tick),
# Polyak-averaged targets (target_tau 0.005), lr 5e-5 and batch 128. With hard target
# copies, lr 1e-4, batch 64 and the step rule, E10's best worst-shape score never passed
# 64.7% in five runs; with these settings it passed (docs/results.md, E10).
name: mpl_two_to_three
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
  e15_three_finger_shaking:
    from: e14_three_finger
    task: {reward: all_distal_touch, shaking: {amplitude: 0.15, period: 5, above: 0.1, hold_steps: 50}}
    agent: {replay: {capacity: 100000}, epsilon: {start: 0.2, over_episodes: 300}}
    # Measured, not gated (E15 compares three fingers with two): a fixed budget, no `until`.
    train: {episodes: 300, eval: {every: 50, episodes: 20}, checkpoint_every: 50}
  e15_two_finger_shaking:
    from: e10_shapes
    task: {object: cube, shaking: {amplitude: 0.15, period: 5, above: 0.1, hold_steps: 50}}
    agent: {replay: {capacity: 100000}, epsilon: {start: 0.2, over_episodes: 300}}
    # Measured, not gated (E15 compares three fingers with two): a fixed budget, no `until`.
    train: {episodes: 300, eval: {every: 50, episodes: 20}, checkpoint_every: 50}
