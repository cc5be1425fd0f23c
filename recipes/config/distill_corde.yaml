# CoRDE: demos -> teacher -> concept encoder (each cached by config) -> distillation -> evaluation.
defaults:
  - _self_
  - data: default
  - model: transformer
  - diffusion: ddpm
  - optim: teacher
  - concepts: autocgp
  - distill: corde
  - eval: default
  - task: avoiding     # after the model/optim/eval groups: a task's yaml may set their values
  - logger: csv
  - budget: default

seed: 0
device: auto
cache_dir: cache
progress: true
resume: false         # true: a killed build continues from its last training checkpoint (bit-identical)
checkpoint_every: 500 # training steps between checkpoints in cache/<kind>/<fingerprint>.resume (0: none)
reuse_stale: false    # true: reuse an artefact built by other code (same config), flagged in every report
retrain: []           # artefact kinds built anew even when cached, e.g. [teacher, corde] (demos, concepts, vdd; [all])
diagnostic_windows: 4096  # training windows the routing diagnostics (H_route, H_post, PPL, P_CE information) use
eval_teacher: true    # also evaluate the teacher on the same seeds (teacher_* in metrics.json)

hydra:
  run:
    dir: outputs/${hydra:job.config_name}/${now:%Y-%m-%d_%H-%M-%S}
  job:
    chdir: false
