# Generate (or reuse from the cache) a task's scripted demonstrations; stats, a picture, optionally HDF5.
defaults:
  - _self_
  - data: default
  - task: avoiding     # after the model/optim/eval groups: a task's yaml may set their values
  - logger: csv
  - budget: default

seed: 0
device: auto
cache_dir: cache
progress: true
export_hdf5: null     # also write the demonstrations to this robomimic-style HDF5 file

hydra:
  run:
    dir: outputs/${hydra:job.config_name}/${now:%Y-%m-%d_%H-%M-%S}
  job:
    chdir: false
