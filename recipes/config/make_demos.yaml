# Generate (or reuse from the cache) the scripted Avoiding demonstrations; stats and a picture.
defaults:
  - _self_
  - data: avoiding
  - budget: default

cache_dir: cache
progress: true

hydra:
  run:
    dir: outputs/${hydra:job.config_name}/${now:%Y-%m-%d_%H-%M-%S}
  job:
    chdir: false
