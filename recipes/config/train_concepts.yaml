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
resume: false         # true: a killed build continues from its last training checkpoint (bit-identical)
checkpoint_every: 500 # training steps between checkpoints in cache/<kind>/<fingerprint>.resume (0: none)
reuse_stale: false    # true: reuse an artefact built by other code (same config), flagged in every report
retrain: []           # artefact kinds built anew even when cached, e.g. [teacher, corde] (demos, concepts, vdd; [all])

hydra:
  run:
    dir: outputs/${hydra:job.config_name}/${now:%Y-%m-%d_%H-%M-%S}
  job:
    chdir: false
