# @package _global_
# Reach: a MuJoCo disc in a plane goes from the origin to the left or right goal (2 modes, 2 phases).
task:
  name: reach
  demo: {left_prob: 0.5, noise: 0.03, bend: 0.3, speed: [0.02, 0.032]}
env: {max_steps: 40, action_limit: 0.05, goal_radius: 0.05, start_noise: 0.0}
data:
  n_demos: 96
