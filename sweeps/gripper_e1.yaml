# E1 (the gripper lifts the sphere) tuned by Bayesian optimisation: learning rate x the
# length of the epsilon decay, scored by the episodes the stage needs to reach its
# `until` (95% training success over 100 episodes), censored at a 700-episode budget.
# Its twin sweeps/gripper_e1_random.yaml draws the same number of trials at random; with
# the same `seed` the two share their first `initial` trials, so the comparison is the
# GP's proposals against random ones after a common start. Results: docs/results.md.
#
#   curriculum sweep sweeps/gripper_e1.yaml --jobs 2
name: gripper_e1
base: curricula/gripper_sphere.yaml
stage: e1_lift
method: bayes
trials: 20
initial: 4
seed: 1
objective: episodes
fixed:
  # A budget that keeps 20 trials within ~25 minutes on 2 cores (E1's hand-picked
  # settings reach the target after ~430 episodes), one thread per trial for --jobs 2.
  train.episodes: 700
  train.threads: 1
space:
  agent.lr: {log_uniform: [0.00005, 0.003]}
  agent.epsilon.over_episodes: {int_uniform: [50, 600]}
