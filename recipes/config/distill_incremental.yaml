# Incremental experts (multi-task): CoRDE with base_experts experts on the old tasks, then new_experts
# LoRA experts (new router outputs, new P_CE columns) grown for new_tasks with the old experts frozen,
# against CoRDE with base + new experts distilled on all tasks at once (distill_corde's model).
defaults:
  - _self_
  - data: default
  - model: transformer
  - diffusion: ddpm
  - optim: teacher
  - concepts: autocgp
  - distill: corde
  - eval: default
  - task: mt10        # after the model/optim/eval groups: a task's yaml may set their values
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
incremental:
  new_tasks: [peg-insert-side-v3, window-open-v3, window-close-v3]  # MT10's last three; the others are old
  base_experts: 6     # K on the old tasks (the base model: distill/* with n_experts and tasks set)
  new_experts: 2      # K' grown for the new tasks (K + K' = distill.n_experts, the retrain-all model)
  step_fraction: 0.3  # the growth's steps as a share of distill.steps (retraining all's budget)
  new_share: 0.5      # share of each growth batch from the new tasks (the rest replays the old tasks' demos)
  new_mass: null      # each concept's P_CE mass on the new experts at the start (null: K' / (K + K'))
  new_peak: 0.8       # of that mass, the share on one new expert per concept (tells the new experts apart)
  mapping_warmup: 150 # P_CE held for these growth steps
  retrain_all: true   # also distil (or reuse) CoRDE with K + K' experts on all tasks: the reference

hydra:
  run:
    dir: outputs/${hydra:job.config_name}/${now:%Y-%m-%d_%H-%M-%S}
  job:
    chdir: false
