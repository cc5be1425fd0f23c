# A label-free concept encoder on the demonstrations (cached by config), with NMI vs the phases.
defaults:
  - _self_
  - data: default
  - concepts: autocgp
  - task: avoiding     # after the model/optim/eval groups: a task's yaml may set their values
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
