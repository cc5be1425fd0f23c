# Evaluate a saved policy checkpoint on Avoiding: batched seeded rollouts, metrics.json, a PNG.
defaults:
  - _self_
  - data: default
  - eval: default
  - task: avoiding     # after the model/optim/eval groups: a task's yaml may set their values
  - logger: csv
  - budget: default

checkpoint: ???       # path to a checkpoint written by a training recipe (e.g. RUN_DIR/teacher.pt)
gate: null            # VDD checkpoints: sample | argmax (null: the checkpoint's own)
seed: 0
device: auto
progress: true

hydra:
  run:
    dir: outputs/${hydra:job.config_name}/${now:%Y-%m-%d_%H-%M-%S}
  job:
    chdir: false
