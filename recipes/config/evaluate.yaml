# Evaluate a saved policy checkpoint on Avoiding: batched seeded rollouts, metrics.json, a PNG.
defaults:
  - _self_
  - eval: default
  - budget: default

checkpoint: ???       # path to a checkpoint written by a training recipe (e.g. RUN_DIR/teacher.pt)
device: auto

hydra:
  run:
    dir: outputs/${hydra:job.config_name}/${now:%Y-%m-%d_%H-%M-%S}
  job:
    chdir: false
