n_demos: 480          # scripted demonstrations (Avoiding: 20 per mode with the uniform mode distribution)
seed: 0
n_obs_steps: 2
horizon: 16
n_action_steps: 4     # executed per plan; then replan (warm-started, see eval.warm_start)
batch_size: 256
hdf5: null            # a robomimic-style HDF5 file of demonstrations to train from (null: the task's scripted demos)
hdf5_obs_keys: null   # its obs/* keys to concatenate into the observation, in order (null: all, sorted)
