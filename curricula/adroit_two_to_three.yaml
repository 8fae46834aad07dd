# Two fingers to three on ADROIT (the DAPG benchmark's Shadow-based hand, fetched by
# `scripts/fetch-models`; models/adroit.hand.yaml): the study's protocol, as
# mpl_two_to_three.yaml runs it on the MPL, on a hand no one here modelled.
#   thumb + index lift the ball from a fixed height (E8), then from random heights (E9),
#   then the four shapes (E10); graft the middle finger onto the trained network (E13,
#   `split`: the index finger's weights shared between the two); the three-finger lift
#   where rising and the goal only count while all three fingertips touch (E14); then hold
#   under shaking (E15), next to the two-finger network under the same shaking.
# Each finger closes by one synergy (`index_close` moves FFJ2, FFJ1 and FFJ0 together);
# index and middle also have a per-joint action (abduction); the arm moves up and down
# (ARTy). Start heights are ARTy positions: at 0 the fingertips are beside the ball.
# The goal is the ball's centre 15 cm above the table (11.5 cm of lift): ARTy stops at
# 0.2, so a grasp at the bottom can raise the ball to about 0.19.
# Learning settings as mpl_two_to_three.yaml (simultaneous mode, Polyak targets, record
# rising), with three-step returns from E8 on, inputs scaled to [0, 1] (`scale_inputs`),
# episodes of 150 agent steps of 20 ms (the scripted lift takes 53), and exploration that
# ends at ε 0.1 rather than 0.02: ADROIT's E8 succeeded in most training episodes while ε
# was 0.2-0.3 and then collapsed to none as ε went to 0.02. The network sees the arm's
# target as well as its position (the hand file's `observe_arm_target`): ADROIT's arm
# follows a step about 15 agent steps late. Results per seed: docs/adroit.md.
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
    # One ε per actuator (thumb_close, A_FFJ3, index_close, arm), the arm's from 0.2 as in
    # E11: with one shared ε, E8 met its target on seeds 1, 2 and 5 and collapsed on 3 and 4
    # (greedy evaluations swinging between 0% and 85%); with this, on all five.
    agent: {epsilon: {per_actuator: [1.0, 1.0, 1.0, 0.2]}}
    # Evaluated with the ball moved up to 5 mm: on the fixed task every greedy episode is
    # the same trajectory.
    train: {episodes: 3000, eval: {every: 50, episodes: 20, placement_radius: 0.005}, until: {greedy_success: 0.9}, checkpoint_every: 50}
  e9_random_height:
    from: e8_two_finger
    # The band of low starts where a fingertip lands on the ball on the way down is
    # the hardest part of this range (docs/adroit.md).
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
    # `split` (the middle finger and the index each get half of the index's outgoing
    # weights): after `copy` the middle finger came down on the ball before the thumb and
    # index closed on seed 1, and no evaluation to 1500 episodes saw a three-touch lift.
    graft: {from: e10_shapes, add: [middle_finger], init: split}
  e14_three_finger:
    from: e13_add_middle
    fingers: [thumb, index, middle]
    task: {reward: all_distal_touch, goal_without_touch: continue, touch_shaping: 1.0}
    # lr 1e-5: at 5e-5 seed 1's E14 scored 85% at its first evaluation (after 50 episodes)
    # and then 0-80% at every one to 1100; the grafted network needs a light touch.
    agent: {replay: {capacity: 100000}, epsilon: {start: 0.2, over_episodes: 300}, n_step: 3, lr: 0.00001}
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
