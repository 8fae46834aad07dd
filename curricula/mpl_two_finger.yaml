# The study's MPL experiments E8-E11 (../shared/SEED-FACTS.md):
#   E8  thumb + index lift the cube (start 0.17, goal 0.25, 500 steps, state 15, 21 actions)
#   E9  random start height U[0.1, 0.3] by curriculum from E8 (memory 100k, eps0 0.2)
#       and the same task from scratch as a sibling, to compare
#   E10 new shapes, one per stage: + sphere, + ellipsoid, + cuboid (random per episode)
#   E11 per-actuator epsilon (arm 0.2, the others 1) as a sibling of E8
#   E12 the object placed at random on the plane, the radius growing 1 -> 3 -> 5 cm,
#       and 0-5 cm in one stage (learning progress over radius bins, and uniform)
# Every train stage evaluates greedily every 50 episodes (20 fixed episodes; 40 where
# the task is random), keeps best.safetensors, stops when the greedy evaluation reaches
# its target, and its children start from that best network.
# Network: 15-256-256-21 (the study used 1024-1024; see docs/results.md). Huber loss and
# gradient clipping at lr 1e-4: with MSE and lr 5e-4 the Q-values diverged (max-Q > 70).
name: mpl_two_finger
hand: mpl
seed: 1
defaults:
  agent:
    hidden: [256, 256]
    lr: 0.0001
    loss: huber
    grad_clip: 10
    batch: 64
    replay: {kind: prioritized, capacity: 300000, alpha: 0.6, beta0: 0.5}
    replay_period: 4
    target_update: 1000
    learning_starts: 2000
    epsilon: {start: 1.0, end: 0.02, decay: linear, over_episodes: 800}
  task: {object: cube, start_height: 0.17, goal_height: 0.25, steps: 500}
  fingers: [thumb, index]
