# Two fingers to three on ADROIT (the DAPG benchmark's Shadow-based hand, fetched by
# `scripts/fetch-models`; models/adroit.hand.yaml): the study's protocol, as
# mpl_two_to_three.yaml runs it on the MPL, on a hand no one here modelled.
#   thumb + index lift the ball from a fixed height (E8), then from random heights (E9),
#   then the four shapes (E10); graft the middle finger onto the trained network (E13,
#   `copy`: its columns and rows copy the index finger's); the three-finger lift where
#   rising and the goal only count while all three fingertips touch (E14); then hold
#   under shaking (E15), next to the two-finger network under the same shaking.
# Each finger closes by one synergy (`index_close` moves FFJ2, FFJ1 and FFJ0 together);
# index and middle also have a per-joint action (abduction); the arm moves up and down
# (ARTy). Start heights are ARTy positions: at 0 the fingertips are beside the ball.
# The goal is the ball's centre 15 cm above the table (11.5 cm of lift): ARTy stops at
# 0.2, so a grasp at the bottom can raise the ball to about 0.19.
# Learning settings as mpl_two_to_three.yaml (simultaneous mode, Polyak targets, record
# rising), with three-step returns from E8 on (ADROIT's arm follows a step about 15 agent
# steps late) and inputs scaled to [0, 1] (`scale_inputs`); episodes of 150 agent steps
# (the scripted lift takes 53). With one-step returns and raw inputs, seed 1's E8 reached
# 20-30% success while exploring by episode 900 but its greedy network stayed at 0-10%.
# Agent steps of 20 ms (`substeps` 10): with 40 ms steps (substeps 20, 75 steps) seed 1's
# E8 succeeded in 91-98% of training episodes from episode 900 but its greedy network
# stayed at 60-65% to episode 1350. With these settings seed 1's E8 met its target at
# episode 550; seed 2's had not by 1450 (70% greedy, climbing).
name: adroit_two_to_three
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
  e8_two_finger:
    fingers: [thumb, index]
    # Evaluated with the ball moved up to 5 mm: on the fixed task every greedy episode is
    # the same trajectory.
    train: {episodes: 3000, eval: {every: 50, episodes: 20, placement_radius: 0.005}, until: {greedy_success: 0.9}, checkpoint_every: 50}
  e9_random_height:
    from: e8_two_finger
    # Not met on seed 1 (docs/results.md, ADROIT, "E9: where it fails"): with these
    # settings E9 peaked at 67.5% greedy (episode 450); with epsilon from 0.5 at 72.5%,
    # with that and `n_step: 6` at 67.5%, with start heights U[0.09, 0.2] at 72.5% (400).
    # Every such net lifts from the upper part of its range and fails a band of starts
    # lower down (0.04-0.08 here, 0.09-0.12 with U[0.09, 0.2]): a fingertip touches the
    # ball on the way down and the net raises the arm at once with nothing held.
    task: {start_height: [0.02, 0.16]}
    agent: {replay: {capacity: 100000}, epsilon: {start: 0.2, over_episodes: 500}}
    train: {episodes: 2000, eval: {every: 50, episodes: 40}, until: {greedy_success: 0.9}, checkpoint_every: 50}
  e10_shapes:
    from: e9_random_height
    task: {start_height: [0.02, 0.16], object: [sphere, cube, ellipsoid, cuboid]}
    agent: {replay: {capacity: 100000}, epsilon: {start: 0.2, over_episodes: 500}, n_step: 3}
    # Scored by the worst shape, 20 episodes each: 18/20 on every shape is the target.
    train: {episodes: 3000, eval: {every: 50, episodes: 80, per_object: true}, until: {greedy_success: 0.9}, checkpoint_every: 50}
  e13_add_middle:
    graft: {from: e10_shapes, add: [middle_finger], init: copy}
  e14_three_finger:
    from: e13_add_middle
    fingers: [thumb, index, middle]
    task: {reward: all_distal_touch, goal_without_touch: continue, touch_shaping: 1.0}
    agent: {replay: {capacity: 100000}, epsilon: {start: 0.2, over_episodes: 300}, n_step: 3}
    train: {episodes: 1500, eval: {every: 50, episodes: 20, placement_radius: 0.005}, until: {greedy_success: 0.9}, checkpoint_every: 50}
  e15_three_finger_shaking:
    from: e14_three_finger
    task: {reward: all_distal_touch, shaking: {amplitude: 0.15, period: 5, above: 0.1, hold_steps: 50}}
    agent: {replay: {capacity: 100000}, epsilon: {start: 0.2, over_episodes: 300}}
    # Measured, not gated (E15 is a comparison): a fixed budget, no `until`.
    train: {episodes: 300, eval: {every: 50, episodes: 20}, checkpoint_every: 50}
  e15_two_finger_shaking:
    from: e10_shapes
    task: {object: sphere, shaking: {amplitude: 0.15, period: 5, above: 0.1, hold_steps: 50}}
    agent: {replay: {capacity: 100000}, epsilon: {start: 0.2, over_episodes: 300}}
    train: {episodes: 300, eval: {every: 50, episodes: 20}, checkpoint_every: 50}
