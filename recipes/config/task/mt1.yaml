# @package _global_
# One Meta-World env over its goal variations: task=mt1 env.env_names=[push-v3].
task:
  name: mt1
  demo: {noise: 0.1, speed: [0.7, 1.0], pause_prob: 0.02, pause_max: 5}
env:
  env_names: [reach-v3]
  max_steps: 500
data:
  n_demos: 50
eval:
  n_episodes: 50
