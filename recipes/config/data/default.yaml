n_demos: 480          # scripted demonstrations (Avoiding: 20 per mode with the uniform mode distribution)
seed: 0
n_obs_steps: 2
horizon: 16
n_action_steps: 4     # executed per plan; then replan (warm-started, see eval.warm_start)
batch_size: 256
