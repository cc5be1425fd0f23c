# Generate (or reuse from the cache) the scripted Avoiding demonstrations; stats and a picture.
defaults:
  - _self_
  - data: default
  - task: avoiding
  - logger: csv
  - budget: default

seed: 0
device: auto
cache_dir: cache
progress: true

hydra:
  run:
    dir: outputs/${hydra:job.config_name}/${now:%Y-%m-%d_%H-%M-%S}
  job:
    chdir: false