stages:
  e8_cube:
    train: {episodes: 3000, eval: {every: 50, episodes: 20}, until: {greedy_success: 0.95}, checkpoint_every: 50}
  e8_cube_1024:
    # The study's network size (15-1024-1024-21), everything else as e8_cube: does the
    # 256-256 net learn as well, and what does the big one cost on this CPU?
    agent: {hidden: [1024, 1024]}
    train: {episodes: 3000, eval: {every: 50, episodes: 20}, until: {greedy_success: 0.95}, checkpoint_every: 50}
  e11_per_actuator_eps:
    # One epsilon per actuator in Layout order: thumb ABD/MCP/PIP/DIP, index ABD/MCP, arm z.
    agent: {epsilon: {per_actuator: [1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 0.2]}}
    train: {episodes: 3000, eval: {every: 50, episodes: 20}, until: {greedy_success: 0.95}, checkpoint_every: 50}
  e9_random_height:
    from: e8_cube
    task: {start_height: [0.1, 0.3]}
    agent: {replay: {capacity: 100000}, epsilon: {start: 0.2, over_episodes: 500}}
    train: {episodes: 2000, eval: {every: 50, episodes: 40}, until: {greedy_success: 0.95}, checkpoint_every: 50}
  e9_random_height_scratch:
    task: {start_height: [0.1, 0.3]}
    train: {episodes: 3000, eval: {every: 50, episodes: 40}, until: {greedy_success: 0.95}, checkpoint_every: 50}
  e10_sphere:
    from: e9_random_height
    task: {start_height: [0.1, 0.3], object: [cube, sphere]}
    agent: {replay: {capacity: 100000}, epsilon: {start: 0.2, over_episodes: 300}}
    train: {episodes: 1000, eval: {every: 50, episodes: 40, per_object: true}, until: {greedy_success: 0.9}, checkpoint_every: 50}
  e10_ellipsoid:
    from: e10_sphere
    task: {start_height: [0.1, 0.3], object: [cube, sphere, ellipsoid]}
    agent: {replay: {capacity: 100000}, epsilon: {start: 0.2, over_episodes: 300}}
    train: {episodes: 1000, eval: {every: 50, episodes: 45, per_object: true}, until: {greedy_success: 0.9}, checkpoint_every: 50}
  e10_cuboid:
    from: e10_ellipsoid
    task: {start_height: [0.1, 0.3], object: [cube, sphere, ellipsoid, cuboid]}
    agent: {replay: {capacity: 100000}, epsilon: {start: 0.2, over_episodes: 300}}
    train: {episodes: 1000, eval: {every: 50, episodes: 60, per_object: true}, until: {greedy_success: 0.9}, checkpoint_every: 50}
  # E12: the object placed at random within a radius that grows over the curriculum. The
  # agent never sees the object's position: it must find it by touch.
  e12_placement_1cm:
    from: e8_cube
    task: {placement_radius: 0.01}
    agent: {replay: {capacity: 100000}, epsilon: {start: 0.2, over_episodes: 300}}
    train: {episodes: 800, eval: {every: 50, episodes: 40}, until: {greedy_success: 0.9}, checkpoint_every: 50}
  e12_placement_3cm:
    from: e12_placement_1cm
    task: {placement_radius: 0.03}
    agent: {replay: {capacity: 100000}, epsilon: {start: 0.2, over_episodes: 300}}
    train: {episodes: 800, eval: {every: 50, episodes: 40}, until: {greedy_success: 0.9}, checkpoint_every: 50}
  e12_placement_5cm:
    from: e12_placement_3cm
    task: {placement_radius: 0.05}
    agent: {replay: {capacity: 100000}, epsilon: {start: 0.2, over_episodes: 300}}
    train: {episodes: 800, eval: {every: 50, episodes: 40}, until: {greedy_success: 0.9}, checkpoint_every: 50}
  # E12 in one stage from E8, the radius 0-5 cm from the start: the placement distance
  # chosen by learning progress over five 1 cm bins, and uniformly over the disc as its
  # control. Each has the manual chain's whole budget (3 x 800) and its 5 cm evaluation.
  e12_placement_lp:
    from: e8_cube
    task: {placement_radius: 0.05}
    sampler: {method: learning_progress, bins: {placement_radius: 5}}
    agent: {replay: {capacity: 100000}, epsilon: {start: 0.2, over_episodes: 300}}
    train: {episodes: 2400, eval: {every: 50, episodes: 40}, until: {greedy_success: 0.9}, checkpoint_every: 50}
  e12_placement_uniform:
    from: e8_cube
    task: {placement_radius: 0.05}
    agent: {replay: {capacity: 100000}, epsilon: {start: 0.2, over_episodes: 300}}
    train: {episodes: 2400, eval: {every: 50, episodes: 40}, until: {greedy_success: 0.9}, checkpoint_every: 50}
  # E13/E14 in the study's single-action mode, from E8. `copy` makes the middle finger's
  # Q-values tie with the index finger's and the argmax always picks the index's.
  e13_add_middle:
    graft: {from: e8_cube, add: [middle_finger], init: copy}
  e14_single_mode:
    from: e13_add_middle
    fingers: [thumb, index, middle]
    task: {reward: all_distal_touch}
    agent: {replay: {capacity: 100000}, epsilon: {start: 0.3, over_episodes: 600}}
    train: {episodes: 800, eval: {every: 50, episodes: 20}, until: {greedy_success: 0.9}, checkpoint_every: 50}
  e14_single_mode_shaped:
    # The same with a potential-based bonus on fingertip contact (task.touch_shaping).
    from: e13_add_middle
    fingers: [thumb, index, middle]
    task: {reward: all_distal_touch, touch_shaping: 1.0}
    agent: {replay: {capacity: 100000}, epsilon: {start: 0.3, over_episodes: 600}}
    train: {episodes: 800, eval: {every: 50, episodes: 20}, until: {greedy_success: 0.9}, checkpoint_every: 50}
  # E8 -> E13 -> E14 in simultaneous mode (one argmax per actuator): with `copy` the
  # middle finger closes whenever the index does.
  e8_cube_simultaneous:
    agent: {mode: simultaneous}
    train: {episodes: 3000, eval: {every: 50, episodes: 20}, until: {greedy_success: 0.95}, checkpoint_every: 50}
  e13_middle_simultaneous:
    graft: {from: e8_cube_simultaneous, add: [middle_finger], init: copy}
  e14_simultaneous:
    from: e13_middle_simultaneous
    fingers: [thumb, index, middle]
    task: {reward: all_distal_touch}
    agent: {mode: simultaneous, replay: {capacity: 100000}, epsilon: {start: 0.2, over_episodes: 300}}
    train: {episodes: 1000, eval: {every: 50, episodes: 20}, until: {greedy_success: 0.95}, checkpoint_every: 50}
