# VDD baseline: demos -> teacher (cached by config, shared with CoRDE) -> VDD distillation -> evaluation.
defaults:
  - data: default
  - model: transformer
  - diffusion: ddpm
  - optim: teacher
  - vdd: default
  - eval: default
  - task: avoiding     # after the model/optim/eval groups: a task's yaml may set their values
  - logger: csv
  - budget: default
  - _self_

seed: 0
device: auto
cache_dir: cache
progress: true
resume: false         # true: a killed build continues from its last training checkpoint (bit-identical)
checkpoint_every: 500 # training steps between checkpoints in cache/<kind>/<fingerprint>.resume (0: none)
reuse_stale: false    # true: reuse an artefact built by other code (same config), flagged in every report
retrain: []           # artefact kinds built anew even when cached, e.g. [teacher, corde] (demos, concepts, vdd; [all])
diagnostic_windows: 4096  # training windows the routing diagnostics (H_route, H_post, PPL, P_CE information) use

eval:
  nfe: 1              # one network call per plan
  warm_start: null    # no denoising chain to warm-start

hydra:
  run:
    dir: outputs/${hydra:job.config_name}/${now:%Y-%m-%d_%H-%M-%S}
  job:
    chdir: false
